#!/usr/bin/env bash
# koop train as schedulers, shells and careless paths meet it: every stop signal saves, concurrent runs into one
# directory are refused, killed runs resume, hostile paths are one line and exit 2, never a hang.
# Usage: run_safety_test.sh PATH/TO/koop
set -u
koop=$1
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

# A run that goes on for minutes unless stopped: small, fast iterations of Pendulum.
long=(train --env Pendulum --policy mlp --envs 1 --steps 10000000 --set ppo.num_steps=256 --set ppo.num_minibatches=1
      --set ppo.update_epochs=1 --set train.eval_episodes=0 --quiet)

# wait_rows DIR N: waits (at most 60 s) until DIR/metrics.csv holds N data rows.
wait_rows() {
  for _ in $(seq 600); do
    [ -f "$1/metrics.csv" ] && [ "$(($(wc -l <"$1/metrics.csv") - 1))" -ge "$2" ] && return 0
    sleep 0.1
  done
  fail "no $2 metric rows in $1 after 60 s"
  return 1
}

# ----- every stop signal stops after the iteration, saves a resumable checkpoint and exits 128 + signal -----
for sig in INT TERM HUP; do
  run="$tmp/sig-$sig"
  "$koop" "${long[@]}" --out "$run" >"$tmp/sig.out" 2>&1 &
  pid=$!
  wait_rows "$run" 2
  kill -s "$sig" "$pid"
  wait "$pid"
  got=$?
  expected=$((128 + $(kill -l "$sig")))
  [ "$got" -eq "$expected" ] || fail "SIG$sig: exit $got, expected $expected: $(cat "$tmp/sig.out")"
  grep -q "continue with: koop train --resume $run" "$tmp/sig.out" || fail "SIG$sig: no resume hint"
  grep -q '"interrupted": true' "$run/summary.json" || fail "SIG$sig: summary.json does not say interrupted"
  "$koop" eval --checkpoint "$run/checkpoints/latest.koop" --episodes 1 >/dev/null 2>&1 ||
    fail "SIG$sig: the saved checkpoint does not evaluate"
done

# ----- a stop during the final evaluation ends it at once: exit 128 + signal, the summary says interrupted -----
run="$tmp/sig-eval"
"$koop" train --env Pendulum --policy mlp --envs 1 --steps 512 --set ppo.num_steps=256 --set ppo.num_minibatches=1 \
  --set ppo.update_epochs=1 --set train.eval_episodes=20000 --quiet --out "$run" >"$tmp/sig-eval.out" 2>&1 &
pid=$!
wait_rows "$run" 2
sleep 0.5
kill -TERM "$pid"
wait "$pid"
got=$?
[ "$got" -eq 143 ] || fail "SIGTERM during the final evaluation: exit $got, expected 143: $(cat "$tmp/sig-eval.out")"
grep -q '"interrupted": true' "$run/summary.json" || fail "a stop during the final evaluation: summary.json: $(cat "$run/summary.json")"
grep -q "continue with: koop train --resume $run" "$tmp/sig-eval.out" || fail "a stop during the evaluation: no resume hint"

# ----- a resume with a new total: finishes there, and config.toml records it -----
run="$tmp/sig-TERM"
done_rows=$(($(wc -l <"$run/metrics.csv") - 1))
"$koop" train --resume "$run" --steps $(((done_rows + 2) * 256)) --quiet >"$tmp/resume.out" 2>&1 ||
  fail "resume with --steps failed: $(cat "$tmp/resume.out")"
[ "$(($(wc -l <"$run/metrics.csv") - 1))" -eq $((done_rows + 2)) ] || fail "resume --steps: wrong number of rows"
grep -q "^total_steps = $(((done_rows + 2) * 256))$" "$run/config.toml" || fail "config.toml lacks the new total"
expect_error 2 "resume of a finished run" -- train --resume "$run"
expect_error 2 "resume to fewer steps than done" -- train --resume "$run" --steps 256

# ----- two runs into one directory: the second is refused in one line, with or without --force -----
run="$tmp/shared"
"$koop" "${long[@]}" --set train.checkpoint_every=100000 --out "$run" >/dev/null 2>&1 &
pid=$!
wait_rows "$run" 1
rows_before=$(wc -l <"$run/metrics.csv")
expect_error 2 "a second run into a live run's directory" -- "${long[@]}" --out "$run"
grep -q "another koop run (pid $pid)" "$tmp/err" || fail "concurrent run: the message does not name the holder: $(cat "$tmp/err")"
expect_error 2 "--force into a live run's directory" -- "${long[@]}" --out "$run" --force
expect_error 2 "--resume of a live run" -- train --resume "$run"
sleep 0.5
[ "$(wc -l <"$run/metrics.csv")" -gt "$rows_before" ] || fail "the live run stopped writing rows after a refused --force"
kill -9 "$pid"
wait "$pid" 2>/dev/null

# ----- a run killed hard (before any periodic checkpoint) resumes; temporary files of killed writes go -----
touch "$run/metrics.csv.tmp.4242" "$run/checkpoints/latest.koop.tmp.4243"
expect_error 2 "restart of a killed run without --force" -- "${long[@]}" --out "$run"
grep -q -- "--resume" "$tmp/err" || fail "killed run: the message does not offer --resume"
"$koop" train --resume "$run" --steps 2560 --quiet >"$tmp/resume.out" 2>&1 ||
  fail "resume of a killed run failed: $(cat "$tmp/resume.out")"
ls "$run" "$run/checkpoints" | grep -q "\.tmp\." && fail "temporary files of killed writes are left behind"

# ----- unsafe and foreign targets -----
expect_error 2 "the filesystem root as --out" -- train --env Pendulum --out /
mkdir -p "$tmp/foreign" && echo notes >"$tmp/foreign/notes.txt"
expect_error 2 "a directory of other files" -- train --env Pendulum --out "$tmp/foreign" --force
[ "$(ls "$tmp/foreign")" = "notes.txt" ] || fail "a refused train wrote into a foreign directory"
expect_error 2 "a file as --out" -- train --env Pendulum --out "$tmp/foreign/notes.txt"

# ----- a file with one of koop's names that koop did not write is never replaced without --force -----
mkdir -p "$tmp/users" && printf 'step,reward\n1,2\n' >"$tmp/users/metrics.csv"
expect_error 2 "a user's own metrics.csv in --out" -- train --env Pendulum --out "$tmp/users" --steps 256
grep -q "metrics.csv was not written by koop" "$tmp/err" || fail "a user's metrics.csv: $(cat "$tmp/err")"
[ "$(cat "$tmp/users/metrics.csv")" = "$(printf 'step,reward\n1,2')" ] || fail "a user's metrics.csv was replaced"

# ----- outputs onto links, devices, FIFOs and descriptors: written through or refused, never replaced -----
out_paths="$tmp/outpaths" && mkdir -p "$out_paths/real"
ln -s real/g.json "$out_paths/link.json"
"$koop" gradcheck --op matmul --json "$out_paths/link.json" >/dev/null || fail "gradcheck --json onto a link failed"
[ -L "$out_paths/link.json" ] || fail "--json replaced a symbolic link with a file"
grep -q '"op": "matmul"' "$out_paths/real/g.json" || fail "--json did not write through the link"
"$koop" gradcheck --op matmul --json /dev/stdout >"$out_paths/stdout" 2>&1 || fail "gradcheck --json /dev/stdout failed"
grep -q '"op": "matmul"' "$out_paths/stdout" || fail "--json /dev/stdout wrote nothing to stdout"
# A private null device (root only), so that a regression replaces the test's node, not /dev/null.
if mknod "$out_paths/null" c 1 3 2>/dev/null && (: >"$out_paths/null") 2>/dev/null; then
  "$koop" gradcheck --op matmul --json "$out_paths/null" >/dev/null || fail "gradcheck --json onto a null device failed"
  [ -c "$out_paths/null" ] || fail "--json onto a character device replaced it with a file"
fi
mkfifo "$out_paths/fifo"
cat "$out_paths/fifo" >"$out_paths/from-fifo" &
"$koop" gradcheck --op matmul --json "$out_paths/fifo" >/dev/null || fail "gradcheck --json into a FIFO failed"
wait
[ -p "$out_paths/fifo" ] || fail "--json replaced a FIFO with a file"
grep -q '"op": "matmul"' "$out_paths/from-fifo" || fail "--json did not write through the FIFO"
/usr/bin/python3 -c 'import socket, sys; socket.socket(socket.AF_UNIX).bind(sys.argv[1])' "$out_paths/sock"
expect_error 2 "--json onto a socket" -- gradcheck --op matmul --json "$out_paths/sock"
[ -S "$out_paths/sock" ] || fail "--json replaced a socket"
[ "$(find "$out_paths" -name '*.tmp.*')" = "" ] || fail "temporary files left: $(find "$out_paths" -name '*.tmp.*')"

# ----- non-regular files where koop expects a checkpoint, a config or a run's file: one line, never a hang -----
mkfifo "$tmp/fifo"
for path in "$tmp" /dev/zero /dev/null "$tmp/fifo"; do
  expect_error 2 "eval --checkpoint $path" -- eval --checkpoint "$path"
  expect_error 2 "train --config $path" -- train --env Pendulum --config "$path" --out "$tmp/never"
done
[ -e "$tmp/never" ] && fail "a refused train created its --out"
mkdir -p "$tmp/odd/checkpoints/latest.koop"
cp "$tmp/sig-INT/config.toml" "$tmp/odd/config.toml"
expect_error 2 "resume where latest.koop is a directory" -- train --resume "$tmp/odd"
rm -r "$tmp/odd/checkpoints/latest.koop" && mkfifo "$tmp/odd/checkpoints/latest.koop"
expect_error 2 "resume where latest.koop is a FIFO" -- train --resume "$tmp/odd"

mkdir -p "$tmp/fifo-run" && cp "$tmp/sig-INT/config.toml" "$tmp/fifo-run/" && mkfifo "$tmp/fifo-run/metrics.csv"
expect_error 2 "plot of a run whose metrics.csv is a FIFO" -- plot "$tmp/fifo-run" -o "$tmp/never.png"
expect_error 2 "render of a FIFO checkpoint" -- render --checkpoint "$tmp/fifo" -o "$tmp/never.gif"

# ----- --steps that are not whole iterations say what is trained -----
"$koop" train --env Pendulum --policy mlp --envs 1 --steps 3000 --set ppo.num_steps=2048 --set ppo.num_minibatches=8 \
  --set train.eval_episodes=0 --out "$tmp/rounded" >"$tmp/rounded.out" 2>&1 || fail "a rounded run failed"
grep -q "training 2048 steps in 1 iteration" "$tmp/rounded.out" || fail "no note on rounding: $(cat "$tmp/rounded.out")"

# ----- an out-of-range setting: one line naming the key and its range, nothing written -----
expect_error 2 "a wrapping integer setting" -- train --env Pendulum --set train.checkpoint_every=4294967296 --out "$tmp/never"
grep -q "train.checkpoint_every' must be an integer in \[1, 2147483647\]" "$tmp/err" || fail "range message: $(cat "$tmp/err")"
expect_error 2 "NaN as a setting" -- train --env Pendulum --set ppo.gamma=nan --out "$tmp/never"
expect_error 2 "a huge --steps" -- train --env Pendulum --steps 9223372036854775807 --out "$tmp/never"
[ -e "$tmp/never" ] && fail "a refused train created its --out"
"$koop" train --list-keys >"$tmp/keys" || fail "--list-keys failed"
grep -q "^ppo.gamma  *a number in \[0, 1\]$" "$tmp/keys" || fail "--list-keys does not give the ranges: $(head -3 "$tmp/keys")"
awk 'NF < 2 { bad = 1 } END { exit bad }' "$tmp/keys" || fail "--list-keys has a key without its range"

# ----- a policy that diverges: exit 3 and its cause in one line; the checkpoint it names is the last finite state --
diverging=(train --env Pendulum --policy koopman --envs 1 --steps 4096 --set ppo.num_steps=2048 --set ppo.learning_rate=1
           --set ppo.ent_coef=100 --set train.eval_episodes=0 --quiet)
expect_error 3 "a diverging run" -- "${diverging[@]}" --out "$tmp/diverged"
grep -q "diverged at iteration 1: the policy's action std is not a positive finite number" "$tmp/err" ||
  fail "divergence message: $(cat "$tmp/err")"
grep -q '"diverged": true' "$tmp/diverged/summary.json" || fail "summary.json does not say diverged"
grep -q '"iterations": 0,' "$tmp/diverged/summary.json" || fail "summary.json counts the diverged iteration as trained"
"$koop" eval --checkpoint "$tmp/diverged/checkpoints/latest.koop" --episodes 1 --deterministic >"$tmp/div-eval" 2>&1 ||
  fail "the diverged run's latest.koop does not evaluate: $(cat "$tmp/div-eval")"
"$koop" "${diverging[@]}" --set train.on_divergence=stop --out "$tmp/div-stop" >"$tmp/div-stop.out" 2>&1 ||
  fail "train.on_divergence = stop: exit non-zero: $(cat "$tmp/div-stop.out")"
grep -q "diverged at iteration 1" "$tmp/div-stop.out" || fail "on_divergence = stop: no word of the divergence"

# ----- every env under random, saturating and extreme actions: no exception, no non-finite output -----
# --seconds bounds the cloth, whose steps cost milliseconds; the other envs finish their 2000 steps well within it.
"$koop" envcheck --steps 2000 --seconds 3 >"$tmp/envcheck.out" 2>&1 || fail "envcheck failed: $(cat "$tmp/envcheck.out")"
grep -q "BipedalWalker .* ok" "$tmp/envcheck.out" || fail "envcheck does not cover BipedalWalker: $(cat "$tmp/envcheck.out")"
grep -q "Button .* ok" "$tmp/envcheck.out" || fail "envcheck does not cover Button: $(cat "$tmp/envcheck.out")"
expect_error 2 "envcheck of an unknown env" -- envcheck --env NoSuchEnv

finish "run safety"
