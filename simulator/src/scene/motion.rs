//! Rigid motion of scene objects (a person walking through the view, a door swinging on a
//! track): a sinusoidal translation `d(t) = amplitude · sin(2π·t/period + phase)` of the whole
//! object, orientation fixed. Back-and-forth motion keeps a moving object in the scene for any
//! sequence length, and its velocity `d'(t)` is smooth, so a microbolometer sees a moving
//! warm edge exactly as it sees a camera-motion edge.
//!
//! Moving objects are kept out of the static bounding-volume hierarchy: a ray at time t is
//! shifted into the object's rest frame (origin − d(t), same direction), intersected with the
//! object's few primitives there, and the hit distance and normal carry over unchanged, since
//! the motion is a pure translation.

use crate::error::{Result, SimError};
use nalgebra::{Isometry3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

/// `motion = { amplitude_m = [x, y, z], period_s = …, phase_deg = … }` of an object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionConfig {
    /// Peak displacement from the object's `position_m` along world x, y, z, m.
    pub amplitude_m: [f64; 3],
    /// Period of the back-and-forth motion, s.
    pub period_s: f64,
    /// Phase at t = 0, degrees (0: at rest position, moving towards +amplitude).
    #[serde(default)]
    pub phase_deg: f64,
}

impl MotionConfig {
    /// Range checks; `key` names the object in errors.
    pub fn validate(&self, key: &str) -> Result<()> {
        if !(self.period_s > 0.0 && self.period_s.is_finite()) {
            return Err(SimError::config(format!("{key}.motion.period_s"), format!("must be positive, found {}", self.period_s)));
        }
        if !self.amplitude_m.iter().chain([&self.phase_deg]).all(|v| v.is_finite()) {
            return Err(SimError::config(format!("{key}.motion.amplitude_m"), "amplitude and phase must be finite numbers"));
        }
        Ok(())
    }

    fn angle(&self, t_s: f64) -> f64 {
        std::f64::consts::TAU * t_s / self.period_s + self.phase_deg.to_radians()
    }

    /// Displacement from the rest position at time `t_s`, m.
    pub fn displacement_m(&self, t_s: f64) -> Vector3<f64> {
        Vector3::from(self.amplitude_m) * self.angle(t_s).sin()
    }

    /// Velocity at time `t_s`, m/s.
    pub fn velocity_m_s(&self, t_s: f64) -> Vector3<f64> {
        Vector3::from(self.amplitude_m) * (self.angle(t_s).cos() * std::f64::consts::TAU / self.period_s)
    }

    /// world_from_object at `t_s`, given the rest pose.
    pub fn world_from_object(&self, rest: &Isometry3<f64>, t_s: f64) -> Isometry3<f64> {
        Translation3::from(self.displacement_m(t_s)) * rest
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_is_the_derivative_of_displacement() {
        let m = MotionConfig { amplitude_m: [0.9, -0.2, 0.05], period_s: 6.0, phase_deg: 30.0 };
        for t in [0.0, 0.7, 2.9, 5.5] {
            let h = 1e-6;
            let fd = (m.displacement_m(t + h) - m.displacement_m(t - h)) / (2.0 * h);
            assert!((fd - m.velocity_m_s(t)).norm() < 1e-8, "t = {t}");
        }
        // Half a period later the object is mirrored through its rest position.
        assert!((m.displacement_m(1.0) + m.displacement_m(4.0)).norm() < 1e-12);
        let rest = MotionConfig { amplitude_m: [1.0, 0.0, 0.0], period_s: 4.0, phase_deg: 0.0 };
        assert!((rest.displacement_m(1.0) - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!(MotionConfig { period_s: 0.0, ..m }.validate("object[3]").unwrap_err().to_string().contains("object[3].motion.period_s"));
    }
}
