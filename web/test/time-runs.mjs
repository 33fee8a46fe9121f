// Time runs in the page as a teacher would start them (headless Chromium, the browser test's
// settings): each scenario picked, D set, Play pressed, until done. Prints per run the page's
// estimate, Play-to-done (the test's clock and the page's own), the worker's wall and stepping
// time, the steps and the calibration speed: the figures behind web/js/estimate.js's COST.
//   node web/test/time-runs.mjs BASE_URL lining_in_rock,lining_in_rock:90,uniaxial:5
import { chromium } from 'playwright-core';
import { pickScenario } from './page-steps.mjs';
import { mkdtempSync } from 'node:fs';
import os from 'node:os';
import path from 'node:path';
const base = process.argv[2];
const userDir = mkdtempSync(path.join(os.tmpdir(), 'probe-'));
const context = await chromium.launchPersistentContext(userDir, {
  viewport: { width: 1600, height: 960 }, deviceScaleFactor: 1,
  executablePath: '/usr/bin/chromium', headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update',
    '--no-first-run', '--disable-sync', '--disable-quic', '--enable-unsafe-swiftshader', '--use-angle=swiftshader'],
});
const pe = await context.newPage();
await pe.goto(base);
await pe.waitForSelector('body[data-ready="1"]', { timeout: 30000 });
await pe.waitForFunction(() => window.dlsmLab.current && window.dlsmLab.current.lattice, null, { timeout: 30000 });
for (const item of (process.argv[3] || 'lining_in_rock').split(',')) {
  const [kind, dArg] = item.split(':');
  const d = dArg ? Number(dArg) : null;
  const want = await pickScenario(pe, kind, d);
  const info = await pe.evaluate(() => document.getElementById('dsize-info').textContent);
  await pe.evaluate(() => {
    window.__t = {};
    document.getElementById('play').addEventListener('click', () => { window.__t.click = performance.now(); }, { capture: true, once: true });
    new MutationObserver(() => { if (document.body.dataset.runState === 'done') window.__t.done = performance.now(); }).observe(document.body, { attributes: true });
  });
  const t = Date.now();
  await pe.click('#play');
  await pe.waitForSelector('body[data-run-state="done"]', { timeout: 240000 });
  const measured = (Date.now() - t) / 1000;
  const sm = await pe.evaluate(() => window.dlsmLab.current.summary);
  console.log('  page Play→done (s)', await pe.evaluate(() => (window.__t.done - window.__t.click) / 1000));
  console.log(kind, want, 'bonds', await pe.evaluate(() => window.dlsmLab.current.lattice.bonds), 'info', info, 'measured', measured, 'wall', sm.wall_seconds, 'compute', sm.compute_seconds, 'steps', sm.steps, 'rate', await pe.evaluate(() => window.dlsmLab.measuredRate));
}
await context.close();
