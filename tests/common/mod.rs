#![allow(dead_code)]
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
