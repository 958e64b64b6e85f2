#!/usr/bin/env bash
# Installs the Debian packages koop needs (skipping those already present), then configures and builds.
#   tools/setup.sh [TARGET...]             Release build in build/, tuned for this machine's CPU (AVX-512 or AVX2
#                                          where it has them): the `koop` binary and what it links, or the targets
#                                          named (`all` for everything, tests and benchmarks included)
#   tools/setup.sh --sanitize [TARGET...]  AddressSanitizer + UBSan build in build-asan/, the same way (default:
#                                          everything)
# A new build directory is configured for Ninja, one translation unit per target (KOOP_UNITY): that is what makes a
# fresh build fast on two cores. An existing one keeps the generator and settings it was made with.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake pkg-config libeigen3-dev libfmt-dev doctest-dev libcli11-dev libbenchmark-dev
          libbox2d-dev libbullet-dev libtomlplusplus-dev libcairo2-dev fonts-dejavu-core ffmpeg
          openmpi-bin libopenmpi-dev ninja-build python3)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo=sudo
  echo "setup: installing ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

jobs=$(nproc)
# configure DIR CMAKE_ARGS...: a new directory gets Ninja and a unity build; an existing one is reconfigured as is.
configure() {
  local dir=$1
  shift
  local fresh=()
  [ -f "$dir/CMakeCache.txt" ] || fresh=(-G Ninja -DKOOP_UNITY=ON)
  cmake -S . -B "$dir" "${fresh[@]}" "$@" >/dev/null
}
if [ "${1:-}" = "--sanitize" ]; then
  shift
  # -O1 -g1 (line tables only): the usual sanitizer level (-O2 takes about 1.8 times as long to build).
  # Native like the Release build, so the tests run the same vector kernels (AVX-512, AVX2, FMA) that users run.
  configure build-asan -DKOOP_SANITIZE=ON -DKOOP_NATIVE=ON -DKOOP_WERROR=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
            -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG"
  (($#)) || set -- all
  cmake --build build-asan -j"$jobs" --target "$@"
else
  configure build -DCMAKE_BUILD_TYPE=Release -DKOOP_NATIVE=ON -DKOOP_WERROR=ON
  (($#)) || set -- koop
  cmake --build build -j"$jobs" --target "$@"
fi
