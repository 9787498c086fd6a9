#!/usr/bin/env bats
# The demo recipe (examples/marble/Makefile, what `make demo` runs) end to end on the virtual
# rig: interrupted mid-way and re-run, its report checked against the issue's thresholds, then
# make -q up to date and an identical re-run that touches nothing.

load test_helper

at_most() {
  /usr/bin/python3 -c "import sys; sys.exit(0 if float('$1') <= float('$2') else 1)"
}

recipe() {
  make --no-print-directory -f "$TL_SOURCE_DIR/examples/marble/Makefile" OUT="$PWD/out" BIN="$TL_BIN" "$@"
}

mtimes() {
  find out -type f -printf '%p %T@\n' | sort
}

@test "demo: interrupted and re-run, it finishes; report within thresholds; re-run does nothing" {
  unset MAKEFLAGS MFLAGS MAKELEVEL
  # Interrupt the run once some captures exist (SIGTERM to make and its children).
  setsid bash -c "make --no-print-directory -f '$TL_SOURCE_DIR/examples/marble/Makefile' \
    OUT='$PWD/out' BIN='$TL_BIN' -j2 > first.log 2>&1" &
  pid=$!
  for _ in $(seq 1 600); do
    [[ $(ls out/raw/grid-*.h5 2>/dev/null | wc -l) -ge 10 ]] && break
    sleep 0.1
  done
  kill -TERM -- "-$pid"
  wait "$pid" || true
  [[ ! -e out/report.json ]] || false

  run recipe -j2
  assert_success
  # Nothing half-written survives: no temporaries, every data file matches its manifest's hash.
  [[ -z $(find out -name '.*.tmp-*') ]] || false
  for f in out/raw/*.h5 out/calib/*.h5 out/responses.h5 out/truth.h5 out/factor/*.h5; do
    sss-info --verify "$f" > /dev/null || { echo "corrupt: $f"; false; }
  done

  validate out/report.json out/factor/textures/nmf/material.json \
    out/factor/textures/knmf/material.json out/factor/textures/svdga/material.json
  [[ $(jq -r '[.methods[].name] | join(",")' out/report.json) == "nmf,knmf,svd-ga,tsvd" ]] || false
  r=out/report.json
  median=$(jq -r '.acquisition.responses_vs_truth.median' $r)
  nmf_avg=$(jq -r '.methods[] | select(.name == "nmf") | .rel_error.avg' $r)
  echo "responses vs truth median $median, nmf average relative error $nmf_avg" >&3
  at_most "$(jq -r '.acquisition.homography_rms_px' $r)" 0.1
  # examples/rigs/realistic.json, measured blind, against the issue's targets (docs/extract.md:
  # 2.1% / 2.9%): responses median < 3%, p95 < 8%; mapping RMS < 0.05 px, max < 0.2 px over
  # the ROI; the blur's width within 5%.
  at_most "$median" 0.03
  at_most "$(jq -r '.acquisition.responses_vs_truth.p95' $r)" 0.08
  at_most "$(jq -r '.acquisition.camera_model.mapping_rms_px' $r)" 0.05
  at_most "$(jq -r '.acquisition.camera_model.mapping_max_px' $r)" 0.2
  at_most "$(jq -r '.acquisition.camera_model.psf_width_error_centre | fabs' $r)" 0.05
  at_most "$(jq -r '.acquisition.camera_model.psf_width_error_corner | fabs' $r)" 0.05
  at_most "$nmf_avg" 0.05
  # knmf at nmf's storage (within 3%) ahead of it on both metrics (docs/knmf.md: 0.0091 against
  # 0.0160 per response, 0.0035 against 0.0037 relit).
  method() { jq -r ".methods[] | select(.name == \"$1\") | $2" $r; }
  at_most "$(method knmf .factored_bytes)" "$(method nmf .factored_bytes)"
  at_most "$(method nmf .factored_bytes)" "$(jq -n "$(method knmf .factored_bytes) * 1.03")"
  at_most "$(method knmf .rel_error.avg)" "$(method nmf .rel_error.avg)"
  at_most "$(method knmf .relight.mean)" "$(method nmf .relight.mean)"
  [[ -s out/report.md ]] || false
  # report.html, looked at in a real browser (headless Chromium): every picture loads, no
  # console error, not blank; the screenshot is kept (build/test-artefacts/demo-report.png).
  artefacts=${TL_ARTEFACTS:-$TL_BIN/../test-artefacts}
  mkdir -p "$artefacts"
  run /usr/bin/python3 "$TL_SOURCE_DIR/tests/browser_check.py" out/report.html \
    --screenshot "$artefacts/demo-report.png" --min-images 40
  assert_success
  echo "$output" >&3

  run recipe -q
  assert_success
  before=$(mtimes)
  run recipe
  assert_success
  refute_output --partial "bin/"
  [[ $(mtimes) == "$before" ]] || false
}
