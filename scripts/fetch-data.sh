#!/usr/bin/env bash
# Fetches the CT head that Debian ships in invesalius-examples (Cranium.inv3, "ProMED CT 0051") into data/,
# without installing the package. Idempotent. Prints the path of the .inv3 file.
set -euo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
dest="$top/data/Cranium.inv3"
system=/usr/share/doc/invesalius-examples/examples/Cranium.inv3
if [ -f "$system" ]; then echo "$system"; exit 0; fi
if [ ! -f "$dest" ]; then
  mkdir -p "$top/data"
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  (cd "$work" && apt-get download invesalius-examples >/dev/null 2>&1) || {
    apt-get update -qq && (cd "$work" && apt-get download invesalius-examples >/dev/null)
  }
  dpkg -x "$work"/invesalius-examples_*.deb "$work/x"
  cp "$work/x/usr/share/doc/invesalius-examples/examples/Cranium.inv3" "$dest.part"
  mv "$dest.part" "$dest"
fi
echo "$dest"
