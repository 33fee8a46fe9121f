// The browser lab in headless Chromium (Debian's /usr/bin/chromium, driven by playwright-core):
// load the page, run a small beam in the browser to the end, check the curve and the canvas, move
// sliders, (with a job server) submit a lining job and watch frames arrive, take screenshots.
//
//   node web/test/browser.test.mjs BASE_URL [--server]
// Prints one line per check and "browser: N passed, M failed"; exits non-zero on any failure.

import { chromium } from 'playwright-core';
import { mkdirSync, mkdtempSync, rmSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const base = process.argv[2] || 'http://127.0.0.1:8765/';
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
  await p4.waitForFunction(() => { const r = window.dlsmLab.current; return r && r.kind === 'lining_test' && r.lattice; }, null, { timeout: 30000 });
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
  await p4.close();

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
      points: (window.dlsmLab.current.data.load_kN || []).length, peak: window.dlsmLab.current.summary && window.dlsmLab.current.summary.peak_load_kN }));
    check('the jobs panel replays a finished job', rep.id === job.id && rep.kind === 'three_point_bending' && rep.frames >= 2 && rep.points > 5 && rep.peak > 0,
      `${rep.frames} frames, ${rep.points} points, peak ${rep.peak && rep.peak.toFixed(3)} kN`);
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
