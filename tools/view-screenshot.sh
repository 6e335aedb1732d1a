#!/usr/bin/env bash
# Regenerates docs/img/operator-view.png, the README's screenshot of the
# operator view: the s1 preset (seed 1), an ES²A + greedy mission with the
# test alert stream, replayed in the page at slot ${SLOT:-30} and captured by
# headless Chromium. Needs a release build (cargo build --release
# --workspace) and Debian's chromium.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${CARGO_TARGET_DIR:-target}/release"
out="${1:-docs/img/operator-view.png}"
slot="${SLOT:-30}"
tmp="$(mktemp -d)"
trap 'kill "$replay_pid" 2>/dev/null || true; rm -rf "$tmp"' EXIT
"$bin/fortune" scenario --preset s1 --seed 1 -o "$tmp/s1.json"
"$bin/fortune" mission --scenario "$tmp/s1.json" --offline es2a --online greedy --seed 1 \
  --forecast oracle --alerts tests/data/alerts-s1.jsonl -o "$tmp/record.json" >/dev/null
"$bin/fortune" replay "$tmp/record.json" --scenario "$tmp/s1.json" --http 127.0.0.1:0 \
  >"$tmp/replay.out" &
replay_pid=$!
for _ in $(seq 100); do grep -q http "$tmp/replay.out" 2>/dev/null && break; sleep 0.1; done
url="$(grep -o 'http://[^ ]*' "$tmp/replay.out")"
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$tmp/profile" --hide-scrollbars --window-size=1300,1180 \
  --virtual-time-budget=5000 --screenshot="$out" "${url}?slot=${slot}" 2>/dev/null
echo "wrote $out"
