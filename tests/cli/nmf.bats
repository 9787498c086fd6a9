#!/usr/bin/env bats
# nmf: usage, a real chain from ground truth to a model, determinism, streaming, bad inputs.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"
fast=(--terms 8 --iterations 30)

# stat_of NAME [FILE]: a stats field of a manifest (default m.h5.json).
stat_of() {
  /usr/bin/python3 -c "import json, sys; print(json.load(open(sys.argv[2]))['stats'][sys.argv[1]])" \
    "$1" "${2:-m.h5.json}"
}

truth() {
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
}

# bats test_tags=bad-input
@test "nmf without arguments prints usage; --help and --version exit 0; bad options exit 2" {
  run nmf
  assert_failure 2
  assert_output --partial "is required; run 'nmf --help' for usage"
  run nmf -o m.h5
  assert_failure 2
  assert_output --partial "responses is required"
  run nmf --help
  assert_success
  assert_output --partial "--clusters"
  assert_output --partial "--memory-mb"
  run nmf --version
  assert_success
  assert_output --regexp "^nmf \(translucent\) [0-9.]+"
  touch t.h5
  run nmf t.h5 -o m.h5 --terms abc
  assert_failure 2
  assert_output --partial "--terms"
  run nmf t.h5 -o m.h5 --terms 0
  assert_failure 2
  assert_output --partial "--terms: 0 is out of range"
  run nmf t.h5 -o m.h5 --kernel-mode median
  assert_failure 2
  assert_output --partial "--kernel-mode must be 'mean' or 'max'"
  run nmf t.h5 -o m.h5 --eps 0
  assert_failure 2
  assert_output --partial "--eps must be positive"
  run nmf t.h5 -o m.h5 --scheme hals
  assert_failure 2
  assert_output --partial "--scheme must be 'cd' or 'mu', got 'hals'"
  run nmf t.h5 -o m.h5 --memory-mb 0
  assert_failure 2
  run nmf t.h5 -o m.h5 --bogus
  assert_failure 2
  run nmf t.h5
  assert_failure 2
  assert_output --partial "--output is required"
}

@test "ground truth to a model: layout, manifest and figures in the expected ranges" {
  truth
  run nmf t.h5 -o m.h5 "${fast[@]}"
  assert_success
  assert_output --partial "30 iterations"
  validate m.h5.json
  run sss-info --require /F:float32:3,1024,8 --require /H:float32:3,8,1024 \
    --require /labels:int32:32,32 --require /kernels:float32:1,15,15,3 \
    --require /error_history:float64:30,3 m.h5
  assert_success
  [ "$(stat_of iterations)" = 30 ]
  [ "$(stat_of streamed)" = False ]
  [ "$(stat_of responses)" = 1024 ]
  /usr/bin/python3 - <<'PY'
import json
m = json.load(open("m.h5.json"))
s = m["stats"]
assert m["schema"] == "model-nmf/1" and m["terms"] == 8 and m["clusters"] == 1, m
assert 0 < s["relative_error_min"] <= s["relative_error_avg"] <= s["relative_error_max"], s
assert s["relative_error_avg"] < 0.05 and s["relative_error_max"] < 0.1, s
assert all(f < i for f, i in zip(s["final_error"], s["initial_error"])), s
# F and H: 2 * 3 * 1024 * 8 floats, one 15 x 15 kernel; responses 1024 * 15 * 15 * 3 floats.
assert s["factored_bytes"] == (2 * 3 * 1024 * 8 + 15 * 15 * 3) * 4, s
assert s["original_bytes"] == 1024 * 675 * 4, s
assert abs(s["compression_ratio"] - s["factored_bytes"] / s["original_bytes"]) < 1e-12, s
assert m["timing"]["peak_memory_mb"] > 0 and m["timing"]["seconds_per_iteration"] > 0
assert [i["path"] for i in m["inputs"]] == ["t.h5"], m["inputs"]
PY
}

@test "both schemes: recorded in the manifest; at equal iterations cd ends lower than mu" {
  truth
  run nmf t.h5 -o cd.h5 "${fast[@]}" --tolerance 0
  assert_success
  run nmf t.h5 -o mu.h5 "${fast[@]}" --tolerance 0 --scheme mu
  assert_success
  validate cd.h5.json
  validate mu.h5.json
  [ "$(stat_of scheme cd.h5.json)" = cd ]
  [ "$(stat_of scheme mu.h5.json)" = mu ]
  /usr/bin/python3 - <<'PY'
import json
cd = json.load(open("cd.h5.json"))
mu = json.load(open("mu.h5.json"))
assert cd["params"]["scheme"] == "cd" and mu["params"]["scheme"] == "mu", (cd["params"], mu["params"])
assert sum(cd["stats"]["final_error"]) < 0.5 * sum(mu["stats"]["final_error"]), (cd["stats"], mu["stats"])
assert cd["stats"]["relative_error_avg"] < mu["stats"]["relative_error_avg"], (cd["stats"], mu["stats"])
PY
}

@test "clusters: two materials fit better than one; mismatched or missing clusters are refused" {
  truth
  tl-responses-fixture clusters t.h5 c.h5 4
  run nmf t.h5 --clusters c.h5 -o m2.h5 "${fast[@]}"
  assert_success
  nmf t.h5 -o m1.h5 "${fast[@]}" -q
  run /usr/bin/python3 -c "
import json
two, one = (json.load(open(f))['stats'] for f in ('m2.h5.json', 'm1.h5.json'))
assert two['relative_error_avg'] < one['relative_error_avg'], (two, one)"
  assert_success
  [ "$(/usr/bin/python3 -c "import json; print(json.load(open('m2.h5.json'))['clusters'])")" = 2 ]
  run nmf t.h5 --clusters c.h5 --kernel-mode max -o x.h5
  assert_failure 2
  assert_output --partial "--kernel-mode applies without --clusters only"

  tl-responses-fixture clusters t.h5 k9.h5 --kernel-size 9
  run nmf t.h5 --clusters k9.h5 -o x.h5
  assert_failure 1
  assert_output --partial "mismatched kernel sizes: 'k9.h5' has K = 9, the responses K = 15"
  tl-responses-fixture clusters t.h5 g16.h5 --grid 16x16
  run nmf t.h5 --clusters g16.h5 -o x.h5
  assert_failure 1
  assert_output --partial "'g16.h5' holds clusters of a 16x16 grid, the responses have 32x32"
  run nmf t.h5 --clusters none.h5 -o x.h5
  assert_failure 1
  assert_output --partial "clusters file 'none.h5' does not exist"
  run nmf t.h5 --clusters t.h5 -o x.h5
  assert_failure 1
  assert_output --partial "'t.h5' is not a clusters file"
  assert_not_exist x.h5
}

@test "the chain rig-sim -> cluster -> nmf -> sss-eval: the evaluation agrees with nmf's stats" {
  truth
  cluster t.h5 --clusters 2 -o c.h5 -q
  nmf t.h5 --clusters c.h5 -o m.h5 "${fast[@]}" -q
  [ "$(/usr/bin/python3 -c "import json; print(json.load(open('m.h5.json'))['clusters'])")" = 2 ]
  sss-eval m.h5 t.h5 -o errors.exr --json eval.json -q
  run /usr/bin/python3 -c "
import json
s = json.load(open('m.h5.json'))['stats']
e = json.load(open('eval.json'))
r = e['relative_error']
for mine, theirs in ((s['relative_error_min'], r['min']), (s['relative_error_avg'], r['avg']),
                     (s['relative_error_max'], r['max']), (s['rmse'], e['rmse'])):
    assert abs(mine - theirs) <= 1e-4 * theirs, (mine, theirs)
assert e['factored_bytes'] == s['factored_bytes'], (e, s)
assert e['method'] == 'nmf', e"
  assert_success
}

@test "same seed, same bytes, for any thread count; restat keeps an identical model" {
  truth
  nmf t.h5 -o a.h5 "${fast[@]}" --threads 1 -q
  nmf t.h5 -o b.h5 "${fast[@]}" --threads 2 -q
  cmp a.h5 b.h5
  nmf t.h5 -o c.h5 "${fast[@]}" --seed 7 -q
  ! cmp -s a.h5 c.h5
  touch -d 2020-01-01 a.h5 a.h5.json
  nmf t.h5 -o a.h5 "${fast[@]}" --overwrite -q
  [ "$(stat -c %Y a.h5)" = "$(date -d 2020-01-01 +%s)" ]
}

@test "a memory budget below the data streams it from the file: the same bytes" {
  truth
  nmf t.h5 -o a.h5 "${fast[@]}" --tile 4 -q
  run nmf t.h5 -o b.h5 "${fast[@]}" --tile 4 --memory-mb 1
  assert_failure 1
  assert_output --regexp "a memory budget of 1.0 MB is too small for 't.h5': streaming it needs [0-9.]+ MB; raise --memory-mb"
  need=$(sed -E 's/.*streaming it needs ([0-9.]+) MB.*/\1/' <<< "$output")
  budget=$(/usr/bin/python3 -c "import math; print(math.ceil($need) + 1)")
  nmf t.h5 -o b.h5 "${fast[@]}" --tile 4 --memory-mb "$budget" -q
  [ "$(stat_of streamed b.h5.json)" = True ]
  cmp a.h5 b.h5
  /usr/bin/python3 -c "
import json
t = json.load(open('b.h5.json'))['timing']
assert t['planned_memory_mb'] <= $budget, t"
}

# bats test_tags=bad-input
@test "bad responses: T above the points, truncated file, NaN, negative, wrong kind, a width past int" {
  truth
  run nmf t.h5 -o x.h5 --terms 1025
  assert_failure 1
  assert_output --partial "1025 terms for the 1024 points of 't.h5': T must not exceed the number of points; pass a smaller --terms"
  head -c 200000 t.h5 > cut.h5
  run nmf cut.h5 -o x.h5
  assert_failure 1
  assert_output --partial "nmf: error: 'cut.h5' is truncated"
  tl-responses-fixture poison t.h5 nan.h5 nan
  run nmf nan.h5 -o x.h5 "${fast[@]}"
  assert_failure 1
  assert_output --partial "nmf: error: 'nan.h5': response at (16, 16) holds NaN; responses must be finite and non-negative"
  tl-responses-fixture poison t.h5 neg.h5 negative
  tl-responses-fixture clusters t.h5 c.h5
  run nmf neg.h5 --clusters c.h5 -o x.h5 "${fast[@]}"
  assert_failure 1
  assert_output --partial "'neg.h5': response at (16, 16) holds a negative value"
  run nmf c.h5 -o x.h5
  assert_failure 1
  assert_output --partial "'c.h5' is not a responses file"
  cp t.h5 wide.h5
  /usr/bin/python3 -c "import h5py; h5py.File('wide.h5', 'r+').attrs['width'] = 2**40"
  run nmf wide.h5 -o x.h5
  assert_failure 1
  assert_output --partial "nmf: error: 'wide.h5' attribute 'width' holds 1099511627776, outside -2147483648..2147483647; check that this is the right file"
  assert_not_exist x.h5
  run nmf t.h5 -o t.h5 --overwrite
  assert_failure 2
  assert_output --partial "is also an input"
  nmf t.h5 -o m.h5 "${fast[@]}" -q
  run nmf t.h5 -o m.h5 "${fast[@]}"
  assert_failure 2
  assert_output --partial "exists; pass --overwrite"
}
