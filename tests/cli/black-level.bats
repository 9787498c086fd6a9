#!/usr/bin/env bats
# black-level: usage, the black level of synthetic black brackets, reproducibility, bad input.

load test_helper

# black_brackets N [fixture options...]: raw/black-000.h5 ... of the black pattern, with the
# projector's faint background light (3-5 DN/s) and sensor noise.
black_brackets() {
  local n=$1
  shift
  mkdir -p raw
  for ((i = 0; i < n; i++)); do
    tl-raw-fixture bracket --size 48x32 --rate black --rate-max 5 --read-noise 1.2 --shot 0.25 \
      --seed "$i" --serial CAM1 "$@" -o "$(printf 'raw/black-%03d.h5' "$i")"
  done
}

@test "--help teaches and exits 0; --version names the tool" {
  run black-level --help
  assert_success
  assert_output --partial "Usage: black-level"
  assert_output --partial "--saturation"
  assert_output --partial "Examples:"
  run black-level --version
  assert_success
  assert_output --regexp "^black-level \(translucent\) [0-9]+\.[0-9]+\.[0-9]+$"
}

# bats test_tags=bad-input
@test "bad arguments are usage errors (exit 2) that name the problem" {
  black_brackets 2
  run black-level -o black.h5
  assert_failure 2
  assert_output --partial "black-level: error: brackets is required"
  run black-level raw/black-000.h5 -o black.h5
  assert_failure 2
  assert_output --partial "needs at least 2 black brackets, got 1"
  run black-level raw/black-000.h5 raw/black-001.h5
  assert_failure 2
  assert_output --partial "--output is required"
  for bad in "--saturation abc" "--saturation 70000" "--noise-floor x" "--pedestal -5" "--bogus"; do
    run black-level raw/black-000.h5 raw/black-001.h5 $bad -o black.h5
    assert_failure 2
    assert_output --regexp "^black-level: error: "
  done
  assert_not_exist black.h5
}

@test "20 black brackets give a valid black.h5 and manifest" {
  black_brackets 20
  run black-level raw/black-*.h5 -o black.h5
  assert_success
  assert_file_exist black.h5
  validate black.h5.json
  run /usr/bin/python3 - <<'PY'
import json
m = json.load(open("black.h5.json"))
assert m["schema"] == "black/1" and m["tool"] == "black-level"
assert m["count"] == 20 and m["stats"]["brackets"] == 20
assert len(m["inputs"]) == 20 and m["inputs"][0]["path"] == "raw/black-000.h5"
assert m["outputs"][0]["shape"] == [32, 48] and m["outputs"][0]["dtype"] == "float32"
assert m["width"] == 48 and m["height"] == 32 and m["cfa"] == "RGGB"
assert m["camera_serial"] == "CAM1" and m["units"] == "DN/s"
s = m["stats"]
# Background light of 2.5 to 5 DN/s (mean 3.75); per-capture noise of about 1 DN/s.
assert 3.5 < s["mean_rate"] < 4.0, s
assert 0.3 < s["median_sigma"] < 3, s
assert abs(s["pedestal_min_dn"] - 32) < 0.5 and abs(s["pedestal_max_dn"] - 32) < 0.5, s
assert s["saturated_samples"] == 0
PY
  assert_success
  # The HDF5 layout other programs read: /mean, /variance float32 [H][W], attributes.
  run h5dump -H black.h5
  assert_success
  assert_output --partial 'DATASET "mean"'
  assert_output --partial 'DATASET "variance"'
  assert_output --partial 'H5T_IEEE_F32LE'
  assert_output --partial '( 32, 48 )'
  run h5dump -a /units -a /count -a /cfa -a /camera_serial black.h5
  assert_output --partial '"DN/s"'
  assert_output --partial '(0): 20'
  assert_output --partial '"RGGB"'
  assert_output --partial '"CAM1"'
}

@test "same brackets give byte-identical files; restat keeps them" {
  black_brackets 4
  black-level raw/black-*.h5 -o a.h5
  black-level raw/black-*.h5 -o b.h5 --threads 1
  cmp a.h5 b.h5
  # The manifest records the command, so the re-run repeats it exactly.
  black-level raw/black-*.h5 -o a.h5 --overwrite
  touch -d '2020-01-01' a.h5 a.h5.json
  black-level raw/black-*.h5 -o a.h5 --overwrite
  [ "$(stat -c %Y a.h5)" = "$(date -d 2020-01-01 +%s)" ]
  [ "$(stat -c %Y a.h5.json)" = "$(date -d 2020-01-01 +%s)" ]
}

@test "an existing output is kept unless --overwrite" {
  black_brackets 3
  black-level raw/black-000.h5 raw/black-001.h5 -o black.h5
  cp black.h5 before.h5
  run black-level raw/black-*.h5 -o black.h5
  assert_failure 2
  assert_output --partial "output 'black.h5' exists; pass --overwrite"
  cmp black.h5 before.h5
  run black-level raw/black-*.h5 -o black.h5 --overwrite
  assert_success
  run black-level raw/black-000.h5 raw/black-001.h5 -o raw/black-001.h5 --overwrite
  assert_failure 2
  assert_output --partial "is also an input"
}

# bats test_tags=bad-input
@test "brackets from another camera are refused, naming both files" {
  black_brackets 3
  tl-raw-fixture bracket --size 40x32 --rate black --rate-max 5 --serial CAM1 -o raw/small.h5
  run black-level raw/black-*.h5 raw/small.h5 -o black.h5
  assert_failure 1
  assert_output --partial "black-level: error: 'raw/small.h5' is 40x32 but 'raw/black-000.h5' is 48x32"
  assert_output --partial "must all come from one camera"
  tl-raw-fixture bracket --size 48x32 --rate black --rate-max 5 --serial CAM2 -o raw/other.h5
  run black-level raw/black-*.h5 raw/other.h5 -o black.h5
  assert_failure 1
  assert_output --partial "'raw/other.h5' comes from camera 'synthetic #CAM2'"
  tl-raw-fixture bracket --size 48x32 --rate black --cfa GBRG --serial CAM1 -o raw/gbrg.h5
  run black-level raw/black-*.h5 raw/gbrg.h5 -o black.h5
  assert_failure 1
  assert_output --partial "'raw/gbrg.h5' has the CFA GBRG but 'raw/black-000.h5' has the CFA RGGB"
  assert_not_exist black.h5
}

# bats test_tags=bad-input
@test "brackets of another pattern are refused unless --any-pattern" {
  black_brackets 2
  tl-raw-fixture bracket --size 48x32 --rate black --rate-max 5 --serial CAM1 --pattern white \
    -o raw/white.h5
  run black-level raw/black-*.h5 raw/white.h5 -o black.h5
  assert_failure 1
  assert_output --partial "'raw/white.h5' is a bracket of the pattern 'white', not 'black'"
  run black-level raw/black-*.h5 raw/white.h5 -o black.h5 --any-pattern
  assert_success
}

# bats test_tags=bad-input
@test "broken brackets: one exposure, unknown CFA, truncated, missing, all saturated" {
  black_brackets 2
  tl-raw-fixture bracket --size 48x32 --rate black --serial CAM1 --exposures 1/30 -o one.h5
  run black-level raw/black-*.h5 one.h5 -o black.h5
  assert_failure 1
  assert_output --partial "a bracket needs at least 2 exposures to fit a slope; 'one.h5' has 1"
  tl-raw-fixture bracket --size 48x32 --rate black --serial CAM1 --cfa RGBW -o rgbw.h5
  run black-level raw/black-*.h5 rgbw.h5 -o black.h5
  assert_failure 1
  assert_output --partial "'rgbw.h5': unknown colour filter layout 'RGBW'"
  head -c 3000 raw/black-001.h5 > cut.h5
  run black-level raw/black-000.h5 cut.h5 -o black.h5
  assert_failure 1
  assert_output --partial "'cut.h5'"
  run black-level raw/black-000.h5 missing.h5 -o black.h5
  assert_failure 1
  assert_output --partial "missing.h5"
  tl-raw-fixture bracket --size 48x32 --rate flat --rate-max 1e6 --serial CAM1 -o bright.h5
  run black-level raw/black-*.h5 bright.h5 -o black.h5
  assert_failure 1
  assert_output --partial "every pixel of 'bright.h5' is saturated even at the shortest exposure"
  assert_output --partial "lower the exposure or the projector's brightness"
  assert_not_exist black.h5
}

@test "--progress reports on stderr; --quiet prints nothing" {
  black_brackets 3
  run black-level raw/black-*.h5 -o a.h5 --progress
  assert_success
  assert_output --partial "black-level: 100%"
  run black-level raw/black-*.h5 -o b.h5 --quiet
  assert_success
  assert_output ""
}
