// The simulation in a module Web Worker: the page stays smooth while the core computes.
//
// Page → worker: {type: 'load', spec} | {type: 'play'} | {type: 'pause'} | {type: 'step', steps}
//                | {type: 'calibrate', id}
// Worker → page: 'ready' | 'speed' {rate, id} | 'loaded' {lattice, columns, markers, materials, spec, bonds}
//                | 'error' {message, fields}
//                | 'tick' {frame, points, recorded[], steps, progress, running, rate, summary?}
//                | 'done' {summary}

import init, { Lab } from '../pkg/dlsm_wasm.js';

let lab = null;
let playing = false;
let batch = 200;               // steps per batch, adapted to about 20 ms of work
let stepsToGo = 0;             // single-step requests while paused
let lastTickAt = 0;
let lastSummaryAt = 0;
let runStart = 0;
let computeMs = 0;             // time spent stepping (for the throughput figure)
let stepsDone = 0;
let loopScheduled = false;

/** The calibration run: a small beam (1 667 bonds) stepped at a constant rate, five windows of
 *  60 ms, the median window's speed of the explicit step in this browser as it is now
 *  (bond-steps per second). The page asks for it after each lattice it draws (0.3 s), so that
 *  the estimate beside D (estimate.js: this speed times the scenario's measured cost) follows
 *  the machine's load. */
const CALIBRATION_SPEC = {
  scenario: { kind: 'three_point_bending' },
  particle_size_mm: 10,
  law: { kind: 'brittle' },
  loading: { control: 'constant' },
};

function calibrate() {
  let l;
  try {
    l = new Lab(JSON.stringify(CALIBRATION_SPEC));
    l.step(0);
    l.step(300); // compiled and warm
    const rates = [];
    for (let w = 0; w < 5 && l.running(); w++) {
      let steps = 0, dt = 0;
      const t0 = performance.now();
      while (dt < 60 && l.running()) {
        steps += l.step(300);
        dt = performance.now() - t0;
      }
      rates.push((steps * l.bonds()) / (dt / 1000));
    }
    rates.sort((a, b) => a - b);
    return rates.length ? rates[rates.length >> 1] : 0;
  } catch (_) {
    return 0; // no figure: the page keeps its last one
  } finally {
    if (l) l.free();
  }
}

const ready = init().then(() => postMessage({ type: 'ready' }));

function post(msg, transfer = []) {
  postMessage(msg, transfer);
}

function tick(force) {
  const now = performance.now();
  if (!force && now - lastTickAt < 40) return;
  lastTickAt = now;
  const frame = lab.frame();
  const points = lab.new_points();
  const recorded = [];
  for (;;) {
    const f = lab.next_recorded_frame();
    if (!f) break;
    recorded.push(f.buffer);
  }
  let summary = null;
  if (force || now - lastSummaryAt > 500) {
    lastSummaryAt = now;
    summary = JSON.parse(lab.summary());
  }
  const rate = computeMs > 0 ? (stepsDone * lab.bonds()) / (computeMs / 1000) : 0;
  post({
    type: 'tick',
    frame: frame.buffer,
    points: points.buffer,
    recorded,
    steps: lab.steps(),
    progress: lab.progress(),
    running: lab.running(),
    rate,
    summary,
  }, [frame.buffer, points.buffer, ...recorded]);
}

function loop() {
  loopScheduled = false;
  if (!lab) return;
  const want = playing ? Infinity : stepsToGo;
  if (want > 0 && lab.running()) {
    const t0 = performance.now();
    const n = Math.min(batch, want);
    const taken = lab.step(n);
    const dt = performance.now() - t0;
    computeMs += dt;
    stepsDone += taken;
    if (!playing) stepsToGo -= taken;
    // Adapt the batch to about 20 ms so that messages (pause, reset) are answered promptly.
    if (dt > 0) batch = Math.max(10, Math.min(200000, Math.round(batch * Math.min(2, Math.max(0.5, 20 / dt)))));
    if (!lab.running()) {
      tick(true);
      const summary = JSON.parse(lab.summary());
      summary.wall_seconds = (performance.now() - runStart) / 1000;
      summary.compute_seconds = computeMs / 1000;
      post({ type: 'done', summary });
      playing = false;
      return;
    }
    tick(stepsToGo <= 0 && !playing);
    schedule();
  }
}

// The next batch through a message to ourselves, not setTimeout(0): chained timeouts are clamped
// to 4 ms after five levels, which on 20 ms batches was a sixth of a run's time. A message is
// queued behind the page's own (pause, reset), so those are still answered between batches.
const wake = new MessageChannel();
wake.port1.onmessage = loop;

function schedule() {
  if (!loopScheduled) {
    loopScheduled = true;
    wake.port2.postMessage(0);
  }
}

onmessage = async (e) => {
  const m = e.data;
  await ready;
  try {
    switch (m.type) {
      case 'load': {
        playing = false;
        stepsToGo = 0;
        if (lab) lab.free();
        lab = null;
        let l;
        try {
          l = new Lab(JSON.stringify(m.spec));
        } catch (err) {
          let fields = [];
          try { fields = JSON.parse(err.fields || '{"errors":[]}').errors; } catch (_) { /* none */ }
          post({ type: 'error', message: String(err.message || err), fields });
          return;
        }
        lab = l;
        batch = 200;
        computeMs = 0;
        stepsDone = 0;
        runStart = performance.now();
        lab.step(0); // records the first point and frame
        const lattice = lab.lattice();
        post({
          type: 'loaded',
          lattice: lattice.buffer,
          columns: JSON.parse(lab.columns()),
          markers: JSON.parse(lab.markers()),
          materials: JSON.parse(lab.materials()),
          spec: JSON.parse(lab.filled_spec()),
          bonds: lab.bonds(),
        }, [lattice.buffer]);
        tick(true);
        break;
      }
      case 'calibrate':
        // Asked for by the page once it has drawn a new lattice (the main thread idle), never
        // during a run (it would hold the run up and share its time).
        if (!playing) post({ type: 'speed', rate: calibrate(), id: m.id });
        break;
      case 'play':
        if (!lab) return;
        if (!playing && stepsDone === 0) runStart = performance.now();
        playing = true;
        schedule();
        break;
      case 'pause':
        playing = false;
        if (lab) tick(true);
        break;
      case 'step':
        if (!lab) return;
        playing = false;
        stepsToGo = m.steps || 500;
        schedule();
        break;
      default:
        break;
    }
  } catch (err) {
    post({ type: 'error', message: String(err && err.message || err), fields: [] });
  }
};
