#!/usr/bin/env bash
# Build the browser lab: the core in WebAssembly (web/pkg/, and web/pkg-node/ for the Node.js
# determinism test) and the page's npm packages (web/node_modules/). Idempotent: it installs what
# is missing (the wasm32 target, wasm-bindgen-cli at exactly the version the crate pins, npm
# packages) and rebuilds only what changed; copies the validation specs the lessons use into
# web/lessons/.
#
#   scripts/build-web.sh            # release build (what the page serves)
#   DLSM_WEB_SKIP_NODE=1 ...        # skip the Node.js build used by the tests
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"

log() { printf '\033[1;34m[build-web]\033[0m %s\n' "$*" >&2; }

# The wasm-bindgen version pinned in wasm/Cargo.toml (`wasm-bindgen = "=x.y.z"`).
WB_VERSION=$(sed -n 's/^wasm-bindgen = "=\([0-9.]*\)".*/\1/p' wasm/Cargo.toml)
if [ -z "$WB_VERSION" ]; then
  echo "wasm/Cargo.toml must pin wasm-bindgen as \"=x.y.z\"" >&2
  exit 1
fi

# 1. The wasm32 target.
if ! rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown; then
  log "adding the wasm32-unknown-unknown target"
  rustup target add wasm32-unknown-unknown
fi

# 2. wasm-bindgen-cli at exactly the crate's version.
have_wb() { command -v wasm-bindgen >/dev/null 2>&1 && [ "$(wasm-bindgen --version | awk '{print $2}')" = "$WB_VERSION" ]; }
if ! have_wb; then
  export PATH="$HOME/.cargo/bin:$PATH"
fi
if ! have_wb; then
  log "installing wasm-bindgen-cli $WB_VERSION (a few minutes, once)"
  cargo install wasm-bindgen-cli --version "$WB_VERSION" --force
fi
have_wb || { echo "wasm-bindgen $WB_VERSION is not on PATH after the install" >&2; exit 1; }

# 3. The core in WebAssembly.
log "cargo build -p dlsm-wasm --release --target wasm32-unknown-unknown"
cargo build -p dlsm-wasm --release --target wasm32-unknown-unknown
WASM="$CARGO_TARGET_DIR/wasm32-unknown-unknown/release/dlsm_wasm.wasm"

gen() { # $1 = target, $2 = out dir
  local stamp="$2/.stamp"
  if [ -f "$stamp" ] && [ "$stamp" -nt "$WASM" ] && [ "$(cat "$stamp")" = "$WB_VERSION" ]; then
    return
  fi
  log "wasm-bindgen --target $1 → $2"
  rm -rf "$2"
  wasm-bindgen "$WASM" --target "$1" --out-dir "$2" --out-name dlsm_wasm --no-typescript
  echo "$WB_VERSION" > "$stamp"
}
gen web web/pkg
if [ -z "${DLSM_WEB_SKIP_NODE:-}" ]; then
  gen nodejs web/pkg-node
  # web/package.json says "type": "module"; the nodejs output is CommonJS.
  echo '{"type": "commonjs"}' > web/pkg-node/package.json
fi

# 4. The page's npm packages (uPlot; playwright-core and axe-core for the browser test).
if [ ! -d web/node_modules/uplot ] || [ web/package-lock.json -nt web/node_modules/.package-lock.json ]; then
  log "npm ci in web/"
  (cd web && npm ci --no-audit --no-fund)
fi

# 5. The lessons' specs (web/js/lessons.js): the validation suite's own files, copied rather than
# kept twice in git, so that `dlsm serve` and the static test server both serve them from web/.
# The quick studies, and the full linings study for the lining in granite at λ = 0.5 and 2 (the
# quick one has λ = 1 only); index.json lists each study's cases.
log "validation specs → web/lessons/"
rm -rf web/lessons
mkdir -p web/lessons/quick web/lessons/full
cp -R validation/quick/. web/lessons/quick/
cp -R validation/full/9-linings web/lessons/full/
node -e '
  const fs = require("fs"), path = require("path");
  const root = "web/lessons", index = {};
  for (const set of ["quick", "full"]) {
    for (const study of fs.readdirSync(path.join(root, set)).sort()) {
      const files = fs.readdirSync(path.join(root, set, study)).filter((f) => f.endsWith(".json")).sort();
      index[`${set}/${study}`] = files;
    }
  }
  fs.writeFileSync(path.join(root, "index.json"), JSON.stringify({ source: "validation/", studies: index }, null, 1) + "\n");
'

log "done: $(du -h web/pkg/dlsm_wasm_bg.wasm | cut -f1) of wasm in web/pkg/"
