#!/usr/bin/env bash
# nmf's two schemes side by side (docs/nmf.md, "Coordinate descent"): for every catalogue
# material at its small preset (ground truth, one cluster, T = 8, eps 1e-4, tolerance 0, the
# same seed), Peers' multiplicative updates for 1000 iterations, then coordinate descent until
# its weighted error E (the objective both minimise, summed over the channels) is at or below
# the multiplicative one's after 1000: the iterations that takes, read off its error history,
# and the seconds of an nmf run stopped there. The ratio is of whole nmf runs (load and final
# error pass included), measured one after the other in this run. Also each scheme's average
# relative error per response at those points, and coordinate descent's after 50, 100 (the
# default) and 200 iterations. The machine's load average (1 minute) before each material.
#
#   bench/nmf-schemes.sh [OUT]      (default out/nmf-schemes; about 2 minutes on 2 cores)
#   PRESET=paper MATERIALS=marble TERMS=16 CD_ITERATIONS=100 STOPS= bench/nmf-schemes.sh
#                                   (Peers' marble at the paper preset: about 15 minutes)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/nmf-schemes}
BIN=${BIN:-$PWD/build/bin}
TERMS=${TERMS:-8}
PRESET=${PRESET:-small}
MATERIALS=${MATERIALS:-$(cd examples/materials && ls *.json | sed 's/\.json$//')}
STOPS=${STOPS-50 100}  # coordinate descent's extra stops (empty: none)
MU_ITERATIONS=${MU_ITERATIONS:-1000}
CD_ITERATIONS=${CD_ITERATIONS:-200}
mkdir -p "$OUT"

# The weighted error after each iteration, summed over the channels: "iteration error" lines.
history() {
  h5dump -d /error_history -m '%.17g' -y -w 0 "$1" |
    awk '!done && /DATA \{/ { on = 1; next } on && /\}/ { on = 0; done = 1 }
         on { gsub(/,/, " "); for (i = 1; i <= NF; ++i) v[n++] = $i }
         END { for (i = 0; i + 2 < n; i += 3) printf "%d %.17g\n", i / 3 + 1, v[i] + v[i + 1] + v[i + 2] }'
}

run() {  # scheme iterations output
  rm -f "$3" "$3.json"
  "$BIN/nmf" "$truth" --terms "$TERMS" --eps 1e-4 --scheme "$1" --iterations "$2" --tolerance 0 \
    -o "$3" --quiet
}

field() { jq -r "$1" "$2.json"; }
round() { awk -v v="$1" -v d="$2" 'BEGIN { printf "%.*g", d, v }'; }

echo "| material ($PRESET, T = $TERMS) | mu: E after $MU_ITERATIONS | mu: avg rel. error | mu: s | cd: it. to that E | cd: s | speed-up | cd: avg rel. error there $(for s in $STOPS; do printf '| cd %s it. ' "$s"; done)| cd $CD_ITERATIONS it. | load (1 min) |"
echo "|---|---|---|---|---|---|---|---|$(for s in $STOPS; do printf -- '---|'; done)---|---|"
for name in $MATERIALS; do
  truth=$OUT/$name-$PRESET-truth.h5
  [[ -e $truth ]] ||
    "$BIN/rig-sim" truth "examples/materials/$name.json" --preset "$PRESET" -o "$truth" --quiet
  load=$(cut -d' ' -f1 /proc/loadavg)
  mu=$OUT/$name-$PRESET-mu.h5
  run mu "$MU_ITERATIONS" "$mu"
  target=$(history "$mu" | tail -1 | cut -d' ' -f2)
  long=$OUT/$name-$PRESET-cd-long.h5
  run cd "$CD_ITERATIONS" "$long"
  need=$(history "$long" | awk -v t="$target" '!n && $2 <= t { n = $1 } END { print n }')
  stops=""
  for stop in $STOPS; do
    run cd "$stop" "$OUT/$name-$PRESET-cd-$stop.h5"
    stops+="$(round "$(field .stats.relative_error_avg "$OUT/$name-$PRESET-cd-$stop.h5")" 4) | "
  done
  if [[ -n $need ]]; then
    cd=$OUT/$name-$PRESET-cd-$need.h5
    run cd "$need" "$cd"
    cd_s=$(field .timing.seconds "$cd")
    ratio=$(awk -v a="$(field .timing.seconds "$mu")" -v b="$cd_s" 'BEGIN { printf "%.1fx", a / b }')
    cells="$need | $(round "$cd_s" 3) | $ratio | $(round "$(field .stats.relative_error_avg "$cd")" 4)"
  else
    cells="not within $CD_ITERATIONS | - | - | -"
  fi
  echo "| $name | $(round "$target" 4) | $(round "$(field .stats.relative_error_avg "$mu")" 4) |" \
    "$(round "$(field .timing.seconds "$mu")" 3) | $cells |" \
    "$stops$(round "$(field .stats.relative_error_avg "$long")" 4) | $load |"
done
