//! Loading user-written TOML (scenarios and scenes): parse errors and unknown keys carry the
//! line from the TOML parser; range errors found afterwards are located by walking the
//! document for their dotted key path (`object[3].material.emissivity`).

use crate::error::{Result, SimError};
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
        line: e.span().map(|s| line_of(text, s.start)),
        message: e.message().trim().to_owned(),
    })
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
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

/// Finds the line of a dotted key path (`a.b[2].c`) in TOML text.
pub fn find_key_line(text: &str, key: &str) -> Option<usize> {
    use toml_edit::{Item, Value};
    let doc = text.parse::<toml_edit::ImDocument<String>>().ok()?;
    let mut table: &dyn toml_edit::TableLike = doc.as_table();
    let mut offset = None;
    let parts: Vec<&str> = key.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let last = n + 1 == parts.len();
        let (name, index) = match part.split_once('[') {
            Some((name, rest)) => (name, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (*part, None),
        };
        let Some((k, item)) = table.get_key_value(name) else { break };
        offset = k.span().map(|s| s.start).or(offset);
        let item = match (index, item) {
            (None, item) => item,
            (Some(i), Item::ArrayOfTables(array)) => {
                let Some(t) = array.get(i) else { break };
                offset = t.span().map(|s| s.start).or(offset);
                if last {
                    break;
                }
                table = t;
                continue;
            }
            (Some(i), Item::Value(Value::Array(array))) => {
                offset = array.get(i).and_then(|v| v.span()).map(|s| s.start).or(offset);
                break;
            }
            _ => break,
        };
        if last {
            break;
        }
        match item.as_table_like() {
            Some(t) => table = t,
            None => break,
        }
    }
    offset.map(|o| line_of(text, o))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_lines_of_nested_and_array_keys() {
        let text = "name = 'x'\n[camera]\nwidth = 3\n[camera.microbolometer]\ntau_s = -1\n[[object]]\nname='a'\n[[object]]\nname='b'\n[object.material]\nemissivity = 2\n";
        assert_eq!(find_key_line(text, "camera.microbolometer.tau_s"), Some(5));
        assert_eq!(find_key_line(text, "object[1].material.emissivity"), Some(11));
        assert_eq!(find_key_line(text, "camera.width"), Some(3));
    }
}
