#!/usr/bin/env bash
# Sets everything up on a fresh Debian 12 machine (as root) and runs the main job: the OrthoGuide demo on
# the bundled sample case.
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install-deps.sh
tools/fetch-sample.sh
tools/build.sh
exec build/app/orthoguide "$@"
