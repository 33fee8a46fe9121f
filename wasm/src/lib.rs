//! The DLSM core in WebAssembly: what the browser lab's Web Worker drives.
//!
//! A [`Lab`] is one run built from the same JSON spec as `dlsm run`. The worker steps it in
//! batches and, between batches, hands the page the latest damage frame (the core's binary
//! encoding, `src/frame.rs`), the curve points recorded since the last call and, at the end, the
//! summary. [`params`] is the micro-parameter calculator behind the sliders.
//!
//! Everything that crosses into JavaScript is either bytes (`Uint8Array`), a flat `Float64Array`
//! or a JSON string, so the JavaScript side needs no generated classes besides `Lab`.

use dlsm::frame::{encode_lattice, Snapshot};
use dlsm::model::Dof;
use dlsm::{Limits, Simulation, Spec, SpecError};
use serde::Serialize;
use wasm_bindgen::prelude::*;

/// Largest lattice (sites of the bounding grid) a browser run may have: memory and patience.
pub const BROWSER_MAX_SITES: u64 = 250_000;

/// The limits a spec must fit to run in the browser.
pub fn browser_limits() -> Limits {
    Limits {
        max_sites: BROWSER_MAX_SITES,
        ..Limits::default()
    }
}

/// The field errors of a refused spec, as the JSON text `{"errors": [{"field", "message"}]}`.
fn spec_error_json(e: &SpecError) -> String {
    serde_json::to_string(e).unwrap_or_else(|_| "{\"errors\":[]}".into())
}

/// A refused spec as a JavaScript `Error` whose message lists every field and whose `fields`
/// property holds the errors as objects (parsed from JSON on the JS side: `JSON.parse(e.fields)`).
fn spec_error_js(e: &SpecError) -> JsValue {
    let err = js_error(&e.to_string());
    let _ = set_property(&err, "fields", &JsValue::from_str(&spec_error_json(e)));
    err
}

#[wasm_bindgen]
extern "C" {
    #[wasm_bindgen(js_name = Error)]
    fn new_js_error(message: &str) -> JsValue;
    #[wasm_bindgen(js_namespace = Reflect, js_name = set, catch)]
    fn reflect_set(target: &JsValue, key: &JsValue, value: &JsValue) -> Result<bool, JsValue>;
}

fn js_error(message: &str) -> JsValue {
    #[cfg(target_arch = "wasm32")]
    {
        new_js_error(message)
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        let _ = message;
        JsValue::NULL
    }
}

fn set_property(target: &JsValue, key: &str, value: &JsValue) -> Result<bool, JsValue> {
    #[cfg(target_arch = "wasm32")]
    {
        reflect_set(target, &JsValue::from_str(key), value)
    }
    #[cfg(not(target_arch = "wasm32"))]
    {
        let _ = (target, key, value);
        Ok(false)
    }
}

/// Parse and validate a spec for the browser; the native side of [`Lab::new`].
pub fn build_simulation(spec_json: &str) -> Result<Simulation, SpecError> {
    let spec = Spec::from_json(spec_json)?;
    Simulation::new(&spec, &browser_limits(), 1)
}

/// One run in the browser.
#[wasm_bindgen]
pub struct Lab {
    sim: Simulation,
    /// Curve rows already handed out by [`Lab::new_points`].
    points_sent: usize,
    /// Snapshots recorded by the run and not yet handed out.
    pending: std::collections::VecDeque<Snapshot>,
}

#[wasm_bindgen]
impl Lab {
    /// Build a run from a JSON spec; a bad spec throws an `Error` naming every refused field.
    #[wasm_bindgen(constructor)]
    pub fn new(spec_json: &str) -> Result<Lab, JsValue> {
        let sim = build_simulation(spec_json).map_err(|e| spec_error_js(&e))?;
        Ok(Lab {
            sim,
            points_sent: 0,
            pending: Default::default(),
        })
    }

    /// Take up to `batch` steps; returns how many were taken (0 once the run has ended).
    pub fn step(&mut self, batch: u32) -> u32 {
        let n = self.sim.advance(batch as u64) as u32;
        self.pending.extend(self.sim.take_frames());
        while self.pending.len() > 4096 {
            self.pending.pop_front();
        }
        n
    }

    pub fn running(&self) -> bool {
        self.sim.is_running()
    }

    /// 0–1 towards the nearest stop criterion.
    pub fn progress(&self) -> f64 {
        self.sim.progress()
    }

    /// Steps taken so far.
    pub fn steps(&self) -> f64 {
        self.sim.step() as f64
    }

    /// Bonds in the lattice (for throughput figures).
    pub fn bonds(&self) -> u32 {
        self.sim.bonds() as u32
    }

    /// The static lattice (kind-1 message: particle positions in mm, bond end points).
    pub fn lattice(&self) -> Vec<u8> {
        encode_lattice(&self.sim.bond_graph())
    }

    /// The current state as a keyframe (kind 2: damage per bond, displacements in mm).
    pub fn frame(&self) -> Vec<u8> {
        self.sim.snapshot().encode_keyframe()
    }

    /// The oldest recorded snapshot not yet handed out, as a keyframe; `undefined` when none.
    pub fn next_recorded_frame(&mut self) -> Option<Vec<u8>> {
        self.pending.pop_front().map(|s| s.encode_keyframe())
    }

    /// The curve's column names (JSON array of strings, units in the names).
    pub fn columns(&self) -> String {
        serde_json::to_string(&self.sim.curve().columns).unwrap_or_default()
    }

    /// Curve rows recorded since the last call, flattened row by row (`columns().length` per row).
    pub fn new_points(&mut self) -> Vec<f64> {
        let rows = &self.sim.curve().rows;
        let out: Vec<f64> = rows[self.points_sent.min(rows.len())..]
            .iter()
            .flatten()
            .copied()
            .collect();
        self.points_sent = rows.len();
        out
    }

    /// `summary.json` of the run so far (JSON text; `wall_seconds` is for the caller to fill in).
    pub fn summary(&self) -> String {
        serde_json::to_string(&self.sim.summary()).unwrap_or_default()
    }

    /// The spec with every default written out (JSON text).
    pub fn filled_spec(&self) -> String {
        serde_json::to_string(&self.sim.spec).unwrap_or_default()
    }

    /// Supports, loads and measuring points for the view (JSON text), see [`markers`].
    pub fn markers(&self) -> String {
        serde_json::to_string(&markers(&self.sim)).unwrap_or_default()
    }

    /// The names of the lattice's materials (JSON array of strings), indexed by the material
    /// byte of each particle in [`Lab::lattice`]: e.g. `["concrete", "rock"]`, see
    /// [`material_names`].
    pub fn materials(&self) -> String {
        serde_json::to_string(&material_names(&self.sim)).unwrap_or_default()
    }
}

/// The scenario's material names in index order ("concrete" or "mortar" first, then
/// "aggregate", "bearing", "rock" where the scenario has them): what the view tints by.
pub fn material_names(sim: &Simulation) -> Vec<String> {
    sim.setup.materials.iter().map(|m| m.name.clone()).collect()
}

/// Where a marker is drawn: a particle (index in the lattice message's order) and its position.
#[derive(Serialize, Debug, PartialEq)]
pub struct Marker {
    pub particle: u32,
    pub x_mm: f64,
    pub y_mm: f64,
}

/// What the view marks on the specimen.
#[derive(Serialize, Debug, Default, PartialEq)]
pub struct Markers {
    /// Both directions held.
    pub fixed: Vec<Marker>,
    /// One direction held: rollers; `axis` 0 = x held, 1 = y held.
    pub rollers: Vec<(Marker, u8)>,
    /// Prescribed-velocity particles with their direction (unit vector) of loading.
    pub loads: Vec<(Marker, [f64; 2])>,
    /// Measuring points: name and the particles of the gauge (two ends).
    pub gauges: Vec<(String, Marker, Marker)>,
}

/// Boundary conditions and probes of a run, in the lattice message's particle order.
pub fn markers(sim: &Simulation) -> Markers {
    let engine = sim.engine();
    let index = engine.frame_index();
    let graph = sim.bond_graph();
    let at = |s: usize| {
        let k = index[s];
        Marker {
            particle: k,
            x_mm: graph.x[k as usize] * 1e3,
            y_mm: graph.y[k as usize] * 1e3,
        }
    };
    let mut m = Markers::default();
    for (s, rule) in engine.boundary() {
        let v = |d: Dof| match d {
            Dof::Velocity(v) => v,
            _ => 0.0,
        };
        let (vx, vy) = (v(rule.x), v(rule.y));
        if vx != 0.0 || vy != 0.0 {
            let n = (vx * vx + vy * vy).sqrt();
            m.loads.push((at(s), [vx / n, vy / n]));
            continue;
        }
        let held = |d: Dof| matches!(d, Dof::Fixed | Dof::Velocity(_));
        match (held(rule.x), held(rule.y)) {
            (true, true) => m.fixed.push(at(s)),
            (true, false) => m.rollers.push((at(s), 0)),
            (false, true) => m.rollers.push((at(s), 1)),
            (false, false) => {}
        }
    }
    let p = &sim.setup.probes;
    for (name, pair) in [
        ("CMOD", p.cmod),
        ("strain gauge", p.gauge),
        ("axial gauge", p.axial),
        ("lateral gauge", p.lateral),
    ] {
        if let Some(q) = pair {
            m.gauges.push((name.to_string(), at(q.a), at(q.b)));
        }
    }
    m
}

/// The micro-parameters for the sliders (JSON text): u' (mm), δ1, δ2, u_n* (mm), u_f (mm),
/// k_n and k_s (N/m), and the material's E (GPa), ν, σ_t (MPa), G_F (N/m).
///
/// `plane` is `"stress"` or `"strain"`; a bad argument throws an `Error` saying which.
#[wasm_bindgen]
pub fn params(
    grade: &str,
    particle_size_mm: f64,
    theta: f64,
    xi: f64,
    gamma: f64,
    plane: &str,
    thickness_mm: f64,
) -> Result<String, JsValue> {
    params_json(
        grade,
        particle_size_mm,
        theta,
        xi,
        gamma,
        plane,
        thickness_mm,
    )
    .map_err(|e| js_error(&e))
}

/// The native side of [`params`]: the core's calculator, its errors as `field: message` lines.
pub fn params_json(
    grade: &str,
    d_mm: f64,
    theta: f64,
    xi: f64,
    gamma: f64,
    plane: &str,
    thickness_mm: f64,
) -> Result<String, String> {
    let q = dlsm::params::ParamsQuery {
        grade,
        particle_size_mm: d_mm,
        theta,
        xi,
        gamma,
        plane,
        thickness_mm,
    };
    let report = q.report().map_err(|e| e.to_string())?;
    Ok(serde_json::to_string(&report).expect("the report serialises"))
}

/// Size of the lattice a spec would build, without building it (JSON text):
/// `{"sites", "max_sites", "fits", "errors"}` where `errors` are the spec's field errors, if any.
#[wasm_bindgen]
pub fn check_spec(spec_json: &str) -> String {
    check_spec_json(spec_json)
}

/// The native side of [`check_spec`].
pub fn check_spec_json(spec_json: &str) -> String {
    let (sites, control, errors) = match Spec::from_json(spec_json) {
        Ok(spec) => (
            spec.estimated_sites(),
            Some(spec.loading_control()),
            spec.validate(&browser_limits()).err().map(|e| e.errors),
        ),
        Err(e) => (f64::NAN, None, Some(e.errors)),
    };
    serde_json::json!({
        "sites": if sites.is_finite() { sites } else { 0.0 },
        // The loading control the run gets (the spec's, or the scenario's default).
        "control": control,
        "max_sites": BROWSER_MAX_SITES,
        "fits": errors.is_none(),
        "errors": errors.unwrap_or_default(),
    })
    .to_string()
}

/// The crate's wasm-bindgen version, for the page's "about" line.
#[wasm_bindgen]
pub fn version() -> String {
    env!("CARGO_PKG_VERSION").into()
}

/// The kernel benchmark of `dlsm bench` (the same block, state and step), for timing the WASM
/// build against the native one: `scripts/bench-wasm.sh` times `run` with `performance.now()`.
#[wasm_bindgen]
pub struct Bench {
    case: dlsm::bench::BenchCase,
}

#[wasm_bindgen]
impl Bench {
    #[wasm_bindgen(constructor)]
    pub fn new(bonds: u32) -> Result<Bench, JsValue> {
        let case = dlsm::bench::BenchCase::new(bonds as usize, 1).map_err(JsValue::from)?;
        Ok(Bench { case })
    }

    /// Take `steps` full steps.
    pub fn run(&mut self, steps: u32) {
        self.case.run(steps as u64);
    }

    pub fn bonds(&self) -> u32 {
        self.case.bonds() as u32
    }
}

/// The irregular lattice's bench block stretched past its peak (`IrregularBenchCase::cracking`):
/// `fingerprint` after the same steps must read as natively (wasm/tests/wasm_matches_native.rs).
#[wasm_bindgen]
pub struct IrregularBench {
    case: dlsm::bench::IrregularBenchCase,
}

#[wasm_bindgen]
impl IrregularBench {
    #[wasm_bindgen(constructor)]
    pub fn new(bonds: u32) -> Result<IrregularBench, JsValue> {
        let case = dlsm::bench::IrregularBenchCase::cracking(bonds as usize, 1)
            .map_err(|e| JsValue::from(e.as_str()))?;
        Ok(IrregularBench { case })
    }

    pub fn run(&mut self, steps: u32) {
        self.case.run(steps as u64);
    }

    pub fn fingerprint(&self) -> String {
        self.case.fingerprint()
    }

    pub fn model_fingerprint(&self) -> String {
        self.case.model_fingerprint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lining in rock names its two materials, and its lattice holds particles of both.
    #[test]
    fn material_names_index_the_lattice() {
        let sim =
            build_simulation(r#"{"scenario":{"kind":"lining_in_rock"},"particle_size_mm":100}"#)
                .unwrap();
        let names = material_names(&sim);
        assert_eq!(names, ["concrete", "rock"]);
        let used: std::collections::BTreeSet<u8> = sim.bond_graph().material.into_iter().collect();
        assert_eq!(used.into_iter().collect::<Vec<_>>(), [0, 1]);
    }

    /// Aggregates come in as a second material of the concrete, before the rock.
    #[test]
    fn aggregates_are_named_between_mortar_and_rock() {
        let sim = build_simulation(
            r#"{"scenario":{"kind":"lining_in_rock"},"particle_size_mm":100,
                "heterogeneity":{"aggregates":{"diameter_mm":250,"area_fraction":0.3}}}"#,
        )
        .unwrap();
        assert_eq!(material_names(&sim), ["mortar", "aggregate", "rock"]);
    }
}

/// The irregular lattice's bench block with the candidate mechanics (vector springs and a Voronoi
/// volumetric term), stretched past its peak (`VolumetricBenchCase::cracking`): `fingerprint`
/// after the same steps must read as natively (wasm/tests/wasm_matches_native.rs).
#[wasm_bindgen]
pub struct VolumetricBench {
    case: dlsm::bench::VolumetricBenchCase,
}

#[wasm_bindgen]
impl VolumetricBench {
    #[wasm_bindgen(constructor)]
    pub fn new(bonds: u32) -> Result<VolumetricBench, JsValue> {
        let case = dlsm::bench::VolumetricBenchCase::cracking(bonds as usize, 1)
            .map_err(|e| JsValue::from(e.as_str()))?;
        Ok(VolumetricBench { case })
    }

    pub fn run(&mut self, steps: u32) {
        self.case.run(steps as u64);
    }

    pub fn fingerprint(&self) -> String {
        self.case.fingerprint()
    }
}
