//! Helpers shared by the integration tests: temporary directories and small scenarios.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs the `isotherm` binary: (success, stdout, stderr); a panic fails the test.
pub fn isotherm(args: &[&str]) -> (bool, String, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_isotherm")).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (output.status.success(), String::from_utf8_lossy(&output.stdout).into_owned(), stderr)
}

/// A path as `&str` (test paths are UTF-8).
pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A fresh temporary directory, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("isotherm-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
    pub fn path(&self) -> &Path {
        &self.0
    }
    pub fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A small, fast scenario (office, 64×48, 4 frames) as TOML text.
pub fn small_scenario() -> String {
    r#"
name = "small"
seed = 3
duration_s = 0.134

[scene]
file = "builtin:office"

[trajectory.orbit]
center_m = [0.0, 0.0, 0.9]
radius_m = 2.2
height_m = 1.5
period_s = 20.0

[trajectory.handheld]
translation_rms_m = 0.005

[camera]
width = 64
height = 48
hfov_deg = 50.0

[camera.microbolometer]
tau_s = 0.008
line_time_s = 27.8e-6
"#
    .to_owned()
}

/// The medium handheld office orbit of the SLAM tests (seed 7, 30 Hz, 50° HFOV) as TOML text,
/// `extra` tables appended (camera sub-tables, depth, output).
pub fn office_orbit_scenario(name: &str, duration_s: f64, [width, height]: [u32; 2], extra: &str) -> String {
    format!(
        r#"
name = "{name}"
seed = 7
duration_s = {duration_s:?}

[scene]
file = "builtin:office"

[trajectory]
speed = "medium"

[trajectory.orbit]
center_m = [0.0, 0.0, 0.9]
radius_m = 2.2
height_m = 1.5
period_s = 20.0
phase_deg = -90.0

[trajectory.handheld]
translation_rms_m = 0.006
rotation_rms_deg = 0.6
bandwidth_hz = 2.5

[camera]
rate_hz = 30.0
width = {width}
height = {height}
hfov_deg = 50.0
{extra}"#
    )
}

/// The slow desk shake of the SLAM tests (office, seed 5, 30 Hz, 50° HFOV, depth on) as TOML
/// text.
pub fn desk_shake_scenario(name: &str, duration_s: f64, [width, height]: [u32; 2]) -> String {
    format!(
        r#"
name = "{name}"
seed = 5
duration_s = {duration_s}

[scene]
file = "builtin:office"

[trajectory]
speed = "slow"

[trajectory.xyz_shake]
center_m = [0.5, -2.0, 1.5]
look_at_m = [0.0, 0.0, 0.85]
amplitude_m = [0.12, 0.04, 0.06]
frequency_hz = [0.25, 0.2, 0.3]

[camera]
rate_hz = 30.0
width = {width}
height = {height}
hfov_deg = 50.0

[depth]
enabled = true
"#
    )
}

/// Every file under `dir`, recursively, sorted (for byte-for-byte comparisons of outputs).
pub fn files(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let p = entry.path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.push(p);
        }
    }
    out.sort();
    out
}
