#!/usr/bin/env bats
# examples/marble-paper, the paper-size recipe, through scripts/performance.py (what `make
# performance` runs for docs/performance.md) on a reduced grid, so that neither rots: the
# recipe runs to report.json on the paper rig, the re-runs do what they should (the script
# checks them and fails otherwise), and the generated page holds every stage and the targets.

load test_helper

@test "performance.py: the paper recipe on a reduced grid, its re-runs checked, the page generated" {
  unset MAKEFLAGS MFLAGS MAKELEVEL
  # The paper preset's pitch on 12 x 12 points at K = 5 (25 grid patterns), on the paper rig.
  jq '.presets.paper.grid.width = 12 | .presets.paper.grid.height = 12 | .presets.paper.kernel_size = 5' \
    "$TL_SOURCE_DIR/examples/materials/marble.json" > material.json
  run /usr/bin/python3 "$TL_SOURCE_DIR/scripts/performance.py" --out "$PWD/run" --bin "$TL_BIN" \
    -o performance.md --terms 4 --var MATERIAL="$PWD/material.json" --var ROI=82,82,12,12 \
    --var SPACING=5 --var KERNEL=5 --var KNMF_ITERATIONS=30
  assert_success
  [[ -s run/report.json ]] || false
  for f in run/responses.h5 run/factor/model-nmf.h5 run/factor/model-knmf.h5; do
    sss-info --verify "$f" > /dev/null || { echo "corrupt: $f"; false; }
  done
  # Every stage of the chain has its row, with its runs.
  for stage in "cam-bracket (per pattern) *" "hdr-merge (per pattern)" "demosaic (per pattern)" \
      extract-responses nmf knmf svd-ga sss-eval sss-report; do
    grep -qF "| $stage | " performance.md || { echo "no row: $stage"; cat performance.md; false; }
  done
  grep -q "ms per point" performance.md || false
  grep -q "Front end per bracket" performance.md || false
  grep -q "All three did as they should" performance.md || false
  # Written after each run; complete at the end.
  ! grep -q "Incomplete" performance.md || { cat performance.md; false; }
  # The extraction at MEMORY_MB=1024 ran alone and gave the default's bytes.
  grep -q "Within 1024 MB: extraction again with .MEMORY_MB=1024. (ran: extract-responses;.*byte-identical to the default" \
    performance.md || { cat performance.md; false; }
  # nmf's and knmf's times stand beside what docs/results.md states.
  grep -q "^- knmf ([0-9]* iterations of at most 30, .*docs/results.md states [0-9]* s" performance.md || false
  # Extraction on one core, alone, gave the two threads' bytes.
  grep -q "on one core (.EXTRACT_THREADS=1., alone again): .*byte-identical to the two threads'" \
    performance.md || false
  # --page writes the same page again from the saved record, running nothing.
  run /usr/bin/python3 "$TL_SOURCE_DIR/scripts/performance.py" --out "$PWD/run" --page -o again.md
  assert_success
  cmp performance.md again.md
  run /usr/bin/python3 "$TL_SOURCE_DIR/scripts/performance.py" --out "$PWD/nothing" --page -o x.md
  assert_failure
  [[ $output == *"error: --page: cannot read"*"run performance.py without --page first"* ]] || false
  # The re-run with nothing changed ran nothing.
  grep -q "| nothing changed | .* | none |" performance.md || false
  # The manifests record what the page sums.
  jq -e '.timing | (.process_seconds > 0) and (.cpu_seconds >= 0) and (.peak_rss_mb > 0)' \
    run/responses.h5.json > /dev/null
  # The virtual camera kept its optics for the next capture.
  [[ $(ls run/cache/optics-*.bin | wc -l) -eq 1 ]] || false
}
