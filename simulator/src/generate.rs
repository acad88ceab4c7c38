//! `isotherm generate`: runs every sensor model over one trajectory and writes a sequence.
//!
//! Order of work: IMU (all samples), then the thermal camera frame by frame — adaptive
//! global-shutter renders fed to the microbolometer filter, readout at rolling-shutter times,
//! FPN + gain, temporal noise, defects, 14-bit quantisation, NUC freezes — with the registered
//! depth frame and the ground-truth images of each frame; frames the driver drops
//! ([`crate::dropouts`]) are simulated but not written. Everything is written into a hidden
//! staging directory that is renamed into place after the manifest, so only complete
//! sequences ever appear under the requested name.

use crate::adc::{agc, Agc};
use crate::error::{Result, SimError};
use crate::imu::ImuSimulation;
use crate::radiometry::BandRadiance;
use crate::scenario::{LoadedScenario, Scenario};
use crate::scene::Scene;
use crate::thermal_camera::{CollectedFrame, ThermalCamera, MAX_PENDING};
use crate::trajectory::Trajectory;
use isotherm_sequence::bag::{BagWriter, StaticTransform};
use isotherm_sequence::calibration::pose_to_matrix;
use isotherm_sequence::layout::*;
use isotherm_sequence::manifest::{Counts, Generator};
use isotherm_sequence::seconds_to_ns;
use isotherm_sequence::{atomic::StagingDir, DepthFrameRecord};
use isotherm_sequence::{
    image_io, records, Calibration, CameraCalibration, DepthCalibration, FrameRecord, GrayImageF32, GrayImageU16, Manifest, Pose,
    StampedPose, ThermalCalibration,
};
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
    /// Thermal frames written.
    pub frames: usize,
    /// Shutter corrections.
    pub nuc_events: usize,
    /// Frozen frames (of those written).
    pub nuc_frames: usize,
    /// Frames simulated but dropped (`camera.drop_fraction`), not counted in `frames`.
    pub dropped_frames: usize,
    /// Depth frames.
    pub depth_frames: usize,
    /// IMU samples.
    pub imu_samples: usize,
    /// Global-shutter renders fed to the microbolometer.
    pub renders: usize,
    /// Primary rays cast (renders, edge probes, sharp ground truth and depth).
    pub primary_rays: u64,
    /// Rays spent bisecting edge crossings.
    pub edge_probes: u64,
    /// Wall time of the camera loop's stages (not part of any output).
    pub stage_times: StageTimes,
    /// The wgpu adapter the camera rendered on (None: the CPU backend).
    pub gpu_adapter: Option<String>,
}

/// Wall time of the per-frame stages of the camera loop, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// The thermal frame: sampling plan, rendering and integration, FPN, noise, counts (on the
    /// GPU backend the frame's depth and sharp renders too: they run in its submission).
    pub camera_s: f64,
    /// Of which the temporal sampling plan.
    pub plan_s: f64,
    /// Of which rendering and integrating the focal plane.
    pub integrate_s: f64,
    /// The exact depth render (CPU backend).
    pub depth_s: f64,
    /// The sharp ground-truth render (CPU backend).
    pub sharp_s: f64,
    /// Everything else: image encoding and writing, the depth sensor model, the bag.
    pub outputs_s: f64,
    /// Device time of the GPU backend's focal-plane and sharp kernels (timestamps at their
    /// passes; 0 on the CPU backend or without timestamps). With frames in flight it overlaps
    /// the stages above.
    pub gpu_kernels_s: f64,
}

impl std::ops::AddAssign for StageTimes {
    fn add_assign(&mut self, other: Self) {
        self.camera_s += other.camera_s;
        self.plan_s += other.plan_s;
        self.integrate_s += other.integrate_s;
        self.depth_s += other.depth_s;
        self.sharp_s += other.sharp_s;
        self.outputs_s += other.outputs_s;
        self.gpu_kernels_s += other.gpu_kernels_s;
    }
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

pub(crate) fn load_scene(scenario: &Scenario, loaded: &LoadedScenario) -> Result<Scene> {
    if let Some(room) = &scenario.scene.procedural_room {
        let file = crate::scene::procedural::generate(room, scenario.seed);
        return Scene::build(&file, &loaded.base_dir, scenario.seed);
    }
    let spec = scenario.scene.file.as_deref().unwrap_or("builtin:office");
    Scene::load(spec, &loaded.base_dir, scenario.seed).map_err(|e| loaded.locate(e))
}

pub(crate) fn load_trajectory(scenario: &Scenario, loaded: &LoadedScenario) -> Result<Trajectory> {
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

/// Where a run writes: the staging directory, the bag, and the IMU messages still to interleave.
struct Outputs<'a> {
    dir: PathBuf,
    bag: Option<BagWriter>,
    imu: Option<&'a ImuSimulation>,
    imu_cursor: usize,
}

impl Outputs<'_> {
    /// Writes the bag's IMU messages up to `until_ns`, keeping the bag in time order.
    fn flush_imu(&mut self, until_ns: i64) -> Result<()> {
        if let (Some(bag), Some(sim)) = (self.bag.as_mut(), self.imu) {
            while self.imu_cursor < sim.measured.len() && sim.measured[self.imu_cursor].timestamp_ns <= until_ns {
                bag.write_imu(IMU0_TOPIC, "imu0", &sim.measured[self.imu_cursor])?;
                self.imu_cursor += 1;
            }
        }
        Ok(())
    }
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
    let bag_name = scenario.name.replace(|ch: char| !ch.is_ascii_alphanumeric(), "_");
    let bag = if scenario.output.rosbag { Some(BagWriter::create(&dir.join(ROSBAG_DIR), &bag_name)?) } else { None };

    let imu = scenario.imu.enabled.then(|| crate::imu::simulate(&scenario.imu, &trajectory, scenario.duration_s, scenario.seed));
    if let Some(sim) = &imu {
        records::write_imu_csv(&dir.join(IMU0_DATA), &sim.measured)?;
        records::write_imu_csv(&dir.join(GT_IMU0_CLEAN), &sim.clean)?;
        records::write_body_csv(&dir.join(GT_BODY), &sim.body)?;
        summary.imu_samples = sim.measured.len();
    }
    let camera_from_imu = if scenario.imu.enabled { scenario.imu.camera_from_imu() } else { Pose::identity() };
    let mut out = Outputs { dir: dir.clone(), bag, imu: imu.as_ref(), imu_cursor: 0 };
    if let Some(bag) = out.bag.as_mut() {
        let mut transforms =
            vec![StaticTransform { parent: "imu0".into(), child: "cam0".into(), parent_from_child: camera_from_imu.inverse() }];
        if scenario.depth.enabled {
            transforms.push(StaticTransform { parent: "cam0".into(), child: "depth0".into(), parent_from_child: Pose::identity() });
        }
        bag.write_tf_static(0, &transforms)?;
    }
    let band = BandRadiance::new(&c.band);
    let calibration = match &scene {
        Some(scene) => {
            let mut camera = ThermalCamera::new(c, scene, &band, &trajectory, scenario.seed, scenario.duration_s)?;
            let written = write_camera(&scenario, &mut camera, &mut out, n_frames, &camera_from_imu, &mut summary, progress)?;
            write_moving_objects(&dir, scene, &written.timestamps_ns, scenario.true_timeshift_s())?;
            (summary.renders, summary.primary_rays, summary.nuc_events) = (camera.renders, camera.primary_rays, camera.nuc_events());
            summary.edge_probes = camera.edge_probes();
            summary.gpu_adapter = camera.gpu_adapter().map(str::to_owned);
            let times = &mut summary.stage_times;
            (times.plan_s, times.integrate_s, times.depth_s, times.sharp_s) =
                (camera.plan_s, camera.integrate_s, camera.depth_s, camera.sharp_s);
            times.camera_s -= camera.depth_s + camera.sharp_s;
            times.gpu_kernels_s = camera.gpu_kernel_s().unwrap_or(0.0);
            Some(written.calibration)
        }
        None => None,
    };
    out.flush_imu(i64::MAX)?;
    if let Some(bag) = out.bag {
        bag.finish()?;
    }
    write_metadata(&dir, &scenario, loaded, &summary, calibration)?;
    staging.commit()?;
    Ok(summary)
}

/// Creates the folders the camera writes into.
fn create_camera_dirs(scenario: &Scenario, dir: &Path) -> Result<()> {
    let gt = scenario.output.ground_truth_images;
    let wanted = [
        (CAM0_RAW_DIR, true),
        (GT_RADIANCE_DIR, gt),
        (GT_SIGNAL_DIR, gt),
        (GT_FPN_DIR, gt),
        (GT_DEPTH_DIR, gt && scenario.depth.enabled),
        (DEPTH0_DIR, scenario.depth.enabled),
        (CAM0_AGC_DIR, scenario.camera.adc.agc != Agc::None),
    ];
    for (folder, _) in wanted.iter().filter(|(_, w)| *w) {
        isotherm_sequence::atomic::create_dir(&dir.join(folder))?;
    }
    Ok(())
}

/// What [`write_camera`] returns: the camera calibration and the frame timestamps.
struct CameraWritten {
    calibration: CameraCalibration,
    timestamps_ns: Vec<i64>,
}

/// An image file to encode and write.
type ImageJob = Box<dyn FnOnce() -> Result<()> + Send>;

/// Image files encoded and written on threads of their own ([`image_writer_threads`]) while the
/// next frame is simulated (PNG and EXR encoding is single-threaded and was a quarter of the
/// frame time on the GPU backend at 640×512). The files are independent, so their order does
/// not matter; the first error is kept and returned when the queue is closed, before anything
/// is committed.
struct ImageQueue {
    jobs: std::sync::mpsc::SyncSender<ImageJob>,
    dir: PathBuf,
}

impl ImageQueue {
    fn write(&self, job: ImageJob) -> Result<()> {
        self.jobs.send(job).map_err(|_| SimError::io(&self.dir, std::io::Error::other("the image writer thread stopped")))
    }

    fn png16(&self, path: PathBuf, image: GrayImageU16) -> Result<()> {
        self.write(Box::new(move || image_io::write_png16(&path, &image).map_err(SimError::from)))
    }

    fn exr(&self, path: PathBuf, image: GrayImageF32) -> Result<()> {
        self.write(Box::new(move || image_io::write_exr(&path, &image).map_err(SimError::from)))
    }
}

/// Simulates every thermal frame and writes those the driver delivers, with the depth frames.
fn write_camera(
    scenario: &Scenario,
    camera: &mut ThermalCamera,
    out: &mut Outputs,
    n_frames: usize,
    camera_from_imu: &Pose,
    summary: &mut GenerateSummary,
    progress: Progress,
) -> Result<CameraWritten> {
    create_camera_dirs(scenario, &out.dir)?;
    let dir = out.dir.clone();
    std::thread::scope(|scope| {
        let (jobs, receiver) = std::sync::mpsc::sync_channel::<ImageJob>(16);
        let receiver = std::sync::Arc::new(std::sync::Mutex::new(receiver));
        let writers: Vec<_> = (0..image_writer_threads())
            .map(|_| {
                let receiver = std::sync::Arc::clone(&receiver);
                scope.spawn(move || {
                    let mut first = Ok(());
                    // A poisoned lock means another writer panicked; its join reports that.
                    while let Some(job) = receiver.lock().ok().and_then(|r| r.recv().ok()) {
                        if first.is_ok() {
                            first = job();
                        }
                    }
                    first
                })
            })
            .collect();
        let queue = ImageQueue { jobs, dir: dir.clone() };
        let written = camera_loop(scenario, camera, out, n_frames, camera_from_imu, summary, progress, &queue);
        drop(queue);
        let mut images = Ok(());
        for writer in writers {
            let result = writer.join().map_err(|_| SimError::io(&dir, std::io::Error::other("an image writer thread panicked")))?;
            images = images.and(result);
        }
        let written = written?;
        images.map(|()| written)
    })
}

/// Image writer threads: one per four cores, at most four (a 640×512 frame with every
/// ground-truth image is six PNG/EXR files, about 20 ms of single-threaded encoding — more
/// than the GPU backend's frame time). The files are independent, so the number of writers
/// changes no output.
fn image_writer_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get()).div_ceil(4).clamp(1, 4)
}

/// The frame loop of [`write_camera`]; image files go through `images`.
#[allow(clippy::too_many_arguments)]
fn camera_loop(
    scenario: &Scenario,
    camera: &mut ThermalCamera,
    out: &mut Outputs,
    n_frames: usize,
    camera_from_imu: &Pose,
    summary: &mut GenerateSummary,
    progress: Progress,
    images: &ImageQueue,
) -> Result<CameraWritten> {
    // The calibration reports the calibrated shift; the stamps carry the true one (the two
    // differ by imu.unmodelled_timeshift_s).
    let reported_timeshift_s = if scenario.imu.enabled { scenario.imu.timeshift_cam_imu_s } else { 0.0 };
    let timeshift_s = scenario.true_timeshift_s();
    let calibration = camera.calibration(camera_from_imu, reported_timeshift_s);
    let (w, h) = (camera.rig.camera.width, camera.rig.camera.height);
    let dropped = crate::dropouts::dropped_frames(n_frames, scenario.camera.drop_fraction, scenario.seed);
    let (mut frames, mut depth_frames, mut gt_poses) = (Vec::with_capacity(n_frames), Vec::new(), Vec::with_capacity(n_frames));
    // Submit 0 and 1; then submit k + 2, collect k, write k: on the GPU backend frame k is
    // finished while k + 2 is planned and the device renders k + 1 (on the CPU backend `submit`
    // only steps the shutter controller and `collect` does the work; the outputs are the same).
    let want_sharp = scenario.output.ground_truth_images;
    let ahead = MAX_PENDING - 1;
    for k in 0..ahead.min(n_frames) {
        camera.submit(k, want_sharp)?;
    }
    for (k, &is_dropped) in dropped.iter().enumerate() {
        // A dropped frame is simulated in full (every stateful model and random stream runs
        // on, so the delivered frames do not depend on which drop); only its thermal outputs
        // are not written. The depth sensor is a device of its own and still delivers.
        let delivered = !is_dropped;
        let started = std::time::Instant::now();
        if k + ahead < n_frames {
            camera.submit(k + ahead, want_sharp)?;
        }
        let collected = camera.collect()?;
        let submitted = std::time::Instant::now();
        let CollectedFrame { frame, t_mid_s: t_mid, mid_pose, exact_z, cos_incidence, sharp } = collected;
        let stamp_ns = seconds_to_ns(t_mid - timeshift_s);
        let filename = frame_file_name(k, "png");
        let raw = GrayImageU16 { width: w, height: h, data: frame.counts };
        if delivered {
            summary.nuc_frames += usize::from(frame.frozen);
            images.png16(out.dir.join(CAM0_RAW_DIR).join(&filename), raw.clone())?;
            if let Some(agc_image) = agc(scenario.camera.adc.agc, &raw.data, camera.adc().max_count as u16) {
                let path = out.dir.join(CAM0_AGC_DIR).join(&filename);
                images.write(Box::new(move || image_io::write_png8(&path, w, h, &agc_image).map_err(SimError::from)))?;
            }
            frames.push(FrameRecord {
                index: k,
                timestamp_ns: stamp_ns,
                first_row_ns: seconds_to_ns(frame.readout.first_row_s - timeshift_s),
                line_time_ns: seconds_to_ns(scenario.camera.microbolometer.line_time_s),
                nuc: frame.frozen,
                filename: filename.clone(),
            });
            gt_poses.push(StampedPose { timestamp_ns: stamp_ns, pose: mid_pose });
            if let Some(sharp) = sharp {
                let mut exrs = vec![(GT_RADIANCE_DIR, sharp), (GT_SIGNAL_DIR, to_f32(&frame.signal)), (GT_FPN_DIR, to_f32(&frame.offsets))];
                if scenario.depth.enabled {
                    exrs.push((GT_DEPTH_DIR, exact_z.iter().map(|&z| if z.is_finite() { z } else { 0.0 }).collect()));
                }
                for (folder, data) in exrs {
                    images.exr(out.dir.join(folder).join(frame_file_name(k, "exr")), GrayImageF32 { width: w, height: h, data })?;
                }
            }
        } else {
            summary.dropped_frames += 1;
        }
        let depth = scenario
            .depth
            .enabled
            .then(|| crate::depth::measure(&scenario.depth, &exact_z, &cos_incidence, w, scenario.seed, k as u64, DEPTH_UNITS_PER_M));
        if let Some(depth) = &depth {
            images.png16(out.dir.join(DEPTH0_DIR).join(&filename), GrayImageU16 { width: w, height: h, data: depth.clone() })?;
            depth_frames.push(DepthFrameRecord { index: k, timestamp_ns: stamp_ns, filename });
        }
        out.flush_imu(stamp_ns)?;
        if let Some(bag) = out.bag.as_mut() {
            if delivered {
                bag.write_mono16(CAM0_TOPIC, "cam0", stamp_ns, &raw)?;
                bag.write_camera_info("/cam0/camera_info", "cam0", stamp_ns, &calibration)?;
            }
            if let Some(depth) = &depth {
                let metres: Vec<f32> =
                    depth.iter().map(|&d| if d == 0 { f32::NAN } else { (f64::from(d) / DEPTH_UNITS_PER_M) as f32 }).collect();
                bag.write_float_image(DEPTH0_TOPIC, "depth0", stamp_ns, w, h, &metres)?;
            }
            if delivered {
                bag.write_pose("/groundtruth/pose", "world", stamp_ns, &mid_pose)?;
            }
        }
        let times = &mut summary.stage_times;
        times.camera_s += (submitted - started).as_secs_f64();
        times.outputs_s += submitted.elapsed().as_secs_f64();
        progress(k + 1, n_frames);
    }
    records::write_frames_csv(&out.dir.join(CAM0_FRAMES), &frames)?;
    if scenario.depth.enabled {
        records::write_depth_frames_csv(&out.dir.join(DEPTH0_FRAMES), &depth_frames)?;
    }
    records::write_tum(&out.dir.join(GT_CAM0_TUM), &gt_poses)?;
    summary.frames = frames.len();
    summary.depth_frames = depth_frames.len();
    Ok(CameraWritten { calibration, timestamps_ns: gt_poses.iter().map(|p| p.timestamp_ns).collect() })
}

/// Ground truth of the moving objects: world_from_object at every camera timestamp (the
/// mid-exposure time of the frame), one `groundtruth/objects/NAME.tum` each.
fn write_moving_objects(dir: &Path, scene: &Scene, timestamps_ns: &[i64], timeshift_s: f64) -> Result<()> {
    let moving: Vec<_> = scene.objects.iter().filter(|o| o.motion.is_some()).collect();
    if moving.is_empty() {
        return Ok(());
    }
    let folder = dir.join(GT_OBJECTS_DIR);
    isotherm_sequence::atomic::create_dir(&folder)?;
    for object in moving {
        let poses: Vec<StampedPose> = timestamps_ns
            .iter()
            .map(|&timestamp_ns| StampedPose {
                timestamp_ns,
                pose: object.object_from_world_at(timestamp_ns as f64 * 1e-9 + timeshift_s).inverse(),
            })
            .collect();
        let name: String = object.name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect();
        records::write_tum(&folder.join(format!("{name}.tum")), &poses)?;
    }
    Ok(())
}

fn to_f32(values: &[f64]) -> Vec<f32> {
    values.iter().map(|&v| v as f32).collect()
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
        rostopic: CAM0_TOPIC.into(),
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
        imu0: imu.enabled.then(|| imu.kalibr_calibration()),
        depth0: (scenario.depth.enabled && scenario.camera.enabled).then(|| DepthCalibration {
            units_per_m: DEPTH_UNITS_PER_M,
            min_range_m: scenario.depth.min_range_m,
            max_range_m: scenario.depth.max_range_m,
            noise_a_m: scenario.depth.noise_a_m,
            noise_b_per_m: scenario.depth.noise_b_per_m,
            rostopic: DEPTH0_TOPIC.into(),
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
