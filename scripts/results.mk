# The quality and performance results of docs/results.md, regenerated from scratch or resumed:
# every step is a file with its tool binary and inputs as prerequisites, so a re-run redoes only
# what changed or was never finished (writes are atomic; an interrupted step leaves nothing).
#
#   make results                              paper preset into out/results/paper, docs/results.md,
#                                             docs/results.json and docs/results-curve.png
#   make results RESULTS_PRESET=small         32 x 32, K = 15: minutes; out/results/small
#   make results RESULTS_RUNS="marble:16:1"   a subset; runs are material:terms:clusters
#
# A tool keeps an output whose bytes did not change with its old mtime; each rule touches its
# target so that make, which has no restat, does not run it again next time.
#
# Per run (nmf's terms T and clusters C): rig-sim truth -> [cluster] -> nmf (Peers et al.), then
# at no more storage than that nmf model: knmf --match, svd-ga --match (Kurt et al.), tsvd
# --match (the plain truncated SVD) and scikit-learn's NMF of the offset layout at tsvd's rank
# (scripts/sklearn_nmf.py, the outside anchor); every model -> sss-eval against the truth, with
# the relighting error under white, stripes, a checkerboard and a photograph. The curve runs
# repeat this at more storage levels of one material. scripts/results.py writes the documents
# from the evaluations' JSON rows, the manifests' timings and bench_nmf's report.
SHELL := bash
.SHELLFLAGS := -eu -o pipefail -c
.DELETE_ON_ERROR:
.SUFFIXES:
MAKEFLAGS += --warn-undefined-variables --no-builtin-rules

BUILD ?= build
RESULTS_PRESET ?= paper
RESULTS_OUT ?= out/results/$(RESULTS_PRESET)
RESULTS_ITERATIONS ?= 100
RESULTS_SEED ?= 1
PYTHON ?= /usr/bin/python3
# Peers et al. 2006's settings (Table 1) for the catalogue's materials; C = 1 is their marble
# close-up (one kernel of every point); homogeneous has no row there (one kernel fits it).
RUNS_paper := marble:16:1 checker4:20:10 candle:12:10 checker8:8:10 onyx-lines:20:10 \
  crystal-cracks:12:5 homogeneous:8:1
# The error-vs-compression curve: the marble at more nmf terms (about 1/24, 1/76, 1/127, 1/253
# of the responses; T = 16 above is 1/47), every method at each level's storage.
CURVE_paper := marble:32:1 marble:10:1 marble:6:1 marble:3:1
# 32 x 32 points, K = 15: terms scaled down so that the compression stays near 1/35.
RUNS_small := marble:3:1 checker4:3:2
CURVE_small := marble:6:1 marble:2:1
RESULTS_RUNS ?= $(RUNS_$(RESULTS_PRESET))
RESULTS_CURVE ?= $(CURVE_$(RESULTS_PRESET))
ifeq ($(RESULTS_PRESET),paper)
RESULTS_DOC ?= docs/results.md
RESULTS_BENCH ?= yes
# knmf's sweeps: 3.6 s each on the paper-size marble at T = 15 and 10 s at T = 30 (docs/knmf.md).
# 200 sweeps come within 6-7% of 400's metrics (bench/knmf-convergence.sh), at about 10,000 CPU
# seconds for the whole run's knmf fits, so the paper preset takes that budget (its manifests
# say where each run stopped) and the small one the tool's default.
RESULTS_KNMF_ITERATIONS ?= 200
else
RESULTS_DOC ?= $(RESULTS_OUT)/results.md
RESULTS_BENCH ?= no
RESULTS_KNMF_ITERATIONS ?= 500
endif
RESULTS_JSON ?= $(basename $(RESULTS_DOC)).json
RESULTS_PLOT ?= $(basename $(RESULTS_DOC))-curve.png
# svd-ga's search (Kurt et al.: ID3 tuned by pagmo's sga), shortened: 10 individuals, 5
# generations (the tool's 30 x 30 took 11 minutes on the paper-size homogeneous slab at K = 14
# and bought 0.005% of RMSE on the marble, docs/svd-ga.md); at the paper preset its fitness on a
# seeded subsample of rows (the same optimum, a quarter of the time).
RESULTS_SVDGA_paper := --fitness-rows 2048 --population 10 --generations 5 --refine 20
RESULTS_SVDGA_small := --population 10 --generations 5 --refine 20
RESULTS_SVDGA ?= $(RESULTS_SVDGA_$(RESULTS_PRESET))
# scikit-learn's iterations at most (its default is 200; 400 take 84 s on the paper-size marble).
RESULTS_SKLEARN_ITERATIONS ?= 400
METHODS := nmf knmf svdga tsvd sklearn-nmf
PROJECTION := natural=examples/projections/astronaut.png

BIN ?= $(BUILD)/bin
O := $(RESULTS_OUT)
MATERIALS := examples/materials
GENERATOR := scripts/results.py
Q := --quiet --overwrite --seed $(RESULTS_SEED)

run_name = $(word 1,$(subst :, ,$1))-T$(word 2,$(subst :, ,$1))-C$(word 3,$(subst :, ,$1))
NAMES := $(foreach r,$(RESULTS_RUNS),$(call run_name,$r))
CURVE_NAMES := $(foreach r,$(RESULTS_CURVE),$(call run_name,$r))
# The table's runs first, then the curve's (make -j starts them in this order).
ALL_RUNS := $(RESULTS_RUNS) $(filter-out $(RESULTS_RUNS),$(RESULTS_CURVE))
EVALS := $(foreach r,$(ALL_RUNS),$(foreach m,$(METHODS),$O/$(call run_name,$r)/$m.eval.json))
BENCH := $(if $(filter yes,$(RESULTS_BENCH)),$O/bench-nmf.txt)

.PHONY: all
all: $(RESULTS_DOC)

# One command writes the three; the document is the target that stands for them.
$(RESULTS_DOC): $(EVALS) $(BENCH) $(GENERATOR)
	@mkdir -p $(@D)
	$(PYTHON) $(GENERATOR) --preset $(RESULTS_PRESET) --dir $O --iterations $(RESULTS_ITERATIONS) \
	  --knmf-iterations $(RESULTS_KNMF_ITERATIONS) --sklearn-iterations $(RESULTS_SKLEARN_ITERATIONS) \
	  --svdga "$(RESULTS_SVDGA)" --seed $(RESULTS_SEED) $(if $(BENCH),--bench $(BENCH)) \
	  --catalogue "$(foreach r,$(RUNS_$(RESULTS_PRESET)),$(call run_name,$r))" \
	  --curve "$(CURVE_NAMES)" --json $(RESULTS_JSON) --plot $(RESULTS_PLOT) -o $@ $(NAMES)

$O/truth-%.h5: $(MATERIALS)/%.json $(BIN)/rig-sim
	@mkdir -p $(@D)
	$(BIN)/rig-sim truth $< --preset $(RESULTS_PRESET) -o $@ $Q
	touch $@

# bench_nmf factors the paper-size marble it finds in TMPDIR/tl-bench-nmf/: the catalogue's
# own truth when the preset is paper (linked, not computed twice).
$O/bench-nmf.txt: $(BIN)/bench_nmf $(MATERIALS)/marble.json \
    $(if $(filter paper,$(RESULTS_PRESET)),$O/truth-marble.h5)
	@mkdir -p $O/tl-bench-nmf
	$(if $(filter paper,$(RESULTS_PRESET)),ln -f $O/truth-marble.h5 $O/tl-bench-nmf/marble-paper.h5)
	TMPDIR=$(abspath $O) $(BIN)/bench_nmf $(MATERIALS)/marble.json > $@.tmp
	mv $@.tmp $@

# Rules of one run: $1 material, $2 terms, $3 clusters, $4 its folder.
define RUN_RULES
$4/clusters.h5: $O/truth-$1.h5 $(BIN)/cluster
	@mkdir -p $$(@D)
	$(BIN)/cluster $$< --clusters $3 -o $$@ $Q
	touch $$@

$4/nmf.h5: $O/truth-$1.h5 $(if $(filter-out 1,$3),$4/clusters.h5) $(BIN)/nmf
	@mkdir -p $$(@D)
	$(BIN)/nmf $$< $(if $(filter-out 1,$3),--clusters $4/clusters.h5) --terms $2 \
	  --iterations $(RESULTS_ITERATIONS) -o $$@ $Q
	touch $$@

$4/knmf.h5: $O/truth-$1.h5 $(if $(filter-out 1,$3),$4/clusters.h5) $4/nmf.h5 $(BIN)/knmf
	$(BIN)/knmf $$< $(if $(filter-out 1,$3),--clusters $4/clusters.h5) --match $4/nmf.h5 \
	  --iterations $(RESULTS_KNMF_ITERATIONS) -o $$@ $Q
	touch $$@

$4/svdga.h5: $O/truth-$1.h5 $4/nmf.h5 $(BIN)/svd-ga
	$(BIN)/svd-ga $$< --match $4/nmf.h5 $(RESULTS_SVDGA) -o $$@ $Q
	touch $$@

$4/tsvd.h5: $O/truth-$1.h5 $4/nmf.h5 $(BIN)/tsvd
	$(BIN)/tsvd $$< --match $4/nmf.h5 -o $$@ $Q
	touch $$@

$4/sklearn-nmf.h5: $O/truth-$1.h5 $4/tsvd.h5 scripts/sklearn_nmf.py
	$(PYTHON) scripts/sklearn_nmf.py $$< --like $4/tsvd.h5 --max-iter $(RESULTS_SKLEARN_ITERATIONS) \
	  --seed $(RESULTS_SEED) -o $$@ --quiet

$4/%.eval.json: $4/%.h5 $O/truth-$1.h5 $(BIN)/sss-eval
	$(BIN)/sss-eval $$< $O/truth-$1.h5 -o $4/$$*-errors.exr --name $$* \
	  --projection $(PROJECTION) --json $$@ $Q
	touch $$@
endef
$(foreach r,$(ALL_RUNS),$(eval $(call RUN_RULES,$(word 1,$(subst :, ,$r)),$(word 2,$(subst :, ,$r)),$(word 3,$(subst :, ,$r)),$O/$(call run_name,$r))))
