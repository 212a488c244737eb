#!/bin/sh
# The scale link measured on its own: rendered sequences (clean and with lens distortion), their
# true part labels, and relative maps with a real network's errors (network_like_relative.py:
# proportional in depth or disparity with a smooth 3 % error and 1 % noise, or affine), through
# `run`, then compared with the truth (scale_link_check.py).
#   scale_link_eval.sh ENDOSCALE PYTHON3 WORKDIR [SEQUENCES] [FRAMES] [SIZE]
set -eu
endoscale=$1 python=$2 work=$3 sequences=${4:-4} frames=${5:-3} size=${6:-320x256}
here=$(dirname "$0")
rm -rf "$work" && mkdir -p "$work"
for distortion in none random; do
  "$endoscale" synth --out "$work/$distortion" --sequences "$sequences" --frames "$frames" \
    --size "$size" --seed 31 --distortion "$distortion" --smoke-probability 0 \
    --min-instruments 1 --quiet >/dev/null
done
n=0
for distortion in none random; do
  for seq in "$work/$distortion"/seq_*; do
    n=$((n + 1))
    for kind in depth disparity affine; do
      rel="$work/maps/$distortion/$(basename "$seq")/$kind"
      mkdir -p "$(dirname "$rel")"
      "$python" "$here/network_like_relative.py" "$seq" "$rel" "$kind" "$n"
      # Affine-invariant maps change scale and shift from frame to frame: no temporal filter.
      relkind=$kind model=scale filter=5
      [ "$kind" = affine ] && relkind=disparity model=affine filter=0
      "$endoscale" run --input "$seq" --camera "$seq/camera.yaml" --mask "$seq" \
        --relative-depth "$rel" --relative-kind "$relkind" --scale-model "$model" \
        --scale-time-constant "$filter" \
        --output "$work/runs/$distortion/$(basename "$seq")/$kind" --quiet
    done
  done
done
"$python" "$here/scale_link_check.py" "$work"
