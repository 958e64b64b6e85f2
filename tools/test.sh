#!/usr/bin/env bash
# Sets up and runs the whole test suite, each test once, in the build that checks it best:
#   1. the Release build (as tools/setup.sh makes it for the CLI) for what needs an uninstrumented program: the
#      allocation counts (AddressSanitizer replaces malloc), the installed package and its consumers, the layering
#      probes and the examples;
#   2. an AddressSanitizer + UBSan build, native like the Release one, for everything else: every unit suite, the
#      fuzzing of the config and checkpoint readers, and the command-line tests driving the koop binary.
set -euo pipefail
cd "$(dirname "$0")/.."
release_only="alloc|layering|package_tests|example_"
tools/setup.sh koop tape_alloc_tests koopman_alloc_tests envs_alloc_tests rl_alloc_tests koopman_pendulum ppo_pendulum
ctest --test-dir build --output-on-failure -j"$(nproc)" -R "$release_only"
tools/setup.sh --sanitize sanitizer_suite
ctest --test-dir build-asan --output-on-failure -j"$(nproc)" -E "$release_only"
