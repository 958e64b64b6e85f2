#!/usr/bin/env bash
# The installed koop as a user meets it: `cmake --install`, tools/examples built on their own against the package
# and run, a pkg-config build (plain, under AddressSanitizer, and with Eigen's 16-byte alignment under vector flags
# where the library has it), and programs whose Eigen would lay out or allocate matrices otherwise than the
# library's refused at compile time with a message that says what to change.   package_test.sh BUILD_DIR SOURCE_DIR CXX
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
# Internal headers (Bullet and Box2D behind them, or only the folder's sources use them) stay out, and every koop
# header an installed header includes is installed.
for f in envs/deformable_world.hpp envs/locomotor_world.hpp tape/ops_detail.hpp koopman/riccati_record.hpp; do
  [ ! -e "$prefix/include/koop/$f" ] || fail "install: the internal header $f is installed"
done
for h in $(cd "$prefix/include" && find koop -name '*.hpp'); do
  for inc in $(sed -n 's/^#include "\(koop\/[^"]*\)".*/\1/p' "$prefix/include/$h"); do
    [ -e "$prefix/include/$inc" ] || fail "install: $h includes $inc, which is not installed"
  done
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

# 2. pkg-config: one compiler line. The probe hands Eigen matrices across the boundary both ways (made in the
# library and freed here, made here and freed there) and takes a few optimiser steps.
cat >"$tmp/probe.cpp" <<'CPP'
#include <cstdio>
#include "koop/envs/registry.hpp"
#include "koop/nn/linear.hpp"
#include "koop/nn/optim.hpp"
#include "koop/tape/ops.hpp"
int main() {
  koop::Tape<double> t;
  koop::Var<double> x = t.leaf(koop::Matrix<double>::Constant(2, 2, 3.0), true);
  koop::Var<double> y = koop::sum(koop::square(x));
  t.backward(y);
  const double y_value = y.item(), x_grad = x.grad()(0, 0);
  auto env = koop::envs::make_env("Pendulum");
  Eigen::VectorXd obs = env->reset(1);  // made by the library, freed here
  koop::Rng rng(1);
  koop::nn::Mlp<double> mlp("mlp", koop::nn::Mlp<double>::Def::layers(3, {16}, 1, koop::nn::Activation::Tanh), rng);
  koop::nn::ParamList<double> params;
  mlp.collect(params);
  koop::nn::Adam<double> adam(params, 1e-3);
  double loss = 0;
  for (int step = 0; step < 5; ++step) {
    t.reset();
    adam.zero_grad();
    koop::Var<double> l = koop::mean(koop::square(mlp(t, t.constant(obs.transpose()))));  // made here, freed there
    t.backward(l);
    adam.step();
    loss = l.item();
  }
  std::printf("%g %g %d %d\n", y_value, x_grad, env->spec().obs_dim, int(obs.size() + (loss >= 0)));
}
CPP
export PKG_CONFIG_PATH=$(dirname "$pc")
# compile_and_run NAME EXTRA_FLAGS...: the probe built with the package's flags and the given ones must print this.
expected="36 6 3 4"
compile_and_run() {
  local name=$1
  shift
  if "$cxx" "$tmp/probe.cpp" -o "$tmp/probe_$name" $(pkg-config --cflags --libs koop) "$@" 2>"$tmp/$name.err"; then
    local out
    out=$("$tmp/probe_$name" 2>"$tmp/$name.run")
    [ "$out" = "$expected" ] || { head -20 "$tmp/$name.run"; fail "the $name probe printed '$out', expected '$expected'"; }
  else
    head -20 "$tmp/$name.err"
    fail "a $name pkg-config build fails"
  fi
}
compile_and_run plain
compile_and_run asan -fsanitize=address  # Eigen would switch allocators under the sanitizer; the package pins it

# 3. The ABI guard: the same program with the other alignment must not compile, and must say why.
align=$(sed -n 's/^#define KOOP_EIGEN_MAX_ALIGN_BYTES \([0-9]*\)/\1/p' "$prefix/include/koop/core/abi_config.hpp")
if [ "$align" -ge 32 ]; then other="-mno-avx"; else other="-mavx2"; fi
if "$cxx" -c "$tmp/probe.cpp" -o "$tmp/other.o" $(pkg-config --cflags koop) $other 2>"$tmp/abi.err"; then
  fail "a program compiled with $other against a koop of $align-byte alignment was not refused"
else
  grep -q "Eigen alignment differs from the koop library's" "$tmp/abi.err" ||
    { head -5 "$tmp/abi.err"; fail "the refusal ($other) does not say what differs"; }
fi

# 4. Eigen's allocator: a program that leaves out the package's flags and whose Eigen would then allocate otherwise
# than the library's (under AddressSanitizer a portable one; a plain-malloc setting against a native one) is refused.
plain=$(sed -n 's/^#define KOOP_EIGEN_PLAIN_MALLOC \([01]\)$/\1/p' "$prefix/include/koop/core/abi_config.hpp")
abi_flags=$(pkg-config --cflags koop | tr ' ' '\n' | grep -v '^-DEIGEN_MALLOC_ALREADY_ALIGNED' | tr '\n' ' ')
if [ "$plain" = 1 ]; then mismatch="-fsanitize=address"; else mismatch="-DEIGEN_MALLOC_ALREADY_ALIGNED=1"; fi
if "$cxx" -c "$tmp/probe.cpp" -o "$tmp/alloc.o" $abi_flags $mismatch 2>"$tmp/alloc.err"; then
  fail "a program compiled with $mismatch and without the package's allocator setting was not refused"
else
  grep -q "allocates heap matrices differently from the koop library's" "$tmp/alloc.err" ||
    { head -5 "$tmp/alloc.err"; fail "the allocator refusal ($mismatch) does not say what differs"; }
fi
# 5. Where the library has 16-byte alignment, a program with vector flags may keep it (Eigen's documented setting).
if [ "$align" = 16 ]; then compile_and_run align16 -mavx2 -DEIGEN_MAX_ALIGN_BYTES=16; fi

if [ "$failures" -ne 0 ]; then
  echo "$failures package check(s) failed"
  exit 1
fi
echo "all package checks passed (library alignment $align bytes, plain malloc $plain; refused $other and $mismatch)"
