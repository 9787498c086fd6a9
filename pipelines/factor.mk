# factor.mk: from responses.h5 to compact models, their textures and a report (Peers et al.
# 2006 section 5; Kurt et al.):
#
#   cluster         -> $(FACTOR)/clusters.h5        basis materials and their kernels g_c
#   nmf             -> $(FACTOR)/model-nmf.h5       Rd ~ (F H) .* G, weighted NMF
#   svd-ga          -> $(FACTOR)/model-svdga.h5     Kurt et al.: GA-tuned transform + rank-K SVD
#   knmf            -> $(FACTOR)/model-knmf.h5      Peers' model with a kernel per term, at
#                                                   nmf's storage (docs/knmf.md)
#   tsvd            -> $(FACTOR)/model-tsvd.h5      the plain truncated SVD at nmf's storage
#   sss-eval        -> $(FACTOR)/eval/<model>.exr   against the measured responses, per
#                      response and relit (eval/<model>-relight/: the pairs under each projection)
#                      $(FACTOR)/eval/<model>-truth.exr   and against ground truth (TRUTH set)
#   export-textures -> $(FACTOR)/textures/<model>/material.json + EXR textures for renderers
#   relight         -> $(FACTOR)/relight/{measured,<model>}.exr   the sample under RELIGHT_IMAGE
#                      (measured responses vs each model, compared in the model's manifest)
#   sss-report      -> $(OUT)/report.json, $(OUT)/report.md, and the page with the pictures:
#                      $(OUT)/report.html (PNGs in $(OUT)/report/)
#
#   make -f pipelines/factor.mk RESPONSES=responses.h5 OUT=out/marble CLUSTERS=1 TERMS=16
#
# Included after acquire.mk (pipelines/sim.mk does so) it factors the responses that recipe
# measures; each step's parameters live in $(PARAMS)/<step>.json, rewritten only when a value
# changes, so a changed parameter re-runs exactly the steps it affects.

include $(dir $(lastword $(MAKEFILE_LIST)))common.mk

RESPONSES ?= $(OUT)/responses.h5
FACTOR ?= $(OUT)/factor
# Ground-truth responses.h5 (virtual rig): adds every figure against truth. Empty: none.
TRUTH ?=
# The camera model of the acquisition for the report: homography.json, psf.json and, on a
# virtual rig, camera-error.json (sim.mk sets them; empty: none).
HOMOGRAPHY ?=
PSF_MODEL ?=
CAMERA_ERROR ?=
# The measured responses against ground truth (rig-sim responses-error), for the report.
RESPONSES_ERROR ?=
# The white capture (demosaiced, camera view) report.html shows; empty: none.
WHITE_CAPTURE ?=

# cluster: one cluster per basis material of the sample.
CLUSTERS ?= 1
CLUSTER_KERNEL ?= mean
CLUSTER_EPS ?= 0.0001
# nmf
TERMS ?= 16
NMF_SCHEME ?= cd
NMF_ITERATIONS ?= 100
NMF_TOLERANCE ?= 0.0001
NMF_EPS ?= 0.0001

# knmf: as many terms as fit nmf's storage; its error's weights G^-alpha, every response alike.
KNMF_ITERATIONS ?= 500
KNMF_START_ITERATIONS ?= 50
KNMF_TOLERANCE ?= 0.0001
KNMF_ALPHA ?= 0.6
KNMF_BALANCE ?= responses

# svd-ga: K rank-1 terms per channel under transform ID (0..3) tuned by a pagmo2 algorithm.
# SVDGA_SEARCH=no fits ID0 (no transformation, no search: seconds); the model's manifest says
# what a search bought (stats.gain_over_id0: the RMSE's fall against ID0's).
SVDGA_TERMS ?= 5
SVDGA_SEARCH ?= yes
SVDGA_TRANSFORM ?= 3
SVDGA_ALGORITHM ?= sga
SVDGA_POPULATION ?= 30
SVDGA_GENERATIONS ?= 30
SVDGA_STALL ?= 8
# The search's fitness on a seeded subsample of FITNESS_ROWS points (0: all) and the local
# refinement's evaluations; the final model uses every point.
SVDGA_FITNESS_ROWS ?= 0
SVDGA_REFINE ?= 60
# Textures in half precision (export-textures --half): yes or no.
TEXTURES_HALF ?= yes
# A projector-space image to relight the measured and the modelled sample with (PNG/EXR).
RELIGHT_IMAGE ?= $(if $(wildcard $(OUT)/patterns/patterns.json),$(OUT)/patterns/dots-0.png)
# sss-eval judges every model also by its rendering under white, stripes, a checkerboard and
# this natural image (resized onto the sample); the relit pairs go to eval/<model>-relight/.
NATURAL_IMAGE ?= $(TL_ROOT)/examples/projections/astronaut.png

cluster_params = {"clusters": $(CLUSTERS), "kernel": "$(CLUSTER_KERNEL)", "eps": $(CLUSTER_EPS), "seed": $(SEED)}
nmf_params = {"terms": $(TERMS), "scheme": "$(NMF_SCHEME)", "iterations": $(NMF_ITERATIONS), "tolerance": $(NMF_TOLERANCE), "eps": $(NMF_EPS), "seed": $(SEED)}
knmf_params = {"iterations": $(KNMF_ITERATIONS), "start-iterations": $(KNMF_START_ITERATIONS), "tolerance": $(KNMF_TOLERANCE), "alpha": $(KNMF_ALPHA), "balance": "$(KNMF_BALANCE)", "eps": $(NMF_EPS), "seed": $(SEED)}
svdga_params = {"terms": $(SVDGA_TERMS), "transform": $(if $(filter no,$(SVDGA_SEARCH)),0,$(SVDGA_TRANSFORM)), "algorithm": "$(SVDGA_ALGORITHM)", "population": $(SVDGA_POPULATION), "generations": $(SVDGA_GENERATIONS), "stall": $(SVDGA_STALL), "fitness-rows": $(SVDGA_FITNESS_ROWS), "refine": $(SVDGA_REFINE), "seed": $(SEED)}
$(foreach step,cluster nmf knmf svdga,$(call keep-params,$(step)))

# Every model is evaluated, relit and reported; the TEXTURED ones also become textures
# (tsvd is a baseline, not a renderer's model).
MODELS := nmf knmf svdga tsvd
TEXTURED := nmf knmf svdga
model_file = $(FACTOR)/model-$1.h5

.PHONY: factor textures relight report
factor: $(foreach m,$(MODELS),$(call model_file,$(m)))
TEXTURES := $(foreach m,$(TEXTURED),$(FACTOR)/textures/$(m)/material.json)
RELIGHTS := $(if $(RELIGHT_IMAGE),$(foreach m,measured $(MODELS),$(FACTOR)/relight/$(m).exr))
textures: $(TEXTURES)
relight: $(RELIGHTS)
report: $(OUT)/report.json

$(FACTOR)/clusters.h5: $(RESPONSES) $(PARAMS)/cluster.json $(BIN)/cluster
	@mkdir -p $(@D)
	$(LAUNCH) $(BIN)/cluster --params $(PARAMS)/cluster.json $< -o $@ --overwrite --quiet
	@touch $@

$(FACTOR)/model-nmf.h5: $(RESPONSES) $(FACTOR)/clusters.h5 $(PARAMS)/nmf.json $(BIN)/nmf
	$(LAUNCH) $(BIN)/nmf --params $(PARAMS)/nmf.json $< --clusters $(FACTOR)/clusters.h5 -o $@ --overwrite $(PROGRESS)
	@touch $@

$(FACTOR)/model-knmf.h5: $(RESPONSES) $(FACTOR)/clusters.h5 $(FACTOR)/model-nmf.h5 $(PARAMS)/knmf.json $(BIN)/knmf
	$(LAUNCH) $(BIN)/knmf --params $(PARAMS)/knmf.json $< --clusters $(FACTOR)/clusters.h5 \
	  --match $(FACTOR)/model-nmf.h5 -o $@ --overwrite $(PROGRESS)
	@touch $@

$(FACTOR)/model-svdga.h5: $(RESPONSES) $(PARAMS)/svdga.json $(BIN)/svd-ga
	@mkdir -p $(@D)
	$(LAUNCH) $(BIN)/svd-ga --params $(PARAMS)/svdga.json $< -o $@ --overwrite $(PROGRESS)
	@touch $@

$(FACTOR)/model-tsvd.h5: $(RESPONSES) $(FACTOR)/model-nmf.h5 $(BIN)/tsvd
	$(LAUNCH) $(BIN)/tsvd $< --match $(FACTOR)/model-nmf.h5 -o $@ --overwrite --quiet
	@touch $@

$(FACTOR)/eval/%.exr: $(FACTOR)/model-%.h5 $(RESPONSES) $(NATURAL_IMAGE) $(BIN)/sss-eval
	@mkdir -p $(@D)/$*-relight
	$(BIN)/sss-eval $< $(RESPONSES) --name $* --projection natural=$(NATURAL_IMAGE) \
	  --relight-dir $(@D)/$*-relight -o $@ --overwrite --quiet
	@touch $@

$(FACTOR)/eval/%-truth.exr: $(FACTOR)/model-%.h5 $(TRUTH) $(NATURAL_IMAGE) $(BIN)/sss-eval
	@mkdir -p $(@D)
	$(BIN)/sss-eval $< $(TRUTH) --name $* --projection natural=$(NATURAL_IMAGE) -o $@ --overwrite --quiet
	@touch $@

$(FACTOR)/textures/%/material.json: $(FACTOR)/model-%.h5 $(FACTOR)/eval/%.exr $(BIN)/export-textures
	$(BIN)/export-textures $< --evaluation $(FACTOR)/eval/$*.exr $(if $(filter yes,$(TEXTURES_HALF)),--half) \
	  -o $(@D) --overwrite --quiet
	@touch $@

$(FACTOR)/relight/measured.exr: $(RESPONSES) $(RELIGHT_IMAGE) $(BIN)/relight
	@mkdir -p $(@D)
	$(BIN)/relight $(RESPONSES) $(RELIGHT_IMAGE) -o $@ --preview $(@D)/measured.png --overwrite --quiet
	@touch $@

$(FACTOR)/relight/%.exr: $(FACTOR)/model-%.h5 $(FACTOR)/relight/measured.exr $(BIN)/relight
	$(BIN)/relight $< $(RELIGHT_IMAGE) -o $@ --compare $(FACTOR)/relight/measured.exr \
	  --preview $(@D)/$*.png --overwrite --quiet
	@touch $@

EVALS := $(foreach m,$(MODELS),$(FACTOR)/eval/$(m).exr $(if $(TRUTH),$(FACTOR)/eval/$(m)-truth.exr))
# The report names each model by its method (svd-ga's files say svdga).
report_name = $(if $(filter svdga,$1),svd-ga,$1)
report_method = --method $(call report_name,$1) $(call model_file,$1) $(FACTOR)/eval/$1.exr $(if $(TRUTH),$(FACTOR)/eval/$1-truth.exr)

$(OUT)/report.json: $(EVALS) $(HOMOGRAPHY) $(PSF_MODEL) $(CAMERA_ERROR) $(RESPONSES_ERROR) $(WHITE_CAPTURE) \
    $(FACTOR)/clusters.h5 $(RESPONSES) $(BIN)/sss-report
	$(BIN)/sss-report $(if $(HOMOGRAPHY),--homography $(HOMOGRAPHY)) $(if $(PSF_MODEL),--psf $(PSF_MODEL)) \
	  $(if $(CAMERA_ERROR),--camera-error $(CAMERA_ERROR)) \
	  $(if $(RESPONSES_ERROR),--responses-error $(RESPONSES_ERROR)) \
	  $(foreach m,$(MODELS),$(call report_method,$(m))) \
	  -o $@ --markdown $(OUT)/report.md --html $(OUT)/report.html \
	  --clusters $(FACTOR)/clusters.h5 --responses $(RESPONSES) $(if $(WHITE_CAPTURE),--white $(WHITE_CAPTURE)) \
	  --overwrite --quiet
	@touch $@
