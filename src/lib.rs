//! # dlsm — the distinct lattice spring model for quasi-brittle crack propagation in concrete
//!
//! The core of DLSM Lab: a 2D DLSM (Li, Zhao & Lian) with the paper's misprints corrected as in
//! docs/equations.md. It has no I/O runtime and builds for `wasm32-unknown-unknown` as well as natively
//! (the `parallel` feature adds row-chunked step threads, `workers`).
//!
//! The modules follow what things are, each layer using only the ones above it
//! (`scripts/module-cycles.py` checks that no two modules import each other, however indirectly):
//! - [`error`]: the one error type, a refused field; [`simd`]: the SIMD levels and builds;
//! - [`material`], [`law`], [`params`]: macroscopic materials, bond laws, micro-parameters;
//! - [`geometry`], [`lattice`], [`cluster`]: the specimen, the triangular lattice, cluster strains;
//! - [`model`], [`kernel`], [`reference`], [`statics`], [`workers`]: flat-array model and state,
//!   the fused explicit step (and its threads), the plain step it is tested against, the static
//!   (equilibrium) solver;
//! - [`closed_form`], [`heterogeneity`], [`scenario`], [`probe`]: elastic solutions of the
//!   linings, Weibull bonds and aggregates, the four tests, probes;
//! - [`irregular`]: the irregular lattice's nodes, Delaunay bonds, Voronoi facets and mechanics
//!   (`lattice.kind: "irregular"`); [`bond_graph`]: either lattice as frames and exports draw it;
//! - [`spec`], [`sim`], [`frame`], [`export`]: the JSON spec, a run, frames, CSV/VTK output;
//! - [`calibrate`], [`bench`]: fitting ϑ and ξ to a target beam, the step's benchmark case.

pub mod bench;
pub mod bond_graph;
pub mod calibrate;
pub mod closed_form;
pub mod cluster;
pub mod error;
pub mod export;
pub mod exterior;
pub mod frame;
pub mod geometry;
pub mod heterogeneity;
pub mod irregular;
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
pub mod simd;
pub mod spec;
pub mod statics;
#[cfg(feature = "parallel")]
pub mod workers;

pub use sim::{Simulation, Summary};
pub use spec::{Limits, Spec, SpecError};
