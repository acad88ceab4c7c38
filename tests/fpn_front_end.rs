//! Issue 14, item 3: on a short simulated sequence with strong, drifting column-stripe FPN
//! (the office orbit, 270 counts/K column stripes, a fast focal-plane warm-up, no NUC), the
//! front end's FPN suppression cuts the edge pixels and frame-to-frame GE-KLT matches that sit
//! on FPN (`isotherm::fpn_edges` defines them against the simulator's ground-truth offsets) by
//! at least 5× while keeping the scene's edges; `isotherm fpn-edges` reports the same and
//! refuses a sequence without ground-truth FPN images.

mod common;
use common::{isotherm, office_orbit_scenario, s, TempDir};
use isotherm::fpn_edges::{measure, FpnEdgeOptions};
use isotherm_sequence::Sequence;
use isotherm_slam::pi_eat::PiEatConfig;

fn scenario() -> String {
    office_orbit_scenario("fpn-front-end", 0.5, [160, 128], FPN_EXTRA)
}

const FPN_EXTRA: &str = r#"
[camera.microbolometer]
tau_s = 0.008
line_time_s = 55.6e-6

[camera.fpn]
column_counts_per_k = 270.0

[camera.sensor_temperature]
warmup_k = 4.0
warmup_time_constant_s = 2.0

[camera.nuc]
enabled = false

[camera.noise]
netd_k = 0.04

[output]
rosbag = false
"#;

#[test]
fn fpn_suppression_cuts_fpn_edges_five_fold_on_a_strong_fpn_sequence() {
    let dir = TempDir::new("fpn-front-end");
    let scenario = dir.write("scenario.toml", &scenario());
    let seq_dir = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq_dir)]);
    assert!(ok, "{err}");
    let sequence = Sequence::open(&seq_dir).unwrap();
    let mut config = PiEatConfig::default();
    assert!(!config.preprocess.fpn.enabled, "the suppression is opt-in");
    config.preprocess.fpn.enabled = true;
    let mut off = config.preprocess;
    off.fpn.enabled = false;
    let options = FpnEdgeOptions::default();
    let without = measure(&sequence, &off, &config.ge_klt, &options).unwrap();
    let with = measure(&sequence, &config.preprocess, &config.ge_klt, &options).unwrap();
    let (a, b) = (without.total, with.total);
    eprintln!("without: {a:?}\nwith:    {b:?}");
    assert_eq!((a.frames, b.frames), (15, 15));
    // The sequence is a strong-FPN one: without suppression most edges are FPN's.
    assert!(a.fpn_edge_fraction() > 0.3, "{}", a.fpn_edge_fraction());
    assert_eq!(a.fpn_edges, a.false_edges, "without suppression every false edge is an FPN edge");
    // The acceptance criterion: ≥ 5× fewer FPN edges, and ≥ 5× fewer FPN matches.
    assert!(5 * b.fpn_edges <= a.fpn_edges, "FPN edges {} -> {}", a.fpn_edges, b.fpn_edges);
    assert!(5 * b.fpn_matches <= a.fpn_matches, "FPN matches {} -> {}", a.fpn_matches, b.fpn_matches);
    // Nor does the suppression make false edges of its own or lose the scene's.
    assert!(5 * b.false_edges <= a.false_edges, "false edges {} -> {}", a.false_edges, b.false_edges);
    assert!(b.scene_recall() > a.scene_recall() - 0.03 && b.scene_recall() > 0.9, "{} -> {}", a.scene_recall(), b.scene_recall());
    // The stripes left on the sensor grid: under a quarter of their column-to-column steps.
    let ((stripes, left_off), (_, left_on)) = (without.mean_step_rms(), with.mean_step_rms());
    assert!((left_off - stripes).abs() < 1e-3 * stripes && left_on < 0.25 * stripes, "{stripes} -> {left_on}");
    // Deterministic (the ground truth and the front end are).
    assert_eq!(measure(&sequence, &config.preprocess, &config.ge_klt, &options).unwrap(), with);

    // The command reports the same totals and writes them as JSON.
    let json = dir.path().join("fpn.json");
    let (ok, out, err) = isotherm(&["--threads", "1", "fpn-edges", s(&seq_dir), "--json", s(&json)]);
    assert!(ok, "{err}");
    assert!(out.contains("suppression off") && out.contains("suppression on") && out.contains("× fewer"), "{out}");
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["suppression_off"]["total"]["fpn_edges"], a.fpn_edges);
    assert_eq!(report["suppression_on"]["total"]["fpn_edges"], b.fpn_edges);
    assert_eq!(report["suppression_on"]["frames"].as_array().map(Vec::len), Some(15));
    // Overrides reach the measurement: a wider smoothing of the stripe profile is another run.
    let (ok, out, err) = isotherm(&["fpn-edges", s(&seq_dir), "--frames", "2", "--set", "preprocess.fpn.smoothing_sigma_px=2"]);
    assert!(ok, "{err}");
    assert!(out.contains("suppression off") && out.contains("suppression on"), "{out}");
    let (ok, _, err) = isotherm(&["fpn-edges", s(&seq_dir), "--set", "preprocess.fpn.smoothing_sigma_px=oops"]);
    assert!(!ok && err.contains("smoothing_sigma_px"), "{err}");

    // Without ground-truth FPN images it is an error naming the folder, not a panic.
    std::fs::remove_dir_all(seq_dir.join("groundtruth/cam0/fpn")).unwrap();
    let (ok, _, err) = isotherm(&["fpn-edges", s(&seq_dir)]);
    assert!(!ok && err.contains("groundtruth/cam0/fpn"), "{err}");
    assert!(measure(&Sequence::open(&seq_dir).unwrap(), &off, &config.ge_klt, &options).is_err());
}
