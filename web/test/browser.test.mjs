// The browser lab in headless Chromium (Debian's /usr/bin/chromium, driven by playwright-core):
// load the page, check it with axe-core, run a small beam in the browser to the end, check the
// curve, the canvas and the HUD, move sliders, start and pause with Space, run a lining in rock
// (its tints, crack labels and readouts), run a lesson (the grades of the paper, the validation's
// specs) to its end, compare the estimate beside D with the run's time for every scenario at two
// sizes, (with a job server) submit a lining job, watch frames arrive, open its short watch link
// (`?watch=<id>`, the spec from the server) in a second page and watch them arrive there, take
// screenshots.
//
//   node web/test/browser.test.mjs BASE_URL [--server]
// Prints one line per check and "browser: N passed, M failed"; exits non-zero on any failure.

import { chromium } from 'playwright-core';
import { pickScenario } from './page-steps.mjs';
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const base = process.argv[2] || 'http://127.0.0.1:8765/';
// axe-core from web/node_modules, loaded by URL from the page's own origin: `dlsm serve`'s
// Content-Security-Policy (script-src 'self') refuses an inline copy of it.
const AXE_URL = new URL('node_modules/axe-core/axe.min.js', base).href;
const withServer = process.argv.includes('--server');
const outDir = path.join(here, '..', 'test-results');
mkdirSync(outDir, { recursive: true });

let passed = 0, failed = 0;
function check(name, ok, detail = '') {
  if (ok) { passed++; console.log(`ok   ${name}${detail ? ' — ' + detail : ''}`); }
  else { failed++; console.log(`FAIL ${name}${detail ? ' — ' + detail : ''}`); }
}

// A brittle notched beam: a crack with broken bonds in a few seconds.
const BEAM = {
  scenario: { kind: 'three_point_bending', load_velocity_mm_s: 1 },
  material: { grade: 'C20' },
  particle_size_mm: 10,
  law: { kind: 'brittle', u_ultimate_mm: 0.0006 },
  seed: 1,
  stop: { cmod_mm: 0.1 },
};

// The lining in rock as the page offers it (C60, D = 100 mm, λ = 1, the exterior boundary's disc):
// its four faces crack within about 2 % of the same σ_v (4 430 steps to 3 % past its failure).
const ROCK = {
  scenario: { kind: 'lining_in_rock', lambda: 1 },
  material: { grade: 'C60' },
  particle_size_mm: 100,
};

/** axe-core's serious and critical violations on the page as it is now (one line each). */
async function axeViolations(page) {
  if (!(await page.evaluate(() => !!window.axe))) await page.addScriptTag({ url: AXE_URL });
  const found = await page.evaluate(async () => {
    const r = await window.axe.run(document);
    return r.violations.filter((v) => v.impact === 'serious' || v.impact === 'critical')
      .map((v) => `${v.impact} ${v.id} (${v.help}): ${v.nodes.slice(0, 4).map((n) => `${n.target.join(' ')} — ${n.failureSummary.replace(/\s+/g, ' ')}`).join('; ')}`);
  });
  return found;
}

/** Pairs of label boxes {text, x, y, w, h} that intersect. */
function intersecting(boxes) {
  const out = [];
  for (let i = 0; i < boxes.length; i++) {
    for (let j = i + 1; j < boxes.length; j++) {
      const a = boxes[i], b = boxes[j];
      if (a.x < b.x + b.w && b.x < a.x + a.w && a.y < b.y + b.h && b.y < a.y + a.h) out.push(`${a.text} × ${b.text}`);
    }
  }
  return out;
}

/** The first number after `label` in `text` (the HUD's figures), or NaN. */
function figure(text, label) {
  const m = text.match(new RegExp(`${label} (-?[\\d.]+(?:e[+-]?\\d+)?)`));
  return m ? Number(m[1]) : NaN;
}
/** JSON with the objects' keys sorted (the server's JSON orders them its own way). */
const canonical = (v) => JSON.stringify(v, (_, x) => (x && typeof x === 'object' && !Array.isArray(x) ? Object.fromEntries(Object.entries(x).sort(([a], [b]) => (a < b ? -1 : 1))) : x));
const near = (a, b, rel = 5e-3) => Number.isFinite(a) && Number.isFinite(b) && Math.abs(a - b) <= rel * Math.abs(b);

const userDir = mkdtempSync(path.join(os.tmpdir(), 'dlsm-chromium-'));
const context = await chromium.launchPersistentContext(userDir, {
  viewport: { width: 1600, height: 960 },
  deviceScaleFactor: 1,
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
    '--no-first-run', '--disable-sync', '--disable-quic', '--enable-unsafe-swiftshader', '--use-angle=swiftshader'],
});
const errors = [];
try {
  const page = context.pages()[0] || await context.newPage();
  page.on('pageerror', (e) => errors.push(String(e)));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });

  // 1. Load the page with the beam in the URL.
  await page.goto(`${base}#spec=${encodeURIComponent(JSON.stringify(BEAM))}`);
  await page.waitForSelector('body[data-ready="1"]', { timeout: 30000 });
  await page.waitForFunction(() => window.dlsmLab.current && window.dlsmLab.current.lattice, null, { timeout: 30000 });
  const info = await page.evaluate(() => ({
    renderer: window.dlsmLab.view.renderer,
    particles: window.dlsmLab.current.lattice.particles,
    bonds: window.dlsmLab.current.lattice.bonds,
    grade: document.getElementById('grade-out').textContent,
  }));
  check('page loads the spec from the URL and builds the lattice', info.particles > 100 && info.grade === 'C20',
    `${info.particles} particles, ${info.bonds} bonds, ${info.renderer}`);
  const axeLoad = await axeViolations(page);
  check('axe-core finds no serious or critical violation on the loaded page', axeLoad.length === 0,
    axeLoad.length ? `\n    ${axeLoad.join('\n    ')}` : 'axe-core ' + await page.evaluate(() => window.axe.version));

  // 2. Run it in the browser to the end.
  const t0 = Date.now();
  await page.click('#play');
  await page.waitForSelector('body[data-run-state="done"]', { timeout: 240000 });
  const secs = (Date.now() - t0) / 1000;
  const res = await page.evaluate(() => {
    const r = window.dlsmLab.current;
    const load = r.data.load_kN || [];
    let peak = 0, at = -1;
    load.forEach((v, i) => { if (v > peak) { peak = v; at = i; } });
    return { n: load.length, peak, at, last: load[load.length - 1], summary: r.summary, frames: r.frames.length, rate: r.rate };
  });
  check('the run finishes in the browser', res.summary && res.summary.status === 'done',
    `${res.summary && res.summary.stop_reason}, ${res.summary && res.summary.steps} steps in ${secs.toFixed(1)} s, ${Math.round(res.rate || 0).toExponential(2)} bond-steps/s`);
  check('the curve has points', res.n > 20, `${res.n} points`);
  check('the curve has a peak', res.peak > 0 && res.at > 0 && res.at < res.n - 1 && res.last < res.peak,
    `peak ${res.peak.toFixed(3)} kN at point ${res.at}, last ${res.last && res.last.toFixed(3)} kN; summary ${res.summary && res.summary.peak_load_kN}`);
  // The summary's peak is the median of the reaction over 510 steps (a crack's ringing cannot
  // fake it), the curve's the largest raw sample every 100 steps: close, not equal.
  check('summary peak matches the curve peak', Math.abs(res.summary.peak_load_kN / res.peak - 1) < 0.02,
    `summary ${res.summary.peak_load_kN.toFixed(4)} kN, curve ${res.peak.toFixed(4)} kN`);
  check('frames were recorded for the timeline', res.frames > 2, `${res.frames} frames`);
  check('bonds broke', res.summary.broken_bonds > 0, `${res.summary.broken_bonds} broken bonds`);
  const hud = await page.textContent('#hud');
  const lig = res.summary.lattice_ligament_mm;
  check('the HUD gives the ligament the lattice carries', lig > 0 && hud.includes(`ligament ${lig.toPrecision(4)} mm on the lattice`),
    `summary ${lig} mm; HUD "${hud}"`);
  const hudPeak = figure(hud, 'peak load'), hudCmod = figure(hud, 'CMOD at peak');
  check('the beam HUD gives the peak load and the CMOD at peak', near(hudPeak, res.summary.peak_load_kN) && near(hudCmod, res.summary.cmod_at_peak_mm) && /CMOD at peak \S+ mm/.test(hud),
    `HUD ${hudPeak} kN, CMOD ${hudCmod} mm; summary ${res.summary.peak_load_kN} kN, ${res.summary.cmod_at_peak_mm} mm`);
  const broken = await page.evaluate(() => window.dlsmLab.brokenPixels());
  check('the canvas shows broken bonds (pixels)', broken > 5, `${broken} pixels of the broken colour`);
  const chartOk = await page.evaluate(() => document.querySelectorAll('#chart1 canvas, #chart2 canvas').length >= 2);
  check('both charts are drawn', chartOk);
  await page.screenshot({ path: path.join(outDir, 'lab-beam.png') });

  // Downloads: the curves as CSV, the view as PNG.
  const [csv] = await Promise.all([page.waitForEvent('download'), page.click('#csv')]);
  const csvText = await (await import('node:fs/promises')).readFile(await csv.path(), 'utf8');
  const csvLines = csvText.trim().split('\n');
  check('the CSV download has the curve', csvLines[0].includes('load_kN') && csvLines[0].includes('cmod_mm') && csvLines.length === res.n + 1,
    `${csv.suggestedFilename()}: ${csvLines.length - 1} rows`);
  const [png] = await Promise.all([page.waitForEvent('download'), page.click('#png')]);
  const pngHead = (await (await import('node:fs/promises')).readFile(await png.path())).subarray(0, 8);
  check('the PNG download is a PNG', pngHead[1] === 0x50 && pngHead[2] === 0x4e && pngHead[3] === 0x47, png.suggestedFilename());

  // The timeline: scrubbing to the first frame shows no broken bonds.
  await page.locator('#scrub').fill('0');
  const early = await page.evaluate(() => window.dlsmLab.brokenPixels());
  check('the timeline scrubber replays earlier frames', early < broken, `${early} broken pixels at the first frame`);
  await page.click('#live');

  // 3. Sliders: grade changes the micro-parameters.
  const microBefore = await page.textContent('#micro');
  await page.locator('#grade').fill('4');
  await page.waitForFunction(() => document.getElementById('grade-out').textContent === 'C100');
  const microAfter = await page.textContent('#micro');
  const propsAfter = await page.textContent('#grade-props');
  check('the grade slider changes the micro-parameters', microBefore !== microAfter && propsAfter.includes('41.4'),
    `${propsAfter}`);
  const hashGrade = await page.evaluate(() => decodeURIComponent(location.hash));
  check('the spec in the URL follows the sliders', hashGrade.includes('"grade":"C100"'));
  // ϑ slider moves δ1.
  const d1Before = await page.textContent('[data-param="δ₁"]').catch(() => null);
  await page.click('label:has(input[name=law][value=quasi_brittle])');
  await page.waitForSelector('[data-param="δ₁"]');
  const d1 = await page.textContent('[data-param="δ₁"]');
  await page.locator('#theta').fill('2.5');
  await page.waitForFunction((v) => document.querySelector('[data-param="δ₁"]').textContent !== v, d1);
  check('the ϑ slider changes δ1', true, `${d1Before} → ${d1} → ${await page.textContent('[data-param="δ₁"]')}`);

  // λ: the lining in rock.
  await page.click('button[data-kind="lining_in_rock"]');
  await page.waitForFunction(() => !document.getElementById('lambda').disabled);
  const lamBefore = await page.textContent('#lambda-info');
  await page.locator('#lambda').fill('2');
  await page.waitForFunction(() => document.getElementById('lambda-out').textContent === '2.00');
  const lamAfter = await page.textContent('#lambda-info');
  const hashLam = await page.evaluate(() => decodeURIComponent(location.hash));
  check('the λ slider changes the loading', lamBefore !== lamAfter && hashLam.includes('"lambda":2'), lamAfter);
  // The run rebuilt for λ = 2 (slider changes reload after a short debounce).
  const ring = await (await page.waitForFunction(() => {
    const r = window.dlsmLab.current;
    return r && r.kind === 'lining_in_rock' && r.request.scenario.lambda === 2 && r.lattice && r.lattice.particles;
  }, null, { timeout: 60000 })).jsonValue();
  check('the lining in rock builds in the browser', ring > 1000, `${ring} particles`);

  // The Canvas2D fallback draws the same crack.
  const p2 = await context.newPage();
  p2.on('pageerror', (e) => errors.push(String(e)));
  await p2.goto(`${base}?canvas2d#spec=${encodeURIComponent(JSON.stringify(BEAM))}`);
  await p2.waitForFunction(() => window.dlsmLab && window.dlsmLab.current && window.dlsmLab.current.lattice, null, { timeout: 30000 });
  await p2.click('#play');
  await p2.waitForSelector('body[data-run-state="done"]', { timeout: 240000 });
  const c2 = await p2.evaluate(() => ({ r: window.dlsmLab.view.renderer, px: window.dlsmLab.brokenPixels(), b: window.dlsmLab.current.summary.broken_bonds }));
  check('the Canvas2D fallback shows broken bonds', c2.r === 'Canvas2D' && c2.px > 5 && c2.b === res.summary.broken_bonds, `${c2.px} pixels, ${c2.b} broken bonds`);
  await p2.close();

  // Static loading: the switch puts it in the spec, and the beam runs as equilibrium increments.
  const p3 = await context.newPage();
  p3.on('pageerror', (e) => errors.push(String(e)));
  await p3.goto(`${base}#spec=${encodeURIComponent(JSON.stringify(BEAM))}`);
  await p3.waitForFunction(() => window.dlsmLab && window.dlsmLab.current && window.dlsmLab.current.lattice, null, { timeout: 30000 });
  await p3.click('#statics');
  await p3.waitForFunction(() => decodeURIComponent(location.hash).includes('"control":"static"'), null, { timeout: 10000 });
  await p3.waitForFunction(() => {
    const r = window.dlsmLab.current;
    return r && r.request.loading && r.request.loading.control === 'static' && r.lattice;
  }, null, { timeout: 30000 });
  await p3.click('#play');
  await p3.waitForSelector('body[data-run-state="done"]', { timeout: 240000 });
  const st = await p3.evaluate(() => { const r = window.dlsmLab.current; return { s: r.summary, n: (r.data.load_kN || []).length }; });
  const hud3 = await p3.textContent('#hud');
  check('static increments run the beam in the browser', st.s.status === 'done' && st.s.static_solver && st.s.static_solver.increments === st.s.steps && st.s.broken_bonds > 0 && st.n > 10 && hud3.includes('increment') && !hud3.includes('bond-steps/s'),
    `${st.s.stop_reason}: ${st.s.steps} increments, ${st.s.static_solver && st.s.static_solver.iterations} iterations, peak ${st.s.peak_load_kN.toFixed(3)} kN (explicit ${res.summary.peak_load_kN.toFixed(3)} kN)`);
  await p3.close();

  // The lining test as the page offers it: the paper's grade, static increments, done in seconds.
  const p4 = await context.newPage();
  p4.on('pageerror', (e) => errors.push(String(e)));
  await p4.goto(base);
  await p4.waitForSelector('body[data-ready="1"]', { timeout: 30000 });
  await p4.click('button[data-kind="lining_test"]');
  // The estimate beside D is current once the page's calibration run for this lattice answered.
  await p4.waitForFunction(() => { const r = window.dlsmLab.current; return r && r.kind === 'lining_test' && r.lattice && r.calibrated; }, null, { timeout: 30000 });
  const offer = await p4.evaluate(() => ({ grade: document.getElementById('grade-out').textContent, statics: document.getElementById('statics').checked,
    info: document.getElementById('dsize-info').textContent, control: window.dlsmLab.current.request.loading && window.dlsmLab.current.request.loading.control }));
  const t4 = Date.now();
  await p4.click('#play');
  await p4.waitForSelector('body[data-run-state="done"]', { timeout: 240000 });
  const secs4 = (Date.now() - t4) / 1000;
  const lt = await p4.evaluate(() => window.dlsmLab.current.summary);
  const est = Number((offer.info.match(/run ≈ ([\d.]+) s/) || [])[1]);
  check('the lining test runs by default as static increments at the paper\'s grade', offer.grade === 'C60' && offer.statics && offer.control === undefined &&
    lt.status === 'done' && lt.static_solver && lt.static_solver.increments === lt.steps && lt.crack_sequence && lt.crack_sequence.length > 0,
    `${offer.grade}, ${lt.steps} increments, ${lt.crack_sequence && lt.crack_sequence.length} crack events, peak ${lt.peak_load_kN && lt.peak_load_kN.toFixed(1)} kN in ${secs4.toFixed(1)} s (estimate ${est} s)`);
  check('the estimate beside D is within a factor of 2 of the lining test\'s time', est > 0 && est / secs4 < 2 && secs4 / est < 2, `estimate ${est} s, measured ${secs4.toFixed(1)} s`);
  const hud4 = await p4.textContent('#hud');
  const seq4 = lt.crack_sequence.map((e) => e.location).join(' → ');
  check('the lining test HUD gives the pad load and the crack sequence', near(figure(hud4, 'peak'), lt.peak_load_kN) && /pad load \S+ kN/.test(hud4) && hud4.includes(lt.crack_sequence[0].location) &&
    (await p4.textContent('#runs')).includes(seq4), `HUD "${hud4}"; run list "${seq4}"`);
  await p4.close();

  // Keyboard: Space starts and pauses a run (not while typing in a field); arrows move a slider.
  const p5 = await context.newPage();
  p5.on('pageerror', (e) => errors.push(String(e)));
  p5.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await p5.goto(`${base}#spec=${encodeURIComponent(JSON.stringify({ ...BEAM, particle_size_mm: 5 }))}`);
  await p5.waitForFunction(() => window.dlsmLab && window.dlsmLab.current && window.dlsmLab.current.lattice, null, { timeout: 30000 });
  const playing = () => p5.evaluate(() => document.getElementById('play').textContent.includes('Pause'));
  const steps = () => p5.evaluate(() => window.dlsmLab.current.steps);
  await p5.keyboard.press('Space');
  await p5.waitForFunction(() => window.dlsmLab.current.steps > 0, null, { timeout: 30000 });
  const started = await playing();
  await p5.keyboard.press('Space');
  await p5.waitForFunction(() => document.getElementById('play').textContent.includes('Play'), null, { timeout: 5000 });
  await p5.waitForTimeout(300); // the worker answers the pause after its current batch
  const held = await steps();
  await p5.waitForTimeout(800);
  const after = await steps();
  const done5 = await p5.evaluate(() => window.dlsmLab.current.done);
  check('Space starts a run and Space again pauses it', started && held > 0 && after === held && !done5,
    `playing after the first Space: ${started}; ${held} steps at the pause, ${after} steps 0.8 s later`);
  // A button clicked with the mouse keeps the focus: Space is still Play/Pause there (on Fit it
  // would otherwise press Fit; on Play it would toggle twice, the handler's and the button's own).
  await p5.click('#fit');
  await p5.keyboard.press('Space');
  await p5.waitForFunction((n) => window.dlsmLab.current.steps > n, held, { timeout: 30000 });
  const afterFit = await playing();
  await p5.click('#play'); // pauses
  await p5.keyboard.press('Space');
  await p5.waitForTimeout(300);
  const afterPlay = await playing();
  await p5.keyboard.press('Space');
  await p5.waitForTimeout(300);
  const clickHeld = await steps();
  await p5.waitForTimeout(800);
  const clickAfter = await steps();
  const focused = await p5.evaluate(() => document.activeElement.id);
  check('after a mouse click on a button, Space plays and pauses', afterFit && afterPlay && focused === 'play' && !(await playing()) && clickHeld > held && clickAfter === clickHeld,
    `Space after a click on Fit: playing ${afterFit}; after a click on Play (pause) and Space: playing ${afterPlay}; Space again: ${clickHeld} steps at the pause, ${clickAfter} steps 0.8 s later`);
  await p5.focus('#seed');
  await p5.keyboard.press('Space');
  await p5.waitForTimeout(300);
  const typed = { playing: await playing(), steps: await steps() };
  await p5.focus('#grade');
  await p5.keyboard.press('ArrowRight');
  const gradeKey = await p5.textContent('#grade-out');
  check('Space in the seed field does not start the run; arrow keys move a focused slider', !typed.playing && typed.steps === clickAfter && gradeKey === 'C40',
    `after Space in the seed field: playing ${typed.playing}, ${typed.steps} steps; ArrowRight on the grade: ${gradeKey}`);
  await p5.close();

  // The lining in rock: its materials in their tints, its crack labels apart, its HUD in MPa.
  const p6 = await context.newPage();
  p6.on('pageerror', (e) => errors.push(String(e)));
  p6.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await p6.goto(`${base}#spec=${encodeURIComponent(JSON.stringify(ROCK))}`);
  await p6.waitForFunction(() => { const r = window.dlsmLab && window.dlsmLab.current; return r && r.lattice && r.materials; }, null, { timeout: 60000 });
  const tint = await p6.evaluate(() => {
    // A particle halfway through the lining (on its mean radius) and one in the rock at 1.2 times
    // that radius (the middle of the default disc's metre of rock, well inside its edge), both on
    // the horizontal through the opening's centre.
    const r = window.dlsmLab.current, L = r.lattice, names = r.materials;
    const cx = (L.bbox[0] + L.bbox[2]) / 2, cy = (L.bbox[1] + L.bbox[3]) / 2;
    const of = (name) => [...L.material.keys()].filter((i) => names[L.material[i]] === name);
    const lining = of('concrete'), rock = of('rock');
    const radius = lining.reduce((s, i) => s + Math.hypot(L.x[i] - cx, L.y[i] - cy), 0) / lining.length;
    const nearest = (list, x, y) => list.reduce((b, i) => (Math.hypot(L.x[i] - x, L.y[i] - y) < Math.hypot(L.x[b] - x, L.y[b] - y) ? i : b), list[0]);
    const a = nearest(lining, cx + radius, cy), b = nearest(rock, cx + 1.2 * radius, cy);
    const v = window.dlsmLab.view;
    return { names, lining: v.colourAround(L.x[a], L.y[a]), rock: v.colourAround(L.x[b], L.y[b]), legend: document.querySelector('.legend').textContent.replace(/\s+/g, ' ') };
  });
  const dist = Math.hypot(...tint.lining.rgb.map((c, i) => c - tint.rock.rgb[i]));
  check('the lining and the rock are drawn in different tints', tint.names.includes('concrete') && tint.names.includes('rock') && tint.lining.n > 20 && tint.rock.n > 20 && dist > 25 &&
    tint.legend.includes('rock'), `materials ${tint.names.join(', ')}; lining rgb(${tint.lining.rgb}) over ${tint.lining.n} px, rock rgb(${tint.rock.rgb}) over ${tint.rock.n} px: ${dist.toFixed(0)} apart`);
  await p6.click('#play');
  await p6.waitForSelector('body[data-run-state="done"]', { timeout: 400000 });
  const rock = await p6.evaluate(() => ({ s: window.dlsmLab.current.summary, labels: window.dlsmLab.eventLabels()[0] }));
  const seq = rock.s.crack_sequence || [];
  const clash = intersecting(rock.labels);
  const spread = seq.length ? (Math.max(...seq.map((e) => e.stress_MPa)) / Math.min(...seq.map((e) => e.stress_MPa)) - 1) * 100 : 0;
  check('the crack labels of a lining in rock do not overlap', seq.length >= 3 && rock.labels.length === seq.length && clash.length === 0,
    `${seq.length} events within ${spread.toFixed(2)} % of one stress; ${rock.labels.length} labels: ${rock.labels.map((b) => `${b.text} [${b.x.toFixed(0)},${b.y.toFixed(0)} ${b.w.toFixed(0)}×${b.h}]`).join(', ')}${clash.length ? '; overlapping: ' + clash.join(', ') : ''}`);
  const hud6 = await p6.textContent('#hud');
  const runs6 = await p6.textContent('#runs');
  const status6 = await p6.textContent('#status-text');
  check('the lining in rock HUD gives σ_v, σ_h and the first-crack and failure stresses in MPa, no peak load in kN',
    /σ_v \S+ MPa · σ_h \S+ MPa/.test(hud6) && near(figure(hud6, 'first crack at σ_v'), rock.s.first_crack_stress_MPa) && near(figure(hud6, 'failure at σ_v'), rock.s.failure_stress_MPa) &&
    !/kN|peak load/.test(hud6) && runs6.includes('MPa') && !/kN/.test(runs6) && !/kN/.test(status6),
    `HUD "${hud6}"; run list "${runs6.trim()}"; summary first crack ${rock.s.first_crack_stress_MPa} MPa, failure ${rock.s.failure_stress_MPa} MPa`);
  const axeRock = await axeViolations(p6);
  check('axe-core finds no serious or critical violation after a lining-in-rock run', axeRock.length === 0, axeRock.length ? `\n    ${axeRock.join('\n    ')}` : '');
  await p6.screenshot({ path: path.join(outDir, 'lab-rock.png') });
  await p6.close();

  // Lessons: the grades C20–C100 of the validation's quick study, chosen and started from the
  // keyboard, run one after the other in the worker; curves overlaid, a table of paper and lab.
  const p7 = await context.newPage();
  p7.on('pageerror', (e) => errors.push(String(e)));
  p7.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await p7.goto(base);
  await p7.waitForSelector('body[data-ready="1"]', { timeout: 30000 });
  await p7.waitForFunction(() => window.dlsmLab.current && window.dlsmLab.current.lattice, null, { timeout: 30000 });
  const GRADES = ['C20', 'C40', 'C60', 'C80', 'C100'];
  await p7.focus('#lesson');
  await p7.selectOption('#lesson', 'grades');
  await p7.keyboard.press('Tab');
  const onRun = await p7.evaluate(() => document.activeElement.id);
  const t7 = Date.now();
  await p7.keyboard.press('Enter');
  await p7.waitForFunction(() => ['done', 'failed', 'stopped'].includes(document.getElementById('lesson-panel').dataset.lessonState), null, { timeout: 120000 });
  const secs7 = (Date.now() - t7) / 1000;
  const les = await p7.evaluate((grades) => {
    const byLabel = new Map(window.dlsmLab.runs.map((r) => [r.label, r]));
    return {
      state: document.getElementById('lesson-panel').dataset.lessonState,
      status: document.getElementById('lesson-status').textContent,
      note: document.getElementById('lesson-note').textContent,
      summaries: grades.map((g) => { const r = byLabel.get(g); return r && r.summary ? { status: r.summary.status, peak: r.summary.peak_load_kN, D: r.request.particle_size_mm, control: r.spec.loading && r.spec.loading.control } : null; }),
      series: window.dlsmLab.chartSeries()[0],
      legend: document.querySelectorAll('#chart1 .u-legend .u-series').length,
      rows: [...document.querySelectorAll('#lesson-table tbody tr:not(.look)')].map((tr) => ({ head: tr.querySelector('th').textContent, lab: tr.querySelector('.lab-number').textContent })),
    };
  }, GRADES);
  check('a lesson is chosen and started from the keyboard, and runs to its end', onRun === 'lesson-run' && les.state === 'done',
    `${les.status} (${secs7.toFixed(1)} s in the test); ${les.note}`);
  check('every case of the lesson produced a summary', les.summaries.every((x) => x && x.status === 'done'),
    les.summaries.map((x, i) => `${GRADES[i]}: ${x ? `${x.status}, D ${x.D} mm, ${x.control}, peak ${x.peak && x.peak.toFixed(3)} kN` : 'none'}`).join('; '));
  check('the lesson\'s chart has one series per case', les.series.length === GRADES.length && GRADES.every((g) => les.series.includes(g)) && les.legend === GRADES.length + 1,
    `series ${les.series.join(', ')}; ${les.legend} legend entries (x included)`);
  check('the lesson\'s table has a lab number for each case', les.rows.length === GRADES.length && les.rows.every((r, i) => r.head.startsWith(GRADES[i]) && /\d+(\.\d+)? kN/.test(r.lab)),
    les.rows.map((r) => `${r.head}: ${r.lab}`).join('; '));
  const peaks = les.summaries.map((x) => (x ? x.peak : NaN));
  check('the grades\' peaks rise with the grade (the paper\'s trend)', peaks.every((v, i) => i === 0 || v > peaks[i - 1]), peaks.map((v) => v && v.toFixed(3)).join(' < '));
  const axeLesson = await axeViolations(p7);
  check('axe-core finds no serious or critical violation with a lesson on the page', axeLesson.length === 0, axeLesson.length ? `\n    ${axeLesson.join('\n    ')}` : '');
  await p7.screenshot({ path: path.join(outDir, 'lab-lesson.png') });
  // The bond law (Fig. 3) needs no run: Table 4 from the core's calculator.
  await p7.selectOption('#lesson', 'bond-law');
  await p7.click('#lesson-run');
  await p7.waitForFunction(() => document.getElementById('lesson-panel').dataset.lessonState === 'done', null, { timeout: 10000 });
  const law = await p7.evaluate(() => [...document.querySelectorAll('#lesson-table tbody tr:not(.look)')].map((tr) => [...tr.querySelectorAll('td')].map((td) => td.textContent)));
  const nums = (t) => (t.match(/\d+\.\d+/g) || []).map(Number);
  check('the bond-law lesson puts Table 4 beside the calculator', law.length === 2 && law.every(([paper, lab]) => nums(paper).length === 3 && nums(paper).every((v, i) => Math.abs(v - nums(lab)[i]) <= 1.5e-4)),
    law.map(([paper, lab]) => `${paper} | ${lab}`).join('; '));
  await p7.close();

  // The estimate beside D against the run's time, every scenario at its default D and one other
  // (between the sizes the cost model was measured at: estimate.js, COST): the figure the page
  // shows once its calibration run for that lattice has answered, then Play to done.
  const ESTIMATED = [
    ['three_point_bending', null], ['three_point_bending', 6],
    ['lining_test', null], ['lining_test', 80],
    ['uniaxial', null], ['uniaxial', 8],
    ['lining_in_rock', null], ['lining_in_rock', 95],
  ];
  const pe = await context.newPage();
  pe.on('pageerror', (e) => errors.push(String(e)));
  pe.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await pe.goto(base);
  await pe.waitForSelector('body[data-ready="1"]', { timeout: 30000 });
  await pe.waitForFunction(() => window.dlsmLab.current && window.dlsmLab.current.lattice, null, { timeout: 30000 });
  for (const [kind, d] of ESTIMATED) {
    const want = await pickScenario(pe, kind, d);
    const shown = await pe.evaluate(() => ({ info: document.getElementById('dsize-info').textContent, rate: window.dlsmLab.measuredRate,
      bonds: window.dlsmLab.current.lattice.bonds, control: window.dlsmLab.current.spec.loading.control }));
    const m = shown.info.match(/run ≈ ([\d.]+) (s|min)/);
    const estimate = m ? Number(m[1]) * (m[2] === 'min' ? 60 : 1) : NaN;
    const t = Date.now();
    await pe.click('#play');
    await pe.waitForSelector('body[data-run-state="done"]', { timeout: 240000 });
    const measured = (Date.now() - t) / 1000;
    const sm = await pe.evaluate(() => window.dlsmLab.current.summary);
    if (kind === 'uniaxial' && !d) {
      // The page's tension test is a notched prism: its strength is the ligament's, and the HUD
      // says why it is not the grade's σt.
      const u = await pe.evaluate(() => ({ hud: document.getElementById('hud').textContent, notch: window.dlsmLab.current.request.scenario.notch_depth_mm }));
      check('the uniaxial test is a notched prism whose HUD gives the ligament\'s strength and why it is not the grade\'s σt',
        u.notch === 10 && sm.tensile_strength_MPa > 0 && /over the ligament/.test(u.hud) && /grade's σt is \S+ MPa; the bonds peak at ϑσt/.test(u.hud),
        `notch ${u.notch} mm, strength ${sm.tensile_strength_MPa} MPa; HUD "${u.hud}"`);
    }
    const ratio = estimate / measured;
    check(`the estimate beside D is within a factor of 2 of the run's time: ${kind} at D = ${want} mm`,
      sm.status === 'done' && ratio >= 0.5 && ratio <= 2,
      `estimate ${estimate} s, measured ${measured.toFixed(1)} s (estimate/measured ${ratio.toFixed(2)}); ${shown.control}, ${sm.steps} ${sm.static_solver ? 'increments' : 'steps'}, ` +
      `${shown.bonds} bonds, calibration ${(shown.rate / 1e6).toFixed(1)} × 10⁶ bond-steps/s`);
  }

  // The irregular lattice for the uniaxial test: the page builds and draws its own nodes and
  // bonds, runs it to its stop, and offers it only where the core runs it.
  await pickScenario(pe, 'uniaxial', null);
  const regularBonds = await pe.evaluate(() => window.dlsmLab.current.lattice.bonds);
  await pe.click('label:has(input[name=lattice][value=irregular])');
  await pe.waitForFunction((nb) => {
    const r = window.dlsmLab.current;
    return r && r.request.lattice && r.request.lattice.kind === 'irregular' && r.lattice && r.calibrated && r.lattice.bonds !== nb;
  }, regularBonds, { timeout: 60000 });
  await pe.click('#play');
  await pe.waitForSelector('body[data-run-state="done"]', { timeout: 240000 });
  const irr = await pe.evaluate(() => ({ s: window.dlsmLab.current.summary, bonds: window.dlsmLab.current.lattice.bonds,
    particles: window.dlsmLab.current.lattice.particles, info: document.getElementById('lattice-info').textContent }));
  // The beam keeps the choice and builds on its own nodes; the lining in rock does not offer it.
  await pe.click('button[data-kind="three_point_bending"]');
  await pe.waitForFunction(() => {
    const r = window.dlsmLab.current;
    return r && r.kind === 'three_point_bending' && r.lattice && r.request.lattice && r.request.lattice.kind === 'irregular';
  }, null, { timeout: 60000 });
  const beam = await pe.evaluate(() => ({ disabled: document.querySelector('input[name=lattice][value=irregular]').disabled,
    lattice: window.dlsmLab.current.request.lattice, particles: window.dlsmLab.current.lattice.particles }));
  await pe.click('button[data-kind="lining_in_rock"]');
  await pe.waitForFunction(() => window.dlsmLab.current && window.dlsmLab.current.kind === 'lining_in_rock' && window.dlsmLab.current.lattice, null, { timeout: 60000 });
  const inRock = await pe.evaluate(() => ({ disabled: document.querySelector('input[name=lattice][value=irregular]').disabled, lattice: window.dlsmLab.current.request.lattice || null }));
  check('the uniaxial test runs on the irregular lattice in the page, its own nodes drawn; the beam builds on it too, the lining in rock stays regular',
    irr.s.status === 'done' && irr.s.bonds === irr.bonds && irr.bonds !== regularBonds && irr.s.tensile_strength_MPa > 0 && /Delaunay/.test(irr.info) &&
      !beam.disabled && beam.lattice.kind === 'irregular' && beam.particles > 0 && inRock.disabled && inRock.lattice === null,
    `${irr.particles} nodes, ${irr.bonds} bonds (regular ${regularBonds}), strength ${irr.s.tensile_strength_MPa} MPa, ${irr.s.steps} steps; ` +
      `beam: radio disabled ${beam.disabled}, ${beam.particles} nodes; lining in rock: radio disabled ${inRock.disabled}, lattice ${JSON.stringify(inRock.lattice)}`);
  await pe.close();

  // A watch link to a job that is not there: a polite line on the page, the lab as usual.
  const p8 = await context.newPage();
  const errors8 = [];
  p8.on('pageerror', (e) => errors8.push(String(e)));
  p8.on('console', (m) => { if (m.type() === 'error') errors8.push(m.text()); });
  await p8.goto(`${base}?watch=00000000-0000-4000-8000-000000000000`);
  await p8.waitForSelector('body[data-ready="1"]', { timeout: 30000 });
  await p8.waitForFunction(() => document.getElementById('watch-note').textContent.length > 0, null, { timeout: 15000 });
  await p8.waitForFunction(() => window.dlsmLab.current && window.dlsmLab.current.lattice, null, { timeout: 30000 });
  const bad = await p8.evaluate(() => ({ note: document.getElementById('watch-note').textContent, shown: !document.getElementById('watch').hidden, search: location.search, source: window.dlsmLab.current.source }));
  const otherErrors8 = errors8.filter((e) => !/404|ERR_CONNECTION_REFUSED/.test(e));
  check('a watch link to an unknown job says so politely and the lab runs as usual', bad.shown && /no such job/i.test(bad.note) && bad.search === '' && bad.source === 'browser' && otherErrors8.length === 0,
    `"${bad.note}"; console: ${errors8.length} failed fetch(es)${otherErrors8.length ? ', other errors: ' + otherErrors8.join(' | ') : ''}`);
  await p8.close();

  // 4. On the server: a lining job watched over the websocket.
  if (withServer) {
    const avail = await page.evaluate(() => document.getElementById('server-state').textContent);
    check('the page finds the job server', avail.includes('connected'), avail);
    await page.click('button[data-kind="lining_test"]');
    // A job long enough to watch and reconnect to: D = 50 mm with explicit steps (the default,
    // static increments at D = 100 mm, ends within a second).
    await page.locator('#dsize').fill('699');
    if (await page.isChecked('#statics')) await page.click('#statics');
    await page.click('label:has(input[name=where][value=server])');
    await page.waitForFunction(() => { const r = window.dlsmLab.current; return r && r.request.particle_size_mm === 50 && r.request.loading && r.request.loading.control === 'adaptive'; }, null, { timeout: 30000 });
    await page.waitForFunction(() => window.dlsmLab.current && window.dlsmLab.current.source === 'server');
    await page.click('#play');
    await page.waitForFunction(() => (window.dlsmLab.current.wsFrames || 0) >= 3, null, { timeout: 120000 });
    const ws = await page.evaluate(() => ({ frames: window.dlsmLab.current.wsFrames, job: window.dlsmLab.current.jobId, points: (window.dlsmLab.current.data.stress_MPa || []).length }));
    check('websocket frames of the server job arrive', ws.frames >= 3, `job ${ws.job}: ${ws.frames} frames, ${ws.points} curve points`);
    await page.screenshot({ path: path.join(outDir, 'lab-server.png') });

    // The watch link: shown beside the job; a second page opens it and watches the same job.
    await page.waitForFunction((id) => document.getElementById('watch-link').value.endsWith(`?watch=${id}`), ws.job, { timeout: 10000 });
    const link = await page.inputValue('#watch-link');
    await page.click('#watch-copy');
    const copyNote = await page.textContent('#watch-note');
    const pb = await context.newPage();
    pb.on('pageerror', (e) => errors.push(String(e)));
    pb.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    await pb.goto(link);
    await pb.waitForSelector('body[data-ready="1"]', { timeout: 30000 });
    await pb.waitForFunction((id) => { const r = window.dlsmLab.current; return r && r.jobId === id && (r.wsFrames || 0) >= 2 && (r.data.stress_MPa || []).length >= 2; }, ws.job, { timeout: 120000 });
    const b1 = await pb.evaluate(() => ({ frames: window.dlsmLab.current.wsFrames, points: window.dlsmLab.current.data.stress_MPa.length, done: window.dlsmLab.current.done }));
    // Live: more arrive (or the job ended meanwhile and its replay ran to the end).
    await pb.waitForFunction((b) => { const r = window.dlsmLab.current; return r.wsFrames > b.frames || r.data.stress_MPa.length > b.points || r.done; }, b1, { timeout: 60000 });
    const wb = await pb.evaluate(() => ({
      frames: window.dlsmLab.current.wsFrames, points: window.dlsmLab.current.data.stress_MPa.length, done: window.dlsmLab.current.done,
      kind: window.dlsmLab.ui.kind, active: document.querySelector('.scn.active') && document.querySelector('.scn.active').dataset.kind,
      d: document.getElementById('dsize-out').textContent, play: document.getElementById('play').textContent, source: window.dlsmLab.current.source,
      inferred: !!window.dlsmLab.current.inferKind, request: window.dlsmLab.current.request, statics: document.getElementById('statics').checked,
    }));
    const submitted = await page.evaluate(() => window.dlsmLab.current.request);
    check('the page shows the job\'s short watch link with a copy button', link === `${base}?watch=${ws.job}` && !link.includes('#spec=') && copyNote.length > 0, `${link}; copy: "${copyNote}"`);
    check('a second page opened on the watch link watches the same job', wb.source === 'server' && (wb.frames > b1.frames || wb.points > b1.points || wb.done) && wb.frames >= 2 && wb.play.includes('Stop watching'),
      `frames ${b1.frames} → ${wb.frames}, points ${b1.points} → ${wb.points}${wb.done ? ' (the job ended: replayed)' : ''}; button "${wb.play}"`);
    check('the watching page\'s controls show the job\'s scenario and D', wb.kind === 'lining_test' && wb.active === 'lining_test' && wb.d === '50 mm', `${wb.kind}, active ${wb.active}, D ${wb.d}`);
    // The link has no spec: the watching page has the job's spec from GET /api/jobs/{id}, its
    // explicit control included (which neither the stream nor the lattice tells).
    check('the watching page has the job\'s spec from the server', !wb.inferred && canonical(wb.request) === canonical(submitted) && !wb.statics,
      `spec from the server: ${!wb.inferred}; ${canonical(wb.request)}${canonical(wb.request) === canonical(submitted) ? ' (as submitted)' : ` (submitted ${canonical(submitted)})`}`);
    await pb.screenshot({ path: path.join(outDir, 'lab-watch.png') });
    await pb.close();

    // A lost connection reconnects and catches up: no curve point twice, frames keep coming.
    const before = ws.frames;
    await page.evaluate(() => window.dlsmLab.dropConnection());
    await page.waitForFunction((n) => (window.dlsmLab.current.reconnects || 0) >= 1 && window.dlsmLab.current.wsFrames > n + 1, before, { timeout: 120000 });
    const again = await page.evaluate(() => {
      const st = window.dlsmLab.current.data.step || [];
      let mono = true;
      for (let i = 1; i < st.length; i++) if (!(st[i] > st[i - 1])) mono = false;
      return { frames: window.dlsmLab.current.wsFrames, points: st.length, mono };
    });
    check('a dropped websocket reconnects and catches up', again.mono && again.frames > before,
      `${again.frames} frames, ${again.points} points, steps increasing: ${again.mono}`);

    // The jobs panel replays a finished job.
    const small = { scenario: { kind: 'three_point_bending' }, particle_size_mm: 20, law: { kind: 'brittle' }, stop: { cmod_mm: 0.03 } };
    const job = await page.evaluate(async (spec) => {
      const r = await fetch('/api/jobs', { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(spec) });
      const { id } = await r.json();
      for (let i = 0; i < 600; i++) {
        const j = await (await fetch(`/api/jobs/${id}`)).json();
        if (['done', 'failed', 'cancelled'].includes(j.status)) return j;
        await new Promise((res) => setTimeout(res, 200));
      }
      return { id, status: 'timeout' };
    }, small);
    check('a small job finishes on the server', job.status === 'done', `job ${job.id}: ${job.status}`);
    await page.click('#refresh-jobs');
    const btn = page.locator(`#jobs li:has(span[title="${job.id}"]) button`);
    await btn.waitFor({ timeout: 15000 });
    await btn.click();
    await page.waitForSelector('body[data-run-state="done"]', { timeout: 60000 });
    const rep = await page.evaluate(() => ({ id: window.dlsmLab.current.jobId, kind: window.dlsmLab.current.kind, frames: window.dlsmLab.current.frames.length,
      points: (window.dlsmLab.current.data.load_kN || []).length, peak: window.dlsmLab.current.summary && window.dlsmLab.current.summary.peak_load_kN,
      d: window.dlsmLab.current.request.particle_size_mm, law: window.dlsmLab.current.request.law && window.dlsmLab.current.request.law.kind }));
    check('the jobs panel replays a finished job with its spec from the server', rep.id === job.id && rep.kind === 'three_point_bending' && rep.frames >= 2 && rep.points > 5 && rep.peak > 0 &&
      rep.d === 20 && rep.law === 'brittle',
      `${rep.frames} frames, ${rep.points} points, peak ${rep.peak && rep.peak.toFixed(3)} kN; spec D ${rep.d} mm, law ${rep.law}`);
  }

  await page.screenshot({ path: path.join(outDir, 'lab-final.png') });
  const real = errors.filter((e) => !/favicon|ERR_CONNECTION_REFUSED|404/.test(e));
  check('no errors in the page', real.length === 0, real.slice(0, 3).join(' | '));
} catch (e) {
  check('browser test ran to the end', false, String(e && e.stack || e));
  if (errors.length) console.log('page errors:', errors.slice(0, 5).join(' | '));
} finally {
  await context.close();
  rmSync(userDir, { recursive: true, force: true });
}
console.log(`browser: ${passed} passed, ${failed} failed`);
process.exit(failed ? 1 : 0);
