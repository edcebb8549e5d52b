//! Reading JSON input from a file or stdin, with errors that name the offending field.

use serde::de::DeserializeOwned;
use std::io::Read;
use std::path::Path;

/// A user-facing input problem: printed as one line, exit code 2.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The input could not be read at all.
    #[error("cannot read {source_name}: {message}")]
    Read {
        /// `stdin` or the path.
        source_name: String,
        /// The IO error.
        message: String,
    },
    /// The JSON does not parse or does not have the expected shape.
    #[error("invalid input at {field}: {message}")]
    Shape {
        /// Path of the field, for example `plan[3][1]` (`.` for the whole document).
        field: String,
        /// What serde found wrong.
        message: String,
    },
    /// The values are well-formed JSON but fail validation.
    #[error("invalid input: {0}")]
    Invalid(#[from] l2e_core::Error),
}

/// Reads `path` (`-` for stdin) and deserialises it, naming the field on error.
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, InputError> {
    let (name, text) = if path.as_os_str() == "-" {
        let mut s = String::new();
        std::io::stdin()
            .read_to_string(&mut s)
            .map_err(|e| InputError::Read {
                source_name: "stdin".into(),
                message: e.to_string(),
            })?;
        ("stdin".to_owned(), s)
    } else {
        let s = std::fs::read_to_string(path).map_err(|e| InputError::Read {
            source_name: path.display().to_string(),
            message: e.to_string(),
        })?;
        (path.display().to_string(), s)
    };
    parse_json(&text).map_err(|e| match e {
        InputError::Read { message, .. } => InputError::Read {
            source_name: name,
            message,
        },
        other => other,
    })
}

/// Deserialises JSON text, naming the field on error.
pub fn parse_json<T: DeserializeOwned>(text: &str) -> Result<T, InputError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        // serde_json appends "at line L column C"; keep it, it helps locate the field.
        InputError::Shape {
            field,
            message: inner.to_string(),
        }
    })
}

/// Checks that `rows` has rows of exactly `dim` finite numbers, naming `name[i]` or `name[i][j]` on error,
/// and returns them flattened row-major.
pub fn flatten_rows(
    name: &str,
    rows: &[Vec<f32>],
    dim: usize,
) -> Result<Vec<f32>, l2e_core::Error> {
    let mut out = Vec::with_capacity(rows.len() * dim);
    for (i, row) in rows.iter().enumerate() {
        if row.len() != dim {
            return Err(l2e_core::Error::invalid(
                format!("{name}[{i}]"),
                format!("expected {dim} numbers, got {}", row.len()),
            ));
        }
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(l2e_core::Error::invalid(
                format!("{name}[{i}][{j}]"),
                "not a finite number",
            ));
        }
        out.extend_from_slice(row);
    }
    Ok(out)
}
