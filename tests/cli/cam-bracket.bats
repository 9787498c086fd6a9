#!/usr/bin/env bats
# cam-bracket: the virtual rig and a real Aravis camera (arv-fake-gv-camera on 127.0.0.1)
# through one tool, with packet loss, a killed camera and bad input.

load test_helper

rigs="$TL_SOURCE_DIR/examples/rigs"
materials="$TL_SOURCE_DIR/examples/materials"

# A pattern set for the small rig's 256x192 projector, and the fake camera's rig file (no
# camera.resolution: the camera reports its sensor).
make_patterns() {
  proj-pattern --projector 256x192 --roi 96,64,32,32 --dot-roi 0,0,256,192 --spacing 15 \
    --dot-spacing 24 -o p -q
}

aravis_rig() {
  cat > aravis.json <<JSON
{"schema": "rig/1",
 "camera": {"kind": "aravis", "device": "Aravis-Fake-TLBATS", "bit_depth": 8, "cfa": "RGGB"},
 "projector": {"kind": "none", "resolution": [256, 192], "refresh_hz": 30},
 "geometry": {"scale": 1.5}}
JSON
}

# Starts the fake camera; one at a time per machine (it holds the GigE Vision port), so the
# lock is the one the Aravis unit tests take too.
start_camera() {
  exec 9> /tmp/translucent-fake-gv-camera.lock
  flock -w 120 9
  arv-fake-gv-camera-0.8 -i 127.0.0.1 -s TLBATS 3>&- 9>&- &
  camera_pid=$!
  sleep 1
}

stop_camera() {
  if [[ -n ${camera_pid:-} ]]; then
    kill -CONT "$camera_pid" 2> /dev/null || true
    kill "$camera_pid" 2> /dev/null || true
    wait "$camera_pid" 2> /dev/null || true
    camera_pid=
  fi
  exec 9>&-
}

# Starts an X server with two screens: the operator's (0, 640x480) and the projector's (1,
# 640x400); sets `display`. Skips where Xvfb cannot start.
start_xvfb() {
  command -v Xvfb > /dev/null || skip "Xvfb is not installed (scripts/install-deps.sh installs it)"
  : > displayfd
  # -noreset: an X server resets when its last client leaves (each xwd is one), refusing
  # connections meanwhile.
  Xvfb -displayfd 3 -nolisten tcp -br -noreset -screen 0 640x480x24 -screen 1 640x400x24 \
    3> displayfd 2> xvfb.log &
  xvfb_pid=$!
  for _ in $(seq 100); do
    [[ $(< displayfd) == *[0-9] && $(wc -l < displayfd) -ge 1 ]] && break
    kill -0 "$xvfb_pid" 2> /dev/null || skip "Xvfb cannot start here: $(tail -n 3 xvfb.log)"
    sleep 0.1
  done
  display=":$(head -n 1 displayfd)"
  [[ $display != ":" ]] || skip "Xvfb did not report its display within 10 s"
}

teardown() {
  if [[ -n ${xvfb_pid:-} ]]; then
    kill "$xvfb_pid" 2> /dev/null || true
    wait "$xvfb_pid" 2> /dev/null || true
  fi
  stop_camera
  /usr/bin/python3 "$TL_SOURCE_DIR/tests/validate_manifests.py" --manifests \
    "$TL_SOURCE_DIR/schemas" "$BATS_TEST_TMPDIR"
}

# A white bracket from the fake camera; RIG names another rig file than aravis.json.
aravis_bracket() {
  cam-bracket --rig "${RIG:-aravis.json}" --patterns p/patterns.json --pattern white \
    --camera-roi 0,0,128,96 --pixel-format BayerRG8 --longest 0.27 --settle 0 "$@"
}

# bats test_tags=bad-input
@test "--help teaches, --version names the tool, bad arguments exit 2" {
  run cam-bracket --help
  assert_success
  assert_output --partial "--rig"
  assert_output --partial "Examples:"
  run cam-bracket --version
  assert_success
  run cam-bracket --rig x.json --patterns p.json --pattern black --retries abc -o r.h5
  assert_failure 2
  assert_output --partial "--retries: 'abc' is not a whole number"
  run cam-bracket --patterns p.json --pattern black -o r.h5
  assert_failure 2
  assert_output --partial "--rig is required"
}

@test "virtual rig: a bracket of whole refresh periods, raw/1 file and valid manifest" {
  make_patterns
  rig-sim truth "$materials/checker4.json" --origin 96,64 -o truth.h5 -q
  run cam-bracket --rig "$rigs/small.json" --patterns p/patterns.json --pattern grid-03-04 \
    --scene sample --truth truth.h5 -o grid.h5
  assert_success
  validate grid.h5.json
  run sss-info --expect raw --require /frames:uint16:7,240,320 grid.h5
  assert_success
  run /usr/bin/python3 -c "
import json; m = json.load(open('grid.h5.json'))
e = m['exposure_s']
assert len(e) == 7 and abs(e[0] - 1/30) < 1e-5 and abs(e[-1] - 2) < 1e-9, e
for x in e: assert abs(x * 30 - round(x * 30)) < 1e-3, x
assert m['pattern'] == 'grid-03-04' and m['cfa'] == 'RGGB' and m['stats']['retries'] == 0
# The rig's time: the default 0.1 s settle, the exposures, and small.json's 0.01 s readout each.
want = 0.1 + sum(e) + 7 * 0.01
assert abs(m['capture_s'] - want) < 1e-6, (m['capture_s'], want)"
  assert_success
  # Same seed, same bytes; another capture index, other noise.
  cam-bracket --rig "$rigs/small.json" --patterns p/patterns.json --pattern grid-03-04 \
    --scene sample --truth truth.h5 -o again.h5 -q
  cmp grid.h5 again.h5
  cam-bracket --rig "$rigs/small.json" --patterns p/patterns.json --pattern grid-03-04 \
    --scene sample --truth truth.h5 --capture 1 -o other.h5 -q
  run cmp -s grid.h5 other.h5
  assert_failure
}

# The white on the cover, black-subtracted (as calib/flat.exr): two black captures make the
# black level.
cover_white() {
  for n in 1 2; do
    cam-bracket --rig "$rigs/small.json" --patterns "$1" --pattern black --capture $n \
      --scene cover -o black-$n.h5 -q
  done
  black-level black-1.h5 black-2.h5 -o black.h5 -q
  cam-bracket --rig "$rigs/small.json" --patterns "$1" --pattern white --scene cover -o white.h5 -q
  hdr-merge white.h5 --black black.h5 -o flat.exr -q
}

@test "virtual rig: --white plans the bracket for the set's brightest pattern" {
  proj-pattern --projector 256x192 --roi 96,64,32,32 --dot-roi 0,0,256,192 --spacing 15 \
    --dot-spacing 24 --multiplex hadamard --group 15 -o m -q
  cover_white m/patterns.json
  rig-sim truth "$materials/checker4.json" --origin 96,64 -o truth.h5 -q
  run cam-bracket --rig "$rigs/small.json" --patterns m/patterns.json --pattern mux-000-03 \
    --scene sample --truth truth.h5 --white flat.exr -o mux.h5
  assert_success
  validate mux.h5.json
  cam-bracket --rig "$rigs/small.json" --patterns m/patterns.json --pattern black \
    --scene sample --truth truth.h5 --white flat.exr -o sample-black.h5 -q
  cam-bracket --rig "$rigs/small.json" --patterns m/patterns.json --pattern mux-000-03 \
    --scene sample --truth truth.h5 --white flat.exr --fill 0.25 -o quarter.h5 -q
  run /usr/bin/python3 -c "
import json
m, b, q = (json.load(open(f + '.h5.json')) for f in ('mux', 'sample-black', 'quarter'))
p = m['plan']
# 43 of the ROI's 1024 pixels lit by the brightest code row; the mean pixel at half of 1023 DN.
assert abs(p['lit_fraction'] - 43 / 1024) < 1e-12, p
assert 14000 < p['white_rate'] < 19000 and p['full_scale'] == 1023 and not p['capped'], p
want = 0.5 * 1023 / (p['lit_fraction'] * p['white_rate'])
assert abs(p['longest_s'] - want) < 1e-9, (p, want)
e = m['exposure_s']
assert abs(e[-1] - int(want * 30) / 30) < 1e-5 and len(e) < 7, e
# The black captures share the bracket; a lower fill shortens it.
assert b['exposure_s'] == e, (b['exposure_s'], e)
assert q['exposure_s'][-1] < e[-1] and abs(q['plan']['longest_s'] - want / 2) < 1e-9, q['exposure_s']
assert any(i['path'].endswith('flat.exr') for i in m['inputs'])"
  assert_success
  # One offset per pattern: the plan asks for more than --longest and is capped.
  make_patterns
  cam-bracket --rig "$rigs/small.json" --patterns p/patterns.json --pattern grid-03-04 \
    --scene sample --truth truth.h5 --white flat.exr -o grid.h5 -q
  [[ $(jq -r '.plan.capped' grid.h5.json) == true ]] || false
  [[ $(jq -r '.exposure_s | length' grid.h5.json) == 7 ]] || false
  # A plan shorter than the shortest exposure (0.05 s, rounded up to 2 periods) keeps two
  # exposures for hdr-merge's slope.
  cam-bracket --rig "$rigs/small.json" --patterns m/patterns.json --pattern mux-000-03 \
    --scene sample --truth truth.h5 --white flat.exr --fill 0.01 --shortest 0.05 -o short.h5 -q
  jq -e '.exposure_s | length == 2 and (.[0] * 30 - 2 | fabs) < 1e-4 and (.[1] * 30 - 3 | fabs) < 1e-4' \
    short.h5.json
  hdr-merge short.h5 --black black.h5 -o short.exr -q
}

# bats test_tags=bad-input
@test "bad input: a white that cannot plan, --fill without --white or out of range" {
  make_patterns
  cover_white p/patterns.json
  args=(--rig "$rigs/small.json" --patterns p/patterns.json --pattern grid-03-04 -o r.h5)
  run cam-bracket "${args[@]}" --fill 0.3
  assert_failure 2
  assert_output --partial "cam-bracket: error: --fill applies to a bracket planned from --white"
  for f in 0 1.5 nan; do
    run cam-bracket "${args[@]}" --white flat.exr --fill $f
    assert_failure 2
    assert_output --partial "fill"
  done
  hdr-merge white.h5 -o unblacked.exr -q
  run cam-bracket "${args[@]}" --white unblacked.exr
  assert_failure 1
  assert_output --partial "is not black-subtracted"
  hdr-merge white.h5 --black black.h5 --flat flat.exr -o fielded.exr -q
  run cam-bracket "${args[@]}" --white fielded.exr
  assert_failure 1
  assert_output --partial "is flat-fielded"
  hdr-merge black-1.h5 --black black.h5 -o dark.exr -q
  run cam-bracket "${args[@]}" --white dark.exr
  assert_failure 1
  assert_output --partial "is a capture of 'black', not of the white"
  head -c 3000 flat.exr > cut.exr
  run cam-bracket "${args[@]}" --white cut.exr
  assert_failure 1
  assert_output --partial "cut.exr"
  run cam-bracket "${args[@]}" --white missing.exr
  assert_failure
  assert_output --partial "missing.exr"
  assert_not_exist r.h5
}

# bats test_tags=bad-input
@test "bad input: unknown pattern, wrong projector size, bad rig, --scene on hardware" {
  make_patterns
  run cam-bracket --rig "$rigs/small.json" --patterns p/patterns.json --pattern grid-99-99 -o r.h5
  assert_failure 1
  assert_output --partial "pattern 'grid-99-99' is not in the pattern set"
  proj-pattern --projector 320x240 --dot-spacing 24 --spacing 15 -o q -q
  run cam-bracket --rig "$rigs/small.json" --patterns q/patterns.json --pattern white -o r.h5
  assert_failure 1
  assert_output --partial "the rig's projector is 256x192"
  echo '{"schema": "rig/1", "camera": {"kind": "laser"}}' > bad.json
  run cam-bracket --rig bad.json --patterns p/patterns.json --pattern white -o r.h5
  assert_failure 1
  assert_output --partial "camera.kind"
  aravis_rig
  run cam-bracket --rig aravis.json --patterns p/patterns.json --pattern white --scene cover -o r.h5
  assert_failure
  assert_not_exist r.h5
}

# bats test_tags=bad-input
@test "aravis: a camera id that does not exist is a clear error" {
  make_patterns
  aravis_rig
  run aravis_bracket -o r.h5
  assert_failure 1
  assert_output --partial "Aravis-Fake-TLBATS"
  assert_not_exist r.h5
}

@test "aravis: the fake camera captures a Bayer bracket with its manifest" {
  make_patterns
  aravis_rig
  start_camera
  run aravis_bracket -o white.h5
  assert_success
  validate white.h5.json
  run sss-info --expect raw --require /frames:uint16:0,96,128 white.h5
  assert_success
  run /usr/bin/python3 -c "
import json; m = json.load(open('white.h5.json'))
assert m['cfa'] == 'RGGB' and m['bit_depth'] == 8, m
assert m['camera']['serial'] == 'TLBATS', m['camera']
assert len(m['exposure_s']) == 4"
  assert_success
}

@test "aravis: 10% packet loss completes through retries; hopeless loss fails with no output" {
  make_patterns
  aravis_rig
  start_camera
  shim="$(dirname "$TL_BIN")/test-lib/libtl_udp_loss.so"
  [[ -f $shim ]] || shim="$TL_SOURCE_DIR/build/test-lib/libtl_udp_loss.so"
  # The shim is preloaded ahead of AddressSanitizer's runtime in a sanitized build (make
  # test-asan); it is built without the sanitizers, so the order is harmless.
  export ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}verify_asan_link_order=0"
  run env LD_PRELOAD="$shim" TL_UDP_LOSS=0.10 TL_UDP_LOSS_SEED=3 \
    cam-bracket --rig aravis.json --patterns p/patterns.json --pattern white \
    --camera-roi 0,0,128,96 --pixel-format BayerRG8 --longest 0.27 --settle 0 \
    --no-packet-socket --retries 40 -o lossy.h5
  assert_success
  run /usr/bin/python3 -c "
import json; m = json.load(open('lossy.h5.json'))
assert m['stats']['frames'] == 4 and m['stats']['retries'] > 0, m['stats']"
  assert_success
  run env LD_PRELOAD="$shim" TL_UDP_LOSS=0.8 TL_UDP_LOSS_SEED=3 \
    cam-bracket --rig aravis.json --patterns p/patterns.json --pattern white \
    --camera-roi 0,0,128,96 --pixel-format BayerRG8 --longest 0.27 --settle 0 \
    --no-packet-socket --retries 2 -o hopeless.h5
  assert_failure 1
  assert_output --partial "arrived incomplete"
  assert_not_exist hopeless.h5
}

@test "aravis: the camera killed mid-bracket is a clear error; earlier output intact; re-run works" {
  make_patterns
  aravis_rig
  start_camera
  aravis_bracket -o first.h5 -q
  cp first.h5 first.copy
  # The fake camera ignores exposure times, so a bracket is over in a fraction of a second;
  # a long settle keeps this one in progress (camera open, nothing captured) when it is killed.
  aravis_bracket --settle 6 -o second.h5 &
  pid=$!
  sleep 3
  kill -9 "$camera_pid"
  run wait "$pid"
  assert_failure
  assert_not_exist second.h5
  cmp first.h5 first.copy
  stop_camera
  start_camera
  run aravis_bracket -o second.h5
  assert_success
}

# bats test_tags=bad-input
@test "aravis: the camera reports its sensor; a rig file that contradicts it is refused" {
  make_patterns
  aravis_rig
  start_camera
  # The fake camera's sensor is 2048 x 2048 (its default region is 512 x 512).
  jq '.camera.resolution = [512, 512]' aravis.json > wrong.json
  RIG=wrong.json run aravis_bracket -o w.h5
  assert_failure 1
  assert_output --partial "the rig file gives camera.resolution 512x512, camera 'Aravis-Fake-TLBATS' reports a 2048x2048 sensor"
  assert_output --partial "leave it out"
  assert_not_exist w.h5
  jq '.camera.resolution = [2048, 2048]' aravis.json > right.json
  RIG=right.json run aravis_bracket -o r.h5
  assert_success
  # A virtual camera has no device to ask: there the field is required.
  jq 'del(.camera.resolution)' "$rigs/small.json" > virtual.json
  run cam-bracket --rig virtual.json --patterns p/patterns.json --pattern white -o v.h5
  assert_failure 1
  assert_output --partial "camera.resolution"
}

@test "window projector: while the bracket is captured, its screen shows the pattern pixel for pixel" {
  make_patterns
  aravis_rig
  start_xvfb
  # The projector is screen 1 of the display, its monitor at 300, 150 on that screen.
  jq --arg d "$display.1" '.projector = {"kind": "window", "display": $d, "position": [300, 150],
    "resolution": [256, 192], "refresh_hz": 30}' aravis.json > window.json
  start_camera
  cam-bracket --rig window.json --patterns p/patterns.json --pattern grid-03-07 \
    --camera-roi 0,0,128,96 --pixel-format BayerRG8 --longest 0.27 --settle 1 -o g.h5 &
  pid=$!
  # Screenshots of both screens for as long as the tool runs: every one must be black (the
  # window opens black) or the pattern file exactly, at its position, nothing else lit.
  n=0
  while kill -0 "$pid" 2> /dev/null; do
    n=$((n + 1))
    xwd -root -display "$display.1" -silent > "shot-$n.xwd" || break
    xwd -root -display "$display.0" -silent > "operator-$n.xwd" || break
  done
  run wait "$pid"
  assert_success
  ((n >= 2))
  run /usr/bin/python3 "$TL_SOURCE_DIR/tests/screen_shows.py" p/grid-03-07.png 300 150 shot-*.xwd
  assert_success
  assert_output --partial ": pattern"
  run /usr/bin/python3 "$TL_SOURCE_DIR/tests/screen_shows.py" --black operator-*.xwd
  assert_success
  run sss-info --expect raw --require /frames:uint16:0,96,128 g.h5
  assert_success

  # A window that does not fit the projector's screen is refused before any capture.
  jq '.projector.position = [500, 150]' window.json > off.json
  RIG=off.json run aravis_bracket -o off.h5
  assert_failure 1
  assert_output --partial "the projector's 256x192 window at 500, 150 does not fit on display '$display.1''s 640x400 screen"
  assert_not_exist off.h5
}
