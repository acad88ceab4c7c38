//! The microbolometer's first-order thermal response (TRGS-SLAM §2, the m̃ equation):
//! m(t) = (1/τ)∫₋∞ᵗ exp((s − t)/τ)·p(s) ds, read out at each pixel's own rolling-shutter time.
//!
//! The incident radiance p(s) is rendered (global shutter) at sample times s_j; between samples
//! it is taken as linear, for which the filter has the exact update over a step h = s₁ − s₀:
//! m(s₀ + u) = e^{−u/τ}·m₀ + (1 − e^{−u/τ})·p₀ + (p₁ − p₀)/h·(u − τ(1 − e^{−u/τ})).
//! Where the surface seen by a sub-pixel sample changes between two samples (an edge crosses
//! it), p is discontinuous, so the crossing time is located by bisection (8 probes, h/512) and
//! the history is integrated as a jump there with linear pieces on both sides: the error stays
//! second order in h instead of the first order that interpolating across an edge gives.
//! Each pixel is read at its readout time inside a step with the same formulas (0 ≤ u ≤ h), so
//! the rolling shutter and the blur are exact for piecewise-linear p. The filter is linear, so
//! one state per pixel suffices: sub-pixel samples add their forced responses. Before t = 0 the camera
//! is assumed to have viewed the t = 0 scene (steady state, m = p). Sample density adapts to
//! image motion per frame interval (ESIM-style), per pixel or for the whole image
//! ([`crate::temporal_sampling`]): enough samples that no point moves more than
//! `max_motion_px_per_sample` between two renders. Each pixel is integrated over its own
//! uniform steps, independently of the others, so its result does not depend on the plan of
//! any other pixel or on the thread count.

use crate::error::{Result, SimError};
use crate::rolling_shutter::Readout;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// `[camera.microbolometer]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MicrobolometerConfig {
    /// Thermal time constant τ, s (FLIR ADK: 8 ms).
    #[serde(default = "default_tau")]
    pub tau_s: f64,
    /// Row readout delay, s (FLIR ADK: 27.8 µs); 0 = global shutter.
    #[serde(default = "default_line_time")]
    pub line_time_s: f64,
    /// Column readout delay, s.
    #[serde(default)]
    pub pixel_time_s: f64,
    /// Largest image motion between two renders of a pixel, px: per pixel, of what the pixel
    /// sees; with `sampling = "global"`, of the image corner at the nearest depth, a bound
    /// (0.75, per pixel: doubling the renders changes the quickstart by less than NETD/10, see
    /// tests/sensor_physics.rs; more accurate than the former global 1.0, with a third fewer
    /// rays — BENCHMARKS.md).
    #[serde(default = "default_motion")]
    pub max_motion_px_per_sample: f64,
    /// Fewest renders per frame interval.
    #[serde(default = "default_min_samples")]
    pub min_samples_per_frame: usize,
    /// Most renders per frame interval.
    #[serde(default = "default_max_samples")]
    pub max_samples_per_frame: usize,
    /// Whether the render count adapts per pixel or for the whole image.
    #[serde(default)]
    pub sampling: Sampling,
    /// Width of the ring beyond the image whose depth the per-pixel plan also takes, px
    /// ([`crate::temporal_sampling::PlanMargin`]). Default: 1/16 of the image width on the CPU
    /// backend (1.2–1.4× faster frames on 2 cores: border pixels no longer take the global count),
    /// none on wgpu, where the host's plan bounds the frame rate and the ring's 30 % more
    /// points cost more than the device saves (BENCHMARKS.md, 2026-12-25 second session).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_margin_px: Option<usize>,
}

/// `camera.microbolometer.sampling`: how the render count of a frame interval is chosen
/// ([`crate::temporal_sampling`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampling {
    /// Each pixel by the image motion of what it sees (the global count where that cannot
    /// be bounded).
    #[default]
    PerPixel,
    /// One count for the whole image from the trajectory's speed and the nearest depth.
    Global,
}

fn default_tau() -> f64 {
    0.008
}
fn default_line_time() -> f64 {
    27.8e-6
}
fn default_motion() -> f64 {
    0.75
}
fn default_min_samples() -> usize {
    4
}
fn default_max_samples() -> usize {
    64
}

impl Default for MicrobolometerConfig {
    fn default() -> Self {
        Self {
            tau_s: default_tau(),
            line_time_s: default_line_time(),
            pixel_time_s: 0.0,
            max_motion_px_per_sample: default_motion(),
            min_samples_per_frame: default_min_samples(),
            max_samples_per_frame: default_max_samples(),
            sampling: Sampling::default(),
            plan_margin_px: None,
        }
    }
}

impl MicrobolometerConfig {
    /// Validates ranges.
    pub fn validate(&self) -> Result<()> {
        let key = "camera.microbolometer";
        if !(self.tau_s > 0.0 && self.tau_s < 1.0) {
            return Err(SimError::config(format!("{key}.tau_s"), format!("must be in (0, 1) s, found {}", self.tau_s)));
        }
        if !(self.line_time_s >= 0.0 && self.pixel_time_s >= 0.0) {
            return Err(SimError::config(format!("{key}.line_time_s"), "readout delays must be >= 0"));
        }
        if !(self.max_motion_px_per_sample > 0.0) {
            return Err(SimError::config(format!("{key}.max_motion_px_per_sample"), "must be positive"));
        }
        if self.plan_margin_px.is_some_and(|m| m > 512) {
            return Err(SimError::config(format!("{key}.plan_margin_px"), "must be at most 512 px"));
        }
        if self.min_samples_per_frame == 0 || self.max_samples_per_frame < self.min_samples_per_frame {
            return Err(SimError::config(
                format!("{key}.max_samples_per_frame"),
                "need 1 <= min_samples_per_frame <= max_samples_per_frame",
            ));
        }
        Ok(())
    }
}

/// Filter coefficients for a partial step `u` of a step `h`.
#[inline]
fn filtered(m0: f64, p0: f64, p1: f64, u: f64, h: f64, tau: f64) -> f64 {
    let decay = (-u / tau).exp();
    let slope = if h > 0.0 { (p1 - p0) / h } else { 0.0 };
    decay * m0 + (1.0 - decay) * p0 + slope * (u - tau * (1.0 - decay))
}

/// Incident radiance of one sub-pixel sample and the surface it comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Incident {
    /// Radiance, W·m⁻²·sr⁻¹.
    pub radiance: f64,
    /// Surface key: radiance is smooth in time while the key stays the same.
    pub surface: u64,
}

/// What the focal plane looks at during one step.
pub trait IncidentSource: Sync {
    /// Incident radiance of sub-sample `sub` (pixel·samples_per_pixel + s) at `t_s` in the step.
    fn incident(&self, sub: usize, t_s: f64) -> Incident;

    /// The same at `t_s`, the end of step `j` of `n` equal steps of the interval's pixel steps
    /// (a source may have prepared those times).
    fn incident_at_step(&self, sub: usize, _n: u32, _j: u32, t_s: f64) -> Incident {
        self.incident(sub, t_s)
    }
}

/// Bisections that locate an edge crossing: the crossing time is known to h/2⁹.
pub const EDGE_BISECTIONS: usize = 8;

/// A linear piece of the incident radiance history.
#[derive(Debug, Clone, Copy, Default)]
struct Segment {
    t0: f64,
    p0: f64,
    t1: f64,
    p1: f64,
}

/// The incident history of one sub-sample over a step: linear while the surface stays the same;
/// otherwise the crossing is bisected and p jumps there (linear on both sides).
fn history(old: Incident, new: Incident, t0: f64, t1: f64, probe: impl Fn(f64) -> Incident) -> ([Segment; 4], usize) {
    let mut segments = [Segment::default(); 4];
    if old.surface == new.surface {
        segments[0] = Segment { t0, p0: old.radiance, t1, p1: new.radiance };
        return (segments, 1);
    }
    let (mut lo, mut hi) = ((t0, old), (t1, new));
    for _ in 0..EDGE_BISECTIONS {
        let mid = 0.5 * (lo.0 + hi.0);
        let sample = probe(mid);
        if sample.surface == old.surface {
            lo = (mid, sample);
        } else {
            hi = (mid, sample);
        }
    }
    let crossing = 0.5 * (lo.0 + hi.0);
    segments[0] = Segment { t0, p0: old.radiance, t1: lo.0, p1: lo.1.radiance };
    segments[1] = Segment { t0: lo.0, p0: lo.1.radiance, t1: crossing, p1: lo.1.radiance };
    segments[2] = Segment { t0: crossing, p0: hi.1.radiance, t1: hi.0, p1: hi.1.radiance };
    segments[3] = Segment { t0: hi.0, p0: hi.1.radiance, t1, p1: new.radiance };
    (segments, 4)
}

/// The history over a step whose surface changes, rebuilt from `refine` equal sub-steps (each
/// linear or bisected as in [`history`]): several crossings inside the step, or a texture that
/// is not linear over it, are then resolved as at the fine grid. Returns the pieces and the
/// extra samples taken (sub-step ends and bisection probes).
fn refined_history(old: Incident, new: Incident, t0: f64, t1: f64, refine: u32, probe: impl Fn(f64) -> Incident) -> (Vec<Segment>, u64) {
    let mut pieces = Vec::with_capacity(4 * refine as usize);
    let (mut a, mut before, mut samples) = (t0, old, 0);
    for i in 1..=refine {
        let (b, after) = if i == refine {
            (t1, new)
        } else {
            let b = t0 + (t1 - t0) * f64::from(i) / f64::from(refine);
            samples += 1;
            (b, probe(b))
        };
        let (segments, count) = history(before, after, a, b, &probe);
        if count > 1 {
            samples += EDGE_BISECTIONS as u64;
        }
        pieces.extend_from_slice(&segments[..count]);
        (a, before) = (b, after);
    }
    (pieces, samples)
}

/// Response at `t` to the history, starting from zero at the step start.
fn forced_response(segments: &[Segment], t: f64, tau: f64) -> f64 {
    let mut m = 0.0;
    for s in segments {
        if t <= s.t0 {
            break;
        }
        let end = t.min(s.t1);
        m = filtered(m, s.p0, s.p1, end - s.t0, s.t1 - s.t0, tau);
        if end < s.t1 {
            break;
        }
    }
    m
}

/// The per-pixel filter state of the focal plane.
pub struct FocalPlane {
    width: usize,
    samples_per_pixel: usize,
    tau_s: f64,
    time_s: f64,
    state: Vec<f64>,
    incident: Vec<Incident>,
    edge_probes: std::sync::atomic::AtomicU64,
    samples_taken: std::sync::atomic::AtomicU64,
}

impl FocalPlane {
    /// Steady state on the incident sub-samples `initial` (pixel-major) at `time_s`.
    pub fn new(width: usize, samples_per_pixel: usize, tau_s: f64, time_s: f64, initial: Vec<Incident>) -> Self {
        let state =
            initial.chunks(samples_per_pixel).map(|c| c.iter().map(|i| i.radiance).sum::<f64>() / samples_per_pixel as f64).collect();
        Self {
            width,
            samples_per_pixel,
            tau_s,
            time_s,
            state,
            incident: initial,
            edge_probes: Default::default(),
            samples_taken: Default::default(),
        }
    }

    /// Current time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Extra samples spent locating edge crossings so far.
    pub fn edge_probes(&self) -> u64 {
        self.edge_probes.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Camera-ray samples taken so far (step ends and edge probes).
    pub fn samples_taken(&self) -> u64 {
        self.samples_taken.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Advances from now to `t_end_s`, sampling `source`: pixel i takes `steps[i]` equal steps
    /// of [t_first_s, t_end_s] (the first one starts now; see [`step_time`]). Pixels whose
    /// readout time lies in [now, t_end) are written to `signal`. A step of a pixel whose
    /// surface changes, when coarser than the interval's `fine_steps`, is integrated over
    /// sub-steps no longer than the fine grid's (`refined_history`): edges are where the
    /// linear history is wrong, so they get the global density back.
    #[allow(clippy::too_many_arguments)]
    pub fn advance(
        &mut self,
        t_first_s: f64,
        t_end_s: f64,
        steps: &[u32],
        fine_steps: u32,
        readout: &Readout,
        source: &impl IncidentSource,
        signal: &mut [f64],
    ) {
        let (t_start, tau, width, spp) = (self.time_s, self.tau_s, self.width, self.samples_per_pixel);
        let (probes, taken) = (&self.edge_probes, &self.samples_taken);
        self.state
            .par_chunks_mut(width)
            .zip(self.incident.par_chunks_mut(width * spp))
            .zip(signal.par_chunks_mut(width))
            .enumerate()
            .for_each(|(row, ((state, incident), signal))| {
                let (mut row_probes, mut row_samples) = (0, 0);
                for col in 0..width {
                    let t_read = readout.time_s(col, row);
                    let n = steps[row * width + col].max(1);
                    let refine = fine_steps.div_ceil(n);
                    let mut t0 = t_start;
                    for j in 1..=n {
                        let t1 = step_time(t_first_s, t_end_s, j, n);
                        let read = t_read >= t0 && t_read < t1;
                        let (mut end, mut at_read) = (0.0, 0.0);
                        for s in 0..spp {
                            let sub = (row * width + col) * spp + s;
                            let old = incident[col * spp + s];
                            let new = source.incident_at_step(sub, n, j, t1);
                            let probe = |t| source.incident(sub, t);
                            let respond = |pieces: &[Segment]| {
                                (forced_response(pieces, t1, tau), if read { forced_response(pieces, t_read, tau) } else { 0.0 })
                            };
                            let ((at_end, at_t_read), step_probes) = if old.surface != new.surface && refine > 1 {
                                let (pieces, step_probes) = refined_history(old, new, t0, t1, refine, probe);
                                (respond(&pieces), step_probes)
                            } else {
                                let (segments, count) = history(old, new, t0, t1, probe);
                                (respond(&segments[..count]), if count > 1 { EDGE_BISECTIONS as u64 } else { 0 })
                            };
                            row_probes += step_probes;
                            end += at_end;
                            at_read += at_t_read;
                            incident[col * spp + s] = new;
                        }
                        if read {
                            signal[col] = (-(t_read - t0) / tau).exp() * state[col] + at_read / spp as f64;
                        }
                        state[col] = (-(t1 - t0) / tau).exp() * state[col] + end / spp as f64;
                        t0 = t1;
                    }
                    row_samples += u64::from(n) * spp as u64;
                }
                probes.fetch_add(row_probes, std::sync::atomic::Ordering::Relaxed);
                taken.fetch_add(row_samples + row_probes, std::sync::atomic::Ordering::Relaxed);
            });
        self.time_s = t_end_s;
    }
}

/// End of step `j` of `n` equal steps of [t_first_s, t_end_s]; the last one is `t_end_s` itself.
#[inline]
pub fn step_time(t_first_s: f64, t_end_s: f64, j: u32, n: u32) -> f64 {
    if j >= n {
        t_end_s
    } else {
        t_first_s + (t_end_s - t_first_s) * f64::from(j) / f64::from(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Step {
        at_s: f64,
    }

    impl IncidentSource for Step {
        fn incident(&self, _sub: usize, t_s: f64) -> Incident {
            if t_s >= self.at_s {
                Incident { radiance: 1.0, surface: 1 }
            } else {
                Incident { radiance: 0.0, surface: 0 }
            }
        }
    }

    #[test]
    fn step_response_is_one_minus_exp_even_with_coarse_steps() {
        // p jumps from 0 to 1 at t = 0.3 ms, inside a 4 ms step: the crossing is bisected.
        let tau = 0.008;
        let edge = Step { at_s: 0.0003 };
        let readout = Readout { first_row_s: 0.0, line_time_s: 0.001, pixel_time_s: 0.0 };
        let mut plane = FocalPlane::new(1, 1, tau, 0.0, vec![Incident { radiance: 0.0, surface: 0 }; 20]);
        let mut signal = vec![f64::NAN; 20];
        for k in 1..=5 {
            plane.advance((k - 1) as f64 * 0.004, k as f64 * 0.004, &[1; 20], 1, &readout, &edge, &mut signal);
        }
        for (row, s) in signal.iter().enumerate() {
            let t = row as f64 * 0.001 - edge.at_s;
            let expected = if t > 0.0 { 1.0 - (-t / tau).exp() } else { 0.0 };
            assert!((s - expected).abs() < 1e-3, "row {row}: {s} vs {expected}");
        }
        assert!(plane.edge_probes() > 0);
    }
}
