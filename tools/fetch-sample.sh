#!/usr/bin/env bash
# Puts the bundled sample case (InVesalius example "Cranium.inv3", GPL-2, Debian package
# invesalius-examples) into the cache where orthoguide looks for it by default:
#   ${XDG_CACHE_HOME:-$HOME/.cache}/orthoguide/samples/Cranium.inv3
# Idempotent: does nothing when the file is already there and intact.
set -euo pipefail

cache="${XDG_CACHE_HOME:-$HOME/.cache}/orthoguide/samples"
target="$cache/Cranium.inv3"
# SHA-256 of Cranium.inv3 in invesalius-examples 3.1.99998-4 (Debian 12).
expected_sha=3b34f11f7c4f557f4c65cd6543c412a2f6ceb0cfecfd9c41184420e02d9b7e2a

if [[ -f "$target" ]] && echo "$expected_sha  $target" | sha256sum -c --quiet - 2>/dev/null; then
  echo "fetch-sample: $target is present"
  exit 0
fi

mkdir -p "$cache"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
(
  cd "$work"
  if ! apt-get download invesalius-examples >/dev/null 2>apt.err; then
    # The package lists may be missing on a fresh machine.
    if [[ $(id -u) -eq 0 ]]; then apt-get update -qq; else sudo apt-get update -qq; fi
    apt-get download invesalius-examples >/dev/null 2>apt.err || { cat apt.err >&2; exit 1; }
  fi
  dpkg-deb -x invesalius-examples_*.deb extracted
)
src="$work/extracted/usr/share/doc/invesalius-examples/examples/Cranium.inv3"
[[ -f "$src" ]] || { echo "fetch-sample: Cranium.inv3 not found in invesalius-examples" >&2; exit 1; }
if ! echo "$expected_sha  $src" | sha256sum -c --quiet - 2>/dev/null; then
  echo "fetch-sample: warning: Cranium.inv3 checksum differs from the one this script knows ($(sha256sum "$src" | cut -c1-16)...)" >&2
fi
cp "$src" "$target.tmp" && mv "$target.tmp" "$target"
echo "fetch-sample: sample case at $target"
