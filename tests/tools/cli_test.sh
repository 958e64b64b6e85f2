#!/usr/bin/env bash
# The koop command line as a user meets it: exit codes, one-line errors, gradcheck's table and JSON.
# Usage: cli_test.sh PATH/TO/koop
set -u
koop=$1
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

expect_error 2 "unknown subcommand" -- frobnicate
expect_error 2 "unknown flag" -- gradcheck --frobnicate
expect_error 2 "no subcommand" --
expect_error 2 "unknown op" -- gradcheck --op no_such_op
grep -q "no_such_op" "$tmp/err" || fail "unknown op: the message does not name the op"
expect_error 2 "bad seed" -- gradcheck --seed minus-one
expect_error 2 "unknown bench suite" -- bench no_such_suite
grep -q "tape" "$tmp/err" || fail "unknown suite: the message does not list the known suites"
expect_error 2 "bench mpc filter matching no row" -- bench mpc --filter no_such_row
expect_error 2 "bench mpc plot to an unknown format" -- bench mpc --plot "$tmp/fig.gif"
expect_error 2 "a plot of another suite" -- bench tape --plot "$tmp/fig.png"
"$koop" bench mpc --filter 'k4_T5$' --min-time 0.01 --json "$tmp/mpc.json" --plot "$tmp/fig2c.png" >"$tmp/mpc.out" ||
  fail "bench mpc of one row exits non-zero: $(cat "$tmp/mpc.out")"
[ -s "$tmp/fig2c.png" ] || fail "bench mpc --plot wrote no picture"
python3 - "$tmp/mpc.json" <<'PY' || fail "bench mpc JSON is not one Koopman row and two MPC solves"
import json, math, sys
rows = json.load(open(sys.argv[1]))
assert [r["case"] for r in rows] == ["koopman_k4_T5", "mpc_T5_it32", "mpc_T5_it128"], rows
assert all(math.isfinite(rows[0][k]) and rows[0][k] > 0 for k in ("koopman_ms", "mpc32_ms", "mpc128_grad_ms")), rows
assert rows[2]["cost_after"] <= rows[2]["cost_before"], rows
PY
"$koop" bench sac --filter 'Pendulum/mlp/1t' --min-time 0.01 --json "$tmp/sac.json" >"$tmp/sac.out" ||
  fail "bench sac of one row exits non-zero: $(cat "$tmp/sac.out")"
grep -q "of peak" "$tmp/sac.out" || fail "bench sac prints no share of the FMA peak: $(cat "$tmp/sac.out")"
python3 - "$tmp/sac.json" <<'PY' || fail "bench sac JSON is not the two FMA-peak rows and one update row with its floor"
import json, math, sys
rows = json.load(open(sys.argv[1]))
assert [r["case"] for r in rows] == ["sac/floor/fma-peak/1t", "sac/floor/fma-peak/2t", "sac/Pendulum/mlp/1t"], rows
assert all(math.isfinite(r["gflops"]) and r["gflops"] > 0 and r["floor_gflops"] > 0 for r in rows), rows
assert rows[2]["floor_gflops"] == rows[0]["gflops"] and rows[2]["updates_per_s"] > 0, rows
PY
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

# ----- koop train / koop eval: bad input is one line and exit 2, with nothing written -----
run="$tmp/run"
expect_error 2 "unknown env" -- train --env NoSuchEnv --out "$run"
grep -q "BipedalWalker" "$tmp/err" || fail "unknown env: the message does not list the known envs"
expect_error 2 "unknown policy" -- train --env Pendulum --policy transformer --out "$run"
grep -q "koopman-residual" "$tmp/err" || fail "unknown policy: the message does not list the policies"
expect_error 2 "unknown algo" -- train --env Pendulum --algo dqn --out "$run"
grep -q "ppo, sac" "$tmp/err" || fail "unknown algo: the message does not list the algos"
expect_error 2 "non-numeric steps" -- train --env Pendulum --steps lots --out "$run"
expect_error 2 "negative steps" -- train --env Pendulum --steps -5 --out "$run"
expect_error 2 "unknown --set key" -- train --env Pendulum --set ppo.bogus=1 --out "$run"
grep -q "ppo.num_envs" "$tmp/err" || fail "unknown --set key: the message does not list the known keys"
expect_error 2 "unknown env option" -- train --env Pendulum --set env.options.gravity=3 --out "$run"
printf '[ppo]\nnum_envs = 4\nnum_steps = "many"\n' >"$tmp/bad.toml"
expect_error 2 "malformed config value" -- train --env Pendulum --config "$tmp/bad.toml" --out "$run"
grep -q "bad.toml:3:" "$tmp/err" || fail "malformed config: the message does not name file and line: $(cat "$tmp/err")"
printf '[ppo\n' >"$tmp/broken.toml"
expect_error 2 "unparsable config" -- train --env Pendulum --config "$tmp/broken.toml" --out "$run"
grep -q "broken.toml:" "$tmp/err" || fail "unparsable config: the message does not name the file"
expect_error 2 "unreadable config" -- train --env Pendulum --config "$tmp/missing.toml" --out "$run"
# Numbers that do not fit their flag: refused, never clamped; the range is one a person can read; the input is
# never echoed at length.
expect_error 2 "a seed past int64" -- train --env Pendulum --seed 99999999999999999999 --out "$run"
grep -q -- "--seed 99999999999999999999: must be a whole number in \[0, 9223372036854775807\]" "$tmp/err" ||
  fail "a seed past int64: $(cat "$tmp/err")"
expect_error 2 "steps past int64" -- train --env Pendulum --steps 99999999999999999999 --out "$run"
expect_error 2 "envs past int" -- train --env Pendulum --envs 4294967297 --out "$run"
expect_error 2 "a fraction of an episode" -- eval --checkpoint "$tmp/none.koop" --episodes 1.5
expect_error 2 "episodes in exponent form" -- eval --checkpoint "$tmp/none.koop" --episodes 1e3
expect_error 2 "an infinite frame rate" -- render --env Pendulum --fps 1e400 -o "$tmp/never.gif"
expect_error 2 "NaN seconds" -- envcheck --seconds nan
expect_error 2 "zero jobs" -- sweep -o "$tmp/never-sweep" --env Pendulum --policy mlp -j 0
expect_error 2 "an --out that looks like a flag" -- train --env Pendulum --out=--force
expect_error 2 "a --json that looks like a flag" -- gradcheck --op matmul --json=-v
[ -e ./--force ] || [ -e ./-v ] && fail "an output named like a flag was written"
for what in "train --env Pendulum --steps -5 --out $tmp/never" "eval --checkpoint x --episodes -1" \
            "render --env Pendulum --fps -1 -o $tmp/never.gif" "bench mpc --min-time -1"; do
  # shellcheck disable=SC2086
  "$koop" $what >/dev/null 2>"$tmp/err"
  grep -q "must be a" "$tmp/err" || fail "$what: not the range message: $(head -c 300 "$tmp/err")"
  [ "$(wc -c <"$tmp/err")" -lt 200 ] || fail "$what: a message of $(wc -c <"$tmp/err") bytes: $(head -c 300 "$tmp/err")"
done
huge=$(head -c 100000 /dev/zero | tr '\0' 9)
expect_error 2 "a 100 kB --set value" -- train --env Pendulum --set "ppo.gamma=$huge" --out "$run"
[ "$(wc -c <"$tmp/err")" -lt 400 ] || fail "a 100 kB --set value is echoed: $(wc -c <"$tmp/err") bytes"
expect_error 2 "a 100 kB env name" -- train --env "$huge" --out "$run"
[ "$(wc -c <"$tmp/err")" -lt 600 ] || fail "a 100 kB env name is echoed: $(wc -c <"$tmp/err") bytes"
[ -e "$run" ] && fail "a failed train left $run behind"

# A tiny real run, then the cases that need one.
"$koop" train --env Pendulum --policy mlp --steps 2048 --set ppo.num_steps=256 --set ppo.num_minibatches=8 \
  --set train.eval_episodes=1 --out "$run" >"$tmp/train.out" 2>&1 || fail "a tiny training run failed: $(cat "$tmp/train.out")"
for f in config.toml metrics.csv summary.json checkpoints/latest.koop checkpoints/best.koop; do
  [ -s "$run/$f" ] || fail "the run did not write $f"
done
[ "$(wc -l <"$run/metrics.csv")" -eq 3 ] || fail "metrics.csv should hold a header and 2 iterations"
grep -q "results in $run" "$tmp/train.out" || fail "train does not say where the results are"
before=$(cksum <"$run/metrics.csv")
expect_error 2 "existing run without --force" -- train --env Pendulum --policy mlp --steps 2048 --out "$run"
grep -q -- "--resume" "$tmp/err" || fail "existing run: the message does not mention --resume"
[ "$(cksum <"$run/metrics.csv")" = "$before" ] || fail "a refused train changed metrics.csv"
expect_error 2 "resume without a checkpoint" -- train --resume "$tmp/nothing-here"
expect_error 2 "resume with other settings" -- train --resume "$run" --policy koopman

"$koop" eval --checkpoint "$run/checkpoints/latest.koop" --episodes 2 --deterministic --json "$tmp/eval.json" \
  >"$tmp/eval.out" || fail "eval failed: $(cat "$tmp/eval.out")"
grep -q "Pendulum mlp (deterministic): return" "$tmp/eval.out" || fail "eval output: $(cat "$tmp/eval.out")"
python3 - "$tmp/eval.json" <<'PY' || fail "eval JSON lacks the documented fields"
import json, sys
r = json.load(open(sys.argv[1]))[0]
assert r["episodes"] == 2 and r["mean_length"] == 200 and "mean_return" in r and "std_return" in r, r
assert len(r["returns"]) == 2 and r["successes"] is None, r  # Pendulum defines no success
PY
# summary.json names its final evaluation's seed: koop eval with it replays those episodes.
python3 - "$run/summary.json" "$koop" "$run/checkpoints/latest.koop" "$tmp/replay.json" <<'PY' || fail "koop eval --seed does not replay the final evaluation"
import json, subprocess, sys
s = json.load(open(sys.argv[1]))
subprocess.run([sys.argv[2], "eval", "--checkpoint", sys.argv[3], "--episodes", str(s["eval_episodes"]), "--deterministic",
                "--seed", str(s["eval_seed"]), "--json", sys.argv[4]], check=True, stdout=subprocess.DEVNULL)
r = json.load(open(sys.argv[4]))[0]
assert abs(r["mean_return"] - s["eval_mean_return"]) <= 1e-5 * max(1, abs(r["mean_return"])), (r, s)
PY
# An env with a success criterion: eval counts it, --option changes the env, summary.json records it.
piv="$tmp/piv"
"$koop" train --env Pivoting --policy mlp --steps 2048 --set ppo.num_steps=256 --set ppo.num_minibatches=8 \
  --set train.eval_episodes=2 --out "$piv" >"$tmp/piv.out" 2>&1 || fail "a tiny Pivoting run failed: $(cat "$tmp/piv.out")"
grep -q '"eval_successes": [0-9]' "$piv/summary.json" || fail "summary.json lacks eval_successes: $(cat "$piv/summary.json")"
"$koop" eval --checkpoint "$piv/checkpoints/latest.koop" --episodes 3 --option start_deg=-40 --json "$tmp/piv.json" \
  >"$tmp/piv-eval.out" || fail "eval with --option failed: $(cat "$tmp/piv-eval.out")"
grep -q "^success: [0-3] of 3 episodes" "$tmp/piv-eval.out" || fail "eval does not report success: $(cat "$tmp/piv-eval.out")"
python3 - "$tmp/piv.json" <<'PY' || fail "eval JSON of Pivoting lacks successes or returns"
import json, sys
r = json.load(open(sys.argv[1]))[0]
assert len(r["returns"]) == 3 and 0 <= r["successes"] <= 3, r
PY
expect_error 2 "eval --option without =" -- eval --checkpoint "$piv/checkpoints/latest.koop" --option start_deg
expect_error 2 "eval --option with an unknown key" -- eval --checkpoint "$piv/checkpoints/latest.koop" --option tilt=3
grep -q "known: max_episode_steps, start_deg" "$tmp/err" || fail "unknown --option: the message does not list the options"
expect_error 2 "eval --option out of range" -- eval --checkpoint "$piv/checkpoints/latest.koop" --option start_deg=400
expect_error 2 "eval of a missing file" -- eval --checkpoint "$tmp/none.koop"
printf 'not a checkpoint' >"$tmp/junk.koop"
expect_error 2 "eval of a junk file" -- eval --checkpoint "$tmp/junk.koop"
head -c 100 "$run/checkpoints/latest.koop" >"$tmp/truncated.koop"
expect_error 2 "eval of a truncated checkpoint" -- eval --checkpoint "$tmp/truncated.koop"
expect_error 2 "eval without --checkpoint" -- eval --episodes 3

# SAC from the command line: --algo sac, --steps goes to sac.total_steps, a stop and an exact resume, eval and
# render of the checkpoint; the SAC keys are listed.
"$koop" train --list-keys | grep -q "^sac.batch_size" || fail "--list-keys does not list the SAC keys"
sac="$tmp/sac"
sac_flags=(--env Pendulum --policy koopman --algo sac --set sac.actor_hidden=[16] --set sac.critic_hidden=[16]
           --set sac.batch_size=16 --set sac.learning_starts=100 --set sac.steps_per_iteration=100
           --set train.eval_episodes=1)
"$koop" train "${sac_flags[@]}" --steps 300 --out "$sac" >"$tmp/sac.out" 2>&1 || fail "a SAC run failed: $(cat "$tmp/sac.out")"
grep -q "koopman policy (sac), 300 steps" "$tmp/sac.out" || fail "SAC train header: $(head -1 "$tmp/sac.out")"
[ "$(wc -l <"$sac/metrics.csv")" -eq 4 ] || fail "SAC metrics.csv should hold a header and 3 iterations"
grep -q "total_steps = 300" "$sac/config.toml" || fail "--steps did not set sac.total_steps"
head -1 "$sac/metrics.csv" | grep -q "alpha" || fail "SAC metrics.csv has no alpha column"
grep -q "checkpoints hold the replay buffer: up to [0-9]* MiB each" "$tmp/sac.out" ||
  fail "a SAC run does not say how large its checkpoints get: $(cat "$tmp/sac.out")"
# Limits stated, not discovered: a buffer whose checkpoint koop could not read back is refused at the start, and a
# resume that cannot be exact says so.
expect_error 2 "a replay buffer past what a checkpoint holds" -- train --env Pendulum --algo sac \
  --set sac.buffer_size=200000000 --out "$tmp/never-sac"
grep -q "more than the 4 GiB koop reads back" "$tmp/err" || fail "a huge replay buffer: $(cat "$tmp/err")"
[ -e "$tmp/never-sac" ] && fail "a refused SAC run created its --out"
"$koop" train "${sac_flags[@]}" --steps 200 --set sac.save_replay_buffer=false --out "$tmp/sac-nobuf" --quiet \
  >/dev/null 2>&1 || fail "a SAC run without the buffer in its checkpoints failed"
"$koop" train --resume "$tmp/sac-nobuf" --steps 300 --quiet >"$tmp/nobuf.out" 2>&1 || fail "its resume failed"
grep -q "does not continue the run exactly" "$tmp/nobuf.out" || fail "an inexact resume does not say so: $(cat "$tmp/nobuf.out")"
"$koop" train --resume "$sac" --steps 500 >"$tmp/sac2.out" 2>&1 || fail "SAC resume failed: $(cat "$tmp/sac2.out")"
[ "$(wc -l <"$sac/metrics.csv")" -eq 6 ] || fail "a resumed SAC run should add 2 iterations"
"$koop" eval --checkpoint "$sac/checkpoints/latest.koop" --episodes 1 --deterministic >"$tmp/sac-eval.out" \
  || fail "eval of a SAC checkpoint failed: $(cat "$tmp/sac-eval.out")"
"$koop" render --checkpoint "$sac/checkpoints/latest.koop" --max-steps 5 -o "$tmp/sac.gif" >"$tmp/sac-render.out" 2>&1 \
  || fail "render of a SAC checkpoint failed: $(cat "$tmp/sac-render.out")"
"$koop" export --checkpoint "$sac/checkpoints/latest.koop" -o "$tmp/sac.hpp" >"$tmp/sac-export.out" 2>&1 \
  || fail "export of a SAC checkpoint failed: $(cat "$tmp/sac-export.out")"

finish "CLI"
