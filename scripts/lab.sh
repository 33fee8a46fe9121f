#!/usr/bin/env bash
# Build everything (core, server, browser bundle) and start the lab on http://127.0.0.1:8080.
# Extra arguments go to `dlsm serve` (e.g. --addr, --data-dir, --db postgres://...).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -x scripts/build-web.sh ]; then
  scripts/build-web.sh
fi
exec cargo run --release -p dlsm-cli -- serve "$@"
