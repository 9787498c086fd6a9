# The marble at the papers' scale on the virtual rig: 128 x 128 points at K = 39 (0.3 GB of
# responses, 1521 grid patterns), seen by examples/rigs/paper.json (realistic.json's optics on a
# 176 x 176 projector and a 512 x 512 camera); ground truth, calibration, acquisition, Peers'
# NMF, knmf, Kurt's svd-ga, evaluation, textures, report. Not part of `make test` (hours of
# one machine; tests/cli/marble-paper.bats runs the same recipe at a reduced size):
#
#   make -f examples/marble-paper/Makefile OUT=out/marble-paper -j2
#   make performance        # from nothing, timed, then its re-runs: docs/performance.md
#
# The parameters are in params.mk; as in examples/marble, each step's values land in
# $(OUT)/params/<step>.json, so a changed parameter re-runs exactly the steps it affects.
EXAMPLE := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
include $(EXAMPLE)/params.mk
include $(EXAMPLE)/../../pipelines/sim.mk
