# The paper-size marble's parameters (examples/marble-paper/Makefile).
OUT ?= out/marble-paper
MATERIAL ?= $(EXAMPLE)/../materials/marble.json
# The material's paper preset: 128 x 128 points at 0.2 mm, K = 39 (Peers et al.: 128 x 128 to
# 277 x 277 points at K = 29 to 49).
PRESET ?= paper
# The preset's pitch, mm per projector pixel on the sample (responses.h5 records it).
PIXEL_PITCH ?= 0.2
RIG ?= $(EXAMPLE)/../rigs/paper.json
PROJECTOR ?= 176x176
# The grid in the middle of the projector, a margin of 24 pixels (more than K / 2) around it;
# spacing = K, so 39 x 39 = 1521 grid patterns light every point once.
ROI ?= 24,24,128,128
SPACING ?= 39
KERNEL ?= 39
DOT_ROI ?= 0,0,176,176
DOT_SPACING ?= 16
DOT_SHIFTS ?= 2
BLACK_CAPTURES ?= 16
SETTLE ?= 0
# Factorisation: one basis material with veins (C = 1), 16 terms (make results' marble row).
CLUSTERS ?= 1
TERMS ?= 16
NMF_ITERATIONS ?= 100
KNMF_ITERATIONS ?= 200
# svd-ga's search at this size as make results runs it: fitness on 2048 seeded points.
SVDGA_POPULATION ?= 10
SVDGA_GENERATIONS ?= 5
SVDGA_FITNESS_ROWS ?= 2048
SVDGA_REFINE ?= 20
