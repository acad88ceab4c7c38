//! `isotherm generate`: runs every sensor model over one trajectory and writes a sequence.
//!
//! Order of work: IMU (all samples), then the thermal camera frame by frame — adaptive
//! global-shutter renders fed to the microbolometer filter, readout at rolling-shutter times,
//! FPN + gain, temporal noise, defects, 14-bit quantisation, NUC freezes — with the registered
//! depth frame and the ground-truth images of each frame. Everything is written into a hidden
//! staging directory that is renamed into place after the manifest, so only complete
//! sequences ever appear under the requested name.

use crate::adc::{agc, Adc};
use crate::camera::{PinholeRadtan, RayTable};
use crate::error::{Result, SimError};
use crate::fpn::FixedPatternNoise;
use crate::microbolometer::{samples_for_interval, FocalPlane, Incident, IncidentSource};
use crate::noise::{PixelDefect, TemporalNoise};
use crate::nuc::{NucController, SensorTemperature};
use crate::radiometry::BandRadiance;
use crate::render::Renderer;
use crate::rolling_shutter::{to_ns, Readout};
use crate::scenario::{LoadedScenario, Scenario};
use crate::scene::Scene;
use crate::trajectory::Trajectory;
use isotherm_sequence::bag::{BagWriter, StaticTransform};
use isotherm_sequence::calibration::pose_to_matrix;
use isotherm_sequence::layout::*;
use isotherm_sequence::manifest::{Counts, Generator};
use isotherm_sequence::{atomic::StagingDir, DepthFrameRecord};
use isotherm_sequence::{
    image_io, records, Calibration, CameraCalibration, DepthCalibration, FrameRecord, GrayImageF32, GrayImageU16, ImuCalibration, Manifest,
    Pose, StampedPose, ThermalCalibration,
};
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Options of one generation run.
#[derive(Debug, Clone, Default)]
pub struct GenerateOptions {
    /// Output directory.
    pub out: PathBuf,
    /// Replace a non-empty output directory.
    pub force: bool,
    /// Override the scenario seed.
    pub seed: Option<u64>,
    /// Limit the number of thermal frames (the duration shrinks to match).
    pub frames: Option<usize>,
}

/// What a run produced.
#[derive(Debug, Clone, Default)]
pub struct GenerateSummary {
    /// The sequence directory.
    pub out: PathBuf,
    /// Thermal frames.
    pub frames: usize,
    /// Shutter corrections.
    pub nuc_events: usize,
    /// Frozen frames.
    pub nuc_frames: usize,
    /// Depth frames.
    pub depth_frames: usize,
    /// IMU samples.
    pub imu_samples: usize,
    /// Global-shutter renders fed to the microbolometer.
    pub renders: usize,
    /// Primary rays cast (renders, sharp ground truth and depth).
    pub primary_rays: u64,
}

/// Progress callback: (frames done, frames total).
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Generator name/version/git hash.
pub fn generator() -> Generator {
    Generator {
        name: "isotherm".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        git_hash: option_env!("ISOTHERM_GIT_HASH").unwrap_or("unknown").into(),
    }
}

struct CameraRig<'a> {
    camera: PinholeRadtan,
    rays: RayTable,
    renderer: Renderer<'a>,
    trajectory: &'a Trajectory,
}

impl CameraRig<'_> {
    /// Incident radiance of sub-pixel sample `sub` (pixel·spp + s).
    fn incident(&self, sub: usize, pose: &Pose, t_s: f64, render_index: u64) -> Incident {
        let subs = self.rays.samples.len() as u64;
        let dir = pose.rotation * self.rays.samples[sub];
        let hit = self.renderer.primary(&pose.translation.vector, &dir, t_s, render_index * subs + sub as u64);
        Incident { radiance: hit.radiance, surface: hit.surface }
    }

    fn render_pixel(&self, i: usize, pose: &Pose, t_s: f64, render_index: u64) -> f64 {
        let spp = self.rays.samples_per_pixel;
        (0..spp).map(|s| self.incident(i * spp + s, pose, t_s, render_index).radiance).sum::<f64>() / spp as f64
    }

    fn render_row(&self, row: usize, pose: &Pose, t_s: f64, render_index: u64, out: &mut [f64]) {
        let w = self.camera.width;
        for (col, value) in out.iter_mut().enumerate() {
            *value = self.render_pixel(row * w + col, pose, t_s, render_index);
        }
    }

    /// Sharp radiance with every row (and pixel) at its own readout time.
    fn render_rolling(&self, readout: &Readout, render_index: u64) -> Vec<f32> {
        let w = self.camera.width;
        let mut image = vec![0.0f32; w * self.camera.height];
        image.par_chunks_mut(w).enumerate().for_each(|(row, out)| {
            let mut values = vec![0.0; w];
            if readout.pixel_time_s == 0.0 {
                let t = readout.time_s(0, row);
                self.render_row(row, &self.trajectory.pose(t), t, render_index, &mut values);
            } else {
                for (col, value) in values.iter_mut().enumerate() {
                    let t = readout.time_s(col, row);
                    *value = self.render_pixel(row * w + col, &self.trajectory.pose(t), t, render_index);
                }
            }
            for (o, v) in out.iter_mut().zip(values) {
                *o = v as f32;
            }
        });
        image
    }

    /// Exact depth (z) and incidence cosine at the pixel centres, global shutter.
    fn render_depth(&self, pose: &Pose, t_s: f64) -> (Vec<f32>, Vec<f32>) {
        let n = self.camera.width * self.camera.height;
        let results: Vec<(f32, f32)> = (0..n)
            .into_par_iter()
            .map(|i| {
                let ray = self.rays.centre[i];
                let hit = self.renderer.primary(&pose.translation.vector, &(pose.rotation * ray), t_s, u64::MAX - i as u64);
                ((hit.distance_m * ray.z) as f32, hit.cos_incidence as f32)
            })
            .collect();
        results.into_iter().unzip()
    }
}

/// Surface key of the closed shutter.
const SHUTTER_SURFACE: u64 = u64::MAX;

/// The scene as seen during one microbolometer step: poses between the step's end points are
/// interpolated (lerp/slerp — the step is a few ms, far below the trajectory's bandwidth).
struct StepSource<'a, F: Fn(f64) -> Option<f64> + Sync> {
    rig: &'a CameraRig<'a>,
    t0: f64,
    t1: f64,
    pose0: Pose,
    pose1: Pose,
    render_index: u64,
    shutter: &'a F,
}

impl<F: Fn(f64) -> Option<f64> + Sync> IncidentSource for StepSource<'_, F> {
    fn incident(&self, sub: usize, t_s: f64) -> Incident {
        if let Some(radiance) = (self.shutter)(t_s) {
            return Incident { radiance, surface: SHUTTER_SURFACE };
        }
        let pose = if t_s >= self.t1 { self.pose1 } else { self.pose0.lerp_slerp(&self.pose1, (t_s - self.t0) / (self.t1 - self.t0)) };
        self.rig.incident(sub, &pose, t_s, self.render_index)
    }
}

fn load_scene(scenario: &Scenario, loaded: &LoadedScenario) -> Result<Scene> {
    if let Some(room) = &scenario.scene.procedural_room {
        let file = crate::scene::procedural::generate(room, scenario.seed);
        return Scene::build(&file, &loaded.base_dir, scenario.seed);
    }
    let spec = scenario.scene.file.as_deref().unwrap_or("builtin:office");
    Scene::load(spec, &loaded.base_dir, scenario.seed).map_err(|e| loaded.locate(e))
}

fn load_trajectory(scenario: &Scenario, loaded: &LoadedScenario) -> Result<Trajectory> {
    let tum = match &scenario.trajectory.tum {
        Some(t) => {
            let path = loaded.base_dir.join(&t.path);
            if !path.exists() {
                return Err(loaded.locate(SimError::config("trajectory.tum.path", format!("TUM file not found: {}", path.display()))));
            }
            Some(records::read_tum(&path)?)
        }
        None => None,
    };
    let trajectory = Trajectory::new(&scenario.trajectory, scenario.seed, tum.as_deref()).map_err(|e| loaded.locate(e))?;
    trajectory.validate(scenario.duration_s).map_err(|e| loaded.locate(e))?;
    Ok(trajectory)
}

/// Runs the scenario and writes the sequence.
pub fn generate(loaded: &LoadedScenario, options: &GenerateOptions, progress: Progress) -> Result<GenerateSummary> {
    let mut scenario = loaded.scenario.clone();
    if let Some(seed) = options.seed {
        scenario.seed = seed;
    }
    let c = &scenario.camera;
    let mut n_frames = if c.enabled { (scenario.duration_s * c.rate_hz + 1e-9).floor() as usize } else { 0 };
    if let Some(limit) = options.frames {
        if !c.enabled || limit == 0 {
            return Err(SimError::config("--frames", "needs an enabled camera and a positive count"));
        }
        n_frames = n_frames.min(limit);
        scenario.duration_s = n_frames as f64 / c.rate_hz;
    }
    if c.enabled && n_frames == 0 {
        return Err(loaded.locate(SimError::config("duration_s", "shorter than one frame period")));
    }
    let trajectory = load_trajectory(&scenario, loaded)?;
    let scene = if c.enabled { Some(load_scene(&scenario, loaded)?) } else { None };
    let staging = StagingDir::create(&options.out, options.force)?;
    let dir = staging.path().to_path_buf();
    let mut summary = GenerateSummary { out: options.out.clone(), ..Default::default() };
    let mut bag = if scenario.output.rosbag {
        Some(BagWriter::create(&dir.join(ROSBAG_DIR), &scenario.name.replace(|ch: char| !ch.is_ascii_alphanumeric(), "_"))?)
    } else {
        None
    };

    let imu = scenario.imu.enabled.then(|| crate::imu::simulate(&scenario.imu, &trajectory, scenario.duration_s, scenario.seed));
    if let Some(sim) = &imu {
        records::write_imu_csv(&dir.join(IMU0_DATA), &sim.measured)?;
        records::write_imu_csv(&dir.join(GT_IMU0_CLEAN), &sim.clean)?;
        records::write_body_csv(&dir.join(GT_BODY), &sim.body)?;
        summary.imu_samples = sim.measured.len();
    }
    let camera_from_imu = if scenario.imu.enabled { scenario.imu.camera_from_imu() } else { Pose::identity() };
    let timeshift_s = if scenario.imu.enabled { scenario.imu.timeshift_cam_imu_s } else { 0.0 };
    let mut imu_cursor = 0usize;
    let mut flush_imu = |bag: &mut Option<BagWriter>, until_ns: i64| -> Result<()> {
        if let (Some(bag), Some(sim)) = (bag.as_mut(), &imu) {
            while imu_cursor < sim.measured.len() && sim.measured[imu_cursor].timestamp_ns <= until_ns {
                bag.write_imu("/imu0", "imu0", &sim.measured[imu_cursor])?;
                imu_cursor += 1;
            }
        }
        Ok(())
    };
    if let Some(bag) = bag.as_mut() {
        let mut transforms =
            vec![StaticTransform { parent: "imu0".into(), child: "cam0".into(), parent_from_child: camera_from_imu.inverse() }];
        if scenario.depth.enabled {
            transforms.push(StaticTransform { parent: "cam0".into(), child: "depth0".into(), parent_from_child: Pose::identity() });
        }
        bag.write_tf_static(0, &transforms)?;
    }

    let band = BandRadiance::new(&c.band);
    let mut calibration_camera = None;
    if let Some(scene) = &scene {
        let camera = PinholeRadtan::from_config(&c.geometry())?;
        let rays = RayTable::new(&camera, c.render.subpixel_grid);
        let renderer = Renderer::new(scene, &band, c.render.clone(), scenario.seed);
        let rig = CameraRig { camera, rays, renderer, trajectory: &trajectory };
        let adc = Adc::new(&c.adc, &band)?;
        let (w, h) = (camera.width, camera.height);
        let n_pixels = w * h;
        let fpn = FixedPatternNoise::new(&c.fpn, w, h, scenario.seed);
        let sensor = SensorTemperature::new(&c.sensor_temperature, scenario.duration_s + 1.0, scenario.seed)?;
        let mut nuc = NucController::new(&c.nuc, &sensor)?;
        let noise = TemporalNoise::new(&c.noise, n_pixels, scenario.seed)?;
        let m = &c.microbolometer;
        let cam_calibration = CameraCalibration {
            camera_model: "pinhole".into(),
            intrinsics: camera.intrinsics,
            distortion_model: "radtan".into(),
            distortion_coeffs: camera.distortion,
            resolution: [w, h],
            t_cam_imu: pose_to_matrix(&camera_from_imu),
            timeshift_cam_imu: timeshift_s,
            rostopic: "/cam0/image_raw".into(),
            thermal: ThermalCalibration {
                tau_s: m.tau_s,
                line_time_s: m.line_time_s,
                pixel_time_s: m.pixel_time_s,
                frame_rate_hz: c.rate_hz,
                adc_bits: c.adc.bits,
                counts_per_radiance: adc.gain,
                counts_offset: adc.offset,
                radiometry: adc.radiometry,
                netd_k: c.noise.netd_k,
                band_um: c.band.response.first().zip(c.band.response.last()).map_or(c.band.band_um, |(a, b)| [a[0], b[0]]),
            },
        };

        for folder in [CAM0_RAW_DIR, GT_RADIANCE_DIR, GT_SIGNAL_DIR, GT_FPN_DIR, GT_DEPTH_DIR, DEPTH0_DIR, CAM0_AGC_DIR] {
            let wanted = match folder {
                GT_DEPTH_DIR => scenario.output.ground_truth_images && scenario.depth.enabled,
                GT_RADIANCE_DIR | GT_SIGNAL_DIR | GT_FPN_DIR => scenario.output.ground_truth_images,
                DEPTH0_DIR => scenario.depth.enabled,
                CAM0_AGC_DIR => c.adc.agc != crate::adc::Agc::None,
                _ => true,
            };
            if wanted {
                isotherm_sequence::atomic::create_dir(&dir.join(folder))?;
            }
        }
        let mut render_index: u64 = 0;
        let initial_pose = trajectory.pose(0.0);
        let initial: Vec<Incident> =
            (0..rig.rays.samples.len()).into_par_iter().map(|sub| rig.incident(sub, &initial_pose, 0.0, 0)).collect();
        render_index += 1;
        let mut plane = FocalPlane::new(w, rig.rays.samples_per_pixel, m.tau_s, 0.0, initial);
        let focal_px = camera.intrinsics[0].max(camera.intrinsics[1]);
        let half_diagonal_px = 0.5 * ((w * w + h * h) as f64).sqrt();
        let mut min_depth_m = 0.3;
        let mut last_counts: Option<Vec<u16>> = None;
        let mut frames = Vec::with_capacity(n_frames);
        let mut depth_frames = Vec::new();
        let mut gt_poses = Vec::with_capacity(n_frames);
        let noise_counts_per_k = adc.gain * adc.radiance_per_k_300;
        for k in 0..n_frames {
            let t_k = k as f64 / c.rate_hz;
            let t_next = (k + 1) as f64 / c.rate_hz;
            let frozen = nuc.update(t_k, &sensor);
            let readout = Readout { first_row_s: t_k, line_time_s: m.line_time_s, pixel_time_s: m.pixel_time_s };
            let n_samples = samples_for_interval(m, &trajectory, t_k, t_next, focal_px, half_diagonal_px, min_depth_m);
            let mut signal = vec![f64::NAN; n_pixels];
            let event = nuc.current;
            let shutter = |t: f64| event.covers(t).then(|| band.radiance(sensor.at(t)));
            let mut pose_start = trajectory.pose(t_k);
            for j in 1..=n_samples {
                let t = t_k + (t_next - t_k) * j as f64 / n_samples as f64;
                let pose_end = trajectory.pose(t);
                let source = StepSource {
                    rig: &rig,
                    t0: plane.time_s(),
                    t1: t,
                    pose0: pose_start,
                    pose1: pose_end,
                    render_index,
                    shutter: &shutter,
                };
                plane.step(t, &readout, &source, &mut signal);
                render_index += 1;
                summary.renders += 1;
                if shutter(t).is_none() {
                    summary.primary_rays += rig.rays.samples.len() as u64;
                }
                pose_start = pose_end;
            }
            let t_mid = readout.mid_s(w, h);
            let offsets = fpn.offsets(nuc.drift_k(t_mid, &sensor), nuc.current.index);
            let counts: Vec<u16> = match (&last_counts, frozen) {
                (Some(last), true) => last.clone(),
                _ => (0..n_pixels)
                    .into_par_iter()
                    .map(|i| match noise.defects[i] {
                        PixelDefect::Dead => 0,
                        defect => {
                            let hot = if defect == PixelDefect::Hot { noise.hot_offset_counts() } else { 0.0 };
                            let value = fpn.gain[i] * (adc.gain * signal[i] + adc.offset)
                                + offsets[i]
                                + noise_counts_per_k * noise.kelvin(k as u64, i, i / w, n_pixels)
                                + hot;
                            adc.quantise(value)
                        }
                    })
                    .collect(),
            };
            if frozen {
                summary.nuc_frames += 1;
            }
            let stamp_ns = to_ns(t_mid - timeshift_s);
            let filename = frame_file_name(k, "png");
            let raw = GrayImageU16 { width: w, height: h, data: counts };
            image_io::write_png16(&dir.join(CAM0_RAW_DIR).join(&filename), &raw)?;
            if let Some(agc_image) = agc(c.adc.agc, &raw.data, adc.max_count as u16) {
                image_io::write_png8(&dir.join(CAM0_AGC_DIR).join(&filename), w, h, &agc_image)?;
            }
            frames.push(FrameRecord {
                index: k,
                timestamp_ns: stamp_ns,
                first_row_ns: to_ns(t_k - timeshift_s),
                line_time_ns: to_ns(m.line_time_s),
                nuc: frozen,
                filename: filename.clone(),
            });
            let mid_pose = trajectory.pose(t_mid);
            gt_poses.push(StampedPose { timestamp_ns: stamp_ns, pose: mid_pose });
            let (exact_z, cos_incidence) = rig.render_depth(&mid_pose, t_mid);
            summary.primary_rays += n_pixels as u64;
            min_depth_m = exact_z.iter().copied().filter(|z| z.is_finite() && *z > 0.0).fold(f32::INFINITY, f32::min).min(50.0) as f64;
            let exr_name = frame_file_name(k, "exr");
            if scenario.output.ground_truth_images {
                let sharp = rig.render_rolling(&readout, render_index);
                render_index += 1;
                summary.primary_rays += (n_pixels * rig.rays.samples_per_pixel) as u64;
                for (folder, data) in [
                    (GT_RADIANCE_DIR, sharp),
                    (GT_SIGNAL_DIR, signal.iter().map(|&v| v as f32).collect()),
                    (GT_FPN_DIR, offsets.iter().map(|&v| v as f32).collect()),
                    (GT_DEPTH_DIR, exact_z.iter().map(|&z| if z.is_finite() { z } else { 0.0 }).collect()),
                ] {
                    if folder == GT_DEPTH_DIR && !scenario.depth.enabled {
                        continue;
                    }
                    image_io::write_exr(&dir.join(folder).join(&exr_name), &GrayImageF32 { width: w, height: h, data })?;
                }
            }
            let depth_image = scenario
                .depth
                .enabled
                .then(|| crate::depth::measure(&scenario.depth, &exact_z, &cos_incidence, w, scenario.seed, k as u64, DEPTH_UNITS_PER_M));
            if let Some(depth) = &depth_image {
                image_io::write_png16(&dir.join(DEPTH0_DIR).join(&filename), &GrayImageU16 { width: w, height: h, data: depth.clone() })?;
                depth_frames.push(DepthFrameRecord { index: k, timestamp_ns: stamp_ns, filename: filename.clone() });
            }
            flush_imu(&mut bag, stamp_ns)?;
            if let Some(bag) = bag.as_mut() {
                bag.write_mono16("/cam0/image_raw", "cam0", stamp_ns, &raw)?;
                bag.write_camera_info("/cam0/camera_info", "cam0", stamp_ns, &cam_calibration)?;
                if let Some(depth) = &depth_image {
                    let metres: Vec<f32> =
                        depth.iter().map(|&d| if d == 0 { f32::NAN } else { (f64::from(d) / DEPTH_UNITS_PER_M) as f32 }).collect();
                    bag.write_float_image("/depth0/image", "depth0", stamp_ns, w, h, &metres)?;
                }
                bag.write_pose("/groundtruth/pose", "world", stamp_ns, &mid_pose)?;
            }
            last_counts = Some(raw.data);
            progress(k + 1, n_frames);
        }
        records::write_frames_csv(&dir.join(CAM0_FRAMES), &frames)?;
        if scenario.depth.enabled {
            records::write_depth_frames_csv(&dir.join(DEPTH0_FRAMES), &depth_frames)?;
        }
        records::write_tum(&dir.join(GT_CAM0_TUM), &gt_poses)?;
        summary.frames = n_frames;
        summary.depth_frames = depth_frames.len();
        summary.nuc_events = nuc.count;
        calibration_camera = Some(cam_calibration);
    }
    flush_imu(&mut bag, i64::MAX)?;
    if let Some(bag) = bag {
        bag.finish()?;
    }
    write_metadata(&dir, &scenario, loaded, &summary, calibration_camera)?;
    staging.commit()?;
    Ok(summary)
}

fn write_metadata(
    dir: &Path,
    scenario: &Scenario,
    loaded: &LoadedScenario,
    summary: &GenerateSummary,
    camera: Option<CameraCalibration>,
) -> Result<()> {
    let camera = camera.unwrap_or_else(|| CameraCalibration {
        camera_model: "pinhole".into(),
        intrinsics: [1.0, 1.0, 0.0, 0.0],
        distortion_model: "radtan".into(),
        distortion_coeffs: [0.0; 4],
        resolution: [0, 0],
        t_cam_imu: pose_to_matrix(&scenario.imu.camera_from_imu()),
        timeshift_cam_imu: scenario.imu.timeshift_cam_imu_s,
        rostopic: "/cam0/image_raw".into(),
        thermal: ThermalCalibration {
            tau_s: 0.0,
            line_time_s: 0.0,
            pixel_time_s: 0.0,
            frame_rate_hz: 0.0,
            adc_bits: 0,
            counts_per_radiance: 0.0,
            counts_offset: 0.0,
            radiometry: isotherm_sequence::Radiometry { r: 0.0, b: 0.0, f: 0.0, o: 0.0 },
            netd_k: 0.0,
            band_um: [0.0, 0.0],
        },
    });
    let imu = &scenario.imu;
    let calibration = Calibration {
        cam0: camera,
        imu0: imu.enabled.then(|| ImuCalibration {
            accelerometer_noise_density: imu.accelerometer_noise_density,
            accelerometer_random_walk: imu.accelerometer_random_walk,
            gyroscope_noise_density: imu.gyroscope_noise_density,
            gyroscope_random_walk: imu.gyroscope_random_walk,
            update_rate: imu.rate_hz,
            rostopic: "/imu0".into(),
        }),
        depth0: (scenario.depth.enabled && scenario.camera.enabled).then(|| DepthCalibration {
            units_per_m: DEPTH_UNITS_PER_M,
            min_range_m: scenario.depth.min_range_m,
            max_range_m: scenario.depth.max_range_m,
            noise_a_m: scenario.depth.noise_a_m,
            noise_b_per_m: scenario.depth.noise_b_per_m,
            rostopic: "/depth0/image".into(),
        }),
    };
    calibration.write(&dir.join(CALIBRATION))?;
    let mut sensors = Vec::new();
    if scenario.camera.enabled {
        sensors.push("cam0".to_owned());
        if scenario.depth.enabled {
            sensors.push("depth0".to_owned());
        }
    }
    if imu.enabled {
        sensors.push("imu0".to_owned());
    }
    let resolved = LoadedScenario { scenario: scenario.clone(), ..loaded.clone() }.resolved();
    let manifest = Manifest {
        format_version: FORMAT_VERSION,
        generator: generator(),
        created_utc: String::new(),
        seed: scenario.seed,
        duration_s: scenario.duration_s,
        sensors,
        counts: Counts {
            frames: summary.frames,
            nuc_frames: summary.nuc_frames,
            nuc_events: summary.nuc_events,
            depth_frames: summary.depth_frames,
            imu_samples: summary.imu_samples,
        },
        ground_truth_images: scenario.output.ground_truth_images && scenario.camera.enabled,
        rosbag: scenario.output.rosbag,
        scenario: resolved,
    };
    manifest.write(&dir.join(MANIFEST))?;
    Ok(())
}
