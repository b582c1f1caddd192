#!/usr/bin/env bash
# Sets everything up on a fresh Debian 12 machine (as root), builds with warnings as errors and
# runs every test. Exit status 0 only when all pass.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install-deps.sh
tools/fetch-sample.sh
tools/build.sh -DOG_WERROR=ON
ctest --test-dir build --output-on-failure -j "$(nproc 2>/dev/null || echo 2)"
