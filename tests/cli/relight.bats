#!/usr/bin/env bats
# relight: responses or a model under a projected image; measured against modelled appearance.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"

# stat EXPR [FILE]: a Python expression over the stats s of a manifest (default lo.exr.json).
stat() {
  /usr/bin/python3 -c "import json, sys; s = json.load(open(sys.argv[2]))['stats']; print($1)" \
    "$1" "${2:-lo.exr.json}"
}

# The sample: checker4's 32x32 grid at projector pixel (8, 4) of a 64x48 projector, and a
# pattern set for it whose dot patterns serve as projected textures.
sample() {
  rig-sim truth "$materials/checker4.json" --origin 8,4 -o t.h5 -q
  proj-pattern --projector 64x48 --roi 8,4,32,32 --spacing 4 --dot-radius 2 --dot-spacing 11 --dot-roi 0,0,64,48 \
    --dot-shifts 1 -o pat -q
}

# bats test_tags=bad-input
@test "usage: --help and --version exit 0, bad arguments exit 2" {
  run relight --help
  assert_success
  assert_output --partial "--compare"
  run relight --version
  assert_success
  assert_output --regexp "relight \(translucent\) [0-9.]+"
  run relight t.h5 -o lo.exr
  assert_failure 2
  assert_output --partial "image is required"
  run relight t.h5 i.png
  assert_failure 2
  assert_output --partial "--output is required"
  run relight t.h5 i.png -o lo.exr --fit stretch
  assert_failure 2
  assert_output --partial "--fit must be 'crop' or 'resize'"
  run relight t.h5 i.png -o lo.exr --png gamma
  assert_failure 2
}

@test "responses under white: each exit point gathers its neighbours' light; valid manifest" {
  sample
  run relight t.h5 pat/white.png -o lo.exr --preview lo.png
  assert_success
  validate lo.exr.json
  assert_exist lo.png
  run sss-info lo.exr
  assert_output --partial "size: 32x32"
  # White light of 1 on all 1024 points; what leaves is below what entered and above 0.
  [ "$(stat 's["light_sum"]')" = "[1024.0, 1024.0, 1024.0]" ]
  run stat 'all(0 < v < 1024 for v in s["radiance_sum"])'
  assert_output True
  # Against itself: zero error.
  run relight t.h5 pat/white.png -o again.exr --compare lo.exr
  assert_success
  assert_output --partial "relative error 0 (RMSE 0) against lo.exr"
}

@test "a model relit against its responses relit: error consistent with its evaluation" {
  sample
  cluster t.h5 --clusters 2 -o c.h5 -q
  nmf t.h5 --clusters c.h5 -o m.h5 --terms 8 --iterations 30 -q
  sss-eval m.h5 t.h5 -o errors.exr --json eval.json -q
  relight t.h5 pat/white.png -o measured-white.exr -q
  relight m.h5 pat/white.png -o white.exr --compare measured-white.exr -q
  relight t.h5 pat/dots-0.png -o measured.exr -q
  run relight m.h5 pat/dots-0.png -o lo.exr --compare measured.exr
  assert_success
  assert_output --partial "relative error"
  # Summed over many lit points the per-response errors partly cancel: under white light the
  # image's error is at most the evaluation's average per response; under sparse dots, where
  # few responses overlap, at most its maximum. Both above 0: the model is not exact.
  run /usr/bin/python3 -c "
import json
e = json.load(open('eval.json'))['relative_error']
white = json.load(open('white.exr.json'))['stats']['compare']['relative_error']
dots = json.load(open('lo.exr.json'))['stats']['compare']['relative_error']
print(e, white, dots)
assert 0 < white <= e['avg'], (white, e)
assert 0 < dots <= e['max'], (dots, e)"
  assert_success
  [ "$(/usr/bin/python3 -c "import json; print(json.load(open('lo.exr.json'))['method'])")" = nmf ]
}

@test "crop or resize onto the grid; deterministic for any thread count" {
  sample
  relight t.h5 pat/white.png -o a.exr -q
  relight t.h5 pat/white.png -o b.exr -q --threads 1
  cmp a.exr b.exr
  # The 32x32 result, an EXR of the grid's own size, projected by resizing: white light of 1
  # scaled by the albedo; it does not contain the ROI at (8, 4) as a projector image.
  run relight t.h5 a.exr -o c.exr
  assert_failure 1
  assert_output --partial "the 32x32 image does not contain the sample's ROI 8,4,32,32"
  assert_not_exist c.exr
  run relight t.h5 a.exr --fit resize -o c.exr
  assert_success
  # PNGs read as linear values: white is 1 either way.
  relight t.h5 pat/white.png --png linear -o d.exr -q
  cmp a.exr d.exr
}

# bats test_tags=bad-input
@test "errors: truncated model, unreadable image, mismatched comparison, existing output" {
  sample
  head -c 1000000 t.h5 > cut.h5
  run relight cut.h5 pat/white.png -o lo.exr
  assert_failure 1
  assert_output --partial "truncated"
  assert_not_exist lo.exr
  echo "not an image" > bad.png
  run relight t.h5 bad.png -o lo.exr
  assert_failure 1
  assert_output --partial "cannot read 'bad.png' as an image"
  run relight t.h5 pat/patterns.json -o lo.exr
  assert_failure 1
  assert_output --partial "is neither .png nor .exr"
  sss-eval t.h5 t.h5 -o errors.exr -q
  run relight t.h5 pat/white.png -o lo.exr --compare errors.exr
  assert_failure 1
  assert_output --partial "cannot compare a 32x32 image of 3 channels with a 32x32 image of 1"
  assert_not_exist lo.exr
  relight t.h5 pat/white.png -o lo.exr -q
  run relight t.h5 pat/white.png -o lo.exr
  assert_failure 2
  assert_output --partial "exists; pass --overwrite"
}

@test "killed at any moment (SIGKILL in a loop): the image and preview whole; a complete run agrees with its manifest" {
  sample
  for image in white dots-0; do
    relight t.h5 "pat/$image.png" -o lo.exr --preview lo.png --overwrite -q
    mkdir "$image-run"
    cp lo.exr lo.png "$image-run/"
  done
  write() {
    exec relight t.h5 "pat/$( (( $1 % 2 )) && echo dots-0 || echo white).png" -o lo.exr --preview lo.png \
      --overwrite -q
  }
  sigkill_loop 20 300 "assert_each_whole white-run dots-0-run lo.exr lo.png" write
  relight t.h5 pat/white.png -o lo.exr --preview lo.png --overwrite -q
  assert_recorded_hashes lo.exr.json
  assert_no_temporaries -maxdepth 1
  # A writer killed while staging the manifest: the next run, whose manifest is unchanged and so
  # not rewritten, sweeps the temporary all the same.
  dead=$(sh -c 'echo $$')
  touch ".lo.exr.json.tmp-$dead-abcdefgh" ".lo.png.tmp-$dead-abcdefgh"
  relight t.h5 pat/white.png -o lo.exr --preview lo.png --overwrite -q
  assert_no_temporaries -maxdepth 1
}
