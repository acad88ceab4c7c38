//! Tracking with rejection and re-localisation (how PI-EAT-SLAM recovers from a diverged
//! solve; not in the paper, which does not say).
//!
//! A frame is tracked from the prediction of `tracking.motion_model`. A result with too few
//! inliers, or one that jumps further from its starting point than `max_jump_m` /
//! `max_jump_deg` (a diverged solve; five times that when the prediction has no velocity: the
//! previous-pose model, the first frame, after a lost one), is rejected; re-localisation then
//! starts from the previous pose and from the newest keyframes, keeping the accepted result
//! with the most inliers. A frame nothing accepts is lost and keeps the previous pose.
//!
//! Across a time gap ([`super::gaps`]: NUC freeze, dropped or lost frames) the prediction is
//! the constant-velocity extrapolation over the gap, its allowance is scaled by the gap, and a
//! rejected solve first searches hypotheses around the prediction, coarse to fine, before
//! the previous pose and the keyframes are tried.

use super::evidence::TrackEvidence;
use super::gaps;
use super::observability::PoseSigma;
use super::outputs::FrameLog;
use super::photometric::track_photometric;
use super::tracking::{track, TrackTiming};
use super::{Observation, PiEatConfig, Snapshot};
use crate::error::{Result, SlamError};
use crate::mapping::map_state::Keyframe;
use crate::raster::camera::View;
use isotherm_sequence::Pose;
use std::cell::RefCell;
use std::sync::Arc;

/// Where tracking starts and what it may fall back to.
pub(crate) struct Starts<'a> {
    /// The motion model's prediction.
    pub prediction: &'a Pose,
    /// The previous frame's pose.
    pub previous: &'a Pose,
    /// Whether the prediction carries a velocity (the tighter jump allowance applies).
    pub moving: bool,
    /// The prediction's jump allowance is multiplied by this (the gap in frame periods).
    pub jump_scale: f64,
    /// Across a gap: search hypotheses around the prediction at this radius (m, degrees)
    /// before the other starts.
    pub search: Option<[f64; 2]>,
    /// The covisibility window (its newest keyframes are re-localisation starts).
    pub window: &'a [Arc<Keyframe>],
}

/// What [`track_frame`] found.
pub(crate) struct Tracked {
    /// The frame's camera_from_world (the previous frame's when it is lost).
    pub camera_from_world: Pose,
    /// The accepted solve's residuals (none when the frame is lost).
    pub evidence: TrackEvidence,
}

/// Tracks one frame against `snapshot`, filling the tracking fields of `log`. A rasterizer error (a GPU device failing) rejects the attempt it
/// happened in and is returned once the frame's search ends.
pub(crate) fn track_frame(
    snapshot: &Snapshot,
    view: &View,
    obs: &Observation,
    starts: &Starts,
    config: &PiEatConfig,
    log: &mut FrameLog,
) -> Result<Tracked> {
    let (map, renderer) = (snapshot.map.as_ref(), &snapshot.renderer);
    let Starts { prediction, previous, moving, jump_scale, search, window } = *starts;
    let spent = std::cell::Cell::new(TrackTiming::default());
    let error: RefCell<Option<SlamError>> = RefCell::new(None);
    let failed = |e: SlamError| {
        error.borrow_mut().get_or_insert(e);
        (*prediction, 0, 0.0, true, 0, PoseSigma::UNDETERMINED, TrackEvidence::default())
    };
    let attempt = |initial: &Pose| -> Attempt {
        let (pose, inliers, loss, lost, depth_residuals, sigma, evidence) = if config.ablation.ge_klt {
            match track(map, renderer, view, &obs.tracking, initial, &config.tracking, &config.ge_klt) {
                Ok(r) => {
                    let mut s = spent.get();
                    s += r.timing;
                    spent.set(s);
                    (r.camera_from_world, r.inliers, r.ge_klt_loss, r.lost, r.depth_residuals, r.sigma, r.evidence)
                }
                Err(e) => failed(e),
            }
        } else {
            match track_photometric(map, renderer, view, &obs.target, &obs.tracking.depth_m, initial, &config.photometric) {
                Ok(r) => (r.camera_from_world, r.pixels, 0.0, r.lost, 0, PoseSigma::NOT_COMPUTED, TrackEvidence::default()),
                Err(e) => failed(e),
            }
        };
        let jump = pose * initial.inverse();
        let jump = [jump.translation.vector.norm(), jump.rotation.angle().to_degrees()];
        let allowance = match initial == prediction {
            true => jump_scale * if moving { 1.0 } else { 5.0 },
            false => 5.0,
        };
        let diverged = !(jump[0] <= allowance * config.tracking.max_jump_m && jump[1] <= allowance * config.tracking.max_jump_deg);
        Attempt { pose, inliers, loss, depth_residuals, rejected: lost || diverged, jump, sigma, evidence }
    };
    let first = attempt(prediction);
    [log.first_jump_m, log.first_jump_deg] = first.jump;
    log.first_inliers = first.inliers;
    let mut result = first;
    if result.rejected {
        let searched = search.and_then(|radius| {
            let searcher = AttemptSearch { snapshot, view, obs, attempt: &attempt, error: &error };
            gaps::search(&searcher, prediction, radius)
        });
        let best = searched.or_else(|| {
            let starts = std::iter::once(*previous).chain(window.iter().rev().take(3).map(|k| k.camera_from_world));
            starts.map(|start| attempt(&start)).fold(None, better)
        });
        match best {
            Some(b) => {
                result = b;
                log.relocalised = true;
            }
            None => {
                result.pose = *previous;
                result.evidence = TrackEvidence::default();
            }
        }
    }
    log.track_timing = spent.get();
    log.inliers = result.inliers;
    log.depth_residuals = result.depth_residuals;
    log.ge_klt_loss = result.loss;
    log.lost = result.rejected;
    [log.translation_sigma_m, log.rotation_sigma_deg] = [result.sigma.translation_m, result.sigma.rotation_deg];
    match error.into_inner() {
        Some(e) => Err(e),
        None => Ok(Tracked { camera_from_world: result.pose, evidence: result.evidence }),
    }
}

/// The better of two attempts: accepted ones only, most edge inliers, then most depth residuals.
fn better(best: Option<Attempt>, a: Attempt) -> Option<Attempt> {
    if a.rejected {
        return best;
    }
    match best {
        Some(b) if (b.inliers, b.depth_residuals) >= (a.inliers, a.depth_residuals) => Some(b),
        _ => Some(a),
    }
}

/// [`gaps::search`] over tracking attempts: hypotheses scored by [`render_residual`], accepted
/// attempts only.
struct AttemptSearch<'a> {
    snapshot: &'a Snapshot,
    view: &'a View,
    obs: &'a Observation,
    attempt: &'a dyn Fn(&Pose) -> Attempt,
    /// The first rasterizer error of the frame.
    error: &'a RefCell<Option<SlamError>>,
}

impl gaps::Searcher for AttemptSearch<'_> {
    type Solution = Attempt;

    fn residual(&self, camera_from_world: &Pose) -> f64 {
        match self.snapshot.renderer.render(&self.snapshot.map, &View { camera_from_world: *camera_from_world, ..*self.view }) {
            Ok(render) => render_residual(&render, self.obs),
            Err(e) => {
                self.error.borrow_mut().get_or_insert(e);
                f64::INFINITY
            }
        }
    }

    fn solve(&self, start: &Pose) -> Option<Attempt> {
        Some((self.attempt)(start)).filter(|a| !a.rejected)
    }

    fn key(&self, a: &Attempt) -> (Pose, [usize; 2]) {
        (a.pose, [a.inliers, a.depth_residuals])
    }
}

/// Mean over the frame's pixels with a valid depth of |Δz|/z + |ΔI| between the map's render
/// and the frame; a pixel the map does not cover (opacity ≤ ½) counts 1 (as a large error).
fn render_residual(render: &crate::raster::Render<f32>, obs: &Observation) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..obs.target.len() {
        let z = f64::from(obs.tracking.depth_m[i]);
        if !(z > 0.0) {
            continue;
        }
        count += 1;
        let alpha = f64::from(render.opacity[i]);
        sum += match alpha > 0.5 {
            true => (f64::from(render.depth[i]) / alpha - z).abs() / z + f64::from((render.intensity[i] - obs.target[i]).abs()),
            false => 1.0,
        };
    }
    if count == 0 {
        f64::INFINITY
    } else {
        sum / count as f64
    }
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
    /// How well the residuals determine the pose.
    sigma: PoseSigma,
    /// The residuals as Fisher information.
    evidence: TrackEvidence,
}
