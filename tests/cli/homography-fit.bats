#!/usr/bin/env bats
# homography-fit: usage, a fit to virtual-rig captures of the dot patterns (tl-rig-capture,
# tests/support/) checked against the rig's true homography, bad input.

load test_helper

RIG="$TL_SOURCE_DIR/examples/rigs/small.json"

at_most() {
  /usr/bin/python3 -c "import sys; sys.exit(0 if float('$1') <= float('$2') else 1)"
}

dots_fixture() {
  proj-pattern --projector 256x192 --spacing 5 -o pat --quiet
  tl-rig-capture capture --rig "$RIG" --patterns pat/patterns.json -o rgb --kind dots --seed 3
}

@test "--help teaches and exits 0; --version names the tool" {
  run homography-fit --help
  assert_success
  assert_output --partial "Usage: homography-fit [OPTIONS]"
  assert_output --partial "--patterns"
  assert_output --partial "--images"
  assert_output --partial "Examples:"
  run homography-fit --version
  assert_success
  assert_output --regexp "^homography-fit \(translucent\) [0-9]+\.[0-9]+\.[0-9]+$"
}

# bats test_tags=bad-input
@test "bad arguments are usage errors (exit 2) that name the problem" {
  run homography-fit -o h.json
  assert_failure 2
  assert_output --partial "--patterns"
  proj-pattern --projector 256x192 --spacing 5 -o pat --quiet
  run homography-fit --patterns pat/patterns.json -o h.json
  assert_failure 2
  assert_output --partial "no dot captures"
  run homography-fit --patterns pat/patterns.json -o h.json nonsense
  assert_failure 2
  assert_output --partial "ID=FILE"
  run homography-fit --patterns pat/patterns.json -o h.json white=x.exr
  assert_failure 2
  assert_output --partial "not a dots pattern"
  for bad in "--bogus" "--gate 0.7" "--ransac-px x" "--min-points 2" "--lens fisheye" "--max-rms-px 0"; do
    run homography-fit --patterns pat/patterns.json --images rgb -o h.json $bad
    assert_failure 2
    assert_output --regexp "^homography-fit: error: "
  done
  assert_not_exist h.json
}

@test "captures of the dot patterns give the rig's homography within 0.1 camera pixel" {
  dots_fixture
  run homography-fit --patterns pat/patterns.json --images rgb -o h.json
  assert_success
  assert_output --regexp "^homography-fit: h.json: [0-9]+/[0-9]+ dots, RMS 0\.0[0-9]+ px"
  validate h.json
  err=$(tl-rig-capture check-homography --rig "$RIG" h.json)
  at_most "$err" 0.1
  # The comparison step (rig-sim camera) measures the same over the whole projector.
  run rig-sim camera "$RIG" --homography h.json --roi 0,0,256,192 -o e.json --quiet
  assert_success
  validate e.json
  vs=$(jq -r .mapping.rms_px e.json)
  at_most "$vs" 0.1
  /usr/bin/python3 -c "import sys; sys.exit(0 if abs($vs - $err) <= 1e-6 + 0.01 * $err else 1)"
  run rig-sim camera "$TL_SOURCE_DIR/examples/rigs/default.json" --homography h.json -o e2.json
  assert_failure 1
  assert_output --partial "compare with the rig file the captures were made with"
  assert_not_exist e2.json
  # Named captures of two patterns work too, and the run is deterministic.
  run homography-fit --patterns pat/patterns.json -o h2.json --quiet dots-0=rgb/dots-0.exr dots-2=rgb/dots-2.exr
  assert_success
  at_most "$(tl-rig-capture check-homography --rig "$RIG" h2.json)" 0.1
  cp h.json before.json
  run homography-fit --patterns pat/patterns.json --images rgb -o h.json --overwrite --quiet
  assert_success
  /usr/bin/python3 -c "import json,sys; a=json.load(open('before.json')); b=json.load(open('h.json')); sys.exit(0 if a['homography']==b['homography'] else 1)"
}

@test "an existing output needs --overwrite" {
  dots_fixture
  homography-fit --patterns pat/patterns.json --images rgb -o h.json --quiet
  run homography-fit --patterns pat/patterns.json --images rgb -o h.json
  assert_failure 2
  assert_output --partial "--overwrite"
}

# bats test_tags=bad-input
@test "missing captures, blank captures and mixed sizes are clear errors" {
  dots_fixture
  rm rgb/dots-1.exr
  run homography-fit --patterns pat/patterns.json --images rgb -o h.json
  assert_failure 1
  assert_output --partial "'dots-1'"
  assert_output --partial "does not exist"
  tl-test-fixture exr-rgb -o flat.exr --width 320 --height 240
  run homography-fit --patterns pat/patterns.json -o h.json dots-0=flat.exr
  assert_failure 1
  assert_output --partial "anchor dots"
  tl-test-fixture exr-rgb -o small.exr --width 64 --height 48
  run homography-fit --patterns pat/patterns.json -o h.json dots-0=rgb/dots-0.exr dots-2=small.exr
  assert_failure 1
  assert_output --partial "one camera"
  assert_not_exist h.json
}
