#!/usr/bin/env bats
# demux and pipelines/acquire.mk MULTIPLEX=hadamard on the realistic virtual rig: the 25 grid
# offsets of a 15 x 15 checkerboard (spacing 5) captured as Hadamard-coded groups of 15, 7 and
# 3, merged linearly, demultiplexed, and on to responses.h5 as with one offset per pattern;
# then demux's refusals. The recipe runs once for the file; each test works on a copy.

load test_helper

recipe_args() {
  recipe=(-f "$TL_SOURCE_DIR/pipelines/acquire.mk" BIN="$TL_BIN" OUT=out
    RIG="$TL_SOURCE_DIR/examples/rigs/realistic.json" PROJECTOR=104x80 ROI=44,32,15,15
    DOT_ROI=0,0,104,80 DOT_SPACING=16 DOT_SHIFTS=2 SPACING=5 KERNEL=5 BLACK_CAPTURES=8
    SETTLE=0 BEYOND_ROI=nothing TRUTH=truth.h5 COMPARE=truth.h5 MULTIPLEX=hadamard GROUP=15)
}

setup_file() {
  run_recipe_once
}

setup() {
  use_file_run || return 1
  recipe_args
}

json() {
  jq -r "$2" "$1"
}

at_most() {
  /usr/bin/python3 -c "import sys; sys.exit(0 if float('$1') <= float('$2') else 1)"
}

demux_args() {
  args=(--patterns out/patterns/patterns.json --images out/hdr --black out/calib/black.h5
    --flat out/calib/flat.exr)
}

@test "MULTIPLEX=hadamard captures the codes, demultiplexes them and measures the responses" {
  # 25 mux captures (groups of 15, 7, 3), no grid capture; the dots, white and 2 x 8 black.
  [[ $(ls out/raw/mux-*.h5 | wc -l) == 25 ]] || false
  [[ $(ls out/raw/grid-*.h5 2>/dev/null | wc -l) == 0 ]] || false
  [[ $(grep -c "bin/cam-bracket" make.log) == 44 ]] || false
  [[ $(grep -c "bin/demux" make.log) == 1 ]] || false
  json out/hdr/mux-000-00.exr.json '.black_rule' | grep -qx subtract
  validate out/demux/demux.json out/responses.h5.json out/raw/mux-000-00.h5.json
  assert_whole_set out/demux/demux.json
  [[ $(json out/demux/demux.json '.stats.groups | map(.size) | join(",")') == "15,7,3" ]] || false
  [[ $(ls out/demux/grid-*[0-9].exr | wc -l) == 25 ]] || false
  # Each capture's variance, and each recovered mosaic's.
  [[ $(ls out/hdr/mux-*.var.exr | wc -l) == 25 ]] || false
  [[ $(ls out/demux/grid-*.var.exr | wc -l) == 25 ]] || false
  run sss-info out/demux/grid-0-0.var.exr
  assert_output --partial "hdr-variance/1"
  [[ $(ls out/rgb/grid-*.exr | wc -l) == 25 ]] || false
  [[ $(json out/responses.h5.json '.stats.valid') == 225 ]] || false
  # Against the truth (one offset per pattern at this size and noise: median 2.1%, p95 2.8%).
  jq -c .error out/responses-error.json >&3
  at_most "$(json out/responses-error.json '.error.median')" 0.06
  at_most "$(json out/responses-error.json '.error.p95')" 0.10
  # Against the recovered values' own noise, the negative-light check fires at under 1% of the
  # values on consistent captures.
  jq -c '.stats | del(.groups)' out/demux/demux.json >&3
  at_most "$(json out/demux/demux.json '.stats.negative_fraction')" 0.01
  # Equal capture time: as many brackets as grid offsets, each the same plan.
  [[ $(json out/raw/mux-000-00.h5.json '.exposure_s | length') == 7 ]] || false

  run make -q "${recipe[@]}"
  assert_success
}

@test "EXPOSURE_PLAN=white plans the brackets from the white and re-runs the captures" {
  fixed=$(jq -s 'map(.capture_s) | add' out/raw/mux-*.h5.json)
  run make "${recipe[@]}" EXPOSURE_PLAN=white -j2
  assert_success
  # Every capture of the sample again (25 codes, 8 blacks), the calibration kept.
  [[ $(grep -c "bin/cam-bracket" <<< "$output") == 33 ]] || false
  # A code row of 15 lights 8 of the 25 offsets: 32% of the ROI, so the mean pixel reaches half
  # the full scale of the white's ~16400 DN/s in 0.097 s: two exposures, the blacks the same.
  jq -c .plan out/raw/mux-000-00.h5.json >&3
  jq -e '(.plan.lit_fraction - 0.32 | fabs) < 1e-12' out/raw/mux-000-00.h5.json
  [[ $(jq -c .exposure_s out/raw/mux-000-00.h5.json) == "$(jq -c .exposure_s out/raw/black-1.h5.json)" ]] || false
  [[ $(jq -r '.exposure_s | length' out/raw/mux-000-00.h5.json) == 2 ]] || false
  planned=$(jq -s 'map(.capture_s) | add' out/raw/mux-*.h5.json)
  echo "capture time: fixed $fixed s, planned $planned s" >&3
  at_most "$(/usr/bin/python3 -c "print($planned * 10)")" "$fixed"
  # The price at this density (measured: median 20%, p95 27%, against 3.8% and 5.5% fixed).
  jq -c .error out/responses-error.json >&3
  at_most "$(json out/responses-error.json '.error.median')" 0.30
  at_most "$(json out/responses-error.json '.error.p95')" 0.40
  at_most "$(json out/demux/demux.json '.stats.negative_fraction')" 0.01
  run make -q "${recipe[@]}" EXPOSURE_PLAN=white
  assert_success
  run make -n "${recipe[@]}" EXPOSURE_PLAN=auto
  assert_failure
  assert_output --partial "EXPOSURE_PLAN is 'auto'; use fixed or white"
}

@test "demux is deterministic and keeps unchanged mosaics" {
  demux_args
  run demux "${args[@]}" --variance -o again
  assert_success
  for f in out/demux/grid-*.exr; do
    cmp "$f" "again/$(basename "$f")"
  done
  before=$(stat -c %Y again/grid-0-0.exr)
  sleep 1
  run demux "${args[@]}" -o again --overwrite
  assert_success
  [[ $(stat -c %Y again/grid-0-0.exr) == "$before" ]] || false
}

@test "demux refuses captures merged with the zeroing black rule" {
  id=$(ls out/hdr/mux-001-*.exr | head -1)
  raw=out/raw/$(basename "${id%.exr}").h5
  hdr-merge "$raw" --black out/calib/black.h5 --flat out/calib/flat.exr -o "$id" --overwrite --quiet
  demux_args
  run demux "${args[@]}" -o again
  assert_failure 1
  assert_output --partial "demux: error:"
  assert_output --partial "--black-rule subtract"
  assert_not_exist again/demux.json
}

@test "a missing or damaged capture fails and leaves the old output whole" {
  old=$(sha256sum out/demux/grid-0-0.exr)
  rm out/hdr/mux-002-01.exr
  demux_args
  run demux "${args[@]}" -o out/demux --overwrite
  assert_failure 1
  assert_output --partial "mux-002-01.exr"
  [[ $(sha256sum out/demux/grid-0-0.exr) == "$old" ]] || false
  assert_whole_set out/demux/demux.json
  head -c 2000 out/raw/white.h5 > out/hdr/mux-002-01.exr
  run demux "${args[@]}" -o out/demux --overwrite
  assert_failure 1
  assert_output --partial "mux-002-01.exr"
}

@test "demux refuses a set without groups, a flat it was not merged with, and bad options" {
  proj-pattern --projector 104x80 --roi 44,32,15,15 --dot-roi 0,0,104,80 --dot-spacing 16 \
    --dot-shifts 2 --spacing 5 -o plain --quiet
  run demux --patterns plain/patterns.json --images out/hdr --black out/calib/black.h5 -o x
  assert_failure 2
  assert_output --partial "not multiplexed"
  run demux --patterns out/patterns/patterns.json --images out/hdr --black out/calib/black.h5 -o x
  assert_failure 1
  assert_output --partial "no --flat was given"
  demux_args
  run demux "${args[@]}" --confidence 1.2 -o x
  assert_failure 2
  assert_output --partial "confidence"
  run demux "${args[@]}" --check-z nan -o x
  assert_failure 2
  run demux --help
  assert_success
  assert_output --partial "--check-z"
}

@test "MULTIPLEX must be none or hadamard" {
  run make -n "${recipe[@]}" MULTIPLEX=walsh
  assert_failure
  assert_output --partial "MULTIPLEX is 'walsh'; use none or hadamard"
}
