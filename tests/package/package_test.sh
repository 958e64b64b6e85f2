#!/usr/bin/env bash
# The installed koop as a user meets it: `cmake --install`, tools/examples built on their own against the package
# and run, a pkg-config build, and a program compiled with other vector flags than the library's refused with a
# message that says what to change.   package_test.sh BUILD_DIR SOURCE_DIR CXX
set -uo pipefail
build=$1 source=$2 cxx=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
prefix=$tmp/prefix

cmake --install "$build" --prefix "$prefix" >"$tmp/install.log" 2>&1 || { cat "$tmp/install.log"; fail "install"; }
for f in include/koop/core/abi_config.hpp include/koop/tape/tape.hpp include/koop/rl/trainer.hpp bin/koop; do
  [ -e "$prefix/$f" ] || fail "install: $f missing"
done
config=$(find "$prefix" -name koopConfig.cmake | head -1)
pc=$(find "$prefix" -name koop.pc | head -1)
[ -n "$config" ] || fail "install: no koopConfig.cmake"
[ -n "$pc" ] || fail "install: no koop.pc"

# 1. find_package(koop): the examples, configured and built as a separate project, then run.
if cmake -S "$source/tools/examples" -B "$tmp/examples" -DCMAKE_PREFIX_PATH="$prefix" \
     -DCMAKE_CXX_COMPILER="$cxx" >"$tmp/configure.log" 2>&1 &&
   cmake --build "$tmp/examples" -j2 >"$tmp/build.log" 2>&1; then
  "$tmp/examples/koopman_pendulum" 30 >"$tmp/kp.out" 2>&1 || { cat "$tmp/kp.out"; fail "koopman_pendulum exited $?"; }
  (cd "$tmp" && "$tmp/examples/ppo_pendulum" 1 >"$tmp/ppo.out" 2>&1) || { cat "$tmp/ppo.out"; fail "ppo_pendulum"; }
  grep -q "^evaluation: " "$tmp/ppo.out" || fail "ppo_pendulum printed no evaluation"
else
  cat "$tmp/configure.log" "$tmp/build.log" | tail -30
  fail "the examples do not build against the installed package"
fi

# 2. pkg-config: one compiler line.
cat >"$tmp/probe.cpp" <<'CPP'
#include <cstdio>
#include "envs/registry.hpp"
#include "tape/ops.hpp"
int main() {
  koop::Tape<double> t;
  koop::Var<double> x = t.leaf(koop::Matrix<double>::Constant(2, 2, 3.0), true);
  koop::Var<double> y = koop::sum(koop::square(x));
  t.backward(y);
  auto env = koop::envs::make_env("Pendulum");
  std::printf("%g %g %d\n", y.item(), x.grad()(0, 0), env->spec().obs_dim);
}
CPP
export PKG_CONFIG_PATH=$(dirname "$pc")
if "$cxx" "$tmp/probe.cpp" -o "$tmp/probe" $(pkg-config --cflags --libs koop) 2>"$tmp/pc.err"; then
  [ "$("$tmp/probe")" = "36 6 3" ] || fail "pkg-config probe printed '$("$tmp/probe")', expected '36 6 3'"
else
  cat "$tmp/pc.err" | head -20
  fail "a pkg-config build fails"
fi

# 3. The ABI guard: the same program with the other alignment must not compile, and must say why.
align=$(sed -n 's/^#define KOOP_EIGEN_MAX_ALIGN_BYTES \([0-9]*\)/\1/p' "$prefix/include/koop/core/abi_config.hpp")
if [ "$align" -ge 32 ]; then other="-mno-avx"; else other="-mavx2"; fi
if "$cxx" -c "$tmp/probe.cpp" -o "$tmp/other.o" $(pkg-config --cflags koop) $other 2>"$tmp/abi.err"; then
  fail "a program compiled with $other against a koop of $align-byte alignment was not refused"
else
  grep -q "Eigen alignment differs from the koop library's" "$tmp/abi.err" ||
    { head -5 "$tmp/abi.err"; fail "the refusal ($other) does not say what differs"; }
fi

if [ "$failures" -ne 0 ]; then
  echo "$failures package check(s) failed"
  exit 1
fi
echo "all package checks passed (library alignment $align bytes; refused $other)"
