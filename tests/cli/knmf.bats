#!/usr/bin/env bats
# knmf: usage, a chain from ground truth to a model sss-eval reads, equal storage, determinism,
# bad inputs.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"
fast=(--iterations 20 --start-iterations 20)

stat_of() {
  /usr/bin/python3 -c "import json, sys; print(json.load(open(sys.argv[2]))['stats'][sys.argv[1]])" \
    "$1" "${2:-m.h5.json}"
}

# bats test_tags=bad-input
@test "knmf without arguments prints usage; --help teaches; bad options exit 2" {
  run knmf
  assert_failure 2
  assert_output --partial "is required; run 'knmf --help' for usage"
  run knmf --help
  assert_success
  assert_output --partial "--match"
  assert_output --partial "--alpha"
  assert_output --partial "--balance"
  touch t.h5
  run knmf t.h5 -o m.h5 --balance some
  assert_failure 2
  assert_output --partial "--balance must be 'responses' or 'none', got 'some'"
  run knmf t.h5 -o m.h5 --alpha 3
  assert_failure 2
  assert_output --partial "alpha must be between 0 and 2"
  run knmf t.h5 -o m.h5 --terms 4 --match t.h5
  assert_failure 2
  assert_output --partial "give --terms or --match, not both"
  run knmf t.h5 -o m.h5 --eps 0
  assert_failure 2
  assert_output --partial "--eps must be positive"
}

@test "truth -> nmf -> knmf --match: equal storage, a model sss-eval and relight read" {
  rig-sim truth "$materials/marble.json" -o t.h5 -q
  run nmf t.h5 --terms 8 -o n.h5
  assert_success
  run knmf t.h5 --match n.h5 "${fast[@]}" -o m.h5
  assert_success
  assert_output --partial "20 iterations"
  validate m.h5.json
  run sss-info --require /F:float32:3,1024,7 --require /V:float32:3,7,15,15 \
    --require /H:float32:3,7,1024 m.h5
  assert_success
  [ "$(stat_of matched_bytes)" = "$(stat_of factored_bytes n.h5.json)" ]
  /usr/bin/python3 - <<'PY'
import json
m = json.load(open("m.h5.json"))
n = json.load(open("n.h5.json"))
s = m["stats"]
assert m["schema"] == "model-knmf/1" and m["terms"] == 7, m
# T = 7 is the most terms within nmf's T = 8: (2 N T + T K^2) 3 + K^2 3 floats.
assert s["factored_bytes"] == ((2 * 1024 * 7 + 7 * 225) * 3 + 225 * 3) * 4, s
assert s["factored_bytes"] <= n["stats"]["factored_bytes"] < s["factored_bytes"] * 1.03, (s, n)
assert m["alpha"] == 0.6 and m["balance"] == "responses", m
assert m["extrapolation"] is True and s["extrapolated_steps"] > 0, (m, s)
# Every tool's timing records the machine's load at its start and end.
assert all(m["timing"][k] >= 0 for k in ("load_average_start", "load_average_end")), m["timing"]
assert all(f <= i * (1 + 1e-5) for f, i in zip(s["final_error"], s["initial_error"])), s
assert s["start"]["iterations"] == 20, s
assert [i["path"] for i in m["inputs"]] == ["t.h5", "n.h5"], m["inputs"]
PY
  run sss-eval m.h5 t.h5 -o e.exr --json e.json
  assert_success
  /usr/bin/python3 - <<'PY'
import json
e = json.load(open("e.json"))
m = json.load(open("m.h5.json"))
assert e["method"] == "knmf", e["method"]
assert abs(e["relative_error"]["avg"] / m["stats"]["relative_error_avg"] - 1) < 1e-3, (e, m["stats"])
assert e["negative"]["count"] == 0, e["negative"]
PY
  run relight m.h5 "$TL_SOURCE_DIR/examples/projections/astronaut.png" --fit resize -o r.exr
  assert_success
  run export-textures m.h5 -o tex
  assert_success
  validate tex/material.json
  /usr/bin/python3 - <<'PY'
import json
d = json.load(open("tex/material.json"))
roles = [t["role"] for t in d["textures"]]
assert d["method"] == "knmf" and roles.count("V") == 7 and roles.count("F") == 7, roles
assert "V_t(xo - xi)" in d["rd"]["formula"], d["rd"]
PY
}

@test "--no-extrapolation: plain descent, a higher error after as many sweeps" {
  rig-sim truth "$materials/marble.json" -o t.h5 -q
  run knmf t.h5 --terms 4 "${fast[@]}" -o a.h5
  assert_success
  run knmf t.h5 --terms 4 "${fast[@]}" --no-extrapolation -o b.h5
  assert_success
  validate b.h5.json
  /usr/bin/python3 - <<'PY'
import json
a = json.load(open("a.h5.json"))
b = json.load(open("b.h5.json"))
assert a["extrapolation"] is True and b["extrapolation"] is False, (a, b)
assert b["stats"]["extrapolated_steps"] == 0 and a["stats"]["extrapolated_steps"] > 0
assert a["stats"]["start"] == b["stats"]["start"]  # the same start
assert sum(a["stats"]["final_error"]) < sum(b["stats"]["final_error"]), (a["stats"], b["stats"])
PY
}

@test "same seed, same bytes, for any thread count" {
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
  run knmf t.h5 --terms 4 "${fast[@]}" -o a.h5 --threads 1
  assert_success
  run knmf t.h5 --terms 4 "${fast[@]}" -o b.h5 --threads 2
  assert_success
  cmp a.h5 b.h5
}

# bats test_tags=bad-input
@test "bad inputs: a missing or non-responses file, T above the points, a budget too small" {
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
  run knmf missing.h5 -o m.h5
  assert_failure
  assert_output --regexp "knmf: error: .*missing.h5"
  echo "not hdf5" > bad.h5
  run knmf bad.h5 -o m.h5
  assert_failure
  assert_output --partial "knmf: error:"
  run knmf t.h5 --terms 2000 -o m.h5
  assert_failure
  assert_output --partial "T must not exceed the number of points"
  run knmf t.h5 --terms 2 --memory-mb 1 -o m.h5
  assert_failure
  assert_output --regexp "knmf: error: .*(holds the responses in memory|memory budget)"
  [ ! -e m.h5 ]
  [ ! -e m.h5.json ]
}
