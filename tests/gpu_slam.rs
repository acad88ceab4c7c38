//! PI-EAT-SLAM with `--backend wgpu` against the CPU backend on two short thermal-depth
//! sequences (a desk shake and an office orbit): the trajectories agree within 1 mm RMS over
//! the frames, 3 mm and 0.1° at every frame, and both are equally accurate against the ground
//! truth (RMS error relative to the first frame within 10 % of each other). The renders agree
//! to 1e-6 relative, but GE-KLT matches edges of an 8-bit copy of them, so a few pixels round
//! the other way, a few matches differ (the desk's first tracked frame: 142 against 143
//! inliers) and each frame's pose moves by its own matching noise, which does not accumulate.
//! Measured (lavapipe, 2026-12-24): per-frame differences 0.0–2.02 mm (RMS 0.26–0.66 mm) where
//! each backend's own per-frame error against the ground truth is 3–15 mm (RMS 6.8–7.7 mm,
//! the two backends within 0.7 % of each other); the 2.02 mm is one orbit frame of the 1 %
//! S-B clip, the next frame is back at 0.28 mm. Runs on whatever Vulkan adapter is present —
//! lavapipe in CI (`tests/run.sh` installs it); fails without one unless
//! `ISOTHERM_SKIP_GPU_TESTS=1`. Also: no adapter gives a clear error naming the backend and
//! what was looked for.

mod common;
use common::{desk_shake_scenario, isotherm, office_orbit_scenario, s, TempDir};
use std::path::Path;
use std::process::Command;

fn poses(path: &Path) -> Vec<[f64; 8]> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            std::array::from_fn(|i| v[i])
        })
        .collect()
}

fn skip_without_gpu() -> bool {
    std::env::var("ISOTHERM_SKIP_GPU_TESTS").as_deref() == Ok("1")
}

/// How far two trajectories of the same frames are apart.
struct Difference {
    /// RMS of the per-frame translation differences, m.
    rms_m: f64,
    /// Largest per-frame translation difference, m.
    max_m: f64,
    /// Largest per-frame rotation difference, degrees.
    max_deg: f64,
}

fn difference(a: &[[f64; 8]], b: &[[f64; 8]]) -> Difference {
    assert_eq!(a.len(), b.len(), "frame counts differ");
    let mut d = Difference { rms_m: 0.0, max_m: 0.0, max_deg: 0.0 };
    for (p, q) in a.iter().zip(b) {
        assert_eq!(p[0], q[0], "timestamps differ");
        let dt2 = (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2) + (p[3] - q[3]).powi(2);
        let dot = (p[4] * q[4] + p[5] * q[5] + p[6] * q[6] + p[7] * q[7]).abs().min(1.0);
        d.rms_m += dt2;
        d.max_m = d.max_m.max(dt2.sqrt());
        d.max_deg = d.max_deg.max((2.0 * dot.acos()).to_degrees());
    }
    d.rms_m = (d.rms_m / a.len().max(1) as f64).sqrt();
    d
}

/// RMS over the frames of the translation error against the ground truth (nearest
/// timestamp), both trajectories expressed relative to their first pose, m.
fn relative_error_rms_m(estimate: &[[f64; 8]], ground_truth: &[[f64; 8]]) -> f64 {
    let nearest = |t: f64| ground_truth.iter().min_by(|a, b| (a[0] - t).abs().total_cmp(&(b[0] - t).abs())).unwrap();
    let relative = |first: &[f64; 8], p: &[f64; 8]| {
        let q = [first[4], first[5], first[6], first[7]];
        rotate_inverse(q, [p[1] - first[1], p[2] - first[2], p[3] - first[3]])
    };
    let (e0, g0) = (estimate[0], *nearest(estimate[0][0]));
    let sum: f64 = estimate
        .iter()
        .map(|p| {
            let (a, b) = (relative(&e0, p), relative(&g0, nearest(p[0])));
            (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>()
        })
        .sum();
    (sum / estimate.len() as f64).sqrt()
}

/// `v` rotated by the inverse of the unit quaternion `q` = (x, y, z, w).
fn rotate_inverse([x, y, z, w]: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let (u, s) = ([-x, -y, -z], w);
    let cross = |a: [f64; 3], b: [f64; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [0, 1, 2].map(|i| v[i] + s * t[i] + ut[i])
}

fn compare_backends(name: &str, scenario_text: &str) {
    let dir = TempDir::new(name);
    let scenario = dir.write("scenario.toml", scenario_text);
    let seq = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq), "--no-rosbag", "--no-ground-truth-images"]);
    assert!(ok, "{err}");
    let (cpu, gpu) = (dir.path().join("cpu"), dir.path().join("gpu"));
    let (ok, _, err) = isotherm(&["slam", s(&seq), "--out", s(&cpu), "--backend", "cpu"]);
    assert!(ok, "{err}");
    let (ok, out, err) = isotherm(&["slam", s(&seq), "--out", s(&gpu), "--backend", "wgpu"]);
    assert!(ok, "{err}");
    let (cpu_poses, gpu_poses) = (poses(&cpu.join("trajectory.tum")), poses(&gpu.join("trajectory.tum")));
    let d = difference(&cpu_poses, &gpu_poses);
    let (rms_mm, max_mm, max_deg) = (d.rms_m * 1e3, d.max_m * 1e3, d.max_deg);
    let ground_truth = poses(&seq.join("groundtruth/cam0.tum"));
    let cpu_error_mm = relative_error_rms_m(&cpu_poses, &ground_truth) * 1e3;
    let gpu_error_mm = relative_error_rms_m(&gpu_poses, &ground_truth) * 1e3;
    eprintln!(
        "{name}: wgpu vs cpu: RMS {rms_mm:.4} mm, max {max_mm:.4} mm, {max_deg:.5}°; error against the ground truth \
         cpu {cpu_error_mm:.3} mm, wgpu {gpu_error_mm:.3} mm ({out})"
    );
    assert!(
        rms_mm <= 1.0 && max_mm <= 3.0 && max_deg <= 0.1,
        "{name}: wgpu trajectory differs from cpu by {rms_mm:.3} mm RMS, {max_mm:.3} mm / {max_deg:.4}° at worst"
    );
    assert!(
        (gpu_error_mm - cpu_error_mm).abs() <= 0.1 * cpu_error_mm,
        "{name}: wgpu is not as accurate as cpu: {gpu_error_mm:.3} against {cpu_error_mm:.3} mm RMS"
    );
}

#[test]
fn pi_eat_on_wgpu_follows_the_cpu_trajectory() {
    if skip_without_gpu() {
        eprintln!("SKIPPED (ISOTHERM_SKIP_GPU_TESTS=1)");
        return;
    }
    compare_backends("gpu-desk", &desk_shake_scenario("gpu-desk", 0.4, [160, 128]));
    compare_backends("gpu-orbit", &office_orbit_scenario("gpu-orbit", 0.4, [160, 128], "[depth]\nenabled = true\n"));
}

#[test]
fn no_adapter_is_a_clear_error() {
    let dir = TempDir::new("gpu-none");
    let scenario = dir.write("scenario.toml", &common::small_scenario().replace("[camera]", "[depth]\nenabled = true\n\n[camera]"));
    let seq = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq), "--no-rosbag", "--no-ground-truth-images"]);
    assert!(ok, "{err}");
    let out_dir = dir.path().join("o");
    let output = Command::new(env!("CARGO_BIN_EXE_isotherm"))
        .args(["slam", s(&seq), "--out", s(&out_dir), "--backend", "wgpu"])
        .env("VK_DRIVER_FILES", "/nonexistent/icd.json")
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "ran without a Vulkan driver: {err}");
    assert!(err.contains("backend \"wgpu\"") && err.contains("Vulkan") && !err.contains("panicked"), "{err}");
    assert!(!out_dir.exists(), "an output was left behind");
}
