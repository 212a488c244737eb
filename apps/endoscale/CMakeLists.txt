# The subcommands and the CLI's vocabulary (flags for the library's fields, text parsing), as a
# library of their own so that the tests can build the command table too.
add_library(endoscale_commands STATIC
            cli_vocabulary.cc pose_command.cc segment_command.cc depth_command.cc run_command.cc
            synth_command.cc eval_command.cc train_command.cc demo_command.cc)
target_link_libraries(endoscale_commands PUBLIC endoscale::train endoscale::pose endoscale::run
                      endoscale::segmentation endoscale::depth endoscale::eval endoscale::synth
                      endoscale::record endoscale::datasets endoscale::io endoscale::core CLI11::CLI11
                      nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc)
target_compile_options(endoscale_commands PRIVATE -Wall -Wextra)
add_executable(endoscale main.cc)
target_link_libraries(endoscale PRIVATE endoscale_commands)
target_compile_options(endoscale PRIVATE -Wall -Wextra)
endoscale_test(NAME apps_cli_vocabulary_test SRCS cli_vocabulary_test.cc DEPS endoscale_commands)
install(TARGETS endoscale RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(ENDOSCALE_BUILD_TESTS)
  add_test(NAME cli_help COMMAND endoscale --help)
  set_tests_properties(cli_help PROPERTIES PASS_REGULAR_EXPRESSION "pose.*demo|demo.*pose")
  add_test(NAME cli_pose_missing_mask
           COMMAND endoscale pose --mask missing.png
                   --camera ${PROJECT_SOURCE_DIR}/src/endoscale/core/testdata/opencv_camera.yaml)
  set_tests_properties(cli_pose_missing_mask PROPERTIES
                       PASS_REGULAR_EXPRESSION "endoscale pose: error: missing.png: file not found")
  add_test(NAME cli_pose_bad_calibration
           COMMAND endoscale pose --mask missing.png
                   --camera ${PROJECT_SOURCE_DIR}/src/endoscale/core/testdata/bad_negative_fx.yaml)
  set_tests_properties(cli_pose_bad_calibration PROPERTIES
                       PASS_REGULAR_EXPRESSION "camera_matrix: fx must be positive, got -3")
  # A mistyped option gets the nearest known one; every help page gives the exit codes.
  add_test(NAME cli_unknown_option_suggests
           COMMAND endoscale run --input x --camera c.yaml --output o --radius 4)
  set_tests_properties(cli_unknown_option_suggests PROPERTIES
                       PASS_REGULAR_EXPRESSION "--radius: unknown option; did you mean --radius-mm\\?")
  # train depth: a folder of no known layout is told how to train on videos; the video layout
  # without its calibration is refused before the output folder is made.
  add_test(NAME cli_train_depth_unknown_layout
           COMMAND endoscale train depth --data ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata
                   --out ${PROJECT_BINARY_DIR}/apps/endoscale/train_depth_unknown)
  set_tests_properties(cli_train_depth_unknown_layout PROPERTIES
                       PASS_REGULAR_EXPRESSION "give --layout video --calibration FILE")
  add_test(NAME cli_train_depth_video_needs_calibration
           COMMAND endoscale train depth --data ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata
                   --layout video --out ${PROJECT_BINARY_DIR}/apps/endoscale/train_depth_video)
  set_tests_properties(cli_train_depth_video_needs_calibration PROPERTIES
                       PASS_REGULAR_EXPRESSION "--calibration: the video layout needs the camera's calibration file")
  # The shaft term and the choice of best/ are refused by name where they cannot apply.
  add_test(NAME cli_train_depth_unknown_best_by
           COMMAND endoscale train depth --data ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata
                   --layout video --best-by shaft
                   --out ${PROJECT_BINARY_DIR}/apps/endoscale/train_depth_best_by)
  set_tests_properties(cli_train_depth_unknown_best_by PROPERTIES
                       PASS_REGULAR_EXPRESSION "--best-by: unknown criterion 'shaft' \\(abs_rel, abs_rel\\+shaft or metric\\)")
  add_test(NAME cli_train_depth_shaft_weight_needs_synth
           COMMAND endoscale train depth --data ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata
                   --layout video --shaft-weight 1
                   --out ${PROJECT_BINARY_DIR}/apps/endoscale/train_depth_shaft)
  set_tests_properties(cli_train_depth_shaft_weight_needs_synth PROPERTIES
                       PASS_REGULAR_EXPRESSION "--shaft-weight: must be 0 for the video layout: only synth's frames carry part labels")
  add_test(NAME cli_train_depth_anchor_needs_init
           COMMAND endoscale train depth --data ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata
                   --layout video --calibration ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata/camera_320x256.yaml
                   --anchor-weight 1
                   --out ${PROJECT_BINARY_DIR}/apps/endoscale/train_depth_anchor)
  set_tests_properties(cli_train_depth_anchor_needs_init PROPERTIES
                       PASS_REGULAR_EXPRESSION "--anchor-weight: anchors to the starting weights: it needs init_dir \\(--init\\)")
  # Training's device is checked as inference's is, by its flag's name.
  add_test(NAME cli_train_depth_unknown_device
           COMMAND endoscale train depth --data ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata
                   --layout video --calibration c.yaml --device toaster
                   --out ${PROJECT_BINARY_DIR}/apps/endoscale/train_depth_device)
  set_tests_properties(cli_train_depth_unknown_device PROPERTIES
                       PASS_REGULAR_EXPRESSION "--device: 'toaster' is not a device \\(cpu, cuda, cuda:N\\)")
  add_test(NAME cli_train_seg_unsupported_device
           COMMAND endoscale train seg --data ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata
                   --device mps --out ${PROJECT_BINARY_DIR}/apps/endoscale/train_seg_device)
  set_tests_properties(cli_train_seg_unsupported_device PROPERTIES
                       PASS_REGULAR_EXPRESSION "--device: 'mps': only cpu and cuda devices are supported")
  # train seg-adapt: the shipped lite U-Net's statistics re-estimated on a folder of frames
  # (synth's masks and depth beside them skipped); the weights it writes segment; an existing
  # output is refused.
  set(seg_adapt ${PROJECT_BINARY_DIR}/apps/endoscale/seg_adapt)
  add_test(NAME cli_train_seg_adapt
           COMMAND sh -c "rm -rf ${seg_adapt} && \
                          $<TARGET_FILE:endoscale> synth --out ${seg_adapt}/data --sequences 1 \
                            --frames 4 --size 320x256 --look surgical --quiet && \
                          $<TARGET_FILE:endoscale> train seg-adapt --input ${seg_adapt}/data/seq_000 \
                            --out ${seg_adapt}/adapted.pt --threads 1 && \
                          $<TARGET_FILE:endoscale> segment --input ${seg_adapt}/data/seq_000/000000.png \
                            --segmenter lite --weights ${seg_adapt}/adapted.pt \
                            --output ${seg_adapt}/mask.png && test -s ${seg_adapt}/mask.png && \
                          $<TARGET_FILE:endoscale> train seg-adapt --input ${seg_adapt}/data/seq_000 \
                            --out ${seg_adapt}/adapted.pt; echo rc=$?")
  set_tests_properties(cli_train_seg_adapt PROPERTIES PASS_REGULAR_EXPRESSION
                       "on 4 frames of [^;]*seq_000; wrote [^ ]*adapted.pt.*adapted.pt: exists \\(give --overwrite to replace it\\).*rc=2")
  # train depth-blend: the shipped model blended (here with itself) is a depth-only model that
  # `train depth --epochs 0` scores by validation; a weight outside [0, 1] is refused by name.
  set(depth_blend ${PROJECT_BINARY_DIR}/apps/endoscale/depth_blend)
  set(shipped_depth ${PROJECT_SOURCE_DIR}/models/monodepth2_synth)
  add_test(NAME cli_train_depth_blend
           COMMAND sh -c "rm -rf ${depth_blend} && \
                          $<TARGET_FILE:endoscale> synth --out ${depth_blend}/data --sequences 3 \
                            --frames 4 --size 320x256 --quiet && \
                          $<TARGET_FILE:endoscale> train depth-blend --from ${shipped_depth} \
                            --to ${shipped_depth} --weight 0.25 --out ${depth_blend}/blend && \
                          test ! -e ${depth_blend}/blend/pose.pth && \
                          $<TARGET_FILE:endoscale> train depth --data ${depth_blend}/data \
                            --init ${depth_blend}/blend --epochs 0 --out ${depth_blend}/val \
                            --threads 1 --quiet && test ! -e ${depth_blend}/val/best && \
                          $<TARGET_FILE:endoscale> train depth-blend --from ${shipped_depth} \
                            --to ${shipped_depth} --weight 2 --out ${depth_blend}/bad; echo rc=$?")
  set_tests_properties(cli_train_depth_blend PROPERTIES PASS_REGULAR_EXPRESSION
                       "wrote [^ ]*blend: 0.75 x [^ ]*monodepth2_synth \\+ 0.25 x [^ ]*monodepth2_synth, depth networks only[^;]*training size 320x256.*validated [^ ]*blend \\(--epochs 0: no training\\): val Abs Rel [0-9.e-]+ \\(median-scaled\\) over [0-9]+ frames, shaft against tissue [0-9.e-]+ % \\(mean size\\)[^;]*score [0-9.e-]+ \\(by --best-by abs_rel.*--weight: must be in \\[0, 1\\] \\(0: --from, 1: --to\\), got 2[^0-9.]*rc=2")
  # --best-by metric scores weights as eval scores them: `train depth --epochs 0 --best-by metric`
  # gives the metric Abs Rel that `eval --split val --precision fp32` prints for the same weights
  # (to eval's 4 decimals), with either segmenter; --metric-segmenter without it, and it outside
  # the synth layout, are refused by name.
  set(best_by_metric ${PROJECT_BINARY_DIR}/apps/endoscale/best_by_metric)
  add_test(NAME cli_train_depth_best_by_metric
           COMMAND sh -c "rm -rf ${best_by_metric} && \
                          $<TARGET_FILE:endoscale> synth --out ${best_by_metric}/data --sequences 3 \
                            --frames 4 --size 320x256 --quiet && \
                          train=$($<TARGET_FILE:endoscale> train depth --data ${best_by_metric}/data \
                            --init ${shipped_depth} --epochs 0 --best-by metric --threads 1 \
                            --out ${best_by_metric}/val --quiet | \
                            awk -F 'pipeline metric Abs Rel ' 'NF > 1 { split($2, a, \",\"); print a[1] }') && \
                          scored=$($<TARGET_FILE:endoscale> eval --dataset ${best_by_metric}/data \
                            --split val --weights ${shipped_depth} --precision fp32 \
                            --out ${best_by_metric}/eval 2>/dev/null | awk '/^metric/ { print $2 }') && \
                          echo \"train depth $train, eval $scored\" && \
                          awk -v t=$train -v e=$scored 'BEGIN { exit !(t > 0 && (t - e) ^ 2 < 1e-8) }' && \
                          echo scores-agree && \
                          lite=$($<TARGET_FILE:endoscale> train depth --data ${best_by_metric}/data \
                            --init ${shipped_depth} --epochs 0 --best-by metric --metric-segmenter lite \
                            --threads 1 --out ${best_by_metric}/val_lite --quiet | \
                            awk -F 'pipeline metric Abs Rel ' 'NF > 1 { split($2, a, \",\"); print a[1] }') && \
                          lite_eval=$($<TARGET_FILE:endoscale> eval --dataset ${best_by_metric}/data \
                            --split val --weights ${shipped_depth} --precision fp32 --segmenter lite \
                            --out ${best_by_metric}/eval_lite 2>/dev/null | awk '/^metric/ { print $2 }') && \
                          echo \"lite: train depth $lite, eval $lite_eval\" && \
                          awk -v t=$lite -v e=$lite_eval 'BEGIN { exit !(t > 0 && (t - e) ^ 2 < 1e-8) }' && \
                          echo lite-scores-agree; \
                          $<TARGET_FILE:endoscale> train depth --data ${best_by_metric}/data \
                            --metric-segmenter lite --out ${best_by_metric}/unused; \
                          $<TARGET_FILE:endoscale> train depth --data ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata \
                            --layout video --calibration ${PROJECT_SOURCE_DIR}/apps/endoscale/testdata/camera_320x256.yaml \
                            --best-by metric --out ${best_by_metric}/video; echo rc=$?")
  set_tests_properties(cli_train_depth_best_by_metric PROPERTIES PASS_REGULAR_EXPRESSION
                       "train depth 0[.][0-9]+, eval 0[.][0-9]+[^;]*scores-agree.*lite: train depth 0[.][0-9]+, eval 0[.][0-9]+[^;]*lite-scores-agree.*--metric-segmenter: applies to --best-by metric only.*--best-by: metric runs the pipeline on the validation sequences, which needs the synth layout's cameras and ground truth.*rc=2")
  add_test(NAME cli_help_gives_exit_codes COMMAND endoscale run --help)
  set_tests_properties(cli_help_gives_exit_codes PROPERTIES
                       PASS_REGULAR_EXPRESSION "Exit codes: 0 done; 1 run finished, but some frames failed")
  # A mask of another size than the calibration's: named, with the fix.
  set(pose_size ${PROJECT_BINARY_DIR}/apps/endoscale/pose_size)
  add_test(NAME cli_pose_mask_of_another_size
           COMMAND sh -c "rm -rf ${pose_size} && \
                          $<TARGET_FILE:endoscale> synth --out ${pose_size} --sequences 1 --frames 1 \
                            --size 192x160 --quiet && \
                          $<TARGET_FILE:endoscale> pose --mask ${pose_size}/seq_000/000000.mask.png \
                            --camera ${PROJECT_SOURCE_DIR}/src/endoscale/core/testdata/opencv_camera.yaml; \
                          echo rc=$?")
  set_tests_properties(cli_pose_mask_of_another_size PROPERTIES PASS_REGULAR_EXPRESSION
                       "000000.mask.png: mask: is 192x160, the calibration 1280x1024: give a calibration for this size.*rc=2")
  # `pose --no-field-stop`: a rendered frame with dark side bars painted over it (mask cleared
  # there too). By default the bars are outside the field stop, so the cylinder's image running
  # into them is no evidence against the pose; taken as full-frame, the first shaft's silhouette
  # is mostly on no tool pixels and is refused. (Seed 11's scene: that shaft crosses a bar.)
  set(pose_bars ${PROJECT_BINARY_DIR}/apps/endoscale/pose_bars)
  add_test(NAME cli_pose_no_field_stop
           COMMAND sh -c "rm -rf ${pose_bars} && \
                          $<TARGET_FILE:endoscale> synth --out ${pose_bars} --sequences 1 --frames 1 \
                            --size 320x256 --seed 11 --distortion none --quiet && \
                          cd ${pose_bars}/seq_000 && \
                          ${ENDOSCALE_PYTHON3} -c \"import cv2; i=cv2.imread('000000.png'); m=cv2.imread('000000.mask.png', 0); \
i[:, :64]=10; i[:, -64:]=10; m[:, :64]=0; m[:, -64:]=0; cv2.imwrite('bars.png', i); cv2.imwrite('bars.mask.png', m)\" && \
                          $<TARGET_FILE:endoscale> pose --mask bars.mask.png --image bars.png \
                            --camera camera.yaml --json default.json 2>/dev/null && \
                          $<TARGET_FILE:endoscale> pose --mask bars.mask.png --image bars.png \
                            --camera camera.yaml --no-field-stop --json full.json 2>/dev/null && \
                          ${ENDOSCALE_PYTHON3} -c \"import json; s=lambda f: ' '.join(i['status'] for i in json.load(open(f))['instruments']); \
print('field stop:', s('default.json'), '/ full-frame:', s('full.json'))\"")
  set_tests_properties(cli_pose_no_field_stop PROPERTIES PASS_REGULAR_EXPRESSION
                       "field stop: ok degenerate / full-frame: degenerate degenerate")
  add_test(NAME cli_pose_bad_radius
           COMMAND endoscale pose --mask missing.png --radius-mm -1
                   --camera ${PROJECT_SOURCE_DIR}/src/endoscale/core/testdata/opencv_camera.yaml)
  set_tests_properties(cli_pose_bad_radius PROPERTIES
                       PASS_REGULAR_EXPRESSION "--radius-mm: must be a positive number")

  # `depth` end to end, in fp32: the raw scale-0 disparity at the image's size equals PyTorch's.
  set(md2 ${PROJECT_BINARY_DIR}/src/endoscale/depth/monodepth2_fixture)
  add_test(NAME cli_depth_matches_pytorch
           COMMAND sh -c "$<TARGET_FILE:endoscale> depth --input ${md2}/image_480x384.png \
                            --weights ${md2}/legacy --size 480x384 --precision fp32 \
                            --output ${md2}/cli.npy && \
                          ${ENDOSCALE_PYTHON3} -c \"import numpy as n; a=n.load('${md2}/cli.npy'); \
b=n.load('${md2}/disp_480x384_scale0.npy'); assert a.shape==b.shape and abs(a-b).max()<1e-5, abs(a-b).max(); print('max diff', abs(a-b).max())\"")
  set_tests_properties(cli_depth_matches_pytorch PROPERTIES FIXTURES_REQUIRED monodepth2
                       PASS_REGULAR_EXPRESSION "max diff")
  add_test(NAME cli_depth_folder_with_fusion
           COMMAND sh -c "rm -rf ${md2}/out && mkdir -p ${md2}/in && cp ${md2}/image_*.png ${md2}/in/ && \
                          $<TARGET_FILE:endoscale> depth --input ${md2}/in --weights ${md2}/zip \
                            --fuse-size 480x384 --output-kind depth --format tiff --output ${md2}/out && \
                          test -s ${md2}/out/image_320x256.tiff && test -s ${md2}/out/image_480x384.tiff")
  set_tests_properties(cli_depth_folder_with_fusion PROPERTIES FIXTURES_REQUIRED monodepth2)
  # int8: calibrate a copy of the weights on the fixture's images, then predict with them; the
  # maps stay within 1 % of fp32's in depth on average (random weights, their own frames: 0.19 %).
  add_test(NAME cli_depth_int8_calibrated
           COMMAND sh -c "rm -rf ${md2}/int8 && mkdir -p ${md2}/int8/in && \
                          cp ${md2}/zip/encoder.pth ${md2}/zip/depth.pth ${md2}/int8/ && \
                          cp ${md2}/image_*.png ${md2}/int8/in/ && \
                          $<TARGET_FILE:endoscale> depth --input ${md2}/int8/in --weights ${md2}/int8 \
                            --calibrate-int8 --size 320x256 --fuse-size 480x384 && \
                          $<TARGET_FILE:endoscale> depth --input ${md2}/image_480x384.png \
                            --weights ${md2}/int8 --size 480x384 --precision int8 --output ${md2}/int8/q.npy && \
                          ${ENDOSCALE_PYTHON3} -c \"import numpy as n; a=1/(0.01+9.99*n.load('${md2}/int8/q.npy')); \
b=1/(0.01+9.99*n.load('${md2}/disp_480x384_scale0.npy')); r=abs(a-b)/b; assert 0 < r.mean() < 0.01, r.mean(); print('int8 mean change', r.mean())\"")
  set_tests_properties(cli_depth_int8_calibrated PROPERTIES FIXTURES_REQUIRED monodepth2
                       PASS_REGULAR_EXPRESSION "int8 mean change")
  # oneDNN held below its bf16 ISA: `auto` must not pick bf16 even where the CPU lists it (it
  # failed with an internal error on a Zen 5 EPYC).
  add_test(NAME cli_depth_auto_under_an_isa_cap
           COMMAND endoscale depth --input ${md2}/image_320x256.png --weights ${md2}/zip
                   --precision auto --output ${md2}/capped.npy)
  set_tests_properties(cli_depth_auto_under_an_isa_cap PROPERTIES FIXTURES_REQUIRED monodepth2
                       ENVIRONMENT "ONEDNN_MAX_CPU_ISA=AVX2")
  # Named bf16 under the same cap, on a CPU with bf16 instructions (found at configure time):
  # refused with the reason, where it used to fail inside oneDNN.
  if(EXISTS /proc/cpuinfo)
    file(STRINGS /proc/cpuinfo endoscale_cpu_flags REGEX "^flags" LIMIT_COUNT 1)
    if(endoscale_cpu_flags MATCHES "avx512_bf16|amx_bf16")
      add_test(NAME cli_depth_bf16_under_an_isa_cap
               COMMAND endoscale depth --input ${md2}/image_320x256.png --weights ${md2}/zip
                       --precision bf16 --output ${md2}/capped_bf16.npy)
      set_tests_properties(cli_depth_bf16_under_an_isa_cap PROPERTIES
                           FIXTURES_REQUIRED monodepth2 ENVIRONMENT "ONEDNN_MAX_CPU_ISA=AVX2"
                           PASS_REGULAR_EXPRESSION "--precision: bf16: ONEDNN_MAX_CPU_ISA=AVX2 holds oneDNN below the bf16 instructions this CPU has")
      # The CPU by its other name: "cpu:0" used to skip the check and fail inside oneDNN.
      add_test(NAME cli_depth_bf16_under_an_isa_cap_on_cpu0
               COMMAND endoscale depth --input ${md2}/image_320x256.png --weights ${md2}/zip
                       --device cpu:0 --precision bf16 --output ${md2}/capped_bf16_cpu0.npy)
      set_tests_properties(cli_depth_bf16_under_an_isa_cap_on_cpu0 PROPERTIES
                           FIXTURES_REQUIRED monodepth2 ENVIRONMENT "ONEDNN_MAX_CPU_ISA=AVX2"
                           PASS_REGULAR_EXPRESSION "--precision: bf16: ONEDNN_MAX_CPU_ISA=AVX2 holds oneDNN below")
    endif()
  endif()
  add_test(NAME cli_depth_int8_without_ranges
           COMMAND endoscale depth --input ${md2}/image_320x256.png --weights ${md2}/zip
                   --precision int8 --output x.npy)
  set_tests_properties(cli_depth_int8_without_ranges PROPERTIES FIXTURES_REQUIRED monodepth2
                       PASS_REGULAR_EXPRESSION "int8_ranges.json: file not found \\(make it with `endoscale depth --calibrate-int8`\\)")
  add_test(NAME cli_depth_bad_size
           COMMAND endoscale depth --input ${md2}/image_320x256.png --weights ${md2}/zip
                   --size 300x256 --output x.npy)
  set_tests_properties(cli_depth_bad_size PROPERTIES FIXTURES_REQUIRED monodepth2
                       PASS_REGULAR_EXPRESSION "--size: 300x256: both sides must be positive multiples of 32")
  add_test(NAME cli_depth_missing_weights
           COMMAND endoscale depth --input ${md2}/image_320x256.png --weights /nonexistent --output x.npy)
  set_tests_properties(cli_depth_missing_weights PROPERTIES FIXTURES_REQUIRED monodepth2
                       PASS_REGULAR_EXPRESSION "/nonexistent: weights not found")
endif()

if(ENDOSCALE_BUILD_TESTS)
  add_test(NAME cli_run_missing_calibration
           COMMAND endoscale run --input ${PROJECT_SOURCE_DIR}/README.md --output run_out
                   --camera missing.yaml --mask m.png --relative-depth x.tiff)
  set_tests_properties(cli_run_missing_calibration PROPERTIES
                       PASS_REGULAR_EXPRESSION "missing.yaml: ")
endif()

if(ENDOSCALE_BUILD_TESTS)
  # `segment` with LinkNet34: the scores file equals PyTorch's.
  set(unet ${PROJECT_BINARY_DIR}/src/endoscale/segmentation/ternaus_fixtures)
  add_test(NAME cli_segment_linknet34_scores
           COMMAND sh -c "$<TARGET_FILE:endoscale> segment --input ${unet}/image.png \
                            --segmenter linknet34 --weights ${unet}/linknet34_parts_legacy.pt \
                            --output ${unet}/cli_mask.png --scores ${unet}/cli_scores.npy && \
                          ${ENDOSCALE_PYTHON3} -c \"import numpy as n; a=n.load('${unet}/cli_scores.npy'); \
b=n.load('${unet}/scores_linknet34_parts.npy'); d=abs(a-b).max()/(b.max()-b.min()); assert a.shape==b.shape and d<1e-4, d; print('relative diff', d)\"")
  set_tests_properties(cli_segment_linknet34_scores PROPERTIES FIXTURES_REQUIRED ternaus
                       PASS_REGULAR_EXPRESSION "relative diff")
  # `pose --image` with a network's instrument-type head: its 7 types taken as tool / not tool
  # (the binary path), a record with a status whatever the random weights find.
  add_test(NAME cli_pose_albunet_instruments
           COMMAND endoscale pose --image ${unet}/image.png --segmenter albunet
                   --seg-weights ${unet}/albunet_deconv_instruments_zip.pt --head instruments
                   --camera ${CMAKE_CURRENT_SOURCE_DIR}/testdata/camera_320x256.yaml)
  set_tests_properties(cli_pose_albunet_instruments PROPERTIES FIXTURES_REQUIRED ternaus
                       PASS_REGULAR_EXPRESSION "\"status\": \"(ok|degenerate|no_tool)\"")
  # `segment --precision` follows the depth network's rule: auto under a oneDNN cap below bf16
  # runs in fp32, and a named bf16 there is refused with the reason (it used to be taken as is
  # and fail inside oneDNN).
  add_test(NAME cli_segment_auto_under_an_isa_cap
           COMMAND endoscale segment --input ${unet}/image.png --segmenter linknet34
                   --weights ${unet}/linknet34_parts_legacy.pt --precision auto
                   --output ${unet}/capped_mask.png)
  set_tests_properties(cli_segment_auto_under_an_isa_cap PROPERTIES FIXTURES_REQUIRED ternaus
                       ENVIRONMENT "ONEDNN_MAX_CPU_ISA=AVX2"
                       PASS_REGULAR_EXPRESSION "instrument pixels in")
  if(endoscale_cpu_flags MATCHES "avx512_bf16|amx_bf16")
    add_test(NAME cli_segment_bf16_under_an_isa_cap
             COMMAND endoscale segment --input ${unet}/image.png --segmenter linknet34
                     --weights ${unet}/linknet34_parts_legacy.pt --precision bf16
                     --output ${unet}/capped_bf16_mask.png)
    set_tests_properties(cli_segment_bf16_under_an_isa_cap PROPERTIES
                         FIXTURES_REQUIRED ternaus ENVIRONMENT "ONEDNN_MAX_CPU_ISA=AVX2"
                         PASS_REGULAR_EXPRESSION "--precision: bf16: ONEDNN_MAX_CPU_ISA=AVX2 holds oneDNN below the bf16 instructions this CPU has")
  endif()
  # `segment --no-field-stop`: a letterboxed view taken as full-frame keeps the network's labels
  # in the bars; by default nothing there is labelled.
  add_test(NAME cli_segment_no_field_stop
           COMMAND sh -c "${ENDOSCALE_PYTHON3} -c \"import cv2; i=cv2.imread('${unet}/image.png'); \
cv2.imwrite('${unet}/letterboxed.png', cv2.copyMakeBorder(i, 0, 0, 96, 96, cv2.BORDER_CONSTANT, value=(15, 15, 15)))\" && \
                          $<TARGET_FILE:endoscale> segment --input ${unet}/letterboxed.png --segmenter linknet34 \
                            --weights ${unet}/linknet34_parts_legacy.pt --output ${unet}/bars_default.png && \
                          $<TARGET_FILE:endoscale> segment --input ${unet}/letterboxed.png --segmenter linknet34 \
                            --weights ${unet}/linknet34_parts_legacy.pt --no-field-stop --output ${unet}/bars_full.png && \
                          ${ENDOSCALE_PYTHON3} -c \"import cv2; n=lambda f: int((cv2.imread(f, 0)[:, list(range(94)) + list(range(418, 512))] > 0).sum()); \
print('labelled in the bars:', n('${unet}/bars_default.png'), n('${unet}/bars_full.png'))\"")
  set_tests_properties(cli_segment_no_field_stop PROPERTIES FIXTURES_REQUIRED ternaus
                       PASS_REGULAR_EXPRESSION "labelled in the bars: 0 [1-9][0-9][0-9]")
  add_test(NAME cli_segment_color_rejects_scores
           COMMAND endoscale segment --input ${unet}/image.png --output x.png --scores s.npy)
  set_tests_properties(cli_segment_color_rejects_scores PROPERTIES FIXTURES_REQUIRED ternaus
                       PASS_REGULAR_EXPRESSION "the colour segmenter has no scores")
endif()

if(ENDOSCALE_BUILD_TESTS)
  # `synth`: a seed gives the same bytes twice (every file of the dataset), and bad options
  # are named.
  set(syn ${PROJECT_BINARY_DIR}/apps/endoscale/synth_test)
  add_test(NAME cli_synth_same_seed_same_bytes
           COMMAND sh -c "rm -rf ${syn} && \
                          $<TARGET_FILE:endoscale> synth --out ${syn}/a --sequences 2 --frames 2 --size 192x160 --seed 9 && \
                          $<TARGET_FILE:endoscale> synth --out ${syn}/b --sequences 2 --frames 2 --size 192x160 --seed 9 --threads 1 && \
                          $<TARGET_FILE:endoscale> synth --out ${syn}/c --sequences 2 --frames 2 --size 192x160 --seed 10 && \
                          diff -r ${syn}/a ${syn}/b && ! diff -q ${syn}/a/seq_000/000000.png ${syn}/c/seq_000/000000.png >/dev/null && \
                          test -s ${syn}/a/seq_001/000001.depth.tiff && test -s ${syn}/a/splits.json && echo identical")
  set_tests_properties(cli_synth_same_seed_same_bytes PROPERTIES PASS_REGULAR_EXPRESSION "identical")
  add_test(NAME cli_synth_bad_distortion
           COMMAND endoscale synth --out ${syn}/bad --distortion 0.1,x)
  set_tests_properties(cli_synth_bad_distortion PROPERTIES
                       PASS_REGULAR_EXPRESSION "--distortion: '0.1,x': expected none, random or k1,k2,p1,p2")
  add_test(NAME cli_synth_bad_hfov
           COMMAND endoscale synth --out ${syn}/bad_hfov --hfov-deg 90,60)
  set_tests_properties(cli_synth_bad_hfov PROPERTIES
                       PASS_REGULAR_EXPRESSION "--hfov-deg: 90, 60: need 10 <= min <= max")
  # No data lost: an input folder as the output, a foreign non-empty folder, --overwrite.
  add_test(NAME cli_no_overwrite
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/testdata/no_overwrite.sh $<TARGET_FILE:endoscale>
                   ${PROJECT_BINARY_DIR}/apps/endoscale/no_overwrite)
  set_tests_properties(cli_no_overwrite PROPERTIES PASS_REGULAR_EXPRESSION "no-overwrite: inputs kept")
endif()

if(ENDOSCALE_BUILD_TESTS)
  # `eval`: every metric, its std over frames, the ratios and the unknown fraction agree with an
  # independent NumPy implementation to 1e-6.
  add_test(NAME cli_eval_matches_numpy
           COMMAND ${ENDOSCALE_PYTHON3} ${PROJECT_SOURCE_DIR}/src/endoscale/eval/testdata/check_eval_metrics.py
                   $<TARGET_FILE:endoscale> ${PROJECT_BINARY_DIR}/apps/endoscale/eval_test)
  set_tests_properties(cli_eval_matches_numpy PROPERTIES PASS_REGULAR_EXPRESSION "largest relative difference")
  add_test(NAME cli_eval_nothing_matches
           COMMAND endoscale eval --pred ${PROJECT_SOURCE_DIR}/docs --gt ${PROJECT_SOURCE_DIR}/docs)
  set_tests_properties(cli_eval_nothing_matches PROPERTIES
                       PASS_REGULAR_EXPRESSION "no <name>.depth.tiff here matches one under")
endif()

if(ENDOSCALE_BUILD_TESTS)
  # synth -> run -> eval on one rendered sequence, pose errors from the records included.
  add_test(NAME cli_synth_run_eval
           COMMAND sh ${PROJECT_SOURCE_DIR}/src/endoscale/eval/testdata/synth_run_eval.sh
                   $<TARGET_FILE:endoscale> ${ENDOSCALE_PYTHON3} ${PROJECT_BINARY_DIR}/apps/endoscale/synth_run_eval)
  set_tests_properties(cli_synth_run_eval PROPERTIES PASS_REGULAR_EXPRESSION "synth-run-eval metric abs_rel")
  # The user-experience issue's MJPG case: the gross pose the colour mask gave on an MJPG video
  # (axis 14 deg off, status ok) is now solved with the right axis and scale.
  add_test(NAME cli_mjpg_weak_pose
           COMMAND ${ENDOSCALE_PYTHON3} ${PROJECT_SOURCE_DIR}/src/endoscale/run/testdata/mjpg_weak_pose.py
                   $<TARGET_FILE:endoscale> ${PROJECT_BINARY_DIR}/apps/endoscale/mjpg_weak_pose)
  set_tests_properties(cli_mjpg_weak_pose PROPERTIES PASS_REGULAR_EXPRESSION "mjpg-weak-pose: fixed")
  # The scale link alone: true labels and network-like relative maps (proportional with smooth
  # errors, or affine) on clean and distorted rendered scenes, against the issue's bounds.
  add_test(NAME cli_scale_link
           COMMAND sh ${PROJECT_SOURCE_DIR}/src/endoscale/eval/testdata/scale_link_eval.sh
                   $<TARGET_FILE:endoscale> ${ENDOSCALE_PYTHON3} ${PROJECT_BINARY_DIR}/apps/endoscale/scale_link)
  set_tests_properties(cli_scale_link PROPERTIES PASS_REGULAR_EXPRESSION "scale-link: all bounds hold")
  # The demo end to end with the shipped models (from the source tree's models/).
  # scripts/real_video_stats.py, on a rendered sequence (the real videos stay out of the
  # repository): its totals, its per-frame table and its contact sheet.
  set(rvs ${PROJECT_BINARY_DIR}/apps/endoscale/real_video_stats)
  add_test(NAME cli_real_video_stats
           COMMAND sh -c "rm -rf ${rvs} && \
                          $<TARGET_FILE:endoscale> synth --out ${rvs}/data --sequences 1 --frames 4 \
                            --size 320x256 --seed 5 --quiet && \
                          ${ENDOSCALE_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/real_video_stats.py \
                            --endoscale $<TARGET_FILE:endoscale> --input ${rvs}/data/seq_000 \
                            --camera ${rvs}/data/seq_000/camera.yaml --radius-mm 4.2 \
                            --output ${rvs}/out > /dev/null && \
                          ${ENDOSCALE_PYTHON3} -c \"import json, csv; t=json.load(open('${rvs}/out/real_stats.json')); \
rows=list(csv.DictReader(open('${rvs}/out/real_stats.csv'))); \
assert t['frames']==4 and t['frames_with_metric_depth']==4 and t['frames_with_plausible_depth']==4, t; \
assert len(rows)==4 and all(25<float(r['median_depth_mm'])<150 for r in rows), rows; \
open('${rvs}/out/contact_sheet.html').read(); print('real-video-stats ok', t['median_depth_cv'])\"")
  set_tests_properties(cli_real_video_stats PROPERTIES PASS_REGULAR_EXPRESSION "real-video-stats ok")
  # scripts/merge_synth.py: two rendered datasets linked into one that train depth reads, each
  # sequence in its split; a non-empty output and unequal sequence lengths refused.
  set(merge ${PROJECT_BINARY_DIR}/apps/endoscale/merge_synth)
  add_test(NAME cli_merge_synth
           COMMAND sh -c "rm -rf ${merge} && \
                          $<TARGET_FILE:endoscale> synth --out ${merge}/a --sequences 3 --frames 3 \
                            --size 64x64 --seed 1 --val-fraction 0.34 --test-fraction 0 --quiet && \
                          $<TARGET_FILE:endoscale> synth --out ${merge}/b --sequences 2 --frames 3 \
                            --size 64x64 --seed 2 --look surgical --max-tubes 2 --val-fraction 0 \
                            --test-fraction 0 --quiet && \
                          $<TARGET_FILE:endoscale> synth --out ${merge}/c --sequences 1 --frames 2 \
                            --size 64x64 --seed 3 --val-fraction 0 --test-fraction 0 --quiet && \
                          ${ENDOSCALE_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/merge_synth.py \
                            --out ${merge}/ab ${merge}/a ${merge}/b && \
                          ! ${ENDOSCALE_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/merge_synth.py \
                            --out ${merge}/ab ${merge}/a 2> /dev/null && \
                          ! ${ENDOSCALE_PYTHON3} ${PROJECT_SOURCE_DIR}/scripts/merge_synth.py \
                            --out ${merge}/ac ${merge}/a ${merge}/c 2> /dev/null && \
                          $<TARGET_FILE:endoscale> train depth --data ${merge}/ab --out ${merge}/run \
                            --epochs 1 --batch 2 --size 64x64 --threads 1 --quiet 2>&1 | \
                            grep -q '5 sequences (synth layout), 4 training samples' && \
                          ${ENDOSCALE_PYTHON3} -c \"import json; s=json.load(open('${merge}/ab/splits.json')); \
assert s['train']==['d0_seq_000','d0_seq_001','d1_seq_000','d1_seq_001'] and s['val']==['d0_seq_002'], s; \
print('merge-synth ok')\"")
  set_tests_properties(cli_merge_synth PROPERTIES PASS_REGULAR_EXPRESSION "merge-synth ok")
  # `run --preset paper`: the paper's two sizes, fused, as the record's settings say; an explicit
  # --fuse-size wins over the preset's.
  set(preset ${PROJECT_BINARY_DIR}/apps/endoscale/preset)
  add_test(NAME cli_run_preset_paper
           COMMAND sh -c "rm -rf ${preset} && \
                          $<TARGET_FILE:endoscale> synth --out ${preset}/data --sequences 1 --frames 2 \
                            --size 192x160 --seed 4 --quiet && \
                          $<TARGET_FILE:endoscale> run --input ${preset}/data/seq_000 --quiet \
                            --camera ${preset}/data/seq_000/camera.yaml --output ${preset}/paper --preset paper && \
                          $<TARGET_FILE:endoscale> run --input ${preset}/data/seq_000 --quiet \
                            --camera ${preset}/data/seq_000/camera.yaml --output ${preset}/own --preset paper \
                            --fuse-size 640x512 && \
                          ${ENDOSCALE_PYTHON3} -c \"import json; \
p=json.load(open('${preset}/paper/summary.json'))['settings']['depth_model']; \
o=json.load(open('${preset}/own/summary.json'))['settings']['depth_model']; \
assert (p['size'], p['fuse_size'], o['fuse_size']) == ('320x256', '480x384', '640x512'), (p, o); \
print('preset paper', p['size'], p['fuse_size'])\"")
  set_tests_properties(cli_run_preset_paper PROPERTIES PASS_REGULAR_EXPRESSION "preset paper 320x256 480x384")
  add_test(NAME cli_demo_small
           COMMAND endoscale demo --output ${PROJECT_BINARY_DIR}/apps/endoscale/demo_small
                   --frames 4 --scenes 2)
  set_tests_properties(cli_demo_small PROPERTIES
                       PASS_REGULAR_EXPRESSION "metric \\(the recovered scale\\): Abs Rel [0-9]")
  # The HTML report in Debian's chromium (installed by scripts/install-deps.sh).
  find_program(ENDOSCALE_CHROMIUM NAMES chromium chromium-browser)
  if(ENDOSCALE_CHROMIUM)
    add_test(NAME cli_eval_report_in_browser
             COMMAND sh ${PROJECT_SOURCE_DIR}/src/endoscale/eval/testdata/report_in_browser.sh
                     $<TARGET_FILE:endoscale> ${ENDOSCALE_PYTHON3} ${ENDOSCALE_CHROMIUM}
                     ${PROJECT_BINARY_DIR}/apps/endoscale/report_in_browser)
    set_tests_properties(cli_eval_report_in_browser PROPERTIES
                         PASS_REGULAR_EXPRESSION "report-in-browser: figures rendered")
  else()
    add_test(NAME cli_eval_report_in_browser
             COMMAND ${CMAKE_COMMAND} -E echo "chromium not found: run scripts/install-deps.sh")
    set_tests_properties(cli_eval_report_in_browser PROPERTIES
                         PASS_REGULAR_EXPRESSION "report-in-browser: figures rendered")
  endif()
endif()
