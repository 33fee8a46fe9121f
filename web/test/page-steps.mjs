// Steps on the lab's page shared by the browser test and web/test/time-runs.mjs.

/** Pick scenario `kind` at particle size `d` mm (its default D when null) and wait until the
 *  page has built that lattice and calibrated this browser for it; returns the D. */
export async function pickScenario(page, kind, d) {
  // From another scenario first, so that the click rebuilds at the scenario's default D.
  await page.click(`button[data-kind="${kind === 'uniaxial' ? 'three_point_bending' : 'uniaxial'}"]`);
  await page.click(`button[data-kind="${kind}"]`);
  if (d) {
    const [a, b] = await page.evaluate((k) => window.dlsmLab.scenarios[k].d, kind);
    await page.locator('#dsize').fill(String(Math.round(1000 * Math.log(d / a) / Math.log(b / a))));
  }
  const want = d || await page.evaluate((k) => window.dlsmLab.scenarios[k].dDefault, kind);
  await page.waitForFunction(([k, D]) => {
    const r = window.dlsmLab.current;
    return r && r.kind === k && r.lattice && r.calibrated && r.spec && r.spec.particle_size_mm === D;
  }, [kind, want], { timeout: 60000 });
  return want;
}
