//! The core's one error type: a refused spec (or calibration, or parameter request), each
//! problem naming its field, so that every surface (CLI, REST, browser) can say what to change.

use serde::de::DeserializeOwned;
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

/// Parse one JSON document into `T`, a refusal naming its field as a dotted path: where serde
/// stopped (`scenario.depth_mm` for a wrong type), with an unknown or missing field's own name
/// appended from the message. `root` names the document itself (`spec`, `body`); an unknown
/// variant of one of the `tagged` enums (internally tagged by `kind`) names that `kind`. Text
/// after the document is refused: one object per request.
pub fn from_json_named<T: DeserializeOwned>(
    text: &str,
    root: &str,
    tagged: &[&str],
) -> Result<T, SpecError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let value: T = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let named = json_error_field(&inner);
        // An unknown variant is a bad value, not a field: name the field that holds it.
        if inner.to_string().contains("unknown variant `") {
            let field = match path.as_str() {
                "." | "" => root.to_string(),
                p if tagged.contains(&p) => format!("{p}.kind"),
                p => p.to_string(),
            };
            return SpecError::single(field, inner.to_string());
        }
        let field = match (path.as_str(), named.as_deref()) {
            (".", None) | ("", None) => root.to_string(),
            (".", Some(n)) | ("", Some(n)) => n.to_string(),
            (p, None) => p.to_string(),
            (p, Some(n)) if p.ends_with(n) => p.to_string(),
            (p, Some(n)) => format!("{p}.{n}"),
        };
        SpecError::single(field, inner.to_string())
    })?;
    de.end()
        .map_err(|e| SpecError::single(root, format!("{e}: only one JSON object is allowed")))?;
    Ok(value)
}

/// The field an unknown-field, missing-field or unknown-variant message names.
fn json_error_field(e: &serde_json::Error) -> Option<String> {
    let msg = e.to_string();
    for key in ["unknown field `", "missing field `", "unknown variant `"] {
        if let Some(pos) = msg.find(key) {
            let rest = &msg[pos + key.len()..];
            if let Some(end) = rest.find('`') {
                return Some(rest[..end].to_string());
            }
        }
    }
    None
}
