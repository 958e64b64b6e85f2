#!/usr/bin/env bash
# The koop command line as a user meets it: exit codes, one-line errors, gradcheck's table and JSON.
# Usage: cli_test.sh PATH/TO/koop
set -u
koop=$1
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

expect_error 2 "unknown subcommand" -- frobnicate
expect_error 2 "unknown flag" -- gradcheck --frobnicate
expect_error 2 "no subcommand" --
expect_error 2 "unknown op" -- gradcheck --op no_such_op
grep -q "no_such_op" "$tmp/err" || fail "unknown op: the message does not name the op"
expect_error 2 "bad seed" -- gradcheck --seed minus-one
expect_error 2 "unknown bench suite" -- bench no_such_suite
grep -q "tape" "$tmp/err" || fail "unknown suite: the message does not list the known suites"
expect_error 2 "unwritable json" -- gradcheck --op matmul --json /nonexistent-dir/out.json

"$koop" --help >/dev/null || fail "--help exits non-zero"

"$koop" gradcheck --list >"$tmp/list" || fail "gradcheck --list exits non-zero"
grep -q "solve_spd\[guarded\]" "$tmp/list" || fail "gradcheck --list does not list solve_spd[guarded]"

"$koop" gradcheck --op matmul --op "solve_spd[guarded]" --json "$tmp/g.json" >"$tmp/table" ||
  fail "gradcheck of two ops exits non-zero"
grep -q "2 of 2 checks passed" "$tmp/table" || fail "gradcheck table lacks the summary: $(cat "$tmp/table")"
python3 - "$tmp/g.json" <<'PY' || fail "gradcheck JSON is not the documented list"
import json, sys
rows = json.load(open(sys.argv[1]))
assert [r["op"] for r in rows] == ["matmul", "solve_spd[guarded]"], rows
for r in rows:
    assert r["pass"] is True and r["max_abs_err"] < 1e-5 and "max_rel_err" in r, r
PY

if [ "$failures" -ne 0 ]; then
  echo "$failures CLI check(s) failed"
  exit 1
fi
echo "all CLI checks passed"
