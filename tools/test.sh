#!/usr/bin/env bash
# Sets everything up on a fresh Debian 12 machine (as root), builds with warnings as errors and
# runs every test, then the threaded navigation tests under ThreadSanitizer (preset "tsan",
# build-tsan/; docs/checks.md, "Sanitizers"). Exit status 0 only when all pass.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="$(nproc 2>/dev/null || echo 2)"
tools/install-deps.sh
tools/fetch-sample.sh
tools/build.sh -DOG_WERROR=ON
ctest --test-dir build --output-on-failure -j "$jobs"

# ThreadSanitizer: the ring, NDI, OpenIGTLink, sources, scenarios, USB watcher, the end-to-end
# guide and the tracker faults (the soak's RSS bound is skipped under TSan). Only the navigation
# test binary and what it links are built (engine, planning, navigation).
tsan_filter='SpscRing.*:LatestPerTool.*:Ndi*.*:Igtl*.*:*IgtlSim*:OpenSource.*:ReplaySource.*:ScenarioRunner.*:UsbDevices.*:Fault*.*'
cmake --preset tsan >/dev/null
cmake --build build-tsan -j "$jobs" --target og_navigation_tests
TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/tools/sanitizers/tsan.supp" \
  build-tsan/tests/og_navigation_tests --gtest_filter="$tsan_filter"

# Fuzzing, a short run in CI: every libFuzzer target (tests/fuzz, clang + ASan + UBSan, build-fuzz/)
# for 10 s from its seed corpus; any crash, leak, UB or timeout fails the run. Longer runs and the
# figures: docs/bad-input.md.
tools/fuzz.sh -t 10 -b build-fuzz
