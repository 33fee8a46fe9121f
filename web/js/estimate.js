// How long a spec takes in this browser: the figure beside D, and what a lesson uses to decide
// whether a case must be coarsened to stay short. No DOM here.
//
// The estimate is the scenario's cost, measured in this page in units of one bond-step of a small
// beam's explicit step, over this browser's speed now in those units (bond-steps per second of the
// worker's calibration run; app.js's noteSpeed: the median of the last five readings, each a
// calibration run after a lattice the page draws or a finished run's cost here over its time):
//  - explicit runs: the steps the run takes at D (steps are the same in WASM and natively) times
//    the cost of one step at the lattice's size, the page's own overhead included (the ticks the
//    worker sends between batches: the run's wall time is 1.01–1.02 times its stepping time);
//  - static runs: the whole run's cost at the lattice's size (increments and iterations do not
//    follow a simple rule in D: more increments and iterations as the ring gets finer).
// Between the measured sizes the figures are interpolated on log–log axes, beyond them extended
// along the nearest segment.

import { SCN } from './spec-form.js';

/** Seconds from Play to the finished run on the page beyond what the worker computes (the last
 *  tick, the summary, the charts): 0.2–0.6 s in the runs below. */
const PAGE_LATENCY_S = 0.3;
/** Wall time over stepping time of an explicit run in the worker (its ticks between batches):
 *  1.01–1.02 in the runs of 2026-12-21 below (1.21–1.25 while the worker's batches were chained
 *  by setTimeout, which clamps to 4 ms). */
const PAGE_EXPLICIT_OVERHEAD = 1.03;

/**
 * Measured in headless Chromium (the page at fef0d70 with the calibration run of
 * worker.js, the browser of `scripts/test-web.sh`, on a 2-core machine shared with other work,
 * 2026-12-21): each scenario's default spec as the page offers it, at the sizes named, from Play
 * to done, in two passes some minutes apart. A cost is (seconds − PAGE_LATENCY_S) × S, where S is the median
 * calibration speed of its pass (1.6 and 2.5 × 10⁷ bond-steps/s: the machine's load changed);
 * where both passes ran a size, the geometric mean of the two (they differ by up to 1.6×: how
 * much a run and the calibration are slowed by the machine's other work differs). Bonds are the
 * page's own estimate (3 × estimateParticles) of the default geometry.
 *  - `steps`: [D mm, steps] of the explicit run (its default, adaptive control), exact counts
 *    (the same in WASM and natively);
 *  - `perStep`: [bonds, cost of one explicit step in bond-steps, the page's overhead included];
 *  - `static`: [bonds, 10⁶ bond-steps for the whole static run].
 * Where a scenario has no measured explicit cost (the beam and the lining test run static
 * increments by default), one step costs its bonds times PAGE_EXPLICIT_OVERHEAD, and the steps
 * grow as 1/D from the one count known.
 */
export const COST = {
  three_point_bending: {
    // 220 000 steps at D = 10 mm (constant-rate C20 beam to CMOD 0.3 mm; docs/performance.md).
    steps: [[10, 220000]],
    // D = 5 mm (both passes), 3.5 mm (the first). D = 10 mm from the browser test's own runs
    // of it (2026-12-21, fee72f0 and later: 1.4–1.5 s at ~2 × 10⁷ bond-steps/s, 2.1 s at
    // 1.9 × 10⁷ on a busier machine, 23–34 × 10⁶ bond-steps): the two passes' 14.2 had put the
    // estimate at 0.48–0.65 of the time there.
    static: [[1917, 28.0], [7290, 58.2], [14646, 108.5]],
  },
  lining_test: {
    // 400 000 steps at D = 50 mm (adaptive, to half the peak load).
    steps: [[50, 400000]],
    // D = 100, 70 mm (both passes), 50 mm (the first).
    static: [[1860, 16.5], [3798, 78.2], [7443, 416]],
  },
  lining_in_rock: {
    // The exterior boundary's disc, λ = 1, the default adaptive control (kinetic energy under
    // 1e-4 of the strain energy), from the elastic start at 0.97 of the first bond's limit in its
    // quasi-static motion, stopped 3% past failure (`dlsm run`, the same counts as WebAssembly;
    // counted on 2026-12-21). The counts are not smooth in D: the fourth through-crack that ends
    // the run forms at stresses that jump with the lattice (at 95 mm 1.9× the count at 100 mm),
    // so they are kept every 5–10 mm.
    steps: [[50, 20030], [60, 15990], [70, 11760], [80, 6890], [85, 9900], [90, 5340], [95, 8640], [100, 4430]],
    // D = 100 mm: three passes in the page (2026-12-21: 24 100, 27 100 and 16 000, the
    // calibration reading 4.4, 4.8 and 2.3 × 10⁷ bond-steps/s: on a slow machine the small
    // calibration beam slows more than the ring), their geometric mean. 90 and 80 mm scaled
    // from it by the native one-thread step times (1.05 and 1.21 × D = 100 mm's): the page's
    // passes there scattered by 1.5× with the machine's load. A ring's step grows more slowly
    // than its bonds: part of it is per row.
    perStep: [[9480, 22000], [11703, 23100], [14811, 26600]],
  },
  uniaxial: {
    // The notched C20 prism in tension as the page offers it (10 mm notches), at its default
    // constant 10 mm/s to the strain stop (`dlsm run`, the same counts as WebAssembly; counted
    // on 2026-12-21).
    steps: [[2, 19900], [2.5, 16410], [3.5, 11930], [5, 8620], [6.5, 6620], [8, 5660], [10, 5220]],
    // Measured on the un-notched block at D = 10, 5 mm (both passes), 3.5 mm (the first): what a
    // step costs depends on the bonds, not on the notches. Times 0.7: the notched prism at D = 5
    // and 3.5 mm in the page after the worker's batches stopped waiting on setTimeout's 4 ms
    // (2026-12-21, four and two passes: 0.60 and 0.81 of these costs).
    perStep: [[795, 1800], [2973, 4390], [5943, 6230]],
    // Static increments (the page's checkbox; not measured in the browser): the notched prism's
    // native one-thread times at D = 10, 5, 2 mm (0.20, 0.23, 8.5 s for 63, 86, 457 increments)
    // in the beam's units, scaled by the D = 5 mm beam's (0.80 s natively for its 58.2).
    static: [[795, 14.5], [2973, 17], [17824, 615]],
  },

};

/** y at x on the log–log polyline through `points` ([x, y], any order), extended beyond its ends
 *  along the end segments; a single point is extended with slope `power`. */
export function logLog(points, x, power = 1) {
  const p = [...points].sort((a, b) => a[0] - b[0]);
  if (p.length === 1) return p[0][1] * (x / p[0][0]) ** power;
  let i = 0;
  while (i < p.length - 2 && x > p[i + 1][0]) i++;
  const [x0, y0] = p[i], [x1, y1] = p[i + 1];
  const slope = Math.log(y1 / y0) / Math.log(x1 / x0);
  return y0 * (x / x0) ** slope;
}

/** Particles of the specimen from its geometry (scenario defaults as in src/spec/scenario.rs). */
export function estimateParticles(spec) {
  const s = spec.scenario, D = spec.particle_size_mm, row = D * Math.sqrt(3) / 2;
  const rect = (w, h) => (w / D + 1) * (h / row + 1);
  const area = (a) => a / (D * row);
  switch (s.kind) {
    case 'three_point_bending': {
      const L = s.length_mm ?? 500, H = s.depth_mm ?? 100, n = s.notch_depth_mm ?? 40, nw = s.notch_width_mm ?? 2;
      return rect(L, H) - (n / row) * Math.max(0, nw / D);
    }
    case 'uniaxial': return rect(s.width_mm ?? 100, s.height_mm ?? 200);
    case 'lining_test': {
      const ri = s.inner_radius_mm ?? 2700, t = s.lining_thickness_mm ?? 300;
      return area(Math.PI * ((ri + t) ** 2 - ri ** 2));
    }
    case 'lining_in_rock': {
      const ri = s.inner_radius_mm ?? 2700, b = s.block_size_mm ?? 15000;
      // The exterior boundary (the default) models a disc: the lining and rock_annulus_mm of rock.
      if ((s.boundary ?? 'exterior') === 'exterior') {
        const rb = ri + (s.lining_thickness_mm ?? 300) + (s.rock_annulus_mm ?? 1000);
        return area(Math.PI * (rb * rb - ri * ri));
      }
      return rect(b, b) - area(Math.PI * ri * ri);
    }
    default: return 0;
  }
}

/** Explicit steps on the irregular lattice over the regular one's for the same specimen: its
 *  stable time step is smaller (its shortest bonds and lightest nodes). The notched C20 prism at
 *  D = 5 mm to the strain stop: 10 960–11 110 steps on seeds 1–2 against 8 620 (tests/irregular_run.rs,
 *  2026-12-22). A step costs about what the regular lattice's does at these sizes (natively,
 *  one thread, 2 600 bonds: 2.4–3.5 against 1.9–2.4 × 10⁷ bond-steps/s, the machine shared). */
const IRREGULAR_STEPS = 1.28;

/** The explicit steps `spec` takes by the count model (without what this browser learnt). */
export function modelSteps(spec) {
  const irregular = spec.lattice && spec.lattice.kind === 'irregular' ? IRREGULAR_STEPS : 1;
  return irregular * logLog(COST[spec.scenario.kind].steps, spec.particle_size_mm, -1);
}

/** What a run of `spec` under `control` costs (bond-steps of the calibration run): `steps` the
 *  explicit steps it takes (the count model's where not known yet). */
export function runCost(spec, control, steps, chk) {
  const kind = spec.scenario.kind, m = COST[kind];
  const particles = Math.round(estimateParticles(spec) || (chk ? chk.sites * SCN[kind].fill : 0));
  const bonds = 3 * particles;
  if (control === 'static') return { cost: m.static ? logLog(m.static, bonds, m.staticPower) * 1e6 : 0, particles, bonds };
  const perStep = m.perStep ? logLog(m.perStep, bonds) : bonds * PAGE_EXPLICIT_OVERHEAD;
  return { cost: steps * perStep, particles, bonds };
}

/**
 * The run time of `spec` in this browser, seconds, with the particles, bonds and (explicit) steps
 * it was estimated from. `chk` is the core's check_spec answer for it (sites, control),
 * `measuredRate` this browser's speed (bond-steps per second of the calibration run).
 */
export function estimateRun(spec, chk, measuredRate) {
  const kind = spec.scenario.kind;
  let steps = null;
  if (chk.control !== 'static') {
    // A finished run of this scenario in this browser corrects the count (its steps over the
    // model's at its D: another grade or law takes another number of steps).
    let learnt = 1;
    try { learnt = Number(localStorage.getItem(`dlsm.stepsRatio.${kind}`)) || 1; } catch (_) { /* no storage */ }
    steps = modelSteps(spec) * learnt;
  }
  const { cost, particles, bonds } = runCost(spec, chk.control, steps, chk);
  return { seconds: PAGE_LATENCY_S + cost / measuredRate, particles, bonds, steps };
}

/** "0.4 s", "12 s", "3 min". */
export function formatSeconds(secs) {
  return secs < 10 ? `${Math.max(0.1, secs).toFixed(1)} s` : secs < 90 ? `${Math.round(secs)} s` : `${Math.round(secs / 60)} min`;
}
