//! Every shipped scenario loads, and every point of every shipped sweep is a valid scenario;
//! the thermal-inertial walks move as their headers say.

use isotherm::harness::scenario::HarnessScenario;
use isotherm::harness::{run, sweep};
use isotherm_sim::trajectory::Trajectory;
use std::path::{Path, PathBuf};

fn load(file: &Path) -> HarnessScenario {
    HarnessScenario::load(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

#[test]
fn shipped_scenarios_and_sweep_points_are_valid() {
    let files = run::collect(&[root()]).unwrap();
    assert!(files.len() >= 25, "expected the quickstart, self-test, stress and thermal-inertial scenarios, found {files:?}");
    let mut points = 0;
    for file in &files {
        let scenario = load(file);
        if !scenario.sweep.is_empty() {
            let jobs = sweep::jobs(&scenario, &scenario.sweep).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
            let expected: usize = scenario.sweep.iter().map(|(_, v)| v.len()).product();
            assert_eq!(jobs.len(), expected);
            points += jobs.len();
        }
    }
    assert!(points >= 4 * 4, "the stress sweeps should have several points each ({points})");
}

/// Peak |ω| of a scenario's camera over its duration, rad/s (sampled at 1 kHz: the motion is
/// band-limited far below that).
fn peak_angular_rate_rad_s(scenario: &HarnessScenario) -> f64 {
    let s = &scenario.loaded.scenario;
    let trajectory = Trajectory::new(&s.trajectory, s.seed, None).unwrap();
    trajectory.validate(s.duration_s).unwrap();
    let n = (s.duration_s * 1000.0) as usize;
    (0..=n).map(|i| trajectory.sample(i as f64 * 1e-3).angular_velocity_in_camera_rad_s.norm()).fold(0.0, f64::max)
}

#[test]
fn thermal_inertial_walks_last_30_s_and_the_fast_ones_turn_at_3_rad_s_or_more() {
    let files = run::collect(&[root().join("thermal-inertial")]).unwrap();
    assert_eq!(files.len(), 6);
    for file in &files {
        let scenario = load(file);
        let s = &scenario.loaded.scenario;
        let peak = peak_angular_rate_rad_s(&scenario);
        eprintln!("{}: peak |ω| = {peak:.2} rad/s", file.file_name().unwrap().to_string_lossy());
        assert!(s.duration_s >= 30.0 && (s.camera.width, s.camera.height) == (640, 512) && s.imu.rate_hz == 400.0);
        assert!(!s.depth.enabled);
        if file.to_string_lossy().contains("-fast") {
            assert!(peak >= 3.0, "{}: peak |ω| {peak:.2} rad/s < 3", file.display());
        }
    }
}
