#!/usr/bin/env bash
# Runs every fuzz harness of a libFuzzer build (make fuzz) for a while each, from the seed
# corpus in tests/fuzz/corpus, and reports what it did.
#   scripts/fuzz.sh BUILD SECONDS [JOBS] [HARNESS...]
# BUILD: a -DTL_FUZZ=ON build folder (its fuzz/ holds the harnesses). Each harness runs for
# SECONDS (JOBS harnesses at a time), growing BUILD/fuzz-corpus/<harness> (new inputs that
# reach new code); a finding (crash, sanitizer report, uncaught exception other than
# tl::Error, timeout, out of memory) is saved to BUILD/fuzz-findings/<harness>/. The table
# (executions, speed, corpus, coverage, findings) goes to stdout and BUILD/fuzz-report.md,
# with the machine's load. Exit 1 when anything was found.
set -euo pipefail

build=${1:?usage: fuzz.sh BUILD SECONDS [JOBS] [HARNESS...]}
seconds=${2:?usage: fuzz.sh BUILD SECONDS [JOBS] [HARNESS...]}
jobs=${3:-2}
shift $(($# < 3 ? $# : 3))
here=$(cd "$(dirname "$0")/.." && pwd)
[[ -d $build/fuzz ]] || {
  echo "fuzz.sh: error: $build/fuzz holds no harnesses; build with make fuzz (-DTL_FUZZ=ON)" >&2
  exit 2
}
[[ $seconds =~ ^[0-9]+$ && $seconds -ge 1 ]] || {
  echo "fuzz.sh: error: SECONDS must be a whole number >= 1, got '$seconds'" >&2
  exit 2
}
build=$(cd "$build" && pwd)
harnesses=("$@")
if ((${#harnesses[@]} == 0)); then
  for f in "$build"/fuzz/fuzz_*; do harnesses+=("$(basename "$f" | sed 's/^fuzz_//')"); done
fi

run_one() {
  local h=$1 build=$2 seconds=$3 here=$4
  local corpus=$build/fuzz-corpus/$h findings=$build/fuzz-findings/$h log=$build/fuzz-logs/$h.log
  mkdir -p "$corpus" "$findings" "$(dirname "$log")"
  # -timeout: one input taking longer is a finding; -rss_limit_mb: so is needing more memory.
  # stdout and stderr of the readers are closed (-close_fd_mask=3): tools' messages are noise.
  # The HDF5 readers run without libFuzzer's leak check: HDF5 1.10 leaks the object header it
  # was loading when that header is damaged (inside H5C_protect) and keeps freed memory on its
  # free lists, so the check (run after every input that leaves more mallocs than frees)
  # stopped each of them within 30 inputs on HDF5's own leaks. They check instead that every
  # HDF5 object the reader opened is closed (tests/fuzz/harness.h).
  local leaks=1
  case $h in black | clusters | model | raw | responses) leaks=0 ;; esac
  TMPDIR=$(mktemp -d) "$build/fuzz/fuzz_$h" -max_total_time="$seconds" -timeout=10 \
    -rss_limit_mb=2048 -print_final_stats=1 -close_fd_mask=3 -detect_leaks=$leaks \
    -artifact_prefix="$findings/" "$corpus" "$here/tests/fuzz/corpus/$h" > "$log" 2>&1 || true
}
export -f run_one
# HDF5's own leaks on damaged files (the file says why).
export LSAN_OPTIONS=suppressions=$here/tests/fuzz/lsan.supp
load_before=$(cut -d' ' -f1 /proc/loadavg)
printf '%s\n' "${harnesses[@]}" |
  xargs -P "$jobs" -I{} bash -c 'run_one "$@"' _ {} "$build" "$seconds" "$here"
load_after=$(cut -d' ' -f1 /proc/loadavg)

report=$build/fuzz-report.md
found=0
{
  echo "| harness | executions | per second | corpus | coverage (edges) | findings |"
  echo "|---|---|---|---|---|---|"
  for h in "${harnesses[@]}"; do
    log=$build/fuzz-logs/$h.log
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
    speed=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -n 1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -n 1 | cut -d' ' -f2)
    units=$(find "$build/fuzz-corpus/$h" -type f | wc -l)
    n=$(find "$build/fuzz-findings/$h" -type f | wc -l)
    ((found += n)) || true
    echo "| $h | ${execs:-?} | ${speed:-?} | $units | ${cov:-?} | $n |"
  done
  echo
  echo "$seconds s per harness, $jobs at a time, on $(nproc) cores; 1-minute load average" \
    "$load_before before, $load_after after."
} | tee "$report"
if ((found)); then
  echo "fuzz.sh: $found finding(s) in $build/fuzz-findings; logs in $build/fuzz-logs" >&2
  exit 1
fi
