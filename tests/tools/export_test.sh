#!/usr/bin/env bash
# koop export end to end: tiny runs of every policy kind, each exported, compiled as a strict standalone C++17
# program and compared with koop's own deterministic actions on 1000 states (half of them far beyond the
# normaliser's clip); then the one-line errors, with nothing written.
# Usage: export_test.sh PATH/TO/koop PATH/TO/export_reference CXX
set -u
koop=$1
reference=$2
cxx=$3
here=$(dirname "$0")
# shellcheck source=lib.sh
source "$here/lib.sh"

tolerance=1e-6        # double header against koop's float policy
float_tolerance=1e-5  # --float header: float arithmetic in another order than Eigen's

# train NAME POLICY SETTINGS...: a tiny Pendulum run in $tmp/NAME.
train() {
  local name=$1 policy=$2
  shift 2
  local sets=()
  for s in "$@"; do sets+=(--set "$s"); done
  "$koop" train --env Pendulum --policy "$policy" --steps 2048 --set ppo.num_steps=256 --set ppo.num_minibatches=8 \
    --set train.eval_episodes=1 "${sets[@]}" --out "$tmp/$name" >"$tmp/$name.train" 2>&1 ||
    fail "training $name failed: $(cat "$tmp/$name.train")"
}

# ckpt_of NAME: the run's best checkpoint, or its latest where no episode set a best (the short SAC runs).
ckpt_of() {
  if [ -e "$tmp/$1/checkpoints/best.koop" ]; then echo "$tmp/$1/checkpoints/best.koop"; else echo "$tmp/$1/checkpoints/latest.koop"; fi
}

# check NAME TOLERANCE EXPORT_FLAGS...: exports $tmp/NAME's best checkpoint, compiles it with a driver and
# compares the driver's actions with the reference's.
check() {
  local name=$1 tol=$2
  shift 2
  local ns=koop_policy dir="$tmp/$name-export$*"
  dir=${dir// /}
  [ "${1:-}" = --namespace ] && ns=$2
  mkdir -p "$dir"
  "$koop" export --checkpoint "$(ckpt_of "$name")" -o "$dir/policy.hpp" "$@" >"$dir/export.out" 2>&1 ||
    { fail "export of $name $* failed: $(cat "$dir/export.out")"; return; }
  "$cxx" -std=c++17 -Wall -Wextra -Werror -pedantic -O2 "-DPOLICY_NS=$ns" -I "$dir" \
    "$here/export/driver.cpp" "$here/export/second_unit.cpp" -o "$dir/driver" 2>"$dir/compile.err" ||
    { fail "the header of $name $* does not compile cleanly: $(head -20 "$dir/compile.err")"; return; }
  "$dir/driver" <"$tmp/$name.states" >"$dir/actions" || { fail "the driver of $name $* failed"; return; }
  python3 - "$tmp/$name.actions" "$dir/actions" "$tol" "$name $*" <<'PY' || fail "$name $*: actions differ"
import sys
want = [list(map(float, l.split())) for l in open(sys.argv[1])]
got = [list(map(float, l.split())) for l in open(sys.argv[2])]
tol, what = float(sys.argv[3]), sys.argv[4]
assert len(want) == len(got) == 1000, (len(want), len(got))
assert all(len(w) == len(g) for w, g in zip(want, got))
diff = max(abs(a - b) for w, g in zip(want, got) for a, b in zip(w, g))
scale = max(abs(a) for w in want for a in w)
print(f"{what}: max abs difference {diff:.3g} over 1000 states (largest action {scale:.3g})")
sys.exit(0 if diff <= tol else 1)
PY
}

# train_sac NAME POLICY: a tiny SAC run (tanh-squashed actor) in $tmp/NAME.
train_sac() {
  local name=$1 policy=$2
  "$koop" train --env Pendulum --policy "$policy" --algo sac --steps 400 --set sac.actor_hidden=[16] \
    --set sac.critic_hidden=[16] --set sac.batch_size=16 --set sac.learning_starts=100 \
    --set sac.steps_per_iteration=100 --set train.eval_episodes=1 --out "$tmp/$name" >"$tmp/$name.train" 2>&1 ||
    fail "training $name failed: $(cat "$tmp/$name.train")"
}

# Every policy kind, with the activations and options spread over them so each header form is compiled.
# Pendulum's shipped config trains on raw observations: the normaliser is turned on for all but the last run.
train mlp mlp ppo.normalize_obs=true policy.actor_output_gain=1
train koopman koopman ppo.normalize_obs=true koopman.goal=state koopman.activation=sigmoid
train residual koopman-residual ppo.normalize_obs=true koopman.activation=elu policy.activation=softplus \
  policy.residual_output_gain=0.3
train raw mlp ppo.normalize_obs=false policy.activation=relu policy.actor_output_gain=0.3
# SAC's squashed actors: the mlp's log-std head is left out, the mean squashed into the bounds.
train_sac sac-mlp mlp
train_sac sac-koopman koopman
train_sac sac-residual koopman-residual
for name in mlp koopman residual raw sac-mlp sac-koopman sac-residual; do
  "$reference" "$(ckpt_of "$name")" "$tmp/$name.states" "$tmp/$name.actions" >"$tmp/$name.ref" ||
    fail "the reference actions of $name failed"
done
for name in mlp koopman residual; do
  clipped=$(sed -n 's/^1000 states, \([0-9]*\) of them clipped.*/\1/p' "$tmp/$name.ref")
  [ "${clipped:-0}" -ge 400 ] || fail "$name: only ${clipped:-no} of the 1000 states reach the normaliser's clip"
done

# Every kind meets the same tolerances, the SAC Koopman actors (a squashed LQR action) included.
for name in mlp koopman residual raw sac-mlp sac-koopman sac-residual; do check "$name" "$tolerance"; done
for name in mlp koopman residual sac-mlp sac-koopman sac-residual; do check "$name" "$float_tolerance" --float; done
grep -q "squash_half_range\[i\]" "$tmp/sac-mlp-export/policy.hpp" || fail "the SAC header does not squash its action"
grep -q "actor_1_bias\[1\]" "$tmp/sac-mlp-export/policy.hpp" ||
  fail "the SAC mlp header should keep the mean head alone (1 output for Pendulum)"
if grep -q "squash" "$tmp/mlp-export/policy.hpp"; then fail "a PPO header squashes its action"; fi
check koopman "$tolerance" --namespace robot::pendulum_policy
# The control loop tools/README.md shows, compiled against a real exported header and run for a few ticks.
{
  printf '#include "policy.hpp"\n'
  printf 'struct Robot {\n  int ticks = 3;\n  bool running() { return ticks-- > 0; }\n'
  printf '  void observe(double* o) { for (int i = 0; i < koop_policy::kObsDim; ++i) o[i] = 0.1 * i; }\n'
  printf '  void apply(const double*) {}\n  void wait_for_next_tick() {}\n};\n'
  python3 "$here/../docs/extract_snippets.py" --print "$here/../.." tools/README.md 1
  printf 'int main() {\n  Robot robot;\n  control_loop(robot);\n  return robot.ticks == -1 ? 0 : 1;\n}\n'
} >"$tmp/readme_loop.cpp"
"$cxx" -std=c++17 -Wall -Wextra -Werror -pedantic -I "$tmp/koopman-export" "$tmp/readme_loop.cpp" -o "$tmp/readme_loop" \
  2>"$tmp/readme_loop.err" && "$tmp/readme_loop" ||
  fail "tools/README.md's control loop does not compile and run against an exported header: $(head -5 "$tmp/readme_loop.err")"
check koopman "$tolerance" --namespace robot::size_t  # a C library name is fine below the top
"$cxx" -std=gnu++17 -Wall -Wextra -Werror -DPOLICY_NS=robot::size_t -include cstdio -include cstdlib -include cstdint \
  -include unistd.h -I "$tmp/koopman-export--namespacerobot::size_t" "$here/export/driver.cpp" \
  "$here/export/second_unit.cpp" -o "$tmp/gnu-driver" 2>"$tmp/gnu.err" ||
  fail "the header does not compile in GNU mode beside the C library's headers: $(head -5 "$tmp/gnu.err")"

grep -q "^// The Pendulum koopman policy of $tmp/koopman/checkpoints/best.koop (koop [0-9.]*)" \
  "$tmp/koopman-export/policy.hpp" || fail "the header's comment does not name env, kind, checkpoint and version"
grep -q "using Scalar = double;" "$tmp/koopman-export/policy.hpp" || fail "the header is not double by default"
grep -q "static constexpr Scalar lqr_K0\[kActDim\]\[kLatentDim\]" "$tmp/koopman-export/policy.hpp" ||
  fail "the koopman header lacks the cached gain K0"
if ! grep -q "using Scalar = float;" "$tmp/koopman-export--float/policy.hpp" ||
  ! grep -q "^      {-\?[0-9.e-]*f," "$tmp/koopman-export--float/policy.hpp"; then
  fail "the --float header does not hold float arrays"
fi
if grep -q "obs_mean" "$tmp/raw-export/policy.hpp"; then fail "a run without normalisation exported a normaliser"; fi

# ----- errors: one line, exit 2, and no file written (or the old one kept) -----
ckpt="$tmp/mlp/checkpoints/best.koop"
head -c 200 "$ckpt" >"$tmp/truncated.koop"
expect_error 2 "export of a truncated checkpoint" -- export --checkpoint "$tmp/truncated.koop" -o "$tmp/t.hpp"
[ -e "$tmp/t.hpp" ] && fail "a failed export wrote $tmp/t.hpp"
printf 'kept\n' >"$tmp/kept.hpp"
expect_error 2 "export of a truncated checkpoint over a file" -- \
  export --checkpoint "$tmp/truncated.koop" -o "$tmp/kept.hpp"
[ "$(cat "$tmp/kept.hpp")" = kept ] || fail "a failed export changed the file it was to replace"
expect_error 2 "export of a missing checkpoint" -- export --checkpoint "$tmp/none.koop" -o "$tmp/t.hpp"
printf 'not a checkpoint' >"$tmp/junk.koop"
expect_error 2 "export of a junk file" -- export --checkpoint "$tmp/junk.koop" -o "$tmp/t.hpp"
expect_error 2 "export to an unwritable path" -- export --checkpoint "$ckpt" -o /nonexistent-dir/policy.hpp
mkdir "$tmp/a-directory"
expect_error 2 "export onto a directory" -- export --checkpoint "$ckpt" -o "$tmp/a-directory"
grep -q "directory" "$tmp/err" || fail "export onto a directory: the message does not say why: $(cat "$tmp/err")"
before=$(cksum <"$ckpt")
expect_error 2 "export over its own checkpoint" -- export --checkpoint "$ckpt" -o "$ckpt"
[ "$(cksum <"$ckpt")" = "$before" ] || fail "export over its own checkpoint changed it"
# Names a program's headers already give a meaning: macros (at any depth) and the C library's globals (at the top).
for bad in 1policy my-policy class a::::b __policy NULL EOF M_PI errno linux robot::linux size_t stdin isnan sinf \
           uint8_t index main; do
  expect_error 2 "export with --namespace $bad" -- export --checkpoint "$ckpt" -o "$tmp/t.hpp" --namespace "$bad"
done
expect_error 2 "export without -o" -- export --checkpoint "$ckpt"
[ -e "$tmp/t.hpp" ] && fail "a failed export wrote $tmp/t.hpp"
leftovers=$(find "$tmp" -maxdepth 1 -name '*.tmp.*')
[ -z "$leftovers" ] || fail "failed exports left temporary files: $leftovers"

finish "export"
