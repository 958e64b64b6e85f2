#!/usr/bin/env bash
# Sets up, builds and runs the whole test suite, then the tape, nn and koopman tests again under ASan + UBSan.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
ctest --test-dir build --output-on-failure -j"$(nproc)"
tools/setup.sh --sanitize tape_tests nn_tests koopman_tests
ctest --test-dir build-asan --output-on-failure -L "tape|nn|koopman" -E alloc
