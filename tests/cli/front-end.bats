#!/usr/bin/env bats
# The acquisition front end end to end on the virtual rig: cam-bracket -> black-level ->
# hdr-merge (black rule, flat field) -> demosaic, against the rig's noise-free truth
# (tl-rig-truth; lib/hdr/front_end_test.cpp has the tolerances and the statistics behind them).

load test_helper

rigs="$TL_SOURCE_DIR/examples/rigs"
materials="$TL_SOURCE_DIR/examples/materials"

# The small rig with a 12-bit ADC: with 10 bits, shot noise alone puts the flat-fielded
# median near 1.1% (lib/hdr/front_end_test.cpp).
make_rig() {
  sed 's/"bit_depth": 10/"bit_depth": 12/' "$rigs/small.json" > rig.json
  grep -q '"bit_depth": 12' rig.json
}

# capture SCENE PATTERN OUT [ARGS...]: one bracket; the sample's faint light gets up to 16 s.
capture() {
  local scene=$1 pattern=$2 out=$3 longest=2
  shift 3
  [[ $scene == sample ]] && longest=16
  cam-bracket --rig rig.json --patterns p/patterns.json --pattern "$pattern" --scene "$scene" \
    --truth truth.h5 --settle 0 --longest "$longest" -o "$out" -q "$@"
}

# truth SCENE PATTERN DIR: the rig's noise-free truth, DIR/{signal,flat-fielded-mosaic,
# flat-fielded}.exr.
truth() {
  tl-rig-truth render --rig rig.json --patterns p/patterns.json --pattern "$2" \
    --scene "$1" --truth truth.h5 --what signal flat-fielded-mosaic flat-fielded -o "$3"
}

# below_one_percent "median=... p95=... pixels=...": the median is below 1% and enough
# pixels were compared.
below_one_percent() {
  echo "$1" | awk '{ split($1, m, "="); split($3, n, "=");
    exit !(m[2] < 0.01 && n[2] > 90) }'
}

@test "virtual rig: cam-bracket -> hdr-merge -> demosaic recovers the rig's radiance within 1% (median)" {
  make_rig
  proj-pattern --projector 256x192 --spacing 21 -o p -q
  rig-sim truth "$materials/checker4.json" --origin 112,80 -o truth.h5 -q
  mkdir -p raw calib hdr rgb
  for scene in cover sample; do
    for i in 0 1 2; do capture "$scene" black "raw/black-$scene-$i.h5" --capture "$i"; done
    black-level raw/black-"$scene"-*.h5 -o "calib/black-$scene.h5" -q
  done
  capture cover white raw/flat.h5
  hdr-merge raw/flat.h5 --black calib/black-cover.h5 -o hdr/flat.exr -q
  for scene in cover sample; do
    for pattern in white grid-03-04; do
      id="$pattern-$scene"
      capture "$scene" "$pattern" "raw/$id.h5" --capture 1  # not the flat's noise
      # The mosaic after the black rule, then flat-fielded and demosaiced.
      hdr-merge "raw/$id.h5" --black "calib/black-$scene.h5" -o "hdr/$id-black.exr" -q
      hdr-merge "raw/$id.h5" --black "calib/black-$scene.h5" --flat hdr/flat.exr -o "hdr/$id.exr" -q
      demosaic "hdr/$id.exr" -o "rgb/$id.exr" -q
      truth "$scene" "$pattern" "want/$id"

      run tl-rig-truth compare "hdr/$id-black.exr" "want/$id/signal.exr"
      assert_success
      echo "merge, black ($id): $output" >&3
      below_one_percent "$output"
      run tl-rig-truth compare "hdr/$id.exr" "want/$id/flat-fielded-mosaic.exr"
      assert_success
      echo "flat-fielded ($id): $output" >&3
      below_one_percent "$output"
      # Malvar is exact only where the truth is locally smooth: white is compared where it
      # reproduces the truth itself within 0.3%; on the grid's one-pixel dots its
      # interpolation error (17% median) would dominate, so those are compared on the
      # mosaic sites.
      where=(--smooth 0.003)
      [[ $pattern == white ]] || where=(--sites)
      run tl-rig-truth compare "rgb/$id.exr" "want/$id/flat-fielded.exr" --border 2 "${where[@]}"
      assert_success
      echo "demosaic, ${where[0]#--} ($id): $output" >&3
      below_one_percent "$output"
    done
  done
}
