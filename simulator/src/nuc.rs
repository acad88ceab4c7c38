//! Focal-plane temperature and shutter correction (NUC/FFC).
//!
//! The focal-plane (sensor) temperature warms up exponentially after power-on and wanders as a
//! random walk: T(t) = T₀ + ΔT_warm·(1 − e^{−t/τ_warm}) + W(t), with W a Wiener process sampled
//! every 0.1 s (keyed increments) and linearly interpolated. A correction starts at a frame
//! when the interval since the last one elapsed or |T − T_last| exceeds the threshold (Lepton
//! defaults: 180 s or 1.5 K). During it (default 0.5 s) the shutter covers the array (the
//! pixels see the shutter at the sensor temperature) and the camera repeats its last frame.

use crate::error::{Result, SimError};
use crate::rng::{RandomStream, Stream};
use serde::{Deserialize, Serialize};

/// `[camera.sensor_temperature]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorTemperatureConfig {
    /// Temperature at t = 0, K.
    #[serde(default = "d_start")]
    pub start_k: f64,
    /// Total warm-up rise, K.
    #[serde(default = "d_warm")]
    pub warmup_k: f64,
    /// Warm-up time constant, s.
    #[serde(default = "d_warm_tau")]
    pub warmup_time_constant_s: f64,
    /// Random walk strength, K/√s.
    #[serde(default = "d_walk")]
    pub random_walk_k_per_sqrt_s: f64,
}

fn d_start() -> f64 {
    303.0
}
fn d_warm() -> f64 {
    4.0
}
fn d_warm_tau() -> f64 {
    240.0
}
fn d_walk() -> f64 {
    0.01
}

impl Default for SensorTemperatureConfig {
    fn default() -> Self {
        Self { start_k: d_start(), warmup_k: d_warm(), warmup_time_constant_s: d_warm_tau(), random_walk_k_per_sqrt_s: d_walk() }
    }
}

/// `[camera.nuc]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NucConfig {
    /// Whether corrections happen at all.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Periodic interval, s (0 = none).
    #[serde(default = "d_interval")]
    pub interval_s: f64,
    /// Drift threshold, K (0 = none).
    #[serde(default = "d_threshold")]
    pub drift_threshold_k: f64,
    /// Frozen time, s.
    #[serde(default = "d_freeze")]
    pub freeze_s: f64,
}

fn yes() -> bool {
    true
}
fn d_interval() -> f64 {
    180.0
}
fn d_threshold() -> f64 {
    1.5
}
fn d_freeze() -> f64 {
    0.5
}

impl Default for NucConfig {
    fn default() -> Self {
        Self { enabled: true, interval_s: d_interval(), drift_threshold_k: d_threshold(), freeze_s: d_freeze() }
    }
}

const WALK_STEP_S: f64 = 0.1;

/// The focal-plane temperature over the whole sequence.
pub struct SensorTemperature {
    config: SensorTemperatureConfig,
    walk: Vec<f64>,
}

impl SensorTemperature {
    /// Draws the walk up to `duration_s`.
    pub fn new(config: &SensorTemperatureConfig, duration_s: f64, seed: u64) -> Result<Self> {
        if !(config.start_k > 150.0 && config.start_k < 400.0) {
            return Err(SimError::config("camera.sensor_temperature.start_k", "must be in (150, 400) K"));
        }
        if !(config.warmup_time_constant_s > 0.0 && config.random_walk_k_per_sqrt_s >= 0.0) {
            return Err(SimError::config("camera.sensor_temperature.warmup_time_constant_s", "must be positive (and the walk >= 0)"));
        }
        let stream = RandomStream::new(seed, Stream::SensorTemperature);
        let n = (duration_s / WALK_STEP_S).ceil() as usize + 2;
        let step = config.random_walk_k_per_sqrt_s * WALK_STEP_S.sqrt();
        let mut walk = Vec::with_capacity(n);
        let mut w = 0.0;
        for i in 0..n {
            walk.push(w);
            w += step * stream.normal(i as u64);
        }
        Ok(Self { config: config.clone(), walk })
    }

    /// Temperature at `t_s`, K.
    pub fn at(&self, t_s: f64) -> f64 {
        let x = (t_s.max(0.0) / WALK_STEP_S).min((self.walk.len() - 2) as f64);
        let i = x as usize;
        let w = self.walk[i] + (self.walk[i + 1] - self.walk[i]) * (x - i as f64);
        self.config.start_k + self.config.warmup_k * (1.0 - (-t_s / self.config.warmup_time_constant_s).exp()) + w
    }
}

/// One shutter correction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NucEvent {
    /// Correction number (0 is the implicit one before the sequence).
    pub index: u64,
    /// Shutter closes, s.
    pub start_s: f64,
    /// Shutter opens, s.
    pub end_s: f64,
    /// Sensor temperature at the correction, K.
    pub sensor_k: f64,
}

impl NucEvent {
    /// Whether the shutter covers the array at `t_s`.
    pub fn covers(&self, t_s: f64) -> bool {
        t_s >= self.start_s && t_s < self.end_s
    }
}

/// Decides corrections frame by frame.
pub struct NucController {
    config: NucConfig,
    /// The correction now in force.
    pub current: NucEvent,
    /// How many corrections happened during the sequence.
    pub count: usize,
}

impl NucController {
    /// Starts with correction 0 at t = 0 (not frozen).
    pub fn new(config: &NucConfig, sensor: &SensorTemperature) -> Result<Self> {
        if !(config.interval_s >= 0.0 && config.drift_threshold_k >= 0.0 && config.freeze_s >= 0.0) {
            return Err(SimError::config("camera.nuc.interval_s", "interval, threshold and freeze time must be >= 0"));
        }
        Ok(Self {
            config: config.clone(),
            current: NucEvent { index: 0, start_s: f64::NEG_INFINITY, end_s: 0.0, sensor_k: sensor.at(0.0) },
            count: 0,
        })
    }

    /// Called at each frame start; returns true if the frame is frozen.
    pub fn update(&mut self, t_s: f64, sensor: &SensorTemperature) -> bool {
        if !self.config.enabled {
            return false;
        }
        if t_s < self.current.end_s {
            return true;
        }
        let since = t_s - self.current.end_s;
        let periodic = self.config.interval_s > 0.0 && since >= self.config.interval_s;
        let drifted = self.config.drift_threshold_k > 0.0 && (sensor.at(t_s) - self.current.sensor_k).abs() > self.config.drift_threshold_k;
        if (periodic || drifted) && self.config.freeze_s > 0.0 {
            let end_s = t_s + self.config.freeze_s;
            self.current = NucEvent { index: self.current.index + 1, start_s: t_s, end_s, sensor_k: sensor.at(end_s) };
            self.count += 1;
            return true;
        }
        false
    }

    /// Whether the shutter covers the array at `t_s`.
    pub fn shutter_closed(&self, t_s: f64) -> bool {
        self.current.covers(t_s)
    }

    /// Focal-plane drift since the correction in force, K.
    pub fn drift_k(&self, t_s: f64, sensor: &SensorTemperature) -> f64 {
        sensor.at(t_s) - self.current.sensor_k
    }
}
