//! The scene as the focal plane samples it during one frame interval: the camera pose at the
//! interval's fine grid of global-shutter renders (exact trajectory poses), interpolated
//! (lerp/slerp) between them, and the shutter where a correction covers the array. The
//! focal plane asks most often for the ends of each pixel's equal steps; their poses are
//! tabulated once per interval (the same function of the time as any other sample's pose, so
//! the same values: a table lookup instead of a slerp's acos and two sines per sample).

use crate::microbolometer::{step_time, Incident, IncidentSource};
use crate::temporal_sampling::SamplingPlan;
use crate::thermal_camera::CameraRig;
use isotherm_sequence::Pose;

/// Surface key of the closed shutter.
pub(crate) const SHUTTER_SURFACE: u64 = u64::MAX;

/// The scene as seen during one frame interval: the camera pose at the fine grid of the
/// interval's global render count (exact trajectory poses), interpolated (lerp/slerp) between
/// them — a step of the grid is a few ms, far below the trajectory's bandwidth.
pub(crate) struct IntervalSource<'a, F: Fn(f64) -> Option<f64> + Sync> {
    rig: &'a CameraRig<'a>,
    /// Grid times, `poses.len()` of them; the first is the interval's start.
    times: Vec<f64>,
    poses: Vec<Pose>,
    /// Render index of the grid's first step (hemisphere sampling keys).
    first_render_index: u64,
    shutter: &'a F,
    /// Pose and grid step at the end of step j of n equal steps, at n(n − 1)/2 + j − 1, for
    /// every n up to the global count: the focal plane samples these times far more often
    /// than any other, and each costs a slerp (acos and two sines). The same function of the
    /// time as any other sample's, so the same values.
    step_poses: Vec<(Pose, usize)>,
}

impl<'a, F: Fn(f64) -> Option<f64> + Sync> IntervalSource<'a, F> {
    /// The source over a plan's grid; the steps of pixels span [t_first_s, t_end_s].
    pub(crate) fn new(
        rig: &'a CameraRig<'a>,
        plan: SamplingPlan,
        first_render_index: u64,
        shutter: &'a F,
        steps_span_s: (f64, f64),
    ) -> Self {
        let SamplingPlan { global, times, poses, .. } = plan;
        let mut source = Self { rig, times, poses, first_render_index, shutter, step_poses: Vec::new() };
        let (t_first_s, t_end_s) = steps_span_s;
        source.step_poses = (1..=global as u32)
            .flat_map(|n| (1..=n).map(move |j| (n, j)))
            .map(|(n, j)| source.pose_at(step_time(t_first_s, t_end_s, j, n)))
            .collect();
        source
    }

    /// The grid step [times[a], times[a + 1]] holding `t_s` (its right end included).
    fn grid_step(&self, t_s: f64) -> usize {
        let last = self.times.len() - 2;
        let span = self.times[last + 1] - self.times[0];
        let mut a = (((t_s - self.times[0]) / span * (last + 1) as f64) as usize).min(last);
        while a > 0 && t_s <= self.times[a] {
            a -= 1;
        }
        while a < last && t_s > self.times[a + 1] {
            a += 1;
        }
        a
    }

    /// The camera pose at `t_s` (exact at the grid times, lerp/slerp between) and its grid step.
    fn pose_at(&self, t_s: f64) -> (Pose, usize) {
        let a = self.grid_step(t_s);
        let (t0, t1) = (self.times[a], self.times[a + 1]);
        let pose = if t_s >= t1 { self.poses[a + 1] } else { self.poses[a].lerp_slerp(&self.poses[a + 1], (t_s - t0) / (t1 - t0)) };
        (pose, a)
    }

    fn incident_from(&self, sub: usize, t_s: f64, (pose, a): (Pose, usize)) -> Incident {
        self.rig.incident(sub, &pose, t_s, self.first_render_index + a as u64)
    }
}

impl<F: Fn(f64) -> Option<f64> + Sync> IncidentSource for IntervalSource<'_, F> {
    fn incident(&self, sub: usize, t_s: f64) -> Incident {
        if let Some(radiance) = (self.shutter)(t_s) {
            return Incident { radiance, surface: SHUTTER_SURFACE };
        }
        self.incident_from(sub, t_s, self.pose_at(t_s))
    }

    fn incident_at_step(&self, sub: usize, n: u32, j: u32, t_s: f64) -> Incident {
        let cached = (j >= 1 && j <= n).then(|| (n * (n - 1) / 2 + j - 1) as usize).and_then(|k| self.step_poses.get(k));
        match cached {
            Some(&at) if (self.shutter)(t_s).is_none() => self.incident_from(sub, t_s, at),
            _ => self.incident(sub, t_s),
        }
    }
}
