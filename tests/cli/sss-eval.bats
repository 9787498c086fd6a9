#!/usr/bin/env bats
# sss-eval: a model against reference responses (Table 1 figures, error map, rows).

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"

# bats test_tags=bad-input
@test "usage: --help and --version exit 0, bad arguments exit 2" {
  run sss-eval --help
  assert_success
  assert_output --partial "--markdown"
  run sss-eval --version
  assert_success
  assert_output --regexp "sss-eval \(translucent\) [0-9.]+"
  run sss-eval
  assert_failure 2
  run sss-eval m.h5 -o e.exr
  assert_failure 2
  assert_output --partial "reference is required"
  run sss-eval m.h5 r.h5
  assert_failure 2
  assert_output --partial "--output is required"
  run sss-eval m.h5 r.h5 -o e.exr --frobnicate
  assert_failure 2
}

@test "truth against itself: zero error, ratio 1, valid manifest, map, JSON and table row" {
  rig-sim truth "$materials/checker4.json" -o truth.h5
  run sss-eval truth.h5 truth.h5 -o errors.exr --json row.json --markdown table.md
  assert_success
  assert_output --partial "truth: relative error 0.000000 / 0.000000 / 0.000000, ratio 1/1"
  validate errors.exr.json
  run sss-info errors.exr
  assert_success
  assert_output --partial "size: 32x32"
  run /usr/bin/python3 -c "
import json; r = json.load(open('row.json'))
assert r['relative_error'] == {'min': 0, 'avg': 0, 'max': 0}, r
assert r['rmse'] == 0 and r['psnr_db'] is None and r['ratio'] == 1, r
assert r['original_bytes'] == 32 * 32 * 15 * 15 * 3 * 4 == r['factored_bytes'], r
assert r['method'] == 'responses' and r['name'] == 'truth', r"
  assert_success
  run cat table.md
  assert_line --index 0 --partial "| name | method | grid | K |"
  assert_line --index 2 --partial "| truth | responses | 32x32 | 15 | 2.76 MB | 2.76 MB | 1/1 |"
}

@test "another material as the model: its errors; rows are added and replaced by name" {
  rig-sim truth "$materials/checker4.json" -o truth.h5
  rig-sim truth "$materials/checker8.json" -o other.h5
  sss-eval truth.h5 truth.h5 -o exact.exr --markdown table.md
  run sss-eval other.h5 truth.h5 -o errors.exr --name checker8 --json - --markdown table.md -q
  assert_success
  run /usr/bin/python3 -c "
import json, sys; r = json.loads(sys.argv[1])
e = r['relative_error']
assert 0 <= e['min'] <= e['avg'] <= e['max'] and e['max'] > 0.1, e
assert r['psnr_db'] > 0 and r['rmse'] > 0, r" "$output"
  assert_success
  [ "$(wc -l < table.md)" = 4 ]
  sss-eval other.h5 truth.h5 -o errors.exr --name checker8 --markdown table.md --overwrite
  [ "$(wc -l < table.md)" = 4 ]
  grep -q '^| checker8 | responses |' table.md
  echo "# my notes" > notes.md
  run sss-eval other.h5 truth.h5 -o e2.exr --markdown notes.md
  assert_failure 1
  assert_output --partial "'notes.md' is not a table that sss-eval writes"
}

@test "relighting: zero for the reference itself; the pairs in --relight-dir; bad projections refused" {
  rig-sim truth "$materials/checker4.json" -o truth.h5
  rig-sim truth "$materials/checker8.json" -o other.h5
  mkdir relit
  run sss-eval truth.h5 truth.h5 -o exact.exr --json exact.json -q
  assert_success
  [[ $(jq -c '[.relighting.projections[].name]' exact.json) == '["white","stripes-2","stripes-8","checker-8"]' ]] || false
  [[ $(jq '.relighting.mean' exact.json) == 0 ]] || false
  [[ $(jq '.negative.count' exact.json) == 0 ]] || false
  natural="$TL_SOURCE_DIR/examples/projections/astronaut.png"
  run sss-eval other.h5 truth.h5 -o e.exr --projection "natural=$natural" --relight-dir relit \
    --json row.json --markdown table.md
  assert_success
  assert_output --partial "projections)"
  validate e.exr.json
  # The wrong material relights wrong under every projection; the squared reading is the square.
  run /usr/bin/python3 -c "
import json; r = json.load(open('row.json'))
p = r['relighting']['projections']
assert [x['name'] for x in p] == ['white', 'stripes-2', 'stripes-8', 'checker-8', 'natural'], p
assert all(x['relative_error'] > 0.01 for x in p), p
assert abs(r['relighting']['mean'] - sum(x['relative_error'] for x in p) / 5) < 1e-12
assert abs(r['relative_error_squared']['max'] - r['relative_error']['max'] ** 2) < 1e-9, r"
  assert_success
  for p in white stripes-2 stripes-8 checker-8 natural; do
    for f in reference model; do
      assert_exist "relit/$p-$f.exr"
      assert_exist "relit/$p-$f.png"
    done
  done
  [[ $(jq '[.outputs[].path] | length' e.exr.json) == 23 ]] || false
  # The row's last columns: negatives and the relighting mean.
  grep -q '| 0% | 0\.[0-9]\{4\} |$' table.md
  run sss-eval other.h5 truth.h5 -o x.exr --projection natural
  assert_failure 2
  assert_output --partial "NAME=FILE"
  run sss-eval other.h5 truth.h5 -o x.exr --projection "white=$natural"
  assert_failure 2
  assert_output --partial "standard one"
  run sss-eval other.h5 truth.h5 -o x.exr --projection nat=missing.png
  assert_failure 1
  assert_output --partial "missing.png"
  run sss-eval other.h5 truth.h5 -o x.exr --no-relight --relight-dir relit
  assert_failure 2
  run sss-eval other.h5 truth.h5 -o x.exr --relight-dir nowhere
  assert_failure 1
  assert_output --partial "create it"
  assert_not_exist x.exr
  run sss-eval other.h5 truth.h5 -o y.exr --no-relight --json y.json -q
  assert_success
  [[ $(jq '.relighting' y.json) == null ]] || false
}

@test "the relative-error map is deterministic and restat keeps it" {
  rig-sim truth "$materials/checker4.json" -o truth.h5
  rig-sim truth "$materials/checker8.json" -o other.h5
  sss-eval other.h5 truth.h5 -o a.exr
  sss-eval other.h5 truth.h5 -o b.exr --threads 1
  cmp a.exr b.exr
  touch -d 2020-01-01 a.exr
  sss-eval other.h5 truth.h5 -o a.exr --overwrite
  [ "$(stat -c %Y a.exr)" = "$(date -d 2020-01-01 +%s)" ]
}

@test "a chain: truth -> cluster, and the clusters file is refused as a model" {
  rig-sim truth "$materials/checker4.json" -o truth.h5
  cluster truth.h5 --clusters 2 -o clusters.h5
  run sss-eval clusters.h5 truth.h5 -o e.exr
  assert_failure 1
  assert_output --partial "'clusters.h5' is a clusters/1 file, not a model"
  assert_not_exist e.exr
}

# resized FILE EDIT: checker4 with its top-level grid edited by the Python statement EDIT.
resized() {
  /usr/bin/python3 - "$materials/checker4.json" "$2" > "$1" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
d.pop("presets")
exec(sys.argv[2])
print(json.dumps(d))
PY
}

# bats test_tags=bad-input
@test "errors: mismatched reference, truncated responses, existing output" {
  rig-sim truth "$materials/checker4.json" -o truth.h5
  resized wide.json 'd["grid"]["width"] = 24'
  resized k11.json 'd["kernel_size"] = 11'
  rig-sim truth wide.json -o wide.h5
  rig-sim truth k11.json -o k11.h5
  run sss-eval wide.h5 truth.h5 -o e.exr
  assert_failure 1
  assert_output --partial "model 'wide.h5' covers a 24x32 grid with K = 15, reference 'truth.h5' a 32x32 grid with K = 15; compare a model with the responses it was fitted to"
  run sss-eval truth.h5 k11.h5 -o e.exr
  assert_failure 1
  assert_output --partial "covers a 32x32 grid with K = 15, reference 'k11.h5' a 32x32 grid with K = 11"
  assert_not_exist e.exr
  head -c 1000000 truth.h5 > cut.h5
  run sss-eval cut.h5 truth.h5 -o e.exr
  assert_failure 1
  assert_output --partial "'cut.h5'"
  assert_output --partial "truncated"
  run sss-eval truth.h5 cut.h5 -o e.exr
  assert_failure 1
  assert_output --partial "truncated"
  assert_not_exist e.exr
  sss-eval truth.h5 truth.h5 -o e.exr
  run sss-eval truth.h5 truth.h5 -o e.exr
  assert_failure 2
  assert_output --partial "exists; pass --overwrite"
  run sss-eval truth.h5 truth.h5 -o truth.h5 --overwrite
  assert_failure 2
  assert_output --partial "is also an input"
}

@test "killed at any moment (SIGKILL in a loop): every output whole; a complete run agrees with its manifest" {
  rig-sim truth "$materials/checker4.json" -o truth.h5 -q
  rig-sim truth "$materials/checker8.json" -o other.h5 -q
  mkdir relit
  outputs=(-o e.exr --json row.json --markdown table.md --relight-dir relit --name m --overwrite)
  # The outputs of a complete run of each model, to tell a whole file from a torn one.
  for model in truth other; do
    sss-eval "$model.h5" truth.h5 "${outputs[@]}" -q
    mkdir "$model-run"
    cp -r e.exr row.json table.md relit "$model-run/"
  done
  files=(e.exr row.json table.md relit/*)
  # Every file is renamed into place only once all are written, but the renames are one after
  # another (docs/tools/sss-eval.md): each file is whole, a set is checked only when complete.
  write() { exec sss-eval "$( (( $1 % 2 )) && echo other.h5 || echo truth.h5)" truth.h5 "${outputs[@]}" -q; }
  sigkill_loop 20 800 'assert_each_whole truth-run other-run "${files[@]}"' write
  sss-eval other.h5 truth.h5 "${outputs[@]}" -q
  assert_recorded_hashes e.exr.json
  assert_no_temporaries
}
