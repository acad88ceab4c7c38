//! The two-stage IMU loss of TRGS-SLAM (§3) as tracking and mapping use it:
//!
//! ℓ_IMU = λ_g·mean_s |r_g,s|² + λ_a·mean_s |r_a,s|²,
//!
//! with the normalised residuals of [`crate::trajectory::imu_residual`] (gyroscope only before
//! the IMU initialisation: λ_a = 0; both after). Mapping takes its gradient w.r.t. every control
//! point and the biases; tracking its Gauss–Newton normal equations w.r.t. the rigid correction
//! (ε, δ) of the control points from `first_free` on (R_k ← R_k·Exp(ε), p_k ← p_k + δ).
//! Samples whose time falls outside the spline are skipped.

use crate::microbolometer::ControlPointGradients;
use crate::trajectory::{imu_residual, ImuBiases, ImuExtrinsics, ImuNoise, ImuState, UniformPoseSpline};
use isotherm_sequence::ImuSample;
use nalgebra::{Matrix6, Vector3, Vector6};

/// What the IMU loss needs.
#[derive(Debug, Clone, Copy)]
pub struct ImuContext<'a> {
    /// The samples of the optimised time span.
    pub samples: &'a [ImuSample],
    /// Biases in force.
    pub biases: ImuBiases,
    /// Scale and gravity.
    pub state: ImuState,
    /// Camera–IMU extrinsics and time shift.
    pub extrinsics: &'a ImuExtrinsics,
    /// Noise of one sample.
    pub noise: &'a ImuNoise,
    /// λ_g.
    pub gyro_weight: f64,
    /// λ_a (0 before the IMU initialisation).
    pub accel_weight: f64,
}

/// Gradients of the IMU loss.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuGradients {
    /// ℓ_IMU.
    pub loss: f64,
    /// ∂ℓ/∂ gyroscope bias.
    pub gyro_bias: Vector3<f64>,
    /// ∂ℓ/∂ accelerometer bias.
    pub accel_bias: Vector3<f64>,
    /// ∂ℓ/∂ the 2-dof gravity-direction perturbation (`GravityDirection::perturbed`).
    pub gravity: [f64; 2],
    /// Samples used.
    pub samples: usize,
}

impl ImuContext<'_> {
    fn inside(&self, spline: &UniformPoseSpline, s: &ImuSample) -> bool {
        let t = s.timestamp_ns - isotherm_sequence::seconds_to_ns(self.extrinsics.timeshift_cam_imu_s);
        t >= spline.start_ns() && t <= spline.end_ns()
    }

    fn used<'s>(&'s self, spline: &'s UniformPoseSpline) -> impl Iterator<Item = &'s ImuSample> + 's {
        self.samples.iter().filter(move |s| self.inside(spline, s))
    }

    /// Adds ∂ℓ/∂ control points into `out`; returns the loss and the bias gradients.
    pub fn accumulate_gradients(&self, spline: &UniformPoseSpline, out: &mut ControlPointGradients) -> ImuGradients {
        let n = self.used(spline).count();
        let mut g = ImuGradients { loss: 0.0, gyro_bias: Vector3::zeros(), accel_bias: Vector3::zeros(), gravity: [0.0; 2], samples: n };
        if n == 0 {
            return g;
        }
        let (wg, wa) = (self.gyro_weight / n as f64, self.accel_weight / n as f64);
        for sample in self.used(spline) {
            let Ok(r) = imu_residual(spline, sample, &self.biases, &self.state, self.extrinsics, self.noise) else { continue };
            g.loss += wg * r.gyro.norm_squared() + wa * r.accel.norm_squared();
            let (dg, da) = (r.gyro * (2.0 * wg), r.accel * (2.0 * wa));
            for k in 0..r.gyro_wrt_rotation.len() {
                let i = r.first_control_point + k;
                if let (Some(rot), Some(pos)) = (out.rotation.get_mut(i), out.position_m.get_mut(i)) {
                    *rot += r.gyro_wrt_rotation[k].transpose() * dg;
                    if wa > 0.0 {
                        *rot += r.accel_wrt_rotation[k].transpose() * da;
                        *pos += r.accel_wrt_position[k].transpose() * da;
                    }
                }
            }
            g.gyro_bias += r.gyro_wrt_gyro_bias.transpose() * dg;
            if wa > 0.0 {
                g.accel_bias += r.accel_wrt_accel_bias.transpose() * da;
                let dgrav = r.accel_wrt_gravity.transpose() * da;
                g.gravity[0] += dgrav[0];
                g.gravity[1] += dgrav[1];
            }
        }
        g
    }

    /// Adds the Gauss–Newton terms of ½·ℓ w.r.t. the rigid correction (ε, δ) of the control
    /// points from `first_free` on into `h` and `b` (h·Δ = −b).
    pub fn add_rigid_normal_equations(&self, spline: &UniformPoseSpline, first_free: usize, h: &mut Matrix6<f64>, b: &mut Vector6<f64>) {
        let n = self.used(spline).count();
        if n == 0 {
            return;
        }
        let (wg, wa) = (self.gyro_weight / n as f64, self.accel_weight / n as f64);
        for sample in self.used(spline) {
            let Ok(r) = imu_residual(spline, sample, &self.biases, &self.state, self.extrinsics, self.noise) else { continue };
            let mut jg = nalgebra::Matrix3x6::<f64>::zeros();
            let mut ja = nalgebra::Matrix3x6::<f64>::zeros();
            for k in 0..r.gyro_wrt_rotation.len() {
                if r.first_control_point + k >= first_free {
                    let mut block = jg.fixed_view_mut::<3, 3>(0, 0);
                    block += r.gyro_wrt_rotation[k];
                    let mut block = ja.fixed_view_mut::<3, 3>(0, 0);
                    block += r.accel_wrt_rotation[k];
                    let mut block = ja.fixed_view_mut::<3, 3>(0, 3);
                    block += r.accel_wrt_position[k];
                }
            }
            *h += jg.transpose() * jg * wg;
            *b += jg.transpose() * r.gyro * wg;
            if wa > 0.0 {
                *h += ja.transpose() * ja * wa;
                *b += ja.transpose() * r.accel * wa;
            }
        }
    }
}
