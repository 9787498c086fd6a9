#!/usr/bin/env bats
# demosaic: usage, the RGB image and manifest it writes, every layout against ground truth,
# bad input. Mosaics come from tl-test-fixture (tests/support/): an affine test scene sampled
# through a layout, which Malvar and bilinear both reconstruct exactly away from the borders.

load test_helper

# Prints the largest |difference| between two EXRs over pixels at least 2 from every edge.
interior_error() {
  tl-test-fixture exr-compare "$1" "$2" --margin 2
}

# Succeeds when $1 <= $2 (floating point).
at_most() {
  /usr/bin/python3 -c "import sys; sys.exit(0 if float('$1') <= float('$2') else 1)"
}

@test "--help teaches and exits 0; --version names the tool" {
  run demosaic --help
  assert_success
  assert_output --partial "Usage: demosaic [OPTIONS] input"
  assert_output --partial "--method"
  assert_output --partial "--half"
  assert_output --partial "Examples:"
  run demosaic --version
  assert_success
  assert_output --regexp "^demosaic \(translucent\) [0-9]+\.[0-9]+\.[0-9]+$"
}

# bats test_tags=bad-input
@test "bad arguments are usage errors (exit 2) that name the problem" {
  tl-test-fixture exr-mosaic -o m.exr --cfa RGGB
  run demosaic -o out.exr
  assert_failure 2
  assert_output --regexp "^demosaic: error: .*input"
  run demosaic m.exr
  assert_failure 2
  assert_output --partial "--output is required"
  run demosaic m.exr -o out.exr --method vng
  assert_failure 2
  assert_output --partial "vng"
  for bad in "--bogus" "--threads x" "--threads -1" "--seed abc" "--half=maybe"; do
    run demosaic m.exr -o out.exr $bad
    assert_failure 2
    assert_output --regexp "^demosaic: error: "
  done
  assert_not_exist out.exr
  assert_not_exist out.exr.json
}

@test "a mosaic becomes an RGB EXR with a valid rgb/1 manifest" {
  tl-test-fixture exr-mosaic -o m.exr --cfa RGGB --width 64 --height 48
  tl-test-fixture exr-rgb -o truth.exr --width 64 --height 48
  run demosaic m.exr -o rgb.exr
  assert_success
  assert_output "demosaic: rgb.exr: 64x48 RGB from a RGGB mosaic (malvar)"
  validate rgb.exr.json
  run tl-test-fixture exr-info rgb.exr
  assert_success
  assert_output "$(printf '64x48x3\ndemosaic=malvar\nsource_cfa=RGGB')"
  at_most "$(interior_error truth.exr rgb.exr)" 1e-5
  run /usr/bin/python3 - <<'PY'
import json
m = json.load(open("rgb.exr.json"))
assert m["schema"] == "rgb/1" and m["tool"] == "demosaic"
assert m["params"]["method"] == "malvar" and m["params"]["half"] is False
assert [i["path"] for i in m["inputs"]] == ["m.exr"]
assert m["outputs"][0]["path"] == "rgb.exr"
assert m["outputs"][0]["shape"] == [48, 64, 3] and m["outputs"][0]["dtype"] == "float32"
assert (m["width"], m["height"], m["cfa"]) == (64, 48, "RGGB")
assert abs(m["stats"]["megapixels"] - 64 * 48 / 1e6) < 1e-12
assert m["timing"]["seconds"] >= m["timing"]["demosaic_seconds"] >= 0
PY
  assert_success
}

@test "every layout, both methods, odd sizes: exact away from the borders" {
  tl-test-fixture exr-rgb -o truth.exr --width 37 --height 29
  for cfa in RGGB BGGR GRBG GBRG; do
    tl-test-fixture exr-mosaic -o "$cfa.exr" --cfa "$cfa" --width 37 --height 29
    for method in malvar bilinear; do
      run demosaic "$cfa.exr" -o "$cfa-$method.exr" --method "$method" --quiet
      assert_success
      at_most "$(interior_error truth.exr "$cfa-$method.exr")" 1e-5
    done
  done
  validate GBRG-bilinear.exr.json
}

@test "the cfa attribute decides the layout: a wrong one gives wrong colours" {
  tl-test-fixture exr-rgb -o truth.exr
  tl-test-fixture exr-mosaic -o m.exr --cfa RGGB --cfa-attribute BGGR
  run demosaic m.exr -o rgb.exr
  assert_success
  run at_most "$(interior_error truth.exr rgb.exr)" 0.1
  assert_failure
}

@test "--half stores half floats; a re-run with identical output keeps the files" {
  tl-test-fixture exr-mosaic -o m.exr --cfa GRBG
  tl-test-fixture exr-rgb -o truth.exr
  demosaic m.exr -o rgb.exr --half --method bilinear --overwrite
  at_most "$(interior_error truth.exr rgb.exr)" 1e-3
  run /usr/bin/python3 -c "
import json; m = json.load(open('rgb.exr.json'))
assert m['outputs'][0]['dtype'] == 'half' and m['params']['method'] == 'bilinear'"
  assert_success
  touch -d '2020-01-01' rgb.exr rgb.exr.json
  cp rgb.exr before.exr
  # The same command again (the manifest records argv).
  run demosaic m.exr -o rgb.exr --half --method bilinear --overwrite
  assert_success
  assert_output --partial "unchanged"
  cmp rgb.exr before.exr
  [ "$(stat -c %Y rgb.exr)" = "$(date -d 2020-01-01 +%s)" ]
  [ "$(stat -c %Y rgb.exr.json)" = "$(date -d 2020-01-01 +%s)" ]
  # Rows are shared among threads; the bytes do not depend on how many.
  demosaic m.exr -o t1.exr --threads 1
  demosaic m.exr -o t2.exr --threads 2
  cmp t1.exr t2.exr
}

@test "the mosaic's manifest is recorded as an input and checked for its layout" {
  tl-test-fixture exr-mosaic -o m.exr --cfa GBRG
  # A stand-in for the manifest hdr-merge will write (that tool comes later).
  echo '{"schema": "hdr/1", "cfa": "GBRG"}' > m.exr.json
  run demosaic m.exr -o rgb.exr
  assert_success
  run /usr/bin/python3 -c "
import json; m = json.load(open('rgb.exr.json'))
assert [i['path'] for i in m['inputs']] == ['m.exr', 'm.exr.json']"
  assert_success
  echo '{"schema": "hdr/1", "cfa": "RGGB"}' > m.exr.json
  run demosaic m.exr -o other.exr
  assert_failure 1
  assert_output --partial "manifest 'm.exr.json' says cfa 'RGGB' but the mosaic's attribute says 'GBRG'"
  echo '{"schema": ' > m.exr.json
  run demosaic m.exr -o other.exr
  assert_failure 1
  assert_output --partial "manifest 'm.exr.json' is not valid JSON"
  assert_not_exist other.exr
  assert_not_exist other.exr.json
}

# bats test_tags=bad-input
@test "input that is not a Bayer mosaic: clear errors, exit 1, no output" {
  tl-test-fixture exr-mosaic -o nocfa.exr --no-cfa
  run demosaic nocfa.exr -o out.exr
  assert_failure 1
  assert_output --regexp "^demosaic: error: 'nocfa.exr' has no 'cfa' attribute; "
  tl-test-fixture exr-mosaic -o odd.exr --cfa-attribute XYZW
  run demosaic odd.exr -o out.exr
  assert_failure 1
  assert_output --partial "'odd.exr' has an unknown 'cfa' attribute 'XYZW'; it must be RGGB, BGGR, GRBG or GBRG"
  tl-test-fixture exr-rgb -o rgb.exr
  run demosaic rgb.exr -o out.exr
  assert_failure 1
  assert_output --partial "'rgb.exr' has 3 channels (R, G, B): it is not a Bayer mosaic"
  tl-test-fixture exr-mosaic -o m.exr
  head -c 400 m.exr > cut.exr
  run demosaic cut.exr -o out.exr
  assert_failure 1
  assert_output --regexp "^demosaic: error: 'cut.exr'"
  run demosaic missing.exr -o out.exr
  assert_failure 1
  assert_output --partial "'missing.exr' does not exist"
  tl-test-fixture exr-mosaic -o thin.exr --width 1 --height 8
  run demosaic thin.exr -o out.exr
  assert_failure 1
  assert_output --partial "'thin.exr' is 1x8; a Bayer mosaic needs at least 2x2 pixels"
  assert_not_exist out.exr
  assert_not_exist out.exr.json
  [ -z "$(find . -name '.*tmp*')" ]
}

# bats test_tags=bad-input
@test "an existing output is kept unless --overwrite; output equal to input is refused" {
  tl-test-fixture exr-mosaic -o m.exr --cfa BGGR
  echo "precious" > out.exr
  run demosaic m.exr -o out.exr
  assert_failure 2
  assert_output --partial "output 'out.exr' exists; pass --overwrite to replace it"
  [ "$(cat out.exr)" = "precious" ]
  assert_not_exist out.exr.json
  run demosaic m.exr -o m.exr --overwrite
  assert_failure 2
  assert_output --partial "output 'm.exr' is also an input"
  run demosaic m.exr -o ./m.exr.json --overwrite
  assert_failure 2
  assert_output --partial "output './m.exr.json' is also an input"
  run demosaic m.exr -o out.exr --overwrite
  assert_success
  validate out.exr.json
}

# bats test_tags=bad-input
@test "unwritable output folder is a clear error" {
  tl-test-fixture exr-mosaic -o m.exr
  run demosaic m.exr -o nowhere/out.exr
  assert_failure 1
  assert_output --partial "demosaic: error: output folder 'nowhere' does not exist"
  mkdir locked
  chmod a-w locked
  if [ ! -w locked ]; then  # root can write anywhere; the check is then moot
    run demosaic m.exr -o locked/out.exr
    assert_failure 1
    assert_output --partial "output folder 'locked' is not writable"
  fi
  chmod u+w locked
  assert_not_exist locked/out.exr
  # /proc passes the permission check even for root, but nothing can be created in it.
  run demosaic m.exr -o /proc/translucent-test.exr
  assert_failure 1
  assert_output --regexp "^demosaic: error: cannot create '/proc/"
  assert_not_exist /proc/translucent-test.exr.json
}

@test "--progress reports on stderr; --quiet prints nothing" {
  tl-test-fixture exr-mosaic -o m.exr
  run demosaic m.exr -o a.exr --progress
  assert_success
  assert_output --partial "demosaic: 100%"
  run demosaic m.exr -o b.exr --quiet
  assert_success
  assert_output ""
}
