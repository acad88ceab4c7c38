//! The microbolometer's first-order thermal response (TRGS-SLAM §2, the m̃ equation):
//! m(t) = (1/τ)∫₋∞ᵗ exp((s − t)/τ)·p(s) ds, read out at each pixel's own rolling-shutter time.
//!
//! The incident radiance p(s) is rendered (global shutter) at sample times s_j; between samples
//! it is taken as linear, for which the filter has the exact update over a step h = s₁ − s₀:
//! m(s₀ + u) = e^{−u/τ}·m₀ + (1 − e^{−u/τ})·p₀ + (p₁ − p₀)/h·(u − τ(1 − e^{−u/τ})).
//! Each pixel is read at its readout time inside a step with the same formula (0 ≤ u ≤ h), so
//! the rolling shutter and the blur are exact for piecewise-linear p. Before t = 0 the camera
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
    /// Largest image motion between two renders, px.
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
    0.5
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

/// The per-pixel filter state of the focal plane.
pub struct FocalPlane {
    width: usize,
    tau_s: f64,
    time_s: f64,
    state: Vec<f64>,
    incident: Vec<f64>,
}

impl FocalPlane {
    /// Steady state on the incident radiance `initial` at `time_s`.
    pub fn new(width: usize, tau_s: f64, time_s: f64, initial: Vec<f64>) -> Self {
        Self { width, tau_s, time_s, state: initial.clone(), incident: initial }
    }

    /// Current time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Advances to `t_next_s`; `render_row(row, out)` writes the incident radiance of a row at
    /// `t_next_s`. Pixels whose readout time lies in [now, t_next) are written to `signal`.
    pub fn step<F>(&mut self, t_next_s: f64, readout: &Readout, render_row: &F, signal: &mut [f64])
    where
        F: Fn(usize, &mut [f64]) + Sync,
    {
        let (t0, tau, width) = (self.time_s, self.tau_s, self.width);
        let h = t_next_s - t0;
        self.state.par_chunks_mut(width).zip(self.incident.par_chunks_mut(width)).zip(signal.par_chunks_mut(width)).enumerate().for_each(
            |(row, ((state, incident), signal))| {
                let mut next = vec![0.0; width];
                render_row(row, &mut next);
                for col in 0..width {
                    let t_read = readout.time_s(col, row);
                    if t_read >= t0 && t_read < t_next_s {
                        signal[col] = filtered(state[col], incident[col], next[col], t_read - t0, h, tau);
                    }
                    state[col] = filtered(state[col], incident[col], next[col], h, h, tau);
                    incident[col] = next[col];
                }
            },
        );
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

    #[test]
    fn step_response_is_one_minus_exp() {
        // p jumps from 0 to 1 at t = 0 (first sample interval made tiny so the ramp is a step).
        let tau = 0.008;
        let readout = Readout { first_row_s: 0.0, line_time_s: 0.001, pixel_time_s: 0.0 };
        let mut plane = FocalPlane::new(1, tau, -1e-7, vec![0.0; 20]);
        let mut signal = vec![f64::NAN; 20];
        let on = |_row: usize, out: &mut [f64]| out[0] = 1.0;
        plane.step(0.0, &readout, &on, &mut signal);
        let mut t = 0.0;
        while t < 0.0195 {
            plane.step(t + 0.0005, &readout, &on, &mut signal);
            t += 0.0005;
        }
        for (row, s) in signal.iter().enumerate() {
            let t = row as f64 * 0.001;
            let expected = 1.0 - (-t / tau).exp();
            assert!((s - expected).abs() < 0.01 * expected.max(0.05), "row {row}: {s} vs {expected}");
        }
    }
}
