//! The microbolometer-aware render against the simulator's physics: a map fitted to sharp
//! ground-truth radiance at slow frames predicts the blurred, rolling-shutter signal of a frame
//! under fast yaw better with the L-raster model than with a sharp single-time render.

mod common;
use common::TempDir;
use isotherm_sequence::{image_io, layout, Pose, Sequence};
use isotherm_sim::generate::{generate, GenerateOptions};
use isotherm_sim::trajectory::Trajectory;
use isotherm_slam::frontend::undistort::{intrinsics, Undistorter};
use isotherm_slam::mapping::optim::{LearningRates, MapAdam};
use isotherm_slam::microbolometer::{self, FrameInput, MicrobolometerParams, PixelWeights, UndistortionMap};
use isotherm_slam::raster::{CpuRasterizer, PixelGrads, Rasterizer};
use isotherm_slam::{Gaussian, GaussianMap, View};

/// Yaw amplitude A of θ(t) = A·cos(2π·f·t), rad: the peak rate 2π·f·A is 3 rad/s.
const YAW_AMPLITUDE_RAD: f64 = 3.0 / (2.0 * std::f64::consts::PI * YAW_FREQUENCY_HZ);
/// f: extremes (at rest) at frames 0 and 10, the fastest yaw at frame 5 (30 Hz).
const YAW_FREQUENCY_HZ: f64 = 1.5;
/// Adam iterations of the map fit (per fit frame, alternating).
const FIT_ITERATIONS: usize = 150;

fn scenario() -> String {
    // Camera at the quickstart's orbit start, yawing about the world z axis around the view of the
    // orbit centre; look-at waypoints every 20 ms (a C² spline through them).
    let (p, c) = ([0.0, -2.2, 1.5], [0.0, 0.0, 0.9]);
    let d = [c[0] - p[0], c[1] - p[1], c[2] - p[2]];
    let mut points = String::new();
    for i in 0..=22 {
        let t = i as f64 * 0.02;
        let th = YAW_AMPLITUDE_RAD * (2.0 * std::f64::consts::PI * YAW_FREQUENCY_HZ * t).cos();
        let look = [p[0] + th.cos() * d[0] - th.sin() * d[1], p[1] + th.sin() * d[0] + th.cos() * d[1], p[2] + d[2]];
        points.push_str(&format!(
            "[[trajectory.waypoints.points]]\nt_s = {t}\nposition_m = [{}, {}, {}]\nlook_at_m = [{}, {}, {}]\n",
            p[0], p[1], p[2], look[0], look[1], look[2]
        ));
    }
    format!(
        "name = \"fast-yaw\"\nseed = 3\nduration_s = 0.4\n[scene]\nfile = \"builtin:office\"\n{points}[camera]\nwidth = 160\nheight = 128\nhfov_deg = 50.0\nrate_hz = 30.0\n[camera.microbolometer]\ntau_s = 0.008\nline_time_s = 27.8e-6\n[depth]\nenabled = true\n[imu]\nenabled = false\n[output]\nrosbag = false\n"
    )
}

fn read(dir: &std::path::Path, folder: &str, k: usize) -> Vec<f32> {
    image_io::read_exr(&dir.join(folder).join(layout::frame_file_name(k, "exr"))).unwrap().data
}

#[test]
fn the_l_raster_render_predicts_the_simulated_signal_better_than_a_sharp_render() {
    let dir = TempDir::new("microbolometer-render");
    let path = dir.write("scenario.toml", &scenario());
    let loaded = isotherm::harness::scenario::HarnessScenario::load(&path).unwrap().loaded;
    let out = dir.path().join("seq");
    generate(&loaded, &GenerateOptions { out: out.clone(), force: true, seed: None, frames: None }, &|_, _| {}).unwrap();
    let sequence = Sequence::open(&out).unwrap();
    let camera = &sequence.calibration.cam0;
    let trajectory = Trajectory::new(&loaded.scenario.trajectory, loaded.scenario.seed, None).unwrap();
    let camera_from_world = |t_s: f64| -> Pose { trajectory.pose(t_s).inverse() };
    let rate = |t_s: f64| trajectory.sample(t_s).angular_velocity_in_camera_rad_s.norm();
    let frames = &sequence.frames;
    let (fit_frames, test_frame) = ([0usize, 10], 5usize);
    let t_first = |k: usize| frames[k].first_row_ns as f64 * 1e-9;
    // Mid-readout after the first row (pixel_time 0 in this scenario), s.
    let half_readout_s = 0.5 * (camera.resolution[1] - 1) as f64 * camera.thermal.line_time_s;
    for k in fit_frames {
        eprintln!("fit frame {k}: |ω| {:.3} rad/s", rate(t_first(k)));
        assert!(rate(t_first(k)) < 0.3, "fit frames are taken at rest");
    }
    eprintln!("test frame {test_frame}: |ω| {:.3} rad/s", rate(t_first(test_frame)));
    assert!(rate(t_first(test_frame)) > 2.5, "the test frame is under fast yaw");

    // Radiance and depth are in the raw (distorted) grid: undistort them to the rasterizer's pinhole.
    let k_raster = intrinsics(camera);
    let undistorter = Undistorter::new(camera);
    let (w, h) = (k_raster.width, k_raster.height);
    let image = |data: Vec<f32>| isotherm_slam::frontend::imgproc::Image { width: w, height: h, data };
    // Normalise radiance by the fit frames' range (the model is linear; the same affine map is
    // applied to every image, so no gain/offset fit is needed: signal and radiance are both in
    // W·m⁻²·sr⁻¹).
    let raw_fit: Vec<Vec<f32>> = fit_frames.iter().map(|&k| read(&out, layout::GT_RADIANCE_DIR, k)).collect();
    let (lo, hi) = raw_fit.iter().flatten().fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let norm = |v: &[f32]| v.iter().map(|&x| (x - lo) / (hi - lo)).collect::<Vec<f32>>();
    let targets: Vec<Vec<f32>> = raw_fit.iter().map(|r| undistorter.bilinear(&image(norm(r))).data).collect();
    // Initial map: one Gaussian per 2×2 pixels of each fit frame, back-projected with the exact depth.
    let mut map = GaussianMap::<f32>::new();
    for (i, &k) in fit_frames.iter().enumerate() {
        let depth = undistorter.nearest(&image(read(&out, layout::GT_DEPTH_DIR, k))).data;
        let world_from_camera = trajectory.pose(t_first(k) + half_readout_s);
        for y in (0..h).step_by(2) {
            for x in (0..w).step_by(2) {
                let z = f64::from(depth[y * w + x]);
                if !(z > 0.05 && z.is_finite()) {
                    continue;
                }
                let pc = nalgebra::Point3::new(
                    (x as f64 + 0.5 - k_raster.cx) / k_raster.fx * z,
                    (y as f64 + 0.5 - k_raster.cy) / k_raster.fy * z,
                    z,
                );
                let pw = world_from_camera * pc;
                let sigma = 1.2 * z / k_raster.fx;
                map.push(Gaussian {
                    mean: [pw.x as f32, pw.y as f32, pw.z as f32],
                    log_scale: [sigma.ln() as f32; 3],
                    rotation: [1.0, 0.0, 0.0, 0.0],
                    opacity_logit: 2.0,
                    intensity: targets[i][y * w + x],
                });
            }
        }
    }
    eprintln!("map: {} Gaussians", map.len());
    let mid = |k: usize| camera_from_world(t_first(k) + half_readout_s);
    let mut adam = MapAdam::new(LearningRates { means: 2e-4, log_scales: 5e-3, rotations: 1e-3, opacity_logits: 2e-2, intensities: 5e-3 });
    let fit_error = |map: &GaussianMap<f32>| -> f64 {
        fit_frames
            .iter()
            .zip(&targets)
            .map(|(&k, t)| {
                let r = CpuRasterizer.render(map, &View { intrinsics: k_raster, camera_from_world: mid(k) });
                r.intensity.iter().zip(t).map(|(a, b)| f64::from((a - b).abs())).sum::<f64>() / (w * h) as f64
            })
            .sum::<f64>()
            / fit_frames.len() as f64
    };
    let before = fit_error(&map);
    for it in 0..FIT_ITERATIONS * fit_frames.len() {
        let j = it % fit_frames.len();
        let view = View { intrinsics: k_raster, camera_from_world: mid(fit_frames[j]) };
        let r = CpuRasterizer.render(&map, &view);
        let loss = microbolometer::l1_loss(&r.intensity, &targets[j]).unwrap();
        let g = CpuRasterizer.backward(&map, &view, &r, &PixelGrads { intensity: &loss.grad, ..Default::default() }).unwrap();
        adam.step(&mut map, &g.map);
    }
    let after = fit_error(&map);
    eprintln!("map fit to the sharp radiance: mean |error| {before:.4} → {after:.4} (normalised units)");
    assert!(after < before);

    // The test frame, raw grid: the L-raster render at the exact poses of its raster times and
    // the sharp render at mid-readout, against the simulator's noise-free signal.
    let signal = norm(&read(&out, layout::GT_SIGNAL_DIR, test_frame));
    let map_raw = UndistortionMap::from_calibration(camera);
    let params = MicrobolometerParams {
        tau_s: camera.thermal.tau_s,
        line_time_ns: camera.thermal.line_time_s * 1e9,
        pixel_time_ns: camera.thermal.pixel_time_s * 1e9,
        ..MicrobolometerParams::default()
    };
    let mut errors = Vec::new();
    for p in [params, params.sharp()] {
        let weights = PixelWeights::new(&p, &map_raw).unwrap();
        let poses: Vec<Pose> = weights.schedule.offsets_s.iter().map(|&o| camera_from_world(t_first(test_frame) + o)).collect();
        let frame = FrameInput::<f32> { intrinsics: k_raster, poses: &poses, timestamp_ns: frames[test_frame].first_row_ns, offsets: None };
        let r = microbolometer::render(&CpuRasterizer, &map, &weights, &frame).unwrap();
        let mae = r.image.iter().zip(&signal).map(|(a, b)| f64::from((a - b).abs())).sum::<f64>() / signal.len() as f64;
        eprintln!("L = {}: mean |render − signal| {mae:.5} (normalised units)", p.num_rasters);
        errors.push(mae);
    }
    assert!(errors[0] < errors[1], "the L-raster render must be closer to the signal than the sharp one: {errors:?}");
}
