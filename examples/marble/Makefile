# The marble sample end to end on the virtual rig: ground truth, calibration, acquisition,
# Peers' NMF and Kurt's svd-ga, evaluation against the measurement and the truth, textures,
# report. `make demo` at the top runs it; by hand, from anywhere:
#
#   make -f examples/marble/Makefile OUT=out/marble -j2
#   make -f examples/marble/Makefile OUT=out/marble TERMS=12     # re-runs nmf and what follows
#
# The parameters are in params.mk; each step's own values land in $(OUT)/params/<step>.json,
# which that step's rule lists, so a changed parameter re-runs exactly the steps it affects.
EXAMPLE := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
include $(EXAMPLE)/params.mk
include $(EXAMPLE)/../../pipelines/sim.mk
