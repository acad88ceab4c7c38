//! Locating things in user-written TOML text, for error messages that name the line: the
//! line of a byte offset (a parse error's span), of a parse error, and of a dotted key path
//! (`object[3].material.emissivity`) found by walking the document. The one implementation
//! that the scenario, scene, manifest and SLAM-configuration loaders share.

/// The 1-based line of a byte offset.
pub fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The line of a TOML parse error, where the parser gives its span.
pub fn error_line(text: &str, error: &toml::de::Error) -> Option<usize> {
    error.span().map(|s| line_of_offset(text, s.start))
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
    offset.map(|o| line_of_offset(text, o))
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
        assert_eq!(find_key_line(text, "camera.height"), Some(2), "a missing key points at its table");
    }

    #[test]
    fn parse_errors_name_their_line() {
        let text = "a = 1\nb = = 2\nc = 3\n";
        let error = text.parse::<toml::Table>().unwrap_err();
        assert_eq!(error_line(text, &error), Some(2));
        assert_eq!(line_of_offset("x\ny\nz", 4), 3);
        assert_eq!(line_of_offset("x", 99), 1);
    }
}
