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

.PHONY: all deps build install test test-asan test-sanitized fuzz bench results performance demo format clean

all: build

deps:
	scripts/install-deps.sh

# CMake's generated makefiles are not ours: they get neither this file's MAKEFLAGS
# (--warn-undefined-variables would flood the log) nor its jobserver (-j is explicit).
build:
	@scripts/install-deps.sh --check 2>/dev/null || scripts/install-deps.sh
	@[[ -f $(BUILD)/CMakeCache.txt ]] || cmake -S . -B $(BUILD) $(CMAKE_FLAGS)
	MAKEFLAGS= cmake --build $(BUILD) -j$(JOBS)

# The tools, recipes, schemas, examples and man pages under PREFIX (bin/, share/translucent/,
# share/man/man1/; DESTDIR for staging). The installed recipes run the installed tools.
PREFIX ?= /usr/local
install: build
	cmake --install $(BUILD) --prefix $(abspath $(PREFIX))

# Unit tests (GoogleTest) and CLI tests (bats), all through CTest.
CTEST_ARGS ?=
test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS) $(CTEST_ARGS)

# The same suite under AddressSanitizer + UndefinedBehaviorSanitizer, in its own build folder
# (-O1). Its bad-input.* tests repeat cases the cli.* suites run already, so they are left out.
ASAN_BUILD ?= build-asan
test-asan:
	$(MAKE) test BUILD=$(ASAN_BUILD) CMAKE_FLAGS=-DTL_SANITIZE=ON CTEST_ARGS='-LE bad-input'

# What CI runs under the sanitizers besides `make test`: the unit tests, the fuzz corpus and
# the bats cases tagged bad-input (docs/reliability.md says what it costs). Three unit tests
# are whole virtual-rig extractions (340 s together under the sanitizers, the code the other
# extraction tests cover on small grids); they are left to `make test-asan`.
SANITIZED_SKIP ?= ExtractResponses\.(MeetsTheTargetWhereTheMosaicSuffices|Checker4ThroughTheVirtualRig|MarbleThroughTheVirtualRig)
test-sanitized:
	$(MAKE) test BUILD=$(ASAN_BUILD) CMAKE_FLAGS=-DTL_SANITIZE=ON \
	  CTEST_ARGS='-L "unit|fuzz|bad-input" -E "$(SANITIZED_SKIP)"'

# Fuzzing (docs/reliability.md): every harness of tests/fuzz under libFuzzer, FUZZ_SECONDS
# each, JOBS at a time, in a clang build with AddressSanitizer and UBSan ($(FUZZ_BUILD)),
# from the seeds in tests/fuzz/corpus. Findings land in $(FUZZ_BUILD)/fuzz-findings; once
# fixed, a finding's input goes into tests/fuzz/corpus/<harness>, which CTest replays.
FUZZ_SECONDS ?= 60
FUZZ_BUILD ?= build-fuzz
fuzz:
	@scripts/install-deps.sh --check --fuzz 2>/dev/null || scripts/install-deps.sh --fuzz
	@[[ -f $(FUZZ_BUILD)/CMakeCache.txt ]] || \
	  CC=clang-14 CXX=clang++-14 cmake -S . -B $(FUZZ_BUILD) -DTL_FUZZ=ON
	MAKEFLAGS= cmake --build $(FUZZ_BUILD) -j$(JOBS) --target fuzzers
	scripts/fuzz.sh $(FUZZ_BUILD) $(FUZZ_SECONDS) $(JOBS)

bench: build
	MAKEFLAGS= cmake --build $(BUILD) -j$(JOBS) --target benchmarks

# docs/results.md, .json and -curve.png: the rig-sim catalogue through every method at equal
# storage, plus bench_nmf's figures (scripts/results.mk; resumable; RESULTS_PRESET=small for a
# quick run).
results: bench
	$(MAKE) -f scripts/results.mk BUILD=$(BUILD)

# docs/performance.md: examples/marble-paper (the marble at the papers' 128 x 128 points, K = 39)
# from nothing, then its re-runs, every stage's time, memory and bytes (scripts/performance.py;
# hours on two cores; it empties PERFORMANCE_OUT first).
PERFORMANCE_OUT ?= out/marble-paper
performance: build
	/usr/bin/python3 scripts/performance.py --out $(PERFORMANCE_OUT) --bin $(abspath $(BUILD))/bin \
	  --jobs $(JOBS) -o docs/performance.md

# The main job: the marble example end to end on the virtual rig (examples/marble/Makefile:
# ground truth, calibration and acquisition captures, HDR, demosaic, homography, responses,
# cluster, nmf, svd-ga, textures, relighting, evaluation), ending with report.md,
# report.json and report.html (its pictures in report/) in $(DEMO_OUT). A re-run redoes only
# what changed. One run per DEMO_OUT at a
# time: the run holds $(DEMO_OUT)/.lock (flock), and a second one on the same folder refuses
# at once, before building anything. make cannot name files with spaces: such a DEMO_OUT is
# refused too.
demo_space := make demo: error: DEMO_OUT '$(DEMO_OUT)' holds a space, which make cannot name files with; choose a folder without one
demo_busy := make demo: error: another make demo is writing $(DEMO_OUT); wait for it to finish or pass another DEMO_OUT
demo:
	@[[ "$(DEMO_OUT)" != *" "* ]] || { echo "$(demo_space)" >&2; exit 2; }
	@mkdir -p $(DEMO_OUT)
	@flock --nonblock --conflict-exit-code 75 $(DEMO_OUT)/.lock $(MAKE) --no-print-directory \
	  demo-locked || { rc=$$?; [[ $$rc != 75 ]] || echo "$(demo_busy)" >&2; exit $$rc; }

.PHONY: demo-locked
demo-locked: build
	$(MAKE) --no-print-directory -f examples/marble/Makefile OUT=$(abspath $(DEMO_OUT)) \
	  BIN=$(abspath $(BUILD))/bin PROGRESS=--progress -j$(JOBS)
	@cat $(DEMO_OUT)/report.md
	@echo "demo: everything is in $(DEMO_OUT); the report is $(DEMO_OUT)/report.json, the page to look at $(DEMO_OUT)/report.html"

format:
	clang-format -i $$(git ls-files '*.h' '*.cpp')

clean:
	rm -rf $(BUILD) build-asan $(FUZZ_BUILD)
