#!/usr/bin/env bats
# cluster: k-means of the responses' radial fall-off into basis materials, per-cluster kernels.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"

# bats test_tags=bad-input
@test "usage: --help and --version exit 0, bad arguments exit 2" {
  run cluster --help
  assert_success
  assert_output --partial "--clusters"
  assert_output --partial "--kernel"
  run cluster --version
  assert_success
  assert_output --regexp "cluster \(translucent\) [0-9.]+"
  run cluster
  assert_failure 2
  run cluster t.h5 -o c.h5
  assert_failure 2
  assert_output --partial "--clusters is required"
  run cluster t.h5 --clusters two -o c.h5
  assert_failure 2
  assert_output --partial "--clusters"
  run cluster t.h5 --clusters 0 -o c.h5
  assert_failure 2
  run cluster t.h5 --clusters 2 --bogus -o c.h5
  assert_failure 2
}

# bats test_tags=bad-input
@test "bad option values are usage errors naming the value" {
  rig-sim truth "$materials/checker4.json" -o t.h5
  run cluster t.h5 --clusters 2 --kernel median -o c.h5
  assert_failure 2
  assert_output --partial "kernel mode 'median' is not 'mean' or 'max'"
  run cluster t.h5 --clusters 2 --normalise albedo -o c.h5
  assert_failure 2
  assert_output --partial "--normalise: 'albedo' is not one of"
  run cluster t.h5 --clusters 2 --eps -1 -o c.h5
  assert_failure 2
  assert_output --partial "eps must be a finite number >= 0"
  assert_not_exist c.h5
}

@test "checker4: two clusters of 512 points, a valid clusters.h5 and manifest" {
  rig-sim truth "$materials/checker4.json" -o t.h5
  run cluster t.h5 --clusters 2 -o c.h5
  assert_success
  assert_output --partial "2 clusters of 512, 512 points in c.h5"
  validate c.h5.json
  run sss-info --expect clusters --require /labels:int32:32,32 \
    --require /kernels:float32:2,15,15,3 --require /features:float32:32,32,24 c.h5
  assert_success
  run /usr/bin/python3 -c "
import json; m = json.load(open('c.h5.json'))
assert m['stats']['sizes'] == [512, 512], m['stats']
assert m['kernel_mode'] == 'mean' and m['clusters'] == 2 and m['grid'] == [32, 32], m"
  assert_success
  # The clusters are the checkerboard's cells (8 x 8 points), whatever their numbering.
  h5dump -d /labels -y -w 0 -o labels.txt c.h5 > /dev/null
  run /usr/bin/python3 -c "
labels = [int(v) for v in open('labels.txt').read().replace(',', ' ').split()]
assert len(labels) == 1024, len(labels)
cell = [(i % 32 // 8 + i // 32 // 8) % 2 for i in range(1024)]
assert all((l == labels[0]) == (c == cell[0]) for l, c in zip(labels, cell)), labels"
  assert_success
}

@test "same seed, same bytes; restat keeps an identical file; other threads, same bytes" {
  rig-sim truth "$materials/onyx-lines.json" -o t.h5
  cluster t.h5 --clusters 2 -o a.h5 --seed 5
  cluster t.h5 --clusters 2 -o b.h5 --seed 5 --threads 1
  cmp a.h5 b.h5
  touch -d 2020-01-01 a.h5
  cluster t.h5 --clusters 2 -o a.h5 --seed 5 --overwrite
  [ "$(stat -c %Y a.h5)" = "$(date -d 2020-01-01 +%s)" ]
}

@test "max kernels and other options are recorded in the manifest" {
  rig-sim truth "$materials/checker8.json" -o t.h5
  run cluster t.h5 --clusters 3 --kernel max --eps 1e-4 --normalise channel-peak --log \
    --attempts 2 -o c.h5
  assert_success
  validate c.h5.json
  run /usr/bin/python3 -c "
import json; m = json.load(open('c.h5.json'))
assert m['kernel_mode'] == 'max' and m['eps'] == 1e-4, m
assert m['feature'] == {'size': 24, 'normalise': 'channel-peak', 'log': True}, m['feature']
assert m['params']['attempts'] == 2 and sum(m['stats']['sizes']) == 1024, m"
  assert_success
}

# bats test_tags=bad-input
@test "errors: more clusters than points, truncated or foreign input, existing output" {
  rig-sim truth "$materials/homogeneous.json" -o t.h5
  run cluster t.h5 --clusters 1025 -o c.h5
  assert_failure 1
  assert_output --partial "cannot make 1025 clusters of 1024 measured points; ask for at most 1024 clusters"
  assert_not_exist c.h5
  head -c 1000000 t.h5 > cut.h5
  run cluster cut.h5 --clusters 2 -o c.h5
  assert_failure 1
  assert_output --partial "'cut.h5'"
  assert_output --partial "truncated"
  assert_not_exist c.h5
  cluster t.h5 --clusters 1 -o c.h5
  run cluster c.h5 --clusters 1 -o d.h5
  assert_failure 1
  assert_output --partial "'c.h5' is not a responses file"
  run cluster t.h5 --clusters 1 -o c.h5
  assert_failure 2
  assert_output --partial "exists; pass --overwrite"
  run cluster missing.h5 --clusters 1 -o e.h5
  assert_failure 1
  assert_output --partial "missing.h5"
}
