//! The PI-EAT-SLAM system: preprocessing → tracking (GE-KLT or the photometric ablation) →
//! keyframing → mapping in its own thread, on a sequence read through `isotherm-sequence`.
//!
//! Concurrency without losing determinism: the mapper runs on its own thread from one
//! keyframe to the next while tracking goes on with the map as it was when that keyframe was
//! inserted; at the next keyframe the tracker waits for the mapper (joins it) and adopts its
//! map. Which map each frame is tracked against therefore depends only on the sequence, never
//! on thread timing, and the output is byte-identical whatever the thread count.

use crate::camera::View;
use crate::ge_klt::GeKltParams;
use crate::imgproc::Image;
use crate::keyframes::{is_keyframe, update_window, KeyframeParams, LastKeyframe};
use crate::mapping::{median_depth_m, Keyframe, MapState, MappingParams, MappingTiming};
use crate::photometric::{track_photometric, PhotometricParams};
use crate::preprocess::{preprocess, Counts, PreprocessParams, Rescaling};
use crate::rasterizer::{CpuRasterizer, Rasterizer};
use crate::rendering_modules::{MapRenderer, RenderingModules};
use crate::tracking::{track, MotionModel, TrackTiming, TrackingFrame, TrackingParams};
use crate::undistort::{intrinsics, Undistorter};
use crate::{GaussianMap, Result, SlamError};
use isotherm_sequence::{Pose, Sequence};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Instant;

/// The paper's ablation switches (all on = the full system).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ablation {
    /// Stefan–Boltzmann rescaling (off: min–max of the counts).
    pub sb_rescaling: bool,
    /// GE-KLT tracking (off: photometric tracking).
    pub ge_klt: bool,
    /// Edge-aware smoothness in mapping.
    pub edge_smoothing: bool,
    /// The rendering modules of §IV.D (which ones: `mapping.rendering`). Off by default: on
    /// the desk scenarios they were measured not to help (`BENCHMARKS.md`).
    pub rendering_modules: bool,
}

impl Default for Ablation {
    fn default() -> Self {
        Self { sb_rescaling: true, ge_klt: true, edge_smoothing: true, rendering_modules: false }
    }
}

/// One ablation switch of the paper's Table V, as a configuration override of the full system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AblationSwitch {
    /// Short name (file-safe), e.g. `no-ge-klt`.
    pub name: &'static str,
    /// Row label as in the paper, e.g. `w/o GE-KLT`.
    pub label: &'static str,
    /// The `--set` override that turns the switch, e.g. `ablation.ge_klt=false`.
    pub set: &'static str,
}

/// The ablation switches, in the order of the paper's Table V (the rendering modules are off in
/// the full system, see [`Ablation::rendering_modules`], so their switch turns them on).
pub const ABLATION_SWITCHES: [AblationSwitch; 4] = [
    AblationSwitch { name: "no-sb-rescaling", label: "w/o S-B rescaling", set: "ablation.sb_rescaling=false" },
    AblationSwitch { name: "no-ge-klt", label: "w/o GE-KLT (photometric)", set: "ablation.ge_klt=false" },
    AblationSwitch { name: "no-edge-smoothing", label: "w/o e-smoothing", set: "ablation.edge_smoothing=false" },
    AblationSwitch { name: "with-rendering-modules", label: "with ATF + TCM", set: "ablation.rendering_modules=true" },
];

/// What is written besides the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputParams {
    /// Render the final map at every n-th frame that is not a keyframe (0: none).
    pub render_every: usize,
}

impl Default for OutputParams {
    fn default() -> Self {
        Self { render_every: 15 }
    }
}

/// The whole configuration (`isotherm slam --config FILE`; every key optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct PiEatConfig {
    /// Seed of mapping's random keyframe choice.
    pub seed: u64,
    /// Process only the first n frames of the sequence (0: all).
    pub max_frames: usize,
    /// §IV.A.
    pub preprocess: PreprocessParams,
    /// §IV.B matching.
    pub ge_klt: GeKltParams,
    /// §IV.B pose solve.
    pub tracking: TrackingParams,
    /// The photometric tracking of the ablation.
    pub photometric: PhotometricParams,
    /// §IV.C.
    pub keyframes: KeyframeParams,
    /// §IV.E.
    pub mapping: MappingParams,
    /// Switches.
    pub ablation: Ablation,
    /// Outputs.
    pub output: OutputParams,
}

impl PiEatConfig {
    /// Parses a TOML configuration; errors name the file, line and key.
    pub fn from_toml(path: &std::path::Path, text: &str) -> Result<Self> {
        let config: Self = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            SlamError::Format {
                path: path.to_path_buf(),
                message: format!("{}{}", line.map(|l| format!("line {l}: ")).unwrap_or_default(), e.message()),
            }
        })?;
        config.validate().map_err(|message| SlamError::Format { path: path.to_path_buf(), message })?;
        Ok(config)
    }

    /// Range checks of the keys a bad value would break.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let positive =
            |key: &str, v: f64| if v > 0.0 && v.is_finite() { Ok(()) } else { Err(format!("{key} must be positive, found {v}")) };
        positive("ge_klt.tau_dist_px", f64::from(self.ge_klt.tau_dist_px))?;
        positive("ge_klt.tau_angle_deg", f64::from(self.ge_klt.tau_angle_deg))?;
        positive("ge_klt.max_points", self.ge_klt.max_points as f64)?;
        if self.ge_klt.klt.window_px < 3 || self.ge_klt.klt.window_px.is_multiple_of(2) {
            return Err(format!("ge_klt.klt.window_px must be odd and at least 3, found {}", self.ge_klt.klt.window_px));
        }
        positive("keyframes.window", self.keyframes.window as f64)?;
        positive("mapping.init_stride", self.mapping.init_stride as f64)?;
        positive("tracking.depth_stride", self.tracking.depth_stride as f64)?;
        let r = &self.mapping.rendering;
        if !(-0.25..=0.25).contains(&r.min_conduction) || !(-0.25..=0.25).contains(&r.max_conduction) || r.min_conduction > r.max_conduction
        {
            return Err(format!(
                "mapping.rendering.min_conduction and max_conduction must satisfy -0.25 <= min <= max <= 0.25 (explicit conduction is unstable beyond), found {} and {}",
                r.min_conduction, r.max_conduction
            ));
        }
        if r.tcm_steps > 16 {
            return Err(format!("mapping.rendering.tcm_steps must be at most 16, found {}", r.tcm_steps));
        }
        if !(0.0..1.0).contains(&self.mapping.init_opacity) || self.mapping.init_opacity <= 0.0 {
            return Err(format!("mapping.init_opacity must be in (0, 1), found {}", self.mapping.init_opacity));
        }
        for (key, v) in [
            ("tracking.lambda_ge_klt", self.tracking.lambda_ge_klt),
            ("tracking.lambda_geo", self.tracking.lambda_geo),
            ("mapping.lambda_pho", self.mapping.lambda_pho),
            ("mapping.lambda_smooth", self.mapping.lambda_smooth),
            ("mapping.lambda_depth", self.mapping.lambda_depth),
            ("mapping.lambda_iso", self.mapping.lambda_iso),
            ("mapping.rendering.extinction_rate", r.extinction_rate),
            ("mapping.rendering.conduction_rate", r.conduction_rate),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("{key} must be non-negative, found {v}"));
            }
        }
        Ok(())
    }

    /// The configuration with the ablation switches applied.
    pub fn effective(&self) -> Self {
        let mut c = self.clone();
        if !c.ablation.sb_rescaling {
            c.preprocess.rescaling = Rescaling::MinMaxCounts;
        }
        if !c.ablation.edge_smoothing {
            c.mapping.lambda_smooth = 0.0;
        }
        if !c.ablation.rendering_modules {
            c.mapping.rendering.atf = false;
            c.mapping.rendering.tcm = false;
        }
        c
    }
}

/// Per-frame tracking record.
#[derive(Debug, Clone, Serialize)]
pub struct FrameLog {
    /// Frame index.
    pub frame: usize,
    /// Timestamp, ns.
    pub timestamp_ns: i64,
    /// GE-KLT inliers (or high-gradient pixels for photometric tracking).
    pub inliers: usize,
    /// Eq. 11 at the last round.
    pub ge_klt_loss: f64,
    /// Depth residuals in the last solve.
    pub depth_residuals: usize,
    /// Lost (after re-localisation).
    pub lost: bool,
    /// Re-localised from a keyframe.
    pub relocalised: bool,
    /// How far the first solve (from the prediction) moved the pose, m.
    pub first_jump_m: f64,
    /// … and rotated it, degrees.
    pub first_jump_deg: f64,
    /// GE-KLT inliers of the first solve.
    pub first_inliers: usize,
    /// Time of tracking's stages (every attempt).
    pub track_timing: TrackTiming,
    /// Became a keyframe.
    pub keyframe: bool,
    /// Gaussians in the map.
    pub gaussians: usize,
}

/// Component times (ms per processed frame) as in the paper's §V.E.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timing {
    /// Frames tracked.
    pub frames: usize,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Frames per second (frames / wall time).
    pub fps: f64,
    /// Loading and undistortion, ms per frame.
    pub load_ms: f64,
    /// S-B rescaling + CLAHE + bilateral, ms per frame.
    pub preprocessing_ms: f64,
    /// Tracking (renders, GE-KLT, pose solve), ms per frame.
    pub tracking_ms: f64,
    /// Of tracking (GE-KLT; re-localisation included): rendering, ms per frame …
    pub tracking_render_ms: f64,
    /// … Canny, normals and pyramids of the renders …
    pub tracking_features_ms: f64,
    /// … KLT and Eqs. 6–9 …
    pub tracking_matching_ms: f64,
    /// … and the pose solve.
    pub tracking_solve_ms: f64,
    /// Keyframe decisions, densification, window, pruning, ms per frame.
    pub keyframing_ms: f64,
    /// Mapper thread busy time, ms per frame (runs alongside tracking).
    pub mapping_ms: f64,
    /// Of mapping, the edge-aware smoothness loss, ms per frame.
    pub smoothing_ms: f64,
    /// Waiting for the mapper at keyframes, ms per frame.
    pub mapping_wait_ms: f64,
    /// Peak resident memory, MiB (Linux VmHWM; 0 elsewhere).
    pub peak_memory_mib: f64,
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct SlamOutput {
    /// world_from_camera per tracked frame.
    pub trajectory: Vec<(i64, Pose)>,
    /// world_from_camera per keyframe.
    pub keyframes: Vec<(i64, Pose)>,
    /// Final map.
    pub map: GaussianMap<f32>,
    /// Per-frame log.
    pub frames: Vec<FrameLog>,
    /// Renders of the final map: (frame index, intensities in [0, 1]).
    pub renders: Vec<(usize, Image<f32>)>,
    /// Timing.
    pub timing: Timing,
    /// The learned values of the rendering modules (zero where a module is off).
    pub rendering_modules: RenderingModules,
}

/// Peak resident set size, MiB.
pub fn peak_memory_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok()))
        .map_or(0.0, |kb| kb / 1024.0)
}

struct Observation {
    target: Vec<f32>,
    tracking: TrackingFrame,
}

type MapperJob = JoinHandle<(MapState, MappingTiming)>;

/// Starts the mapper on its own thread. Its parallel work runs in `pool`, a rayon pool of its
/// own: in the shared global pool, the tracker's renders and KLT queued behind the mapper's
/// tasks and took up to 8× longer on sequences with frequent keyframes (measured:
/// `BENCHMARKS.md`). With separate pools the operating system shares the cores between the
/// two. Results do not depend on it (deterministic whatever the thread count).
#[allow(clippy::too_many_arguments)]
fn spawn_mapper(
    pool: Arc<rayon::ThreadPool>,
    mut state: MapState,
    window: Vec<Arc<Keyframe>>,
    all: Vec<Arc<Keyframe>>,
    view: View,
    iterations: usize,
    params: MappingParams,
    seed: u64,
) -> MapperJob {
    std::thread::spawn(move || {
        let timing = pool.install(|| state.optimise(&window, &all, &view.intrinsics, iterations, &params, seed));
        (state, timing)
    })
}

fn join(job: Option<MapperJob>, fallback: &mut MapState, totals: &mut MappingTiming) -> Result<()> {
    if let Some(job) = job {
        let (state, timing) = job.join().map_err(|_| SlamError::Invalid("the mapping thread panicked".into()))?;
        *fallback = state;
        totals.mapping_ms += timing.mapping_ms;
        totals.smoothing_ms += timing.smoothing_ms;
        totals.iterations += timing.iterations;
    }
    Ok(())
}

/// Runs PI-EAT-SLAM on a sequence. `progress(done, total)` is called after every frame.
pub fn run(sequence: &Sequence, config: &PiEatConfig, mut progress: impl FnMut(usize, usize)) -> Result<SlamOutput> {
    let config = config.effective();
    let start = Instant::now();
    let cam = &sequence.calibration.cam0;
    let radiometry = cam.thermal.radiometry;
    let view = View { intrinsics: intrinsics(cam), camera_from_world: Pose::identity() };
    let undistorter = Undistorter::new(cam);
    let (w, h) = (view.intrinsics.width, view.intrinsics.height);
    let mut timing = Timing::default();
    let mut mapper_totals = MappingTiming::default();
    let mut state = MapState::default();
    let mut snapshot = Arc::new(GaussianMap::<f32>::new());
    let mut snapshot_ids: Arc<Vec<u64>> = Arc::new(Vec::new());
    let mut snapshot_renderer = state.renderer(&config.mapping.rendering);
    let mut job: Option<MapperJob> = None;
    let mapper_pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(rayon::current_num_threads())
            .thread_name(|i| format!("isotherm-mapper-{i}"))
            .build()
            .map_err(|e| SlamError::Invalid(format!("starting the mapper's threads: {e}")))?,
    );
    let mut all_keyframes: Vec<Arc<Keyframe>> = Vec::new();
    let mut window: Vec<Arc<Keyframe>> = Vec::new();
    let mut out = SlamOutput {
        trajectory: Vec::new(),
        keyframes: Vec::new(),
        map: GaussianMap::new(),
        frames: Vec::new(),
        renders: Vec::new(),
        timing: Timing::default(),
        rendering_modules: RenderingModules::default(),
    };
    let mut poses: Vec<Pose> = Vec::new(); // camera_from_world of tracked frames
    let mut render_requests: Vec<(usize, Pose)> = Vec::new();
    let mut stages = TrackTiming::default();
    let total = if config.max_frames == 0 { sequence.frames.len() } else { config.max_frames.min(sequence.frames.len()) };
    for (n, frame) in sequence.frames.iter().take(total).enumerate() {
        progress(n, total);
        if frame.nuc {
            continue;
        }
        let t0 = Instant::now();
        let raw = sequence.raw_frame(frame)?;
        let counts =
            undistorter.bilinear(&Counts { width: raw.width, height: raw.height, data: raw.data.iter().map(|&v| f32::from(v)).collect() });
        if (counts.width, counts.height) != (w, h) {
            return Err(SlamError::Invalid(format!("frame {}: {}×{} image, calibration says {w}×{h}", frame.index, raw.width, raw.height)));
        }
        let depth_m = match sequence.depth_frames.iter().min_by_key(|d| (d.timestamp_ns - frame.timestamp_ns).abs()) {
            Some(d) if (d.timestamp_ns - frame.timestamp_ns).abs() < 20_000_000 => {
                let depth = sequence.depth_frame_m(d)?;
                undistorter.nearest(&Image { width: depth.width, height: depth.height, data: depth.data }).data
            }
            _ => vec![f32::NAN; w * h],
        };
        let t1 = Instant::now();
        let image = preprocess(&counts, &radiometry, &config.preprocess);
        let obs = Observation {
            target: image.data.iter().map(|&v| f32::from(v) / 255.0).collect(),
            tracking: TrackingFrame::new(image, depth_m, &view.intrinsics, config.tracking.depth_stride, &config.ge_klt),
        };
        let t2 = Instant::now();
        timing.load_ms += (t1 - t0).as_secs_f64() * 1e3;
        timing.preprocessing_ms += (t2 - t1).as_secs_f64() * 1e3;

        let mut log = FrameLog {
            frame: frame.index,
            timestamp_ns: frame.timestamp_ns,
            inliers: 0,
            ge_klt_loss: 0.0,
            depth_residuals: 0,
            lost: false,
            relocalised: false,
            first_jump_m: 0.0,
            first_jump_deg: 0.0,
            first_inliers: 0,
            track_timing: TrackTiming::default(),
            keyframe: false,
            gaussians: snapshot.len(),
        };
        let pose = if poses.is_empty() {
            Pose::identity()
        } else {
            let last = poses[poses.len() - 1];
            let moving = config.tracking.motion_model == MotionModel::ConstantVelocity
                && poses.len() >= 2
                && !out.frames.last().is_some_and(|f| f.lost);
            let prediction = if moving { last * poses[poses.len() - 2].inverse() * last } else { last };
            let tracked = track_frame(moving, &snapshot, &snapshot_renderer, &view, &obs, &prediction, &last, &config, &window, &mut log);
            timing.tracking_ms += t2.elapsed().as_secs_f64() * 1e3;
            stages += log.track_timing;
            tracked
        };
        let t3 = Instant::now();
        // Keyframe decision.
        let make_keyframe = match all_keyframes.last() {
            None => true,
            Some(last) if !log.lost => {
                let render = CpuRasterizer.render(&snapshot, &View { camera_from_world: pose, ..view });
                let visible = crate::mapping::ids_of(&snapshot_ids, &render);
                let lk = LastKeyframe {
                    frame_index: last.frame_index,
                    camera_from_world: &last.camera_from_world,
                    visible: &last.visible,
                    median_depth_m: last.median_depth_m,
                };
                let with_depth: Vec<usize> = (0..w * h).filter(|&i| obs.tracking.depth_m[i] > 0.01).collect();
                let unmapped = with_depth.iter().filter(|&&i| render.opacity[i] < 0.95).count() as f64 / with_depth.len().max(1) as f64;
                let due = frame.index >= last.frame_index + config.keyframes.interval;
                is_keyframe(&config.keyframes, frame.index, &pose, &visible, &lk, window.len())
                    || (due && unmapped > config.keyframes.max_unmapped_fraction)
            }
            Some(_) => false,
        };
        if make_keyframe {
            let wait = Instant::now();
            join(job.take(), &mut state, &mut mapper_totals)?;
            timing.mapping_wait_ms += wait.elapsed().as_secs_f64() * 1e3;
            let kf_view = View { camera_from_world: pose, ..view };
            let mut kf = Keyframe {
                id: all_keyframes.len(),
                frame_index: frame.index,
                timestamp_ns: frame.timestamp_ns,
                camera_from_world: pose,
                median_depth_m: median_depth_m(&obs.tracking.depth_m),
                depth_m: obs.tracking.depth_m.clone(),
                target: obs.target.clone(),
                visible: Vec::new(),
            };
            let opacity = (!state.map.is_empty()).then(|| CpuRasterizer.render(&state.map, &kf_view).opacity);
            state.densify(&kf, &view.intrinsics, opacity.as_deref(), &config.mapping, all_keyframes.len());
            let render = CpuRasterizer.render(&state.map, &kf_view);
            kf.visible = state.visible_ids(&render);
            state.mark_seen(&kf.visible);
            let kf = Arc::new(kf);
            let lists: Vec<&[u64]> = window.iter().map(|k| k.visible.as_slice()).collect();
            let keep = update_window(&config.keyframes, &kf.visible, &lists);
            window = keep.iter().map(|&i| window[i].clone()).chain(std::iter::once(kf.clone())).collect();
            all_keyframes.push(kf.clone());
            state.prune(&config.mapping, all_keyframes.len());
            snapshot = Arc::new(state.map.clone());
            snapshot_ids = Arc::new(state.ids.clone());
            snapshot_renderer = state.renderer(&config.mapping.rendering);
            let iterations = if all_keyframes.len() == 1 { config.mapping.first_iterations } else { config.mapping.iterations };
            job = Some(spawn_mapper(
                mapper_pool.clone(),
                std::mem::take(&mut state),
                window.clone(),
                all_keyframes.clone(),
                view,
                iterations,
                config.mapping,
                config.seed,
            ));
            if all_keyframes.len() == 1 {
                // As MonoGS, tracking starts once the first keyframe's map is optimised.
                let wait = Instant::now();
                join(job.take(), &mut state, &mut mapper_totals)?;
                timing.mapping_wait_ms += wait.elapsed().as_secs_f64() * 1e3;
                snapshot = Arc::new(state.map.clone());
                snapshot_ids = Arc::new(state.ids.clone());
                snapshot_renderer = state.renderer(&config.mapping.rendering);
            }
            out.keyframes.push((frame.timestamp_ns, pose.inverse()));
            log.keyframe = true;
        } else if config.output.render_every > 0 && out.trajectory.len().is_multiple_of(config.output.render_every) {
            render_requests.push((frame.index, pose));
        }
        timing.keyframing_ms += t3.elapsed().as_secs_f64() * 1e3;
        log.gaussians = snapshot.len();
        poses.push(pose);
        out.trajectory.push((frame.timestamp_ns, pose.inverse()));
        out.frames.push(log);
    }
    progress(total, total);
    join(job.take(), &mut state, &mut mapper_totals)?;
    for (index, pose) in render_requests {
        let r = state.renderer(&config.mapping.rendering).render(&state.map, &View { camera_from_world: pose, ..view });
        out.renders.push((index, Image { width: w, height: h, data: r.intensity }));
    }
    let frames = out.trajectory.len().max(1) as f64;
    timing.frames = out.trajectory.len();
    timing.wall_s = start.elapsed().as_secs_f64();
    timing.fps = timing.frames as f64 / timing.wall_s.max(1e-9);
    [timing.tracking_render_ms, timing.tracking_features_ms, timing.tracking_matching_ms, timing.tracking_solve_ms] =
        [stages.render_ms, stages.features_ms, stages.matching_ms, stages.solve_ms];
    for v in [
        &mut timing.load_ms,
        &mut timing.preprocessing_ms,
        &mut timing.tracking_ms,
        &mut timing.tracking_render_ms,
        &mut timing.tracking_features_ms,
        &mut timing.tracking_matching_ms,
        &mut timing.tracking_solve_ms,
        &mut timing.keyframing_ms,
        &mut timing.mapping_wait_ms,
    ] {
        *v /= frames;
    }
    timing.mapping_ms = mapper_totals.mapping_ms / frames;
    timing.smoothing_ms = mapper_totals.smoothing_ms / frames;
    timing.peak_memory_mib = peak_memory_mib();
    out.rendering_modules = state.modules;
    out.map = state.map;
    out.timing = timing;
    Ok(out)
}

/// Tracks one frame from the prediction of `tracking.motion_model`. A result with too few
/// inliers, or one that jumps further from its starting point than `max_jump_m` /
/// `max_jump_deg` (a diverged solve; five times that when the prediction has no velocity: the
/// previous-pose model, the first frame, after a lost one), is rejected; re-localisation then starts from the previous pose and from
/// the newest keyframes, keeping the accepted result with the most inliers. A frame nothing
/// accepts is lost and keeps the previous pose.
#[allow(clippy::too_many_arguments)]
fn track_frame(
    moving: bool,
    map: &GaussianMap<f32>,
    renderer: &MapRenderer,
    view: &View,
    obs: &Observation,
    prediction: &Pose,
    previous: &Pose,
    config: &PiEatConfig,
    window: &[Arc<Keyframe>],
    log: &mut FrameLog,
) -> Pose {
    let spent = std::cell::Cell::new(TrackTiming::default());
    let attempt = |initial: &Pose| -> Attempt {
        let (pose, inliers, loss, lost, depth_residuals) = if config.ablation.ge_klt {
            let r = track(map, renderer, view, &obs.tracking, initial, &config.tracking, &config.ge_klt);
            let mut s = spent.get();
            s += r.timing;
            spent.set(s);
            (r.camera_from_world, r.inliers, r.ge_klt_loss, r.lost, r.depth_residuals)
        } else {
            let r = track_photometric(map, renderer, view, &obs.target, &obs.tracking.depth_m, initial, &config.photometric);
            (r.camera_from_world, r.pixels, 0.0, r.lost, 0)
        };
        let jump = pose * initial.inverse();
        let jump = [jump.translation.vector.norm(), jump.rotation.angle().to_degrees()];
        let allowance = if moving && initial == prediction { 1.0 } else { 5.0 };
        let diverged = !(jump[0] <= allowance * config.tracking.max_jump_m && jump[1] <= allowance * config.tracking.max_jump_deg);
        Attempt { pose, inliers, loss, depth_residuals, rejected: lost || diverged, jump }
    };
    let first = attempt(prediction);
    [log.first_jump_m, log.first_jump_deg] = first.jump;
    log.first_inliers = first.inliers;
    let mut result = first;
    if result.rejected {
        let starts = std::iter::once(*previous).chain(window.iter().rev().take(3).map(|k| k.camera_from_world));
        let best = starts.map(|start| attempt(&start)).filter(|a| !a.rejected).fold(None::<Attempt>, |best, a| match best {
            Some(b) if b.inliers >= a.inliers => Some(b),
            _ => Some(a),
        });
        match best {
            Some(b) => {
                result = b;
                log.relocalised = true;
            }
            None => result.pose = *previous,
        }
    }
    log.track_timing = spent.get();
    log.inliers = result.inliers;
    log.depth_residuals = result.depth_residuals;
    log.ge_klt_loss = result.loss;
    log.lost = result.rejected;
    result.pose
}

/// One tracking attempt from one start.
struct Attempt {
    pose: Pose,
    inliers: usize,
    loss: f64,
    depth_residuals: usize,
    /// Too few inliers, or a jump beyond the allowance.
    rejected: bool,
    /// Distance (m) and angle (degrees) from the start.
    jump: [f64; 2],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_ablation_switch_turns_exactly_its_own_switch() {
        let full = Ablation::default();
        for switch in ABLATION_SWITCHES {
            let (key, value) = switch.set.split_once('=').unwrap();
            let field = key.strip_prefix("ablation.").unwrap();
            let config = PiEatConfig::from_toml(std::path::Path::new("t.toml"), &format!("[ablation]\n{field} = {value}\n")).unwrap();
            let a = config.ablation;
            let changed = [
                a.sb_rescaling != full.sb_rescaling,
                a.ge_klt != full.ge_klt,
                a.edge_smoothing != full.edge_smoothing,
                a.rendering_modules != full.rendering_modules,
            ];
            assert_eq!(changed.iter().filter(|c| **c).count(), 1, "{}", switch.name);
        }
    }
}
