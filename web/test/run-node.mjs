// Run a spec with the WebAssembly build under Node.js and print its summary.json (one line).
//   node web/test/run-node.mjs '<spec json>' | SPEC_FILE
// Uses web/pkg-node/ (wasm-bindgen --target nodejs, built by scripts/build-web.sh).
import { createRequire } from 'node:module';
import { readFileSync, existsSync } from 'node:fs';
import { fileURLToPath } from 'node:url';
import path from 'node:path';

const here = path.dirname(fileURLToPath(import.meta.url));
const pkg = process.env.DLSM_WASM_NODE_PKG || path.join(here, '..', 'pkg-node', 'dlsm_wasm.js');
const require = createRequire(import.meta.url);
const { Lab } = require(pkg);

const arg = process.argv[2];
if (!arg) {
  console.error('usage: run-node.mjs SPEC_JSON|SPEC_FILE');
  process.exit(2);
}
const text = existsSync(arg) ? readFileSync(arg, 'utf8') : arg;
let lab;
try {
  lab = new Lab(text);
} catch (e) {
  console.error(`invalid spec: ${e.message}`);
  process.exit(2);
}
while (lab.running()) lab.step(10000);
process.stdout.write(lab.summary() + '\n');
