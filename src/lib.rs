//! # dlsm — the distinct lattice spring model for quasi-brittle crack propagation in concrete
//!
//! The core of DLSM Lab: a 2D DLSM (Li, Zhao & Lian) with the paper's misprints corrected as in
//! docs/equations.md. It has no I/O runtime and builds for `wasm32-unknown-unknown` as well as natively
//! (the `parallel` feature adds row-chunked step threads, `workers`).
//!
//! The modules follow what things are:
//! - [`material`], [`params`], [`law`]: macroscopic materials, micro-parameters, bond laws;
//! - [`geometry`], [`lattice`], [`cluster`]: the specimen, the triangular lattice, cluster strains;
//! - [`model`], [`kernel`], [`reference`]: flat-array model and state, the fused step, the plain step;
//! - [`heterogeneity`], [`scenario`], [`probe`]: Weibull bonds and aggregates, the four tests, probes;
//! - [`spec`], [`sim`], [`frame`], [`export`]: the JSON spec, a run, frames, CSV/VTK output.

pub mod bench;
pub mod calibrate;
pub mod closed_form;
pub mod cluster;
pub mod export;
pub mod frame;
pub mod geometry;
pub mod heterogeneity;
pub mod kernel;
pub mod lattice;
pub mod law;
pub mod material;
pub mod model;
pub mod params;
pub mod probe;
pub mod reference;
pub mod scenario;
pub mod sim;
pub mod spec;
pub mod statics;
#[cfg(feature = "parallel")]
pub mod workers;

pub use sim::{Simulation, Summary};
pub use spec::{Limits, Spec, SpecError};
