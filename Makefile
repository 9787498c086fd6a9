# translucent: top-level targets. `make test` and `make demo` work on a fresh Debian 12
# machine: each installs the missing Debian packages first (scripts/install-deps.sh).
SHELL := bash
.SHELLFLAGS := -eu -o pipefail -c
.DELETE_ON_ERROR:
.SUFFIXES:
MAKEFLAGS += --warn-undefined-variables --no-builtin-rules

BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=
DEMO_OUT ?= out/demo

.PHONY: all deps build test test-asan bench results demo format clean

all: build

deps:
	scripts/install-deps.sh

# CMake's generated makefiles are not ours: they get neither this file's MAKEFLAGS
# (--warn-undefined-variables would flood the log) nor its jobserver (-j is explicit).
build:
	@scripts/install-deps.sh --check 2>/dev/null || scripts/install-deps.sh
	@[[ -f $(BUILD)/CMakeCache.txt ]] || cmake -S . -B $(BUILD) $(CMAKE_FLAGS)
	MAKEFLAGS= cmake --build $(BUILD) -j$(JOBS)

# Unit tests (GoogleTest) and CLI tests (bats), all through CTest.
test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

# The same suite under AddressSanitizer + UndefinedBehaviorSanitizer, in its own build folder.
test-asan:
	$(MAKE) test BUILD=build-asan CMAKE_FLAGS=-DTL_SANITIZE=ON

bench: build
	MAKEFLAGS= cmake --build $(BUILD) -j$(JOBS) --target benchmarks

# docs/results.md: the rig-sim catalogue through nmf and the equal-storage truncated SVD, plus
# bench_nmf's figures (scripts/results.mk; resumable; RESULTS_PRESET=small for a quick run).
results: bench
	$(MAKE) -f scripts/results.mk BUILD=$(BUILD)

# The main job. Until the acquisition and factorisation pipelines land it writes the
# projector pattern set of the demo acquisition.
demo: build
	@mkdir -p $(DEMO_OUT)
	$(BUILD)/bin/proj-pattern --projector 640x480 --roi 160,112,320,256 --spacing 17 \
	  -o $(DEMO_OUT)/patterns --overwrite --progress
	@echo "demo: pattern set in $(DEMO_OUT)/patterns (the end-to-end chain arrives with the pipeline)"

format:
	clang-format -i $$(git ls-files '*.h' '*.cpp')

clean:
	rm -rf $(BUILD) build-asan
