# Shared by the command-line tests: sourced after `koop` is set to the binary under test.
# Gives $tmp (removed on exit), fail, expect_error and finish.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0

fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# expect_error STATUS DESCRIPTION -- ARGS...: exits with STATUS and prints exactly one line on stderr.
expect_error() {
  local status=$1 what=$2
  shift 3
  "$koop" "$@" >"$tmp/out" 2>"$tmp/err"
  local got=$?
  [ "$got" -eq "$status" ] || fail "$what: exit $got, expected $status"
  local lines
  lines=$(wc -l <"$tmp/err")
  [ "$lines" -eq 1 ] || fail "$what: $lines lines on stderr, expected 1: $(cat "$tmp/err")"
}

# finish WHAT: the summary line, and exit 1 if any check failed.
finish() {
  if [ "$failures" -ne 0 ]; then
    echo "$failures $1 check(s) failed"
    exit 1
  fi
  echo "all $1 checks passed"
}
