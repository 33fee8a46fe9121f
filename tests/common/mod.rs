#![allow(dead_code)]
use dlsm::sim::Column;
use dlsm::{Limits, Simulation, Spec};

pub fn spec(v: serde_json::Value) -> Spec {
    serde_json::from_value(v).expect("test spec parses")
}

pub fn run(v: serde_json::Value) -> Simulation {
    let mut sim = Simulation::new(&spec(v), &Limits::default(), 1).expect("valid spec");
    sim.run();
    assert!(
        sim.summary().error.is_none(),
        "run failed: {:?}",
        sim.summary().error
    );
    sim
}

/// A run's load–CMOD curve as (CMOD mm, load kN).
pub fn cmod_load(sim: &Simulation) -> Vec<(f64, f64)> {
    let c = sim.curve();
    c.column(Column::Cmod)
        .expect("the curve has a CMOD")
        .into_iter()
        .zip(c.column(Column::Load).expect("the curve has a load"))
        .collect()
}

/// The load at a CMOD, interpolated on a curve of (CMOD, load) rising in CMOD.
pub fn load_at(curve: &[(f64, f64)], cmod: f64) -> f64 {
    let i = curve
        .iter()
        .position(|p| p.0 >= cmod)
        .expect("the curve reaches it");
    let (a, b) = (curve[i - 1], curve[i]);
    a.1 + (b.1 - a.1) * (cmod - a.0) / (b.0 - a.0)
}
