#!/usr/bin/env bats
# rig-sim truth: the ground-truth responses of the material catalogue.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"

@test "rig-sim without a command prints usage; --help and truth --help exit 0" {
  run rig-sim
  assert_failure 2
  assert_output --partial "Commands:"
  run rig-sim --help
  assert_success
  run rig-sim truth --help
  assert_success
  assert_output --partial "--preset"
  run rig-sim --version
  assert_success
  assert_output --regexp "rig-sim \(translucent\) [0-9.]+"
  run rig-sim bogus
  assert_failure 2
  assert_output --partial "unknown command 'bogus'"
}

@test "every catalogue material validates and writes truth with a valid manifest" {
  for f in "$materials"/*.json; do
    validate "$f"
    name=$(basename "$f" .json)
    run rig-sim truth "$f" -o "$name.h5"
    assert_success
    assert_file_exist "$name.h5"
    validate "$name.h5.json"
    run sss-info --expect responses --require /responses:float32:32,32,15,15,3 "$name.h5"
    assert_success
  done
}

@test "truth is deterministic and restat keeps an identical file" {
  rig-sim truth "$materials/marble.json" -o a.h5
  rig-sim truth "$materials/marble.json" -o b.h5 --threads 1
  cmp a.h5 b.h5
  touch -d 2020-01-01 a.h5 a.h5.json
  rig-sim truth "$materials/marble.json" -o a.h5 --overwrite
  [ "$(stat -c %Y a.h5)" = "$(date -d 2020-01-01 +%s)" ]
}

@test "--origin puts the grid at the rig's ROI" {
  rig-sim truth "$materials/checker4.json" --origin 100,60 -o t.h5
  run /usr/bin/python3 -c "
import json; m = json.load(open('t.h5.json')); assert m['roi'] == [100, 60, 32, 32], m['roi']"
  assert_success
}

bad_material() {
  /usr/bin/python3 - "$materials/checker4.json" "$1" > bad.json <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
exec(sys.argv[2])
print(json.dumps(d))
PY
}

# bats test_tags=bad-input
@test "bad material files: clear errors naming the field, no output" {
  bad_material 'd["map"]["kind"] = "zebra"'
  run rig-sim truth bad.json -o t.h5
  assert_failure 1
  assert_output --partial "map.kind is 'zebra', which is not one of"
  bad_material 'd["basis"][0]["sigma_a"][0] = -1'
  run rig-sim truth bad.json -o t.h5
  assert_failure 1
  assert_output --partial "basis[0].sigma_a must be positive"
  bad_material 'd["kernel_size"] = 14; d.pop("presets")'
  run rig-sim truth bad.json -o t.h5
  assert_failure 1
  assert_output --partial "kernel_size must be odd"
  bad_material 'del d["basis"]'
  run rig-sim truth bad.json -o t.h5
  assert_failure 1
  assert_output --partial "basis is missing"
  echo '{"schema": ' > broken.json
  run rig-sim truth broken.json -o t.h5
  assert_failure 1
  assert_output --partial "not valid JSON"
  run rig-sim truth "$materials/marble.json" --preset huge -o t.h5
  assert_failure 1
  assert_output --partial "no preset 'huge'; choose one of: small, paper"
  run rig-sim truth missing.json -o t.h5
  assert_failure 1
  assert_not_exist t.h5
}

# bats test_tags=bad-input
@test "existing output needs --overwrite; output equal to input is refused" {
  rig-sim truth "$materials/homogeneous.json" -o t.h5
  run rig-sim truth "$materials/homogeneous.json" -o t.h5
  assert_failure 2
  assert_output --partial "exists; pass --overwrite"
  cp "$materials/homogeneous.json" m.json
  run rig-sim truth m.json -o m.json --overwrite
  assert_failure 2
  assert_output --partial "is also an input"
  run rig-sim truth m.json
  assert_failure 2
  assert_output --partial "--output is required"
}

@test "killed while writing: the old file stays whole, no temporary left" {
  rig-sim truth "$materials/marble.json" -o t.h5
  cp t.h5 before.h5
  rig-sim truth "$materials/marble.json" --preset paper -o t.h5 --overwrite &
  pid=$!
  sleep 1
  kill -9 "$pid" || true
  wait "$pid" || true
  cmp t.h5 before.h5
  # A re-run completes and sweeps the killed run's temporary away.
  rig-sim truth "$materials/checker4.json" -o t.h5 --overwrite
  [ -z "$(find . -name '.t.h5.tmp-*')" ]
}
