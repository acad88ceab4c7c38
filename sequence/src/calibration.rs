//! `calibration.yaml`: Kalibr camchain (`cam0`) and imu (`imu0`) fields, plus the thermal
//! camera's sensor model and radiometry and the depth sensor.
//!
//! Radiometry follows FLIR's Planck form: counts `S = R / (exp(B / T) - F) + O`, so
//! `T = B / ln(R / (S - O) + F)` recovers the equivalent blackbody temperature in kelvin.

use crate::{Error, Pose, Result};
use nalgebra::{Matrix4, Rotation3, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The FLIR-style radiometric constants fitted to the camera's band radiance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Radiometry {
    /// Planck R (counts).
    #[serde(rename = "R")]
    pub r: f64,
    /// Planck B (kelvin).
    #[serde(rename = "B")]
    pub b: f64,
    /// Planck F (dimensionless).
    #[serde(rename = "F")]
    pub f: f64,
    /// Planck O (counts).
    #[serde(rename = "O")]
    pub o: f64,
}

impl Radiometry {
    /// Equivalent blackbody temperature (K) of a count value; NaN where undefined.
    pub fn temperature_k(&self, counts: f64) -> f64 {
        self.b / (self.r / (counts - self.o) + self.f).ln()
    }

    /// Counts of a blackbody at `temperature_k`.
    pub fn counts(&self, temperature_k: f64) -> f64 {
        self.r / ((self.b / temperature_k).exp() - self.f) + self.o
    }
}

/// Thermal sensor model parameters published with the sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalCalibration {
    /// Microbolometer thermal time constant, s.
    pub tau_s: f64,
    /// Row-to-row readout delay, s (0 = global shutter).
    pub line_time_s: f64,
    /// Column-to-column readout delay, s.
    pub pixel_time_s: f64,
    /// Frame rate, Hz.
    pub frame_rate_hz: f64,
    /// ADC bits (counts in 0..2^bits).
    pub adc_bits: u32,
    /// Counts per unit band radiance (counts per W·m⁻²·sr⁻¹).
    pub counts_per_radiance: f64,
    /// Counts at zero radiance.
    pub counts_offset: f64,
    /// FLIR-style constants.
    pub radiometry: Radiometry,
    /// Noise-equivalent temperature difference at 300 K, K.
    pub netd_k: f64,
    /// Spectral band, µm (lower, upper).
    pub band_um: [f64; 2],
}

/// Kalibr `cam0` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraCalibration {
    /// Always `pinhole`.
    pub camera_model: String,
    /// fx, fy, cx, cy in pixels.
    pub intrinsics: [f64; 4],
    /// Always `radtan`.
    pub distortion_model: String,
    /// k1, k2, p1, p2.
    pub distortion_coeffs: [f64; 4],
    /// width, height.
    pub resolution: [usize; 2],
    /// Row-major 4×4 transform mapping IMU-frame points into the camera frame.
    #[serde(rename = "T_cam_imu")]
    pub t_cam_imu: [[f64; 4]; 4],
    /// Kalibr time shift: t_imu = t_cam + shift, s.
    pub timeshift_cam_imu: f64,
    /// Image topic in the bag.
    pub rostopic: String,
    /// Thermal sensor model.
    pub thermal: ThermalCalibration,
}

impl CameraCalibration {
    /// `camera_from_imu` as an isometry.
    pub fn camera_from_imu(&self) -> Pose {
        matrix_to_pose(&self.t_cam_imu)
    }
}

/// Kalibr `imu0` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuCalibration {
    /// Accelerometer white noise density, m/s²/√Hz.
    pub accelerometer_noise_density: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accelerometer_random_walk: f64,
    /// Gyroscope white noise density, rad/s/√Hz.
    pub gyroscope_noise_density: f64,
    /// Gyroscope bias random walk, rad/s²/√Hz.
    pub gyroscope_random_walk: f64,
    /// Sample rate, Hz.
    pub update_rate: f64,
    /// IMU topic in the bag.
    pub rostopic: String,
}

/// Depth sensor registered to cam0 (same intrinsics and frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DepthCalibration {
    /// PNG units per metre.
    pub units_per_m: f64,
    /// Minimum valid range, m.
    pub min_range_m: f64,
    /// Maximum valid range, m.
    pub max_range_m: f64,
    /// Noise σ(z) = a + b·z²: a in m.
    pub noise_a_m: f64,
    /// Noise σ(z) = a + b·z²: b in 1/m.
    pub noise_b_per_m: f64,
    /// Depth image topic in the bag.
    pub rostopic: String,
}

/// Everything in `calibration.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// The thermal camera.
    pub cam0: CameraCalibration,
    /// The IMU, if simulated/recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imu0: Option<ImuCalibration>,
    /// The depth sensor, if present.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth0: Option<DepthCalibration>,
}

impl Calibration {
    /// Writes the YAML file.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_yaml_ng::to_string(self).map_err(|e| Error::parse(path, 0, e.to_string()))?;
        let text = format!("# isotherm calibration: Kalibr camchain/imu fields plus the thermal sensor model\n{text}");
        crate::atomic::write_file(path, text.as_bytes())
    }

    /// Reads the YAML file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        serde_yaml_ng::from_str(&text).map_err(|e| {
            let line = e.location().map_or(0, |l| l.line());
            Error::parse(path, line, e.to_string())
        })
    }
}

/// Converts an isometry to a row-major 4×4 matrix.
pub fn pose_to_matrix(pose: &Pose) -> [[f64; 4]; 4] {
    let m = pose.to_homogeneous();
    let mut out = [[0.0; 4]; 4];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    out
}

/// Converts a row-major 4×4 matrix to an isometry (rotation re-orthonormalised).
pub fn matrix_to_pose(m: &[[f64; 4]; 4]) -> Pose {
    let mat = Matrix4::from_fn(|r, c| m[r][c]);
    // Start the orthonormalisation from the trace-method quaternion: `from_matrix` alone starts
    // from the identity and can converge to a wrong rotation for large angles.
    let block = mat.fixed_view::<3, 3>(0, 0).into_owned();
    let guess = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(block)).to_rotation_matrix();
    let rotation = Rotation3::from_matrix_eps(&block, 1e-12, 100, guess);
    Pose::from_parts(Translation3::new(mat[(0, 3)], mat[(1, 3)], mat[(2, 3)]), UnitQuaternion::from_rotation_matrix(&rotation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radiometry_inverts() {
        let r = Radiometry { r: 400_000.0, b: 1428.0, f: 1.0, o: -100.0 };
        let pose = Pose::from_parts(Translation3::new(0.1, 0.2, 0.3), UnitQuaternion::from_euler_angles(3.0, -0.4, 2.9));
        assert!(matrix_to_pose(&pose_to_matrix(&pose)).rotation.angle_to(&pose.rotation) < 1e-12);
        for t in [260.0, 300.0, 330.0] {
            assert!((r.temperature_k(r.counts(t)) - t).abs() < 1e-9);
        }
    }
}
