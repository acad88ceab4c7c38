//! Sensor-model physics against analytic predictions: the τ step response, rolling-shutter
//! shear, counts→temperature radiometry, NETD, and determinism across thread counts.

mod common;
use common::{files, small_scenario, TempDir};
use isotherm_sequence::{image_io, layout, Sequence};
use isotherm_sim::generate::{generate, GenerateOptions, GenerateSummary};

fn run(dir: &TempDir, scenario: &str, frames: Option<usize>) -> Sequence {
    run_with_summary(dir, scenario, frames).0
}

fn run_with_summary(dir: &TempDir, scenario: &str, frames: Option<usize>) -> (Sequence, GenerateSummary) {
    let path = dir.write("scenario.toml", scenario);
    let loaded = isotherm::harness::scenario::HarnessScenario::load(&path).unwrap().loaded;
    let out = dir.path().join("seq");
    let summary = generate(&loaded, &GenerateOptions { out: out.clone(), force: true, seed: None, frames }, &|_, _| {}).unwrap();
    (Sequence::open(&out).unwrap(), summary)
}

/// A camera inside a blackbody sphere (every pixel sees `temperature_k`), noise and FPN off.
/// Population standard deviation of `values`.
fn standard_deviation(values: &[f64]) -> f64 {
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / values.len() as f64).sqrt()
}

fn uniform_scene(dir: &TempDir, temperature_k: f64, netd_k: f64, heating: &str) -> String {
    dir.write(
        "sphere.toml",
        &format!("[environment]\nreflected_temperature_k = 0.0\n[[object]]\nname = \"bb\"\nshape = \"sphere\"\nradius_m = 5.0\nposition_m = [0.0, 0.0, 1.0]\nmaterial = {{ emissivity = 1.0, temperature = {{ value_k = {temperature_k} }} {heating} }}\n"),
    );
    format!(
        r#"name = "uniform"
seed = 1
duration_s = 0.4
[scene]
file = "sphere.toml"
[trajectory.xyz_shake]
center_m = [0.0, 0.0, 1.0]
look_at_m = [1.0, 0.0, 1.0]
amplitude_m = [0.0, 0.0, 0.0]
frequency_hz = [1.0, 1.0, 1.0]
[camera]
width = 32
height = 24
rate_hz = RATE
[camera.microbolometer]
line_time_s = 0.0
min_samples_per_frame = 32
[camera.fpn]
column_counts_per_k = 0.0
shading_counts_per_k = 0.0
pixel_counts_per_k = 0.0
global_counts_per_k = 0.0
residual_counts = 0.0
gain_sigma = 0.0
[camera.noise]
netd_k = {netd_k}
dead_pixel_fraction = 0.0
hot_pixel_fraction = 0.0
[depth]
enabled = false
[imu]
enabled = false
[output]
rosbag = false
"#
    )
}

#[test]
fn temperature_step_gives_one_minus_exp_response() {
    let dir = TempDir::new("step");
    let tau = 0.008;
    let scenario =
        uniform_scene(&dir, 295.0, 0.0, ", heating = { start_s = 0.1, delta_k = 10.0, time_constant_s = 1e-7 }").replace("RATE", "1000.0");
    let seq = run(&dir, &scenario, Some(160));
    let value = |i: usize| {
        image_io::read_exr(&seq.dir.join(layout::GT_SIGNAL_DIR).join(layout::frame_file_name(i, "exr"))).unwrap().data[100] as f64
    };
    let (before, after) = (value(50), value(159));
    for (i, frame) in seq.frames.iter().enumerate().skip(101).take(40) {
        let t = frame.first_row_ns as f64 * 1e-9 - 0.1;
        let expected = 1.0 - (-t / tau).exp();
        let measured = (value(i) - before) / (after - before);
        assert!((measured - expected).abs() < 0.01, "t = {t}: {measured} vs {expected}");
    }
}

#[test]
fn counts_recover_temperature_within_50_mk_and_noise_matches_netd() {
    let dir = TempDir::new("radiometry");
    for t in [260.0, 275.0, 290.0, 305.0, 318.0, 330.0] {
        let seq = run(&dir, &uniform_scene(&dir, t, 0.0, "").replace("RATE", "30.0"), Some(2));
        let r = seq.calibration.cam0.thermal.radiometry;
        let raw = seq.raw_frame(&seq.frames[1]).unwrap();
        for &s in &raw.data {
            let recovered = r.temperature_k(f64::from(s));
            assert!((recovered - t).abs() < 0.05, "{t} K: recovered {recovered}");
        }
    }
    let netd = 0.04;
    let seq = run(
        &dir,
        &uniform_scene(&dir, 300.0, netd, "").replace("RATE", "30.0").replace("width = 32\nheight = 24", "width = 128\nheight = 96"),
        Some(6),
    );
    let thermal = &seq.calibration.cam0.thermal;
    let dl300 = isotherm_sim::radiometry::BandRadiance::new(&Default::default()).radiance_and_derivative(300.0).1;
    let counts_per_k = thermal.counts_per_radiance * dl300;
    let mut values = Vec::new();
    for f in &seq.frames {
        values.extend(seq.raw_frame(f).unwrap().data.iter().map(|&v| f64::from(v)));
    }
    let measured_netd = standard_deviation(&values) / counts_per_k;
    assert!((measured_netd - netd).abs() / netd < 0.05, "measured NETD {measured_netd} K");
}

/// The residual gain non-uniformity: invisible on a uniform scene at the temperature the
/// array was corrected at, σ_g of the contrast elsewhere (the old model multiplied the whole
/// count and showed σ_g·7000 counts on every scene).
#[test]
fn gain_non_uniformity_shows_only_in_contrast_to_the_corrected_temperature() {
    let dir = TempDir::new("gain");
    let sigma_g = 0.02;
    let sensor = "[camera.sensor_temperature]\nstart_k = 300.0\nwarmup_k = 0.0\nrandom_walk_k_per_sqrt_s = 0.0\n[depth]";
    let spatial_std = |temperature_k: f64| {
        let scenario = uniform_scene(&dir, temperature_k, 0.0, "")
            .replace("RATE", "30.0")
            .replace("gain_sigma = 0.0", &format!("gain_sigma = {sigma_g}"))
            .replace("[depth]", sensor);
        let seq = run(&dir, &scenario, Some(2));
        let raw = seq.raw_frame(&seq.frames[1]).unwrap();
        let values: Vec<f64> = raw.data.iter().map(|&v| f64::from(v)).collect();
        (standard_deviation(&values), seq)
    };
    let (flat, _) = spatial_std(300.0);
    assert!(flat < 0.6, "a scene at the corrected temperature shows {flat} counts RMS of gain pattern");
    let (contrast, seq) = spatial_std(320.0);
    let band = isotherm_sim::radiometry::BandRadiance::new(&Default::default());
    let delta_counts = seq.calibration.cam0.thermal.counts_per_radiance * (band.radiance(320.0) - band.radiance(300.0));
    let expected = sigma_g * delta_counts;
    assert!((contrast - expected).abs() < 0.1 * expected, "20 K of contrast: {contrast} counts RMS, expected {expected}");
}

#[test]
fn rolling_shutter_shears_a_vertical_edge_by_the_predicted_pixels_per_row() {
    let dir = TempDir::new("shear");
    dir.write(
        "edge.toml",
        "[environment]\nsky_zenith_k = 280.0\nsky_horizon_k = 280.0\nground_k = 280.0\n\
         [[object]]\nname = \"hot\"\nshape = \"plane\"\nsize_m = [10.0, 10.0]\nposition_m = [5.0, 5.0, 1.0]\nrotation_deg = [90.0, 0.0, -90.0]\nmaterial = { emissivity = 1.0, temperature = { value_k = 310.0 } }\n\
         [[object]]\nname = \"cold\"\nshape = \"plane\"\nsize_m = [10.0, 10.0]\nposition_m = [5.0, -5.0, 1.0]\nrotation_deg = [90.0, 0.0, -90.0]\nmaterial = { emissivity = 1.0, temperature = { value_k = 290.0 } }\n",
    );
    let omega = 2.0;
    let (rate, line_time) = (30.0, 100e-6);
    let t_center = 3.0 / rate + 0.5 * 255.0 * line_time;
    let mut points = String::new();
    for k in 0..=30 {
        let t = k as f64 * 0.01;
        let yaw = omega * (t - t_center);
        // world_from_camera: camera z = (cos, sin, 0), x = (sin, -cos, 0), y = (0, 0, -1).
        let m = nalgebra::Matrix3::new(yaw.sin(), 0.0, yaw.cos(), -yaw.cos(), 0.0, yaw.sin(), 0.0, -1.0, 0.0);
        let q = nalgebra::UnitQuaternion::from_matrix(&m);
        points.push_str(&format!(
            "[[trajectory.waypoints.points]]\nt_s = {t}\nposition_m = [0.0, 0.0, 1.0]\nquaternion_xyzw = [{}, {}, {}, {}]\n",
            q.i, q.j, q.k, q.w
        ));
    }
    let scenario = format!(
        "name = \"shear\"\nduration_s = 0.25\n[scene]\nfile = \"edge.toml\"\n[camera]\nwidth = 320\nheight = 256\nrate_hz = {rate}\ndistortion = [0.0, 0.0, 0.0, 0.0]\n[camera.microbolometer]\nline_time_s = {line_time}\n[depth]\nenabled = false\n[imu]\nenabled = false\n[output]\nrosbag = false\n{points}"
    );
    let seq = run(&dir, &scenario, Some(4));
    let signal = seq.groundtruth_image(layout::GT_SIGNAL_DIR, 3).unwrap();
    let fx = seq.calibration.cam0.intrinsics[0];
    let (lo, hi) =
        (signal.data.iter().cloned().fold(f32::INFINITY, f32::min), signal.data.iter().cloned().fold(f32::NEG_INFINITY, f32::max));
    let half = f64::from(0.5 * (lo + hi));
    let edge: Vec<(f64, f64)> = (20..236)
        .map(|row| {
            let r = &signal.data[row * 320..(row + 1) * 320];
            let col = (1..320).find(|&c| (f64::from(r[c - 1]) - half) * (f64::from(r[c]) - half) <= 0.0).unwrap();
            let (a, b) = (f64::from(r[col - 1]), f64::from(r[col]));
            (row as f64, col as f64 - 1.0 + (half - a) / (b - a))
        })
        .collect();
    let n = edge.len() as f64;
    let (mx, my) = (edge.iter().map(|e| e.0).sum::<f64>() / n, edge.iter().map(|e| e.1).sum::<f64>() / n);
    let slope = edge.iter().map(|e| (e.0 - mx) * (e.1 - my)).sum::<f64>() / edge.iter().map(|e| (e.0 - mx).powi(2)).sum::<f64>();
    let predicted = omega * fx * line_time;
    assert!((slope - predicted).abs() / predicted < 0.03, "shear {slope} px/row, predicted {predicted}");
}

#[test]
fn outputs_are_byte_identical_with_one_and_two_threads() {
    let dir = TempDir::new("determinism");
    let path = dir.write("scenario.toml", &small_scenario());
    let loaded = isotherm::harness::scenario::HarnessScenario::load(&path).unwrap().loaded;
    let mut trees = Vec::new();
    for threads in [1, 2] {
        let out = dir.path().join(format!("seq{threads}"));
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| generate(&loaded, &GenerateOptions { out: out.clone(), force: true, seed: None, frames: None }, &|_, _| {}))
            .unwrap();
        trees.push(out);
    }
    let (a, b) = (files(&trees[0]), files(&trees[1]));
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 20);
    for (fa, fb) in a.iter().zip(&b) {
        assert_eq!(fa.strip_prefix(&trees[0]).unwrap(), fb.strip_prefix(&trees[1]).unwrap());
        assert!(std::fs::read(fa).unwrap() == std::fs::read(fb).unwrap(), "{} differs", fa.display());
    }
}

/// "Use enough temporal samples that doubling them changes the output by less than a tenth of
/// the NETD": the quickstart (full resolution, handheld orbit) at the default sampling density
/// against twice as many renders per frame, RMS over the frame in kelvin at 300 K.
#[test]
fn doubling_the_temporal_samples_changes_the_signal_by_less_than_a_tenth_of_netd() {
    let dir = TempDir::new("convergence");
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quickstart.toml")).unwrap();
    let default_motion = isotherm_sim::microbolometer::MicrobolometerConfig::default().max_motion_px_per_sample;
    let mut images = Vec::new();
    for motion in [default_motion, default_motion / 2.0] {
        let scenario = base.replace("line_time_s = 27.8e-6", &format!("line_time_s = 27.8e-6\nmax_motion_px_per_sample = {motion}"));
        let seq = run(&dir, &format!("{scenario}\n[output]\nrosbag = false\n"), Some(3));
        images.push(seq.groundtruth_image(layout::GT_SIGNAL_DIR, 2).unwrap().data);
    }
    let band = isotherm_sim::radiometry::BandRadiance::new(&Default::default());
    let per_kelvin = band.radiance_and_derivative(300.0).1;
    let n = images[0].len() as f64;
    let rms_k = (images[0].iter().zip(&images[1]).map(|(a, b)| (f64::from(a - b) / per_kelvin).powi(2)).sum::<f64>() / n).sqrt();
    eprintln!("RMS change {rms_k:.5} K");
    assert!(rms_k < 0.004, "RMS change {rms_k} K");
}

/// The quickstart's signal at frame 5 with per-pixel temporal sampling (the default) and with
/// the global plan at the same motion limit (every pixel at the density of the image corner
/// and the nearest depth); returns the RMS difference in kelvin and the ratio of camera rays.
fn per_pixel_against_global(scene: &str) -> (f64, f64) {
    let dir = TempDir::new("per-pixel");
    let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/quickstart.toml")).unwrap();
    let base = base.replace("builtin:office", scene);
    let mut runs = Vec::new();
    for sampling in ["per-pixel", "global"] {
        let scenario = base.replace("line_time_s = 27.8e-6", &format!("line_time_s = 27.8e-6\nsampling = \"{sampling}\""));
        let (seq, summary) = run_with_summary(&dir, &format!("{scenario}\n[output]\nrosbag = false\n"), Some(6));
        runs.push((seq.groundtruth_image(layout::GT_SIGNAL_DIR, 5).unwrap().data, summary.primary_rays));
    }
    let band = isotherm_sim::radiometry::BandRadiance::new(&Default::default());
    let per_kelvin = band.radiance_and_derivative(300.0).1;
    let (per_pixel, global) = (&runs[0], &runs[1]);
    let n = per_pixel.0.len() as f64;
    let rms_k = (per_pixel.0.iter().zip(&global.0).map(|(a, b)| (f64::from(a - b) / per_kelvin).powi(2)).sum::<f64>() / n).sqrt();
    let ray_ratio = per_pixel.1 as f64 / global.1 as f64;
    eprintln!("{scene}: RMS difference {rms_k:.5} K, rays per-pixel / global {ray_ratio:.3}");
    (rms_k, ray_ratio)
}

/// Per-pixel sampling agrees with the global plan within NETD/10 RMS from at least a third
/// fewer rays on the static office (0.594 of them measured; 0.654 before the plan took depth
/// beyond the image, when the border band took the global count), and a quarter fewer on the
/// office with a walking person (whose moving box takes the global count; 0.668).
#[test]
fn per_pixel_sampling_matches_the_global_plan_with_fewer_rays() {
    for (scene, max_ray_ratio) in [("builtin:office", 0.65), (concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/office-person.toml"), 0.75)] {
        let (rms_k, ray_ratio) = per_pixel_against_global(scene);
        assert!(rms_k < 0.004, "{scene}: RMS difference {rms_k} K");
        assert!(ray_ratio < max_ray_ratio, "{scene}: per-pixel sampling cast {ray_ratio} of the global plan's rays");
    }
}

#[test]
fn a_moving_object_is_imaged_where_its_ground_truth_puts_it() {
    let dir = TempDir::new("moving");
    dir.write(
        "ball.toml",
        "[environment]\nsky_zenith_k = 280.0\nsky_horizon_k = 280.0\nground_k = 280.0\n\
         [[object]]\nname = \"ball\"\nshape = \"sphere\"\nradius_m = 0.3\nposition_m = [0.0, 5.0, 1.0]\n\
         material = { emissivity = 1.0, temperature = { value_k = 320.0 } }\n\
         motion = { amplitude_m = [1.5, 0.0, 0.0], period_s = 2.0 }\n",
    );
    let scenario = "name = \"moving\"\nduration_s = 0.5\n[scene]\nfile = \"ball.toml\"\n\
        [trajectory.xyz_shake]\ncenter_m = [0.0, 0.0, 1.0]\nlook_at_m = [0.0, 5.0, 1.0]\namplitude_m = [0.0, 0.0, 0.0]\nfrequency_hz = [1.0, 1.0, 1.0]\n\
        [camera]\nwidth = 160\nheight = 120\nrate_hz = 30.0\nhfov_deg = 60.0\ndistortion = [0.0, 0.0, 0.0, 0.0]\n\
        [camera.microbolometer]\nline_time_s = 0.0\n[depth]\nenabled = false\n[imu]\nenabled = false\n[output]\nrosbag = false\n";
    let seq = run(&dir, scenario, None);
    let poses = isotherm_sequence::records::read_tum(&dir.path().join("seq").join(layout::GT_OBJECTS_DIR).join("ball.tum")).unwrap();
    assert_eq!(poses.len(), seq.frames.len());
    let [fx, _, cx, _] = seq.calibration.cam0.intrinsics;
    let mut max_error_px: f64 = 0.0;
    for (k, frame) in seq.frames.iter().enumerate() {
        let t_s = frame.timestamp_ns as f64 * 1e-9;
        // The ground truth is the motion formula …
        let x_m = 1.5 * (std::f64::consts::TAU * t_s / 2.0).sin();
        let p = poses[k].pose.translation.vector;
        assert!((p.x - x_m).abs() < 1e-6 && (p.y - 5.0).abs() < 1e-9, "frame {k}: {p:?}");
        // … and the hot disc's centroid in the radiance image follows it.
        let radiance = seq.groundtruth_image(layout::GT_RADIANCE_DIR, k).unwrap();
        let lo = radiance.data.iter().fold(f32::INFINITY, |a, &v| a.min(v));
        let (mut sum, mut n) = (0.0, 0.0);
        for (i, &v) in radiance.data.iter().enumerate() {
            sum += f64::from(v - lo) * ((i % 160) as f64 + 0.5);
            n += f64::from(v - lo);
        }
        // An off-axis sphere images as an ellipse centred between the tangent rays' columns.
        let (alpha, beta) = ((p.x / p.y).atan(), (0.3 / p.x.hypot(p.y)).asin());
        let predicted_u = cx + 0.5 + fx * 0.5 * ((alpha + beta).tan() + (alpha - beta).tan());
        max_error_px = max_error_px.max((sum / n - predicted_u).abs());
    }
    assert!(max_error_px < 0.2, "disc centroid {max_error_px} px from the ground truth's projection");
}
