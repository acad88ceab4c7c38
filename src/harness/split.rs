//! Splitting a scenario file into the simulator's part and the harness's tables
//! (`[slam]`, `[evaluation]`, `[criteria]`, `[sweep]`): the simulator parses only the rest,
//! so each layer parses only what it owns.
//!
//! The tables are removed with `toml_edit`, which keeps every other line verbatim; the
//! simulator's text is therefore a subsequence of the file's lines, and a line the simulator
//! names is mapped back to the file's by matching lines in order.

use isotherm_sim::error::SimError;

/// The tables the harness owns, in the order of [`Split::tables`].
pub const HARNESS_TABLES: [&str; 4] = ["slam", "evaluation", "criteria", "sweep"];

/// A scenario file split in two.
#[derive(Debug, Clone)]
pub struct Split {
    /// The file without the harness tables.
    pub simulator_text: String,
    /// The file's 1-based line of each line of `simulator_text`.
    file_line: Vec<usize>,
    /// The harness tables (`slam`, `evaluation`, `criteria`, `sweep`), where present.
    pub tables: [Option<toml::Table>; 4],
}

/// Splits `text`. Text that does not parse is passed on whole: the simulator's parser then
/// reports the error with its line. A harness key that is not a table is an error naming it.
pub fn split(text: &str) -> Result<Split, &'static str> {
    let whole = || Split { simulator_text: text.to_owned(), file_line: (1..=text.lines().count()).collect(), tables: Default::default() };
    let (Ok(mut doc), Ok(mut table)) = (text.parse::<toml_edit::DocumentMut>(), text.parse::<toml::Table>()) else { return Ok(whole()) };
    let mut tables: [Option<toml::Table>; 4] = Default::default();
    for (name, slot) in HARNESS_TABLES.iter().zip(&mut tables) {
        doc.remove(name);
        *slot = match table.remove(*name) {
            Some(toml::Value::Table(t)) => Some(t),
            Some(_) => return Err(name),
            None => None,
        };
    }
    let simulator_text = doc.to_string();
    let file_line = match_lines(text, &simulator_text);
    Ok(Split { simulator_text, file_line, tables })
}

/// For each line of `sub` (a subsequence of `text`'s lines), its 1-based line in `text`.
fn match_lines(text: &str, sub: &str) -> Vec<usize> {
    let lines: Vec<&str> = text.lines().collect();
    let mut next = 0;
    sub.lines()
        .map(|line| {
            let found = lines[next.min(lines.len())..].iter().position(|l| *l == line).map(|i| next + i);
            let at = found.unwrap_or(next.min(lines.len().saturating_sub(1)));
            next = at + 1;
            at + 1
        })
        .collect()
}

impl Split {
    /// The error with its line mapped from the simulator's text to the file's.
    pub fn relocate(&self, error: SimError) -> SimError {
        let map = |line: Option<usize>| line.map(|l| self.file_line.get(l.wrapping_sub(1)).copied().unwrap_or(l));
        match error {
            SimError::Config { file, line, key, message } => SimError::Config { file, line: map(line), key, message },
            SimError::Parse { file, line, message } => SimError::Parse { file, line: map(line), message },
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "name = \"x\"\n# the system\n[slam]\nsystem = \"pi-eat\"\n\n[camera]\nwidth = 3\n[criteria]\nate_rmse_m = 0.1\n[imu]\nrate_hz = -1\n";

    #[test]
    fn the_harness_tables_are_taken_out_and_lines_map_back() {
        let split = split(TEXT).unwrap();
        assert!(!split.simulator_text.contains("slam") && !split.simulator_text.contains("criteria"), "{}", split.simulator_text);
        assert!(split.simulator_text.contains("width = 3") && split.simulator_text.contains("rate_hz = -1"));
        let [slam, evaluation, criteria, sweep] = &split.tables;
        assert_eq!(slam.as_ref().and_then(|t| t.get("system")).and_then(|v| v.as_str()), Some("pi-eat"));
        assert!(criteria.as_ref().is_some_and(|t| t.contains_key("ate_rmse_m")));
        assert!(evaluation.is_none() && sweep.is_none());
        let sim_line = split.simulator_text.lines().position(|l| l == "rate_hz = -1").unwrap() + 1;
        let error = SimError::Config { file: "s.toml".into(), line: Some(sim_line), key: "imu.rate_hz".into(), message: String::new() };
        match split.relocate(error) {
            SimError::Config { line, .. } => assert_eq!(line, Some(11)),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn text_that_does_not_parse_goes_to_the_simulator_whole() {
        assert_eq!(split("slam = 3\n").unwrap_err(), "slam");
        let split = split("a = [\n").unwrap();
        assert_eq!(split.simulator_text, "a = [\n");
        assert!(split.tables.iter().all(Option::is_none));
    }
}
