#!/usr/bin/env bash
# How far knmf is from converged after a budget of sweeps (docs/knmf.md, "Convergence"): one
# material's ground truth, nmf at T terms (the comparison's storage), then knmf --match it
# stopped after each of ITERATIONS sweeps (tolerance 0, each from the same seed and start),
# every model scored by sss-eval on the metric pair of docs/results.md (average relative error
# per response, mean relighting error under its five projections). Prints a Markdown table with
# the weighted error knmf minimises, the seconds per sweep and the machine's load average
# before each run.
#
#   bench/knmf-convergence.sh [OUT]     (default out/knmf-convergence)
#   MATERIAL=... PRESET=paper TERMS=16 ITERATIONS="25 50 100 200" bench/knmf-convergence.sh
# At the paper preset a sweep takes seconds (docs/knmf.md): the default list takes about an
# hour on 2 cores; PRESET=small takes minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/knmf-convergence}
BIN=${BIN:-$PWD/build/bin}
MATERIAL=${MATERIAL:-examples/materials/marble.json}
PRESET=${PRESET:-paper}
TERMS=${TERMS:-16}
read -r -a ITERATIONS <<< "${ITERATIONS:-25 50 100 200 400}"
PROJECTION=natural=examples/projections/astronaut.png
mkdir -p "$OUT"
name=$(basename "$MATERIAL" .json)-$PRESET
truth=$OUT/$name-truth.h5
[[ -e $truth ]] || "$BIN/rig-sim" truth "$MATERIAL" --preset "$PRESET" -o "$truth" --quiet

score() {  # model -> "avg rel. error | relight mean"
  "$BIN/sss-eval" "$1" "$truth" -o "${1%.h5}-errors.exr" --projection "$PROJECTION" \
    --json "${1%.h5}.eval.json" --overwrite --quiet
  jq -r '"\(.relative_error.avg * 1e5 | round / 1e5) | \(.relighting.mean * 1e6 | round / 1e6)"' \
    "${1%.h5}.eval.json"
}

nmf=$OUT/$name-nmf-T$TERMS.h5
[[ -e $nmf ]] || "$BIN/nmf" "$truth" --terms "$TERMS" -o "$nmf" --quiet
echo "| model | sweeps | weighted error | avg rel. error | relight mean | s/sweep | load (1 min) |"
echo "|---|---|---|---|---|---|---|"
echo "| nmf, T = $TERMS | $(jq -r .stats.iterations "$nmf.json") | | $(score "$nmf") | | |"
for it in "${ITERATIONS[@]}"; do
  load=$(cut -d' ' -f1 /proc/loadavg)
  m=$OUT/$name-knmf-$it.h5
  "$BIN/knmf" "$truth" --match "$nmf" --iterations "$it" --tolerance 0 -o "$m" --overwrite --quiet
  row="| knmf, T = $(jq -r .terms "$m.json") | $it"
  row+=" | $(jq -r '.stats.final_error | add * 1e4 | round / 1e4' "$m.json") | $(score "$m")"
  row+=" | $(jq -r '.timing.seconds_per_iteration * 100 | round / 100' "$m.json") | $load |"
  echo "$row"
done
