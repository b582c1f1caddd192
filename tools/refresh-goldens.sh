#!/usr/bin/env bash
# Re-renders the golden snapshots in tests/golden/ with the current build, through the same code
# path as the snapshot test (tests/app/test_ui.cpp). Only run this on purpose, and look at every
# new picture before committing it: the snapshot test compares against them.
set -euo pipefail
cd "$(dirname "$0")/.."
[[ -x build/tests/og_app_tests ]] || { echo "refresh-goldens: build first (tools/build.sh)" >&2; exit 1; }
OG_REFRESH_GOLDENS=1 build/tests/og_app_tests --gtest_filter='UiSnapshots.*'
echo "refresh-goldens: now look at every picture in tests/golden/"
