#!/usr/bin/env bats
# make results, quick variant: the small preset on two materials, into the test's folder.

load test_helper

results() {
  make --no-print-directory -C "$TL_SOURCE_DIR" -f scripts/results.mk BIN="$TL_BIN" \
    RESULTS_PRESET=small RESULTS_OUT="$BATS_TEST_TMPDIR/out" \
    RESULTS_DOC="$BATS_TEST_TMPDIR/results.md" "$@"
}

@test "the small catalogue: a well-formed results document, and a re-run redoes nothing" {
  run results
  assert_success
  assert_file_exist results.md
  assert_file_exist out/marble-T3-C1/tsvd.eval.json
  assert_file_exist out/checker4-T3-C2/clusters.h5
  run /usr/bin/python3 - results.md <<'PY'
import re, sys
text = open(sys.argv[1]).read()
for heading in ("# Results", "## Verdict", "## Quality", "## Settings", "## Peers et al. 2006, Table 1",
                "## Time on this machine"):
    assert "\n" + heading in "\n" + text, heading
assert "## Performance" not in text  # no benchmark in the quick variant
assert re.search(r"\*\*Dividing out g (wins|does not win) at equal storage", text), text
assert "nan" not in text.lower().replace("nanos", ""), text
rows = [l for l in text.splitlines() if l.startswith("| marble |") or l.startswith("| checker4 |")]
assert len(rows) == 2, rows
for row in rows:
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert len(cells) == 11, cells
    nmf_ratio, tsvd_ratio = (int(c.split("/")[1]) for c in (cells[3], cells[7]))
    assert tsvd_ratio >= nmf_ratio, cells  # equal storage: never larger than nmf's model
    for errs in (cells[4], cells[8]):
        lo, avg, hi = (float(v) for v in errs.split(" / "))
        assert 0 <= lo <= avg <= hi, errs
# Tables are well formed: every row of a table has as many cells as its header.
block = []
for line in text.splitlines() + [""]:
    if line.startswith("|"):
        block.append(line.count("|") - line.count("\\|"))
    elif block:
        assert len(set(block)) == 1, block
        block = []
PY
  assert_success
  run results -q
  assert_success
}
