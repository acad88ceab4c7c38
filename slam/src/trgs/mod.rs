//! TRGS-SLAM, the thermal-inertial system: Carmichael et al., "TRGS-SLAM" (2026), a 3D
//! Gaussian splatting SLAM on raw microbolometer images with a continuous-time trajectory and
//! an IMU (`isotherm slam --system trgs`, `[slam] system = "trgs"`).
//!
//! # The algorithm, stage by stage (and where each lives)
//! - **Input** ([`input`]): raw counts block-averaged by the downsample factor and scaled to
//!   [0, 1]; the image stays in the raw (distorted) grid. NUC-frozen frames are skipped by
//!   the driver ([`crate::system::run`]).
//! - **Initialisation**: the first frame's pose is the identity, control points start there,
//!   FPN and intensity splines at zero; a plane of Gaussians one unit ahead ([`map`]) is fitted
//!   to the first image for `mapping.init_iterations` with trajectory and FPN frozen.
//! - **Tracking** ([`tracking`]): the spline is extended to the new frame's readout (by
//!   duplication during the first keyframes, then by fitting the new control points to
//!   [`prediction`]s); the frame's control points are fitted with the map, FPN and biases
//!   frozen; blur and rolling shutter are modelled ([`crate::microbolometer`], L rasters)
//!   after `warmup.motion_model` keyframes, before that one sharp raster at mid-readout.
//! - **Keyframes** (`TrgsSlam::keyframe_decision`): translation since the last keyframe above
//!   0.07 × median depth, or above 0.02 × median depth with an IoU of visible Gaussians below
//!   0.90.
//! - **Mapping** (`trgs/mapping.rs`) on each keyframe, after back-projecting new Gaussians where the
//!   map is open (over a range of depths around the median, `mapping.new_depth_spread`); refinement, view-diversity reset ([`view_diversity`]).
//! - **Two-stage IMU loss** ([`imu_terms`]) and the **analytic IMU initialisation**
//!   ([`imu_init`], applied by `trgs/imu_stage.rs`) at `imu.init_time_s`, updated every
//!   `imu.update_period_s`; the scale and gravity alignment are applied to map and trajectory.
//! - **Drift correction** ([`relocalisation`]).
//!
//! Deviations from the official code, each for the 2-core CPU budget, are listed in
//! [`config`].

pub mod config;
pub mod imu_init;
mod imu_stage;
pub mod imu_terms;
pub mod input;
pub mod map;
mod mapping;
pub mod motion_prior;
pub mod outputs;
pub mod prediction;
mod refine;
pub mod relocalisation;
pub mod tracking;
pub mod view_diversity;

pub use config::{Ablation, TrgsConfig, ABLATION_SWITCHES};
pub use imu_init::{
    initialise, linear_solution, ImuInitConditioning, ImuInitError, ImuInitOptions, ImuInitialisation, LinearSolution, WorldAlignment,
};
pub use outputs::{ImuEstimates, TrgsFrameLog, TrgsOutput, TrgsTiming};
pub use view_diversity::{ViewDiversity, ViewDiversityParams};

use crate::frontend::imgproc::Image;
use crate::frontend::undistort::Undistorter;
use crate::mapping::optim::ScalarAdam;
use crate::microbolometer::{
    raster_poses, render, FrameInput, MicrobolometerParams, OffsetParams, PixelWeights, SensorOffsets, UndistortionMap,
};
use crate::raster::camera::Intrinsics;
use crate::system::{Frame, FrameRender, SlamOutput, System};
use crate::trajectory::{ImuBiases, ImuExtrinsics, ImuNoise, ImuState, UniformPoseSpline};
use crate::{Result, SlamError};
use input::{CountScaling, WorkingCamera};
use isotherm_sequence::{Calibration, ImuSample, Sequence, StampedPose};
use map::{RefineReport, TrgsMap};
use outputs::median;
use std::time::Instant;
use tracking::{invalid, TrackingInput};

/// A keyframe: its observation and what the keyframe rule compares.
#[derive(Debug, Clone, PartialEq)]
pub struct Keyframe {
    /// Frame index.
    pub frame_index: usize,
    /// Mid-readout time, ns.
    pub timestamp_ns: i64,
    /// First pixel's readout, ns.
    pub first_row_ns: i64,
    /// Observed image (scaled counts, raw working grid).
    pub observed: Vec<f32>,
    /// Sorted ids of the Gaussians visible when it was selected.
    pub visible_ids: Vec<u64>,
}

/// What the sharp render at a frame tells the keyframe rule and the back-projection.
#[derive(Debug, Clone)]
struct KeyframeView {
    /// Sorted ids of the visible Gaussians.
    ids: Vec<u64>,
    /// Rendered opacity (raster grid).
    opacity: Vec<f32>,
    /// Median rendered depth where the opacity exceeds ½ (0: none).
    median_depth: f64,
}

/// TRGS-SLAM.
pub struct TrgsSlam {
    config: TrgsConfig,
    full_camera: isotherm_sequence::CameraCalibration,
    camera: WorkingCamera,
    intrinsics: Intrinsics,
    undistorter: Undistorter,
    sharp_weights: PixelWeights,
    motion_weights: Option<PixelWeights>,
    motion_active: bool,
    scaling: Option<CountScaling>,
    frame_period_ns: i64,
    spline: Option<UniformPoseSpline>,
    spline_adam: ScalarAdam,
    gauge_control_points: usize,
    map: TrgsMap,
    offsets: SensorOffsets<f32>,
    offsets_adam: ScalarAdam,
    keyframes: Vec<Keyframe>,
    imu: Vec<ImuSample>,
    noise: Option<ImuNoise>,
    extrinsics: ImuExtrinsics,
    imu_state: ImuState,
    biases: ImuBiases,
    bias_adam: ScalarAdam,
    imu_initialised: bool,
    last_imu_update_ns: i64,
    estimates: ImuEstimates,
    relocalising: bool,
    /// Median rendered depth of the last tracked frame that was not lost (0: none yet).
    median_depth: f64,
    /// The motion model's pose at the frame being tracked (None: no prediction, or after a
    /// lost frame).
    predicted_pose: Option<isotherm_sequence::Pose>,
    mapping_steps: usize,
    /// Mapping steps (or their trajectory part) skipped for a non-finite loss or gradient.
    nonfinite_mapping_steps: usize,
    refinements: Vec<RefineReport>,
    view_diversity: ViewDiversityParams,
    tracked: Vec<StampedPose>,
    frame_times: Vec<(usize, i64, i64)>,
    logs: Vec<TrgsFrameLog>,
    render_ms: Vec<f64>,
    refine_frames: Vec<Keyframe>,
    refining: bool,
    refine_steps: usize,
    gravity_adam: ScalarAdam,
    init_ms: f64,
    imu_init_ms: f64,
    started: Instant,
}

fn microbolometer_params(config: &TrgsConfig, camera: &WorkingCamera, tau_s: f64, num_rasters: usize) -> MicrobolometerParams {
    MicrobolometerParams {
        tau_s: config.renderer.tau_s.unwrap_or(tau_s),
        integration_window_s: config.renderer.integration_window_s,
        num_rasters,
        line_time_ns: camera.line_time_ns,
        pixel_time_ns: camera.pixel_time_ns,
    }
}

impl TrgsSlam {
    /// A system for a sequence's calibration.
    pub fn new(calibration: &Calibration, config: &TrgsConfig) -> Result<Self> {
        config.validate().map_err(SlamError::Invalid)?;
        config.backend.check()?;
        let camera = WorkingCamera::new(&calibration.cam0, config.input.downsample_factor)?;
        let intrinsics = crate::frontend::undistort::intrinsics(&camera.calibration);
        let undistortion = UndistortionMap::from_calibration(&camera.calibration);
        let tau_s = calibration.cam0.thermal.tau_s;
        let sharp = PixelWeights::new(&microbolometer_params(config, &camera, tau_s, 1), &undistortion).map_err(invalid)?;
        let motion = match config.ablation.motion_model && config.renderer.num_rasters > 1 {
            true => Some(
                PixelWeights::new(&microbolometer_params(config, &camera, tau_s, config.renderer.num_rasters), &undistortion)
                    .map_err(invalid)?,
            ),
            false => None,
        };
        let rate = calibration.cam0.thermal.frame_rate_hz;
        if !(rate > 0.0 && rate.is_finite()) {
            return Err(SlamError::Invalid(format!("calibration: frame_rate_hz must be > 0, found {rate}")));
        }
        let noise =
            calibration.imu0.as_ref().map(|imu| ImuNoise::from_calibration(imu, config.imu.noise_factor)).transpose().map_err(invalid)?;
        let [w, h] = camera.size();
        let offsets = SensorOffsets::new(&offset_params(config), w * h, 0).map_err(invalid)?;
        Ok(Self {
            config: config.clone(),
            full_camera: calibration.cam0.clone(),
            undistorter: Undistorter::new(&camera.calibration),
            camera,
            intrinsics,
            sharp_weights: sharp,
            motion_weights: motion,
            motion_active: false,
            scaling: None,
            frame_period_ns: (1e9 / rate).round() as i64,
            spline: None,
            spline_adam: ScalarAdam::default(),
            gauge_control_points: 0,
            map: TrgsMap::new(&config.mapping),
            offsets,
            offsets_adam: ScalarAdam::default(),
            keyframes: Vec::new(),
            imu: Vec::new(),
            noise,
            extrinsics: ImuExtrinsics::from_calibration(&calibration.cam0),
            imu_state: ImuState { scale: 1.0, gravity: crate::trajectory::GravityDirection::down() },
            biases: ImuBiases::default(),
            bias_adam: ScalarAdam::default(),
            imu_initialised: false,
            last_imu_update_ns: 0,
            estimates: ImuEstimates { total_scale: 1.0, ..Default::default() },
            relocalising: false,
            median_depth: 0.0,
            predicted_pose: None,
            mapping_steps: 0,
            nonfinite_mapping_steps: 0,
            refinements: Vec::new(),
            view_diversity: config.view_diversity,
            tracked: Vec::new(),
            frame_times: Vec::new(),
            logs: Vec::new(),
            render_ms: Vec::new(),
            refine_frames: Vec::new(),
            refining: false,
            refine_steps: 0,
            gravity_adam: ScalarAdam::default(),
            init_ms: 0.0,
            imu_init_ms: 0.0,
            started: Instant::now(),
        })
    }

    fn weights(&self) -> &PixelWeights {
        match (&self.motion_weights, self.motion_active) {
            (Some(w), true) => w,
            _ => &self.sharp_weights,
        }
    }

    fn knot_ns(&self) -> i64 {
        (self.frame_period_ns / 2).max(1)
    }

    /// Scaled observation of a frame's raw counts.
    fn observation(&mut self, frame: &Frame) -> Vec<f32> {
        let counts = input::downsample(&frame.raw, self.camera.factor);
        let i = &self.config.input;
        let scaling = *self.scaling.get_or_insert_with(|| match (i.threshold_min_counts, i.threshold_max_counts) {
            (Some(min_counts), Some(max_counts)) => CountScaling { min_counts, max_counts },
            _ => CountScaling::from_percentiles(&counts, i.low_percentile, i.high_percentile, i.range_margin),
        });
        scaling.apply(&counts)
    }

    /// The first frame: spline, map plane, its fit, keyframe 0.
    fn initialise(&mut self, frame: &Frame, observed: Vec<f32>) -> Result<()> {
        let start = Instant::now();
        let knot = self.knot_ns();
        let first_row = frame.record.first_row_ns;
        let spline_start = first_row - 3 * knot;
        let end = first_row + isotherm_sequence::seconds_to_ns(self.sharp_weights.schedule.readout_duration_s) + knot;
        let spline = UniformPoseSpline::constant(spline_start, knot, end, &isotherm_sequence::Pose::identity()).map_err(invalid)?;
        self.gauge_control_points = spline.control_points().len();
        self.spline = Some(spline);
        self.offsets = SensorOffsets::new(&offset_params(&self.config), observed.len(), spline_start).map_err(invalid)?;
        let undistorted = self.undistorted(&observed);
        self.map.initialise(self.config.mapping.init_gaussians, &self.intrinsics, &undistorted, self.config.seed);
        self.keyframes.push(Keyframe {
            frame_index: frame.record.index,
            timestamp_ns: frame.record.timestamp_ns,
            first_row_ns: first_row,
            observed,
            visible_ids: Vec::new(),
        });
        let (spline_keep, offsets_keep) = (self.spline.clone(), self.offsets.clone());
        self.map_targets(&[mapping::Target { keyframe: 0, weight: 1.0, in_window: true }], self.config.mapping.init_iterations)?;
        // Trajectory and FPN are frozen during the map initialisation.
        self.spline = spline_keep;
        self.offsets = offsets_keep;
        self.spline_adam = ScalarAdam::default();
        self.offsets_adam = ScalarAdam::default();
        let visible = self.sharp_render(frame.record.first_row_ns)?.ids;
        self.keyframes[0].visible_ids = visible;
        self.last_imu_update_ns = frame.record.timestamp_ns;
        self.init_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    fn undistorted(&self, observed: &[f32]) -> Vec<f32> {
        let [w, h] = self.camera.size();
        self.undistorter.bilinear(&Image { width: w, height: h, data: observed.to_vec() }).data
    }

    /// Sorted visible ids, opacity and median depth of the sharp raster at mid-readout.
    fn sharp_render(&self, first_row_ns: i64) -> Result<KeyframeView> {
        let spline = self.spline.as_ref().ok_or_else(|| SlamError::Invalid("no trajectory yet".into()))?;
        let poses = raster_poses(spline, &self.sharp_weights.schedule, first_row_ns).map_err(invalid)?;
        let frame =
            FrameInput::<f32> { intrinsics: self.intrinsics, poses: &poses.camera_from_world, timestamp_ns: first_row_ns, offsets: None };
        let out = render(&self.config.backend, &self.map.map, &self.sharp_weights, &frame).map_err(invalid)?;
        let r = &out.rasters[0];
        let mut depths: Vec<f64> = r.depth.iter().zip(&r.opacity).filter(|(_, &a)| a > 0.5).map(|(&d, &a)| (d / a) as f64).collect();
        depths.sort_unstable_by(f64::total_cmp);
        let median_depth = depths.get(depths.len() / 2).copied().unwrap_or(0.0);
        Ok(KeyframeView { ids: self.map.ids_of(&r.state.visible), opacity: r.opacity.clone(), median_depth })
    }

    fn track_frame(&mut self, frame: &Frame, observed: &[f32]) -> Result<TrgsFrameLog> {
        let start = Instant::now();
        let record = frame.record;
        self.extend(record.first_row_ns, record.timestamp_ns)?;
        let spline = self.spline.as_ref().ok_or_else(|| SlamError::Invalid("no trajectory yet".into()))?;
        let mut first_free = spline.evaluate_with_jacobians(record.timestamp_ns, 0.0).map_err(invalid)?.jacobians.first_control_point;
        let from = self.tracked.last().map_or(record.timestamp_ns, |p| p.timestamp_ns);
        if self.config.tracking.previous_pose_leak < 1.0 && !self.tracked.is_empty() {
            let previous = spline.evaluate_with_jacobians(from, 0.0).map_err(invalid)?.jacobians;
            let w = previous.position_weights;
            let leak = |m: usize| (0..w.len()).filter(|&i| previous.first_control_point + i >= m).map(|i| w[i]).sum::<f64>();
            while first_free + 1 < spline.control_points().len() && leak(first_free) > self.config.tracking.previous_pose_leak {
                first_free += 1;
            }
        }
        let imu = self.imu_context(
            from,
            record.first_row_ns + isotherm_sequence::seconds_to_ns(self.weights().schedule.readout_duration_s),
            self.config.tracking.gyro_weight,
            self.config.mapping.accel_weight,
        );
        let input = TrackingInput {
            backend: self.config.backend,
            map: &self.map.map,
            weights: self.weights(),
            intrinsics: self.intrinsics,
            offsets: Some(&self.offsets),
            observed,
            first_row_ns: record.first_row_ns,
            imu,
            prior: self.motion_prior(record.timestamp_ns),
        };
        let predicted = spline.clone();
        let mut spline = spline.clone();
        let report = tracking::track(&mut spline, first_free, &input, &self.config.tracking)?;
        self.render_ms.push(report.first_render_ms);
        let jumped = self.implausible_jump(&spline, record.timestamp_ns);
        let lost = !(report.mean_abs_residual <= self.config.tracking.lost_residual) || !spline_is_finite(&spline) || jumped;
        // A lost frame keeps the prediction (gyro- or IMU-integrated): its tracked correction
        // is not trusted, and it makes no keyframe (which would write the wrong pose into the map).
        self.spline = Some(if lost { predicted } else { spline });
        let pose = self.spline.as_ref().map(|s| s.pose(record.timestamp_ns)).transpose().map_err(invalid)?.unwrap_or_default();
        self.tracked.push(StampedPose { timestamp_ns: record.timestamp_ns, pose });
        Ok(TrgsFrameLog {
            frame: record.index,
            timestamp_ns: record.timestamp_ns,
            iterations: report.iterations,
            converged: report.converged,
            residual: report.mean_abs_residual,
            covered: report.covered_fraction,
            lost,
            motion_model: self.motion_active,
            imu_initialised: self.imu_initialised,
            tracking_ms: start.elapsed().as_secs_f64() * 1e3,
            ..Default::default()
        })
    }

    /// The keyframe rule; returns the visible ids, opacity and median depth when it fires.
    fn keyframe_decision(&mut self, first_row_ns: i64, timestamp_ns: i64) -> Result<Option<KeyframeView>> {
        let view = self.sharp_render(first_row_ns)?;
        let median_depth = view.median_depth;
        if median_depth > 0.0 {
            self.median_depth = median_depth;
        }
        let (Some(spline), Some(last)) = (&self.spline, self.keyframes.last()) else { return Ok(None) };
        if !(median_depth > 0.0) {
            return Ok(None);
        }
        let here = spline.pose(timestamp_ns).map_err(invalid)?.translation.vector;
        let there = spline.pose(last.timestamp_ns).map_err(invalid)?.translation.vector;
        let ratio = (here - there).norm() / median_depth;
        let k = &self.config.keyframes;
        let fire = ratio > k.translation_max || (ratio >= k.translation_min && map::iou(&view.ids, &last.visible_ids) < k.iou_threshold);
        Ok(fire.then_some(view))
    }

    fn insert_keyframe(&mut self, frame: &Frame, observed: Vec<f32>, view: KeyframeView, log: &mut TrgsFrameLog) -> Result<()> {
        let start = Instant::now();
        let KeyframeView { ids, opacity, median_depth } = view;
        let record = frame.record;
        let reloc_on = self.config.ablation.drift_correction && self.keyframes.len() >= self.config.warmup.relocalisation;
        let snapshot = reloc_on.then(|| self.snapshot());
        let pose = self.spline.as_ref().map(|s| s.pose(record.timestamp_ns)).transpose().map_err(invalid)?.unwrap_or_default();
        let undistorted = self.undistorted(&observed);
        let count = self.keyframes.len() as u64;
        self.map.back_project(&opacity, &undistorted, median_depth, &self.intrinsics, &pose, &self.config.mapping, self.config.seed, count);
        self.keyframes.push(Keyframe {
            frame_index: record.index,
            timestamp_ns: record.timestamp_ns,
            first_row_ns: record.first_row_ns,
            observed,
            visible_ids: ids,
        });
        if self.config.ablation.motion_model && self.keyframes.len() >= self.config.warmup.motion_model && self.motion_weights.is_some() {
            self.motion_active = true;
        }
        let targets = self.targets();
        self.map_targets(&targets, self.config.mapping.iterations_per_keyframe)?;
        log.keyframe = true;
        if let Some(snapshot) = snapshot {
            let score = self.keyframe_ssim(self.keyframes.len() - 1)?;
            if score < self.config.mapping.relocalisation_ssim {
                // The keyframe stays (as in the official code): the next keyframes are
                // judged against it and their windows map it, so the map can grow into the
                // view that failed. Dropping it made every following frame a keyframe whose
                // mapping was undone, and on the 30 s medium walk the map never took the new
                // view while the IMU prediction ran away (6.5 m/s, 245 frames lost); kept, the
                // same walk lost 128 frames and its SE(3) 10–20 s fell 86.6 → 44.8 cm
                // (BENCHMARKS.md, TRGS-SLAM, "relocalisation as the official code").
                self.restore(snapshot);
                self.relocalising = true;
                log.relocalised = true;
            } else {
                self.relocalising = false;
            }
        }
        log.mapping_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(())
    }

    fn snapshot(&self) -> relocalisation::MappingSnapshot {
        relocalisation::MappingSnapshot {
            map: self.map.clone(),
            spline: self
                .spline
                .clone()
                .unwrap_or_else(|| UniformPoseSpline::constant(0, 1, 1, &isotherm_sequence::Pose::identity()).expect("a constant spline")),
            spline_adam: self.spline_adam.clone(),
            offsets: self.offsets.clone(),
            offsets_adam: self.offsets_adam.clone(),
            biases: self.biases,
            bias_adam: self.bias_adam.clone(),
            mapping_steps: self.mapping_steps,
        }
    }

    fn restore(&mut self, s: relocalisation::MappingSnapshot) {
        self.map = s.map;
        self.spline = Some(s.spline);
        self.spline_adam = s.spline_adam;
        self.offsets = s.offsets;
        self.offsets_adam = s.offsets_adam;
        self.biases = s.biases;
        self.bias_adam = s.bias_adam;
        self.mapping_steps = s.mapping_steps;
    }

    /// SSIM of a keyframe's FPN-free observation against the clean render.
    fn keyframe_ssim(&self, k: usize) -> Result<f64> {
        let kf = &self.keyframes[k];
        let spline = self.spline.as_ref().ok_or_else(|| SlamError::Invalid("no trajectory yet".into()))?;
        let poses = raster_poses(spline, &self.weights().schedule, kf.first_row_ns).map_err(invalid)?;
        let frame = FrameInput {
            intrinsics: self.intrinsics,
            poses: &poses.camera_from_world,
            timestamp_ns: kf.first_row_ns,
            offsets: Some(&self.offsets),
        };
        let out = render(&self.config.backend, &self.map.map, self.weights(), &frame).map_err(invalid)?;
        let offsets: Vec<f32> = out.image.iter().zip(&out.clean).map(|(i, c)| i - c).collect();
        let fpn_free: Vec<f32> = kf.observed.iter().zip(&offsets).map(|(y, o)| y - o).collect();
        Ok(relocalisation::ssim(&fpn_free, &out.clean, self.camera.size()[0]))
    }

    /// A snapshot of the mapping state, for the drift-correction test.
    pub fn mapping_snapshot(&self) -> relocalisation::MappingSnapshot {
        self.snapshot()
    }

    /// Restores a snapshot (what drift correction does).
    pub fn restore_snapshot(&mut self, snapshot: relocalisation::MappingSnapshot) {
        self.restore(snapshot)
    }

    /// Maps the newest keyframe again for `iterations` (for tests of drift correction).
    pub fn map_newest(&mut self, iterations: usize) -> Result<f64> {
        let targets = self.targets();
        self.map_targets(&targets, iterations)
    }
}

/// A finite pose (the outputs leave out the others).
fn pose_is_finite(p: &StampedPose) -> bool {
    p.pose.translation.vector.iter().chain(p.pose.rotation.coords.iter()).all(|v| v.is_finite())
}

/// Every control point finite.
fn spline_is_finite(spline: &UniformPoseSpline) -> bool {
    spline.control_points().iter().all(|c| c.position_m.iter().all(|v| v.is_finite()) && c.rotation.matrix().iter().all(|v| v.is_finite()))
}

fn offset_params(config: &TrgsConfig) -> OffsetParams {
    OffsetParams {
        pixelwise_knot_interval_s: config.renderer.fpn_knot_s,
        scalar_knot_interval_s: config.renderer.intensity_knot_s,
        ..Default::default()
    }
}

impl System for TrgsSlam {
    type Output = TrgsOutput;

    fn needs_depth(&self) -> bool {
        false
    }

    fn observe(&mut self, frame: Frame<'_>) -> Result<()> {
        self.imu.extend_from_slice(frame.imu);
        let observed = self.observation(&frame);
        let record = frame.record;
        if self.config.refine.enabled {
            let full = input::downsample(&frame.raw, 1);
            let observed = self.scaling.map_or_else(Vec::new, |s| s.apply(&full));
            self.refine_frames.push(Keyframe {
                frame_index: record.index,
                timestamp_ns: record.timestamp_ns,
                first_row_ns: record.first_row_ns,
                observed,
                visible_ids: Vec::new(),
            });
        }
        self.frame_times.push((record.index, record.timestamp_ns, record.first_row_ns));
        if let Some(s) = self.spline.as_mut() {
            s.extend_to(record.first_row_ns).map_err(invalid)?;
        }
        self.offsets.extend_to(record.first_row_ns + self.frame_period_ns);
        if self.spline.is_none() {
            self.initialise(&frame, observed)?;
            self.tracked.push(StampedPose { timestamp_ns: record.timestamp_ns, pose: isotherm_sequence::Pose::identity() });
            self.logs.push(TrgsFrameLog {
                frame: record.index,
                timestamp_ns: record.timestamp_ns,
                keyframe: true,
                gaussians: self.map.len(),
                ..Default::default()
            });
            return Ok(());
        }
        let mut log = self.track_frame(&frame, &observed)?;
        let decision = if log.lost { None } else { self.keyframe_decision(record.first_row_ns, record.timestamp_ns)? };
        if !log.lost {
            log.median_depth = self.median_depth;
        }
        if let Some(decision) = decision {
            self.insert_keyframe(&frame, observed, decision, &mut log)?;
        }
        self.imu_step(record.timestamp_ns)?;
        log.imu_initialised = self.imu_initialised;
        log.gaussians = self.map.len();
        self.logs.push(log);
        Ok(())
    }

    fn finish(self) -> Result<TrgsOutput> {
        self.outputs()
    }
}

impl TrgsSlam {
    /// Restored images at every `output.render_every`-th frame: the final map rendered sharp
    /// (one raster at mid-readout), without FPN, in the raw grid at the sensor's full
    /// resolution (the scorer compares them with the exact sharp radiance there).
    fn restored_images(&self, spline: &UniformPoseSpline) -> Result<Vec<FrameRender>> {
        let every = self.config.output.render_every;
        if every == 0 {
            return Ok(Vec::new());
        }
        let full = WorkingCamera::new(&self.full_camera, 1)?;
        let tau_s = self.full_camera.thermal.tau_s;
        let weights =
            PixelWeights::new(&microbolometer_params(&self.config, &full, tau_s, 1), &UndistortionMap::from_calibration(&full.calibration))
                .map_err(invalid)?;
        let intrinsics = crate::frontend::undistort::intrinsics(&full.calibration);
        let [w, h] = full.size();
        let mut renders = Vec::new();
        for &(index, _, first_row) in self.frame_times.iter().filter(|(i, _, _)| i % every == 0) {
            let Ok(poses) = raster_poses(spline, &weights.schedule, first_row) else { continue };
            let frame = FrameInput::<f32> { intrinsics, poses: &poses.camera_from_world, timestamp_ns: first_row, offsets: None };
            let out = render(&self.config.backend, &self.map.map, &weights, &frame).map_err(invalid)?;
            renders.push(FrameRender { frame_index: index, image: Image { width: w, height: h, data: out.clean } });
        }
        Ok(renders)
    }

    fn outputs(mut self) -> Result<TrgsOutput> {
        let (renders_online, trajectory_online, refinement) = match self.config.refine.enabled {
            true => {
                let spline = self.spline.clone().ok_or_else(|| SlamError::Invalid("no frame was observed".into()))?;
                let online = self.restored_images(&spline)?;
                let trajectory = self
                    .frame_times
                    .iter()
                    .filter_map(|&(_, t, _)| spline.pose(t).ok().map(|pose| StampedPose { timestamp_ns: t, pose }))
                    .collect();
                (online, trajectory, Some(self.refine()?))
            }
            false => (Vec::new(), Vec::new(), None),
        };
        let spline = self.spline.as_ref().ok_or_else(|| SlamError::Invalid("no frame was observed".into()))?;
        let trajectory: Vec<StampedPose> = self
            .frame_times
            .iter()
            .filter_map(|&(_, t, _)| spline.pose(t).ok().map(|pose| StampedPose { timestamp_ns: t, pose }))
            .filter(pose_is_finite)
            .collect();
        let keyframes = self
            .keyframes
            .iter()
            .filter_map(|k| spline.pose(k.timestamp_ns).ok().map(|pose| StampedPose { timestamp_ns: k.timestamp_ns, pose }))
            .collect();
        let renders = self.restored_images(spline)?;
        let last = self.frame_times.last().map_or(0, |f| f.2);
        let fpn_values = self.offsets.fpn.eval(last.clamp(self.offsets.fpn.start_ns, self.offsets.fpn.end_ns())).map_err(invalid)?;
        let [w, h] = self.camera.size();
        let tracking: Vec<f64> = self.logs.iter().skip(1).map(|l| l.tracking_ms).collect();
        let mapping: Vec<f64> = self.logs.iter().filter(|l| l.keyframe && l.mapping_ms > 0.0).map(|l| l.mapping_ms).collect();
        let total_s = self.started.elapsed().as_secs_f64();
        let timing = TrgsTiming {
            frames: self.logs.len(),
            keyframes: self.keyframes.len(),
            init_ms: self.init_ms,
            tracking_ms: median(&tracking),
            tracking_iterations: self.logs.iter().skip(1).map(|l| l.iterations as f64).sum::<f64>() / tracking.len().max(1) as f64,
            render_ms: median(&self.render_ms),
            mapping_ms_per_keyframe: median(&mapping),
            imu_init_ms: self.imu_init_ms,
            total_s,
            fps: self.logs.len() as f64 / total_s.max(1e-9),
            peak_memory_mib: crate::system::peak_memory_mib(),
            nonfinite_mapping_steps: self.nonfinite_mapping_steps,
        };
        let tracked = self.tracked.iter().copied().filter(pose_is_finite).collect();
        let mut imu = self.estimates.clone();
        imu.gyro_bias_rad_s = self.biases.gyro_rad_s.into();
        imu.accel_bias_m_s2 = self.biases.accel_m_s2.into();
        Ok(TrgsOutput {
            common: SlamOutput { trajectory, keyframes, map: self.map.map.clone(), renders },
            frames: self.logs,
            tracked,
            timing,
            imu,
            fpn: Image { width: w, height: h, data: fpn_values },
            renders_online,
            trajectory_online,
            refinement,
        })
    }
}

/// Runs TRGS-SLAM over a sequence.
pub fn run(sequence: &Sequence, config: &TrgsConfig, progress: impl FnMut(usize, usize)) -> Result<TrgsOutput> {
    let system = TrgsSlam::new(&sequence.calibration, config)?;
    crate::system::run(sequence, system, config.max_frames, progress)
}

#[cfg(test)]
mod tests {
    use super::*;
    use isotherm_sequence::{FrameRecord, GrayImageU16};

    fn calibration() -> Calibration {
        let cam0 = crate::trajectory::test_support::calibration_with_intrinsics([60.0, 60.0, 31.5, 23.5], [64, 48]);
        Calibration { cam0, imu0: None, depth0: None }
    }

    fn frame(index: usize, raw: &GrayImageU16) -> (FrameRecord, GrayImageU16) {
        let t = index as i64 * 33_333_333 + 1_000_000;
        (
            FrameRecord { index, timestamp_ns: t + 700_000, first_row_ns: t, line_time_ns: 27_800, nuc: false, filename: String::new() },
            raw.clone(),
        )
    }

    #[test]
    fn drift_correction_restores_the_pre_mapping_state_bit_for_bit() {
        let config = TrgsConfig {
            input: config::InputParams { downsample_factor: 1, ..Default::default() },
            mapping: config::MappingParams { init_gaussians: 300, init_iterations: 20, ..Default::default() },
            ..Default::default()
        };
        let mut slam = TrgsSlam::new(&calibration(), &config).unwrap();
        let raw = GrayImageU16 { width: 64, height: 48, data: (0..64 * 48).map(|i| 8000 + ((i * 37) % 400) as u16).collect() };
        let (record, image) = frame(0, &raw);
        slam.observe(Frame { record: &record, raw: image, depth_m: None, imu: &[], read_ms: 0.0 }).unwrap();
        let before = slam.mapping_snapshot();
        slam.map_newest(15).unwrap();
        let after = slam.mapping_snapshot();
        assert_ne!(before.map, after.map, "mapping must change the map for the test to mean anything");
        assert_ne!(before.offsets_adam, after.offsets_adam);
        slam.restore_snapshot(before.clone());
        assert_eq!(slam.mapping_snapshot(), before);
        // And the restored system continues exactly as the original would have.
        slam.map_newest(15).unwrap();
        assert_eq!(slam.mapping_snapshot(), after);
    }
}
