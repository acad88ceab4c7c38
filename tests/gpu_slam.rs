//! PI-EAT-SLAM with `--backend wgpu` against the CPU backend on two short thermal-depth
//! sequences (a desk shake and an office orbit): the trajectories agree within 1 mm and
//! 0.05° at every frame. Runs on whatever Vulkan adapter is present — lavapipe in CI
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

/// Largest translation (m) and rotation (degrees) difference over the frames.
fn max_difference(a: &[[f64; 8]], b: &[[f64; 8]]) -> (f64, f64) {
    assert_eq!(a.len(), b.len(), "frame counts differ");
    let mut worst = (0.0_f64, 0.0_f64);
    for (p, q) in a.iter().zip(b) {
        assert_eq!(p[0], q[0], "timestamps differ");
        let dt = ((p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2) + (p[3] - q[3]).powi(2)).sqrt();
        let dot = (p[4] * q[4] + p[5] * q[5] + p[6] * q[6] + p[7] * q[7]).abs().min(1.0);
        worst = (worst.0.max(dt), worst.1.max((2.0 * dot.acos()).to_degrees()));
    }
    worst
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
    let (dt, dr) = max_difference(&poses(&cpu.join("trajectory.tum")), &poses(&gpu.join("trajectory.tum")));
    eprintln!("{name}: wgpu vs cpu: max {:.4} mm, {dr:.5}° ({out})", dt * 1e3);
    assert!(dt <= 1e-3 && dr <= 0.05, "{name}: wgpu trajectory differs from cpu by {:.3} mm / {dr:.4}°", dt * 1e3);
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
