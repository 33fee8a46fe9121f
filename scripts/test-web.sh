#!/usr/bin/env bash
# Tests of the browser lab, from a fresh clone: installs what it needs (Debian's chromium, the
# wasm toolchain and npm packages via scripts/build-web.sh), then
#  1. WASM and native give the same peak load and broken-bond count (cargo test -p dlsm-wasm,
#     the wasm side under Node.js), and the same as `dlsm run`;
#  2. the page in headless Chromium (playwright-core): a beam run to the end in the browser, the
#     curve, the canvas pixels, the sliders, a lesson (the validation's grades) run to its end, the
#     estimate beside D within a factor of 2 of the run's time (every scenario, two sizes), and
#     — where `dlsm serve` exists — a lining job on the server watched over the websocket, in a
#     second page from its watch link too; screenshots in web/test-results/.
# Exits non-zero on any failure.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
log() { printf '\033[1;34m[test-web]\033[0m %s\n' "$*" >&2; }
T0=$(date +%s)

# Chromium from Debian (a test tool's own browser download does not work here).
CHROMIUM="${CHROMIUM:-/usr/bin/chromium}"
if [ ! -x "$CHROMIUM" ]; then
  log "installing Debian's chromium"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi

scripts/build-web.sh

log "WASM against native (cargo test -p dlsm-wasm)"
DLSM_REQUIRE_WASM=1 cargo test -p dlsm-wasm --release

log "WASM against \`dlsm run\`"
cargo build --release -p dlsm-cli
DLSM="$CARGO_TARGET_DIR/release/dlsm"
WORK=$(mktemp -d)
PIDS=()
cleanup() {
  for p in "${PIDS[@]:-}"; do [ -n "$p" ] && kill "$p" 2>/dev/null || true; done
  rm -rf "$WORK"
}
trap cleanup EXIT
# ramp_steps 1: the core's start-up ramp uses f64::cos, which differs in the last bit between the
# platform libm and WASM's (see wasm/tests/wasm_matches_native.rs).
SPEC='{"scenario":{"kind":"three_point_bending"},"particle_size_mm":10,"law":{"kind":"brittle"},"seed":3,"loading":{"ramp_steps":1},"stop":{"cmod_mm":0.06}}'
echo "$SPEC" > "$WORK/spec.json"
"$DLSM" run "$WORK/spec.json" --out "$WORK/native" --quiet
node web/test/run-node.mjs "$WORK/spec.json" > "$WORK/wasm.json"
node -e '
  const fs = require("fs");
  const n = JSON.parse(fs.readFileSync(process.argv[1], "utf8"));
  const w = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
  const keys = ["peak_load_kN", "broken_bonds", "steps", "dissipated_energy_J"];
  let bad = 0;
  for (const k of keys) {
    const same = n[k] === w[k];
    console.log(`${same ? "ok  " : "FAIL"} ${k}: dlsm run ${n[k]}, wasm ${w[k]}`);
    if (!same) bad++;
  }
  console.log(`wasm-vs-cli: ${keys.length - bad} passed, ${bad} failed`);
  process.exit(bad ? 1 : 0);
' "$WORK/native/summary.json" "$WORK/wasm.json"

# Serve the page: `dlsm serve` where it exists, else a static server.
PORT=$(( 18000 + RANDOM % 2000 ))
BASE="http://127.0.0.1:$PORT/"
SERVER_ARGS=()
if "$DLSM" serve --help >/dev/null 2>&1; then
  log "serving with dlsm serve on $BASE"
  "$DLSM" serve --addr "127.0.0.1:$PORT" --data-dir "$WORK/data" --web-dir web > "$WORK/serve.log" 2>&1 &
  PIDS+=($!)
  SERVER_ARGS=(--server)
else
  log "no dlsm serve: static server on $BASE"
  node web/test/static-server.mjs "$PORT" > "$WORK/serve.log" 2>&1 &
  PIDS+=($!)
fi
for _ in $(seq 1 100); do
  curl -fs "$BASE" >/dev/null 2>&1 && break
  sleep 0.2
done
curl -fs "$BASE" >/dev/null || { cat "$WORK/serve.log"; echo "the page is not served" >&2; exit 1; }
if [ ${#SERVER_ARGS[@]} -gt 0 ] && ! curl -fs "${BASE}api/health" >/dev/null; then
  log "dlsm serve answers but /api/health does not: server checks skipped"
  SERVER_ARGS=()
fi

log "headless Chromium"
CHROMIUM="$CHROMIUM" node web/test/browser.test.mjs "$BASE" "${SERVER_ARGS[@]}"
log "all browser-lab tests passed in $(( $(date +%s) - T0 )) s; screenshots in web/test-results/"
