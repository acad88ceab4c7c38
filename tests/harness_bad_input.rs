//! Bad input to `score`, `run` and `sweep`: clear errors naming the file, key or line, a
//! non-zero exit, and nothing half-written.

mod common;
use common::{small_scenario, TempDir};
use std::path::Path;
use std::process::Command;

fn isotherm(args: &[&dyn AsRef<std::ffi::OsStr>]) -> (i32, String) {
    let output = Command::new(env!("CARGO_BIN_EXE_isotherm")).args(args.iter().map(|a| a.as_ref())).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (output.status.code().unwrap_or(-1), stderr)
}

const REFERENCE: &str = "0.0 0 0 0 0 0 0 1\n0.1 1 0 0 0 0 0 1\n0.2 2 0 0 0 0 0 1\n0.3 3 1 0 0 0 0 1\n0.4 4 1 1 0 0 0 1\n";

fn score(dir: &TempDir, estimate: &str, extra: &[&str]) -> (i32, String) {
    let reference = dir.write("ref.tum", REFERENCE);
    let est = dir.write("est.tum", estimate);
    let json = dir.path().join("score.json");
    let mut args: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"score", &"--reference", &reference, &"--estimate", &est, &"--json", &json];
    for e in extra {
        args.push(e);
    }
    let result = isotherm(&args);
    if result.0 != 0 {
        assert!(!json.exists(), "score.json written despite the error");
    }
    result
}

#[test]
fn estimate_errors_name_the_line() {
    let dir = TempDir::new("score-bad");
    let (code, err) = score(&dir, "0.0 0 0 0 0 0 0 1\n0.1 1 0 zero 0 0 0 1\n0.2 2 0 0 0 0 0 1\n", &[]);
    assert_ne!(code, 0);
    assert!(err.contains("est.tum:2") && err.contains("not a number"), "{err}");
    let (code, err) = score(&dir, "0.0 0 0 0 0 0 0 1\n0.1 1 0 0 0 0 0 1\n0.2 nan 0 0 0 0 0 1\n", &[]);
    assert_ne!(code, 0);
    assert!(err.contains("est.tum:3") && err.contains("non-finite"), "{err}");
    let (code, err) = score(&dir, "0.0 0 0 0 0 0 0 1\n0.1 1 0 0 0 0 0 1\n0.1 2 0 0 0 0 0 1\n", &[]);
    assert_ne!(code, 0);
    assert!(err.contains("est.tum:3") && err.contains("increase strictly"), "{err}");
}

#[test]
fn timestamps_outside_the_ground_truth_are_rejected() {
    let dir = TempDir::new("score-outside");
    let (code, err) = score(&dir, "0.0 0 0 0 0 0 0 1\n0.1 1 0 0 0 0 0 1\n0.2 2 0 0 0 0 0 1\n7.5 3 0 0 0 0 0 1\n", &[]);
    assert_ne!(code, 0);
    assert!(err.contains("est.tum:4") && err.contains("outside the ground truth"), "{err}");
}

#[test]
fn too_few_poses_says_alignment_is_impossible() {
    let dir = TempDir::new("score-few");
    let (code, err) = score(&dir, "0.0 0 0 0 0 0 0 1\n0.1 1 0 0 0 0 0 1\n", &[]);
    assert_ne!(code, 0);
    assert!(err.contains("2 poses") && err.contains("impossible"), "{err}");
    let (code, _) = score(&dir, "0.0 0 0 0 0 0 0 1\n0.1 1 0 0 0 0 0 1\n", &["--align", "none"]);
    assert_eq!(code, 0, "no alignment needs only one pose");
}

#[test]
fn missing_estimate_and_bad_flags_are_clear() {
    let dir = TempDir::new("score-missing");
    let reference = dir.write("ref.tum", REFERENCE);
    let (code, err) = isotherm(&[&"score", &"--reference", &reference, &"--estimate", &dir.path().join("nope.tum")]);
    assert_ne!(code, 0);
    assert!(err.contains("nope.tum"), "{err}");
    let (code, err) = isotherm(&[&"score", &"--reference", &reference, &"--estimate", &reference, &"--align", &"sim4"]);
    assert_ne!(code, 0);
    assert!(err.contains("sim4"), "{err}");
    let (code, err) = isotherm(&[&"score", &"--reference", &reference, &"--estimate", &reference, &"--rpe-delta", &"3x"]);
    assert_ne!(code, 0);
    assert!(err.contains("3x"), "{err}");
}

fn run_rejected(name: &str, tables: &str, needles: &[&str]) {
    let dir = TempDir::new(name);
    let scenario = dir.write("scenario.toml", &format!("{}\n{tables}", small_scenario()));
    let out = dir.path().join("out");
    let (code, err) = isotherm(&[&"run", &scenario, &"--out", &out, &"--cache", &dir.path().join("cache")]);
    assert_eq!(code, 1, "{name}: {err}");
    for needle in needles {
        assert!(err.contains(needle), "{name}: {needle:?} not in {err:?}");
    }
    assert!(!out.join("summary.json").exists() && !out.join("report.html").exists(), "{name}: outputs written");
    assert!(!Path::new(&dir.path().join("cache")).exists(), "{name}: a sequence was generated");
}

#[test]
fn unknown_keys_in_harness_tables_are_located() {
    let full = format!("{}\n[criteria]\nate_rmse_m = 0.1\nate_rms = 0.1\n", small_scenario());
    let line = full.lines().position(|l| l.starts_with("ate_rms =")).unwrap() + 1;
    run_rejected("slam-key", "[slam]\ncommand = \"true\"\ntimelimit = 3\n", &["scenario.toml:", "slam.timelimit", "unknown field"]);
    run_rejected("eval-key", "[evaluation]\nalignment = \"se3\"\nalign = 3\n", &["evaluation.align", "unknown field"]);
    run_rejected(
        "criteria-key",
        "[criteria]\nate_rmse_m = 0.1\nate_rms = 0.1\n",
        &[&format!("scenario.toml:{line}"), "criteria.ate_rms", "unknown criterion"],
    );
    run_rejected("criteria-sub", "[criteria]\nate_rmse_m = { success = 0.1, acceptible = 0.2 }\n", &["criteria.ate_rmse_m.acceptible"]);
    run_rejected("criteria-loose", "[criteria]\nate_rmse_m = { success = 0.1, acceptable = 0.05 }\n", &["looser"]);
    run_rejected("alignment", "[evaluation]\nalignment = \"affine\"\n", &["evaluation", "affine"]);
}

#[test]
fn an_unknown_backend_is_located() {
    let full = format!("{}\n[slam]\nsystem = \"pi-eat\"\nbackend = \"quantum\"\n", small_scenario());
    let line = full.lines().position(|l| l.starts_with("backend =")).unwrap() + 1;
    run_rejected(
        "backend",
        "[slam]\nsystem = \"pi-eat\"\nbackend = \"quantum\"\n",
        &[&format!("scenario.toml:{line}"), "slam.backend", "quantum"],
    );
}

#[test]
fn simulator_errors_after_the_harness_tables_name_the_file_line() {
    // The simulator parses the file without the harness tables; its error lines are the file's.
    let tables = "[slam]\ncommand = \"true\"\n[criteria]\nate_rmse_m = 0.1\n[output]\nrosbag = false\nbogus_key = 3\n";
    let full = format!("{}\n{tables}", small_scenario());
    let line = full.lines().position(|l| l.starts_with("bogus_key")).unwrap() + 1;
    run_rejected("sim-line", tables, &[&format!("scenario.toml:{line}"), "bogus_key"]);
}

#[test]
fn unknown_placeholders_and_bad_templates_are_rejected() {
    run_rejected(
        "placeholder",
        "[slam]\ncommand = \"my_slam {sequence} --out {trajectroy}\"\n",
        &["slam.command", "unknown placeholder {trajectroy}"],
    );
    let dir = TempDir::new("system-flag");
    let scenario = dir.write("scenario.toml", &small_scenario());
    let (code, err) = isotherm(&[&"run", &scenario, &"--out", &dir.path().join("out"), &"--system", &"x {nope}"]);
    assert_eq!(code, 1);
    assert!(err.contains("--system") && err.contains("{nope}"), "{err}");
}

#[test]
fn sweep_values_out_of_range_name_the_key() {
    let dir = TempDir::new("sweep-bad");
    let scenario = dir.write("scenario.toml", &format!("{}\n[slam]\ncommand = \"true\"\n", small_scenario()));
    let out = dir.path().join("out");
    let (code, err) = isotherm(&[&"sweep", &scenario, &"--set", &"camera.microbolometer.tau_s=0.01,-1", &"--out", &out]);
    assert_eq!(code, 1);
    assert!(err.contains("camera.microbolometer.tau_s = -1"), "{err}");
    let (code, err) = isotherm(&[&"sweep", &scenario, &"--set", &"camera.exposure_s=0.01", &"--out", &out]);
    assert_eq!(code, 1);
    assert!(err.contains("exposure_s"), "{err}");
    let (code, err) = isotherm(&[&"sweep", &scenario, &"--out", &out]);
    assert_eq!(code, 1);
    assert!(err.contains("nothing to sweep"), "{err}");
    assert!(!out.join("sweep.csv").exists());
}

#[test]
fn bad_shard_is_rejected() {
    let dir = TempDir::new("shard-bad");
    let scenario = dir.write("scenario.toml", &small_scenario());
    let (code, err) = isotherm(&[&"generate", &scenario, &"--out", &dir.path().join("o"), &"--count", &"4", &"--shard", &"4/4"]);
    assert_ne!(code, 0);
    assert!(err.contains("shard"), "{err}");
}
