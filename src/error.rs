//! The core's one error type: a refused spec (or calibration, or parameter request), each
//! problem naming its field, so that every surface (CLI, REST, browser) can say what to change.

use serde::{Deserialize, Serialize};
use std::fmt;

/// One refused field.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FieldError {
    /// Dotted path, e.g. `scenario.notch_depth_mm`.
    pub field: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// Every problem found in a spec, each naming its field.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
pub struct SpecError {
    pub errors: Vec<FieldError>,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{}: {}", e.field, e.message)?;
        }
        Ok(())
    }
}

impl SpecError {
    pub fn single(field: impl Into<String>, message: impl Into<String>) -> Self {
        SpecError {
            errors: vec![FieldError {
                field: field.into(),
                message: message.into(),
            }],
        }
    }
}
