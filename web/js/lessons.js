// Lessons: the paper's studies one click away, for a class. Each lesson runs the validation
// suite's own specs (validation/quick/<study>/*.json, copied to web/lessons/ by
// scripts/build-web.sh, never kept twice), one case after the other in the page's worker, overlays
// their curves and puts the paper's number beside the lab's.
//
// What a lesson changes in a spec, and says so on the page:
//  - the control: `loading.control` is dropped, so each case gets the core's fastest control for
//    it (static increments for the quasi-brittle beams and the lining test, adaptive otherwise;
//    the validation runs them at a constant rate, which takes longer for the same curve);
//  - the particle size, where the lesson as the validation has it would take longer than
//    LESSON_BUDGET_S in this browser (the page's own estimate): every case of the lesson is made
//    coarser by the same factor, so that the cases stay comparable (except where D is what the
//    lesson varies);
//  - the cases: a subset where the study has many (one seed of the Weibull ensembles).
//
// The paper's numbers are the paper's where it prints them (Table 4's u′, δ₁, δ₂; the lining in
// granite's stresses, Figs. 16–17), else the trend it shows, said as a trend.

import { SCN } from './spec-form.js';
import { fmt } from './charts.js';

const $ = (id) => document.getElementById(id);

/** A lesson as the validation has it should end in about this many seconds in this browser. */
export const LESSON_BUDGET_S = 40;

const peak = (s) => `peak ${fmt(s.peak_load_kN)} kN`;
const peakCmod = (s) => `${peak(s)}, CMOD ${fmt(s.cmod_at_peak_mm)} mm`;
const order = (s) => (s.crack_sequence || []).map((e) => e.location).join(' → ');

export const LESSONS = [
  {
    id: 'brittle-quasi-brittle',
    title: 'Brittle against quasi-brittle (Figs. 7 and 12)',
    about: 'The same C20 notched beam with the two bond laws: a bond that snaps at its peak, and one that softens.',
    cases: [
      { file: 'quick/4-brittle/brittle_u6e-4.json', label: 'brittle, u′ₙ = 6×10⁻⁴ mm',
        paper: 'straight to the peak, then a sudden drop (Fig. 7)', lab: peakCmod,
        look: 'The curve is a straight line until the first bond breaks, and the load falls at once.' },
      { file: 'quick/7-grades/quasi_brittle_C20.json', label: 'quasi-brittle, ϑ 1.5, ξ 0.5',
        paper: 'curved before the peak, long softening tail (Fig. 12)', lab: peakCmod,
        look: 'The curve bends before its peak and the load comes down slowly: the crack zone still carries load.' },
    ],
  },
  {
    id: 'grades',
    title: 'Concrete grades C20–C100 (Figs. 12–13)',
    about: 'Five grades of Table 1, the same beam and the same calibrated law (ϑ = 1.5, ξ = 0.5).',
    cases: ['C20', 'C40', 'C60', 'C80', 'C100'].map((g) => ({
      file: `quick/7-grades/quasi_brittle_${g}.json`, label: g,
      // The paper's experimental peaks were in a figure that is missing (docs/validation/report.md).
      paper: 'trend: peak rises with grade', lab: peakCmod,
      look: g === 'C20' ? 'The weakest grade: the lowest peak.' : g === 'C100' ? 'The strongest: the highest and steepest curve, the most sudden drop.' : 'Its peak lies between its neighbours’.',
    })),
  },
  {
    id: 'particle-size',
    title: 'Particle size D (mesh objectivity)',
    about: 'The same C20 quasi-brittle beam on a coarse and a finer lattice: the law is scaled with D so that the answer should not depend on it.',
    keepD: true,
    cases: [
      { file: 'quick/8-particle-size/quasi_brittle_D20.0mm.json', label: 'D = 20 mm',
        paper: 'same peak at every D', lab: (s) => `${peak(s)} · ligament ${fmt(s.lattice_ligament_mm)} mm on the lattice`,
        look: 'Only a few particles across the ligament: the lattice cuts the notch at its bond rows, so this beam carries a deeper ligament than drawn.' },
      { file: 'quick/8-particle-size/quasi_brittle_D10.0mm.json', label: 'D = 10 mm',
        paper: 'same peak at every D', lab: (s) => `${peak(s)} · ligament ${fmt(s.lattice_ligament_mm)} mm on the lattice`,
        look: 'Compare the peaks after the ligaments: the peak goes roughly with the ligament’s square.' },
    ],
  },
  {
    id: 'weibull',
    title: 'Heterogeneity: Weibull m (Fig. 11)',
    about: 'Each bond’s strength scaled by a Weibull draw of shape m: small m is a very uneven concrete.',
    subset: 'One beam (seed 1) of the validation’s 12 per m: a single beam scatters by 10–20 % at small m, so the trend shows in the ensemble means (dlsm validate), not always in one seed.',
    cases: [
      { file: 'quick/6-weibull/quasi_brittle_weibull_m02.0_seed01.json', label: 'm = 2',
        paper: 'lowest mean peak, widest scatter', lab: peak, look: 'Weak bonds everywhere: the crack starts early and wanders.' },
      { file: 'quick/6-weibull/quasi_brittle_weibull_m04.0_seed01.json', label: 'm = 4',
        paper: 'mean peak rises with m', lab: peak, look: 'Less scatter in the bonds: a higher, smoother curve.' },
      { file: 'quick/6-weibull/quasi_brittle_weibull_m08.0_seed01.json', label: 'm = 8',
        paper: 'close to the homogeneous beam', lab: peak, look: 'Nearly uniform bonds: nearly the homogeneous curve.' },
      { file: 'quick/6-weibull/quasi_brittle_homogeneous.json', label: 'homogeneous',
        paper: 'the upper bound', lab: peak, look: 'Every bond the same: the crack runs straight up from the notch.' },
    ],
  },
  {
    id: 'lining-test',
    title: 'The lining load test (Fig. 15)',
    about: 'A C60 tunnel lining ring pressed at its crown, held at its invert.',
    cases: [
      { file: 'quick/9-linings/lining_test_C60.json', label: 'C60 ring',
        paper: 'first crack at the crown, then the sides, then the invert',
        lab: (s) => `first crack at the ${(s.crack_sequence && s.crack_sequence[0] && s.crack_sequence[0].location) || '–'}; ${order(s) || 'no crack'}; ${peak(s)}`,
        // With static increments this ring cracks first at the invert, with the validation's
        // constant rate at the crown: the two are loaded almost alike (docs/validation/README.md).
        look: 'Where does the ring crack first: under the pad (top) or over the invert support (bottom)? The two are loaded almost alike, so the order can flip with the control and D; the paper’s is top first.' },
    ],
  },
  {
    id: 'lining-in-rock',
    title: 'The lining in granite at λ = 0.5 / 1 / 2 (Figs. 16–17)',
    about: 'The C60 ring in a 15 m granite block under in-situ stress; λ = σh/σv.',
    subset: 'From validation/full/9-linings (the quick study has λ = 1 only); the same specs, D = 100 mm.',
    keepD: true,
    cases: [
      { file: 'full/9-linings/rock_C60_lambda0.5.json', label: 'λ = 0.5', paper: 'first crack ≈ 30 MPa, failure 51 MPa', lab: rockLab,
        look: 'The vertical stress dominates: the sides crack first.' },
      { file: 'full/9-linings/rock_C60_lambda1.0.json', label: 'λ = 1', paper: 'first crack ≈ 30 MPa, failure 56 MPa', lab: rockLab,
        look: 'Even stress all round: the ring carries the most before its four hinges form.' },
      { file: 'full/9-linings/rock_C60_lambda2.0.json', label: 'λ = 2', paper: 'first crack ≈ 30 MPa, failure 40 MPa', lab: rockLab,
        look: 'The horizontal stress dominates: the crown and invert crack first, and failure comes earliest.' },
    ],
    caveat: 'This lattice cracks the lining at lower stresses than the paper (docs/validation: radial bonds of the inner face stretched by Poisson’s effect); nothing was tuned to the paper’s numbers.',
  },
  {
    id: 'bond-law',
    title: 'The bond law (Fig. 3 and Table 4), no run',
    about: 'The force a bond carries against its stretch: linear up to δ₁u′, softening to β of the peak at δ₂u′, nothing past u′. Computed by the core’s parameter calculator, as the validation does.',
    law: [
      { label: 'C60, D = 50 mm, ϑ 1.5, ξ 0.5', grade: 'C60', d: 50, paper: { u: 0.0664, d1: 0.1122, d2: 0.4451 },
        look: 'Table 4 is reproduced to its printed digits.' },
      { label: 'C100, D = 50 mm, ϑ 1.5, ξ 0.5', grade: 'C100', d: 50, paper: { u: 0.0598, d1: 0.1384, d2: 0.4615 },
        look: 'The stronger grade peaks later (δ₁) but breaks sooner (u′).' },
    ],
  },
];

function rockLab(s) {
  return `first crack ${fmt(s.first_crack_stress_MPa)} MPa · failure ${fmt(s.failure_stress_MPa)} MPa`;
}

const roundD = (d) => (d < 10 ? Math.round(d * 10) / 10 : Math.round(d * 2) / 2);

/** The spec as a lesson runs it: the core's fastest control (see the top of this file). */
export function forBrowser(spec) {
  const s = JSON.parse(JSON.stringify(spec));
  if (s.loading) {
    delete s.loading.control;
    if (!Object.keys(s.loading).length) delete s.loading;
  }
  return s;
}

/**
 * The lesson's cases ready to run: each spec for the browser and, where the lesson would take
 * longer than the budget, all at a coarser D (one factor, within the scenario's range).
 * `estimate(spec)` is the page's {seconds, fits}. Returns {specs, seconds, coarsened: {from, to, seconds} | null}.
 */
export function plan(lesson, specs, estimate) {
  const base = specs.map(forBrowser);
  const total = (list) => list.reduce((t, s) => t + estimate(s).seconds, 0);
  const ok = (list) => total(list) <= LESSON_BUDGET_S && list.every((s) => estimate(s).fits);
  const atMax = (list) => list.every((s) => s.particle_size_mm >= SCN[s.scenario.kind].d[1]);
  let chosen = base, coarsened = null;
  if (!lesson.keepD && !ok(base)) {
    for (let f = 1.25; f < 10; f *= 1.25) {
      const next = base.map((s) => ({ ...s, particle_size_mm: Math.min(SCN[s.scenario.kind].d[1], roundD(s.particle_size_mm * f)) }));
      if (ok(next) || atMax(next)) {
        coarsened = { from: base[0].particle_size_mm, to: next[0].particle_size_mm, seconds: total(base) };
        chosen = next;
        break;
      }
    }
  }
  return { specs: chosen, seconds: total(chosen), coarsened };
}

/**
 * The Lessons menu and panel. `hooks`: runCase(spec, label) → Promise<run> (resolves when the run
 * has ended, rejects when it was refused or interrupted), stop() (pauses the case running),
 * estimate(spec) → {seconds, fits}, params(grade, d) → the calculator's JSON, drawLaw(canvas, p),
 * onStart() (before the first case), formatSeconds(s).
 */
export class Lessons {
  constructor(hooks) {
    this.h = hooks;
    this.index = null;
    this.running = null;
    this.token = 0;
  }

  wire() {
    const sel = $('lesson');
    sel.innerHTML = '<option value="">— choose a lesson —</option>' +
      LESSONS.map((l) => `<option value="${l.id}">${l.title}</option>`).join('');
    sel.addEventListener('change', () => this.describe());
    $('lesson-run').onclick = () => (this.running ? this.stop('stopped') : this.start(sel.value));
    this.describe();
  }

  /** The index of the copied specs (web/lessons/index.json), fetched once. */
  async loadIndex() {
    if (this.index) return this.index;
    const r = await fetch('lessons/index.json', { cache: 'no-store' });
    if (!r.ok) throw new Error('the lessons’ specs are not on this server (scripts/build-web.sh copies them to web/lessons/)');
    this.index = (await r.json()).studies;
    return this.index;
  }

  describe() {
    const l = LESSONS.find((x) => x.id === $('lesson').value);
    $('lesson-run').disabled = !l;
    $('lesson-about').textContent = l ? l.about : 'The paper’s studies, one click away: the validation’s own specs, run here one after the other.';
  }

  setState(state, text) {
    $('lesson-panel').dataset.lessonState = state;
    $('lesson-status').textContent = text;
    $('lesson-run').textContent = state === 'running' ? '■ Stop lesson' : '▶ Run lesson';
  }

  /** Stop the lesson (the user, or another run taking the worker). */
  stop(why) {
    if (!this.running) return;
    this.token++;
    this.running = null;
    this.h.stop();
    this.setState('stopped', `lesson ${why}`);
  }

  async start(id) {
    const lesson = LESSONS.find((x) => x.id === id);
    if (!lesson) return;
    const token = ++this.token;
    this.running = lesson;
    const panel = $('lesson-panel');
    panel.hidden = false;
    $('lesson-title').textContent = lesson.title;
    $('lesson-law').hidden = !lesson.law;
    if (lesson.law) { this.showLaw(lesson); return; }
    this.setState('running', 'loading the specs…');
    let specs;
    try {
      const index = await this.loadIndex();
      specs = await Promise.all(lesson.cases.map(async (c) => {
        const [set, study, file] = c.file.split('/');
        if (!(index[`${set}/${study}`] || []).includes(file)) throw new Error(`${c.file} is not among the copied specs`);
        const r = await fetch(`lessons/${c.file}`, { cache: 'no-store' });
        if (!r.ok) throw new Error(`${c.file}: ${r.status}`);
        return r.json();
      }));
    } catch (e) {
      if (token === this.token) { this.running = null; this.setState('failed', `cannot load the lesson: ${e.message || e}`); }
      return;
    }
    if (token !== this.token) return;
    const p = plan(lesson, specs, this.h.estimate);
    const notes = [
      `${lesson.cases.length > 1 ? `${lesson.cases.length} cases` : 'The case'} from ${[...new Set(lesson.cases.map((c) => `validation/${c.file.split('/').slice(0, 2).join('/')}`))].join(' and ')}, ` +
        `with the core’s fastest control for ${lesson.cases.length > 1 ? 'each' : 'it'} (the validation runs them at a constant rate).`,
      lesson.subset || '',
      p.coarsened ? `Coarsened for this browser: D ${p.coarsened.from} → ${p.coarsened.to} mm (at the validation’s D the lesson would take ≈ ${this.h.formatSeconds(p.coarsened.seconds)} here).` : '',
      `≈ ${this.h.formatSeconds(p.seconds)} in this browser.`,
      lesson.caveat || '',
    ].filter(Boolean);
    $('lesson-note').textContent = notes.join(' ');
    const rows = lesson.cases.map((c, i) => ({ c, spec: p.specs[i], run: null }));
    this.renderTable(rows);
    this.h.onStart();
    const t0 = performance.now();
    for (const [i, row] of rows.entries()) {
      this.setState('running', `case ${i + 1} of ${rows.length}: ${row.c.label}…`);
      try {
        row.run = await this.h.runCase(row.spec, row.c.label);
      } catch (e) {
        if (token === this.token) { this.running = null; this.setState('failed', `case ${row.c.label}: ${e.message || e}`); }
        return;
      }
      if (token !== this.token) return;
      this.renderTable(rows);
    }
    this.running = null;
    const secs = (performance.now() - t0) / 1000;
    $('lesson-panel').dataset.lessonSeconds = secs.toFixed(1);
    this.setState('done', `done: ${rows.length} case${rows.length > 1 ? 's' : ''} in ${secs.toFixed(1)} s; the curves are overlaid, each case is in Runs.`);
  }

  /** Case, the paper's number and the lab's; under each, what to look at. */
  renderTable(rows) {
    $('lesson-table').innerHTML = head('paper') +
      rows.map(({ c, spec, run }) => {
        const s = run && run.summary;
        const lab = !s ? (run ? '–' : '…') : s.status === 'failed' ? `failed: ${esc(s.error || '')}` : esc(c.lab(s));
        const dot = run ? `<span class="dot" style="background:${run.colour}"></span>` : '';
        const d = c.label.startsWith('D =') ? '' : `<small> · D ${spec.particle_size_mm} mm</small>`;
        return `<tr><th scope="row">${dot}${esc(c.label)}${d}</th><td>${esc(c.paper)}</td>` +
          `<td class="lab-number">${lab}</td></tr><tr class="look"><td colspan="3">${esc(c.look)}</td></tr>`;
      }).join('') + '</tbody>';
  }

  /** The bond-law lesson: the law's curves from the calculator, Table 4 beside them. */
  showLaw(lesson) {
    const figures = $('lesson-law').querySelectorAll('figure');
    const rows = lesson.law.map((row, i) => {
      const p = this.h.params(row.grade, row.d);
      const fig = figures[i];
      if (fig) {
        fig.querySelector('figcaption').textContent = row.label;
        fig.querySelector('canvas').setAttribute('aria-label', `Bond law of ${row.label}: force over its peak against the deformation`);
        this.h.drawLaw(fig.querySelector('canvas'), p);
      }
      return { row, p };
    });
    $('lesson-note').textContent = 'Study 2 of the validation: no run, the law itself (plane strain, the lining’s). The brittle law is the same line up to u′ with nothing after it.';
    $('lesson-table').innerHTML = head('paper (Table 4)') +
      rows.map(({ row, p }) => `<tr><th scope="row">${esc(row.label)}</th><td>u′ ${row.paper.u} mm · δ₁ ${row.paper.d1} · δ₂ ${row.paper.d2}</td>` +
        `<td class="lab-number">u′ ${p.u_ultimate_mm.toFixed(4)} mm · δ₁ ${p.delta1.toFixed(4)} · δ₂ ${p.delta2.toFixed(4)}</td></tr>` +
        `<tr class="look"><td colspan="3">${esc(row.look)}</td></tr>`).join('') + '</tbody>';
    this.running = null;
    this.setState('done', 'done: no run needed');
  }
}

const head = (paper) => `<caption class="sr-only">the paper’s number and the lab’s for each case, and what to look at</caption>` +
  `<thead><tr><th scope="col">case</th><th scope="col">${paper}</th><th scope="col">lab</th></tr></thead><tbody>`;

function esc(t) { return String(t).replace(/[&<>"']/g, (ch) => `&#${ch.charCodeAt(0)};`); }
