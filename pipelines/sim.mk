# sim.mk: the whole chain on the virtual rig, for a material description: its ground truth,
# the calibration and acquisition (calibrate.mk + acquire.mk, every capture seeing the virtual
# scene), then the factorisation, evaluation and report (factor.mk), everything checked
# against the truth:
#
#   rig-sim truth   -> $(OUT)/truth.h5      Rd of the material over the ROI (the reference)
#   ...             -> $(OUT)/responses.h5  measured through the virtual projector and camera
#   ...             -> $(OUT)/report.json   figures against the measurement and the truth
#
#   make -f pipelines/sim.mk MATERIAL=examples/materials/marble.json PRESET=small \
#       RIG=examples/rigs/small.json PROJECTOR=256x192 ROI=112,80,32,32 SPACING=15 OUT=out/marble
#
# The ROI's size must be the material preset's grid and SPACING at least its kernel size K
# (KERNEL defaults to the preset's K): rig-sim truth and extract-responses then describe the
# same responses.

include $(dir $(lastword $(MAKEFILE_LIST)))common.mk

MATERIAL ?= $(TL_ROOT)/examples/materials/marble.json
PRESET ?= small
TRUTH := $(OUT)/truth.h5
COMPARE := $(TRUTH)
HOMOGRAPHY := $(OUT)/calib/homography.json
PSF_MODEL := $(OUT)/calib/psf.json
CAMERA_ERROR := $(OUT)/calib/camera-error.json
RESPONSES_ERROR := $(OUT)/responses-error.json
WHITE_CAPTURE := $(OUT)/rgb/white.exr

# The ROI origin is grid point (0, 0) of the truth.
# The virtual sample is the ROI's size, on black (docs/rig.md): the light a defocused projector
# spreads past its edge enters nothing. A fact of the scene, as the ROI is, not of the optics.
BEYOND_ROI ?= nothing
ROI ?= 256,128,512,512
truth_params = {"preset": "$(PRESET)", "origin": "$(word 1,$(subst $(comma), ,$(ROI))),$(word 2,$(subst $(comma), ,$(ROI)))"}
$(call keep-params,truth)

.DEFAULT_GOAL := all
.PHONY: all truth
all: $(OUT)/report.json
truth: $(TRUTH)

$(TRUTH): $(MATERIAL) $(PARAMS)/truth.json $(BIN)/rig-sim
	@mkdir -p $(@D)
	$(BIN)/rig-sim truth --params $(PARAMS)/truth.json $(MATERIAL) -o $@ --overwrite --quiet
	@touch $@

include $(TL_ROOT)/pipelines/acquire.mk
include $(TL_ROOT)/pipelines/factor.mk
.DEFAULT_GOAL := all
# Only now are TEXTURES and RELIGHTS known (factor.mk): prerequisites expand when read.
all: $(TEXTURES) $(RELIGHTS)
