#!/usr/bin/env bash
# koop sweep end to end: a grid of tiny Pendulum runs, each in its own directory; the same command skips what
# finished and resumes what was interrupted; the table over seeds; one-line errors; two MPI ranks share a grid.
# Usage: sweep_test.sh PATH/TO/koop
set -u
koop=$1
# shellcheck source=lib.sh
source "$(dirname "$0")/lib.sh"

sw="$tmp/sweep"
grid=(--env Pendulum --policy mlp,koopman --seeds 1-2 --steps 8192 --set ppo.max_grad_norm=0.5,5 -j 2)

expect_error 2 "no output directory" -- sweep --env Pendulum --policy mlp
expect_error 2 "bad seeds" -- sweep -o "$sw" --env Pendulum --policy mlp --seeds 3-1
expect_error 2 "bad --set" -- sweep -o "$sw" --env Pendulum --policy mlp --set novalue
expect_error 2 "missing grid file" -- sweep -o "$sw" --grid "$tmp/nope.toml"
printf '[sweep]\nenv = ["Pendulum"]\ncolour = "red"\n' >"$tmp/bad.toml"
expect_error 2 "unknown grid key" -- sweep -o "$sw" --grid "$tmp/bad.toml"
grep -q "colour" "$tmp/err" || fail "unknown grid key: the message does not name it"

# ----- hostile grids: one line and exit 2, before anything is written or started -----
never="$tmp/never-sweep"
one=(--env Pendulum --policy mlp)
expect_error 2 "an env that is a path" -- sweep -o "$never" --env ../../x --policy mlp
expect_error 2 "an unknown policy" -- sweep -o "$never" --env Pendulum --policy mlp,nope
expect_error 2 "an unknown --set key" -- sweep -o "$never" "${one[@]}" --set ppo.colour=1,2
expect_error 2 "a --set value out of range" -- sweep -o "$never" "${one[@]}" --set ppo.gamma=0.9,2
grep -q "ppo.gamma" "$tmp/err" || fail "a value out of range: the message does not name the key: $(cat "$tmp/err")"
expect_error 2 "a repeated seed" -- sweep -o "$never" "${one[@]}" --seeds 1,2,1
expect_error 2 "a repeated policy" -- sweep -o "$never" --env Pendulum --policy mlp,mlp
expect_error 2 "a repeated value" -- sweep -o "$never" "${one[@]}" --set ppo.gamma=0.9,0.9
expect_error 2 "a repeated key" -- sweep -o "$never" "${one[@]}" --set ppo.gamma=0.9 --set ppo.gamma=0.99
expect_error 2 "a control character in a value" -- sweep -o "$never" "${one[@]}" --set $'ppo.gamma=0.9\n'
printf '[ppo]\ngamma = "x"\n' >"$tmp/badcfg.toml"
expect_error 2 "a malformed --config" -- sweep -o "$never" "${one[@]}" --config "$tmp/badcfg.toml"
expect_error 2 "a FIFO as --config" -- sweep -o "$never" "${one[@]}" --config /dev/zero
mkfifo "$tmp/grid.fifo"
expect_error 2 "a FIFO as --grid" -- sweep -o "$never" --grid "$tmp/grid.fifo"
[ -e "$never" ] && fail "a refused sweep created its -o"
mkdir -p "$tmp/notes" && echo notes >"$tmp/notes/notes.txt"
expect_error 2 "-o a directory of other files" -- sweep -o "$tmp/notes" "${one[@]}"
[ "$(ls "$tmp/notes")" = "notes.txt" ] || fail "a refused sweep wrote into a directory of other files"
mkdir -p "$tmp/users-grid" && echo '[sweep]' >"$tmp/users-grid/sweep.toml"
expect_error 2 "a sweep.toml koop did not write" -- sweep -o "$tmp/users-grid" "${one[@]}"

"$koop" sweep -o "$sw" "${grid[@]}" --dry-run >"$tmp/dry" || fail "dry run exits non-zero"
[ "$(wc -l <"$tmp/dry")" -eq 8 ] || fail "dry run: expected 8 commands: $(cat "$tmp/dry")"
grep -q -- "--set ppo.max_grad_norm=5" "$tmp/dry" || fail "dry run: the axis value is not passed to koop train"

"$koop" sweep -o "$sw" "${grid[@]}" >"$tmp/first" 2>&1 || fail "sweep exits non-zero: $(cat "$tmp/first")"
for p in mlp koopman; do
  for g in 0.5 5; do
    for s in 1 2; do
      d="$sw/runs/Pendulum-$p-ppo.max_grad_norm=$g-s$s"
      [ -f "$d/summary.json" ] || fail "no summary in $d"
      grep -q "max_grad_norm = $g" "$d/config.toml" || fail "$d was not trained with max_grad_norm $g"
      grep -q "seed = $s" "$d/config.toml" || fail "$d was not trained with seed $s"
    done
  done
done
grep -q "| Pendulum-koopman-ppo.max_grad_norm=5 | 2 of 2 |" "$sw/summary.md" ||
  fail "summary table lacks a row: $(cat "$sw/summary.md")"
[ "$(wc -l <"$sw/summary.csv")" -eq 9 ] || fail "summary.csv: expected a header and 8 rows"

# A finished run is skipped; an interrupted one (its summary says so) resumes from its checkpoint.
victim="$sw/runs/Pendulum-mlp-ppo.max_grad_norm=5-s2"
before=$(md5sum <"$sw/runs/Pendulum-koopman-ppo.max_grad_norm=0.5-s1/metrics.csv")
sed -i 's/"interrupted": false/"interrupted": true/' "$victim/summary.json"
"$koop" sweep -o "$sw" >"$tmp/again" 2>&1 || fail "resumed sweep exits non-zero: $(cat "$tmp/again")"
grep -q "7 already done, 1 to run" "$tmp/again" || fail "resume: $(head -1 "$tmp/again")"
grep -q -- "--resume" "$sw/logs/Pendulum-mlp-ppo.max_grad_norm=5-s2.log" 2>/dev/null ||
  grep -q "Pendulum-mlp-ppo.max_grad_norm=5-s2" "$tmp/again" || fail "resume: the interrupted run did not run again"
grep -q '"interrupted": false' "$victim/summary.json" || fail "resume: the run did not finish"
[ "$before" = "$(md5sum <"$sw/runs/Pendulum-koopman-ppo.max_grad_norm=0.5-s1/metrics.csv")" ] ||
  fail "resume: a finished run was trained again"
"$koop" sweep -o "$sw" --report >"$tmp/report" || fail "--report exits non-zero"
grep -q "2 of 2" "$tmp/report" || fail "--report prints no table"

# A continued sweep that would give its runs other steps is refused, from the command line or from sweep.toml.
expect_error 2 "a continued sweep with other --steps" -- sweep -o "$sw" "${grid[@]/8192/4096}"
grep -q "was started with --steps 8192 and this command gives --steps 4096" "$tmp/err" ||
  fail "a changed --steps: $(cat "$tmp/err")"
expect_error 2 "a continued sweep with --steps added" -- sweep -o "$sw" --steps 4096

# ----- sweep processes: one sweep per directory, its children never outlive it, signals reported -----
live="$tmp/live"
long_sweep=(sweep -o "$live" --env Pendulum --policy mlp --seeds 1-2 --steps 10000000 --set ppo.num_steps=256
            --set ppo.num_minibatches=1 --set ppo.update_epochs=1 --set train.eval_episodes=0 -j 2)
# live_rows SEED N: waits (at most 60 s) until that run's metrics.csv holds N data rows.
live_rows() {
  for _ in $(seq 600); do
    f=$(ls "$live"/runs/*-s"$1"/metrics.csv 2>/dev/null)
    [ -n "$f" ] && [ "$(($(wc -l <"$f") - 1))" -ge "$2" ] && return 0
    sleep 0.1
  done
  fail "no $2 metric rows for seed $1 after 60 s"
}
# wait_two_runs PID: waits (at most 60 s) until sweep PID has started both its runs, and a second more.
wait_two_runs() {
  for _ in $(seq 600); do
    [ "$(pgrep -P "$1" | wc -l)" -eq 2 ] && break
    sleep 0.1
  done
  sleep 1
}
"$koop" "${long_sweep[@]}" >"$tmp/live.out" 2>&1 &
sweep_pid=$!
live_rows 1 1 && live_rows 2 1
expect_error 2 "a second sweep into a live sweep's directory" -- "${long_sweep[@]}"
grep -q "another koop sweep (pid $sweep_pid)" "$tmp/err" || fail "a second sweep: $(cat "$tmp/err")"
victim=$(pgrep -P "$sweep_pid" | head -1)
kill -9 "$victim"
for _ in $(seq 300); do grep -q "FAILED: killed by signal 9" "$tmp/live.out" && break; sleep 0.1; done
kill -TERM "$sweep_pid"
wait "$sweep_pid"
got=$?
[ "$got" -eq 143 ] || fail "a sweep stopped by SIGTERM exits $got, expected 143"
grep -q "FAILED: killed by signal 9" "$tmp/live.out" || fail "a killed run is not reported with its signal: $(cat "$tmp/live.out")"
# Killed hard itself, the sweep leaves no koop train running: each gets SIGTERM, saves and stops.
"$koop" "${long_sweep[@]}" >"$tmp/live2.out" 2>&1 &
sweep_pid=$!
wait_two_runs "$sweep_pid"
children=$(pgrep -P "$sweep_pid" | tr '\n' ' ')
[ "$(echo $children | wc -w)" -eq 2 ] || fail "the continued sweep did not start its two runs: $(cat "$tmp/live2.out")"
kill -9 "$sweep_pid"
wait "$sweep_pid" 2>/dev/null
for _ in $(seq 300); do
  alive=0
  for c in $children; do kill -0 "$c" 2>/dev/null && alive=1; done
  [ "$alive" -eq 0 ] && break
  sleep 0.1
done
[ "$alive" -eq 0 ] || { fail "koop train runs outlived a killed sweep"; kill -9 $children 2>/dev/null; }
# Ctrl-C at a terminal signals the whole foreground process group: the runs still get one SIGINT, from the sweep,
# and stop after saving (two would abort them unsaved).
rm -f "$live"/runs/*/summary.json  # so that only a run that saved on this stop has one
setsid "$koop" "${long_sweep[@]}" >"$tmp/live3.out" 2>&1 &
sweep_pid=$!
wait_two_runs "$sweep_pid"
kill -INT -- -"$sweep_pid"
wait "$sweep_pid"
got=$?
[ "$got" -eq 130 ] || fail "a sweep stopped by Ctrl-C exits $got, expected 130"
for d in "$live"/runs/*; do
  grep -q '"interrupted": true' "$d/summary.json" 2>/dev/null ||
    fail "a run of a sweep stopped by Ctrl-C did not save and stop: $d: $(tail -2 "$live/logs/$(basename "$d").log")"
done

# The table counts the runs that diverged (train.on_divergence = stop) beside those that did not.
"$koop" sweep -o "$tmp/div" --env Pendulum --policy koopman --seeds 1-2 --steps 4096 --set ppo.num_steps=2048 \
  --set ppo.learning_rate=1 --set ppo.ent_coef=0,100 --set train.on_divergence=stop --set train.eval_episodes=0 -j 2 \
  >"$tmp/div.out" 2>&1 || fail "a sweep with diverging runs exits non-zero: $(cat "$tmp/div.out")"
grep -q "ent_coef=100-.* | 2 of 2 | - | - | - | .* s | 2 | 0 | " "$tmp/div/summary.md" ||
  fail "the table does not count the diverged runs: $(cat "$tmp/div/summary.md")"
grep -q "ent_coef=0-.* | 2 of 2 | - | - | - | .* s | 0 | 0 | " "$tmp/div/summary.md" ||
  fail "the table counts a divergence that did not happen: $(cat "$tmp/div/summary.md")"
# Axes given out of key order: `koop sweep -o DIR` alone reads them back from sweep.toml (sorted) and finds the
# same runs done.
"$koop" sweep -o "$tmp/div" --report >"$tmp/div.report" 2>&1 || fail "--report of a two-axis sweep fails"
grep -q "ent_coef=100-.* | 2 of 2 |" "$tmp/div.report" ||
  fail "a sweep read back from sweep.toml does not find its runs: $(cat "$tmp/div.report")"

# A grid file gives the same runs.
printf '[sweep]\nenv = "Pendulum"\npolicy = ["mlp"]\nseeds = "1-2"\nsteps = 8192\n\n[set]\n"ppo.max_grad_norm" = [0.5, 5.0]\n' \
  >"$tmp/grid.toml"
"$koop" sweep -o "$tmp/fromfile" --grid "$tmp/grid.toml" --dry-run >"$tmp/dry2" || fail "grid file dry run fails"
[ "$(wc -l <"$tmp/dry2")" -eq 4 ] || fail "grid file: expected 4 commands: $(cat "$tmp/dry2")"

# A --config file is copied into the sweep: a run started after the file is gone still gets its settings, from
# any directory, and a changed file is refused rather than mixed into the same sweep.
mkdir -p "$tmp/cfgdir"
printf '[ppo]\nnum_steps = 1024\n' >"$tmp/cfgdir/mine.toml"
cfg_grid=(-o "$tmp/cfgsweep" --env Pendulum --policy mlp --seeds 1-2 --steps 2048 --config "$tmp/cfgdir/mine.toml"
  --set train.eval_episodes=0 -j 2)
"$koop" sweep "${cfg_grid[@]}" >"$tmp/cfg.out" 2>&1 || fail "a sweep with --config fails: $(cat "$tmp/cfg.out")"
grep -q '^config = "config.toml"' "$tmp/cfgsweep/sweep.toml" || fail "sweep.toml does not name the config's copy"
cmp -s "$tmp/cfgdir/mine.toml" "$tmp/cfgsweep/config.toml" || fail "the sweep's config.toml is not the user's file"
rm -rf "$tmp/cfgsweep/runs/Pendulum-mlp-train.eval_episodes=0-s2" "$tmp/cfgdir"
(cd / && "$koop" sweep -o "$tmp/cfgsweep" >"$tmp/cfg.again" 2>&1) || fail "continuing a sweep whose config file is gone fails: $(cat "$tmp/cfg.again")"
grep -q "num_steps = 1024" "$tmp/cfgsweep/runs/Pendulum-mlp-train.eval_episodes=0-s2/config.toml" ||
  fail "a run started later did not get the sweep's config"
mkdir -p "$tmp/cfgdir"
printf '[ppo]\nnum_steps = 512\n' >"$tmp/cfgdir/mine.toml"
expect_error 2 "a changed config" -- sweep "${cfg_grid[@]}"
grep -q "differs from the config" "$tmp/err" || fail "a changed config: $(cat "$tmp/err")"
# The same command from a directory where the relative --config is not a file: refused, the copy kept.
(cd / && "$koop" sweep -o "$tmp/cfgsweep" --env Pendulum --policy mlp --seeds 1-2 --steps 2048 --config mine.toml \
  --set train.eval_episodes=0 >/dev/null 2>"$tmp/err")
[ $? -eq 2 ] && grep -q "is not a file here" "$tmp/err" || fail "a --config that is no file here: $(cat "$tmp/err")"
grep -q '^config = "config.toml"' "$tmp/cfgsweep/sweep.toml" || fail "a refused --config rewrote sweep.toml"
# A sweep whose copy is gone says so instead of reading some other config.toml.
rm "$tmp/cfgsweep/config.toml"
printf '[ppo]\nnum_steps = 256\n' >"$tmp/config.toml"
(cd "$tmp" && "$koop" sweep -o cfgsweep >/dev/null 2>"$tmp/err")
[ $? -eq 2 ] && grep -q "config.toml, which is missing" "$tmp/err" || fail "a missing copy: $(cat "$tmp/err")"

# koop plot draws a sweep directory: one curve per setting.
"$koop" plot "$sw" -o "$tmp/sweep.png" >"$tmp/plot" || fail "plot of a sweep fails: $(cat "$tmp/plot")"
grep -q "8 runs in 4 curves" "$tmp/plot" || fail "plot of a sweep: $(cat "$tmp/plot")"

# Under mpirun, two ranks share the grid: each run once, the table once.
if command -v mpirun >/dev/null && "$koop" sweep --help | grep -q mpirun; then
  export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
  # Open MPI's plugins leave allocations at exit and are unloaded before LeakSanitizer reports them, so no
  # suppression can name them: leak checking is off for this one command (under a sanitizer build).
  ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}detect_leaks=0" \
  mpirun -np 2 "$koop" sweep -o "$tmp/mpi" --env Pendulum --policy mlp --seeds 1-4 --steps 8192 -j 1 \
    >"$tmp/mpi.out" 2>&1 || fail "mpirun sweep fails: $(tail -5 "$tmp/mpi.out")"
  grep -q "sweep rank 0/2: 2 runs" "$tmp/mpi.out" || fail "rank 0 did not take half: $(cat "$tmp/mpi.out")"
  grep -q "sweep rank 1/2: 2 runs" "$tmp/mpi.out" || fail "rank 1 did not take half: $(cat "$tmp/mpi.out")"
  [ "$(grep -c "| Pendulum-mlp | 4 of 4 |" "$tmp/mpi.out")" -eq 1 ] || fail "mpi: the table is not printed once"
  [ "$(ls "$tmp/mpi/runs" | wc -l)" -eq 4 ] || fail "mpi: expected 4 run directories"
else
  echo "mpirun or an MPI build missing: the 2-rank check is skipped"
fi

finish sweep
