# The marble example's parameters (examples/marble/Makefile).
OUT ?= out/marble
MATERIAL ?= $(EXAMPLE)/../materials/marble.json
PRESET ?= small
# The small virtual rig: a 256x192 projector seen by a 320x240 camera, rotated and tilted.
RIG ?= $(EXAMPLE)/../rigs/small.json
PROJECTOR ?= 256x192
# The preset's 32 x 32 grid in the middle of the projector; grid spacing = kernel size K = 15.
ROI ?= 112,80,32,32
SPACING ?= 15
KERNEL ?= 15
DOT_ROI ?= 0,0,256,192
DOT_SPACING ?= 24
DOT_SHIFTS ?= 2
BLACK_CAPTURES ?= 16
SETTLE ?= 0
# Factorisation: marble is one basis material with veins (Peers et al.: C = 1).
CLUSTERS ?= 1
TERMS ?= 8
NMF_ITERATIONS ?= 200
