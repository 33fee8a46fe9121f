// What the HUD, the run list and the status line say about a run: each scenario's own figures.
// A beam is read by its peak load and the CMOD at that peak; the lining test by its pad load and
// the order in which its faces cracked; the lining in rock by the in-situ stresses σ_v, σ_h and
// the stresses of its first crack and of failure. The "peak load" of a lining in rock is the top
// face's reaction over metres of rock (10⁵ kN or more): it means nothing there, so it is not shown.

import { fmt } from './charts.js';

/** The last curve value of `col` at or before `step` (null before the first point). */
export function valueAt(run, col, step) {
  const xs = run.data[col], st = run.data.step;
  if (!xs || !st || !st.length) return null;
  if (step == null) return xs[xs.length - 1];
  let lo = 0, hi = st.length - 1;
  if (st[0] > step) return null;
  while (lo < hi) { const m = (lo + hi + 1) >> 1; if (st[m] <= step) lo = m; else hi = m - 1; }
  return xs[lo];
}

const num = (v, unit) => (v == null || !Number.isFinite(v) ? '–' : `${fmt(v)} ${unit}`);

/** The crack events up to `step` (all of them for null), in the order they happened. */
function cracksUpTo(summary, step) {
  const seq = (summary && summary.crack_sequence) || [];
  return seq.filter((e) => step == null || e.step <= step);
}

/** "top → bottom", or '' before the first crack. */
const sequence = (events) => events.map((e) => e.location).join(' → ');

/**
 * The HUD's scenario lines (HTML) for `run` at `step` (the shown frame; null: the latest).
 * Values that follow the shown moment (the load or stresses now, the cracks so far) are read
 * off the curve and the crack sequence at that step; the peak and the failure are the run's.
 * `ctx.gradeStrengthMPa`: the run's grade's σt, for the uniaxial test's note on its strength.
 */
export function hudLines(run, step, ctx = {}) {
  const s = run.summary || {};
  switch (run.kind) {
    case 'three_point_bending':
      return [
        `load ${num(valueAt(run, 'load_kN', step), 'kN')} · CMOD ${num(valueAt(run, 'cmod_mm', step), 'mm')}`,
        `peak load ${num(s.peak_load_kN, 'kN')} · CMOD at peak ${num(s.cmod_at_peak_mm, 'mm')}`,
      ];
    case 'lining_test': {
      const cracks = cracksUpTo(s, step);
      return [
        `pad load ${num(valueAt(run, 'load_kN', step), 'kN')} · peak ${num(s.peak_load_kN, 'kN')}`,
        `pad stress ${num(valueAt(run, 'stress_MPa', step), 'MPa')}`,
        `cracks ${cracks.length ? cracks.map((e) => `${e.location} ${num(e.stress_MPa, 'MPa')}`).join(' → ') : 'none yet'}`,
      ];
    }
    case 'lining_in_rock': {
      const cracks = cracksUpTo(s, step);
      return [
        `σ_v ${num(valueAt(run, 'sigma_v_MPa', step), 'MPa')} · σ_h ${num(valueAt(run, 'sigma_h_MPa', step), 'MPa')}`,
        `first crack at σ_v ${num(s.first_crack_stress_MPa, 'MPa')}`,
        // Four cracks through half the thickness: what moves least with D (docs/model.md).
        `four hinges (half-depth cracks) at σ_v ${num(s.hinge_stress_MPa, 'MPa')}`,
        `failure at σ_v ${num(s.failure_stress_MPa, 'MPa')}`,
        `cracks ${cracks.length ? sequence(cracks) : 'none yet'}`,
      ];
    }
    case 'uniaxial': {
      const notched = run.request && run.request.scenario && run.request.scenario.notch_depth_mm > 0;
      return [
        `stress ${num(valueAt(run, 'stress_MPa', step), 'MPa')}${notched ? ' (over the ligament)' : ''} · peak load ${num(s.peak_load_kN, 'kN')}`,
        ...(s.tensile_strength_MPa != null
          ? [`σt ${num(s.tensile_strength_MPa, 'MPa')}${s.E_GPa != null ? ` · E ${num(s.E_GPa, 'GPa')}` : ''}`]
          : []),
        ...(s.compressive_strength_MPa != null ? [`fc ${num(s.compressive_strength_MPa, 'MPa')}`] : []),
        ...strengthNote(run, ctx.gradeStrengthMPa),
      ];
    }
    default:
      return [`peak load ${num(s.peak_load_kN, 'kN')}`];
  }
}

/** Why the uniaxial block's tensile strength is not the grade's σt: the quasi-brittle bond's
 *  peak is at ϑ σt (the law's ϑ), and the notched prism's strength follows it (C20, D = 5 mm:
 *  1.02 / 1.00 / 0.95 × ϑσt at ϑ = 1 / 1.5 / 2; docs/model.md). */
function strengthNote(run, gradeMPa) {
  const s = run.summary || {};
  const law = (run.request && run.request.law) || {};
  if (s.tensile_strength_MPa == null || gradeMPa == null || (law.kind && law.kind !== 'quasi_brittle')) return [];
  const theta = law.theta ?? 1.5;
  return [`the grade's σt is ${num(gradeMPa, 'MPa')}; the bonds peak at ϑσt = ${fmt(theta)} × ${fmt(gradeMPa)} = ${num(theta * gradeMPa, 'MPa')} (the law's ϑ), and the lattice's strength follows ϑσt`];
}

/** A short line for the run list and the status line: the run's result in its scenario's terms. */
export function headline(run) {
  const s = run.summary || {};
  switch (run.kind) {
    case 'three_point_bending':
      return `peak ${num(s.peak_load_kN, 'kN')} · CMOD ${num(s.cmod_at_peak_mm, 'mm')}`;
    case 'lining_test': {
      const seq = sequence(cracksUpTo(s, null));
      return `peak ${num(s.peak_load_kN, 'kN')}${seq ? ` · ${seq}` : ''}`;
    }
    case 'lining_in_rock':
      return `first crack ${num(s.first_crack_stress_MPa, 'MPa')} · failure ${num(s.failure_stress_MPa, 'MPa')}`;
    case 'uniaxial':
      return s.tensile_strength_MPa != null ? `σt ${num(s.tensile_strength_MPa, 'MPa')}` : `peak ${num(s.peak_load_kN, 'kN')}`;
    default:
      return `peak ${num(s.peak_load_kN, 'kN')}`;
  }
}
