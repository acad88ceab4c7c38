//! Reading a trajectory estimate (TUM: `t tx ty tz qx qy qz qw`, `world_from_camera`).
//!
//! Stricter than most tools on purpose: timestamps must increase strictly (a duplicate or a
//! step back names its line), every field must parse, and a non-finite pose is reported as
//! such, because for a SLAM it means "lost", not "malformed file". Comment lines (`#`) and
//! blank lines are skipped.

use crate::error::{HarnessError, Result};
use isotherm_sequence::records::parse_seconds;
use isotherm_sequence::{Pose, StampedPose};
use nalgebra::{Quaternion, Translation3, UnitQuaternion};
use std::path::Path;

/// A parsed estimate: poses and the 1-based line each came from.
#[derive(Debug, Clone, Default)]
pub struct EstimateFile {
    /// Poses in file order (timestamps strictly increasing).
    pub poses: Vec<StampedPose>,
    /// Line of each pose.
    pub lines: Vec<usize>,
}

/// Parses one data line into a pose.
fn parse_line(path: &Path, line: usize, trimmed: &str) -> Result<StampedPose> {
    let mut fields = [""; 8];
    let mut count = 0;
    for field in trimmed.split_ascii_whitespace() {
        if count < 8 {
            fields[count] = field;
        }
        count += 1;
    }
    if count != 8 {
        return Err(HarnessError::estimate(path, Some(line), format!("expected 8 columns (t tx ty tz qx qy qz qw), found {count}")));
    }
    let timestamp_ns =
        parse_seconds(fields[0]).ok_or_else(|| HarnessError::estimate(path, Some(line), format!("bad timestamp {:?}", fields[0])))?;
    let mut values = [0.0_f64; 7];
    for (value, field) in values.iter_mut().zip(&fields[1..]) {
        *value = field.parse().map_err(|_| HarnessError::estimate(path, Some(line), format!("not a number: {field:?}")))?;
    }
    if values.iter().any(|v| !v.is_finite()) {
        return Err(HarnessError::Estimate {
            path: path.to_path_buf(),
            line: Some(line),
            message: "non-finite pose (NaN or Inf)".into(),
            non_finite: true,
        });
    }
    let q = Quaternion::new(values[6], values[3], values[4], values[5]);
    if !(q.norm() > 1e-6) {
        return Err(HarnessError::estimate(path, Some(line), "zero quaternion"));
    }
    let pose = Pose::from_parts(Translation3::new(values[0], values[1], values[2]), UnitQuaternion::from_quaternion(q));
    Ok(StampedPose { timestamp_ns, pose })
}

/// Parses TUM text; `path` names the file in errors (the first bad line, in file order).
///
/// Lines are parsed in parallel (rayon): parsing is most of the cost of scoring a long
/// trajectory, and the result does not depend on the thread count.
pub fn parse_tum(path: &Path, text: &str) -> Result<EstimateFile> {
    use rayon::prelude::*;
    let data: Vec<(usize, &str)> =
        text.lines().enumerate().map(|(i, raw)| (i + 1, raw.trim())).filter(|(_, t)| !t.is_empty() && !t.starts_with('#')).collect();
    let parsed: Vec<Result<StampedPose>> = data.par_iter().with_min_len(4096).map(|&(line, t)| parse_line(path, line, t)).collect();
    let mut poses: Vec<StampedPose> = Vec::with_capacity(parsed.len());
    let mut lines = Vec::with_capacity(parsed.len());
    for (pose, &(line, _)) in parsed.into_iter().zip(&data) {
        let pose = pose?;
        if poses.last().is_some_and(|previous| pose.timestamp_ns <= previous.timestamp_ns) {
            return Err(HarnessError::estimate(path, Some(line), "timestamps must increase strictly (duplicate or out of order)"));
        }
        poses.push(pose);
        lines.push(line);
    }
    Ok(EstimateFile { poses, lines })
}

/// Reads a TUM estimate file.
pub fn read_tum(path: &Path) -> Result<EstimateFile> {
    let text = std::fs::read_to_string(path).map_err(|e| HarnessError::io(path, e))?;
    parse_tum(path, &text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error_line(text: &str) -> (Option<usize>, bool) {
        match parse_tum(Path::new("e.tum"), text) {
            Err(HarnessError::Estimate { line, non_finite, .. }) => (line, non_finite),
            other => panic!("expected an estimate error, got {other:?}"),
        }
    }

    #[test]
    fn parses_and_names_bad_lines() {
        let good = "# t x y z qx qy qz qw\n0.0 1 2 3 0 0 0 1\n\n0.1 1 2 3 0 0 0 2\n";
        let poses = parse_tum(Path::new("e.tum"), good).unwrap().poses;
        assert_eq!(poses.len(), 2);
        assert_eq!(poses[1].timestamp_ns, 100_000_000);
        assert!((poses[1].pose.rotation.quaternion().w - 1.0).abs() < 1e-12);
        assert_eq!(error_line("0 1 2 3 0 0 0 1\n0.1 1 2 x 0 0 0 1\n"), (Some(2), false));
        assert_eq!(error_line("0 1 2 3 0 0 0 1\n0.1 1 2 3 0 0 1\n"), (Some(2), false));
        assert_eq!(error_line("0 1 2 3 0 0 0 1\n0 1 2 3 0 0 0 1\n"), (Some(2), false));
        assert_eq!(error_line("0 1 2 3 0 0 0 1\n0.1 nan 2 3 0 0 0 1\n"), (Some(2), true));
        assert_eq!(error_line("0 1 2 3 0 0 0 0\n"), (Some(1), false));
    }
}
