#!/usr/bin/env bash
# Writes the fuzz harnesses' seed corpus (tests/fuzz/corpus/<harness>/seed-*): small valid
# files of every kind, made by the tools themselves on a tiny material and rig, so that
# fuzzing starts from inputs that reach deep into each reader.
#   tests/fuzz/make-seeds.sh BIN     BIN: the tools' folder (build/bin)
# Replaces only the seed-* files; inputs kept from findings (crash-*, other names) stay.
set -euo pipefail

bin=$(cd "${1:?usage: make-seeds.sh BIN}" && pwd)
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
corpus="$here/corpus"
export PATH="$bin:$PATH"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

# A 6 x 5 point checkerboard with a 5 x 5 kernel: every dataset of every kind, in a few KB.
jq '.grid = {"width": 6, "height": 5, "pixel_pitch_mm": 0.5} | .kernel_size = 5
    | .presets.small.grid = .grid | .presets.small.kernel_size = 5' \
  "$src/examples/materials/checker4.json" > material.json
rig-sim truth material.json -o responses.h5 -q
cluster responses.h5 --clusters 2 -o clusters.h5 -q
nmf responses.h5 --clusters clusters.h5 --terms 2 -o nmf.h5 -q
knmf responses.h5 --clusters clusters.h5 --terms 2 -o knmf.h5 -q
svd-ga responses.h5 --terms 2 --generations 2 --population 8 -o svdga.h5 -q
tsvd responses.h5 --rank 2 -o tsvd.h5 -q

# A 104 x 84 camera seeing an 80 x 64 projector: patterns, raw brackets, black level, HDR.
jq '.camera.resolution = [104, 84] | .projector.resolution = [80, 64]
    | .geometry = {"scale": 1.2}' "$src/examples/rigs/small.json" > rig.json
proj-pattern --projector 80x64 --roi 20,16,30,24 --dot-roi 0,0,80,64 --spacing 5 --dot-spacing 13 \
  -o p -q
cam-bracket --rig rig.json --patterns p/patterns.json --pattern white --count 2 --longest 0.1 \
  -o white.h5 -q
cam-bracket --rig rig.json --patterns p/patterns.json --pattern black --count 2 --longest 0.1 \
  -o black-0.h5 -q
cam-bracket --rig rig.json --patterns p/patterns.json --pattern black --count 2 --longest 0.1 \
  --capture 1 -o black-1.h5 -q
black-level black-0.h5 black-1.h5 -o black.h5 -q
hdr-merge white.h5 --black black.h5 -o white.exr -q

/usr/bin/python3 - <<'PY'
import json
import numpy as np
from PIL import Image
# Light images for relight: 8-bit RGB, 16-bit grey.
rng = np.random.default_rng(1)
Image.fromarray(rng.integers(0, 256, (5, 6, 3), dtype=np.uint8)).save("light-rgb8.png")
Image.fromarray(rng.integers(0, 65536, (64, 80), dtype=np.uint16)).save("pattern16.png")
# A calibration as homography-fit writes it (homography/2).
h = np.array([[1.2, 0.02, 3.0], [-0.01, 1.19, 2.0], [1e-5, 2e-5, 1.0]])
doc = {"schema": "homography/2", "tool": "homography-fit", "projector": [80, 64],
       "camera": [104, 84], "homography": h.tolist(), "inverse": np.linalg.inv(h).tolist(),
       "distortion": {"model": "brown-conrady", "centre": "image centre",
                      "normalised_by": "camera width", "k1": -0.01, "k2": 0.0, "p1": 0.0,
                      "p2": 0.0}}
json.dump(doc, open("homography.json", "w"), indent=2)
json.dump({"count": 7, "scale": 2.5, "name": "x", "flag": True, "list": ["a", "b"],
           "size": "4x3", "rect": "1,2,3,4"}, open("params.json", "w"))
PY

put() {  # put HARNESS FILE...: the files as seed-<name> of HARNESS
  local h=$1
  shift
  mkdir -p "$corpus/$h"
  for f in "$@"; do cp "$f" "$corpus/$h/seed-$(basename "$f")"; done
}
for h in black calibration clusters exr manifest material model params patterns png raw \
  responses rig; do
  rm -f "$corpus/$h"/seed-*
done
put black black.h5
put calibration homography.json
put clusters clusters.h5
put exr white.exr
put manifest responses.h5.json nmf.h5.json white.h5.json p/patterns.json clusters.h5.json
put material material.json "$src/examples/materials/marble.json"
put model nmf.h5 knmf.h5 svdga.h5 tsvd.h5 responses.h5
put params params.json
put patterns p/patterns.json
put png p/white.png p/grid-0-0.png p/dots-0.png light-rgb8.png pattern16.png
put raw white.h5
put responses responses.h5
put rig rig.json "$src/examples/rigs/small.json"
du -sh "$corpus"
