#!/usr/bin/env bash
# Installs the Debian packages koop needs (skipping those already present), then configures and builds.
#   tools/setup.sh [TARGET...]             Release build in build/, tuned for this machine's CPU (AVX2 where it has
#                                          it): everything, or only the targets named
#   tools/setup.sh --sanitize [TARGET...]  AddressSanitizer + UBSan build in build-asan/, the same way
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(build-essential cmake pkg-config libeigen3-dev libfmt-dev doctest-dev libcli11-dev libbenchmark-dev
          libbox2d-dev libbullet-dev libtomlplusplus-dev libcairo2-dev fonts-dejavu-core ffmpeg
          openmpi-bin libopenmpi-dev)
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
if [ "${1:-}" = "--sanitize" ]; then
  shift
  # -O1 -g1 (line tables only): the usual sanitizer level; on 2 cores it builds the CI targets in 9 minutes, not 16.
  # Native like the Release build, so the tests run the same vector kernels (AVX2, FMA) that users run.
  cmake -S . -B build-asan -DKOOP_SANITIZE=ON -DKOOP_NATIVE=ON -DKOOP_WERROR=ON -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" >/dev/null
  if (($#)); then
    cmake --build build-asan -j"$jobs" --target "$@"
  else
    cmake --build build-asan -j"$jobs"
  fi
else
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DKOOP_NATIVE=ON -DKOOP_WERROR=ON >/dev/null
  if (($#)); then
    cmake --build build -j"$jobs" --target "$@"
  else
    cmake --build build -j"$jobs"
  fi
fi
