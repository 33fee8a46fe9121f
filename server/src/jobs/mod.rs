//! Running jobs: the runner claims them from the store and runs each on its own OS thread; the
//! lease loop ([`lease`]) is written once, and the kinds of job sit on top of it:
//!
//! - [`simulate`]: a run of a spec (a sweep is a set of these);
//! - [`calibrate`]: the ϑ, ξ search, its trials one after another.

pub mod calibrate;
pub mod lease;
pub mod runner;
pub mod simulate;

pub use lease::Published;
pub use runner::{LiveJobs, Runner};
