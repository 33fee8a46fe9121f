//! The HTTP side: small handlers over typed extractors, one error type, state passed in.
//!
//! - [`jobs`], [`sweeps`], [`calibrations`], [`reference`]: the handlers under `/api`;
//! - [`stream`]: a job's live websocket stream (docs/stream.md);
//! - [`extract`]: request bodies ([`extract::JsonBody`]) and path ids ([`extract::JobId`]);
//! - [`error`]: the one error type and how it answers;
//! - [`access`]: the token for writes (off loopback) and the security headers.

pub mod access;
pub mod calibrations;
pub mod error;
pub mod extract;
pub mod jobs;
pub mod reference;
pub mod stream;
pub mod sweeps;
