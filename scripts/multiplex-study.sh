#!/usr/bin/env bash
# Multiplexed capture against one offset per pattern (docs/multiplex.md): the acquisition of
# pipelines/sim.mk (calibration, captures, hdr-merge, demux when multiplexed, demosaic,
# extract-responses with the estimated camera model) for each material, rig, code and grid
# bracket, judged by rig-sim responses-error against the truth. The capture time is what the
# rig spent (cam-bracket's capture_s: settle, exposures, readouts) on the grid captures.
# Writes OUT/study.json; scripts/multiplex-study.py turns it into docs/multiplex.md.
#
#   scripts/multiplex-study.sh [OUT] [JOBS]   (default out/multiplex, 2; about 50 minutes on 2 cores)
#
# Every case's files stay in OUT/<case>; a re-run redoes only what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
OUT=${1:-out/multiplex}
JOBS=${2:-2}
BIN=${BIN:-$PWD/build/bin}
mkdir -p "$OUT"
OUT=$(realpath "$OUT")
unset MAKEFLAGS MFLAGS MAKELEVEL

# The sensor (docs/rig.md): the example rigs' 10-bit camera, read noise 0.8 DN = 12.8 e-,
# 16 e-/DN, full well at the ADC's clip (15.9 ke-), plus a dark current of 5 e-/s: an assumed
# uncooled figure, not a datasheet's.
DARK=5
for rig in small fine; do
  jq --argjson d "$DARK" '.camera.dark_current_e_s = $d' "examples/rigs/$rig.json" > "$OUT/rig-$rig.json"
done

# rig | projector | ROI (the 32 x 32 preset grid) | dot ROI | dot spacing | dot shifts
declare -A RIGS=(
  [small]="256x192|112,80,32,32|0,0,256,192|32|4"
  [fine]="104x80|36,24,32,32|0,0,104,80|16|2"
)
# case: multiplex | group | longest grid exposure (s; the bracket doubles from 1/30 s) | plan
# (fixed: that bracket; white: EXPOSURE_PLAN=white, its longest at most that, FILL 0.5)
CASES=(
  "none|15|2|fixed"
  "none|15|0.5|fixed"
  "none|15|0.134|fixed"
  "hadamard|15|2|fixed"
  "hadamard|15|0.5|fixed"
  "hadamard|15|0.134|fixed"
  "hadamard|3|2|fixed"
  "hadamard|15|2|white"
  "hadamard|3|2|white"
)

run_case() {
  local material=$1 rig=$2 mode=$3 group=$4 longest=$5 plan=$6
  IFS='|' read -r projector roi dot_roi dot_spacing dot_shifts <<< "${RIGS[$rig]}"
  local name="$material-$rig-$mode-$group-$longest"
  [[ $plan == fixed ]] || name+="-$plan"
  make -s -f "$ROOT/pipelines/sim.mk" OUT="$OUT/$name" BIN="$BIN" \
    MATERIAL="$ROOT/examples/materials/$material.json" PRESET=small RIG="$OUT/rig-$rig.json" \
    PROJECTOR="$projector" ROI="$roi" DOT_ROI="$dot_roi" DOT_SPACING="$dot_spacing" \
    DOT_SHIFTS="$dot_shifts" SPACING=15 KERNEL=15 BLACK_CAPTURES=16 SETTLE=0.1 \
    MULTIPLEX="$mode" GROUP="$group" GRID_LONGEST="$longest" EXPOSURE_PLAN="$plan" FILL=0.5 \
    "$OUT/$name/responses-error.json" > "$OUT/$name.log" 2>&1 \
    || { echo "multiplex-study: error: case $name failed; see $OUT/$name.log" >&2; return 1; }
  echo "$name"
}
export -f run_case
export ROOT OUT BIN
export RIGS_SMALL="${RIGS[small]}" RIGS_FINE="${RIGS[fine]}"

list=()
for material in marble checker4; do
  for rig in small fine; do
    for c in "${CASES[@]}"; do
      IFS='|' read -r mode group longest plan <<< "$c"
      list+=("$material $rig $mode $group $longest $plan")
    done
  done
done
# declare -A does not cross into xargs' shells: pass the rig table by name.
printf '%s\n' "${list[@]}" | xargs -P "$JOBS" -L 1 bash -c '
  declare -A RIGS=([small]="$RIGS_SMALL" [fine]="$RIGS_FINE"); run_case "$@"' _

# The figures of every case: errors against the truth, the grid captures' rig time and count,
# the demux check, the load the run saw.
/usr/bin/python3 - "$OUT" "${list[@]}" <<'PY'
import glob, json, os, sys
out, cases = sys.argv[1], sys.argv[2:]
rows = []
for c in cases:
    material, rig, mode, group, longest, plan = c.split()
    d = os.path.join(out, f"{material}-{rig}-{mode}-{group}-{longest}" + ("" if plan == "fixed" else "-" + plan))
    err = json.load(open(os.path.join(d, "responses-error.json")))["error"]
    prefix = "mux" if mode == "hadamard" else "grid"
    raws = sorted(glob.glob(os.path.join(d, "raw", prefix + "-*.h5.json")))
    caps = [json.load(open(p)) for p in raws]
    row = {"material": material, "rig": rig, "multiplex": mode, "group": int(group),
           "longest_s": float(longest), "longest_exposure_s": caps[0]["exposure_s"][-1],
           "plan": plan, "captures": len(caps),
           "exposures": len(caps[0]["exposure_s"]),
           "capture_s": sum(m["capture_s"] for m in caps),
           "error": err,
           "load": [caps[0]["timing"].get("load_average_start"), caps[-1]["timing"].get("load_average_end")]}
    if mode == "hadamard":
        row["demux"] = json.load(open(os.path.join(d, "demux", "demux.json")))["stats"]
        del row["demux"]["groups"]
    rows.append(row)
json.dump({"dark_current_e_s": 5, "rows": rows}, open(os.path.join(out, "study.json"), "w"), indent=1)
print(os.path.join(out, "study.json"))
PY
