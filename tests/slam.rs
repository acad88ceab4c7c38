//! `isotherm slam` end to end on a short simulated desk sequence: every output is written,
//! the trajectory is scored against the exact ground truth, the run is byte-identical with 1
//! and 2 threads, and a bad configuration is rejected with its file, line and key.

mod common;
use common::{desk_shake_scenario, isotherm, office_orbit_scenario, s, TempDir};
use std::path::Path;

fn ate_rmse_m(sequence: &Path, trajectory: &Path) -> f64 {
    let (ok, out, err) = isotherm(&["score", "--sequence", s(sequence), "--estimate", s(trajectory)]);
    assert!(ok, "{err}");
    let line = out.lines().find(|l| l.starts_with("ATE  trans")).expect("ATE line");
    line.split_whitespace().nth(3).unwrap().parse().unwrap()
}

#[test]
fn slam_writes_every_output_tracks_and_is_deterministic() {
    let dir = TempDir::new("slam-smoke");
    let scenario = dir.write("scenario.toml", &desk_shake_scenario("slam-smoke", 0.6, [320, 256]));
    let seq = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq), "--no-rosbag"]);
    assert!(ok, "{err}");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let (ok, out, err) = isotherm(&["--threads", "1", "slam", s(&seq), "--out", s(&a), "--set", "output.render_every=5"]);
    assert!(ok, "{err}");
    assert!(out.contains("18 frames"), "{out}");
    for file in ["trajectory.tum", "keyframes.tum", "map.ply", "frames.csv", "timing.json", "config.toml"] {
        assert!(a.join(file).is_file(), "{file} missing");
    }
    let poses = std::fs::read_to_string(a.join("trajectory.tum")).unwrap().lines().filter(|l| !l.starts_with('#')).count();
    assert_eq!(poses, 18);
    let renders = std::fs::read_dir(a.join("renders")).unwrap().count();
    assert!(renders >= 2, "{renders} renders");
    let timing: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(a.join("timing.json")).unwrap()).unwrap();
    for key in ["fps", "preprocessing_ms", "tracking_ms", "mapping_ms", "smoothing_ms", "peak_memory_mib"] {
        assert!(timing[key].as_f64().is_some_and(|v| v >= 0.0), "{key}: {timing}");
    }
    assert!(timing["peak_memory_mib"].as_f64().unwrap() > 1.0);
    let map = isotherm(&["map-info", s(&a.join("map.ply"))]);
    assert!(map.0, "{}", map.2);
    // 0.6 s of slow shake (about 3 cm of motion): tracked to well under a centimetre.
    let ate = ate_rmse_m(&seq, &a.join("trajectory.tum"));
    assert!(ate < 0.01, "ATE {ate} m");
    // Novel views against the identically preprocessed ground truth score well above noise.
    let (ok, out, err) = isotherm(&[
        "score",
        "--sequence",
        s(&seq),
        "--estimate",
        s(&a.join("trajectory.tum")),
        "--renders",
        s(&a.join("renders")),
        "--render-reference",
        "pi-eat-preprocessed",
    ]);
    assert!(ok, "{err}");
    let line = out.lines().find(|l| l.starts_with("renders:")).expect("renders line");
    let psnr: f64 = line.split("PSNR ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(psnr > 18.0, "{line}");
    let (ok, _, err) = isotherm(&["--threads", "2", "slam", s(&seq), "--out", s(&b), "--set", "output.render_every=5"]);
    assert!(ok, "{err}");
    for file in ["trajectory.tum", "keyframes.tum", "map.ply", "frames.csv"] {
        assert_eq!(std::fs::read(a.join(file)).unwrap(), std::fs::read(b.join(file)).unwrap(), "{file} differs between 1 and 2 threads");
    }
    // An existing output is not replaced without --force.
    let (ok, _, err) = isotherm(&["slam", s(&seq), "--out", s(&a)]);
    assert!(!ok && err.contains("exists"), "{err}");
}

#[test]
fn bad_configurations_name_the_file_line_and_key() {
    let dir = TempDir::new("slam-config");
    let missing = dir.path().join("no-sequence");
    let cfg = dir.write("slam.toml", "[tracking]\nlambda_geo = 10.0\nlamda_ge_klt = 1.0\n");
    let (ok, _, err) = isotherm(&["slam", s(&missing), "--out", s(&dir.path().join("o")), "--config", s(&cfg)]);
    assert!(!ok && err.contains("slam.toml") && err.contains("line 3") && err.contains("lamda_ge_klt"), "{err}");
    let cfg = dir.write("range.toml", "[ge_klt]\ntau_dist_px = -2.0\n");
    let (ok, _, err) = isotherm(&["slam", s(&missing), "--out", s(&dir.path().join("o")), "--config", s(&cfg)]);
    assert!(!ok && err.contains("ge_klt.tau_dist_px"), "{err}");
    let (ok, _, err) = isotherm(&["slam", s(&missing), "--out", s(&dir.path().join("o")), "--set", "keyframes.window=0"]);
    assert!(!ok && err.contains("keyframes.window"), "{err}");
    let (ok, _, err) = isotherm(&["slam", s(&missing), "--out", s(&dir.path().join("o"))]);
    assert!(!ok && err.contains("no-sequence"), "{err}");
    assert!(!dir.path().join("o").exists());
}

#[test]
fn ablation_runs_every_variant_on_one_cached_sequence_and_tabulates_them() {
    let dir = TempDir::new("ablation");
    let scenario = dir.write(
        "abl.toml",
        &format!(
            "{}\n[slam]\nsystem = \"pi-eat\"\nset = [\"output.render_every=4\"]\n\n[evaluation]\nrender_reference = \"pi-eat-preprocessed\"\n\n[criteria]\nate_rmse_m = 0.05\n",
            desk_shake_scenario("slam-smoke", 0.4, [320, 256])
        ),
    );
    let (out, cache) = (dir.path().join("out"), dir.path().join("cache"));
    let (ok, stdout, err) =
        isotherm(&["ablation", s(&scenario), "--variant", "minmax:ablation.sb_rescaling=false", "--out", s(&out), "--cache", s(&cache)]);
    assert!(ok, "{err}");
    assert!(stdout.contains("| slam-smoke |"), "{stdout}");
    // Both variants scored from the one sequence in the cache.
    assert_eq!(
        std::fs::read_dir(&cache).unwrap().filter(|e| !e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.')).count(),
        1
    );
    let csv = std::fs::read_to_string(out.join("ablation.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2, "{csv}");
    assert_eq!((rows[0][col("variant")], rows[1][col("variant")]), ("full", "minmax"));
    assert!(rows.iter().all(|r| r[col("status")] == "ok" && r[col("lost_frames")] == "0"), "{csv}");
    assert!(rows.iter().all(|r| r[col("fps")].parse::<f64>().unwrap() > 0.0), "{csv}");
    let ate: Vec<f64> = rows.iter().map(|r| r[col("ate_rmse_m")].parse().unwrap()).collect();
    assert!(ate.iter().all(|a| *a < 0.05), "{ate:?}");
    // The override reached the system: min-max preprocessing tracks differently.
    assert_ne!(ate[0], ate[1]);
    let md = std::fs::read_to_string(out.join("ablation.md")).unwrap();
    assert!(md.contains("| scenario | full | minmax |") && md.contains("ATE / full"), "{md}");
    assert!(std::fs::read_to_string(out.join("ablation.html")).unwrap().contains("<svg"));
    // Command templates take no overrides.
    let external = dir.write(
        "ext.toml",
        &format!("{}\n[slam]\ncommand = \"true {{sequence}} {{trajectory}}\"\n", desk_shake_scenario("slam-smoke", 0.6, [320, 256])),
    );
    let (ok, _, err) = isotherm(&["ablation", s(&external), "--out", s(&dir.path().join("o2")), "--cache", s(&cache)]);
    assert!(!ok && err.contains("slam.system"), "{err}");
}

#[test]
fn slam_reads_the_ros2_bag_as_it_reads_the_folder() {
    let dir = TempDir::new("slam-bag");
    let scenario = dir.write("s.toml", &desk_shake_scenario("slam-smoke", 0.4, [320, 256]));
    let seq = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq)]);
    assert!(ok, "{err}");
    let (folder, bag) = (dir.path().join("folder"), dir.path().join("bag"));
    let (ok, _, err) = isotherm(&["slam", s(&seq), "--out", s(&folder)]);
    assert!(ok, "{err}");
    // calibration.yaml is found next to the bag folder.
    let (ok, _, err) = isotherm(&["slam", s(&seq.join("rosbag")), "--out", s(&bag)]);
    assert!(ok, "{err}");
    let read = |p: &Path| std::fs::read_to_string(p.join("trajectory.tum")).unwrap();
    assert!(read(&folder).lines().count() >= 10);
    assert_eq!(read(&folder), read(&bag), "the bag's frames, depth and stamps are the folder's");

    // A bag on its own needs --calibration; with it, the .mcap file alone works too.
    let alone = dir.path().join("alone");
    std::fs::create_dir(&alone).unwrap();
    let mcap = std::fs::read_dir(seq.join("rosbag"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .unwrap();
    let copied = alone.join("rec.mcap");
    std::fs::copy(&mcap, &copied).unwrap();
    let (ok, _, err) = isotherm(&["slam", s(&copied), "--out", s(&dir.path().join("o1"))]);
    assert!(!ok && err.contains("--calibration"), "{err}");
    let calibration = seq.join("calibration.yaml");
    let o2 = dir.path().join("o2");
    let (ok, _, err) = isotherm(&["slam", s(&copied), "--calibration", s(&calibration), "--out", s(&o2), "--set", "max_frames=3"]);
    assert!(ok, "{err}");
    // A wrong topic and a truncated file are named, and nothing is written.
    let o3 = dir.path().join("o3");
    let (ok, _, err) = isotherm(&["slam", s(&copied), "--calibration", s(&calibration), "--out", s(&o3), "--thermal-topic", "/flir/raw"]);
    assert!(!ok && err.contains("/flir/raw") && err.contains("rec.mcap"), "{err}");
    let bytes = std::fs::read(&copied).unwrap();
    std::fs::write(&copied, &bytes[..bytes.len() / 2]).unwrap();
    let (ok, _, err) = isotherm(&["slam", s(&copied), "--calibration", s(&calibration), "--out", s(&o3)]);
    assert!(!ok && err.contains("rec.mcap"), "{err}");
    assert!(!o3.exists());
}

/// A 0.5 s shutter correction mid-orbit: 15 frames frozen and skipped, 0.35 m travelled meanwhile.
fn gap_scenario() -> String {
    office_orbit_scenario("slam-gap", 3.0, [320, 256], GAP_EXTRA)
}

const GAP_EXTRA: &str = r#"
[camera.nuc]
enabled = true
interval_s = 1.5
drift_threshold_k = 0.0
freeze_s = 0.5

[depth]
enabled = true
"#;

#[test]
fn tracking_predicts_across_a_half_second_nuc_freeze() {
    let dir = TempDir::new("slam-gap");
    let scenario = dir.write("gap.toml", &gap_scenario());
    let seq = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq), "--no-rosbag", "--no-ground-truth-images"]);
    assert!(ok, "{err}");
    let frames = std::fs::read_to_string(seq.join("cam0/frames.csv")).unwrap();
    let frozen = frames.lines().skip(1).filter(|l| l.split(',').nth(4) == Some("1")).count();
    assert!((14..=16).contains(&frozen), "{frozen} frozen frames");
    let out = dir.path().join("out");
    let (ok, _, err) = isotherm(&["slam", s(&seq), "--out", s(&out)]);
    assert!(ok, "{err}");
    // The first frame after the freeze is tracked from the gap prediction, not lost.
    let log = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let after: Vec<&str> = log
        .lines()
        .skip(1)
        .find(|l| l.split(',').nth(col("gap_frames")).unwrap().parse::<f64>().unwrap() > 10.0)
        .unwrap()
        .split(',')
        .collect();
    assert_eq!(after[col("lost")], "0", "{log}");
    let lost = log.lines().skip(1).filter(|l| l.split(',').nth(col("lost")) == Some("1")).count();
    assert_eq!(lost, 0, "{log}");
    // Before gap prediction: tracking held up to the freeze, then was lost for good (0.41 m).
    let ate = ate_rmse_m(&seq, &out.join("trajectory.tum"));
    assert!(ate <= 0.04, "ATE {ate} m across the freeze");
}

/// Frames whose image carries nothing to track (here overwritten with uniform counts) are
/// lost, flagged in frames.csv, and left out of trajectory.tum: a scorer sees the gap instead
/// of the held pose. Tracking resumes after them.
#[test]
fn lost_frames_are_flagged_and_left_out_of_the_trajectory() {
    let dir = TempDir::new("slam-lost");
    let scenario = dir.write("scenario.toml", &desk_shake_scenario("slam-lost", 0.5, [160, 128]));
    let seq = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq), "--no-rosbag", "--no-ground-truth-images"]);
    assert!(ok, "{err}");
    let blank = [7, 8];
    for i in blank {
        let path = seq.join(format!("cam0/raw/{i:06}.png"));
        let mut image = isotherm_sequence::image_io::read_png16(&path).unwrap();
        image.data.iter_mut().for_each(|v| *v = 8000);
        isotherm_sequence::image_io::write_png16(&path, &image).unwrap();
    }
    let out = dir.path().join("out");
    let (ok, summary, err) = isotherm(&["slam", s(&seq), "--out", s(&out)]);
    assert!(ok, "{err}");
    assert!(summary.contains("15 frames") && summary.contains("2 lost"), "{summary}");
    let log = std::fs::read_to_string(out.join("frames.csv")).unwrap();
    let lost: Vec<usize> =
        log.lines().skip(1).map(|l| l.split(',').collect::<Vec<_>>()).filter(|f| f[5] == "1").map(|f| f[0].parse().unwrap()).collect();
    assert_eq!(lost, blank, "{log}");
    let frame_times: Vec<String> = std::fs::read_to_string(seq.join("cam0/frames.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().to_string())
        .collect();
    let trajectory = std::fs::read_to_string(out.join("trajectory.tum")).unwrap();
    let stamps: Vec<f64> =
        trajectory.lines().filter(|l| !l.starts_with('#')).map(|l| l.split_whitespace().next().unwrap().parse().unwrap()).collect();
    assert_eq!(stamps.len(), 13, "{trajectory}");
    for (i, t_ns) in frame_times.iter().enumerate() {
        let t_s = t_ns.parse::<f64>().unwrap() * 1e-9;
        let present = stamps.iter().any(|s| (s - t_s).abs() < 1e-6);
        assert_eq!(present, !blank.contains(&i), "frame {i} at {t_s} s");
    }
    let ate = ate_rmse_m(&seq, &out.join("trajectory.tum"));
    assert!(ate <= 0.02, "ATE {ate} m of the tracked frames");
}

/// Issue 14, item 4: a walk along a shaded facade (one wall at air temperature, its only edge
/// the wall–ground line along the walk) leaves the motion along the wall to nothing but the
/// sensor's static defects and noise edges. With the evidence check (the default) every frame
/// after the first is reported lost for that reason, and the trajectory holds no drifted
/// pose; without it (`evidence.max_sigma_px=0`) the same frames look tracked while the
/// estimate holds still over the walk.
#[test]
fn a_view_that_leaves_the_motion_free_is_lost_not_drifted() {
    let dir = TempDir::new("slam-evidence");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/thermal-depth-wide/tune/courtyard-shaded-facade-walk-slow.toml"
    ))
    .unwrap();
    assert!(text.contains("duration_s = 4.0"), "{text}");
    let scenario = dir.write("shaded.toml", &text.replace("duration_s = 4.0", "duration_s = 1.5"));
    let seq = dir.path().join("seq");
    let (ok, _, err) = isotherm(&["generate", s(&scenario), "--out", s(&seq), "--no-rosbag", "--no-ground-truth-images"]);
    assert!(ok, "{err}");
    let column = |log: &str, name: &str| -> Vec<String> {
        let header: Vec<&str> = log.lines().next().unwrap().split(',').collect();
        let c = header.iter().position(|h| *h == name).unwrap();
        log.lines().skip(1).map(|l| l.split(',').nth(c).unwrap().to_string()).collect()
    };
    let on = dir.path().join("on");
    let (ok, _, err) = isotherm(&["slam", s(&seq), "--out", s(&on)]);
    assert!(ok, "{err}");
    let log = std::fs::read_to_string(on.join("frames.csv")).unwrap();
    let unobservable = column(&log, "unobservable");
    assert_eq!(unobservable.len(), 45);
    let flagged = unobservable.iter().skip(1).filter(|v| *v == "1").count();
    assert!(flagged >= 40, "{flagged} of 44 frames unobservable\n{log}");
    let sigma: Vec<f64> =
        column(&log, "evidence_sigma_px").iter().skip(1).filter_map(|v| v.parse().ok()).filter(|v: &f64| v.is_finite()).collect();
    assert!(sigma.iter().all(|&v| v > 0.5), "{sigma:?}");
    let poses = std::fs::read_to_string(on.join("trajectory.tum")).unwrap().lines().filter(|l| !l.starts_with('#')).count();
    assert!(poses <= 5, "{poses} poses written");
    // The check off: nothing lost, and the held estimate is off by the walk.
    let off = dir.path().join("off");
    let (ok, _, err) = isotherm(&["slam", s(&seq), "--out", s(&off), "--set", "evidence.max_sigma_px=0"]);
    assert!(ok, "{err}");
    let log = std::fs::read_to_string(off.join("frames.csv")).unwrap();
    assert!(column(&log, "lost").iter().filter(|v| *v == "1").count() <= 2, "{log}");
    let ate = ate_rmse_m(&seq, &off.join("trajectory.tum"));
    assert!(ate > 0.1, "ATE {ate} m without the check");
}
