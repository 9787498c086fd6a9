# Shared set-up of the CLI suites: the built tools on PATH, a fresh folder per test, and every
# manifest a test leaves behind validated against its JSON Schema at teardown.
bats_load_library bats-support
bats_load_library bats-assert
bats_load_library bats-file

: "${TL_SOURCE_DIR:=$(cd "$BATS_TEST_DIRNAME/../.." && pwd)}"
: "${TL_BIN:=$TL_SOURCE_DIR/build/bin}"
# Test-support programs (tests/support/, e.g. tl-test-fixture), built with the tests only.
: "${TL_TEST_BIN:=$TL_SOURCE_DIR/build/test-bin}"
export PATH="$TL_BIN:$TL_TEST_BIN:$PATH"

setup() {
  cd "$BATS_TEST_TMPDIR" || return 1
}

# Validates every translucent manifest (a JSON object with "schema" and "tool") under the
# test's folder; a test that writes an invalid manifest fails here.
teardown() {
  /usr/bin/python3 "$TL_SOURCE_DIR/tests/validate_manifests.py" --manifests \
    "$TL_SOURCE_DIR/schemas" "$BATS_TEST_TMPDIR"
}

# validate FILE...: validates the given manifests now (and fails when one is not a manifest).
validate() {
  /usr/bin/python3 "$TL_SOURCE_DIR/tests/validate_manifests.py" --strict \
    "$TL_SOURCE_DIR/schemas" "$@"
}
