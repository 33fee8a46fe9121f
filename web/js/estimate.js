// How long a spec takes in this browser: the figure beside D, and what a lesson uses to decide
// whether a case must be coarsened to stay short. No DOM here.

import { SCN } from './spec-form.js';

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

/**
 * The run time of `spec` in this browser, seconds, with the particles and bonds it was estimated
 * from. `chk` is the core's check_spec answer for it (sites, control), `measuredRate` this
 * browser's explicit speed (bond-steps per second, learnt from its runs).
 */
export function estimateRun(spec, chk, measuredRate) {
  const kind = spec.scenario.kind, c = SCN[kind];
  const particles = Math.round(estimateParticles(spec) || chk.sites * c.fill);
  const bonds = 3 * particles;
  let learnt = 0;
  try { learnt = Number(localStorage.getItem(`dlsm.steps.${kind}`)); } catch (_) { /* no storage */ }
  const steps = (learnt || c.stepsRef) * (c.dRef / spec.particle_size_mm);
  // Static increments, measured in WebAssembly under Node.js (web/test/run-node.mjs, process
  // start included), against this page's own bond estimate (3 × the particles above): the C20
  // beam 0.9 s at D = 10 mm (1 918 estimated bonds), 2.5 s at D = 5 mm (7 300; its damage zone
  // keeps the cost nearly linear); the C60 lining test 1.0 s at D = 100 mm (1 860), 17.4 s at
  // D = 50 mm (7 443: more increments and iterations as the ring gets finer); the uniaxial block
  // (no zone) 6.7 s at D = 5 mm (2 973).
  const [refBonds, refSecs, power] = c.staticRef || [1, 0, 1];
  const seconds = chk.control === 'static' ? refSecs * (bonds / refBonds) ** power : (steps * bonds) / measuredRate;
  return { seconds, particles, bonds };
}

/** "0.4 s", "12 s", "3 min". */
export function formatSeconds(secs) {
  return secs < 10 ? `${Math.max(0.1, secs).toFixed(1)} s` : secs < 90 ? `${Math.round(secs)} s` : `${Math.round(secs / 60)} min`;
}
