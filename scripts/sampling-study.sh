#!/usr/bin/env bash
# What a rig needs (docs/extract.md): the marble example's acquisition (examples/marble, 32 x 32
# points, K = 15) on variants of examples/rigs/realistic.json, measured blind (homography-fit,
# psf-fit, extract-responses with the estimated model), judged by the comparison steps
# (rig-sim camera, rig-sim responses-error). Prints a Markdown table; every case's files stay in
# OUT/<case> (a re-run redoes only what is missing).
#
#   scripts/sampling-study.sh [OUT]            (default out/sampling; about 2 minutes a case)
#
# Cases: the camera's sampling of the projector (camera pixels per projector pixel, linear
# scale 1.2 to 2.75, the most at which the whole 104 x 80 projector stays inside the 320 x 240
# camera) with the realistic lens and PSF but a sharp projector, so that the sampling is what
# varies; then, at scale 2.5, a PSF core of 2 and 3 times the realistic one; and the realistic
# rig itself (defocused projector). The example's dot patterns throughout (the whole projector,
# 16 pixels apart, two shifts): at a coarse scale they cover less of the frame.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/sampling}
BIN=${BIN:-$PWD/build/bin}
mkdir -p "$OUT"
OUT=$(realpath "$OUT")
unset MAKEFLAGS MFLAGS MAKELEVEL

# case name | scale | core sigma | halo sigma | defocus
CASES=(
  "scale-1.2|1.2|0.45|1.6|0"
  "scale-1.5|1.5|0.45|1.6|0"
  "scale-2.0|2.0|0.45|1.6|0"
  "scale-2.5|2.5|0.45|1.6|0"
  "scale-2.75|2.75|0.45|1.6|0"
  "psf-x2|2.5|0.9|2.0|0"
  "psf-x3|2.5|1.35|3.0|0"
  "realistic|2.5|0.45|1.6|0.3"
)

row() {
  local dir=$1 name=$2
  jq -r --arg name "$name" -n \
    --slurpfile r "$dir/responses.h5.json" --slurpfile c "$dir/calib/camera-error.json" \
    --slurpfile e "$dir/responses-error.json" '
    def pct: . * 1000 | round / 10;
    "| \($name) | \($r[0].stats.inversion.camera_px_per_projector_px * 100 | round / 100) | " +
    "\($c[0].psf.truth_centre_px * 100 | round / 100) | \($c[0].psf.relative_error_centre | pct)% | " +
    "\($c[0].mapping.rms_px * 1000 | round / 1000) / \($c[0].mapping.max_px * 1000 | round / 1000) | " +
    "\($e[0].error.median | pct)% / \($e[0].error.p95 | pct)% | \($e[0].error.energy_median | pct)% |"'
}

echo "| case | camera px per projector px (area) | system PSF width, px | width error | mapping RMS / max, px | responses median / p95 | energy median |"
echo "|---|---|---|---|---|---|---|"
for c in "${CASES[@]}"; do
  IFS='|' read -r name scale core halo defocus <<< "$c"
  dir=$OUT/$name
  mkdir -p "$dir"
  jq --argjson s "$scale" --argjson core "$core" --argjson halo "$halo" --argjson d "$defocus" \
    '.geometry.scale = $s | .camera.psf_sigma_px = $core |
     .camera.psf.halo_sigma_px = $halo | .projector.defocus_px = $d' \
    examples/rigs/realistic.json > "$dir/rig.json.tmp"
  cmp -s "$dir/rig.json.tmp" "$dir/rig.json" && rm "$dir/rig.json.tmp" || mv "$dir/rig.json.tmp" "$dir/rig.json"
  if ! make -s -f examples/marble/Makefile OUT="$dir" BIN="$BIN" RIG="$dir/rig.json" responses -j2 \
    > "$dir/make.log" 2>&1; then
    echo "| $name | $scale (linear) | failed: $(grep -m1 -o 'error: .*' "$dir/make.log" | cut -c8-160) | | | | |"
    continue
  fi
  row "$dir" "$name"
done
