#!/usr/bin/env bash
# Draws docs/corridor-replay.png, the README's picture: `host-sim run scenarios/corridor.toml`'s
# replay page in headless Chromium (Debian: apt-get install chromium), 90 s in, the single file
# in the narrow way, lasers and particle clouds on, R1 followed.
set -euo pipefail
cd "$(dirname "$0")/.."
run=$(mktemp -d)
trap 'rm -rf "$run"' EXIT
cargo run --release -q -p host-sim -- run scenarios/corridor.toml --out "$run" --quiet >/dev/null
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$run/profile" --hide-scrollbars --window-size=1400,980 \
  --screenshot="$PWD/docs/corridor-replay.png" \
  "file://$run/replay.html#t=${1:-90}&lasers=1&particles=1&robot=0" 2>/dev/null
echo "docs/corridor-replay.png"
