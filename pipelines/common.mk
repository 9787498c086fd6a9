# common.mk: what every recipe of pipelines/ shares: the shell, strict make, where the tools
# are, and per-step parameter files. Included once however many recipes include it.
ifndef TL_COMMON_MK
TL_COMMON_MK := 1

SHELL := bash
.SHELLFLAGS := -eu -o pipefail -c
.DELETE_ON_ERROR:
.SUFFIXES:
MAKEFLAGS += --warn-undefined-variables --no-builtin-rules

TL_ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))..)
# Installed (make install), the recipes find the tools beside them; in a checkout, in build/.
-include $(TL_ROOT)/pipelines/install.mk
BIN ?= $(TL_ROOT)/build/bin
OUT ?= out/acquisition
ifneq ($(words $(OUT)),1)
$(error OUT '$(OUT)' is empty or holds a space, which make cannot name files with; choose a folder without one)
endif
SEED ?= 1
# --progress makes the long steps (captures, nmf, svd-ga) draw progress on stderr.
PROGRESS ?=
PARAMS := $(OUT)/params
comma := ,
# The launcher of the steps that share their work over MPI (docs/scaling.md): the factor
# steps, cluster, nmf, knmf, svd-ga and tsvd; the other steps run as one process. E.g. LAUNCH='mpirun -np 4', or in a SLURM allocation
# LAUNCH='srun -n 8'. Empty (the default): one process. The model is the same bytes either way,
# so changing LAUNCH re-runs nothing. Captures stay on the rig's machine.
LAUNCH ?=

# Every rule ends with `touch $@`. A tool that produces bytes identical to its existing output
# keeps the file and its mtime (restat); make has no other record that the step ran, so the
# touch marks it done: without it a step whose inputs changed but whose result did not would
# stay older than its inputs and run again on every make (and `make -q` would never hold).

# Parameter files: $(call keep-params,STEP) writes $(PARAMS)/STEP.json from STEP_params when
# (and only when) its text changed, while the makefile is read, so `make -q` stays exact and
# a rule that lists the file re-runs exactly when one of its values changed.
differ = $(subst x$1,,x$2)$(subst x$2,,x$1)
keep-params = $(if $(call differ,$(file <$(PARAMS)/$1.json),$($1_params)),$(shell mkdir -p $(PARAMS))$(file >$(PARAMS)/$1.json,$($1_params)))

endif
