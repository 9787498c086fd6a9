#!/usr/bin/env bats
# sss-info: usage, describing HDF5 files, OpenEXR images and manifests, the checks
# (--expect, --require, --verify), and damaged or wrong files.

load test_helper
bats_require_minimum_version 1.5.0

small=(--projector 320x240 --roi 40,30,200,160 --spacing 7 --dot-spacing 24)

# h5_fixture FILE: /responses float32 [2, 3, 4, 4, 3], /mask uint8 [4, 4] and
# /meta/gains float64 [3], written with HDF5's own h5import (no tool writes HDF5 yet).
h5_fixture() {
  seq 288 > responses.txt
  seq 16 > mask.txt
  printf '0.5 1 2\n' > gains.txt
  dataset_config /responses TEXTFP "2 3 4 4 3" FP 32 > responses.cfg
  dataset_config /mask TEXTIN "4 4" UIN 8 > mask.cfg
  dataset_config /meta/gains TEXTFP 3 FP 64 > gains.cfg
  h5import responses.txt -c responses.cfg mask.txt -c mask.cfg gains.txt -c gains.cfg -o "$1"
  rm responses.* mask.* gains.*
}

# dataset_config PATH INPUT-CLASS DIMS OUTPUT-CLASS OUTPUT-SIZE: an h5import configuration.
dataset_config() {
  local dims=($3)
  printf 'PATH %s\nINPUT-CLASS %s\nRANK %d\nDIMENSION-SIZES %s\nOUTPUT-CLASS %s\nOUTPUT-SIZE %s\n' \
    "$1" "$2" "${#dims[@]}" "$3" "$4" "$5"
}

# exr_fixture FILE W H: a one-channel (Y) float image with a string attribute cfa=RGGB,
# uncompressed, laid out byte by byte as the OpenEXR file format describes (no OpenEXR tools
# on the machine, and Python's struct module is enough for the simplest form of the format).
exr_fixture() {
  /usr/bin/python3 - "$@" <<'PY'
import struct, sys
path, w, h = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def attr(name, kind, value):
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value
box = struct.pack("<4i", 0, 0, w - 1, h - 1)
header = b"".join([
    attr("channels", "chlist", b"Y\0" + struct.pack("<iB3xii", 2, 0, 1, 1) + b"\0"),  # FLOAT
    attr("compression", "compression", b"\0"),  # none
    attr("dataWindow", "box2i", box),
    attr("displayWindow", "box2i", box),
    attr("lineOrder", "lineOrder", b"\0"),
    attr("pixelAspectRatio", "float", struct.pack("<f", 1)),
    attr("screenWindowCenter", "v2f", struct.pack("<2f", 0, 0)),
    attr("screenWindowWidth", "float", struct.pack("<f", 1)),
    attr("cfa", "string", b"RGGB"),
]) + b"\0"
lines = [struct.pack("<ii", y, 4 * w) + struct.pack(f"<{w}f", *(x + 10.0 * y for x in range(w)))
         for y in range(h)]
first = 8 + len(header) + 8 * h
offsets = [first + sum(map(len, lines[:y])) for y in range(h)]
with open(path, "wb") as f:
    f.write(b"\x76\x2f\x31\x01" + struct.pack("<i", 2) + header +
            struct.pack(f"<{h}Q", *offsets) + b"".join(lines))
PY
}

# sidecar FILE: the manifest FILE.json recording FILE as its output. Kind "manifest": the
# envelope alone, which the teardown validates against manifest.schema.json.
sidecar() {
  local hash
  hash=$(sha256sum "$1" | cut -d' ' -f1)
  cat > "$1.json" <<EOF
{"schema": "manifest/1", "tool": "h5import", "version": "0.1.0", "command": ["h5import"],
 "params": {}, "inputs": [], "outputs": [{"path": "$(basename "$1")", "hash": "sha256:$hash"}],
 "stats": {}, "timing": {}}
EOF
}

@test "--help teaches and exits 0; --version names the tool" {
  run sss-info --help
  assert_success
  assert_output --partial "Usage: sss-info [OPTIONS] FILE..."
  assert_output --partial "--require NAME:DTYPE:SHAPE"
  assert_output --partial "Examples:"
  run sss-info --version
  assert_success
  assert_output --regexp "^sss-info \(translucent\) [0-9]+\.[0-9]+\.[0-9]+$"
}

# bats test_tags=bad-input
@test "bad arguments are usage errors (exit 2) that say what is wrong" {
  h5_fixture x.h5
  run sss-info
  assert_failure 2
  assert_output --regexp "^sss-info: error: FILE is required"
  for bad in "--bogus" "--require" "--require /x" "--require /x:float33:1" \
             "--require /x:float32:1,,2" "--require /x:float32:3x" "--require :float32:1" \
             "--expect responses/1" "--expect Patterns" "--threads x"; do
    run sss-info $bad x.h5
    assert_failure 2
    assert_output --regexp "^sss-info: error: "
  done
  run sss-info --require /x:float32:3x x.h5
  assert_output "sss-info: error: --require: '/x:float32:3x': extent '3x' is not a whole number; e.g. /responses:float32:0,0,15,15,3 (0 = any extent)"
  run sss-info --require /x:half:1 x.h5
  assert_output --partial "'half' is not an element type; use float32, float64, uint16, uint8 or int32"
  run sss-info --expect responses/1 x.h5
  assert_output --partial "is not a manifest kind; give the kind without its version"
}

@test "describes an HDF5 file: every dataset with its dtype and shape" {
  h5_fixture x.h5
  run sss-info x.h5
  assert_success
  assert_line --index 0 --regexp "^x\.h5: HDF5 file, [0-9]+ bytes$"
  assert_line "  /meta/gains: float64 [3]"
  assert_line "  /mask: uint8 [4, 4]"
  assert_line "  /responses: float32 [2, 3, 4, 4, 3]"
  run --separate-stderr sss-info --json x.h5
  assert_success
  echo "$output" > info.json
  run /usr/bin/python3 - <<'PY'
import json
[d] = json.load(open("info.json"))
assert d["path"] == "x.h5" and d["format"] == "hdf5"
assert [s["name"] for s in d["datasets"]] == ["/mask", "/meta/gains", "/responses"]
r = d["datasets"][2]
assert r["dtype"] == "float32" and r["shape"] == [2, 3, 4, 4, 3] and r["attributes"] == {}
assert "manifest" not in d
PY
  assert_success
}

@test "describes a pattern set's manifest; --expect and --verify pass on it" {
  proj-pattern "${small[@]}" -o p
  run sss-info p/patterns.json
  assert_success
  assert_line --index 0 --regexp "^p/patterns\.json: manifest patterns/1 written by proj-pattern [0-9.]+, [0-9]+ bytes$"
  assert_line "  outputs: 55"
  assert_line "    grid = 49"
  run sss-info --expect patterns --verify p/patterns.json
  assert_success
  assert_line "  verified: 55 outputs match their hashes"
  run --separate-stderr sss-info --json p/patterns.json
  assert_success
  run /usr/bin/python3 -c "
import json, sys
[d] = json.loads(sys.argv[1])
assert d['schema'] == 'patterns/1' and d['tool'] == 'proj-pattern'
assert d['inputs'] == 0 and d['outputs'] == 55 and d['stats']['patterns'] == 55" "$output"
  assert_success
}

# bats test_tags=bad-input
@test "--expect: a manifest of another kind is an error" {
  proj-pattern "${small[@]}" -o p
  run sss-info --expect responses p/patterns.json
  assert_failure 1
  assert_output "sss-info: error: manifest 'p/patterns.json' is a 'patterns/1' manifest, expected 'responses/1'; check that you passed the right file"
  h5_fixture x.h5
  sidecar x.h5
  run sss-info --expect responses x.h5
  assert_failure 1
  assert_output --partial "manifest 'x.h5.json' is a 'manifest/1' manifest, expected 'responses/1'"
  rm x.h5.json
  run sss-info --expect responses x.h5
  assert_failure 1
  assert_output --partial "manifest 'x.h5.json' does not exist"
}

# bats test_tags=bad-input
@test "a manifest beside a data file is shown; a broken or non-JSON manifest is an error" {
  h5_fixture x.h5
  sidecar x.h5
  run sss-info x.h5
  assert_success
  assert_line "  manifest: x.h5.json (manifest/1, written by h5import)"
  echo '{"schema": "patterns/1", ' > x.h5.json
  run sss-info x.h5
  assert_failure 1
  assert_output "sss-info: error: manifest 'x.h5.json' is not valid JSON (at byte 27); re-run the tool that wrote it"
  echo 'not json at all' > notes.json
  run sss-info notes.json
  assert_failure 1
  assert_output --partial "manifest 'notes.json' is not valid JSON"
  echo '[1, 2, 3]' > list.json
  run sss-info list.json
  assert_failure 1
  assert_output --partial "manifest 'list.json' has no \"schema\" field"
}

# bats test_tags=bad-input
@test "a damaged HDF5 global heap that crashes or hangs HDF5 itself: a clear error, exit 1" {
  # Found by fuzzing (tests/fuzz/upstream): HDF5 1.10.8 copies past its buffer or loops for
  # ever reading these files' string attributes.
  sanitized=$(ldd "$(command -v sss-info)" | grep -c libasan || true)
  for f in "$TL_SOURCE_DIR"/tests/fuzz/upstream/*; do
    if [[ $f == *-crash-* ]] && (( sanitized )); then
      echo "# skipped under AddressSanitizer, which reports the overlapping memcpy first: $f" >&3
      continue
    fi
    run env TL_READ_TIMEOUT_SECONDS=1 timeout 30 sss-info "$f"
    assert_failure 1
    assert_output --regexp "^sss-info: error: '.*' attribute '[a-z_]+': HDF5 (crashed reading it|did not finish reading it in 1 s) \(the file is damaged\); re-create it"
  done
}

# bats test_tags=bad-input
@test "truncated, garbage, empty, missing or foreign files: clear errors, exit 1, no crash" {
  h5_fixture x.h5
  head -c 3000 x.h5 > cut.h5
  run sss-info cut.h5
  assert_failure 1
  assert_output --regexp "^sss-info: error: 'cut\.h5' is truncated .*; it was not written completely; re-create it"
  yes garbage | head -c 4096 > garbage.h5
  run sss-info garbage.h5
  assert_failure 1
  assert_output "sss-info: error: 'garbage.h5' is not an HDF5 file; check that this is the right file"
  # Damage past the superblock: the signature is intact, the group structure is not.
  cp x.h5 damaged.h5
  yes garbage | head -c 1500 | dd of=damaged.h5 bs=1 seek=800 conv=notrunc status=none
  run sss-info damaged.h5
  assert_failure 1
  assert_output --regexp "^sss-info: error: 'damaged\.h5'.*damaged"
  : > empty.h5
  run sss-info empty.h5
  assert_failure 1
  assert_output --partial "'empty.h5' is empty (0 bytes)"
  run sss-info missing.h5
  assert_failure 1
  assert_output "sss-info: error: 'missing.h5' does not exist; check the path"
  echo "hello" > notes.txt
  run sss-info notes.txt
  assert_failure 1
  assert_output --partial "'notes.txt' is neither an HDF5 file, an OpenEXR image nor a JSON manifest"
}

@test "--require: the dataset must exist with that dtype and shape" {
  h5_fixture x.h5
  run sss-info -q --require /responses:float32:0,0,4,4,3 --require mask:uint8:4,4 x.h5
  assert_success
  assert_output ""
  run sss-info --require /weights:float32:0 x.h5
  assert_failure 1
  assert_output "sss-info: error: 'x.h5' has no dataset '/weights'; check that this is the right file"
  run sss-info --require /responses:float64:2,3,4,4,3 x.h5
  assert_failure 1
  assert_output --partial "'x.h5' dataset '/responses' is float32 [2, 3, 4, 4, 3], expected float64 [2, 3, 4, 4, 3]"
  run sss-info --require /responses:float32:0,0,15,15,3 x.h5
  assert_failure 1
  assert_output --partial "is float32 [2, 3, 4, 4, 3], expected float32 [0, 0, 15, 15, 3] (0 = any)"
  run sss-info --require /mask:uint8:16 x.h5
  assert_failure 1
  assert_output --partial "expected uint8 [16]"
  exr_fixture y.exr 4 3
  run sss-info --require /mask:uint8:16 y.exr
  assert_failure 1
  assert_output --partial "'y.exr' is an OpenEXR image, not an HDF5 file"
}

@test "--verify: the file's hash must be the one its manifest records" {
  h5_fixture x.h5
  sidecar x.h5
  run sss-info --verify x.h5
  assert_success
  assert_line "  hash: sha256:$(sha256sum x.h5 | cut -d' ' -f1) (matches the manifest)"
  printf 'X' | dd of=x.h5 bs=1 seek=4000 conv=notrunc status=none
  run sss-info --verify x.h5
  assert_failure 1
  assert_output "sss-info: error: 'x.h5' does not match its manifest 'x.h5.json' (hash differs); re-run the tool that wrote it"
  run sss-info x.h5
  assert_success
  h5_fixture other.h5
  run sss-info --verify other.h5
  assert_failure 1
  assert_output --partial "'other.h5' has no manifest 'other.h5.json' to verify it against"
}

@test "--verify on a manifest checks each of its outputs" {
  proj-pattern "${small[@]}" -o p
  cp p/white.png p/grid-0-0.png
  run sss-info --verify p/patterns.json
  assert_failure 1
  assert_output "sss-info: error: 'p/grid-0-0.png' does not match its manifest 'p/patterns.json' (hash differs); re-run the tool that wrote it"
  rm p/grid-0-0.png
  run sss-info --verify p/patterns.json
  assert_failure 1
  assert_output --partial "'p/grid-0-0.png', an output of manifest 'p/patterns.json', does not exist"
}

# bats test_tags=bad-input
@test "describes an OpenEXR image; a truncated one is an error" {
  exr_fixture y.exr 4 3
  run sss-info y.exr
  assert_success
  assert_output "y.exr: OpenEXR image, $(stat -c %s y.exr) bytes
  size: 4x3
  channels: Y
  attributes:
    cfa = \"RGGB\""
  head -c 300 y.exr > cut.exr
  run sss-info cut.exr
  assert_failure 1
  assert_output --regexp "^sss-info: error: 'cut\.exr': not an OpenEXR file or it is corrupted .*; re-create it"
}

# bats test_tags=bad-input
@test "every file is checked: errors on stderr, good descriptions on stdout, exit 1" {
  h5_fixture x.h5
  exr_fixture y.exr 4 3
  run --separate-stderr sss-info x.h5 missing.h5 y.exr
  assert_failure 1
  assert_line --index 0 --regexp "^x\.h5: HDF5 file"
  assert_line --regexp "^y\.exr: OpenEXR image"
  [[ $stderr == "sss-info: error: 'missing.h5' does not exist; check the path" ]] || false
  run --separate-stderr sss-info --json missing.h5 x.h5 y.exr
  assert_failure 1
  run /usr/bin/python3 -c "
import json, sys
assert [d['path'] for d in json.loads(sys.argv[1])] == ['x.h5', 'y.exr']" "$output"
  assert_success
}

@test "-o writes the JSON description atomically; --overwrite to replace; nothing on failure" {
  h5_fixture x.h5
  run sss-info x.h5 -o info.json
  assert_success
  assert_output ""
  run /usr/bin/python3 -c "import json; assert json.load(open('info.json'))[0]['format'] == 'hdf5'"
  assert_success
  run sss-info x.h5 -o info.json
  assert_failure 2
  assert_output --partial "pass --overwrite"
  cp info.json before.json
  run sss-info x.h5 missing.h5 -o info.json --overwrite
  assert_failure 1
  assert_output --partial "1 of 2 files failed, so 'info.json' was not written"
  cmp info.json before.json
  run sss-info x.h5 -o x.h5
  assert_failure 2
  assert_output --partial "is also an input"
  [ -z "$(find . -name '.*tmp*')" ]
}
