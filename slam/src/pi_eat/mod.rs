//! # PI-EAT-SLAM
//!
//! The thermal-depth system of `../shared/papers/PI-EAT-SLAM.txt`, as a [`System`]:
//! for every frame, [`PiEatSlam::observe`] preprocesses it (§IV.A: undistortion,
//! Stefan–Boltzmann rescaling, CLAHE, bilateral), tracks it against the map (§IV.B: GE-KLT
//! edges + depth, or the photometric ablation; re-localisation (`relocalisation.rs`) when a solve diverges),
//! decides whether it is a keyframe (§IV.C, [`keyframes`]) and, if so, densifies the map and
//! starts mapping it (§IV.E) on the mapper thread.
//!
//! Concurrency without losing determinism: the mapper runs on its own thread from one
//! keyframe to the next while tracking goes on with the map as it was when that keyframe was
//! inserted (its snapshot); at the next keyframe the tracker waits for the mapper (joins
//! it) and adopts its map. Which map each frame is tracked against therefore depends only on
//! the sequence, never on thread timing, and the output is byte-identical whatever the
//! thread count.

pub mod config;
pub mod evidence;
pub mod gaps;
pub mod keyframes;
mod mapper;
pub mod observability;
pub mod outputs;
pub mod photometric;
mod relocalisation;
pub mod tracking;

pub use config::{Ablation, AblationSwitch, OutputParams, PiEatConfig, ABLATION_SWITCHES};
pub use outputs::{FrameLog, PiEatOutput, Timing};

use crate::frontend::defective_pixels::{DefectParams, PersistentDefects};
use crate::frontend::imgproc::Image;
use crate::frontend::preprocess::{preprocess, sensor_to_pinhole, Counts};
use crate::frontend::undistort::{intrinsics, Undistorter};
use crate::mapping::map_state::{ids_of, median_depth_m, Keyframe, MapState};
use crate::mapping::rendering_modules::MapRenderer;
use crate::raster::camera::View;
use crate::raster::Rasterizer;
use crate::system::{self, Frame, FrameRender, SlamOutput, System};
use crate::{GaussianMap, Result, SlamError};
use isotherm_sequence::{Calibration, Pose, Radiometry, Sequence, StampedPose};
use keyframes::{should_insert, unmapped_fraction, update_window, Candidate, LastKeyframe};
use mapper::Mapper;
use observability::EdgeCloud;
use relocalisation::{track_frame, Starts, Tracked};
use std::sync::Arc;
use std::time::Instant;
use tracking::{MotionModel, TrackTiming, TrackingFrame};

/// A preprocessed frame: the mapping target and what tracking needs.
pub(crate) struct Observation {
    /// Preprocessed intensities in [0, 1] (mapping's target).
    pub target: Vec<f32>,
    /// Edges, pyramids and depth for tracking.
    pub tracking: TrackingFrame,
}

/// The map tracking runs against: the mapper's map as it was at the last keyframe.
pub(crate) struct Snapshot {
    /// The Gaussians.
    pub map: Arc<GaussianMap<f32>>,
    /// Their stable ids.
    pub ids: Arc<Vec<u64>>,
    /// How they are rendered (backend, rendering modules and their learned values).
    pub renderer: MapRenderer,
}

impl Snapshot {
    fn of(state: &MapState, config: &PiEatConfig) -> Self {
        Self { map: Arc::new(state.map.clone()), ids: Arc::new(state.ids.clone()), renderer: state.renderer(&config.mapping.rendering) }
    }
}

/// A frame whose render of the final map is written out.
struct RenderRequest {
    frame_index: usize,
    camera_from_world: Pose,
}

/// PI-EAT-SLAM on one sequence.
pub struct PiEatSlam {
    config: PiEatConfig,
    view: View,
    undistorter: Undistorter,
    radiometry: Radiometry,
    start: Instant,
    timing: Timing,
    stages: TrackTiming,
    mapper: Mapper,
    snapshot: Snapshot,
    keyframes: Vec<Arc<Keyframe>>,
    window: Vec<Arc<Keyframe>>,
    /// camera_from_world of the tracked frames.
    poses: Vec<Pose>,
    frames: Vec<FrameLog>,
    render_requests: Vec<RenderRequest>,
    output: SlamOutput,
    /// 1 / the calibration's frame rate, s (the gap measure before the median interval is known).
    nominal_period_s: f64,
    /// The last frame's edges with depth and its camera_from_world (for `observability`).
    previous_edges: Option<(EdgeCloud, Pose)>,
    /// The sensor's static defects (for `evidence`; counted only while the check is on).
    defects: PersistentDefects,
    /// The last checked frame was lost by the evidence check (its hysteresis state).
    unobservable: bool,
}

impl PiEatSlam {
    /// A system for a camera with this calibration (`config` before its ablation switches).
    pub fn new(calibration: &Calibration, config: &PiEatConfig) -> Result<Self> {
        let config = config.effective();
        config.backend.check()?;
        let cam = &calibration.cam0;
        let mapper = Mapper::new(config.backend)?;
        let snapshot = Snapshot::of(&mapper.state, &config);
        Ok(Self {
            view: View { intrinsics: intrinsics(cam), camera_from_world: Pose::identity() },
            undistorter: Undistorter::new(cam),
            radiometry: cam.thermal.radiometry,
            start: Instant::now(),
            timing: Timing::default(),
            stages: TrackTiming::default(),
            mapper,
            snapshot,
            keyframes: Vec::new(),
            window: Vec::new(),
            poses: Vec::new(),
            frames: Vec::new(),
            render_requests: Vec::new(),
            output: SlamOutput::default(),
            nominal_period_s: 1.0 / cam.thermal.frame_rate_hz.max(1e-9),
            previous_edges: None,
            defects: PersistentDefects::default(),
            unobservable: false,
            config,
        })
    }

    /// §IV.A: stripe FPN suppression, undistortion and preprocessing.
    fn observation(&mut self, frame: &mut Frame) -> Result<Observation> {
        let start = Instant::now();
        let (w, h) = (self.view.intrinsics.width, self.view.intrinsics.height);
        let raw = &frame.raw;
        if (raw.width, raw.height) != (w, h) {
            return Err(SlamError::Invalid(format!(
                "frame {}: {}×{} image, calibration says {w}×{h}",
                frame.record.index, raw.width, raw.height
            )));
        }
        let raw = Counts { width: raw.width, height: raw.height, data: raw.data.iter().map(|&v| f32::from(v)).collect() };
        if self.evidence_check() {
            self.defects.observe(&raw, &DefectParams::default());
        }
        let counts = sensor_to_pinhole(&raw, &self.undistorter, &self.config.preprocess);
        let depth_m = match frame.depth_m.take() {
            Some(d) => self.undistorter.nearest(&Image { width: d.width, height: d.height, data: d.data }).data,
            None => vec![f32::NAN; w * h],
        };
        let undistorted = Instant::now();
        let image = preprocess(&counts, &self.radiometry, &self.config.preprocess);
        let observation = Observation {
            target: image.data.iter().map(|&v| f32::from(v) / 255.0).collect(),
            tracking: TrackingFrame::new(image, depth_m, &self.view.intrinsics, self.config.tracking.depth_stride, &self.config.ge_klt),
        };
        self.timing.load_ms += frame.read_ms + (undistorted - start).as_secs_f64() * 1e3;
        self.timing.preprocessing_ms += undistorted.elapsed().as_secs_f64() * 1e3;
        Ok(observation)
    }

    /// §IV.B: the pose of a frame (identity for the first).
    fn track(&mut self, obs: &Observation, timestamp_ns: i64, log: &mut FrameLog) -> Result<Tracked> {
        let edges = &obs.tracking.edges;
        (log.edges, log.median_gradient, log.canny_high) = (edges.edges.len(), edges.median_gradient, edges.canny.high);
        let Some(&last) = self.poses.last() else {
            return Ok(Tracked { camera_from_world: Pose::identity(), evidence: Default::default() });
        };
        let start = Instant::now();
        let mut moving = self.config.tracking.motion_model == MotionModel::ConstantVelocity
            && self.poses.len() >= 2
            && !self.frames.last().is_some_and(|f| f.lost);
        let mut prediction = if moving { last * self.poses[self.poses.len() - 2].inverse() * last } else { last };
        let (mut jump_scale, mut search) = (1.0, None);
        let history = self.history();
        if let Some(gap) = gaps::Gap::before(&history, timestamp_ns, self.nominal_period_s).filter(|g| g.is_gap()) {
            if let Some(across) = gaps::predict_across(&history, timestamp_ns) {
                let t = &self.config.tracking;
                let jump = across * last.inverse();
                let radius_m = (gaps::SEARCH_FRACTION * jump.translation.vector.norm()).max(t.max_jump_m);
                let radius_deg = (gaps::SEARCH_FRACTION * jump.rotation.angle().to_degrees()).max(t.max_jump_deg);
                (prediction, moving, search) = (across, true, Some([radius_m, radius_deg]));
            }
            jump_scale = gap.ratio.min(gaps::MAX_JUMP_SCALE);
            log.gap_frames = gap.ratio;
        }
        let starts = Starts { prediction: &prediction, previous: &last, moving, jump_scale, search, window: &self.window };
        let pose = track_frame(&self.snapshot, &self.view, obs, &starts, &self.config, log)?;
        self.timing.tracking_ms += start.elapsed().as_secs_f64() * 1e3;
        self.stages += log.track_timing;
        Ok(pose)
    }

    /// Whether the evidence check runs: it is on and the edges it weighs exist (GE-KLT
    /// tracking; the photometric ablation has none).
    fn evidence_check(&self) -> bool {
        self.config.evidence.max_sigma_px > 0.0 && self.config.ablation.ge_klt
    }

    /// The frame's depth conditioning and edge repeatability ([`observability`]), logged, and
    /// the evidence check ([`evidence`]), which may mark a tracked frame lost.
    fn check_observability(&mut self, obs: &Observation, tracked: &Tracked, log: &mut FrameLog) {
        let (k, t) = (&self.view.intrinsics, &obs.tracking);
        let camera_from_world = &tracked.camera_from_world;
        log.depth_conditioning = observability::depth_conditioning(k, &t.depth_m);
        if let Some((cloud, previous)) = &self.previous_edges {
            let current_from_previous = camera_from_world * previous.inverse();
            let params = self.config.evidence;
            let tolerance = params.repeat_tolerance_px;
            let repeats = observability::repeats(k, cloud, &current_from_previous, &t.edges.edges, &t.nearest, tolerance);
            log.edge_repeatability = repeats.share().unwrap_or(f64::NAN);
            if self.evidence_check() && !log.lost && !self.poses.is_empty() {
                let cam = &self.undistorter;
                let near_defect = evidence::defect_mask(&self.defects, k.width, k.height, cam.source(), params.defect_radius_px);
                let frame = evidence::FrameEvidence {
                    track: &tracked.evidence,
                    depth_info: observability::depth_information(
                        k,
                        &t.depth_m,
                        self.config.tracking.depth_stride,
                        params.depth_min_fraction,
                    ),
                    edges: &t.edges.edges,
                    nearest: &t.nearest,
                    repeated: &repeats.flags,
                    near_defect: &near_defect,
                    median_depth_m: median_depth_m(&t.depth_m),
                };
                let found = evidence::evidence_sigma(k, &frame);
                (log.evidence_sigma_px, log.evidence_edges) = (found.sigma_px, found.edges);
                let limit = if self.unobservable { params.resume_sigma_px } else { params.max_sigma_px };
                self.unobservable = !(found.sigma_px <= limit);
                if self.unobservable {
                    (log.lost, log.unobservable) = (true, true);
                }
            }
        }
        self.previous_edges = Some((EdgeCloud::new(k, &t.edges.edges, &t.depth_m), *camera_from_world));
    }

    /// The newest tracked frames (times, world_from_camera, lost), for the gap prediction.
    fn history(&self) -> Vec<gaps::TrackedFrame> {
        let n = self.frames.len().min(gaps::HISTORY);
        let (frames, poses) = (&self.frames[self.frames.len() - n..], &self.output.trajectory[self.output.trajectory.len() - n..]);
        frames.iter().zip(poses).map(|(f, p)| gaps::TrackedFrame { pose: *p, lost: f.lost }).collect()
    }

    /// §IV.C: whether a tracked frame becomes a keyframe.
    fn wants_keyframe(&self, frame_index: usize, obs: &Observation, camera_from_world: &Pose, lost: bool) -> Result<bool> {
        let Some(last) = self.keyframes.last() else { return Ok(true) };
        if lost {
            return Ok(false);
        }
        let render =
            self.snapshot.renderer.backend.render(&self.snapshot.map, &View { camera_from_world: *camera_from_world, ..self.view })?;
        let visible = ids_of(&self.snapshot.ids, &render);
        let last = LastKeyframe {
            frame_index: last.frame_index,
            camera_from_world: &last.camera_from_world,
            visible: &last.visible,
            median_depth_m: last.median_depth_m,
        };
        let unmapped = unmapped_fraction(&obs.tracking.depth_m, &render.opacity, self.config.mapping.new_opacity_threshold);
        let candidate = Candidate { frame_index, camera_from_world, visible: &visible, window_len: self.window.len() };
        Ok(should_insert(&self.config.keyframes, &candidate, &last, unmapped))
    }

    /// §IV.E: densifies the map from a new keyframe, updates the window, prunes, and starts
    /// mapping it (waiting for the first keyframe's map: as MonoGS, tracking starts once it is
    /// optimised).
    fn insert_keyframe(&mut self, frame: &Frame, obs: &Observation, camera_from_world: &Pose) -> Result<()> {
        self.timing.mapping_wait_ms += self.mapper.join()?;
        let backend = self.config.backend;
        let kf_view = View { camera_from_world: *camera_from_world, ..self.view };
        let mut kf = Keyframe {
            id: self.keyframes.len(),
            frame_index: frame.record.index,
            timestamp_ns: frame.record.timestamp_ns,
            camera_from_world: *camera_from_world,
            median_depth_m: median_depth_m(&obs.tracking.depth_m),
            depth_m: obs.tracking.depth_m.clone(),
            target: obs.target.clone(),
            visible: Vec::new(),
        };
        let state = &mut self.mapper.state;
        let opacity = if state.map.is_empty() { None } else { Some(backend.render(&state.map, &kf_view)?.opacity) };
        state.densify(&kf, &self.view.intrinsics, opacity.as_deref(), &self.config.mapping, self.keyframes.len());
        let render = backend.render(&state.map, &kf_view)?;
        kf.visible = state.visible_ids(&render);
        state.mark_seen(&kf.visible);
        let kf = Arc::new(kf);
        let lists: Vec<&[u64]> = self.window.iter().map(|k| k.visible.as_slice()).collect();
        let keep = update_window(&self.config.keyframes, &kf.visible, &lists);
        self.window = keep.iter().map(|&i| self.window[i].clone()).chain(std::iter::once(kf.clone())).collect();
        self.keyframes.push(kf);
        state.prune(&self.config.mapping, self.keyframes.len());
        self.snapshot = Snapshot::of(state, &self.config);
        let first = self.keyframes.len() == 1;
        let iterations = if first { self.config.mapping.first_iterations } else { self.config.mapping.iterations };
        self.mapper.spawn(self.window.clone(), self.keyframes.clone(), self.view, iterations, self.config.mapping, self.config.seed);
        if first {
            self.timing.mapping_wait_ms += self.mapper.join()?;
            self.snapshot = Snapshot::of(&self.mapper.state, &self.config);
        }
        self.output.keyframes.push(StampedPose { timestamp_ns: frame.record.timestamp_ns, pose: camera_from_world.inverse() });
        Ok(())
    }

    /// Averages the component times over the tracked frames.
    fn finish_timing(&mut self) {
        let frames = self.output.trajectory.len().max(1) as f64;
        let t = &mut self.timing;
        t.frames = self.output.trajectory.len();
        t.wall_s = self.start.elapsed().as_secs_f64();
        t.fps = t.frames as f64 / t.wall_s.max(1e-9);
        let s = self.stages;
        [t.tracking_render_ms, t.tracking_features_ms, t.tracking_matching_ms, t.tracking_solve_ms] =
            [s.render_ms, s.features_ms, s.matching_ms, s.solve_ms];
        for v in [
            &mut t.load_ms,
            &mut t.preprocessing_ms,
            &mut t.tracking_ms,
            &mut t.tracking_render_ms,
            &mut t.tracking_features_ms,
            &mut t.tracking_matching_ms,
            &mut t.tracking_solve_ms,
            &mut t.keyframing_ms,
            &mut t.mapping_wait_ms,
        ] {
            *v /= frames;
        }
        t.mapping_ms = self.mapper.totals.mapping_ms / frames;
        t.smoothing_ms = self.mapper.totals.smoothing_ms / frames;
        t.peak_memory_mib = system::peak_memory_mib();
    }
}

impl System for PiEatSlam {
    type Output = PiEatOutput;

    fn needs_depth(&self) -> bool {
        true
    }

    fn frame_input(&self) -> system::FrameInput {
        if self.config.ablation.agc_input {
            system::FrameInput::Agc8
        } else {
            system::FrameInput::RawCounts
        }
    }

    fn observe(&mut self, mut frame: Frame<'_>) -> Result<()> {
        let obs = self.observation(&mut frame)?;
        let mut log = FrameLog::new(frame.record, self.snapshot.map.len());
        let tracked = self.track(&obs, frame.record.timestamp_ns, &mut log)?;
        self.check_observability(&obs, &tracked, &mut log);
        let pose = tracked.camera_from_world;
        let start = Instant::now();
        if self.wants_keyframe(frame.record.index, &obs, &pose, log.lost)? {
            self.insert_keyframe(&frame, &obs, &pose)?;
            log.keyframe = true;
        } else if self.config.output.render_every > 0 && self.output.trajectory.len().is_multiple_of(self.config.output.render_every) {
            self.render_requests.push(RenderRequest { frame_index: frame.record.index, camera_from_world: pose });
        }
        self.timing.keyframing_ms += start.elapsed().as_secs_f64() * 1e3;
        log.gaussians = self.snapshot.map.len();
        self.poses.push(pose);
        self.output.trajectory.push(StampedPose { timestamp_ns: frame.record.timestamp_ns, pose: pose.inverse() });
        self.frames.push(log);
        Ok(())
    }

    fn finish(mut self) -> Result<PiEatOutput> {
        self.mapper.join()?;
        let state = &self.mapper.state;
        let renderer = state.renderer(&self.config.mapping.rendering);
        let (w, h) = (self.view.intrinsics.width, self.view.intrinsics.height);
        for request in &self.render_requests {
            let r = renderer.render(&state.map, &View { camera_from_world: request.camera_from_world, ..self.view })?;
            let image = Image { width: w, height: h, data: r.intensity };
            self.output.renders.push(FrameRender { frame_index: request.frame_index, image });
        }
        self.finish_timing();
        // A lost frame's pose is the held previous one, no estimate: the trajectory omits it
        // (frames.csv lists it), so a scorer sees the gap instead of a pose that looks tracked.
        let trajectory = std::mem::take(&mut self.output.trajectory);
        self.output.trajectory = trajectory.into_iter().zip(&self.frames).filter(|(_, f)| !f.lost).map(|(p, _)| p).collect();
        let state = std::mem::take(&mut self.mapper.state);
        self.output.map = state.map;
        Ok(PiEatOutput { common: self.output, frames: self.frames, timing: self.timing, rendering_modules: state.modules })
    }
}

/// Runs PI-EAT-SLAM on a sequence (its first `config.max_frames` frames). `progress(done,
/// total)` is called before every frame and once at the end.
pub fn run(sequence: &Sequence, config: &PiEatConfig, progress: impl FnMut(usize, usize)) -> Result<PiEatOutput> {
    system::run(sequence, PiEatSlam::new(&sequence.calibration, config)?, config.max_frames, progress)
}
