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
//! image motion per frame interval (ESIM-style): enough samples that no point moves more than
//! `max_motion_px_per_sample` between two renders.

use crate::error::{Result, SimError};
use crate::rolling_shutter::Readout;
use crate::trajectory::Trajectory;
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
    /// Largest image motion between two renders, px (1.0: doubling the renders changes the
    /// quickstart by 2.4 mK RMS, below NETD/10; see tests/sensor_physics.rs).
    #[serde(default = "default_motion")]
    pub max_motion_px_per_sample: f64,
    /// Fewest renders per frame interval.
    #[serde(default = "default_min_samples")]
    pub min_samples_per_frame: usize,
    /// Most renders per frame interval.
    #[serde(default = "default_max_samples")]
    pub max_samples_per_frame: usize,
}

fn default_tau() -> f64 {
    0.008
}
fn default_line_time() -> f64 {
    27.8e-6
}
fn default_motion() -> f64 {
    1.0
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
}

impl FocalPlane {
    /// Steady state on the incident sub-samples `initial` (pixel-major) at `time_s`.
    pub fn new(width: usize, samples_per_pixel: usize, tau_s: f64, time_s: f64, initial: Vec<Incident>) -> Self {
        let state =
            initial.chunks(samples_per_pixel).map(|c| c.iter().map(|i| i.radiance).sum::<f64>() / samples_per_pixel as f64).collect();
        Self { width, samples_per_pixel, tau_s, time_s, state, incident: initial, edge_probes: Default::default() }
    }

    /// Current time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Extra samples spent locating edge crossings so far.
    pub fn edge_probes(&self) -> u64 {
        self.edge_probes.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Advances to `t_next_s`, sampling `source`. Pixels whose readout time lies in
    /// [now, t_next) are written to `signal`.
    pub fn step(&mut self, t_next_s: f64, readout: &Readout, source: &impl IncidentSource, signal: &mut [f64]) {
        let (t0, tau, width, spp) = (self.time_s, self.tau_s, self.width, self.samples_per_pixel);
        let decay_step = (-(t_next_s - t0) / tau).exp();
        let probes = &self.edge_probes;
        self.state
            .par_chunks_mut(width)
            .zip(self.incident.par_chunks_mut(width * spp))
            .zip(signal.par_chunks_mut(width))
            .enumerate()
            .for_each(|(row, ((state, incident), signal))| {
                let mut row_probes = 0;
                for col in 0..width {
                    let t_read = readout.time_s(col, row);
                    let read = t_read >= t0 && t_read < t_next_s;
                    let (mut end, mut at_read) = (0.0, 0.0);
                    for s in 0..spp {
                        let sub = (row * width + col) * spp + s;
                        let old = incident[col * spp + s];
                        let new = source.incident(sub, t_next_s);
                        let (segments, n) = history(old, new, t0, t_next_s, |t| source.incident(sub, t));
                        if n > 1 {
                            row_probes += EDGE_BISECTIONS as u64;
                        }
                        end += forced_response(&segments[..n], t_next_s, tau);
                        if read {
                            at_read += forced_response(&segments[..n], t_read, tau);
                        }
                        incident[col * spp + s] = new;
                    }
                    if read {
                        signal[col] = (-(t_read - t0) / tau).exp() * state[col] + at_read / spp as f64;
                    }
                    state[col] = decay_step * state[col] + end / spp as f64;
                }
                probes.fetch_add(row_probes, std::sync::atomic::Ordering::Relaxed);
            });
        self.time_s = t_next_s;
    }
}

/// Renders per frame interval: enough that image motion per render stays under the limit.
pub fn samples_for_interval(
    config: &MicrobolometerConfig,
    trajectory: &Trajectory,
    t0_s: f64,
    t1_s: f64,
    focal_px: f64,
    half_diagonal_px: f64,
    min_depth_m: f64,
) -> usize {
    let mut max_rate_px_s: f64 = 0.0;
    for k in 0..=4 {
        let s = trajectory.sample(t0_s + (t1_s - t0_s) * k as f64 / 4.0);
        let corner = 1.0 + (half_diagonal_px / focal_px).powi(2);
        let rotation = focal_px * corner * s.angular_velocity_in_camera_rad_s.norm();
        let translation = focal_px * corner.sqrt() * s.velocity_in_world_m_s.norm() / min_depth_m.max(0.05);
        max_rate_px_s = max_rate_px_s.max(rotation + translation);
    }
    let needed = (max_rate_px_s * (t1_s - t0_s) / config.max_motion_px_per_sample).ceil() as usize;
    needed.clamp(config.min_samples_per_frame, config.max_samples_per_frame)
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
            plane.step(k as f64 * 0.004, &readout, &edge, &mut signal);
        }
        for (row, s) in signal.iter().enumerate() {
            let t = row as f64 * 0.001 - edge.at_s;
            let expected = if t > 0.0 { 1.0 - (-t / tau).exp() } else { 0.0 };
            assert!((s - expected).abs() < 1e-3, "row {row}: {s} vs {expected}");
        }
        assert!(plane.edge_probes() > 0);
    }
}
