#!/usr/bin/env bash
# Sets everything up on a fresh Debian 12 machine (as root), builds with warnings as errors and
# runs every test, then the threaded navigation tests under ThreadSanitizer and a short libFuzzer
# run of every parser (docs/checks.md, "Sanitizers"; docs/bad-input.md). Exit status 0 only when
# all pass.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs="$(nproc 2>/dev/null || echo 2)"
tools/install-deps.sh
tools/fetch-sample.sh
tools/build.sh -DOG_WERROR=ON -DOG_NAV_TSAN=ON
ctest --test-dir build --output-on-failure -j "$jobs"

# ThreadSanitizer: the ring, NDI, OpenIGTLink, sources, scenarios, USB watcher, the end-to-end
# guide and the tracker faults (the soak's RSS bound is skipped under TSan), in
# og_navigation_tsan_tests: the navigation code and its tests instrumented, built in build/ with
# -DOG_NAV_TSAN=ON beside the ordinary binaries (engine and planning are not instrumented; the
# whole tree under TSan is `cmake --preset tsan`, docs/checks.md).
tsan_filter='SpscRing.*:LatestPerTool.*:Ndi*.*:Igtl*.*:*IgtlSim*:OpenSource.*:ReplaySource.*:ScenarioRunner.*:UsbDevices.*:Fault*.*'
TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/tools/sanitizers/tsan.supp" \
  build/tests/og_navigation_tsan_tests --gtest_filter="$tsan_filter" --gtest_brief=1

# Fuzzing, a short run in CI: every libFuzzer target (tests/fuzz, clang + ASan + UBSan, build-fuzz/)
# for 5 s from its seed corpus; any crash, leak, UB or timeout fails the run. The seed is fixed so
# that CI replays the start of a sequence checked clean for longer (docs/bad-input.md): a new
# finding comes from a deliberate long run, not from a CI lottery. Longer runs and the figures:
# docs/bad-input.md.
tools/fuzz.sh -t 5 -s 1 -b build-fuzz
