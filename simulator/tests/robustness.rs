//! The driver faults a scenario can ask for, read back from what `generate` writes: dropped
//! frames (`camera.drop_fraction`), IMU gaps (`imu.gaps`) and an unmodelled camera–IMU time
//! offset (`imu.unmodelled_timeshift_s`). Each run is compared with the same scenario without
//! the fault: everything the fault does not remove is identical.

use isotherm_sequence::bag_reader::{read_bag, BagTopics};
use isotherm_sequence::layout::{frame_file_name, CAM0_RAW_DIR, GT_RADIANCE_DIR, ROSBAG_DIR};
use isotherm_sequence::{FrameRecord, ImuSample, Sequence};
use isotherm_sim::dropouts::dropped_frames;
use isotherm_sim::generate::{generate, GenerateOptions};
use isotherm_sim::scenario::LoadedScenario;
use isotherm_sim::trajectory::Trajectory;
use std::path::{Path, PathBuf};

/// 20 frames of 64×48 at 30 Hz, a 400 Hz IMU, registered depth; `extra` goes at the end.
fn scenario(camera_extra: &str, imu_extra: &str) -> String {
    format!(
        r#"name = "robustness"
seed = 5
duration_s = 0.667

[scene]
file = "builtin:office"

[trajectory]
speed = "fast"

[trajectory.orbit]
center_m = [0.0, 0.0, 0.9]
radius_m = 2.2
height_m = 1.5
period_s = 20.0

[trajectory.handheld]

[camera]
width = 64
height = 48
{camera_extra}

[depth]
enabled = true

[imu]
rate_hz = 400.0
{imu_extra}
"#
    )
}

struct Dir(PathBuf);

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn temp_dir(name: &str) -> Dir {
    let dir = std::env::temp_dir().join(format!("isotherm-sim-robustness-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    Dir(dir)
}

fn load(dir: &Path, text: &str) -> Result<LoadedScenario, isotherm_sim::SimError> {
    LoadedScenario::from_text(&dir.join("scenario.toml"), text.to_owned())
}

fn run(dir: &Path, name: &str, text: &str) -> (LoadedScenario, Sequence) {
    let loaded = load(dir, text).unwrap();
    let out = dir.join(name);
    let summary = generate(&loaded, &GenerateOptions { out: out.clone(), ..Default::default() }, &|_, _| {}).unwrap();
    let sequence = Sequence::open(&out).unwrap();
    assert_eq!(summary.frames, sequence.frames.len());
    (loaded, sequence)
}

fn raw(sequence: &Sequence, frame: &FrameRecord) -> Vec<u16> {
    sequence.raw_frame(frame).unwrap().data
}

fn imu_key(s: &ImuSample) -> (i64, [f64; 3], [f64; 3]) {
    (s.timestamp_ns, s.gyro_rad_s.into(), s.accel_m_s2.into())
}

#[test]
fn dropped_frames_and_imu_gaps_remove_exactly_their_data_and_nothing_else() {
    let dir = temp_dir("drops");
    let (_, base) = run(&dir.0, "base", &scenario("", ""));
    let (loaded, faulty) = run(&dir.0, "faulty", &scenario("drop_fraction = 0.25", "gaps = [[0.2, 0.1], [0.5, 0.0125]]"));
    assert_eq!(base.frames.len(), 20);

    // Frames: exactly round(0.25 · 20) = 5 gone, the ones the keyed stream picks; the other 15
    // keep their index, timestamps, flags, counts and ground truth.
    let dropped = dropped_frames(20, 0.25, loaded.scenario.seed);
    assert_eq!(dropped.iter().filter(|&&d| d).count(), 5);
    let kept: Vec<&FrameRecord> = base.frames.iter().filter(|f| !dropped[f.index]).collect();
    assert_eq!(faulty.frames.iter().collect::<Vec<_>>(), kept);
    for (a, b) in kept.iter().zip(&faulty.frames) {
        assert_eq!(raw(&base, a), raw(&faulty, b), "frame {} is the same image", a.index);
    }
    for k in (0..20).filter(|&k| dropped[k]) {
        assert!(!faulty.dir.join(CAM0_RAW_DIR).join(frame_file_name(k, "png")).exists(), "frame {k} not written");
        assert!(!faulty.dir.join(GT_RADIANCE_DIR).join(frame_file_name(k, "exr")).exists());
    }
    let kept_gt: Vec<_> = base.groundtruth_cam0.iter().filter(|p| kept.iter().any(|f| f.timestamp_ns == p.timestamp_ns)).collect();
    assert_eq!(faulty.groundtruth_cam0.iter().collect::<Vec<_>>(), kept_gt);
    assert_eq!(faulty.depth_frames, base.depth_frames, "the depth sensor is a device of its own and still delivers");

    // IMU: [0.2, 0.3) s and [0.5, 0.5125) s at 400 Hz are 40 + 5 samples; the rest identical,
    // the ground truth complete.
    let in_gap = |t_ns: i64| (200_000_000..300_000_000).contains(&t_ns) || (500_000_000..512_500_000).contains(&t_ns);
    let expected: Vec<_> = base.imu.iter().filter(|s| !in_gap(s.timestamp_ns)).map(imu_key).collect();
    assert_eq!(base.imu.len() - expected.len(), 45);
    assert_eq!(faulty.imu.iter().map(imu_key).collect::<Vec<_>>(), expected);
    assert_eq!(faulty.groundtruth_body.len(), base.groundtruth_body.len());
    let counts = &faulty.manifest.as_ref().unwrap().counts;
    assert_eq!((counts.frames, counts.imu_samples, counts.depth_frames), (15, base.imu.len() - 45, 20));

    // The bag holds the same: 15 thermal frames with those stamps and counts, the gapped IMU.
    let bag = read_bag(&faulty.dir.join(ROSBAG_DIR), &BagTopics::default()).unwrap();
    assert_eq!(bag.thermal.iter().map(|f| f.timestamp_ns).collect::<Vec<_>>(), kept.iter().map(|f| f.timestamp_ns).collect::<Vec<_>>());
    for (image, frame) in bag.thermal.iter().zip(&faulty.frames) {
        assert_eq!(image.image.data, raw(&faulty, frame));
    }
    // (The bag carries full precision, the CSV 13 significant digits.)
    assert_eq!(bag.imu.len(), faulty.imu.len());
    for (b, c) in bag.imu.iter().zip(&faulty.imu) {
        assert_eq!(b.timestamp_ns, c.timestamp_ns);
        assert!((b.gyro_rad_s - c.gyro_rad_s).norm() < 1e-9 && (b.accel_m_s2 - c.accel_m_s2).norm() < 1e-9);
    }
    assert_eq!(bag.depth.len(), 20);

    // Deterministic: the same scenario writes the same frames again.
    let (_, again) = run(&dir.0, "again", &scenario("drop_fraction = 0.25", "gaps = [[0.2, 0.1], [0.5, 0.0125]]"));
    assert_eq!(again.frames, faulty.frames);
}

#[test]
fn an_unmodelled_time_offset_restamps_the_camera_but_the_calibration_reports_only_the_modelled_shift() {
    let dir = temp_dir("offset");
    let (_, base) = run(&dir.0, "base", &scenario("", ""));
    let (loaded, shifted) = run(&dir.0, "shifted", &scenario("", "timeshift_cam_imu_s = 0.002\nunmodelled_timeshift_s = 0.005"));
    assert_eq!(shifted.calibration.cam0.timeshift_cam_imu, 0.002, "the calibration knows only the modelled shift");
    // t_cam = t_imu − (0.002 + 0.005): every camera stamp 7 ms earlier, the IMU clock unchanged.
    assert_eq!(shifted.frames.len(), base.frames.len());
    for (a, b) in base.frames.iter().zip(&shifted.frames) {
        assert!((a.timestamp_ns - 7_000_000 - b.timestamp_ns).abs() <= 1, "{} vs {}", a.timestamp_ns, b.timestamp_ns);
        assert!((a.first_row_ns - 7_000_000 - b.first_row_ns).abs() <= 1);
        assert_eq!(raw(&base, a), raw(&shifted, b), "the same images");
    }
    assert_eq!(shifted.imu.iter().map(imu_key).collect::<Vec<_>>(), base.imu.iter().map(imu_key).collect::<Vec<_>>());
    // The ground truth at a camera stamp is the trajectory at stamp + 7 ms, not at stamp + 2 ms
    // (what a system trusting the calibration assumes): at this speed the two are far apart.
    let trajectory = Trajectory::new(&loaded.scenario.trajectory, loaded.scenario.seed, None).unwrap();
    for gt in &shifted.groundtruth_cam0 {
        let t_s = gt.timestamp_ns as f64 * 1e-9;
        let true_pose = trajectory.pose(t_s + 0.007);
        assert!((true_pose.translation.vector - gt.pose.translation.vector).norm() < 1e-6);
        let believed = trajectory.pose(t_s + 0.002);
        assert!((believed.translation.vector - gt.pose.translation.vector).norm() > 1e-3);
    }
}

#[test]
fn the_new_keys_are_checked_and_errors_name_key_and_line() {
    let dir = temp_dir("keys");
    let message = |camera: &str, imu: &str| load(&dir.0, &scenario(camera, imu)).unwrap_err().to_string();
    let line_of = |text: &str, needle: &str| text.lines().position(|l| l.contains(needle)).unwrap() + 1;
    let text = scenario("drop_fraction = 1.0", "");
    let m = message("drop_fraction = 1.0", "");
    assert!(m.contains(&format!("scenario.toml:{}: camera.drop_fraction: must be in [0, 1)", line_of(&text, "drop_fraction"))), "{m}");
    let m = message("drop_fraction = -0.1", "");
    assert!(m.contains("camera.drop_fraction"), "{m}");
    let text = scenario("", "gaps = [\n  [0.2, 0.1],\n  [0.5, -1.0],\n]");
    let m = message("", "gaps = [\n  [0.2, 0.1],\n  [0.5, -1.0],\n]");
    assert!(m.contains(&format!("scenario.toml:{}: imu.gaps[1]: need", line_of(&text, "[0.5, -1.0]"))), "{m}");
    let text = scenario("", "unmodelled_timeshift_s = 5.0");
    let m = message("", "unmodelled_timeshift_s = 5.0");
    assert!(m.contains(&format!("scenario.toml:{}: imu.unmodelled_timeshift_s", line_of(&text, "unmodelled"))), "{m}");
    let m = message("", "gaps = [[0.2]]");
    let text = scenario("", "gaps = [[0.2]]");
    assert!(
        m.contains(&format!("scenario.toml:{}: invalid length 1", line_of(&text, "gaps"))),
        "a malformed gap is a located parse error: {m}"
    );
}
