//! PI-EAT-SLAM with `--backend wgpu` against the CPU backend on two short thermal-depth
//! sequences (a desk shake and an office orbit): the trajectories agree within 1 mm RMS over
//! the frames, 2 mm and 0.05° at every frame. The renders agree to 1e-6 relative, but GE-KLT
//! matches edges of an 8-bit copy of them, so a few pixels round the other way, a few matches
//! differ (the desk's first tracked frame: 142 against 143 inliers) and each frame's pose moves
//! by its own matching noise, which does not accumulate (the desk's per-frame differences:
//! 0.0–1.05 mm, RMS 0.39 mm). Runs on whatever Vulkan adapter is present — lavapipe in CI
//! (`tests/run.sh` installs it); fails without one unless `ISOTHERM_SKIP_GPU_TESTS=1`. Also:
//! no adapter gives a clear error naming the backend and what was looked for.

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
    let d = difference(&poses(&cpu.join("trajectory.tum")), &poses(&gpu.join("trajectory.tum")));
    let (rms_mm, max_mm, max_deg) = (d.rms_m * 1e3, d.max_m * 1e3, d.max_deg);
    eprintln!("{name}: wgpu vs cpu: RMS {rms_mm:.4} mm, max {max_mm:.4} mm, {max_deg:.5}° ({out})");
    assert!(
        rms_mm <= 1.0 && max_mm <= 2.0 && max_deg <= 0.05,
        "{name}: wgpu trajectory differs from cpu by {rms_mm:.3} mm RMS, {max_mm:.3} mm / {max_deg:.4}° at worst"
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
