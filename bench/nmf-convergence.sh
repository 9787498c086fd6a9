#!/usr/bin/env bash
# How far nmf's multiplicative updates are from converged, and what the kernel floor costs
# (docs/results.md, "nmf's convergence"): for every catalogue material at its small preset
# (ground truth, one cluster), nmf with the demo's T = 8 at eps 1e-3 (the recipe's cluster
# floor) and 1e-4, stopped after 25 to 1000 iterations (tolerance 0), each from the same seed.
# Prints a Markdown table of the average relative error per response and the seconds, with
# the machine's load average before each material.
#
#   bench/nmf-convergence.sh [OUT]      (default out/nmf-convergence; about 6 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/nmf-convergence}
BIN=${BIN:-$PWD/build/bin}
TERMS=${TERMS:-8}
ITERATIONS=(25 50 100 200 400 1000)
mkdir -p "$OUT"

echo "| material | eps | $(printf '%s it. | ' "${ITERATIONS[@]}")load (1 min) |"
echo "|---|---|$(printf -- '---|%.0s' "${ITERATIONS[@]}")---|"
for material in examples/materials/*.json; do
  name=$(basename "$material" .json)
  truth=$OUT/$name-truth.h5
  [[ -e $truth ]] || "$BIN/rig-sim" truth "$material" --preset small -o "$truth" --quiet
  for eps in 0.001 0.0001; do
    load=$(cut -d' ' -f1 /proc/loadavg)
    row="| $name | $eps |"
    for it in "${ITERATIONS[@]}"; do
      m=$OUT/$name-$eps-$it.h5
      "$BIN/nmf" "$truth" --terms "$TERMS" --eps "$eps" --iterations "$it" --tolerance 0 \
        -o "$m" --overwrite --quiet
      row+=" $(jq -r '"\(.stats.relative_error_avg * 10000 | round / 10000) (\(.timing.seconds * 10 | round / 10) s)"' "$m.json") |"
    done
    echo "$row $load |"
  done
done
