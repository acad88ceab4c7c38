//! Loading user-written TOML (scenarios and scenes): parse errors and unknown keys carry the
//! line from the TOML parser; range errors found afterwards are located by walking the
//! document for their dotted key path (`object[3].material.emissivity`).

use crate::error::{Result, SimError};
use isotherm_sequence::toml_text::{error_line, find_key_line};
use serde::de::DeserializeOwned;
use std::path::Path;

/// Reads and deserialises a TOML file.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<(T, String)> {
    let text = std::fs::read_to_string(path).map_err(|e| SimError::io(path, e))?;
    let value = parse_toml(path, &text)?;
    Ok((value, text))
}

/// Deserialises TOML text, naming `path` in errors.
pub fn parse_toml<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| SimError::Parse {
        file: path.to_path_buf(),
        line: error_line(text, &e),
        message: e.message().trim().to_owned(),
    })
}

/// Fills in the file and line of a [`SimError::Config`] from the source text.
pub fn locate(error: SimError, path: &Path, text: &str) -> SimError {
    match error {
        SimError::Config { key, message, line, file } if file.as_os_str().is_empty() => {
            let found = line.or_else(|| find_key_line(text, &key));
            SimError::Config { file: path.to_path_buf(), line: found, key, message }
        }
        other => other,
    }
}
