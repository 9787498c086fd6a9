#!/usr/bin/env bats
# extract-responses: usage, responses of a virtual-rig sample (tl-rig-capture, tests/support/)
# against rig-sim truth, white balance from a capture and by hand, reproducibility, bad input.

load test_helper

# One fixture for the file: a 15 x 15 checkerboard sample (K = 5) at projector (96, 64) of the
# small rig, a pattern set of spacing 5, the sample's grid captures in rgb/, the white cover's
# white and dots in cover/, and the homography fitted to those dots.
setup_file() {
  local fx="$BATS_FILE_TMPDIR/fx"
  mkdir -p "$fx" && cd "$fx" || return 1
  proj-pattern --projector 256x192 --roi 96,64,15,15 --dot-roi 0,0,256,192 --spacing 5 \
    --dot-spacing 24 -o pat --quiet
  jq '.grid = {"width": 15, "height": 15, "pixel_pitch_mm": 0.5} | .kernel_size = 5 | del(.presets)' \
    "$TL_SOURCE_DIR/examples/materials/checker4.json" > material.json
  rig-sim truth material.json --origin 96,64 -o truth.h5 --quiet
  jq '.scene.responses = "truth.h5"' "$TL_SOURCE_DIR/examples/rigs/small.json" > rig.json
  tl-rig-capture capture --rig rig.json --patterns pat/patterns.json -o cover --scene cover --kind dots
  tl-rig-capture capture --rig rig.json --patterns pat/patterns.json -o cover --scene cover --kind white
  tl-rig-capture capture --rig rig.json --patterns pat/patterns.json -o rgb --scene sample --kind grid
  homography-fit --patterns pat/patterns.json --images cover -o h.json --quiet
  rm -f ./*.json.tmp-*
}

# fixture: the shared captures, copied so that a test may break them.
fixture() {
  cp -r "$BATS_FILE_TMPDIR/fx/." .
}

# json FILE EXPR: a value of a manifest (jq syntax).
json() {
  jq -r "$2" "$1"
}

at_most() {
  /usr/bin/python3 -c "import sys; sys.exit(0 if float('$1') <= float('$2') else 1)"
}

extract() {
  extract-responses --patterns pat/patterns.json --homography h.json --images rgb "$@"
}

@test "--help teaches and exits 0; --version names the tool" {
  run extract-responses --help
  assert_success
  assert_output --partial "Usage: extract-responses [OPTIONS]"
  for opt in --patterns --homography --images --kernel-size --supersample --pixel-pitch \
    --memory-mb --white --reference --gains --psf --psf-sigma Examples:; do
    assert_output --partial -- "$opt"
  done
  run extract-responses --version
  assert_success
  assert_output --regexp "^extract-responses \(translucent\) [0-9]+\.[0-9]+\.[0-9]+$"
}

# bats test_tags=bad-input
@test "bad arguments are usage errors (exit 2) that name the problem" {
  fixture
  run extract-responses --homography h.json -o r.h5
  assert_failure 2
  assert_output --partial "--patterns"
  run extract --white cover/white.exr --gains 1,1,1 -o r.h5
  assert_failure 2
  assert_output --partial "--white and --gains"
  run extract --reference 0.8 -o r.h5
  assert_failure 2
  assert_output --partial "--reference applies with --white"
  run extract --gains 1,2 -o r.h5
  assert_failure 2
  assert_output --partial "R,G,B"
  run extract --gains 1,-2,1 -o r.h5
  assert_failure 2
  assert_output --partial "positive"
  run extract -K 4 -o r.h5
  assert_failure 2
  assert_output --partial "odd"
  for bad in "-K x" "--supersample 0" "--pixel-pitch 0" "--memory-mb 0" "--bogus" "--defocus x" \
    "--beyond-roi x"; do
    run extract $bad -o r.h5
    assert_failure 2
    assert_output --regexp "^extract-responses: error: "
  done
  assert_not_exist r.h5
}

@test "virtual-rig sample: responses.h5 and manifest, energy close to truth, white from the cover" {
  fixture
  run extract --white cover/white.exr --reference 0.8 -o r.h5
  assert_success
  assert_line "extract-responses: r.h5: 15x15 responses (K=5), 225 measured"
  # small.json samples the projector at 1.21 camera pixels per projector pixel: say so.
  assert_line --regexp "^extract-responses: warning: the camera sees 1\.2[0-9] camera pixels per projector pixel"
  validate r.h5.json
  run sss-info -q --expect responses --require /responses:float32:15,15,5,5,3 \
    --require /valid:uint8:15,15 --require /energy:float32:15,15,3 --verify r.h5
  assert_success
  [[ $(json r.h5.json '.kernel_size') == 5 ]] || false
  [[ $(json r.h5.json '.grid | join(",")') == "15,15" ]] || false
  [[ $(json r.h5.json '.roi | join(",")') == "96,64,15,15" ]] || false
  [[ $(json r.h5.json '.white_balance.source') == white ]] || false
  [[ $(json r.h5.json '.stats.valid') == 225 ]] || false
  # Every grid capture, the white, the patterns and the homography are inputs; never the truth.
  [[ $(json r.h5.json '.inputs | length') == 28 ]] || false
  ! grep -q truth.h5 r.h5.json || false
  # The comparison step. At small.json's 1.21 camera pixels per projector pixel, without the
  # blur (no --psf): the energy within a few per cent, the per-response error far above the 3%
  # target; the bounds catch regressions.
  run rig-sim responses-error r.h5 truth.h5 -o e.json
  assert_success
  assert_output --regexp "^rig-sim responses-error: e.json: relative error vs truth: median 0\.[0-9]+"
  validate e.json
  at_most "$(json e.json '.error.energy_median')" 0.05
  at_most "$(json e.json '.error.median')" 0.6
  [[ $(json e.json '.error.points') == 225 ]] || false
  run rig-sim responses-error r.h5 h.json -o e2.json
  assert_failure 1
  assert_output --partial "h.json"
  assert_not_exist e2.json
  # The cover's white, flat-fielded like the grids, reads ~1: the gains are ~the albedo.
  for c in 0 1 2; do
    g=$(json r.h5.json ".white_balance.gains[$c]")
    at_most "$g" 0.9
    at_most 0.7 "$g"
  done
}

@test "a projector defocus in psf.json is undone across points, leaving no scratch file" {
  fixture
  # Camera models by hand: the fields extract-responses reads (not whole psf-fit manifests,
  # so named .psf, out of the manifest check).
  psf() {
    jq -n --argjson d "$1" '{schema: "psf/1",
      psf: {sigma_px: 0.5, growth: 0, halo_weight: 0, halo_sigma_px: 0}, defocus_px: $d}' > "$2"
  }
  psf 0 sharp.psf
  psf 0.4 blurred.psf
  run extract --psf sharp.psf -o sharp.h5 --quiet
  assert_success
  [[ $(json sharp.h5.json '.stats.defocus.undone') == false ]] || false
  [[ $(json sharp.h5.json '.stats.defocus.spectrum_min') == 1 ]] || false
  run extract --psf blurred.psf -o undone.h5 --quiet
  assert_success
  run extract --psf blurred.psf --defocus keep -o kept.h5 --quiet
  assert_success
  [[ $(json undone.h5.json '.stats.defocus.undone') == true ]] || false
  [[ $(json kept.h5.json '.stats.defocus.undone') == false ]] || false
  # The default budget holds every row: one block, each row read once.
  [[ $(json undone.h5.json '.stats.defocus.blocks') == 1 ]] || false
  [[ $(json undone.h5.json '.stats.defocus.rows_per_output_row') == 1 ]] || false
  at_most "$(json undone.h5.json '.stats.defocus.spectrum_min')" 0.3
  # Kept, the defocus is the camera-side result itself; undone, each response's peak takes
  # back the light its neighbours' windows received.
  cmp -s kept.h5 sharp.h5 || false
  ! cmp -s undone.h5 kept.h5 || false
  run extract --psf blurred.psf --beyond-roi nothing -o nothing.h5 --quiet
  assert_success
  ! cmp -s nothing.h5 undone.h5 || false
  [[ -z $(find . -name '.*.tmp-*') ]] || false
  validate undone.h5.json
  sss-info --verify undone.h5 > /dev/null
}

@test "same inputs give the same bytes; a re-run keeps file and mtime (restat)" {
  fixture
  extract --white cover/white.exr --reference 0.8 -o a.h5 --overwrite --quiet
  extract --white cover/white.exr --reference 0.8 -o b.h5 --quiet --threads 1
  cmp a.h5 b.h5
  touch -d '2001-01-01' a.h5 a.h5.json
  extract --white cover/white.exr --reference 0.8 -o a.h5 --overwrite --quiet
  [[ $(stat -c %Y a.h5) == $(date -d '2001-01-01' +%s) ]] || false
  [[ $(stat -c %Y a.h5.json) == $(date -d '2001-01-01' +%s) ]] || false
  run extract --white cover/white.exr --reference 0.8 -o a.h5
  assert_failure 2
  assert_output --partial "--overwrite"
}

@test "gains by hand scale the responses; no white balance keeps the captures' units" {
  fixture
  extract -o one.h5 --quiet
  extract --gains 2,3,4 -o hand.h5 --quiet
  [[ $(json one.h5.json '.white_balance.source') == none ]] || false
  [[ $(json hand.h5.json '.white_balance.source') == gains ]] || false
  [[ $(json hand.h5.json '.white_balance.gains | map(tostring) | join(",")') == "2,3,4" ]] || false
  run sss-info hand.h5
  assert_output --partial "white_balance = [2,3,4]"
  run extract --gains 1 -o progress.h5 --progress
  assert_success
  assert_output --partial "100%"
  /usr/bin/python3 - <<'PY'
import json
a = json.load(open("one.h5.json"))["stats"]
b = json.load(open("hand.h5.json"))["stats"]
assert 2 * a["energy_min"] * 0.999 <= b["energy_min"], (a, b)
assert b["energy_max"] <= 4 * a["energy_max"] * 1.001, (a, b)
PY
}

# bats test_tags=bad-input
@test "missing or wrong captures, K above the spacing, an uncovered ROI are clear errors" {
  fixture
  rm rgb/grid-3-1.exr
  run extract -o r.h5
  assert_failure 1
  assert_output --partial "'rgb/grid-3-1.exr', does not exist"
  tl-test-fixture exr-rgb -o rgb/grid-3-1.exr --width 64 --height 48
  run extract -o r.h5
  assert_failure 1
  assert_output --partial "'grid-3-1' is 64x48"
  cp rgb/grid-0-0.exr rgb/grid-3-1.exr
  run extract -K 7 -o r.h5
  assert_failure 1
  assert_output --partial "larger than the grid spacing 5"
  assert_output --partial "--kernel-size 5"
  jq '.patterns |= map(select(.id != "grid-2-2"))' pat/patterns.json > pat/cut.json
  run extract-responses --patterns pat/cut.json --homography h.json --images rgb -o r.h5
  assert_failure 1
  assert_output --partial "do not cover the ROI"
  run extract --white missing.exr -o r.h5
  assert_failure 1
  assert_output --partial "missing.exr"
  run extract --psf h.json -o r.h5
  assert_failure 1
  assert_output --partial "h.json"
  assert_not_exist r.h5
  assert_not_exist r.h5.json
  run bash -c "ls -a | grep -c tmp-"
  assert_output 0
}
