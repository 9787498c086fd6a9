#!/usr/bin/env bats
# make install: the tools, recipes, schemas, examples and man pages under a prefix; the README's
# hand-composed chain and an installed recipe run from there alone.

load test_helper

@test "install into a prefix: every tool with its man page; the README's chain and factor.mk run from it" {
  prefix="$BATS_TEST_TMPDIR/prefix"
  run cmake --install "$TL_BIN/.." --prefix "$prefix"
  assert_success
  share="$prefix/share/translucent"
  for dir in "$TL_SOURCE_DIR"/tools/*/; do
    t=$(basename "$dir")
    [[ -x $prefix/bin/$t ]] || { echo "not installed: bin/$t"; false; }
    page="$prefix/share/man/man1/$t.1"
    [[ -s $page ]] || { echo "no man page: $page"; false; }
    # man -l renders it, without a warning from groff, with the sections of docs/tools.
    MANWIDTH=100 MANPAGER=cat man --warnings -l "$page" > page.txt 2> warnings.txt
    [[ ! -s warnings.txt ]] || { echo "$t.1:"; cat warnings.txt; false; }
    grep -q "^NAME" page.txt && grep -q "^SYNOPSIS" page.txt && grep -q "^DESCRIPTION" page.txt ||
      { echo "$t.1 lacks a section:"; head -20 page.txt; false; }
    grep -qF "$t" page.txt
  done
  [[ -s $share/schemas/report.schema.json && -s $share/pipelines/factor.mk ]] || false
  [[ -s $share/examples/materials/checker4.json && -s $share/examples/marble/Makefile ]] || false
  grep -qx "BIN ?= $prefix/bin" "$share/pipelines/install.mk"

  # The README's chain with only the prefix's tools on PATH.
  export PATH="$prefix/bin:/usr/bin:/bin"
  [[ $(command -v nmf) == "$prefix/bin/nmf" ]] || false
  rig-sim truth "$share/examples/materials/checker4.json" -o truth.h5 --quiet
  cluster truth.h5 --clusters 2 -o clusters.h5 --quiet
  nmf truth.h5 --clusters clusters.h5 --terms 8 -o model-nmf.h5 --quiet
  run bash -c "sss-eval model-nmf.h5 truth.h5 -o errors.exr --json - | jq -c .relative_error"
  assert_success
  assert_output --partial '"avg":'

  # An installed recipe runs the installed tools (pipelines/install.mk), and ends with the page.
  unset MAKEFLAGS MFLAGS MAKELEVEL
  run make --no-print-directory -f "$share/pipelines/factor.mk" RESPONSES=truth.h5 TRUTH=truth.h5 OUT=out \
    CLUSTERS=2 TERMS=4 NMF_ITERATIONS=5 KNMF_ITERATIONS=3 KNMF_START_ITERATIONS=3 SVDGA_SEARCH=no report -j2
  assert_success
  assert_output --partial "$prefix/bin/sss-report"
  refute_output --partial "$TL_SOURCE_DIR/build"
  [[ -s out/report.html && -s out/report/nmf-error.png ]] || false
}
