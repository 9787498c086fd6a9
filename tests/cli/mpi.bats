#!/usr/bin/env bats
# The factor tools under mpirun (tl::mpi, docs/scaling.md): cluster, nmf, knmf, svd-ga and tsvd write the same
# file for any number of processes, the root alone writes, a failing process ends them all,
# and a tool that does not share its work refuses to run as several copies. Skipped in a build
# without MPI.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"

setup() {
  cd "$BATS_TEST_TMPDIR" || return 1
  if [[ ${TL_MPI:-ON} == OFF ]]; then
    skip "this build has no MPI (cmake -DTL_MPI=ON builds it)"
  fi
  mpiexec=${TL_MPIEXEC:-$(command -v mpirun || true)}
  [[ -x $mpiexec ]] || skip "no mpirun: scripts/install-deps.sh installs openmpi-bin"
  # More processes than cores, as root in CI, one thread each; no cross-memory attach, which
  # containers often forbid.
  launch=("$mpiexec" --oversubscribe --allow-run-as-root --mca btl_vader_single_copy_mechanism none
    -x OMP_NUM_THREADS=1)
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
}

# same_model P ONE OUT TOOL ARGS...: TOOL ARGS under P processes writes OUT, the same bytes as
# the single process's ONE, with the same stats in its manifest.
same_model() {
  local p=$1 one=$2 out=$3 tool=$4
  shift 4
  run "${launch[@]}" -np "$p" "$TL_BIN/$tool" "$@" -o "$out" -q
  assert_success
  cmp "$one" "$out"
  diff <(jq -c .stats "$one.json") <(jq -c .stats "$out.json")
}

@test "tsvd: mpirun -np 1 to 4 writes the single-process model, byte for byte" {
  run tsvd t.h5 --rank 6 -o one.h5 -q
  assert_success
  [[ $(jq -r '.timing.processes // "none"' one.h5.json) == none ]] || false
  for p in 1 2 3 4; do
    run "${launch[@]}" -np "$p" "$TL_BIN/tsvd" t.h5 --rank 6 -o "p$p.h5" -q
    assert_success
    cmp one.h5 "p$p.h5"
    [[ $(jq -r .outputs[0].hash one.h5.json) == "$(jq -r .outputs[0].hash "p$p.h5.json")" ]] || false
  done
  # Each process's peak memory in the root's manifest.
  [[ $(jq -r .timing.processes p4.h5.json) == 4 ]] || false
  [[ $(jq -r '.timing.peak_rss_mb_per_process | length' p4.h5.json) == 4 ]] || false
  jq -e '.timing.peak_rss_mb_per_process | all(. > 1)' p4.h5.json
}

@test "tsvd: more processes than slices of rows, shared unevenly or left idle" {
  # 32 rows in 16 slices: 5 processes share them unevenly, 17 leave one idle.
  run tsvd t.h5 --rank 3 -o one.h5 -q
  assert_success
  for p in 5 17; do
    run "${launch[@]}" -np "$p" "$TL_BIN/tsvd" t.h5 --rank 3 -o "p$p.h5" -q
    assert_success
    cmp one.h5 "p$p.h5"
  done
}

@test "cluster: mpirun -np 2 to 4 and 17 writes the single-process clusters, byte for byte" {
  for kernel in mean max; do
    run cluster t.h5 --clusters 2 --kernel "$kernel" --eps 1e-4 -o "one-$kernel.h5" -q
    assert_success
    for p in 2 3 4; do
      same_model "$p" "one-$kernel.h5" "p$p-$kernel.h5" cluster t.h5 --clusters 2 \
        --kernel "$kernel" --eps 1e-4
    done
  done
  [[ $(jq -r .timing.processes p4-max.h5.json) == 4 ]] || false
  # More processes than slices: one is left without rows, yet gets the labels and kernels.
  run "${launch[@]}" -np 17 "$TL_BIN/cluster" t.h5 --clusters 2 --kernel max --eps 1e-4 \
    -o p17.h5 -q
  assert_success
  cmp one-max.h5 p17.h5
}

@test "nmf: mpirun -np 1 to 5 writes the single-process model, byte for byte, either scheme" {
  run cluster t.h5 --clusters 2 --eps 1e-4 -o c.h5 -q
  assert_success
  for scheme in cd mu; do
    # 30 iterations: coordinate descent's H half (from the 11th) reads F across the slices.
    args=(t.h5 --clusters c.h5 --terms 4 --iterations 30 --tolerance 0 --scheme "$scheme")
    run nmf "${args[@]}" -o "one-$scheme.h5" -q
    assert_success
    # 32 rows in tiles of 8: 4 slices of block rows; the fifth process has none.
    for p in 1 2 3 4 5; do
      same_model "$p" "one-$scheme.h5" "p$p-$scheme.h5" nmf "${args[@]}"
    done
  done
  [[ $(jq -r .timing.processes p4-cd.h5.json) == 4 ]] || false
  [[ $(jq -r '.timing.peak_rss_mb_per_process | length' p4-cd.h5.json) == 4 ]] || false
}

@test "nmf: 16 slices shared unevenly, streamed on one process and in memory on three" {
  run cluster t.h5 --clusters 2 --eps 1e-4 -o c.h5 -q
  assert_success
  # Tiles of 2: 16 block rows, one slice each; 3 processes hold 6, 5 and 5 of them. A budget
  # that one process's responses do not fit, and a third of them do.
  args=(t.h5 --clusters c.h5 --terms 3 --iterations 15 --tile 2 --memory-mb 36)
  run nmf "${args[@]}" -o one.h5 -q
  assert_success
  [[ $(jq -r .stats.streamed one.h5.json) == true ]] || false
  run "${launch[@]}" -np 3 "$TL_BIN/nmf" "${args[@]}" -o p3.h5 -q
  assert_success
  [[ $(jq -r .stats.streamed p3.h5.json) == false ]] || false
  cmp one.h5 p3.h5
}

@test "knmf: mpirun -np 1 to 5 and 17 writes the single-process model, byte for byte" {
  run cluster t.h5 --clusters 2 --eps 1e-4 -o c.h5 -q
  assert_success
  # 32 rows in 16 slices: rows r = 2 past each slice are read for its exit points; V sums over
  # every slice. 17 processes leave one without rows.
  for balance in responses none; do
    args=(t.h5 --clusters c.h5 --terms 4 --start-iterations 12 --iterations 15 --tolerance 0
      --balance "$balance")
    run knmf "${args[@]}" -o "one-$balance.h5" -q
    assert_success
    for p in 1 2 3 4 5 17; do
      [[ $balance == none && $p == 17 ]] && continue
      same_model "$p" "one-$balance.h5" "p$p-$balance.h5" knmf "${args[@]}"
    done
  done
  [[ $(jq -r .timing.processes p4-none.h5.json) == 4 ]] || false
}

@test "svd-ga: mpirun -np 1 to 5 and 17 writes the single-process model, byte for byte" {
  # 1024 matrix rows in 16 slices; every fitness evaluation sums over all of them. With
  # --fitness-rows the search's rows stay with the processes that hold them.
  for rows in 0 300; do
    args=(t.h5 --terms 3 --population 8 --generations 3 --fitness-rows "$rows")
    run svd-ga "${args[@]}" -o "one-$rows.h5" -q
    assert_success
    for p in 1 2 3 4 5 17; do
      [[ $rows == 300 && $p == 17 ]] && continue
      same_model "$p" "one-$rows.h5" "p$p-$rows.h5" svd-ga "${args[@]}"
    done
  done
  [[ $(jq -r .timing.processes p4-0.h5.json) == 4 ]] || false
}

@test "pipelines/factor.mk LAUNCH runs the factor steps under mpirun: the same files, nothing re-run" {
  factor=(-f "$TL_SOURCE_DIR/pipelines/factor.mk" BIN="$TL_BIN" RESPONSES=t.h5 OUT=out CLUSTERS=1
    TERMS=4 KNMF_ITERATIONS=10 KNMF_START_ITERATIONS=10 SVDGA_POPULATION=6 SVDGA_GENERATIONS=2)
  models=(clusters model-nmf model-knmf model-svdga model-tsvd)
  targets=(out/factor/model-tsvd.h5 out/factor/model-knmf.h5 out/factor/model-svdga.h5)
  run make "${factor[@]}" "${targets[@]}"
  assert_success
  for f in "${models[@]}"; do
    cp "out/factor/$f.h5" "one-$f.h5"
    rm "out/factor/$f.h5.json"
    touch "out/factor/$f.h5" -d '2000-01-01'
  done
  run make "${factor[@]}" "${targets[@]}" LAUNCH="${launch[*]} -np 3"
  assert_success
  assert_output --partial "-np 3 $TL_BIN/cluster --params"
  assert_output --partial "-np 3 $TL_BIN/nmf --params"
  assert_output --partial "-np 3 $TL_BIN/knmf --params"
  assert_output --partial "-np 3 $TL_BIN/svd-ga --params"
  assert_output --partial "-np 3 $TL_BIN/tsvd t.h5"
  for f in "${models[@]}"; do
    cmp "one-$f.h5" "out/factor/$f.h5"
    [[ $(jq -r .timing.processes "out/factor/$f.h5.json") == 3 ]] || false
  done
  # Another launcher is not a change: nothing to do with or without it.
  run make -q "${factor[@]}" "${targets[@]}"
  assert_success
}

# Not tagged bad-input: the sanitized run (make test-sanitized) launches no processes.
@test "bad input under mpirun: one error, no output; a tool that does not share refuses" {
  head -c 100000 t.h5 > cut.h5
  run "${launch[@]}" -np 2 "$TL_BIN/tsvd" cut.h5 --rank 6 -o x.h5
  assert_failure
  assert_output --partial "tsvd: error: 'cut.h5' is truncated"
  [[ $(grep -c "tsvd: error:" <<< "$output") == 1 ]] || false
  assert_not_exist x.h5
  assert_not_exist x.h5.json
  # A usage error is every process's: said once, exit 2.
  run "${launch[@]}" -np 2 "$TL_BIN/tsvd" t.h5 --rank 0 -o x.h5
  assert_failure
  [[ $(grep -c "tsvd: error: --rank: 0 is out of range" <<< "$output") == 1 ]] || false
  # An error on one process alone (its machine's disk holds the output) ends them all.
  mkdir a b
  cp t.h5 a/
  cp t.h5 b/
  touch b/x.h5
  run timeout 120 "${launch[@]}" -np 1 --wdir "$PWD/a" "$TL_BIN/tsvd" t.h5 --rank 3 -o x.h5 : \
    -np 1 --wdir "$PWD/b" "$TL_BIN/tsvd" t.h5 --rank 3 -o x.h5
  assert_failure 2
  assert_output --partial "tsvd: error: process 1: output 'x.h5' exists"
  assert_not_exist a/x.h5
  run "${launch[@]}" -np 2 "$TL_BIN/sss-info" t.h5
  assert_failure
  assert_output --partial "sss-info runs as one process, and 2 copies of it were started"
  assert_output --partial "run it without mpirun or srun"
}
