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

# A small chain with every kind of picture: two clusters, nmf, knmf and svd-ga, relit.
picture_chain() {
  rig-sim truth "$materials/checker4.json" -o truth.h5 --quiet
  cluster truth.h5 --clusters 2 -o clusters.h5 --quiet
  nmf truth.h5 --clusters clusters.h5 --terms 4 --iterations 10 -o model-nmf.h5 --quiet
  knmf truth.h5 --clusters clusters.h5 --terms 3 --iterations 5 --start-iterations 5 -o model-knmf.h5 --quiet
  svd-ga truth.h5 --terms 2 --transform 3 --population 6 --generations 2 --refine 4 -o model-svdga.h5 --quiet
  mkdir -p eval
  for m in nmf knmf svdga; do
    mkdir -p eval/$m-relight
    sss-eval model-$m.h5 truth.h5 --name $m --relight-dir eval/$m-relight -o eval/$m.exr --quiet
  done
  # A white capture: any RGB EXR stands for it here.
  relight truth.h5 "$TL_SOURCE_DIR/examples/projections/astronaut.png" --fit resize -o white.exr --quiet
}

@test "report.html: every picture in its folder, the numbers of report.md, sound in a real browser" {
  picture_chain
  run sss-report --method nmf model-nmf.h5 eval/nmf.exr --method knmf model-knmf.h5 eval/knmf.exr \
    --method svd-ga model-svdga.h5 eval/svdga.exr -o report.json --markdown report.md \
    --html report.html --clusters clusters.h5 --responses truth.h5 --white white.exr
  assert_success
  validate report.json
  jq -e '.outputs | map(.path) | index("report.html")' report.json
  # The pictures: acquisition, the plots, and per model its error map, albedo, relit pairs
  # (five projections) and factors.
  for f in white labels albedo-measured compression convergence falloff scale \
    nmf-error nmf-albedo nmf-white-measured nmf-white-model nmf-checker-8-model nmf-F_00 nmf-H_03 \
    knmf-V_00 knmf-error svd-ga-f_00 svd-ga-v_01 svd-ga-stripes-2-model; do
    [[ -s report/$f.png ]] || { echo "missing report/$f.png"; ls report; false; }
  done
  # Each picture the page names is in the folder, and each file of the folder is on the page.
  grep -o 'src="[^"]*"' report.html | sed 's/src="//; s/"$//' | sort -u > linked
  (cd report && ls | sed 's|^|report/|') | sort > present
  diff linked present
  # The error maps are viridis (its dark end is (68, 1, 84)); the label map has both clusters.
  run /usr/bin/python3 -c "
from PIL import Image
e = Image.open('report/nmf-error.png').convert('RGB'); s = Image.open('report/scale.png').convert('RGB')
assert s.getpixel((0, 0)) == (68, 1, 84), s.getpixel((0, 0))
assert len(set(Image.open('report/labels.png').convert('RGB').getdata())) >= 2"
  assert_success
  # The numbers of report.md, under the same names.
  for name in "rel. error vs measured min / avg / max" "relight mean" "stripes-8"; do
    grep -qF "$name" report.md && grep -qF "$name" report.html || { echo "missing: $name"; false; }
  done
  avg=$(jq -r '.methods[0].rel_error.avg' report.json)
  grep -qF "$(printf '%.4f' "$avg")" report.html
  # In headless Chromium: every image loads, no console error, the page is not blank.
  artefacts=${TL_ARTEFACTS:-$TL_BIN/../test-artefacts}
  mkdir -p "$artefacts"
  run /usr/bin/python3 "$TL_SOURCE_DIR/tests/browser_check.py" report.html \
    --screenshot "$artefacts/sss-report.png" --min-images 40
  assert_success
  # Identical re-run: the page and its pictures keep their mtimes.
  before=$(stat -c %.9Y report.html report/*.png)
  sleep 1.1
  run sss-report --method nmf model-nmf.h5 eval/nmf.exr --method knmf model-knmf.h5 eval/knmf.exr \
    --method svd-ga model-svdga.h5 eval/svdga.exr -o report.json --html report.html \
    --clusters clusters.h5 --responses truth.h5 --white white.exr --overwrite
  assert_success
  [[ "$(stat -c %.9Y report.html report/*.png)" == "$before" ]] || false
  # A report of one model replaces the folder: the other models' pictures are gone.
  run sss-report --method nmf model-nmf.h5 eval/nmf.exr -o report.json --html report.html --overwrite
  assert_success
  [[ ! -e report/knmf-error.png && -s report/nmf-error.png ]] || false
}

@test "browser_check fails on a broken image and on a console error" {
  printf '<html><body><p>text</p><img src="gone.png"></body></html>' > broken.html
  run /usr/bin/python3 "$TL_SOURCE_DIR/tests/browser_check.py" broken.html --screenshot b.png
  assert_failure 1
  assert_output --partial "image 'gone.png' did not load"
  printf '<html><body><p>text</p><script>console.error("bad")</script></body></html>' > console.html
  run /usr/bin/python3 "$TL_SOURCE_DIR/tests/browser_check.py" console.html --screenshot c.png --min-images 0
  assert_failure 1
  assert_output --partial "console:"
}

# bats test_tags=bad-input
@test "report.html: pictures without --html, a page not named .html, a damaged input: refused, nothing written" {
  rig-sim truth "$materials/checker4.json" -o truth.h5 --quiet
  nmf truth.h5 --terms 2 --iterations 3 -o model-nmf.h5 --quiet
  sss-eval model-nmf.h5 truth.h5 -o eval.exr --no-relight --quiet
  run sss-report --method nmf model-nmf.h5 eval.exr -o report.json --clusters truth.h5
  assert_failure 2
  assert_output --partial "pictures for --html"
  run sss-report --method nmf model-nmf.h5 eval.exr -o report.json --html page.htm
  assert_failure 2
  assert_output --partial "does not end in .html"
  head -c 3000 truth.h5 > cut.h5
  run sss-report --method nmf model-nmf.h5 eval.exr -o report.json --html report.html --clusters cut.h5
  assert_failure 1
  assert_output --partial "sss-report: error:"
  assert_output --partial "cut.h5"
  [[ ! -e report.json && ! -e report.html && ! -e report ]] || false
  [[ -z $(find . -name '.*.tmp-*') ]] || false
  # Clusters of another sample's grid; a white capture holding NaN.
  jq '.grid.width = 15 | .grid.height = 15 | .kernel_size = 5 | del(.presets)' \
    "$materials/checker4.json" > small.json
  rig-sim truth small.json -o small.h5 --quiet
  cluster small.h5 --clusters 2 -o small-clusters.h5 --quiet
  run sss-report --method nmf model-nmf.h5 eval.exr -o report.json --html report.html --clusters small-clusters.h5
  assert_failure 1
  assert_output --partial "covers a 15x15 grid, the models a 32x32 one"
  OPENCV_IO_ENABLE_OPENEXR=1 /usr/bin/python3 -c "
import cv2, numpy as np
a = np.ones((8, 8, 3), np.float32); a[2, 3, 1] = np.nan
cv2.imwrite('nan.exr', a)"
  run sss-report --method nmf model-nmf.h5 eval.exr -o report.json --html report.html --white nan.exr
  assert_failure 1
  assert_output --partial "'nan.exr' holds a non-finite value"
  [[ ! -e report.json && ! -e report.html && ! -e report ]] || false
  # Without relit previews (--no-relight) the page says so instead of showing a broken image.
  run sss-report --method nmf model-nmf.h5 eval.exr -o report.json --html report.html
  assert_success
  ! grep -q 'relit</h3>' report.html
}
