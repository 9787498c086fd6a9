#!/usr/bin/env bats
# export-textures: a model as EXR textures + material.json; bad inputs leave no output.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"
fast=(--terms 4 --iterations 20)

# field EXPR [FILE]: a Python expression over the JSON document d (default material.json).
field() {
  /usr/bin/python3 -c "import json, sys; d = json.load(open(sys.argv[2])); print($1)" \
    "$1" "${2:-textures/material.json}"
}

model() {
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
  cluster t.h5 --clusters 2 -o c.h5 -q
  nmf t.h5 --clusters c.h5 -o m.h5 "${fast[@]}" -q
}

# bats test_tags=bad-input
@test "usage: --help and --version exit 0, bad arguments exit 2" {
  run export-textures --help
  assert_success
  assert_output --partial "--evaluation"
  run export-textures --version
  assert_success
  assert_output --regexp "export-textures \(translucent\) [0-9.]+"
  run export-textures
  assert_failure 2
  run export-textures m.h5
  assert_failure 2
  assert_output --partial "--output is required"
  run export-textures m.h5 -o t --frobnicate
  assert_failure 2
}

@test "a Peers model: every texture, the albedo, the error map and a valid material.json" {
  model
  sss-eval m.h5 t.h5 -o errors.exr --json eval.json -q
  run export-textures m.h5 --evaluation errors.exr -o textures
  assert_success
  assert_output --partial "13 textures and material.json in textures"
  validate textures/material.json
  for f in labels kernel_00 kernel_01 F_00 F_03 H_00 H_03 albedo error; do
    assert_exist "textures/$f.exr"
  done
  assert_not_exist textures/F_04.exr
  [ "$(field 'd["method"], d["grid"], d["kernel_size"], d["rd"]["terms"], d["rd"]["clusters"]')" = \
    "nmf [32, 32] 15 4 2" ]
  [ "$(field '[t["role"] for t in d["textures"]].count("kernel")')" = 2 ]
  run sss-info textures/kernel_01.exr
  assert_success
  assert_output --partial "size: 15x15"
  run sss-info textures/F_02.exr
  assert_output --partial "size: 32x32"
  # The error map is the evaluation's; its mean is the evaluation's average relative error.
  cmp <(field 'round(d["stats"]["relative_error"]["mean"][0], 5)') \
      <(field 'round(d["relative_error"]["avg"], 5)' eval.json)
  # The albedo of the truth's materials: positive, below 1.
  run field 'all(0 < v < 1 for v in d["stats"]["albedo"]["mean"])'
  assert_output True
}

@test "half floats, labels kept float; deterministic, restat, and fewer terms remove stale files" {
  model
  export-textures m.h5 --half -o a -q --overwrite
  export-textures m.h5 --half -o b -q --threads 1
  for f in a/*.exr; do cmp "$f" "b/${f#a/}"; done
  [ "$(field '[o["dtype"] for o in d["outputs"]][:2]' a/material.json)" = "['float32', 'half']" ]
  [ "$(field 'd["pixel_type"]' a/material.json)" = half ]
  touch -d 2020-01-01 a/F_00.exr a/material.json
  export-textures m.h5 --half -o a -q --overwrite
  [ "$(stat -c %Y a/F_00.exr)" = "$(date -d 2020-01-01 +%s)" ]
  [ "$(stat -c %Y a/material.json)" = "$(date -d 2020-01-01 +%s)" ]
  nmf t.h5 --clusters c.h5 -o m2.h5 --terms 2 --iterations 5 -q
  export-textures m2.h5 -o a --overwrite -q
  assert_exist a/F_01.exr
  assert_not_exist a/F_02.exr
  assert_not_exist a/H_03.exr
}

# bats test_tags=bad-input
@test "errors: truncated model, responses, another model's evaluation, existing output" {
  model
  head -c 20000 m.h5 > cut.h5
  run export-textures cut.h5 -o out
  assert_failure 1
  assert_output --partial "'cut.h5'"
  assert_output --partial "truncated"
  assert_not_exist out
  run export-textures t.h5 -o out
  assert_failure 1
  assert_output --partial "'t.h5' holds measured responses, not a compact model; factor it first"
  assert_not_exist out
  nmf t.h5 -o other.h5 --terms 2 --iterations 5 -q
  sss-eval other.h5 t.h5 -o other-errors.exr -q
  run export-textures m.h5 --evaluation other-errors.exr -o out
  assert_failure 1
  assert_output --partial "evaluates 'other.h5', not this model 'm.h5'"
  assert_not_exist out
  export-textures m.h5 -o out -q
  run export-textures m.h5 -o out
  assert_failure 2
  assert_output --partial "already holds exported textures; pass --overwrite"
  touch plain
  run export-textures m.h5 -o plain --overwrite
  assert_failure 1
  assert_output --partial "exists and is not a folder"
}

@test "killed at any moment (SIGKILL in a loop): the old textures or the new ones, whole" {
  model
  nmf t.h5 --clusters c.h5 -o m2.h5 --terms 2 --iterations 5 -q
  export-textures m.h5 -o out -q
  # Odd runs export 2 terms, even ones 4.
  write() { exec export-textures "$( (( $1 % 2 )) && echo m2.h5 || echo m.h5)" -o out --overwrite -q; }
  sigkill_loop 30 200 "assert_whole_set out/material.json" write
  export-textures m.h5 -o out --overwrite -q
  assert_whole_set out/material.json
  [ -z "$(find . -maxdepth 1 -name '.out.tmp-*')" ]
}
