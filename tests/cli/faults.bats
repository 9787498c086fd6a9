#!/usr/bin/env bats
# Faults around the outputs: a full filesystem, a folder that turns read-only, SIGKILL while
# nmf writes its model, two `make demo` runs on one folder, and paths with a space. Each ends in
# a clear error with the old output intact and no temporaries left.

load test_helper

materials="$TL_SOURCE_DIR/examples/materials"
fast=(--terms 8 --iterations 30)

# A small tmpfs at ./small (root only: CI runs as root), unmounted after the test.
mount_small() {
  [[ $(id -u) == 0 ]] || skip "mounting a tmpfs needs root"
  mkdir small
  mount -t tmpfs -o "size=$1" tmpfs small || skip "cannot mount a tmpfs here"
}

teardown() {
  if mountpoint -q small 2>/dev/null; then umount small; fi
  /usr/bin/python3 "$TL_SOURCE_DIR/tests/validate_manifests.py" --manifests \
    "$TL_SOURCE_DIR/schemas" "$BATS_TEST_TMPDIR"
}

@test "a full filesystem: a clear error, the old model intact, no temporaries" {
  mount_small 1M
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
  nmf t.h5 -o small/m.h5 --terms 2 --iterations 5 -q
  cp small/m.h5 old.h5
  # Fill what is left but 16 KiB: too little for a model of 8 terms (about 200 KB).
  free_kb=$(df --output=avail -k small | tail -1)
  dd if=/dev/zero of=small/filler bs=1k count=$(( free_kb - 16 )) status=none
  run nmf t.h5 -o small/m.h5 "${fast[@]}" --overwrite
  assert_failure 1
  assert_output --regexp "^nmf: error: .*small/m.h5"
  assert_output --partial "disk is not full"
  cmp small/m.h5 old.h5
  [[ -z $(find small -name '.*tmp*') ]] || false
}

@test "an output folder that is read-only: a clear error, the old files intact" {
  mount_small 4M
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
  nmf t.h5 -o small/m.h5 --terms 2 --iterations 5 -q
  export-textures small/m.h5 -o small/textures -q
  cp small/m.h5 old.h5
  mount -o remount,ro small
  run nmf t.h5 -o small/m.h5 "${fast[@]}" --overwrite
  assert_failure 1
  assert_output "nmf: error: output folder 'small' is not writable; choose another output path or fix its permissions"
  run export-textures small/m.h5 -o small/textures --overwrite
  assert_failure 1
  assert_output --regexp "^export-textures: error: .*not writable"
  cmp small/m.h5 old.h5
  assert_whole_set small/textures/material.json
}

@test "SIGKILL at any moment while nmf writes: the old model or the new one, whole" {
  rig-sim truth "$materials/checker4.json" -o t.h5 -q
  nmf t.h5 -o old.h5 --terms 2 --iterations 5 -q
  nmf t.h5 -o new.h5 "${fast[@]}" -q
  cp old.h5 m.h5
  # Each run starts from the old model; after the kill m.h5 is one of the two, byte for byte.
  write() { exec nmf t.h5 -o m.h5 "${fast[@]}" --overwrite -q; }
  sigkill_loop 20 600 "{ cmp -s m.h5 old.h5 || cmp -s m.h5 new.h5; } && cp old.h5 m.h5" write
  nmf t.h5 -o m.h5 "${fast[@]}" --overwrite -q
  cmp m.h5 new.h5
  # The killed runs' temporaries are swept by the next writer of m.h5.
  [[ -z $(find . -maxdepth 1 -name '.m.h5.tmp-*') ]] || false
}

@test "two make demo runs on one folder: the second refuses at once; a space is refused" {
  unset MAKEFLAGS MFLAGS MAKELEVEL
  mkdir demo
  flock demo/.lock sleep 30 &
  holder=$!
  for _ in $(seq 1 50); do
    flock --nonblock demo/.lock true 2>/dev/null || break
    sleep 0.1
  done
  run make --no-print-directory -C "$TL_SOURCE_DIR" demo DEMO_OUT="$PWD/demo"
  kill "$holder"
  assert_failure
  assert_output --partial "make demo: error: another make demo is writing $PWD/demo; wait for it to finish or pass another DEMO_OUT"
  [[ $(ls -A demo) == .lock ]] || false
  run make --no-print-directory -C "$TL_SOURCE_DIR" demo DEMO_OUT="$PWD/my demo"
  assert_failure
  assert_output --partial "make demo: error: DEMO_OUT '$PWD/my demo' holds a space"
  [[ ! -e "my demo" && ! -e my ]] || false
  run make --no-print-directory -f "$TL_SOURCE_DIR/examples/marble/Makefile" OUT="$PWD/my out" \
    BIN="$TL_BIN"
  assert_failure
  assert_output --partial "OUT '$PWD/my out' is empty or holds a space"
}
