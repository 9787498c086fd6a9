#!/usr/bin/env bats
# examples/python/rd.py: a model's Rd(xi, xo) from h5py and numpy alone, checked against
# relight's rendering of a one-pixel projection (which is that response).

load test_helper

rd() {
  /usr/bin/python3 "$TL_SOURCE_DIR/examples/python/rd.py" "$@"
}

@test "rd.py: Rd of nmf, knmf and svd-ga (ID3) models agrees with relight" {
  rig-sim truth "$TL_SOURCE_DIR/examples/materials/checker4.json" -o truth.h5 --quiet
  cluster truth.h5 --clusters 2 -o clusters.h5 --quiet
  nmf truth.h5 --clusters clusters.h5 --terms 4 --iterations 10 -o model-nmf.h5 --quiet
  knmf truth.h5 --clusters clusters.h5 --terms 3 --iterations 5 --start-iterations 5 -o model-knmf.h5 --quiet
  svd-ga truth.h5 --terms 2 --transform 3 --population 6 --generations 2 --refine 4 -o model-svdga.h5 --quiet
  [[ $(jq .transform_id model-svdga.h5.json) == 3 ]] || false
  for m in nmf knmf svdga; do
    # A lit point near an edge: part of its window falls outside the grid.
    run rd model-$m.h5 9 1 --light light-$m.png
    assert_success
    assert_output --partial "lit point (9, 1), K = 15"
    relight model-$m.h5 light-$m.png --fit resize -o relit-$m.exr --quiet
    run rd model-$m.h5 9 1 --relit relit-$m.exr
    assert_success
    assert_output --partial "largest difference"
  done
  run rd model-nmf.h5 9 1 --xo 10 2
  assert_success
  assert_output --regexp 'Rd\(\(9, 1\), \(10, 2\)\) = R [0-9.e-]+ G [0-9.e-]+ B [0-9.e-]+'
  # The check can fail: another point's rendering differs.
  rd model-nmf.h5 20 20 --light other.png > /dev/null
  relight model-nmf.h5 other.png --fit resize -o other.exr --quiet
  run rd model-nmf.h5 9 1 --relit other.exr
  assert_failure 1
}

@test "rd.py: a point off the grid, a file that is not a model, a missing file: clear errors" {
  rig-sim truth "$TL_SOURCE_DIR/examples/materials/checker4.json" -o truth.h5 --quiet
  nmf truth.h5 --terms 2 --iterations 3 -o model-nmf.h5 --quiet
  run rd model-nmf.h5 40 0
  assert_failure 1
  assert_output --partial "outside the 32 x 32 grid"
  run rd truth.h5 1 1
  assert_failure 1
  assert_output --partial "pass a model-nmf, model-knmf or model-svdga file"
  run rd nothing.h5 1 1
  assert_failure 1
  assert_output --partial "does not exist"
}
