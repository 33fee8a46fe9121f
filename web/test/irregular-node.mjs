// Step the irregular lattice's cracking bench block with the WebAssembly build under Node.js and
// print its state's fingerprint (wasm/tests/wasm_matches_native.rs compares it with the native one).
//   node web/test/irregular-node.mjs BONDS STEPS [dlsm|volumetric]
import { createRequire } from 'node:module';
import { fileURLToPath } from 'node:url';
import path from 'node:path';

const here = path.dirname(fileURLToPath(import.meta.url));
const pkg = process.env.DLSM_WASM_NODE_PKG || path.join(here, '..', 'pkg-node', 'dlsm_wasm.js');
const require = createRequire(import.meta.url);
const { IrregularBench, VolumetricBench } = require(pkg);

const bonds = Number(process.argv[2]);
const steps = Number(process.argv[3]);
const mechanics = process.argv[4] || 'dlsm';
if (!(bonds > 0 && steps > 0) || !['dlsm', 'volumetric'].includes(mechanics)) {
  console.error('usage: irregular-node.mjs BONDS STEPS [dlsm|volumetric]');
  process.exit(2);
}
const bench = mechanics === 'volumetric' ? new VolumetricBench(bonds) : new IrregularBench(bonds);
bench.run(steps);
process.stdout.write(bench.fingerprint() + '\n');
