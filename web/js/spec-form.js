// The spec form: the controls' state (`ui`), the scenarios the page offers, and the mapping
// between the controls and a JSON spec. No DOM here: the page (app.js) draws the controls from
// `ui` and calls these when they move.

export const GRADES = ['C20', 'C40', 'C60', 'C80', 'C100'];

/** Per scenario: particle-size range (mm), default size and rate, share of the bounding box that
 *  is specimen, and the scenario fields the page sets beyond the core's defaults (`scenario`).
 *  What a run costs is in estimate.js (COST). */
export const SCN = {
  three_point_bending: { name: 'Three-point bending', d: [2.5, 20], dDefault: 10, grade: 'C20', rate: 1, fill: 0.99, plane: 'stress', thickness: 100 },
  lining_test: { name: 'Lining load test', d: [10, 100], dDefault: 100, grade: 'C60', rate: 5, fill: 0.149, plane: 'strain', thickness: 1000 },
  lining_in_rock: { name: 'Lining in rock', d: [30, 100], dDefault: 100, grade: 'C60', rate: 5, fill: 0.41, plane: 'strain', thickness: 1000 },
  // A notched prism: an un-notched block cracks along a loaded face (the rows next to a face are
  // the lattice's weakest), so its strength is not the material's. The 10 mm notches put the
  // crack at mid-height at every D the page offers (at D = 25 mm they are too shallow to).
  uniaxial: { name: 'Uniaxial test', d: [2, 10], dDefault: 5, grade: 'C20', rate: 10, fill: 1, plane: 'stress', thickness: 100, scenario: { notch_depth_mm: 10 } },
};

/** A scenario's base spec: its kind and the fields the page sets for it. */
export function scenarioBase(kind) {
  return { kind, ...((SCN[kind] && SCN[kind].scenario) || {}) };
}

/** The controls' state. */
export const ui = {
  kind: 'three_point_bending',
  grade: 0,
  law: 'quasi_brittle',
  theta: 1.5,
  xi: 0.5,
  uult: 6,
  d: 10,
  weibull: 0,
  /** Static increments: true / false when the user chose, null for the scenario's default. */
  statics: null,
  /** The user moved the grade slider: a scenario switch keeps the grade. */
  gradeChosen: false,
  seed: 1,
  /** 'regular' (the paper's triangular lattice) or 'irregular' (random nodes, Delaunay bonds). */
  lattice: 'regular',
  lambda: 1,
  rate: 1,
  where: 'browser',
};

/** The spec the controls make, on top of `base` (the spec they were set from). */
export function buildSpec(base) {
  const s = JSON.parse(JSON.stringify(base));
  const c = SCN[ui.kind];
  if (!s.scenario || s.scenario.kind !== ui.kind) s.scenario = scenarioBase(ui.kind);
  s.scenario.load_velocity_mm_s = round(ui.rate, 4);
  if (ui.kind === 'lining_in_rock') s.scenario.lambda = ui.lambda;
  else delete s.scenario.lambda;
  s.material = { ...(s.material || {}), grade: GRADES[ui.grade] };
  s.particle_size_mm = ui.d;
  if (ui.law === 'brittle') {
    s.law = { ...(s.law && s.law.kind === 'brittle' ? s.law : {}), kind: 'brittle', u_ultimate_mm: round(ui.uult * 1e-4, 8) };
  } else {
    s.law = { ...(s.law && s.law.kind === 'quasi_brittle' ? s.law : {}), kind: 'quasi_brittle', theta: ui.theta, xi: ui.xi };
  }
  s.heterogeneity = { ...(s.heterogeneity || {}) };
  if (ui.weibull > 0) s.heterogeneity.weibull_m = ui.weibull; else delete s.heterogeneity.weibull_m;
  if (!Object.keys(s.heterogeneity).length) delete s.heterogeneity;
  s.seed = ui.seed;
  // The irregular lattice where the core runs it (the uniaxial test and the beam, the quasi-brittle law, a
  // homogeneous material); elsewhere the regular one, whatever the radio says.
  if (ui.lattice === 'irregular' && irregularAllowed()) {
    s.lattice = { ...(s.lattice || {}), kind: 'irregular' };
    if (s.heterogeneity) delete s.heterogeneity.weibull_m;
    if (s.heterogeneity && !Object.keys(s.heterogeneity).length) delete s.heterogeneity;
  } else if (s.lattice) {
    delete s.lattice.kind;
    delete s.lattice.min_distance_ratio;
    if (!Object.keys(s.lattice).length) delete s.lattice;
  }
  // Static loading (no time steps, each increment solved to equilibrium). Left out, the core picks
  // the scenario's fastest control (static for the beams, the tension block and the lining test
  // with the quasi-brittle law): the checkbox shows what the run gets.
  const loading = { ...(s.loading || {}) };
  if (ui.statics === true && staticAllowed()) loading.control = 'static';
  else if (ui.statics === false && staticAllowed()) { if (loading.control !== 'constant') loading.control = 'adaptive'; }
  else if (loading.control === 'static' || loading.control === 'adaptive') delete loading.control;
  if (Object.keys(loading).length) s.loading = loading; else delete s.loading;
  void c;
  return s;
}

export function round(v, n) { const k = 10 ** n; return Math.round(v * k) / k; }

/** The controls set from a spec (fields they do not show stay in the caller's base spec). */
export function specToUi(s) {
  const k = s.scenario && s.scenario.kind;
  if (SCN[k]) ui.kind = k;
  const c = SCN[ui.kind];
  const g = s.material && s.material.grade ? GRADES.indexOf(s.material.grade) : 0;
  ui.grade = g >= 0 ? g : 0;
  if (s.law && s.law.kind === 'brittle') {
    ui.law = 'brittle';
    if (s.law.u_ultimate_mm) ui.uult = s.law.u_ultimate_mm * 1e4;
  } else {
    ui.law = 'quasi_brittle';
    if (s.law && s.law.theta) ui.theta = s.law.theta;
    if (s.law && s.law.xi) ui.xi = s.law.xi;
  }
  ui.d = s.particle_size_mm || c.dDefault;
  ui.weibull = (s.heterogeneity && s.heterogeneity.weibull_m) || 0;
  ui.seed = s.seed ?? 1;
  ui.lattice = s.lattice && s.lattice.kind === 'irregular' ? 'irregular' : 'regular';
  ui.lambda = (s.scenario && s.scenario.lambda) || 1;
  ui.rate = (s.scenario && s.scenario.load_velocity_mm_s) || c.rate;
  const ctl = s.loading && s.loading.control;
  ui.statics = ctl === 'static' ? true : ctl ? false : null;
}

/** The page offers static increments where they are the fast path; the lining in rock's whole
 * block is iterated at every increment (minutes), so it stays explicit here. */
export const staticAllowed = () => ui.kind !== 'lining_in_rock' && !irregularOn();

/** What the core runs on the irregular lattice so far (src/spec/mod.rs, `check_irregular`). */
export const irregularAllowed = () => (ui.kind === 'uniaxial' || ui.kind === 'three_point_bending') && ui.law === 'quasi_brittle';
/** The run is on the irregular lattice. */
export const irregularOn = () => ui.lattice === 'irregular' && irregularAllowed();

/** The particle-size slider (0–1000) on a log scale over the scenario's range. */
export const dToSlider = (d) => { const [a, b] = SCN[ui.kind].d; return Math.round(1000 * Math.log(d / a) / Math.log(b / a)); };
export const sliderToD = (v) => { const [a, b] = SCN[ui.kind].d; const d = a * (b / a) ** (v / 1000); return d < 10 ? round(d, 1) : Math.round(d); };
