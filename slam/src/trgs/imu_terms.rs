//! The two-stage IMU loss of TRGS-SLAM (§3) as tracking and mapping use it, in one of two
//! forms ([`ImuLossForm`]) over the normalised residuals r = e/σ of
//! [`crate::trajectory::imu_residual`] (e the error in m/s² or rad/s, σ the per-sample noise):
//!
//! - squared: ℓ_IMU = λ_g·mean_s |r_g,s|² + λ_a·mean_s |r_a,s|²;
//! - norm (the official code's `get_loss`): ℓ_IMU = λ_g·mean_s |e_g,s| + λ_a·mean_s |e_a,s|,
//!   the mean of the errors' norms in their units, whose gradient has a bounded size. Tracking's
//!   Gauss–Newton takes it by iteratively reweighted least squares: at the current residual r₀,
//!   λσ|r| is majorised by λσ·(|r|² + |r₀|²)/(2|r₀|), i.e. the squared form with the weight
//!   λσ/(2·max(|r₀|, r_min)).
//!
//! Gyroscope only before the IMU initialisation (λ_a = 0); both after. Mapping takes its
//! gradient w.r.t. every control point and the biases; tracking its Gauss–Newton normal
//! equations w.r.t. the rigid correction (ε, δ) of the control points from `first_free` on
//! (R_k ← R_k·Exp(ε), p_k ← p_k + δ).
//! Samples whose time falls outside the spline are skipped.

use crate::microbolometer::ControlPointGradients;
use crate::trajectory::{imu_residual, ImuBiases, ImuExtrinsics, ImuNoise, ImuState, UniformPoseSpline};
use isotherm_sequence::ImuSample;
use nalgebra::{Matrix6, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// The form of the IMU loss (module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ImuLossForm {
    /// Mean of squared normalised residuals.
    Squared,
    /// Mean of the errors' norms in m/s² and rad/s (the official code; the default).
    #[default]
    Norm,
}

/// Normalised residual norm below which the reweighted least squares of the norm form stops
/// raising its weight (a tenth of the noise σ): |r| → 0 would make the weight unbounded.
const NORM_FORM_MIN_RESIDUAL: f64 = 0.1;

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
    /// Squared normalised residuals or the errors' norms.
    pub form: ImuLossForm,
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
            let (dg, da) = match self.form {
                ImuLossForm::Squared => {
                    g.loss += wg * r.gyro.norm_squared() + wa * r.accel.norm_squared();
                    (r.gyro * (2.0 * wg), r.accel * (2.0 * wa))
                }
                ImuLossForm::Norm => {
                    let (sg, sa) = (self.noise.gyro_sigma_rad_s, self.noise.accel_sigma_m_s2);
                    g.loss += wg * sg * r.gyro.norm() + wa * sa * r.accel.norm();
                    // ∂(λσ|r|)/∂r = λσ·r/|r| (0 at r = 0).
                    let unit = |v: &Vector3<f64>| if v.norm() > 0.0 { v / v.norm() } else { Vector3::zeros() };
                    (unit(&r.gyro) * (wg * sg), unit(&r.accel) * (wa * sa))
                }
            };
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
            let (qg, qa) = match self.form {
                ImuLossForm::Squared => (wg, wa),
                ImuLossForm::Norm => (
                    wg * self.noise.gyro_sigma_rad_s / (2.0 * r.gyro.norm().max(NORM_FORM_MIN_RESIDUAL)),
                    wa * self.noise.accel_sigma_m_s2 / (2.0 * r.accel.norm().max(NORM_FORM_MIN_RESIDUAL)),
                ),
            };
            *h += jg.transpose() * jg * qg;
            *b += jg.transpose() * r.gyro * qg;
            if wa > 0.0 {
                *h += ja.transpose() * ja * qa;
                *b += ja.transpose() * r.accel * qa;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{so3, ControlPoint, GravityDirection};
    use isotherm_sequence::Pose;
    use nalgebra::{Rotation3, Translation3, UnitQuaternion};

    /// A wiggling spline, samples that disagree with it (a biased, noisy IMU), and the context.
    fn setup() -> (UniformPoseSpline, Vec<ImuSample>, ImuExtrinsics, ImuNoise) {
        let points = (0..12)
            .map(|k| {
                let t = k as f64 * 0.05;
                ControlPoint {
                    rotation: Rotation3::from_matrix_unchecked(
                        so3::exp(&Vector3::new(0.3 * t.sin(), 0.2 * t, -0.4 * (2.0 * t).cos())).into_inner(),
                    ),
                    position_m: Vector3::new(0.5 * t, 0.1 * (7.0 * t).sin(), 0.05 * (11.0 * t).cos()),
                }
            })
            .collect();
        let spline = UniformPoseSpline::new(0, 50_000_000, points).unwrap();
        let samples = (0..80)
            .map(|k| ImuSample {
                timestamp_ns: 120_000_000 + k * 4_000_000,
                gyro_rad_s: Vector3::new(0.1 * (k as f64).sin(), -0.2, 0.05 * k as f64 / 80.0),
                accel_m_s2: Vector3::new(0.3, 9.6 + 0.2 * (k as f64 * 0.3).cos(), -0.4),
            })
            .collect();
        let extrinsics = ImuExtrinsics {
            camera_from_imu: Pose::from_parts(
                Translation3::new(0.01, -0.02, 0.015),
                UnitQuaternion::from_scaled_axis(Vector3::new(0.2, -1.4, 0.1)),
            ),
            timeshift_cam_imu_s: 1e-3,
        };
        let noise = ImuNoise { gyro_sigma_rad_s: 0.048, accel_sigma_m_s2: 0.34, gyro_random_walk: 2e-4, accel_random_walk: 4e-3 };
        (spline, samples, extrinsics, noise)
    }

    fn context<'a>(samples: &'a [ImuSample], e: &'a ImuExtrinsics, n: &'a ImuNoise, form: ImuLossForm) -> ImuContext<'a> {
        ImuContext {
            samples,
            biases: ImuBiases { gyro_rad_s: Vector3::new(0.01, -0.02, 0.005), accel_m_s2: Vector3::new(0.05, 0.1, -0.08) },
            state: ImuState { scale: 1.0, gravity: GravityDirection::down() },
            extrinsics: e,
            noise: n,
            gyro_weight: 1e-2,
            accel_weight: 1e-4,
            form,
        }
    }

    fn loss(c: &ImuContext, spline: &UniformPoseSpline) -> f64 {
        c.accumulate_gradients(spline, &mut ControlPointGradients::zeros(spline.control_points().len())).loss
    }

    #[test]
    fn gradients_of_both_forms_match_central_differences() {
        let (spline, samples, e, n) = setup();
        for form in [ImuLossForm::Squared, ImuLossForm::Norm] {
            let c = context(&samples, &e, &n, form);
            let mut analytic = ControlPointGradients::zeros(spline.control_points().len());
            let g = c.accumulate_gradients(&spline, &mut analytic);
            let h = 1e-6;
            let mut worst: f64 = 0.0;
            for k in 0..spline.control_points().len() {
                for a in 0..6 {
                    let mut d = [Vector3::zeros(), Vector3::zeros()];
                    d[a / 3][a % 3] = h;
                    let at = |sign: f64| {
                        let mut s = spline.clone();
                        let cp = &mut s.control_points_mut()[k];
                        *cp = cp.perturbed(&(d[0] * sign), &(d[1] * sign));
                        loss(&c, &s)
                    };
                    let numeric = (at(1.0) - at(-1.0)) / (2.0 * h);
                    let exact = if a < 3 { analytic.rotation[k][a] } else { analytic.position_m[k][a - 3] };
                    worst = worst.max((numeric - exact).abs() / (exact.abs() + 1e-3 * g.loss.max(1e-12)));
                }
            }
            for a in 0..6 {
                let at = |sign: f64| {
                    let mut c = c;
                    let delta = Vector3::from_fn(|i, _| if i == a % 3 { sign * 1e-6 } else { 0.0 });
                    if a < 3 {
                        c.biases.gyro_rad_s += delta;
                    } else {
                        c.biases.accel_m_s2 += delta;
                    }
                    loss(&c, &spline)
                };
                let numeric = (at(1.0) - at(-1.0)) / 2e-6;
                let exact = if a < 3 { g.gyro_bias[a] } else { g.accel_bias[a - 3] };
                worst = worst.max((numeric - exact).abs() / (exact.abs() + 1e-3 * g.loss));
            }
            eprintln!("{form:?}: loss {:.4e}, worst relative gradient error {worst:.2e}", g.loss);
            assert!(g.loss > 0.0 && worst < 1e-4, "{form:?}: {worst}");
        }
    }

    #[test]
    fn gauss_newton_terms_are_half_the_gradient_and_the_norm_form_is_the_official_loss() {
        let (spline, samples, e, n) = setup();
        for form in [ImuLossForm::Squared, ImuLossForm::Norm] {
            let c = context(&samples, &e, &n, form);
            let first_free = 4;
            let (mut h, mut b) = (Matrix6::zeros(), Vector6::zeros());
            c.add_rigid_normal_equations(&spline, first_free, &mut h, &mut b);
            let mut full = ControlPointGradients::zeros(spline.control_points().len());
            c.accumulate_gradients(&spline, &mut full);
            // b is ½·∂ℓ/∂(ε, δ) of the rigid correction: the sum of the free points' gradients.
            let mut expected = Vector6::zeros();
            for k in first_free..spline.control_points().len() {
                let mut rotation = expected.fixed_rows_mut::<3>(0);
                rotation += full.rotation[k] * 0.5;
                let mut position = expected.fixed_rows_mut::<3>(3);
                position += full.position_m[k] * 0.5;
            }
            let error = (b - expected).norm() / expected.norm();
            assert!(error < 1e-9 && h.symmetric_eigenvalues().min() >= -1e-12, "{form:?}: {error}");
        }
        // The norm form is λ·mean|e| in m/s² and rad/s, independent of σ.
        let c = context(&samples, &e, &n, ImuLossForm::Norm);
        let (mut sum_g, mut sum_a, mut count) = (0.0, 0.0, 0.0);
        for s in &samples {
            let r = imu_residual(&spline, s, &c.biases, &c.state, &e, &n).unwrap();
            sum_g += (r.gyro * n.gyro_sigma_rad_s).norm();
            sum_a += (r.accel * n.accel_sigma_m_s2).norm();
            count += 1.0;
        }
        let official = 1e-2 * sum_g / count + 1e-4 * sum_a / count;
        assert!((loss(&c, &spline) / official - 1.0).abs() < 1e-12);
    }
}
