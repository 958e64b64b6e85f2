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
