#!/usr/bin/env bats
# make results, quick variant: the small preset on two materials and a three-level curve, into
# the test's folder; and scripts/sklearn_nmf.py, the outside anchor it runs.

load test_helper

results() {
  make --no-print-directory -C "$TL_SOURCE_DIR" -f scripts/results.mk BIN="$TL_BIN" \
    RESULTS_PRESET=small RESULTS_OUT="$BATS_TEST_TMPDIR/out" \
    RESULTS_DOC="$BATS_TEST_TMPDIR/results.md" "$@"
}

sklearn_nmf() {
  /usr/bin/python3 "$TL_SOURCE_DIR/scripts/sklearn_nmf.py" "$@"
}

@test "the small catalogue: results.md, results.json and the curve, every method; a re-run redoes nothing" {
  run results
  assert_success
  assert_file_exist results.md
  assert_file_exist results.json
  for m in nmf knmf svdga tsvd sklearn-nmf; do
    assert_file_exist "out/marble-T3-C1/$m.eval.json"
    assert_file_exist "out/marble-T6-C1/$m.eval.json"
  done
  assert_file_exist out/checker4-T3-C2/clusters.h5
  run /usr/bin/python3 - results.md results.json results-curve.png <<'PY'
import json, math, re, sys
text = open(sys.argv[1]).read()
for heading in ("# Results", "## Verdict", "## Quality at equal storage", "## Relighting, per projection",
                "## Error against compression", "## Settings", "## Peers et al. 2006, Table 1",
                "## Kurt et al., Table 2", "## Time on this machine"):
    assert "\n" + heading in "\n" + text, heading
assert "## Performance" not in text  # no benchmark in the quick variant
assert re.search(r"\*\*knmf is ahead of (nmf, svd-ga, tsvd and sklearn-nmf|every other method) on both metrics in", text), text
assert "](results-curve.png)" in text
assert "nan" not in text.lower().replace("nanos", ""), text
methods = ["knmf", "nmf", "svd-ga", "tsvd", "sklearn-nmf"]
start = text.index("## Quality at equal storage")
rows = [l for l in text[start:].splitlines() if re.match(r"^\| (marble|checker4)-T3", l)][:10]
assert len(rows) == 10, rows
for row in rows:
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert len(cells) == 12, cells
    assert cells[1].strip("*") in methods, cells
    assert float(cells[5].rstrip("%")) <= 0, cells  # equal storage: never more than nmf's model
    lo, avg, hi = (float(v) for v in cells[6].split(" / "))
    assert 0 <= lo <= avg <= hi, cells
# Tables are well formed: every row of a table has as many cells as its header.
block = []
for line in text.splitlines() + [""]:
    if line.startswith("|"):
        block.append(line.count("|") - line.count("\\|"))
    elif block:
        assert len(set(block)) == 1, block
        block = []
rows = json.load(open(sys.argv[2]))
runs = {"marble-T2-C1", "marble-T3-C1", "marble-T6-C1", "checker4-T3-C2"}
assert {r["run"] for r in rows} == runs, rows
assert len(rows) == 5 * len(runs), len(rows)
for r in rows:
    for key in ("material", "method", "ratio", "rel_error_avg", "relight_error", "negative_fraction"):
        assert key in r, (key, r)
    assert r["method"] in methods, r
    assert 0 < r["ratio"] < 1 and math.isfinite(r["rel_error_avg"]) and r["relight_error"] > 0, r
    if r["method"] in ("nmf", "knmf", "sklearn-nmf"):
        assert r["negative_fraction"] == 0, r  # non-negative factors give non-negative Rd
# More storage, less error: the marble's tsvd at T = 6's storage is closer than at T = 2's.
tsvd = {r["nmf_terms"]: r["rel_error_avg"] for r in rows if r["method"] == "tsvd" and r["material"] == "marble"}
assert tsvd[6] < tsvd[3] < tsvd[2], tsvd
assert open(sys.argv[3], "rb").read(8) == b"\x89PNG\r\n\x1a\n"
PY
  assert_success
  run results -q
  assert_success
}

@test "sklearn_nmf.py: a model every tool reads, at tsvd's rank; clear errors for bad input" {
  rig-sim truth "$TL_SOURCE_DIR/examples/materials/checker4.json" -o t.h5 -q
  tsvd t.h5 --rank 3 -o tsvd.h5 -q
  run sklearn_nmf t.h5 --like tsvd.h5 -o sk.h5 --max-iter 50
  assert_success
  assert_output --partial "rank 3, 50 iterations (max-iter: not converged)"
  run sss-eval sk.h5 t.h5 --no-relight --json e.json -o e.exr -q
  assert_success
  run /usr/bin/python3 - <<'PY'
import json
e, m = json.load(open("e.json")), json.load(open("sk.h5.json"))
assert e["negative"]["count"] == 0, e["negative"]
assert 0 < e["relative_error"]["avg"] < 0.2, e["relative_error"]
assert m["stats"]["method"] == "sklearn-nmf" and m["stats"]["rank"] == 3, m["stats"]
assert m["stats"]["factored_bytes"] == e["factored_bytes"], (m["stats"], e["factored_bytes"])
assert m["stats"]["iterations"] == [50, 50, 50] and m["stats"]["converged"] == [False] * 3
PY
  assert_success
  run sklearn_nmf t.h5 --like t.h5 -o x.h5
  assert_failure
  assert_output --partial "sklearn_nmf.py: error: 't.h5' is not a tsvd model"
  assert_not_exist x.h5
  run sklearn_nmf t.h5 --like tsvd.h5 --max-iter 0 -o x.h5
  assert_failure
  assert_output --partial "--max-iter 0 must be at least 1"
  printf 'not hdf5' > bad.h5
  run sklearn_nmf bad.h5 --like tsvd.h5 -o x.h5
  assert_failure
  assert_output --partial "sklearn_nmf.py: error: cannot read"
  assert_not_exist x.h5
}
