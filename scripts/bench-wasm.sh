#!/usr/bin/env bash
# WASM against native speed of the full step (the "Speed" issue asks for ≥ 40%): the same bench
# case (src/bench.rs) timed in the Node.js build of the WASM core and by `dlsm bench` (1 thread),
# alternately, so that both see the same machine load. Prints both and their ratio.
#   scripts/bench-wasm.sh [BONDS] [STEPS] [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$(pwd)/target}"
BONDS=${1:-100000}
STEPS=${2:-200}
ROUNDS=${3:-3}
scripts/build-web.sh >/dev/null
cargo build --release -q -p dlsm-cli
DLSM="$CARGO_TARGET_DIR/release/dlsm"
wasm_rate() {
  node -e '
    const { Bench } = require(process.argv[1]);
    const [bonds, steps] = [Number(process.argv[2]), Number(process.argv[3])];
    const b = new Bench(bonds);
    b.run(Math.max(1, steps >> 2));
    const t0 = performance.now();
    b.run(steps);
    const s = (performance.now() - t0) / 1000;
    console.log((b.bonds() * steps / s).toExponential(3));
  ' "$(pwd)/web/pkg-node/dlsm_wasm.js" "$BONDS" "$STEPS"
}
native_rate() { "$DLSM" bench --bonds "$BONDS" --steps "$STEPS" --threads 1 --json | sed -n 's/.*"bond_steps_per_s":\([0-9.e+]*\).*/\1/p'; }
printf '%-8s %-14s %-14s %s\n' round native_1thr wasm ratio
for r in $(seq 1 "$ROUNDS"); do
  n=$(native_rate); w=$(wasm_rate)
  printf '%-8s %-14.3e %-14.3e %.2f\n' "$r" "$n" "$w" "$(awk -v w="$w" -v n="$n" 'BEGIN{print w/n}')"
done
