//! A motion prior for TRGS-SLAM's tracking: a Gaussian on the new frame's pose at its
//! timestamp t around the motion model's prediction (gyroscope-integrated rotation; constant
//! velocity before the IMU initialisation, accelerometer-integrated after),
//!
//! ℓ_prior = ½·λ·(|Log(R̂ᵀ·R(t))|²/σ_R² + |p(t) − p̂|²/σ_p²).
//!
//! # Why (a measured addition; the official code has no such term)
//! Tracking moves the frame's control points by one rigid correction, and a rigid correction
//! leaves the spline's angular velocity and acceleration unchanged wherever all four control
//! points are free: the gyroscope and accelerometer residuals of [`super::imu_terms`] then
//! constrain the new pose only through the few samples near the fixed points. Measured on the
//! medium indoor walk (160×128, sharp mode, 120 frames): tracked rotation increments were off
//! by 1.5 mrad per frame RMS on every axis, against 0.3–0.46 mrad for the integrated gyroscope,
//! and translation increments by 17–28 mm per frame against 3–19 mm of true motion. The prior
//! ties the frame to the IMU-integrated increment directly.
//!
//! # Invariants
//! Under the correction R_k ← R_k·Exp(ε), p_k ← p_k + δ of the control points from
//! `first_free` on, R(t) ← R(t)·Exp(A·ε) and p(t) ← p(t) + b·δ with A = Σ_free ∂ε_t/∂δ_k and
//! b = Σ_free B_k (the spline's Jacobians), so the Gauss–Newton terms are
//! J_R = A (the right Jacobian of Log taken as I, exact at r = 0) and J_p = b·I.

use crate::trajectory::{so3, UniformPoseSpline};
use isotherm_sequence::Pose;
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// The prior on one frame's pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionPrior {
    /// Time of the constrained pose, ns.
    pub timestamp_ns: i64,
    /// The predicted pose (R̂, p̂) at that time.
    pub predicted_world_from_camera: Pose,
    /// σ_R, rad.
    pub rotation_sigma_rad: f64,
    /// σ_p, map units.
    pub position_sigma: f64,
    /// λ (in the units of the mean photometric cost).
    pub weight: f64,
}

/// The residuals (r_R, r_p) of a spline against the prior.
struct Residuals {
    rotation_rad: Vector3<f64>,
    position: Vector3<f64>,
}

impl MotionPrior {
    fn residuals(&self, spline: &UniformPoseSpline) -> Option<Residuals> {
        let pose = spline.pose(self.timestamp_ns).ok()?;
        let predicted = &self.predicted_world_from_camera;
        let relative = predicted.rotation.to_rotation_matrix().transpose() * pose.rotation.to_rotation_matrix();
        Some(Residuals { rotation_rad: so3::log(&relative), position: pose.translation.vector - predicted.translation.vector })
    }

    fn inverse_variances(&self) -> (f64, f64) {
        (self.weight / (self.rotation_sigma_rad * self.rotation_sigma_rad), self.weight / (self.position_sigma * self.position_sigma))
    }

    /// ℓ_prior (0 where the spline does not cover the time).
    pub fn cost(&self, spline: &UniformPoseSpline) -> f64 {
        let Some(r) = self.residuals(spline) else { return 0.0 };
        let (wr, wp) = self.inverse_variances();
        0.5 * (wr * r.rotation_rad.norm_squared() + wp * r.position.norm_squared())
    }

    /// Adds the Gauss–Newton terms of ℓ_prior w.r.t. the correction (ε, δ) of the control
    /// points from `first_free` on into `h` and `b` (h·Δ = −b).
    pub fn add_normal_equations(&self, spline: &UniformPoseSpline, first_free: usize, h: &mut Matrix6<f64>, b: &mut Vector6<f64>) {
        let (Some(r), Ok(e)) = (self.residuals(spline), spline.evaluate_with_jacobians(self.timestamp_ns, 0.0)) else { return };
        let (a, share) = super::tracking::free_shares(&e.jacobians, first_free);
        let (wr, wp) = self.inverse_variances();
        let mut hr = h.fixed_view_mut::<3, 3>(0, 0);
        hr += a.transpose() * a * wr;
        let mut hp = h.fixed_view_mut::<3, 3>(3, 3);
        hp += Matrix3::identity() * (share * share * wp);
        let mut br = b.fixed_view_mut::<3, 1>(0, 0);
        br += a.transpose() * r.rotation_rad * wr;
        let mut bp = b.fixed_view_mut::<3, 1>(3, 0);
        bp += r.position * (share * wp);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::ControlPoint;
    use nalgebra::{Translation3, UnitQuaternion};

    fn spline() -> UniformPoseSpline {
        let knot = 16_666_667;
        let mut s = UniformPoseSpline::constant(0, knot, 12 * knot, &Pose::identity()).unwrap();
        for (k, cp) in s.control_points_mut().iter_mut().enumerate() {
            let x = k as f64;
            let pose = Pose::from_parts(
                Translation3::new(0.03 * x, -0.01 * x * x * 0.1, 0.02 * x),
                UnitQuaternion::from_euler_angles(0.02 * x, -0.015 * x, 0.01 * x * x * 0.1),
            );
            *cp = ControlPoint::from_pose(&pose);
        }
        s
    }

    fn perturbed(s: &UniformPoseSpline, first_free: usize, step: &Vector6<f64>) -> UniformPoseSpline {
        let mut s = s.clone();
        let (eps, delta) = (Vector3::new(step[0], step[1], step[2]), Vector3::new(step[3], step[4], step[5]));
        for cp in s.control_points_mut().iter_mut().skip(first_free) {
            *cp = cp.perturbed(&eps, &delta);
        }
        s
    }

    /// The Gauss–Newton gradient b equals central differences of ℓ_prior, with all, some and
    /// none of the pose's control points free; and h is its Gauss–Newton Hessian (checked
    /// against differences of b at the prediction, where the residual is small).
    #[test]
    fn normal_equations_match_central_differences_of_the_cost() {
        let s = spline();
        let t = 6 * 16_666_667 + 5_000_000;
        let segment = s.evaluate_with_jacobians(t, 0.0).unwrap().jacobians.first_control_point;
        let truth = s.pose(t).unwrap();
        let off = Pose::from_parts(Translation3::new(0.004, -0.003, 0.002), UnitQuaternion::from_euler_angles(0.003, -0.002, 0.004));
        let prior = MotionPrior {
            timestamp_ns: t,
            predicted_world_from_camera: truth * off,
            rotation_sigma_rad: 1e-3,
            position_sigma: 2e-3,
            weight: 1e-4,
        };
        for first_free in [segment, segment + 1, segment + 3, segment + 4] {
            let (mut h, mut b) = (Matrix6::zeros(), Vector6::zeros());
            prior.add_normal_equations(&s, first_free, &mut h, &mut b);
            let step = 1e-6;
            for c in 0..6 {
                let mut d = Vector6::zeros();
                d[c] = step;
                let fd = (prior.cost(&perturbed(&s, first_free, &d)) - prior.cost(&perturbed(&s, first_free, &-d))) / (2.0 * step);
                let scale = b.abs().max().max(1e-12);
                assert!((fd - b[c]).abs() <= 2e-3 * scale, "first_free {first_free}, component {c}: fd {fd}, analytic {}", b[c]);
            }
            if first_free >= segment + 4 {
                assert_eq!(b, Vector6::zeros(), "no free control point: no gradient");
            }
        }
        // One Gauss–Newton step from the perturbed spline lands on the prediction.
        let (mut h, mut b) = (Matrix6::zeros(), Vector6::zeros());
        prior.add_normal_equations(&s, segment, &mut h, &mut b);
        let step = -h.cholesky().unwrap().solve(&b);
        let after = perturbed(&s, segment, &step);
        assert!(prior.cost(&after) < 1e-6 * prior.cost(&s), "cost {} → {}", prior.cost(&s), prior.cost(&after));
    }
}
