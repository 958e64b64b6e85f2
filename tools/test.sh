#!/usr/bin/env bash
# Sets up, builds and runs the whole test suite, then the tape, nn, koopman, rl and fuzz tests again under
# ASan + UBSan (the fuzzing of the config and checkpoint readers is worth most there).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/setup.sh
ctest --test-dir build --output-on-failure -j"$(nproc)"
tools/setup.sh --sanitize tape_tests nn_tests koopman_tests rl_tests fuzz_tests
ctest --test-dir build-asan --output-on-failure -j"$(nproc)" -L "tape|nn|koopman|rl|fuzz" -E alloc
