#!/usr/bin/env bash
# koop imitate and koop cost-to-go end to end at small sizes: the checkpoints of both policy kinds evaluate with
# koop eval, the cost-to-go map is a PNG of the asked size, and bad input is one line on stderr with exit 2 and no
# file left behind.
# Usage: imitate_test.sh PATH/TO/koop
set -u
koop=$(realpath "$1")
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

small=(--rollouts 6 --steps 50 --iterations 200 --batch 64 --grid 41 --torques 5 --episodes 3)
for policy in koopman mlp; do
  "$koop" imitate --policy "$policy" "${small[@]}" -o "$tmp/$policy.koop" --json "$tmp/$policy.json" \
    >"$tmp/imitate.out" 2>&1 || fail "imitate --policy $policy: $(cat "$tmp/imitate.out")"
  grep -q "closed loop over 3 episodes: expert" "$tmp/imitate.out" || fail "imitate $policy: no closed-loop line"
  grep -q '"policy_return"' "$tmp/$policy.json" || fail "imitate $policy: no policy_return in the JSON"
  "$koop" eval --checkpoint "$tmp/$policy.koop" --episodes 2 --deterministic >"$tmp/eval.out" 2>&1 ||
    fail "eval of the $policy checkpoint: $(cat "$tmp/eval.out")"
  grep -q "^MpcPendulum $policy (deterministic): return" "$tmp/eval.out" || fail "eval $policy: $(cat "$tmp/eval.out")"
done

"$koop" cost-to-go "$tmp/koopman.koop" --grid 41 --torques 5 --resolution 30 --size 600x260 -o "$tmp/map.png" \
  >"$tmp/map.out" 2>&1 || fail "cost-to-go: $(cat "$tmp/map.out")"
python3 - "$tmp/map.png" <<'PY' || fail "cost-to-go: not a 600x260 PNG"
import struct, sys
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n"
assert struct.unpack(">II", data[16:24]) == (600, 260)
PY
grep -q "rank correlation" "$tmp/map.out" || fail "cost-to-go: no rank correlation line"
grep -q "over the [0-9]* of 900 cells the expert's 60 rollouts visit" "$tmp/map.out" ||
  fail "cost-to-go: no correlation over the cells the expert's data visits: $(cat "$tmp/map.out")"

expect_error 2 "an existing checkpoint" -- imitate "${small[@]}" -o "$tmp/koopman.koop"
expect_error 2 "a non-pendulum env" -- imitate --env Ant "${small[@]}" -o "$tmp/ant.koop"
[ ! -e "$tmp/ant.koop" ] || fail "a failed imitate left a checkpoint"
expect_error 2 "an unknown policy" -- imitate --policy sac -o "$tmp/x.koop"
# Outputs that cannot be written are refused before the work (100 million iterations would take hours).
expect_error 2 "an unwritable --json" -- imitate --iterations 100000000 -o "$tmp/x.koop" --json /nonexistent-dir/x.json
expect_error 2 "an unwritable -o" -- imitate --iterations 100000000 -o /nonexistent-dir/x.koop
expect_error 2 "a directory as --json" -- imitate --iterations 100000000 -o "$tmp/x.koop" --json "$tmp"
[ ! -e "$tmp/x.koop" ] || fail "a refused imitate wrote its checkpoint"
grep -q "value iteration" "$tmp/out" && fail "a refused imitate did its work first"
expect_error 2 "an mlp has no cost-to-go" -- cost-to-go "$tmp/mlp.koop" -o "$tmp/mlp.png"
[ ! -e "$tmp/mlp.png" ] || fail "a failed cost-to-go left a picture"
expect_error 2 "a bad picture extension" -- cost-to-go "$tmp/koopman.koop" -o "$tmp/map.jpg"
expect_error 2 "a missing checkpoint" -- cost-to-go "$tmp/none.koop"
finish imitate
