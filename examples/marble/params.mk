# The marble example's parameters (examples/marble/Makefile).
OUT ?= out/marble
MATERIAL ?= $(EXAMPLE)/../materials/marble.json
PRESET ?= small
# The demo's virtual rig: a 104x80 projector seen by a 320x240 camera at ~2.5 camera pixels per
# projector pixel, rotated and tilted, with lens distortion, a PSF halo that widens towards the
# corners and a defocused projector; the calibration estimates all of it from the dot captures.
RIG ?= $(EXAMPLE)/../rigs/realistic.json
PROJECTOR ?= 104x80
# The preset's 32 x 32 grid in the middle of the projector; grid spacing = kernel size K = 15.
ROI ?= 36,24,32,32
SPACING ?= 15
KERNEL ?= 15
DOT_ROI ?= 0,0,104,80
DOT_SPACING ?= 16
DOT_SHIFTS ?= 2
BLACK_CAPTURES ?= 16
SETTLE ?= 0
# Factorisation: marble is one basis material with veins (Peers et al.: C = 1).
CLUSTERS ?= 1
TERMS ?= 8
NMF_ITERATIONS ?= 100
