# acquire.mk: from a rig file and pattern parameters to responses.h5 (Peers et al. 2006,
# section 4). The calibration (pipelines/calibrate.mk, included) with the white cover, then,
# with the sample in place:
#
#   cam-bracket       -> $(OUT)/raw/black-N.h5     $(BLACK_CAPTURES) captures of the black pattern
#                        (EXPOSURE_PLAN=white: every grid bracket planned from calib/flat.exr)
#   black-level       -> $(OUT)/calib/black.h5
#   cam-bracket       -> $(OUT)/raw/grid-X-Y.h5    one bracket per grid pattern
#   hdr-merge         -> $(OUT)/hdr/grid-X-Y.exr   black-subtracted, flat-fielded
#   demosaic          -> $(OUT)/rgb/grid-X-Y.exr
#
# With MULTIPLEX=hadamard the grid offsets are shown in groups under S-matrix codes instead:
#
#   cam-bracket       -> $(OUT)/raw/mux-G-J.h5     one bracket per multiplexed pattern
#   hdr-merge         -> $(OUT)/hdr/mux-G-J.exr    --black-rule subtract: linear, nothing zeroed
#                        $(OUT)/hdr/mux-G-J.var.exr  each pixel's variance
#   demux             -> $(OUT)/demux/grid-X-Y.exr the single-offset mosaics, black rule applied,
#                        and their variances (.var.exr)
#   demosaic          -> $(OUT)/rgb/grid-X-Y.exr   and on as above
#   extract-responses -> $(OUT)/responses.h5       white balanced by the white cover's capture
#   rig-sim responses-error -> $(OUT)/responses-error.json   (COMPARE set) against ground truth
#
#   make -f pipelines/acquire.mk RIG=lab.json PROJECTOR=1024x768 ROI=256,128,512,512 -j4
#   make -f pipelines/acquire.mk RIG=examples/rigs/small.json PROJECTOR=256x192 \
#       ROI=96,64,32,32 SPACING=7 KERNEL=7 TRUTH=truth.h5    (the virtual rig)
#
# After a recalibration (a new calib/homography.json) only extract-responses runs again; a
# re-run with nothing changed runs nothing.

include $(dir $(lastword $(MAKEFILE_LIST)))calibrate.mk
.DEFAULT_GOAL := responses

# The grid captures' bracket (cam-bracket), and the sample's black captures' with it: by default
# the calibration's. A shorter one saves capture time at the cost of noisier tails, for the
# plain grid and for multiplexed codes alike (docs/multiplex.md measures both).
GRID_SHORTEST ?= $(SHORTEST)
GRID_LONGEST ?= $(LONGEST)
GRID_EXPOSURES ?= $(EXPOSURES)
# EXPOSURE_PLAN: fixed (the bracket above) or white (cam-bracket --white: the longest exposure
# planned from the white's capture, calib/flat.exr, where the mean pixel under the set's
# brightest grid pattern reaches FILL of the full scale, at most GRID_LONGEST; brighter
# multiplexed patterns get shorter brackets, the black captures the same one). docs/multiplex.md:
# with hadamard n = 15 the plan takes 0.45 of the fixed 2 s bracket's capture time for a median
# error 1.00 to 1.07 times and a tail error 1.00 to 1.11 times the fixed one's; hence not the
# default.
EXPOSURE_PLAN ?= fixed
FILL ?= 0.5
PLAN_WHITE :=
ifeq ($(EXPOSURE_PLAN),white)
PLAN_WHITE := $(OUT)/calib/flat.exr
else ifneq ($(EXPOSURE_PLAN),fixed)
$(error EXPOSURE_PLAN is '$(EXPOSURE_PLAN)'; use fixed or white)
endif
grid_bracket_params = {"shortest": $(GRID_SHORTEST), "longest": $(GRID_LONGEST), "count": $(GRID_EXPOSURES), "settle": $(SETTLE), "seed": $(SEED)$(if $(PLAN_WHITE),$(comma) "fill": $(FILL))}
# demux: the black rule on the recovered values (as hdr-merge's) and the negative-light check.
DEMUX_CHECK_Z ?= 4
demux_params = {"confidence": $(CONFIDENCE), "check-z": $(DEMUX_CHECK_Z), "min-flat": $(MIN_FLAT)}
$(foreach step,grid_bracket demux,$(call keep-params,$(step)))

# Responses (extract-responses). KERNEL 0: the largest odd size the spacing allows.
KERNEL ?= 0
SUPERSAMPLE ?= 3
PIXEL_PITCH ?= 0.1
# The white cover's albedo (R,G,B or one value): white balance maps its capture to it.
ALBEDO ?= 0.8
# extract-responses --memory-mb: its buffered rows and the defocus correction's one copy of them
# (286 MB at the papers' 128 x 128 points, K = 39; less multiplies that step's time).
MEMORY_MB ?= 2048
# Ground-truth responses.h5 of the same grid and K to compare with: a comparison step
# (rig-sim responses-error -> $(OUT)/responses-error.json); extract-responses never reads it.
COMPARE ?=

# The camera model the responses are fitted to (extract-responses --method invert): the mapping
# and the blur the calibration estimated (calib/homography.json, calib/psf.json). PSF_SIGMA
# overrides the blur with a single Gaussian of that sigma in camera pixels (0: the pixel box).
EXTRACT_METHOD ?= invert
# How the inversion is solved (extract-responses --solver): auto, pattern (all points of a grid
# pattern at once) or window (each point alone); docs/extract.md.
EXTRACT_SOLVER ?= auto
PSF_SIGMA ?=
EXTRACT_PSF := $(if $(PSF_SIGMA),,$(OUT)/calib/psf.json)
# What the light a defocused projector spreads past the ROI's edge lands on (extract-responses
# --beyond-roi): sample (the sample goes on past the ROI) or nothing (it ends at the ROI's edge).
BEYOND_ROI ?= sample
# extract-responses --threads (0: every core). Not a parameter of the result (the responses are
# byte-identical for any count), so it stays out of params/extract.json and a change re-runs nothing.
EXTRACT_THREADS ?= 0

extract_params = {"kernel-size": $(KERNEL), "supersample": $(SUPERSAMPLE), "pixel-pitch": $(PIXEL_PITCH), "reference": "$(ALBEDO)", "memory-mb": $(MEMORY_MB), "method": "$(EXTRACT_METHOD)", "solver": "$(EXTRACT_SOLVER)", "beyond-roi": "$(BEYOND_ROI)"$(if $(PSF_SIGMA),$(comma) "psf-sigma": $(PSF_SIGMA))}
$(call keep-params,extract)

.PHONY: responses
responses: $(OUT)/responses.h5 $(if $(TRUTH),$(OUT)/calib/camera-error.json) \
  $(if $(COMPARE),$(OUT)/responses-error.json)

BLACK_RAW := $(foreach n,$(shell seq 1 $(BLACK_CAPTURES)),$(OUT)/raw/black-$(n).h5)
ifeq ($(MULTIPLEX),hadamard)
CAPTURE_IDS := $(MUX_IDS)
else ifeq ($(MULTIPLEX),none)
CAPTURE_IDS := $(GRID_IDS)
else
$(error MULTIPLEX is '$(MULTIPLEX)'; use none or hadamard)
endif
GRID_RAW := $(foreach p,$(CAPTURE_IDS),$(OUT)/raw/$(p).h5)
GRID_RGB := $(foreach p,$(GRID_IDS),$(OUT)/rgb/$(p).exr)
GRID_BRACKET_DEPS := $(RIG) $(PATTERNS) $(PARAMS)/grid_bracket.json $(BIN)/cam-bracket $(PLAN_WHITE)

# The sample's black with the grid captures' bracket: the black rule compares them with its
# variance, which depends on the exposures.
$(BLACK_RAW): $(OUT)/raw/black-%.h5: $(OUT)/patterns/black.png $(GRID_BRACKET_DEPS) $(TRUTH)
	@mkdir -p $(@D)
	$(CAM_BRACKET) --params $(PARAMS)/grid_bracket.json --rig $(RIG) --patterns $(PATTERNS) \
	  --pattern black --capture $* $(SAMPLE_SCENE) $(if $(PLAN_WHITE),--white $(PLAN_WHITE)) -o $@ --overwrite --quiet
	@touch $@

$(GRID_RAW): $(OUT)/raw/%.h5: $(OUT)/patterns/%.png $(GRID_BRACKET_DEPS) $(TRUTH)
	@mkdir -p $(@D)
	$(CAM_BRACKET) --params $(PARAMS)/grid_bracket.json --rig $(RIG) --patterns $(PATTERNS) \
	  --pattern $* $(SAMPLE_SCENE) $(if $(PLAN_WHITE),--white $(PLAN_WHITE)) -o $@ --overwrite --quiet
	@touch $@

# The sample's black level: the background light it scatters differs from the cover's.
$(OUT)/calib/black.h5: $(BLACK_RAW) $(BIN)/black-level
	@mkdir -p $(@D)
	$(BIN)/black-level $(BLACK_RAW) -o $@ --overwrite --quiet
	@touch $@

$(foreach p,$(CAPTURE_IDS),$(OUT)/hdr/$(p).exr): $(OUT)/hdr/%.exr: $(OUT)/raw/%.h5 \
    $(OUT)/calib/black.h5 $(OUT)/calib/flat.exr $(PARAMS)/hdr.json $(BIN)/hdr-merge
	@mkdir -p $(@D)
	$(BIN)/hdr-merge --params $(PARAMS)/hdr.json $< --black $(OUT)/calib/black.h5 \
	  $(if $(filter hadamard,$(MULTIPLEX)),--black-rule subtract --variance $(OUT)/hdr/$*.var.exr) \
	  --flat $(OUT)/calib/flat.exr -o $@ --overwrite --quiet
	@touch $@

ifeq ($(MULTIPLEX),hadamard)
# Every group at once: demux replaces $(OUT)/demux as one folder.
$(OUT)/demux/demux.json: $(foreach p,$(MUX_IDS),$(OUT)/hdr/$(p).exr) $(OUT)/calib/black.h5 \
    $(OUT)/calib/flat.exr $(PATTERNS) $(PARAMS)/demux.json $(BIN)/demux
	$(BIN)/demux --params $(PARAMS)/demux.json --patterns $(PATTERNS) --images $(OUT)/hdr \
	  --black $(OUT)/calib/black.h5 --flat $(OUT)/calib/flat.exr --variance -o $(@D) --overwrite --quiet
	@touch $@

$(GRID_RGB): $(OUT)/rgb/%.exr: $(OUT)/demux/demux.json $(PARAMS)/demosaic.json $(BIN)/demosaic
	@mkdir -p $(@D)
	$(BIN)/demosaic --params $(PARAMS)/demosaic.json $(OUT)/demux/$*.exr -o $@ --overwrite --quiet
	@touch $@
endif

$(OUT)/responses.h5: $(GRID_RGB) $(OUT)/rgb/white.exr $(OUT)/calib/homography.json $(EXTRACT_PSF) \
    $(PATTERNS) $(PARAMS)/extract.json $(BIN)/extract-responses
	$(BIN)/extract-responses --params $(PARAMS)/extract.json --patterns $(PATTERNS) \
	  --homography $(OUT)/calib/homography.json $(if $(EXTRACT_PSF),--psf $(EXTRACT_PSF)) \
	  --images $(OUT)/rgb --white $(OUT)/rgb/white.exr --threads $(EXTRACT_THREADS) -o $@ --overwrite --quiet
	@touch $@

# Virtual rig only: the responses against the ground truth they were measured from.
$(OUT)/responses-error.json: $(OUT)/responses.h5 $(COMPARE) $(BIN)/rig-sim
	$(BIN)/rig-sim responses-error $(OUT)/responses.h5 $(COMPARE) -o $@ --overwrite --quiet
	@touch $@
