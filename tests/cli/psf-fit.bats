#!/usr/bin/env bats
# psf-fit and the blind calibration on the realistic virtual rig (lens distortion, a PSF with a
# halo that widens towards the corners, a defocused projector): calibrate.mk with nothing from
# the rig file but for cam-bracket, checked by the comparison step (rig-sim camera) against the
# issue's targets; then psf-fit's usage and bad input.

load test_helper

at_most() {
  /usr/bin/python3 -c "import sys; sys.exit(0 if float('$1') <= float('$2') else 1)"
}

setup_file() {
  unset MAKEFLAGS MFLAGS MAKELEVEL
  mkdir -p "$BATS_FILE_TMPDIR/run" && cd "$BATS_FILE_TMPDIR/run" || return 1
  # A sample is only needed for acquire.mk; the calibration sees the white cover.
  make -f "$TL_SOURCE_DIR/pipelines/calibrate.mk" BIN="$TL_BIN" OUT=out \
    RIG="$TL_SOURCE_DIR/examples/rigs/realistic.json" PROJECTOR=104x80 ROI=36,24,32,32 \
    DOT_ROI=0,0,104,80 DOT_SPACING=16 DOT_SHIFTS=2 SPACING=15 BLACK_CAPTURES=4 SETTLE=0 \
    TRUTH=unused.h5 -j2 > make.log 2>&1 || { cat make.log; return 1; }
}

setup() {
  cd "$BATS_FILE_TMPDIR/run" || return 1
}

@test "realistic rig, measured blind: mapping and blur within the targets" {
  validate out/calib/homography.json out/calib/psf.json out/calib/camera-error.json
  # No measurement step was handed the rig file: only cam-bracket and the comparison read it.
  ! grep -v -e 'bin/cam-bracket' -e 'bin/rig-sim camera' make.log | grep -q 'realistic.json' || false
  e=out/calib/camera-error.json
  rms=$(jq -r .mapping.rms_px $e) max=$(jq -r .mapping.max_px $e)
  wc=$(jq -r '.psf.relative_error_centre | fabs' $e) wk=$(jq -r '.psf.relative_error_corner | fabs' $e)
  echo "mapping RMS $rms max $max px; PSF width error $wc (centre) $wk (corners)" >&3
  at_most "$rms" 0.05
  at_most "$max" 0.2
  at_most "$wc" 0.05
  at_most "$wk" 0.05
  [[ $(jq -r .stats.lens out/calib/homography.json) == brown ]] || false
  [[ $(jq -r .schema out/calib/homography.json) == homography/2 ]] || false
}

@test "a pinhole fit of the distorted rig misses by a pixel or more, and its residual shows it" {
  cp -a out/. mine
  run homography-fit --patterns mine/patterns/patterns.json --images mine/rgb --lens none \
    --ransac-px 20 -o pin.json --quiet
  assert_success
  /usr/bin/python3 -c "import sys; sys.exit(0 if $(jq .stats.rms_px pin.json) > 5 * $(jq .stats.rms_px mine/calib/homography.json) else 1)"
  rig-sim camera "$TL_SOURCE_DIR/examples/rigs/realistic.json" --homography pin.json --roi 0,0,104,80 \
    -o pin-error.json --quiet
  rig-sim camera "$TL_SOURCE_DIR/examples/rigs/realistic.json" --homography mine/calib/homography.json \
    --roi 0,0,104,80 -o lens-error.json --quiet
  pin=$(jq -r .mapping.rms_px pin-error.json) lens=$(jq -r .mapping.rms_px lens-error.json)
  echo "whole projector: pinhole RMS $pin px, with the lens $lens px" >&3
  /usr/bin/python3 -c "import sys; sys.exit(0 if $pin > 5 * $lens else 1)"
}

# bats test_tags=bad-input
@test "--help teaches and exits 0; bad arguments are usage errors" {
  run psf-fit --help
  assert_success
  assert_output --partial "Usage: psf-fit [OPTIONS]"
  assert_output --partial "--homography"
  assert_output --partial "Examples:"
  run psf-fit --patterns out/patterns/patterns.json --homography out/calib/homography.json -o p.json
  assert_failure 2
  assert_output --partial "no dot captures"
  run psf-fit --patterns out/patterns/patterns.json --homography out/calib/homography.json -o p.json white=x.exr
  assert_failure 2
  assert_output --partial "not a dots pattern"
  for bad in "--max-dots 2" "--max-residual x" "--bogus"; do
    run psf-fit --patterns out/patterns/patterns.json --homography out/calib/homography.json --images out/hdr \
      -o p.json $bad
    assert_failure 2
    assert_output --regexp "^psf-fit: error: "
  done
  assert_not_exist p.json
}

# fit_dots0 FILE: psf-fit with FILE as the capture of dots-0 alone.
fit_dots0() {
  run psf-fit --patterns out/patterns/patterns.json --homography out/calib/homography.json -o p.json \
    "dots-0=$1"
}

# bats test_tags=bad-input
@test "demosaiced, blank, missing and foreign captures are clear errors, with no output" {
  fit_dots0 out/rgb/dots-0.exr
  assert_failure 1
  assert_output --partial "HDR mosaic (one channel)"
  # A smooth ramp where the dots should be: the model cannot describe it.
  tl-test-fixture exr-mosaic -o ramp.exr --width 320 --height 240 --cfa RGGB
  fit_dots0 ramp.exr
  assert_failure 1
  assert_output --partial "residual"
  fit_dots0 nowhere.exr
  assert_failure 1
  assert_output --partial "does not exist"
  tl-test-fixture exr-mosaic -o small.exr --width 64 --height 48 --cfa RGGB
  fit_dots0 small.exr
  assert_failure 1
  assert_output --partial "same camera"
  # Another pattern's capture: its dots lie elsewhere than the mapping puts dots-0's.
  fit_dots0 out/hdr/dots-1.exr
  assert_failure 1
  assert_output --partial "residual"
  assert_not_exist p.json
}

@test "the fit is deterministic and extract-responses takes it" {
  run psf-fit --patterns out/patterns/patterns.json --homography out/calib/homography.json --images out/hdr \
    -o again.json --quiet
  assert_success
  [[ "$(jq -c '[.psf, .defocus_px]' again.json)" == "$(jq -c '[.psf, .defocus_px]' out/calib/psf.json)" ]] || false
  run extract-responses --patterns out/patterns/patterns.json --homography out/calib/homography.json \
    --psf out/calib/psf.json --psf-sigma 0.5 --images out/rgb -o r.h5
  assert_failure 2
  assert_output --partial "--psf and --psf-sigma"
}
