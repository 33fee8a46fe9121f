// Decoder of the core's binary frames (src/frame.rs, docs/frames.md): the one format shared by the
// browser worker and the server's websocket stream. All numbers little-endian; 8-byte header
// "DLSM", version 1, kind, flags, 0.

export const KIND_LATTICE = 1;
export const KIND_KEYFRAME = 2;
export const KIND_DELTA = 3;
const FLAG_DISPLACEMENTS = 1;

function header(buf) {
  const u8 = new Uint8Array(buf.buffer || buf, buf.byteOffset || 0, buf.byteLength);
  if (u8.length < 8 || u8[0] !== 0x44 || u8[1] !== 0x4c || u8[2] !== 0x53 || u8[3] !== 0x4d || u8[4] !== 1) {
    throw new Error('not a DLSM frame (bad magic or version)');
  }
  return { u8, kind: u8[5], flags: u8[6] };
}

function view(u8) {
  return new DataView(u8.buffer, u8.byteOffset, u8.byteLength);
}

/** Kind of a message (1 lattice, 2 keyframe, 3 delta). */
export function frameKind(buf) {
  return header(buf).kind;
}

/**
 * Lattice message: {particles, bonds, particleSize, x, y (Float32Array mm), material (Uint8Array),
 * a, b (Uint32Array bond end points), bbox [xmin, ymin, xmax, ymax]}.
 */
export function decodeLattice(buf) {
  const { u8, kind } = header(buf);
  if (kind !== KIND_LATTICE) throw new Error(`expected a lattice message, got kind ${kind}`);
  const dv = view(u8);
  const np = dv.getUint32(8, true);
  const nb = dv.getUint32(12, true);
  const particleSize = dv.getFloat32(16, true);
  const x = new Float32Array(np);
  const y = new Float32Array(np);
  const material = new Uint8Array(np);
  let at = 20;
  let xmin = Infinity, ymin = Infinity, xmax = -Infinity, ymax = -Infinity;
  for (let i = 0; i < np; i++) {
    const px = dv.getFloat32(at, true);
    const py = dv.getFloat32(at + 4, true);
    x[i] = px; y[i] = py; material[i] = u8[at + 8];
    if (px < xmin) xmin = px; if (px > xmax) xmax = px;
    if (py < ymin) ymin = py; if (py > ymax) ymax = py;
    at += 9;
  }
  const a = new Uint32Array(nb);
  const b = new Uint32Array(nb);
  for (let k = 0; k < nb; k++) {
    a[k] = dv.getUint32(at, true);
    b[k] = dv.getUint32(at + 4, true);
    at += 8;
  }
  return { particles: np, bonds: nb, particleSize, x, y, material, a, b, bbox: [xmin, ymin, xmax, ymax] };
}

/**
 * Keyframe, or a delta applied to `base` (the frame at its base step):
 * {step, timeS, damage: Uint8Array per bond, disp: Float32Array (ux, uy pairs, mm) | null}.
 */
export function decodeFrame(buf, base = null) {
  const { u8, kind, flags } = header(buf);
  const dv = view(u8);
  const step = Number(dv.getBigUint64(8, true));
  const timeS = dv.getFloat64(16, true);
  let at = 24;
  let damage;
  if (kind === KIND_KEYFRAME) {
    const n = dv.getUint32(at, true);
    at += 4;
    damage = u8.slice(at, at + n);
    at += n;
  } else if (kind === KIND_DELTA) {
    const baseStep = Number(dv.getBigUint64(at, true));
    at += 8;
    if (!base) throw new Error('delta frame without a base frame');
    if (base.step !== baseStep) throw new Error(`delta frame base step ${baseStep} differs from ${base.step}`);
    damage = base.damage.slice();
    const n = dv.getUint32(at, true);
    at += 4;
    for (let i = 0; i < n; i++) {
      const k = dv.getUint32(at, true);
      damage[k] = u8[at + 4];
      at += 5;
    }
  } else {
    throw new Error(`not a damage frame (kind ${kind})`);
  }
  let disp = null;
  if (flags & FLAG_DISPLACEMENTS) {
    const n = dv.getUint32(at, true);
    at += 4;
    disp = new Float32Array(2 * n);
    for (let i = 0; i < 2 * n; i++) {
      disp[i] = dv.getFloat32(at, true);
      at += 4;
    }
  }
  return { step, timeS, damage, disp };
}

/** Counts of intact, softening and broken bonds in a frame. */
export function damageCounts(damage) {
  let intact = 0, soft = 0, broken = 0;
  for (let i = 0; i < damage.length; i++) {
    const q = damage[i];
    if (q === 0) intact++;
    else if (q === 255) broken++;
    else soft++;
  }
  return { intact, soft, broken };
}
