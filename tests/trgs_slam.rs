//! `isotherm slam --system trgs` end to end on a short simulated office sequence (3 s of a
//! medium-speed shake, 320×256 block-averaged to 160×128, 200 Hz IMU): every output is written,
//! the trajectory is scored against the exact ground truth (Sim(3): 3 s is before the IMU
//! initialisation, so the scale is still the map's), the run is byte-identical with 1 and 2
//! threads, and a bad configuration is rejected with its file, line and key.

mod common;
use common::{isotherm, s, TempDir};
use std::path::Path;

const SCENARIO: &str = r#"
name = "trgs-smoke"
seed = 5
duration_s = 3.0

[scene]
file = "builtin:office"

[trajectory]
speed = "medium"

[trajectory.xyz_shake]
center_m = [0.5, -2.0, 1.5]
look_at_m = [0.0, 0.0, 0.85]
amplitude_m = [0.25, 0.10, 0.12]
frequency_hz = [0.5, 0.7, 0.6]

[camera]
rate_hz = 30.0
width = 320
height = 256
hfov_deg = 50.0

[imu]
rate_hz = 200.0
"#;

/// ATE RMSE under Sim(3), m.
fn sim3_ate_m(sequence: &Path, trajectory: &Path, json: &Path) -> f64 {
    let (ok, _, err) = isotherm(&["score", "--sequence", s(sequence), "--estimate", s(trajectory), "--align", "sim3", "--json", s(json)]);
    assert!(ok, "{err}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
    v["score"]["ate"]["translation_m"]["rmse"].as_f64().unwrap_or_else(|| panic!("no ATE in {v}"))
}

/// PSNR of restored images against the sequence's exact sharp radiance, dB.
fn restoration_psnr_db(sequence: &Path, out: &Path, renders: &Path) -> f64 {
    let (ok, stdout, err) =
        isotherm(&["score", "--sequence", s(sequence), "--estimate", s(&out.join("trajectory.tum")), "--renders", s(renders)]);
    assert!(ok, "{err}");
    let line = stdout.lines().find(|l| l.starts_with("renders:")).unwrap_or_else(|| panic!("no renders line: {stdout}"));
    let psnr = line.split("PSNR").nth(1).and_then(|r| r.split_whitespace().next()).unwrap_or_else(|| panic!("{line}"));
    psnr.parse().unwrap()
}

const BASE: [&str; 6] = ["--set", "input.downsample_factor=2", "--set", "mapping.init_iterations=300", "--set", "output.render_every=10"];

#[test]
fn trgs_writes_every_output_tracks_within_the_bound_and_is_deterministic() {
    let dir = TempDir::new("trgs-smoke");
    let scenario = dir.write("scenario.toml", SCENARIO);
    let seq = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq), "--no-rosbag"]);
    assert!(ok, "{err}");
    let out = dir.path().join("out");
    let mut args = vec!["slam", s(&seq), "--system", "trgs", "--refine", "--out", s(&out)];
    args.extend(BASE);
    // A short refinement (official: 15 rasters, 15 000 steps of 10 frames on a GPU).
    args.extend(["--set", "refine.iterations=300", "--set", "refine.num_rasters=5"]);
    let (ok, stdout, err) = isotherm(&args);
    assert!(ok, "{err}");
    assert!(stdout.contains("90 frames"), "{stdout}");
    for file in [
        "trajectory.tum",
        "keyframes.tum",
        "map.ply",
        "frames.csv",
        "tracked.tum",
        "timing.json",
        "imu.json",
        "fpn.exr",
        "config.toml",
        "refinement.json",
        "online/trajectory.tum",
    ] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    for file in ["trajectory.tum", "tracked.tum"] {
        let poses = std::fs::read_to_string(out.join(file)).unwrap().lines().filter(|l| !l.starts_with('#')).count();
        assert_eq!(poses, 90, "{file}");
    }
    assert_eq!(std::fs::read_dir(out.join("renders")).unwrap().count(), 9);
    assert_eq!(std::fs::read_dir(out.join("online/renders")).unwrap().count(), 9);
    // Restoration against the exact sharp radiance: the refinement must improve it (measured
    // 25.35 → 27.15 dB PSNR, SSIM 0.886 → 0.923).
    let online = restoration_psnr_db(&seq, &out, &out.join("online/renders"));
    let refined = restoration_psnr_db(&seq, &out, &out.join("renders"));
    assert!(refined > online + 0.5, "refinement: PSNR {online:.2} → {refined:.2} dB");
    let frames = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    let lost = frames.lines().skip(1).filter(|l| l.split(',').nth(6) == Some("1")).count();
    let keyframes = frames.lines().skip(1).filter(|l| l.split(',').nth(7) == Some("1")).count();
    assert!(lost <= 4 && keyframes >= 5, "{lost} lost, {keyframes} keyframes");
    let timing: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    for key in ["tracking_ms", "render_ms", "mapping_ms_per_keyframe", "fps", "peak_memory_mib"] {
        assert!(timing[key].as_f64().is_some_and(|v| v > 0.0), "{key}: {timing}");
    }
    // Measured 2.1 cm over the 2.0 m path (2026-12-15, 2-core VM); the bound leaves room for
    // other CPUs' rounding of the same deterministic computation.
    for trajectory in ["online/trajectory.tum", "trajectory.tum"] {
        let ate = sim3_ate_m(&seq, &out.join(trajectory), &dir.path().join("score.json"));
        assert!(ate < 0.04, "{trajectory}: Sim(3) ATE {ate} m");
    }

    // The first 20 frames with one and with two threads: byte-identical outputs.
    let short = |threads: &str, name: &str, extra: &[&str]| {
        let o = dir.path().join(name);
        let mut args = vec!["--threads", threads, "slam", s(&seq), "--system", "trgs", "--out", s(&o), "--set", "max_frames=20"];
        args.extend(BASE);
        args.extend(extra);
        let (ok, _, err) = isotherm(&args);
        assert!(ok, "{err}");
        o
    };
    let (a, b) = (short("1", "t1", &[]), short("2", "t2", &[]));
    for file in ["trajectory.tum", "tracked.tum", "map.ply", "fpn.exr"] {
        assert_eq!(std::fs::read(a.join(file)).unwrap(), std::fs::read(b.join(file)).unwrap(), "{file} differs between 1 and 2 threads");
    }

    // The jump gate (`tracking.max_jump_depth`). Far above any slide it never fires: the run is
    // the gate-off run byte for byte (its frames were all tracked, so the gate's stricter
    // "two tracked frames after a loss" never applies either).
    let lost_frames = |o: &Path| -> Vec<usize> {
        let frames = std::fs::read_to_string(o.join("frames.csv")).unwrap();
        frames.lines().skip(1).enumerate().filter(|(_, l)| l.split(',').nth(6) == Some("1")).map(|(k, _)| k).collect()
    };
    assert!(lost_frames(&a).is_empty(), "gate-off run lost {:?}", lost_frames(&a));
    let wide = short("2", "gate-wide", &["--set", "tracking.max_jump_depth=1000"]);
    for file in ["trajectory.tum", "tracked.tum", "map.ply"] {
        assert_eq!(
            std::fs::read(a.join(file)).unwrap(),
            std::fs::read(wide.join(file)).unwrap(),
            "{file}: a gate that never fires changed it"
        );
    }
    // Below any real motion it fires on every frame that has a prediction: such a frame is
    // lost and keeps the predicted pose, and the next two (no trusted velocity) are tracked,
    // so losses come every third frame once predictions start, and every frame still has a pose.
    let tight = short("2", "gate-tight", &["--set", "tracking.max_jump_depth=1e-9"]);
    let lost = lost_frames(&tight);
    assert!(lost.len() >= 3, "a 1e-9 gate lost only {lost:?}");
    assert!(lost.windows(2).all(|w| w[1] - w[0] == 3), "losses not every third frame: {lost:?}");
    let poses = std::fs::read_to_string(tight.join("trajectory.tum")).unwrap().lines().filter(|l| !l.starts_with('#')).count();
    assert_eq!(poses, 20);
}

#[test]
fn a_bad_trgs_configuration_names_its_file_line_and_key() {
    let dir = TempDir::new("trgs-bad-config");
    let config = dir.write("trgs.toml", "seed = 1\n[keyframes]\nwindow = 6\nbogus = 3\n");
    let out = dir.path().join("out");
    let (ok, _, err) = isotherm(&["slam", s(dir.path()), "--system", "trgs", "--config", s(&config), "--out", s(&out)]);
    assert!(!ok);
    assert!(err.contains("trgs.toml") && err.contains("line 4") && err.contains("bogus"), "{err}");
    assert!(!out.exists(), "nothing may be written");
    let (ok, _, err) = isotherm(&["slam", s(dir.path()), "--system", "trgs", "--set", "keyframes.iou_threshold=2.0", "--out", s(&out)]);
    assert!(!ok && err.contains("keyframes.iou_threshold"), "{err}");
}

/// A user's bad recording in 3 s: 10 % of the frames dropped, a shutter correction freezing
/// 0.3 s at 1.5 s, a 0.5 s IMU gap at 1 s and a 5 ms camera–IMU offset missing from the
/// calibration, all at once, run through the harness like any scenario.
const FAULTY: &str = r#"
name = "trgs-faults"
seed = 6
duration_s = 3.0

[scene]
file = "builtin:office"

[trajectory]
speed = "medium"

[trajectory.xyz_shake]
center_m = [0.5, -2.0, 1.5]
look_at_m = [0.0, 0.0, 0.85]
amplitude_m = [0.25, 0.10, 0.12]
frequency_hz = [0.5, 0.7, 0.6]

[camera]
rate_hz = 30.0
width = 320
height = 256
hfov_deg = 50.0
drop_fraction = 0.1

[camera.nuc]
enabled = true
interval_s = 1.5
drift_threshold_k = 0.0
freeze_s = 0.3

[imu]
rate_hz = 200.0
gaps = [[1.0, 0.5]]
unmodelled_timeshift_s = 0.005

[slam]
system = "trgs"
time_limit_s = 1200.0
set = ["input.downsample_factor=2", "mapping.init_iterations=300"]

[evaluation]
alignment = "sim3"

[criteria]
ate_rmse_m = { success = 0.05, acceptable = 0.15 }
coverage_min = 0.7
"#;

#[test]
fn faulty_recordings_end_with_a_trajectory_a_log_and_a_verdict() {
    let dir = TempDir::new("trgs-faults");
    let scenario = dir.write("faults.toml", FAULTY);
    let out = dir.path().join("run");
    let cache = dir.path().join("cache");
    let (_, stdout, err) = isotherm(&["run", s(&scenario), "--out", s(&out), "--cache", s(&cache)]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap_or_else(|e| panic!("{e}: {stdout} {err}"))).unwrap();
    let text = summary.to_string();
    assert!(text.contains("\"PASS\"") || text.contains("\"ACCEPTABLE\"") || text.contains("\"FAIL\""), "no verdict: {text}");
    assert!(!text.contains("\"ERROR\""), "the system errored: {text} {err}");
    let trial = std::fs::read_dir(out.join("trials")).unwrap().next().unwrap().unwrap().path();
    let log = walk_find(&trial, "frames.csv").expect("the system's frames.csv in the trial");
    let frames = std::fs::read_to_string(log).unwrap();
    // 90 frames less the dropped ones and the frozen ones, each a row.
    let rows = frames.lines().count() - 1;
    assert!((60..=84).contains(&rows), "{rows} rows");
}

fn walk_find(dir: &Path, name: &str) -> Option<std::path::PathBuf> {
    for entry in std::fs::read_dir(dir).ok()?.flatten() {
        let p = entry.path();
        if p.is_dir() {
            if let Some(f) = walk_find(&p, name) {
                return Some(f);
            }
        } else if p.file_name().is_some_and(|n| n == name) {
            return Some(p);
        }
    }
    None
}
