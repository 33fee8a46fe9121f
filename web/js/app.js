// DLSM Lab, the page: sliders → spec → a run in the Web Worker (or on the server) → view and curves.

import init, { params as microParams, check_spec as checkSpec } from '../pkg/dlsm_wasm.js';
import { decodeLattice, decodeFrame, damageCounts } from './frames.js';
import { SpecimenView } from './view.js';
import { Chart, CHARTS, RUN_COLOURS, drawLaw, fmt } from './charts.js';
import { ServerRuns, authHeaders } from './server.js';
import { hudLines, headline } from './readouts.js';
import { estimateRun, formatSeconds, modelSteps, runCost } from './estimate.js';
import { watchedJobId, linkSpec, fetchWatchedJob, showWatch, wireWatch } from './watch.js';
import { Lessons } from './lessons.js';
import { GRADES, SCN, ui, buildSpec as specOf, specToUi, round, staticAllowed, irregularAllowed, irregularOn, dToSlider, sliderToD, scenarioBase } from './spec-form.js';

const $ = (id) => document.getElementById(id);
const esc = (t) => String(t).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);


/**
 * The page's state besides the controls' (`ui`), in one place: what is on screen, what plays,
 * what the worker and the server connection are doing.
 */
/** The speed this browser kept from its last page (bond-steps/s), 0 if none. */
const STORED_RATE = (() => { try { return Number(localStorage.getItem('dlsm.rate')) || 0; } catch (_) { return 0; } })();
/** Readings of the speed the estimate is the median of. */
const SPEED_READINGS = 5;

const lab = {
  /** The spec from the URL: fields the sliders do not control (stop criteria, geometry) survive. */
  baseSpec: {},
  /** This browser's speed, bond-steps per second of the calibration run (noteSpeed); until
   *  the first reading, the last figure this browser kept, else a typical one (1–5 × 10⁷ in
   *  headless Chromium on a shared 2-core machine, 2026-12-21). */
  measuredRate: STORED_RATE || 2e7,
  /** The last readings of that speed (bond-steps/s): calibration runs and finished runs, the
   *  figure this browser kept from its last page first. */
  speeds: STORED_RATE ? [STORED_RATE] : [],
  runSeq: 0,
  /** The run on screen. */
  current: null,
  workerReady: false,
  playing: false,
  /** A load asked for before the worker was ready. */
  pendingLoad: null,
  /** Play as soon as the loaded run is ready. */
  autoPlay: false,
  /** The frame shown from the recorded ones (-1: live), and the chart's hovered step. */
  scrubIndex: -1,
  hoverStep: null,
  lastChartAt: 0,
  replayTimer: null,
  /** The canvas view, the server connection and the lessons, made in `main`. */
  view: null,
  server: null,
  lessons: null,
  reloadTimer: null,
};

// ---------------------------------------------------------------- spec ↔ URL

/** The spec the controls make now. */
const buildSpec = () => specOf(lab.baseSpec);

/** Set the controls from a spec, which becomes the base for the fields they do not show. */
function applySpec(s) {
  lab.baseSpec = s;
  specToUi(s);
}

function writeUrl() {
  const spec = buildSpec();
  const h = '#spec=' + encodeURIComponent(JSON.stringify(spec)) + (ui.where === 'server' ? '&where=server' : '');
  // `?watch=` stays while the page watches the job of a watch link (a reload watches it again).
  const q = new URLSearchParams(location.search);
  const watching = lab.current && lab.current.watchOnly && lab.current.jobId;
  if (watching) q.set('watch', watching); else q.delete('watch');
  const search = q.toString() ? `?${q}` : '';
  history.replaceState(null, '', location.pathname + search + h);
}

function readUrl() {
  const h = new URLSearchParams(location.hash.slice(1));
  const spec = h.get('spec');
  if (spec) {
    try { applySpec(JSON.parse(spec)); } catch (e) { console.warn('bad spec in the URL', e); }
  } else {
    applySpec({ scenario: { kind: 'three_point_bending' } });
  }
  if (h.get('where') === 'server') ui.where = 'server';
}

// ---------------------------------------------------------------- controls

const magValue = () => Math.round(10 ** Number($('mag').value));

function syncControls() {
  for (const b of document.querySelectorAll('.scn')) b.classList.toggle('active', b.dataset.kind === ui.kind);
  $('grade').value = ui.grade;
  for (const r of document.querySelectorAll('input[name=law]')) r.checked = r.value === ui.law;
  $('theta').value = ui.theta;
  $('xi').value = ui.xi;
  $('uult').value = ui.uult;
  $('dsize').value = dToSlider(ui.d);
  $('weibull').value = ui.weibull;
  $('seed').value = ui.seed;
  $('lambda').value = ui.lambda;
  $('rate').value = Math.log10(ui.rate / SCN[ui.kind].rate);
  for (const r of document.querySelectorAll('input[name=where]')) r.checked = r.value === ui.where;
  for (const r of document.querySelectorAll('input[name=lattice]')) r.checked = r.value === ui.lattice;
  showValues();
}


function showValues() {
  const c = SCN[ui.kind];
  $('grade-out').textContent = GRADES[ui.grade];
  $('theta-out').textContent = ui.theta.toFixed(2);
  $('xi-out').textContent = ui.xi.toFixed(2);
  $('uult-out').textContent = `${ui.uult.toFixed(1)} ×10⁻⁴ mm`;
  $('dsize-out').textContent = `${ui.d} mm`;
  $('weibull-out').textContent = ui.weibull > 0 ? `m = ${ui.weibull}` : 'homogeneous';
  $('lambda-out').textContent = ui.lambda.toFixed(2);
  $('rate-out').textContent = `${fmt(ui.rate)} mm/s`;
  for (const el of document.querySelectorAll('.qb')) el.hidden = ui.law !== 'quasi_brittle';
  for (const el of document.querySelectorAll('.br')) el.hidden = ui.law !== 'brittle';
  const rock = ui.kind === 'lining_in_rock';
  $('s-lambda').classList.toggle('disabled', !rock);
  $('lambda').disabled = !rock;
  $('lambda-info').textContent = rock
    ? `σh/σv = ${ui.lambda.toFixed(2)}: the block's faces move as infinite rock under that far field would (top face at ${fmt(ui.rate)} mm/s)`
    : 'only for the lining in rock';
  const canIrregular = irregularAllowed();
  for (const r of document.querySelectorAll('input[name=lattice]')) r.disabled = r.value === 'irregular' && !canIrregular;
  $('s-lattice').classList.toggle('disabled', !canIrregular);
  $('lattice-info').textContent = !canIrregular
    ? 'irregular: the uniaxial test and the beam, with the quasi-brittle law, so far'
    : irregularOn()
      ? 'nodes at random, 0.8 D apart at least, on the faces and the notches\' flanks; bonds from a Delaunay triangulation (the seed places them)'
      : 'the paper\'s triangular lattice';
  $('weibull').disabled = irregularOn();
  $('statics').disabled = !staticAllowed();
  $('s-statics').classList.toggle('disabled', !staticAllowed());
  $('mag-out').textContent = `×${magValue()}`;
  updateParams();
  updateEstimate();
  showWhere();
}

function updateParams() {
  const c = SCN[ui.kind];
  const th = (lab.baseSpec.scenario && lab.baseSpec.scenario.thickness_mm) || c.thickness;
  let p;
  try {
    p = JSON.parse(microParams(GRADES[ui.grade], ui.d, ui.theta, ui.xi, 0.8, lab.baseSpec.plane || c.plane, th));
  } catch (e) {
    $('micro').innerHTML = `<tr><td colspan=2>${e.message || e}</td></tr>`;
    return;
  }
  $('grade-props').textContent = `E ${p.E_GPa} GPa · σt ${p.tensile_strength_MPa} MPa · GF ${p.fracture_energy_N_m} N/m · ν ${p.nu}`;
  const rows = ui.law === 'brittle'
    ? [['u′ (brittle)', `${fmt(ui.uult * 1e-4)} mm`], ['k_n', `${fmt(p.k_n_N_m)} N/m`], ['k_s', `${fmt(p.k_s_N_m)} N/m`]]
    : [['u′', `${fmt(p.u_ultimate_mm)} mm`], ['δ₁', p.delta1.toFixed(4)], ['δ₂', p.delta2.toFixed(4)],
      ['u*ₙ = δ₁u′', `${fmt(p.u_peak_mm)} mm`], ['k_n', `${fmt(p.k_n_N_m)} N/m`], ['k_s', `${fmt(p.k_s_N_m)} N/m`]];
  $('micro').innerHTML = rows.map(([k, v]) => `<tr><td>${k}</td><td data-param="${k}">${v}</td></tr>`).join('');
  drawLaw($('lawplot'), ui.law === 'brittle' ? { brittle: true, u_ultimate_mm: ui.uult * 1e-4 } : p);
}

function updateEstimate() {
  const spec = buildSpec();
  const chk = JSON.parse(checkSpec(JSON.stringify(spec)));
  // The checkbox shows the control the run gets (the spec's, or the core's default for it).
  $('statics').checked = chk.control === 'static';
  const { seconds, particles, bonds } = estimateRun(spec, chk, lab.measuredRate);
  const over = chk.sites > chk.max_sites;
  $('dsize-info').innerHTML = `≈ ${particles.toLocaleString()} particles, ${bonds.toLocaleString()} bonds · run ≈ ${formatSeconds(seconds)} in this browser` +
    `<br>browser limit: ${chk.max_sites.toLocaleString()} lattice sites${over ? ' — <b>too large here: run it on the server</b>' : ''}`;
  const errs = chk.errors.filter((e) => !(ui.where === 'server' && over && e.field === 'particle_size_mm'));
  $('spec-errors').textContent = errs.map((e) => `${e.field}: ${e.message}`).join('\n');
  return { fits: chk.fits, errors: errs };
}

function showWhere() {
  $('where-server').disabled = !lab.server.available;
}

// ---------------------------------------------------------------- runs

const runs = [];           // finished runs kept for the overlay, newest first

function newRun(spec, source) {
  const c = SCN[spec.scenario.kind];
  // A spec as submitted to the server may leave any of these out: the core's defaults then.
  const lawName = spec.law && spec.law.kind === 'brittle' ? 'brittle' : 'quasi-brittle';
  const grade = (spec.material && spec.material.grade) || 'C20';
  const label = `${grade} · ${lawName} · D ${spec.particle_size_mm ?? '?'}` +
    (spec.scenario.kind === 'lining_in_rock' ? ` · λ ${spec.scenario.lambda ?? 1}` : '') +
    (spec.heterogeneity && spec.heterogeneity.weibull_m ? ` · m ${spec.heterogeneity.weibull_m}` : '') +
    (spec.loading && spec.loading.control === 'static' ? ' · static' : '');
  return {
    id: ++lab.runSeq, spec, request: spec, kind: spec.scenario.kind, label, source, scenarioName: c.name,
    colour: RUN_COLOURS[(lab.runSeq - 1) % RUN_COLOURS.length],
    columns: [], data: {}, frames: [], frameBytes: 0, summary: null, lattice: null, markers: null, materials: null,
    latest: null, steps: 0, progress: 0, running: true, overlay: true, done: false,
  };
}

function addPoints(run, flat) {
  const nc = run.columns.length;
  if (!nc) return;
  for (let r = 0; r + nc <= flat.length; r += nc) {
    for (let j = 0; j < nc; j++) (run.data[run.columns[j]] ||= []).push(flat[r + j]);
  }
}

const MAX_FRAME_BYTES = 150e6;
function addFrame(run, buf) {
  const f = decodeFrame(buf);
  run.frames.push(f);
  run.frameBytes += f.damage.byteLength + (f.disp ? f.disp.byteLength : 0);
  // Bounded memory: thin the older half once over budget.
  if (run.frameBytes > MAX_FRAME_BYTES && run.frames.length > 8) {
    run.frames = run.frames.filter((_, i) => i % 2 === 0 || i === run.frames.length - 1);
    run.frameBytes = run.frames.reduce((s, x) => s + x.damage.byteLength + (x.disp ? x.disp.byteLength : 0), 0);
  }
}

// ---------------------------------------------------------------- worker

const worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });

const median = (xs) => [...xs].sort((a, b) => a - b)[xs.length >> 1];

/** This browser's speed for the estimates (bond-steps of the calibration run per second): the
 *  median of the last readings, each either a calibration run (0.3 s of a small beam, after each
 *  lattice the page draws) or a finished run (its cost by the estimate's model over its time), and
 *  kept for the next page. A median because one reading taken while the machine was busy
 *  elsewhere must not make the estimate: on the shared 2-core machine of the browser test a
 *  calibration at page start once read 1.4 × 10⁷ where the run after it went at 3.6 × 10⁷
 *  (2026-12-21). A finished run is the longer and more representative sample; the calibration is
 *  what a page has before its first run. */
function noteSpeed(rate) {
  if (!(rate > 0) || !Number.isFinite(rate)) return;
  lab.speeds = [...lab.speeds.slice(1 - SPEED_READINGS), rate];
  lab.measuredRate = median(lab.speeds);
  try { localStorage.setItem('dlsm.rate', String(Math.round(lab.measuredRate))); } catch (_) { /* no storage */ }
}

/** A finished run's speed in the calibration's units: its cost by the estimate's model (its own
 *  steps for an explicit run) over the worker's time from Play to its end; none for a run that
 *  was paused (its wall time is not its running time) or was too short to time. */
function runSpeed(run) {
  const s = run.summary || {};
  if (s.status !== 'done' || !(s.wall_seconds > 0.5) || !(s.wall_seconds < 1.1 * s.compute_seconds)) return 0;
  const control = s.static_solver ? 'static' : run.spec.loading.control;
  const { cost } = runCost(run.spec, control, s.steps, null);
  return cost / s.wall_seconds;
}

/** What the worker says, by message type (worker.js posts these). */
const onWorkerMessage = {
  ready() {
    lab.workerReady = true;
    if (lab.pendingLoad) { worker.postMessage(lab.pendingLoad); lab.pendingLoad = null; }
  },
  /** The calibration run's speed after a build: the estimate beside D. */
  speed(m) {
    if (!(m.rate > 0)) return;
    noteSpeed(m.rate);
    // Asked for once this run's lattice was drawn: its estimate is current (a test waits for it).
    if (lab.current && lab.current.source === 'browser' && lab.current.id === m.id) lab.current.calibrated = true;
    if (document.body.dataset.ready === '1') updateEstimate();
  },
  loaded(m) {
    if (!lab.current || lab.current.source !== 'browser') return;
    lab.current.columns = m.columns;
    lab.current.spec = m.spec;
    lab.current.lattice = decodeLattice(m.lattice);
    lab.current.markers = m.markers;
    lab.current.materials = m.materials;
    showLattice(lab.current);
    $('busy').hidden = true;
    // This browser's speed now, for the estimate beside D: once the lattice is on screen and
    // the main thread has nothing left to do (its drawing would share the cores with it).
    const id = lab.current.id;
    const calibrate = () => worker.postMessage({ type: 'calibrate', id });
    const whenIdle = window.requestIdleCallback ? (f) => requestIdleCallback(f, { timeout: 1000 }) : (f) => setTimeout(f, 0);
    if (!lab.autoPlay) requestAnimationFrame(() => whenIdle(calibrate));
    setStatus(`ready: ${lab.current.lattice.particles.toLocaleString()} particles, ${lab.current.lattice.bonds.toLocaleString()} bonds — press Play`);
    if (lab.autoPlay) { lab.autoPlay = false; play(); }
  },
  error(m) {
    $('busy').hidden = true;
    if (lab.current && lab.current.lesson) { lab.current.lesson.reject(new Error(m.message)); lab.current.lesson = null; }
    $('spec-errors').textContent = m.fields && m.fields.length ? m.fields.map((f) => `${f.field}: ${f.message}`).join('\n') : m.message;
    setStatus('the spec was refused');
    setPlaying(false);
  },
  tick(m) {
    const run = lab.current;
    if (!run || run.source !== 'browser') return;
    addPoints(run, new Float64Array(m.points));
    for (const f of m.recorded) addFrame(run, f);
    run.latest = decodeFrame(m.frame);
    run.steps = m.steps;
    run.progress = m.progress;
    run.running = m.running;
    if (m.summary) run.summary = m.summary;
    if (m.rate > 0) run.rate = m.rate;
    liveUpdate(run);
  },
  done(m) {
    const run = lab.current;
    if (!run || run.source !== 'browser') return;
    run.summary = m.summary;
    run.running = false;
    finishRun(run);
  },
};

worker.onmessage = (e) => {
  const handle = onWorkerMessage[e.data.type];
  if (handle) handle(e.data);
  else console.warn(`lab: unknown message from the worker: ${e.data.type}`);
};


function loadRun() {
  const spec = buildSpec();
  interruptLesson();
  setPlaying(false);
  if (ui.where === 'server') {
    lab.current = newRun(spec, 'server');
    showWatch(lab.current);
    lab.view.setLattice({ particles: 0, bonds: 0, particleSize: 1, x: new Float32Array(), y: new Float32Array(), a: new Uint32Array(), b: new Uint32Array(), bbox: [0, 0, 1, 1] }, null);
    renderLegend();
    setStatus('on the server: press Submit to send the job');
    setPlaying(false);
    refreshCharts();
    if (lab.autoPlay) { lab.autoPlay = false; play(); }
    return;
  }
  lab.current = newRun(spec, 'browser');
  startInWorker(lab.current);
}

/** Load `run`'s spec in the worker (it plays at once when `lab.autoPlay`). */
function startInWorker(run) {
  showWatch(run);
  $('busy').hidden = false;
  const msg = { type: 'load', spec: run.request };
  if (lab.workerReady) worker.postMessage(msg); else lab.pendingLoad = msg;
  setScrub();
  refreshCharts();
}

// ---------------------------------------------------------------- lessons

/** A lesson's case in the worker: the controls show its spec, it runs to its end; resolves with
 *  the finished run (finishRun), rejects when the core refuses it or another run takes over. */
function runCase(spec, label) {
  return new Promise((resolve, reject) => {
    clearTimeout(lab.reloadTimer);
    clearInterval(lab.replayTimer);
    if (lab.current && lab.current.source === 'server' && lab.current.jobId) lab.server.detach(lab.current);
    ui.where = 'browser';
    applySpec(spec);
    syncControls();
    lab.scrubIndex = -1;
    lab.hoverStep = null;
    document.body.dataset.runState = 'idle';
    setPlaying(false);
    const run = newRun(spec, 'browser');
    run.label = label;
    run.lesson = { resolve, reject };
    lab.current = run;
    writeUrl();
    lab.autoPlay = true;
    startInWorker(run);
  });
}

/** Another run takes the worker or the screen: the lesson in progress stops there. */
function interruptLesson() {
  const run = lab.current;
  if (run && run.lesson) {
    const l = run.lesson;
    run.lesson = null;
    l.reject(new Error('interrupted by another run'));
  }
  if (lab.lessons && lab.lessons.running) lab.lessons.stop('interrupted by another run');
}

function play() {
  if (!lab.current) return;
  if (lab.current.done) { lab.autoPlay = true; loadRun(); return; }
  // A job watched from a link and let go: watch it again (never submit it a second time).
  if (lab.current.watchOnly) { watchJob(lab.current.jobId, lab.current.inferKind ? null : lab.current.request, true); return; }
  if (lab.current.source === 'server') { lab.server.submit(lab.current); setPlaying(true); return; }
  worker.postMessage({ type: 'play' });
  setPlaying(true);
}

function pause() {
  if (lab.current && lab.current.source === 'browser') worker.postMessage({ type: 'pause' });
  if (lab.current && lab.current.watchOnly) {
    // A class watching the teacher's job: stopping here must not cancel it for everyone.
    if (lab.current.running) { lab.server.detach(lab.current); setStatus('stopped watching: the job goes on on the server'); }
  } else if (lab.current && lab.current.source === 'server' && lab.current.jobId && lab.current.running) {
    // A server job cannot pause: the button cancels it.
    fetch(`/api/jobs/${lab.current.jobId}`, { method: 'DELETE', headers: authHeaders() }).then(() => setStatus('job cancelled')).catch(() => {});
  }
  setPlaying(false);
}

function setPlaying(p) {
  lab.playing = p;
  const srv = lab.current && lab.current.source === 'server';
  const watching = srv && lab.current.watchOnly;
  $('play').textContent = watching ? (p ? '■ Stop watching' : '▶ Watch') : srv ? (p ? '■ Cancel job' : '▶ Submit') : (p ? '❚❚ Pause' : '▶ Play');
  $('play').classList.toggle('playing', p);
  $('step').disabled = !!srv;
}

// ---------------------------------------------------------------- live display

/** Put a run's specimen in the view, and its materials in the legend. */
function showLattice(run) {
  lab.view.setLattice(run.lattice, run.markers, run.materials);
  renderLegend();
}

/** The legend's intact entries follow the specimen's materials (e.g. concrete and rock). */
function renderLegend() {
  $('legend-materials').replaceChildren(...lab.view.materialLegend().map(([label, colour]) => {
    const item = document.createElement('span');
    const sw = document.createElement('i');
    sw.className = 'sw';
    sw.style.background = colour;
    item.append(sw, label);
    return item;
  }));
}


function liveUpdate(run) {
  if (run !== lab.current) return;
  if (lab.scrubIndex < 0 && lab.hoverStep == null && run.latest) lab.view.setFrame(run.latest);
  const now = performance.now();
  if (now - lab.lastChartAt > 150 || !run.running) { lab.lastChartAt = now; refreshCharts(); }
  setScrub();
  showHud(run);
}

/** The grade's σt of a run (MPa), for the uniaxial test's note on its strength; null if unknown.
 *  Asked of the core once per run: the HUD is redrawn on every tick. */
function gradeStrength(run) {
  if (run.gradeStrengthMPa !== undefined) return run.gradeStrengthMPa;
  const g = run.request && run.request.material && run.request.material.grade;
  let v = null;
  if (run.kind === 'uniaxial' && g) {
    try {
      v = JSON.parse(microParams(g, 10, 1.5, 0.5, 0.8, 'stress', 100)).tensile_strength_MPa;
    } catch (e) {
      v = null;
    }
  }
  run.gradeStrengthMPa = v;
  return v;
}

function showHud(run) {
  const f = shownFrame(run);
  const counts = f ? damageCounts(f.damage) : { intact: 0, soft: 0, broken: 0 };
  const s = run.summary || {};
  const inc = !!s.static_solver || !!(run.request.loading && run.request.loading.control === 'static');
  // The scenario's figures at the shown moment: the latest while live, else the shown frame's.
  const at = f && f !== run.latest ? f.step : null;
  $('hud').innerHTML = `${run.scenarioName} · ${lab.view.renderer}<br>${inc ? 'increment' : 'step'} ${Math.round(f ? f.step : run.steps).toLocaleString()}` +
    ` · t ${f ? fmt(f.timeS) : 0} s<br>broken <b class="broken">${counts.broken}</b> · softening ${counts.soft}` +
    hudLines(run, at, { gradeStrengthMPa: gradeStrength(run) }).map((l) => `<br>${l}`).join('') +
    // The notch can only be cut at the lattice's bond levels: say what ligament the particles carry.
    (s.lattice_ligament_mm != null ? `<br>ligament ${fmt(s.lattice_ligament_mm)} mm on the lattice` : '') +
    (run.rate && !inc ? `<br>${fmt(run.rate)} bond-steps/s` : '');
  $('progress-bar').style.width = `${Math.round(100 * (run.running ? run.progress : 1))}%`;
  if (run.running && lab.playing) setStatus(`running… ${Math.round(run.progress * 100)} %`);
}

function shownFrame(run) {
  if (lab.hoverStep != null) return nearestFrame(run, lab.hoverStep) || run.latest;
  if (lab.scrubIndex >= 0) return run.frames[lab.scrubIndex] || run.latest;
  return run.latest;
}

function nearestFrame(run, step) {
  const fr = run.frames;
  if (!fr.length) return null;
  let lo = 0, hi = fr.length - 1;
  while (lo < hi) { const m = (lo + hi) >> 1; if (fr[m].step < step) lo = m + 1; else hi = m; }
  if (lo > 0 && Math.abs(fr[lo - 1].step - step) < Math.abs(fr[lo].step - step)) lo--;
  return fr[lo];
}

function finishRun(run) {
  run.done = true;
  run.running = false;
  if (run !== lab.current) {
    if (!runs.includes(run)) runs.unshift(run);
    renderRuns();
    return;
  }
  setPlaying(false);
  refreshCharts();
  showHud(run);
  if (!runs.includes(run)) runs.unshift(run);
  if (run.source === 'browser') noteSpeed(runSpeed(run));
  if (s0(run).status === 'done' && run.source === 'browser' && run.request.stop == null && !s0(run).static_solver) {
    // Learn how many steps this scenario takes against the count model, for the run-time estimate.
    localStorage.setItem(`dlsm.stepsRatio.${run.kind}`, String(run.summary.steps / modelSteps(run.spec)));
  }
  while (runs.length > 12) runs.pop();
  if (run.lesson) { const l = run.lesson; run.lesson = null; l.resolve(run); }
  renderRuns();
  setScrub();
  const s = run.summary || {};
  const status = s.status === 'failed' ? `failed: ${s.error}` : `done: ${s.stop_reason}`;
  setStatus(`${status} · ${s.steps?.toLocaleString()} steps` + (s.wall_seconds ? ` in ${s.wall_seconds.toFixed(1)} s` : '') +
    ` · ${headline(run)} · ${s.broken_bonds} broken bonds`);
  document.body.dataset.runState = s.status === 'failed' ? 'failed' : 'done';
}

function s0(run) { return run.summary || {}; }

function setStatus(t) { $('status-text').textContent = t; }

// Charts: the live run and the ticked finished runs of the same scenario.
const charts = [new Chart($('chart1'), onHover), new Chart($('chart2'), onHover)];
function refreshCharts() {
  if (!lab.current) return;
  const defs = CHARTS[lab.current.kind];
  const others = runs.filter((r) => r !== lab.current && r.overlay && r.kind === lab.current.kind);
  const events = (lab.current.summary && lab.current.summary.crack_sequence) || [];
  defs.forEach((d, i) => {
    $(`chart${i + 1}-title`).textContent = d.title;
    charts[i].update(d, [lab.current, ...others], events);
  });
  const stresses = (e) => (e.sigma_h_MPa == null ? `${fmt(e.stress_MPa)} MPa`
    : `σ_v ${fmt(e.sigma_v_MPa)} · σ_h ${fmt(e.sigma_h_MPa)} MPa`);
  $('events').innerHTML = events.slice(0, 12).map((e) => `<span class="ev">${e.location} · ${stresses(e)} · step ${e.step}</span>`).join('');
}

function onHover(step) {
  if (!lab.current || !lab.current.frames.length) return;
  lab.hoverStep = step;
  const f = shownFrame(lab.current);
  if (f) lab.view.setFrame(f);
  showHud(lab.current);
}

function setScrub() {
  const run = lab.current;
  const n = run ? run.frames.length : 0;
  const s = $('scrub');
  s.max = Math.max(0, n - 1);
  s.disabled = n < 2;
  if (lab.scrubIndex < 0) s.value = s.max;
  $('replay').disabled = n < 2;
  $('live').disabled = lab.scrubIndex < 0;
  $('frame-label').textContent = lab.scrubIndex < 0 ? (run && run.done ? 'end of run' : 'live') : `frame ${lab.scrubIndex + 1}/${n} · step ${run.frames[lab.scrubIndex].step}`;
}

function replay() {
  const run = lab.current;
  if (!run || run.frames.length < 2) return;
  clearInterval(lab.replayTimer);
  lab.scrubIndex = 0;
  lab.replayTimer = setInterval(() => {
    if (run !== lab.current || lab.scrubIndex < 0) { clearInterval(lab.replayTimer); return; }
    lab.view.setFrame(run.frames[lab.scrubIndex]);
    $('scrub').value = lab.scrubIndex;
    setScrub();
    showHud(run);
    lab.scrubIndex++;
    if (lab.scrubIndex >= run.frames.length) { clearInterval(lab.replayTimer); lab.scrubIndex = run.frames.length - 1; setScrub(); }
  }, Math.max(30, 4000 / run.frames.length));
}

function renderRuns() {
  const ul = $('runs');
  ul.innerHTML = '';
  for (const r of runs) {
    const li = document.createElement('li');
    li.className = r === lab.current ? 'current' : '';
    // The label holds values from the URL's spec: escaped before it goes into the markup.
    const name = esc(`${r.scenarioName}: ${r.label}`);
    li.innerHTML = `<input type="checkbox" ${r.overlay ? 'checked' : ''} title="overlay" aria-label="overlay the curves of ${name}">` +
      `<span class="dot" style="background:${r.colour}"></span><span class="name">${name}` +
      `${r.source === 'server' ? ' · server' : ''}</span><span class="meta">${headline(r)}</span>` +
      (r.source === 'server' && r.jobId ? `<a class="small" href="/api/jobs/${r.jobId}/vtk.zip" download title="ParaView series">VTK</a>` : '') +
      `<button class="small" title="show this run">open</button><button class="small" title="remove" aria-label="remove ${name}">✕</button>`;
    const [cb] = li.getElementsByTagName('input');
    const [open, del] = li.getElementsByTagName('button');
    cb.onchange = () => { r.overlay = cb.checked; refreshCharts(); };
    open.onclick = () => openRun(r);
    del.onclick = () => { runs.splice(runs.indexOf(r), 1); renderRuns(); refreshCharts(); };
    ul.appendChild(li);
  }
}

function openRun(r) {
  pause();
  interruptLesson();
  lab.current = r;
  showWatch(r);
  lab.scrubIndex = -1;
  lab.hoverStep = null;
  if (r.lattice) showLattice(r);
  if (r.latest) lab.view.setFrame(r.latest);
  applySpec(r.request || r.spec);
  syncControls();
  writeUrl();
  renderRuns();
  refreshCharts();
  setScrub();
  showHud(r);
}

// ---------------------------------------------------------------- downloads

function download(name, href) {
  const a = document.createElement('a');
  a.href = href;
  a.download = name;
  document.body.appendChild(a);
  a.click();
  a.remove();
}

function curvesCsv(run) {
  const cols = run.columns;
  const n = cols.length ? (run.data[cols[0]] || []).length : 0;
  const lines = [cols.join(',')];
  for (let i = 0; i < n; i++) lines.push(cols.map((c) => run.data[c][i]).join(','));
  return lines.join('\n') + '\n';
}

// ---------------------------------------------------------------- wiring


function changed() {
  showValues();
  writeUrl();
  // A run in progress keeps going; any other state rebuilds the specimen for the new values.
  const busy = lab.current && lab.current.steps > 0 && lab.current.running;
  if (busy) { setStatus('changes apply at Reset'); return; }
  clearTimeout(lab.reloadTimer);
  lab.reloadTimer = setTimeout(loadRun, 250);
}

function wire() {
  for (const b of document.querySelectorAll('.scn')) {
    b.onclick = () => {
      if (ui.kind === b.dataset.kind) return;
      ui.kind = b.dataset.kind;
      lab.baseSpec = { scenario: scenarioBase(ui.kind) };
      const c = SCN[ui.kind];
      ui.d = c.dDefault;
      ui.rate = c.rate;
      ui.statics = null;
      // The paper's grade for the scenario (C60 for its linings), unless the user chose one.
      if (!ui.gradeChosen) ui.grade = GRADES.indexOf(c.grade);
      syncControls();
      forceReload();
    };
  }
  const num = (id, key, f = Number) => $(id).addEventListener('input', () => { ui[key] = f($(id).value); changed(); });
  num('grade', 'grade');
  $('grade').addEventListener('input', () => { ui.gradeChosen = true; });
  num('theta', 'theta');
  num('xi', 'xi');
  num('uult', 'uult');
  num('weibull', 'weibull');
  num('lambda', 'lambda');
  num('seed', 'seed', (v) => Math.max(0, Math.floor(Number(v) || 0)));
  $('dsize').addEventListener('input', () => { ui.d = sliderToD(Number($('dsize').value)); changed(); });
  $('rate').addEventListener('input', () => { ui.rate = round(SCN[ui.kind].rate * 10 ** Number($('rate').value), 3); changed(); });
  for (const r of document.querySelectorAll('input[name=law]')) r.onchange = () => { ui.law = r.value; changed(); };
  $('statics').onchange = () => { ui.statics = $('statics').checked; changed(); };
  for (const r of document.querySelectorAll('input[name=lattice]')) r.onchange = () => { ui.lattice = r.value; changed(); };
  for (const r of document.querySelectorAll('input[name=where]')) r.onchange = () => { ui.where = r.value; showValues(); writeUrl(); forceReload(); };
  $('dice').onclick = () => { ui.seed = Math.floor(Math.random() * 1e6); syncControls(); changed(); };
  $('play').onclick = () => (lab.playing ? pause() : play());
  $('step').onclick = () => {
    if (!lab.current || lab.current.source !== 'browser') return;
    if (lab.current.done) return;
    setPlaying(false);
    worker.postMessage({ type: 'step', steps: 1000 });
  };
  $('reset').onclick = () => forceReload();
  $('mag').addEventListener('input', () => { lab.view.setMagnification(magValue()); $('mag-out').textContent = `×${magValue()}`; });
  $('show-intact').onchange = () => lab.view.setShowIntact($('show-intact').checked);
  $('fit').onclick = () => lab.view.fit();
  $('png').onclick = () => download('dlsm-view.png', lab.view.toPng(lab.current ? `${lab.current.scenarioName}: ${lab.current.label}` : 'DLSM Lab'));
  $('csv').onclick = () => {
    if (!lab.current) return;
    const url = URL.createObjectURL(new Blob([curvesCsv(lab.current)], { type: 'text/csv' }));
    download(`dlsm-${lab.current.kind}-curves.csv`, url);
    setTimeout(() => URL.revokeObjectURL(url), 5000);
  };
  $('share').onclick = async () => {
    writeUrl();
    try { await navigator.clipboard.writeText(location.href); setStatus('link copied: it opens exactly this run'); } catch (_) { setStatus(location.href); }
  };
  $('clear-runs').onclick = () => { runs.length = 0; renderRuns(); refreshCharts(); };
  $('scrub').addEventListener('input', () => {
    clearInterval(lab.replayTimer);
    lab.scrubIndex = Number($('scrub').value);
    if (lab.current && lab.scrubIndex >= lab.current.frames.length - 1 && !lab.current.done) lab.scrubIndex = -1;
    const f = lab.current && shownFrame(lab.current);
    if (f) lab.view.setFrame(f);
    setScrub();
    if (lab.current) showHud(lab.current);
  });
  $('replay').onclick = replay;
  $('live').onclick = () => {
    clearInterval(lab.replayTimer);
    lab.scrubIndex = -1;
    if (lab.current && lab.current.latest) lab.view.setFrame(lab.current.latest);
    setScrub();
  };
  document.getElementById('viewport').addEventListener('mouseenter', () => { lab.hoverStep = null; });
  for (const el of [$('chart1'), $('chart2')]) {
    el.addEventListener('mouseleave', () => {
      lab.hoverStep = null;
      if (lab.current) { const f = shownFrame(lab.current); if (f) lab.view.setFrame(f); showHud(lab.current); }
    });
  }
  installSpaceKey();
  window.addEventListener('hashchange', () => {
    const before = JSON.stringify(buildSpec());
    readUrl();
    if (JSON.stringify(buildSpec()) !== before) { syncControls(); forceReload(); }
  });
}

// ---------------------------------------------------------------- keyboard

/** Where Space keeps its own meaning: typing in a field or choosing in a list, and pressing a
 *  button, box or link that the keyboard reached (Tab). Everywhere else (the page, a slider,
 *  whose arrow keys move it and which ignores Space, a control just clicked with the mouse)
 *  Space is Play/Pause, so a run can be started and held in front of a class without aiming. */
function spaceKeepsItsMeaning(el, byPointer) {
  if (!el || el === document.body || el === document.documentElement) return false;
  if (el.isContentEditable || el.tagName === 'SELECT' || el.tagName === 'TEXTAREA') return true;
  if (el.tagName === 'INPUT') {
    if (el.type === 'range') return false;
    if (el.type === 'checkbox' || el.type === 'radio') return !byPointer;
    return true; // text, number, password: Space is a character there
  }
  if (el.matches('button, a[href], summary, [role=button]')) return !byPointer;
  return false;
}

function installSpaceKey() {
  // Did the focused control get the focus from a click (then Space is Play/Pause) or from Tab?
  let pointerAt = -Infinity, byPointer = false;
  document.addEventListener('pointerdown', () => { pointerAt = performance.now(); }, true);
  document.addEventListener('focusin', () => { byPointer = performance.now() - pointerAt < 1000; });
  let ours = false;
  document.addEventListener('keydown', (e) => {
    if (e.code !== 'Space' || e.ctrlKey || e.altKey || e.metaKey) return;
    ours = !spaceKeepsItsMeaning(document.activeElement, byPointer);
    if (!ours) return;
    e.preventDefault();
    if (!e.repeat) $('play').click(); // held down, it toggles once
  });
  // Buttons and boxes act on Space's key-up; a handled key-down stops that in Chromium, and the
  // key-up is held back as well for browsers where it does not.
  document.addEventListener('keyup', (e) => {
    if (e.code === 'Space' && ours) { e.preventDefault(); ours = false; }
  });
}

function forceReload() {
  clearTimeout(lab.reloadTimer);
  clearInterval(lab.replayTimer);
  lab.scrubIndex = -1;
  lab.hoverStep = null;
  document.body.dataset.runState = 'idle';
  loadRun();
}

async function main() {
  await init();
  lab.view = new SpecimenView($('view'), $('overlay'), { forceCanvas2d: new URLSearchParams(location.search).has('canvas2d') });
  lab.server = new ServerRuns({
    onState: (available, note) => {
      $('server-state').textContent = available ? 'server: connected' : 'server: unavailable';
      $('server-state').className = 'pill ' + (available ? 'ok' : 'off');
      $('jobs-note').textContent = note;
      if (!available && ui.where === 'server') { ui.where = 'browser'; syncControls(); forceReload(); }
      showWhere();
    },
    onJobs: (jobs) => renderJobs(jobs),
    run: () => lab.current,
    onLattice: (run) => {
      if (run !== lab.current) return;
      // A job watched from a link without its spec: the controls show its particle size.
      if (run.watchOnly && run.inferKind && run.lattice.particleSize > 0) { ui.d = round(run.lattice.particleSize, 1); syncControls(); }
      showLattice(run);
    },
    onJob: (run) => { if (run === lab.current) showWatch(run); },
    onUpdate: (run) => liveUpdate(run),
    onDone: (run) => finishRun(run),
    onError: (run, msg) => { setStatus(msg); setPlaying(false); },
    newRun: (spec) => newRun(spec, 'server'),
    onKind: (run) => {
      run.scenarioName = SCN[run.kind].name;
      if (run !== lab.current) return;
      // ... and its scenario, from the stream's curve columns.
      if (run.watchOnly) { ui.kind = run.kind; lab.baseSpec = { scenario: scenarioBase(run.kind) }; syncControls(); }
      refreshCharts();
    },
  });
  lab.lessons = new Lessons({
    runCase,
    stop: () => { interruptLesson(); if (lab.current && lab.current.source === 'browser') pause(); },
    estimate: (spec) => {
      const chk = JSON.parse(checkSpec(JSON.stringify(spec)));
      return { seconds: estimateRun(spec, chk, lab.measuredRate).seconds, fits: chk.fits };
    },
    params: (grade, d) => JSON.parse(microParams(grade, d, 1.5, 0.5, 0.8, 'strain', 1000)),
    drawLaw,
    // The lesson's curves alone on the charts: earlier runs stay in the list, unticked.
    onStart: () => { for (const r of runs) r.overlay = false; renderRuns(); },
    formatSeconds,
  });
  readUrl();
  syncControls();
  wire();
  wireWatch();
  lab.lessons.wire();
  $('about').textContent = `renderer: ${lab.view.renderer}`;
  document.body.dataset.ready = '1';
  const watchId = watchedJobId();
  if (watchId) watchFromLink(watchId); else forceReload();
  lab.server.check();
}

/** The page opened from a watch link: the job from the server, the controls from its spec, then
 *  its stream (live, or the replay of a finished job). Anything else: a line saying why, and the
 *  lab as usual. */
async function watchFromLink(id) {
  document.body.dataset.runState = 'idle';
  setStatus(`looking for job ${id} on the server…`);
  const job = await fetchWatchedJob(id);
  if (!job) {
    lab.current = null;
    forceReload();
    writeUrl(); // the link's ?watch= goes: a reload is the plain lab
    return;
  }
  // A server that gives a job's spec (a `spec` field) is believed first, then the link's.
  const spec = job.spec || linkSpec();
  if (spec) applySpec(spec);
  ui.where = 'server';
  syncControls();
  watchJob(job.id, spec, true);
  setStatus(`watching job ${String(job.id).slice(0, 8)} (${job.status}${job.status === 'queued' ? ': it starts when the server has a free runner' : ''})`);
}

/** Show job `id` from the server (`spec` where known). `watchOnly`: opened from a watch link,
 *  so ■ stops watching rather than cancelling the job for everyone. */
function watchJob(id, spec, watchOnly) {
  // Watching another job: a browser run pauses, a server job goes on without us.
  interruptLesson();
  if (lab.current && lab.current.source === 'browser') pause();
  else if (lab.current && lab.current.source === 'server' && lab.current.jobId) lab.server.detach(lab.current);
  const run = lab.server.watch(id, spec);
  if (!run) return null;
  run.watchOnly = watchOnly;
  lab.current = run;
  lab.scrubIndex = -1;
  lab.hoverStep = null;
  document.body.dataset.runState = 'idle';
  setPlaying(true);
  refreshCharts();
  setScrub();
  showWatch(run);
  writeUrl();
  return run;
}

function renderJobs(jobs) {
  const ul = $('jobs');
  ul.innerHTML = '';
  for (const j of jobs) {
    const li = document.createElement('li');
    const when = j.created_ms ? new Date(j.created_ms).toLocaleTimeString() : '';
    const pct = j.status === 'running' && j.progress != null ? ` ${Math.round(100 * j.progress)}%` : '';
    if (j.kind === 'calibration') {
      // A calibration has no frames or stream of its own: its trials and result are JSON.
      li.innerHTML = `<span class="name" title="${j.id}">calibration ${String(j.id).slice(0, 8)} · ${when}</span>` +
        `<span class="meta">${j.status}${pct}</span> <a class="small" href="/api/calibrations/${j.id}">result</a>`;
      ul.appendChild(li);
      continue;
    }
    const vtk = j.status === 'done' ? ` <a class="small" href="/api/jobs/${j.id}/vtk.zip" download>VTK</a>` : '';
    li.innerHTML = `<span class="name" title="${j.id}">job ${String(j.id).slice(0, 8)} · ${when}</span>` +
      `<span class="meta">${j.status}${pct}</span>${vtk}<button class="small">${j.status === 'running' || j.status === 'queued' ? 'watch' : 'replay'}</button>`;
    // The list carries no specs: the job's own answer has it (the scenario, grade and D to show).
    li.querySelector('button').onclick = async () => watchJob(j.id, j.spec || await lab.server.jobSpec(j.id), false);
    ul.appendChild(li);
  }
}

// For tests and the console.
window.dlsmLab = {
  get current() { return lab.current; },
  get runs() { return runs; },
  get view() { return lab.view; },
  get ui() { return ui; },
  /** This browser's speed (bond-steps/s of the calibration run) that the estimates use. */
  get measuredRate() { return lab.measuredRate; },
  /** The readings it is the median of (bond-steps/s). */
  get speeds() { return [...lab.speeds]; },
  /** The scenarios the page offers (spec-form.js). */
  scenarios: SCN,
  brokenPixels: () => lab.view.brokenPixels(),
  /** The crack-event label boxes of each chart as drawn ({text, x, y, w, h}, CSS px). */
  eventLabels: () => charts.map((c) => c.eventLabels || []),
  dropConnection: () => lab.server.drop(lab.current),
  /** The series each chart draws (the runs' labels, the live run first). */
  chartSeries: () => charts.map((c) => (c.runs || []).map((r) => r.label)),
};

main().catch((e) => { setStatus(`failed to start: ${e.message || e}`); console.error(e); });
