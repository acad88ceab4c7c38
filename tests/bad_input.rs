//! Every kind of bad input gives a clear error naming the file, key and line, a non-zero exit,
//! and writes nothing.

mod common;
use common::{small_scenario, TempDir};
use std::process::Command;

fn generate(dir: &TempDir, scenario: &str, extra: &[&str]) -> (bool, String) {
    let path = dir.write("scenario.toml", scenario);
    let out = dir.path().join("out");
    let output =
        Command::new(env!("CARGO_BIN_EXE_isotherm")).arg("generate").arg(&path).arg("--out").arg(&out).args(extra).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (output.status.success(), stderr)
}

fn assert_rejected(name: &str, scenario: &str, needles: &[&str]) {
    let dir = TempDir::new(name);
    let (ok, stderr) = generate(&dir, scenario, &[]);
    assert!(!ok, "{name}: expected failure");
    for needle in needles {
        assert!(stderr.contains(needle), "{name}: {needle:?} not in {stderr:?}");
    }
    assert!(!dir.path().join("out").exists(), "{name}: output written");
    let leftovers: Vec<_> =
        std::fs::read_dir(dir.path()).unwrap().flatten().filter(|e| e.file_name().to_string_lossy().contains("partial")).collect();
    assert!(leftovers.is_empty(), "{name}: staging left behind");
}

#[test]
fn malformed_toml_names_file_and_line() {
    assert_rejected("malformed", &small_scenario().replace("radius_m = 2.2", "radius_m = = 2.2"), &["scenario.toml:11", "invalid string"]);
}

#[test]
fn unknown_key_is_rejected_with_its_name_and_line() {
    assert_rejected(
        "unknown",
        &small_scenario().replace("hfov_deg = 50.0", "hfov_deg = 50.0\nexposure_ms = 3"),
        &["scenario.toml:", "exposure_ms", "unknown field"],
    );
}

#[test]
fn negative_tau_names_the_key_and_line() {
    assert_rejected(
        "tau",
        &small_scenario().replace("tau_s = 0.008", "tau_s = -0.008"),
        &["scenario.toml:24", "camera.microbolometer.tau_s"],
    );
}

#[test]
fn zero_resolution_is_rejected() {
    assert_rejected("resolution", &small_scenario().replace("width = 64", "width = 0"), &["camera.width", "scenario.toml:19"]);
}

#[test]
fn frame_period_shorter_than_readout_is_rejected() {
    assert_rejected(
        "readout",
        &small_scenario().replace("line_time_s = 27.8e-6", "line_time_s = 0.001"),
        &["camera.microbolometer.line_time_s", "shorter than the readout"],
    );
}

#[test]
fn emissivity_out_of_range_names_the_scene_file_and_key() {
    let dir = TempDir::new("emissivity");
    dir.write("scene.toml", "[[object]]\nname = \"wall\"\nshape = \"box\"\nsize_m = [1.0, 1.0, 1.0]\nposition_m = [0.0, 3.0, 1.0]\n[object.material]\nemissivity = 1.5\ntemperature = { value_k = 300.0 }\n");
    let (ok, stderr) = generate(&dir, &small_scenario().replace("builtin:office", "scene.toml"), &[]);
    assert!(!ok);
    assert!(stderr.contains("scene.toml:7") && stderr.contains("object[0].material.emissivity"), "{stderr}");
    assert!(!dir.path().join("out").exists());
}

#[test]
fn missing_mesh_file_is_reported() {
    let dir = TempDir::new("mesh");
    dir.write(
        "scene.toml",
        "[[object]]\nname = \"chair\"\nshape = \"mesh\"\npath = \"chair.obj\"\nmaterial = { temperature = { value_k = 300.0 } }\n",
    );
    let (ok, stderr) = generate(&dir, &small_scenario().replace("builtin:office", "scene.toml"), &[]);
    assert!(!ok);
    assert!(stderr.contains("chair.obj") && stderr.contains("not found") && stderr.contains("object[0].path"), "{stderr}");
}

#[test]
fn degenerate_trajectory_is_rejected() {
    let scenario = small_scenario().replace(
        "[trajectory.orbit]\ncenter_m = [0.0, 0.0, 0.9]\nradius_m = 2.2\nheight_m = 1.5\nperiod_s = 20.0",
        "[trajectory.xyz_shake]\ncenter_m = [0.0, 0.0, 1.0]\nlook_at_m = [0.0, 0.0, 1.0]\namplitude_m = [0.0, 0.0, 0.0]\nfrequency_hz = [1.0, 1.0, 1.0]",
    );
    assert_rejected("degenerate", &scenario, &["degenerate trajectory", "trajectory"]);
}

#[test]
fn existing_output_needs_force() {
    let dir = TempDir::new("force");
    std::fs::create_dir_all(dir.path().join("out")).unwrap();
    std::fs::write(dir.path().join("out/keep.txt"), "x").unwrap();
    let (ok, stderr) = generate(&dir, &small_scenario(), &[]);
    assert!(!ok && stderr.contains("--force"), "{stderr}");
    assert!(dir.path().join("out/keep.txt").exists());
    let (ok, stderr) = generate(&dir, &small_scenario(), &["--force", "--frames", "1", "--no-rosbag"]);
    assert!(ok, "{stderr}");
    assert!(dir.path().join("out/manifest.toml").exists() && !dir.path().join("out/keep.txt").exists());
}

#[test]
fn missing_scenario_file_is_reported() {
    let output =
        Command::new(env!("CARGO_BIN_EXE_isotherm")).args(["generate", "/nonexistent/s.toml", "--out", "/tmp/never"]).output().unwrap();
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("/nonexistent/s.toml"));
}

#[test]
fn non_finite_numbers_are_rejected_not_propagated() {
    let dir = TempDir::new("nan");
    dir.write("scene.toml", "[[object]]\nname = \"wall\"\nshape = \"box\"\nsize_m = [1.0, 1.0, 1.0]\nposition_m = [nan, 3.0, 1.0]\nmaterial = { temperature = { value_k = 300.0 } }\n");
    let (ok, stderr) = generate(&dir, &small_scenario().replace("builtin:office", "scene.toml"), &[]);
    assert!(!ok && stderr.contains("scene.toml:5") && stderr.contains("object[0].position_m"), "{stderr}");
    assert_rejected(
        "nan-imu",
        &small_scenario().replace("[camera]", "[imu]\ngyroscope_bias_rad_s = [0.0, inf, 0.0]\n\n[camera]"),
        &["imu", "finite"],
    );
    assert_rejected("nan-tau", &small_scenario().replace("tau_s = 0.008", "tau_s = nan"), &["camera.microbolometer.tau_s"]);
}

#[test]
fn hemisphere_reflections_on_the_gpu_backend_are_refused_with_the_key() {
    assert_rejected(
        "gpu-hemisphere",
        &format!("{}\n[camera.render]\nreflection = \"hemisphere\"\nbackend = \"wgpu\"\n", small_scenario()),
        &["scenario.toml", "camera.render.backend", "hemisphere"],
    );
    assert_rejected(
        "gpu-backend-name",
        &format!("{}\n[camera.render]\nbackend = \"cuda\"\n", small_scenario()),
        &["scenario.toml", "backend", "unknown variant"],
    );
}
