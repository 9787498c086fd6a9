# The quality and performance results of docs/results.md, regenerated from scratch or resumed:
# every step is a file with its tool binary and inputs as prerequisites, so a re-run redoes only
# what changed or was never finished (writes are atomic; an interrupted step leaves nothing).
#
#   make results                              paper preset into out/results/paper, docs/results.md
#   make results RESULTS_PRESET=small         32 x 32, K = 15: a minute; out/results/small
#   make results RESULTS_RUNS="marble:16:1"   a subset; runs are material:terms:clusters
#
# A tool keeps an output whose bytes did not change with its old mtime; each rule touches its
# target so that make, which has no restat, does not run it again next time.
#
# Per run: rig-sim truth -> [cluster] -> nmf -> sss-eval, and tsvd --match (the plain truncated
# SVD at no more storage than the nmf model) -> sss-eval; scripts/results.py writes the doc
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
# Peers et al. 2006's settings (Table 1) for the catalogue's materials; C = 1 is their marble
# close-up (one kernel of every point), checker4 is swept over the clusters.
RUNS_paper := marble:16:1 checker4:20:2 checker4:20:4 checker4:20:8 checker4:20:10 \
  candle:12:2 candle:12:10 checker8:8:10 onyx-lines:20:10 crystal-cracks:12:5
# 32 x 32 points, K = 15: terms scaled down so that the compression stays near 1/35.
RUNS_small := marble:3:1 checker4:3:2
RESULTS_RUNS ?= $(RUNS_$(RESULTS_PRESET))
ifeq ($(RESULTS_PRESET),paper)
RESULTS_DOC ?= docs/results.md
RESULTS_BENCH ?= yes
else
RESULTS_DOC ?= $(RESULTS_OUT)/results.md
RESULTS_BENCH ?= no
endif

BIN ?= $(BUILD)/bin
O := $(RESULTS_OUT)
MATERIALS := examples/materials
GENERATOR := scripts/results.py
Q := --quiet --overwrite --seed $(RESULTS_SEED)

run_name = $(word 1,$(subst :, ,$1))-T$(word 2,$(subst :, ,$1))-C$(word 3,$(subst :, ,$1))
NAMES := $(foreach r,$(RESULTS_RUNS),$(call run_name,$r))
EVALS := $(foreach n,$(NAMES),$O/$n/nmf.eval.json $O/$n/tsvd.eval.json)
BENCH := $(if $(filter yes,$(RESULTS_BENCH)),$O/bench-nmf.txt)

.PHONY: all
all: $(RESULTS_DOC)

$(RESULTS_DOC): $(EVALS) $(BENCH) $(GENERATOR)
	@mkdir -p $(@D)
	python3 $(GENERATOR) --preset $(RESULTS_PRESET) --dir $O --iterations $(RESULTS_ITERATIONS) \
	  --seed $(RESULTS_SEED) $(if $(BENCH),--bench $(BENCH)) \
	  --catalogue "$(foreach r,$(RUNS_$(RESULTS_PRESET)),$(call run_name,$r))" -o $@ $(NAMES)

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

$4/tsvd.h5: $O/truth-$1.h5 $4/nmf.h5 $(BIN)/tsvd
	$(BIN)/tsvd $$< --match $4/nmf.h5 -o $$@ $Q
	touch $$@

$4/%.eval.json: $4/%.h5 $O/truth-$1.h5 $(BIN)/sss-eval
	$(BIN)/sss-eval $$< $O/truth-$1.h5 -o $4/$$*-errors.exr --name $$* --json $$@ $Q
	touch $$@
endef
$(foreach r,$(RESULTS_RUNS),$(eval $(call RUN_RULES,$(word 1,$(subst :, ,$r)),$(word 2,$(subst :, ,$r)),$(word 3,$(subst :, ,$r)),$O/$(call run_name,$r))))
