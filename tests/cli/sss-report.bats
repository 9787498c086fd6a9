#!/usr/bin/env bats
# sss-report: the figures of a chain's manifests gathered into report.json (report/1).

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"

# bats test_tags=bad-input
@test "usage: --help teaches, nothing to report and bad arguments exit 2" {
  run sss-report --help
  assert_success
  assert_output --partial "--method"
  assert_output --partial "NAME MODEL EVAL [EVAL_TRUTH]"
  run sss-report --version
  assert_success
  run sss-report -o report.json
  assert_failure 2
  assert_output --partial "nothing to report"
  run sss-report --method nmf m.h5 -o report.json
  assert_failure 2
  assert_output --partial "NAME MODEL EVAL [EVAL_TRUTH]"
  run sss-report --method nmf m.h5 e.exr -o report.json
  assert_failure 1
  assert_output --partial "does not exist"
  assert_not_exist report.json
}

@test "a model scored against measured and true responses: every figure from the manifests" {
  # Two different materials of one grid stand for 'measured' and 'truth', so that the test
  # tells which evaluation fed which field.
  rig-sim truth "$materials/marble.json" -o truth.h5 --quiet
  rig-sim truth "$materials/checker4.json" -o measured.h5 --quiet
  nmf measured.h5 --terms 4 --iterations 20 -o model-nmf.h5 --quiet
  sss-eval model-nmf.h5 measured.h5 -o eval.exr --quiet
  sss-eval model-nmf.h5 truth.h5 -o eval-truth.exr --quiet
  run sss-report --method nmf model-nmf.h5 eval.exr eval-truth.exr -o report.json --markdown report.md --overwrite
  assert_success
  validate report.json
  run /usr/bin/python3 -c "
import json
r = json.load(open('report.json')); e = json.load(open('eval.exr.json'))['stats']
t = json.load(open('eval-truth.exr.json'))['stats']; m = r['methods'][0]
assert r['schema'] == 'report/1' and len(r['methods']) == 1, r
assert m['name'] == 'nmf' and m['method'] == 'nmf' and m['terms'] == 4 and m['clusters'] == 1, m
assert m['resolution'] == [32, 32] and m['kernel_size'] == 15, m
assert m['rel_error'] == e['relative_error'] and m['rel_error_vs_truth'] == t['relative_error'], m
assert m['rel_error'] != m['rel_error_vs_truth'], m
assert m['rmse'] == e['rmse'] and m['ratio'] == e['ratio'] and m['seconds'] > 0, m
assert r['acquisition']['responses_vs_truth'] is None, r['acquisition']"
  assert_success
  grep -q "| nmf | 4 | 1 | 32x32 | 15 |" report.md
  # An identical re-run keeps the file and its mtime.
  before=$(stat -c %.9Y report.json)
  sleep 1.1
  run sss-report --method nmf model-nmf.h5 eval.exr eval-truth.exr -o report.json --markdown report.md --overwrite
  assert_success
  [[ "$(stat -c %.9Y report.json)" == "$before" ]] || false
}

# bats test_tags=bad-input
@test "an evaluation of an older version of the model is refused; nothing is written" {
  rig-sim truth "$materials/checker4.json" -o truth.h5 --quiet
  nmf truth.h5 --terms 2 --iterations 5 -o model-nmf.h5 --quiet
  sss-eval model-nmf.h5 truth.h5 -o eval.exr --quiet
  nmf truth.h5 --terms 3 --iterations 5 -o model-nmf.h5 --overwrite --quiet
  run sss-report --method nmf model-nmf.h5 eval.exr -o report.json
  assert_failure 1
  assert_output --partial "scored another version of"
  assert_output --partial "re-run sss-eval"
  assert_not_exist report.json
  run sss-report --method nmf truth.h5 eval.exr -o report.json
  assert_failure 1
  assert_output --partial "not the manifest of a model"
}
