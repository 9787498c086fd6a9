#!/usr/bin/env bats
# rig/1 descriptions: the example rigs validate against schemas/rig.schema.json, and the
# schema refuses the main mistakes (lib/sim/rig_test.cpp covers the C++ reader's checks).

load test_helper

rigs="$TL_SOURCE_DIR/examples/rigs"

@test "every example rig validates as a rig/1 description" {
  for f in "$rigs"/*.json; do
    validate "$f"
  done
}

@test "the schema refuses unknown kinds, bad values, missing and misspelt fields" {
  # Variants of the small rig, one file each: bad-*.json must fail, good-*.json pass.
  /usr/bin/python3 - "$rigs/small.json" <<'PY'
import json, sys
base = json.load(open(sys.argv[1]))
variants = {
    "bad-kind": lambda d: d["camera"].update(kind="webcam"),
    "bad-negative": lambda d: d["camera"].update(read_noise_dn=-1),
    "bad-odd-bayer": lambda d: d["camera"].update(resolution=[321, 240]),
    "bad-missing": lambda d: d["camera"].pop("resolution"),
    "bad-typo": lambda d: d["camera"].update(sensitivty=1),
    "bad-sample-without-responses": lambda d: d["scene"].update(kind="sample"),
    "good-odd-mono": lambda d: d["camera"].update(cfa="mono", resolution=[321, 240]),
    "good-matrix": lambda d: d.update(geometry={"matrix": [[1.1, 0, 10], [0, 1.1, 8], [0, 0, 1]]}),
}
for name, spoil in variants.items():
    d = json.loads(json.dumps(base))
    spoil(d)
    json.dump(d, open(name + ".json", "w"))
PY
  for f in bad-*.json; do
    run validate "$f"
    assert_failure
    assert_output --partial "$f: invalid rig/1 description"
  done
  validate good-*.json
  rm ./*.json
}
