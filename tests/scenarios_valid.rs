//! Every shipped scenario loads, and every point of every shipped sweep is a valid scenario;
//! the thermal-inertial walks move as their headers say; the thermal-depth generalisation suite
//! is split into its tune and held-out halves by its rule.

use isotherm::evaluation::alignment::Alignment;
use isotherm::harness::scenario::HarnessScenario;
use isotherm::harness::{run, sweep};
use isotherm_sim::scene::Scene;
use isotherm_sim::trajectory::{Speed, SpeedName, Trajectory};
use nalgebra::Vector3;
use std::collections::BTreeSet;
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
    assert!(
        files.len() >= 25 + 12,
        "expected the quickstart, self-test, stress, thermal-depth, thermal-inertial and thermal-depth-wide scenarios, found {files:?}"
    );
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

/// The classes of `scenarios/thermal-depth-wide/` in the order its split rule lists them (a
/// file's class is the first word of its name; `tools/make_thermal_depth_wide_scenarios.py`).
const WIDE_CLASSES: [&str; 8] = ["nuc", "fpn", "courtyard", "room", "textureless", "hires", "netd", "fast"];
/// Its halves, in the order the rule deals scenarios to them.
const WIDE_HALVES: [&str; 2] = ["tune", "held-out"];
/// The camera stays this far from every surface: the depth sensor's minimum range (`[depth]`
/// `min_range_m` default), so that no view starts inside or against an object.
const MIN_CLEARANCE_M: f64 = 0.3;

fn wide_root() -> PathBuf {
    root().join("thermal-depth-wide")
}

fn stem(file: &Path) -> String {
    file.file_stem().unwrap().to_string_lossy().into_owned()
}

fn wide_class(file: &Path) -> String {
    stem(file).split('-').next().unwrap().to_owned()
}

fn half_of(file: &Path) -> String {
    file.parent().unwrap().file_name().unwrap().to_string_lossy().into_owned()
}

#[test]
fn thermal_depth_wide_is_split_by_its_rule_into_disjoint_halves_covering_every_class() {
    let all = run::collect(&[wide_root()]).unwrap();
    let halves: Vec<Vec<PathBuf>> = WIDE_HALVES.iter().map(|h| run::collect(&[wide_root().join(h)]).unwrap()).collect();
    assert!(all.len() >= 12, "the wide suite has {} scenarios, expected at least 12", all.len());
    assert!(halves.iter().all(|h| !h.is_empty()), "both halves need scenarios: {halves:?}");
    assert_eq!(halves[0].len() + halves[1].len(), all.len(), "every scenario lies in tune/ or held-out/: {all:?}");
    let names = |files: &[PathBuf]| -> BTreeSet<String> { files.iter().map(|f| load(f).loaded.scenario.name.clone()).collect() };
    let stems = |files: &[PathBuf]| -> BTreeSet<String> { files.iter().map(|f| stem(f)).collect() };
    assert!(names(&halves[0]).is_disjoint(&names(&halves[1])), "a scenario name is in both halves");
    assert!(stems(&halves[0]).is_disjoint(&stems(&halves[1])), "a file name is in both halves");
    assert_eq!(names(&all).len(), all.len(), "scenario names must be unique");
    for file in &all {
        assert!(WIDE_CLASSES.contains(&wide_class(file).as_str()), "{}: unknown class", file.display());
    }
    // The rule: class by class in WIDE_CLASSES order, by file name within a class, dealt
    // alternately to tune/ and held-out/, starting with tune/.
    let mut ordered = all.clone();
    ordered.sort_by_key(|f| (WIDE_CLASSES.iter().position(|c| *c == wide_class(f)), stem(f)));
    for (k, file) in ordered.iter().enumerate() {
        assert_eq!(half_of(file), WIDE_HALVES[k % 2], "{}: the split rule puts it in {}/", file.display(), WIDE_HALVES[k % 2]);
    }
    for class in WIDE_CLASSES {
        let in_half = |h: &[PathBuf]| h.iter().filter(|f| wide_class(f) == class).count();
        let counts = [in_half(&halves[0]), in_half(&halves[1])];
        assert!(counts[0] + counts[1] > 0, "class {class} has no scenario");
        if counts[0] + counts[1] >= 2 {
            assert!(counts.iter().all(|&n| n > 0), "class {class} should be in both halves: {counts:?}");
        }
        eprintln!("{class}: {} tune, {} held-out", counts[0], counts[1]);
    }
}

/// Nearest surface to `point` at `t_s` over 26 ray directions (cube faces, edges, corners).
fn clearance_m(scene: &Scene, point: &Vector3<f64>, t_s: f64) -> f64 {
    let mut nearest = f64::INFINITY;
    for (x, y, z) in (-1..=1).flat_map(|x| (-1..=1).flat_map(move |y| (-1..=1).map(move |z| (x, y, z)))) {
        if (x, y, z) != (0, 0, 0) {
            let dir = Vector3::new(f64::from(x), f64::from(y), f64::from(z)).normalize();
            if let Some(hit) = scene.intersect(point, &dir, 1e-6, t_s) {
                nearest = nearest.min(hit.t);
            }
        }
    }
    nearest
}

/// The scene of a loaded scenario, as `isotherm generate` builds it.
fn scene_of(scenario: &HarnessScenario) -> Scene {
    let (s, base_dir) = (&scenario.loaded.scenario, &scenario.loaded.base_dir);
    match &s.scene.procedural_room {
        Some(room) => Scene::build(&isotherm_sim::scene::procedural::generate(room, s.seed), base_dir, s.seed).unwrap(),
        None => Scene::load(s.scene.file.as_deref().unwrap(), base_dir, s.seed).unwrap(),
    }
}

/// The camera's smallest clearance to any surface, its peak |ω| (rad/s) and |v| (m/s), sampled
/// every 20 ms.
fn clearance_and_peak_rates(scenario: &HarnessScenario) -> (f64, f64, f64) {
    let s = &scenario.loaded.scenario;
    let scene = scene_of(scenario);
    let trajectory = Trajectory::new(&s.trajectory, s.seed, None).unwrap();
    trajectory.validate(s.duration_s).unwrap();
    let (mut clearance, mut peak_w, mut peak_v) = (f64::INFINITY, 0.0_f64, 0.0_f64);
    for i in 0..=(s.duration_s / 0.02) as usize {
        let t_s = i as f64 * 0.02;
        let sample = trajectory.sample(t_s);
        clearance = clearance.min(clearance_m(&scene, &sample.world_from_camera.translation.vector, t_s));
        peak_w = peak_w.max(sample.angular_velocity_in_camera_rad_s.norm());
        peak_v = peak_v.max(sample.velocity_in_world_m_s.norm());
    }
    (clearance, peak_w, peak_v)
}

#[test]
fn thermal_depth_wide_scenarios_follow_thermal_depth_and_keep_the_camera_clear() {
    let all = run::collect(&[wide_root()]).unwrap();
    let mut hires = 0;
    for file in &all {
        let scenario = load(file);
        let s = &scenario.loaded.scenario;
        let what = file.display();
        assert!(scenario.loaded.text.contains("# Generated by tools/make_thermal_depth_wide_scenarios.py; do not edit by hand."), "{what}");
        assert!(scenario.slam.as_ref().is_some_and(|slam| slam.command.contains("--system pi-eat")), "{what}: [slam] system = \"pi-eat\"");
        assert_eq!(scenario.evaluation.protocol.alignment, Alignment::Se3, "{what}");
        assert!(s.seed == 11 && s.depth.enabled && s.duration_s <= 6.5, "{what}: seed 11, depth on, CI-sized");
        let slow = s.trajectory.speed == Speed::Named(SpeedName::Slow);
        let ate = scenario.criteria.iter().find(|c| c.key == "ate_rmse_m").unwrap_or_else(|| panic!("{what}: no ate_rmse_m"));
        assert_eq!((ate.success, ate.acceptable), (if slow { 0.02 } else { 0.04 }, Some(0.10)), "{what}: issue 14's criteria");
        assert!(scenario.criteria.iter().any(|c| c.key == "coverage_min" && c.success == 1.0), "{what}: every frame tracked");
        if wide_class(file) == "hires" {
            hires += 1;
            assert_eq!((s.camera.width, s.camera.height, s.camera.rate_hz), (640, 512, 60.0), "{what}");
        } else {
            assert_eq!((s.camera.width, s.camera.height, s.camera.rate_hz), (320, 256, 30.0), "{what}");
        }
        // `--seeds 2` (seeds 11 and 12) draws other procedural rooms and handheld shakes.
        for seed in [11, 12] {
            let mut scenario = scenario.clone();
            scenario.loaded.scenario.seed = seed;
            let (clearance, peak_w, peak_v) = clearance_and_peak_rates(&scenario);
            eprintln!("{} (seed {seed}): clearance {clearance:.2} m, peak |ω| {peak_w:.2} rad/s, peak |v| {peak_v:.2} m/s", stem(file));
            assert!(clearance >= MIN_CLEARANCE_M, "{what} (seed {seed}): the camera comes within {clearance:.2} m of a surface");
        }
    }
    assert_eq!(hires, 1, "exactly one 640×512 scenario");
}
