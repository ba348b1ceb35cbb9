# Sourced by the command-line tests that need the shared captures: require_captures DATA_DIR
# ends the test as skipped (exit 77, these tests' SKIP_RETURN_CODE in tests/CMakeLists.txt)
# when they are not unpacked there, so that ctest reports it as not run rather than passed.
require_captures() {
  [ -d "$1/bandai2/data" ] && return 0
  echo "captures not unpacked under $1 (tools/test.sh unpacks ../shared/data there): skipped"
  exit 77
}
