#!/usr/bin/env bats
# tsvd: usage, a rank-r model of ground truth, --match at equal storage, determinism, bad inputs.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"

truth() {
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
}

# bats test_tags=bad-input
@test "usage: --help and --version exit 0; bad arguments exit 2" {
  run tsvd --help
  assert_success
  assert_output --partial "--match"
  assert_output --partial "--rank"
  run tsvd --version
  assert_success
  assert_output --regexp "^tsvd \(translucent\) [0-9.]+"
  run tsvd
  assert_failure 2
  touch t.h5 m.h5
  run tsvd t.h5 -o x.h5
  assert_failure 2
  assert_output --partial "give exactly one of --rank and --match"
  run tsvd t.h5 -o x.h5 --rank 4 --match m.h5
  assert_failure 2
  assert_output --partial "give exactly one of --rank and --match"
  run tsvd t.h5 -o x.h5 --rank 0
  assert_failure 2
  assert_output --partial "--rank: 0 is out of range"
  run tsvd t.h5 -o x.h5 --rank two
  assert_failure 2
  run tsvd t.h5 --rank 2
  assert_failure 2
  assert_output --partial "--output is required"
}

@test "a rank-r model: layout, manifest, sss-eval scores it, more rank fits better" {
  truth
  run tsvd t.h5 --rank 4 -o m4.h5
  assert_success
  assert_output --partial "rank 4"
  validate m4.h5.json
  run sss-info --require /U:float32:3,1024,4 --require /S:float32:3,4 \
    --require /V:float32:3,4,15,15 m4.h5
  assert_success
  tsvd t.h5 --rank 12 -o m12.h5 -q
  sss-eval m4.h5 t.h5 -o e4.exr --json e4.json -q
  sss-eval m12.h5 t.h5 -o e12.exr --json e12.json -q
  run /usr/bin/python3 - <<'PY'
import json
m = json.load(open("m4.h5.json"))
s = m["stats"]
assert m["schema"] == "model-tsvd/1" and m["rank"] == 4, m
# 3 (r (N + K^2) + r) float32
assert s["factored_bytes"] == 3 * (4 * (1024 + 225) + 4) * 4, s
assert s["original_bytes"] == 1024 * 675 * 4, s
assert all(0.9 < c <= 1 for c in s["captured"]), s
e4, e12 = (json.load(open(f)) for f in ("e4.json", "e12.json"))
assert e4["method"] == "tsvd" and e4["factored_bytes"] == s["factored_bytes"], e4
assert e12["relative_error"]["avg"] < e4["relative_error"]["avg"], (e4, e12)
assert 0 < e4["relative_error"]["avg"] < 0.5, e4
PY
  assert_success
}

@test "--match takes the largest rank that fits the other model's storage" {
  truth
  nmf t.h5 --terms 4 --iterations 5 -o nmf.h5 -q
  run tsvd t.h5 --match nmf.h5 -o m.h5
  assert_success
  run /usr/bin/python3 - <<'PY'
import json
nmf = json.load(open("nmf.h5.json"))["stats"]["factored_bytes"]
m = json.load(open("m.h5.json"))
r, s = m["rank"], m["stats"]
size = lambda r: 3 * (r * (1024 + 225) + r) * 4
assert size(r) <= nmf < size(r + 1), (r, nmf)
assert s["factored_bytes"] == size(r) and s["matched_bytes"] == nmf, s
assert [i["path"] for i in m["inputs"]] == ["t.h5", "nmf.h5"], m["inputs"]
PY
  assert_success
}

@test "same bytes for any thread count; errors name the file" {
  truth
  tsvd t.h5 --rank 6 -o a.h5 --threads 1 -q
  tsvd t.h5 --rank 6 -o b.h5 --threads 2 -q
  cmp a.h5 b.h5
  run tsvd t.h5 --rank 226 -o x.h5
  assert_failure 1
  assert_output --partial "rank 226 is outside 1..225"
  assert_not_exist x.h5
  run tsvd none.h5 --rank 2 -o x.h5
  assert_failure 1
  assert_output --partial "none.h5"
  cluster t.h5 --clusters 2 -o c.h5 -q
  run tsvd t.h5 --match c.h5 -o x.h5
  assert_failure 1
  assert_output --partial "c.h5' is a clusters/1 file, not a model"
  assert_not_exist x.h5
  run tsvd t.h5 --rank 2 -o a.h5
  assert_failure 2
  assert_output --partial "--overwrite"
}
