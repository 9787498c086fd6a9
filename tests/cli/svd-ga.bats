#!/usr/bin/env bats
# svd-ga: usage, ground truth to a model, the chain to sss-eval, determinism, bad inputs.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"
fast=(--terms 2 --population 8 --generations 4 --refine 10 --fitness-rows 300)

stat_of() {
  /usr/bin/python3 -c "import json, sys; print(json.load(open(sys.argv[2]))['stats'][sys.argv[1]])" \
    "$1" "${2:-m.h5.json}"
}

truth() {
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
}

# bats test_tags=bad-input
@test "svd-ga without arguments prints usage; --help and --version exit 0; bad options exit 2" {
  run svd-ga
  assert_failure 2
  assert_output --partial "is required; run 'svd-ga --help' for usage"
  run svd-ga --help
  assert_success
  assert_output --partial "--transform"
  assert_output --partial "--algorithm"
  assert_output --partial "--fitness-rows"
  run svd-ga --version
  assert_success
  assert_output --regexp "^svd-ga \(translucent\) [0-9.]+"
  touch t.h5
  run svd-ga t.h5 -o m.h5 --terms 0
  assert_failure 2
  assert_output --partial "terms must be at least 1"
  run svd-ga t.h5 -o m.h5 --transform 4
  assert_failure 2
  assert_output --partial "unknown transform ID 4"
  run svd-ga t.h5 -o m.h5 --algorithm pso
  assert_failure 2
  assert_output --partial "unknown algorithm 'pso'"
  run svd-ga t.h5 -o m.h5 --scale-min 1 --scale-max 0.5
  assert_failure 2
  assert_output --partial "scale bounds inverted"
  run svd-ga t.h5 -o m.h5 --range-min 3 --range-max 1
  assert_failure 2
  assert_output --partial "range bounds inverted"
  run svd-ga t.h5 -o m.h5 --population 2
  assert_failure 2
}

@test "ground truth to a model: layout, manifest, and ID3 beats ID0 at K = 1" {
  truth
  run svd-ga t.h5 -o m.h5 "${fast[@]}"
  assert_success
  assert_output --partial "evaluations"
  validate m.h5.json
  run sss-info --require /f:float32:3,2,1024 --require /s:float64:3,2 \
    --require /v:float32:3,2,225 --require /valid:uint8:32,32 m.h5
  assert_success
  svd-ga t.h5 -o id0.h5 --transform 0 --terms 1 -q
  svd-ga t.h5 -o id3.h5 --transform 3 --terms 1 --population 8 --generations 4 --refine 10 -q
  /usr/bin/python3 - <<'PY'
import json
m = json.load(open("m.h5.json"))
s = m["stats"]
assert m["schema"] == "model-svdga/1" and m["terms"] == 2 and m["transform_id"] == 3, m
assert len(m["chromosome"]) == 6 and m["gene_names"][3] == "range[R]", m
assert s["rows"] == 1024 and s["search_rows"] == 300, s
assert s["factored_bytes"] == 3 * 2 * (1024 + 1 + 225) * 4, s
assert s["factored_bytes_double"] == 2 * s["factored_bytes"], s
assert abs(s["compression_ratio"] - s["factored_bytes"] / s["original_bytes"]) < 1e-12, s
assert s["evaluations"] > 8 and 1 <= s["generations"] <= 4, s
id0, id3 = (json.load(open(f))["stats"] for f in ("id0.h5.json", "id3.h5.json"))
assert id3["rmse"] < id0["rmse"], (id3, id0)
# Each manifest says what its search bought against ID0's fit of the same terms.
assert id0["gain_over_id0"] == 0 and id0["id0_rmse"] == id0["rmse"], id0
assert abs(id3["id0_rmse"] - id0["rmse"]) < 1e-4 * id0["rmse"], (id3, id0)
assert abs(id3["gain_over_id0"] - (1 - id3["rmse"] / id3["id0_rmse"])) < 1e-12, id3
PY
}

@test "the chain rig-sim -> svd-ga -> sss-eval: the evaluation agrees with svd-ga's RMSE" {
  truth
  svd-ga t.h5 -o m.h5 "${fast[@]}" -q
  sss-eval m.h5 t.h5 -o errors.exr --json eval.json -q
  run /usr/bin/python3 -c "
import json
s = json.load(open('m.h5.json'))['stats']
e = json.load(open('eval.json'))
assert abs(s['rmse'] - e['rmse']) <= 1e-4 * e['rmse'], (s['rmse'], e['rmse'])
assert e['factored_bytes'] == s['factored_bytes'], (e, s)
assert e['method'] == 'svd-ga', e"
  assert_success
}

@test "same seed, same bytes; another seed differs; restat keeps an identical model" {
  truth
  svd-ga t.h5 -o a.h5 "${fast[@]}" -q
  svd-ga t.h5 -o b.h5 "${fast[@]}" -q
  cmp a.h5 b.h5
  svd-ga t.h5 -o c.h5 "${fast[@]}" --seed 7 -q
  ! cmp -s a.h5 c.h5
  touch -d 2020-01-01 a.h5
  svd-ga t.h5 -o a.h5 "${fast[@]}" --overwrite -q
  [ "$(stat -c %Y a.h5)" = "$(date -d 2020-01-01 +%s)" ]
}

# bats test_tags=bad-input
@test "bad responses: K above K^2, NaN, wrong kind, existing output" {
  truth
  run svd-ga t.h5 -o x.h5 --terms 226
  assert_failure 2
  assert_output --partial "--terms 226 exceeds kernel_size^2 = 225"
  tl-responses-fixture poison t.h5 nan.h5 nan
  run svd-ga nan.h5 -o x.h5 "${fast[@]}"
  assert_failure 1
  assert_output --partial "svd-ga: error: 'nan.h5': response at (16, 16) holds NaN"
  tl-responses-fixture clusters t.h5 c.h5
  run svd-ga c.h5 -o x.h5
  assert_failure 1
  assert_output --partial "'c.h5' is not a responses file"
  assert_not_exist x.h5
  svd-ga t.h5 -o m.h5 "${fast[@]}" -q
  run svd-ga t.h5 -o m.h5 "${fast[@]}"
  assert_failure 2
  assert_output --partial "exists; pass --overwrite"
}

@test "--match takes the most terms that fit the other model's storage; not with --terms" {
  truth
  nmf t.h5 --terms 2 --iterations 5 -o nmf.h5 -q
  run svd-ga t.h5 --match nmf.h5 --transform 0 -o m.h5 -q
  assert_success
  run /usr/bin/python3 - <<'PY'
import json
nmf = json.load(open("nmf.h5.json"))["stats"]["factored_bytes"]
m = json.load(open("m.h5.json"))
k, s = m["terms"], m["stats"]
size = lambda k: 3 * k * (1024 + 1 + 225) * 4
assert size(k) <= nmf < size(k + 1), (k, nmf)
assert s["factored_bytes"] == size(k) and s["matched_bytes"] == nmf, s
assert [i["path"] for i in m["inputs"]] == ["t.h5", "nmf.h5"], m["inputs"]
PY
  assert_success
  run svd-ga t.h5 --match nmf.h5 --terms 2 -o x.h5
  assert_failure 2
  assert_output --partial "give at most one of --terms and --match"
  run svd-ga t.h5 --match missing.h5 -o x.h5
  assert_failure 1
  assert_output --partial "missing.h5"
  assert_not_exist x.h5
}
