#!/bin/sh
# The CLI never loses data: run refuses its input folder as the output (with --overwrite too)
# and leaves the ground truth there untouched; synth, run, depth and eval refuse a non-empty
# folder of files they did not write (train too), before any work, and write into it with
# --overwrite.
#   no_overwrite.sh ENDOSCALE WORKDIR
set -eu
endoscale=$1 work=$2
rm -rf "$work" && mkdir -p "$work"
"$endoscale" synth --out "$work/data" --sequences 1 --frames 1 --size 192x160 --quiet >/dev/null
seq="$work/data/seq_000"
before=$(md5sum "$seq/000000.depth.tiff" "$seq/000000.json")

expect_refusal() {  # expect_refusal PATTERN COMMAND...
  pattern=$1; shift
  if "$@" >"$work/out.txt" 2>&1; then echo "FAIL: accepted: $*"; exit 1; fi
  grep -q -- "$pattern" "$work/out.txt" || { echo "FAIL: '$pattern' not in:"; cat "$work/out.txt"; exit 1; }
}

for flag in "" --overwrite; do
  expect_refusal "is an input folder" \
    "$endoscale" run --input "$seq" --camera "$seq/camera.yaml" --output "$seq" --mask "$seq" $flag
done
[ "$(md5sum "$seq/000000.depth.tiff" "$seq/000000.json")" = "$before" ] || { echo "FAIL: ground truth changed"; exit 1; }
[ ! -e "$seq/.endoscale-output" ] || { echo "FAIL: marker in the input folder"; exit 1; }

mkdir "$work/foreign" && echo keep > "$work/foreign/notes.txt"
expect_refusal "holds files endoscale synth did not write" \
  "$endoscale" synth --out "$work/foreign" --sequences 1 --frames 1 --size 192x160 --quiet
expect_refusal "holds files endoscale run did not write" \
  "$endoscale" run --input "$seq" --camera "$seq/camera.yaml" --output "$work/foreign" --mask "$seq"
expect_refusal "holds files endoscale train depth did not write" \
  "$endoscale" train depth --data "$work/data" --out "$work/foreign" --epochs 1
expect_refusal "holds the outputs of .endoscale synth" \
  "$endoscale" eval --pred "$seq" --gt "$seq" --report "$work/data"
[ ! -e "$work/foreign/seq_000" ] && [ ! -e "$work/foreign/.endoscale-output" ] || { echo "FAIL: work started"; exit 1; }
"$endoscale" synth --out "$work/foreign" --sequences 1 --frames 1 --size 192x160 --quiet --overwrite >/dev/null
[ "$(cat "$work/foreign/notes.txt")" = keep ] && [ -s "$work/foreign/seq_000/000000.png" ] || { echo "FAIL: --overwrite"; exit 1; }
# A folder a command wrote itself is written again.
"$endoscale" synth --out "$work/data" --sequences 1 --frames 1 --size 192x160 --quiet >/dev/null
echo "no-overwrite: inputs kept, foreign folders refused"
