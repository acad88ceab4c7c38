//! SO(3) toolkit for the spline: hat, Exp, Log and the right/left Jacobians with their inverses.
//!
//! Exp(φ) = I + sin θ/θ·φ^ + (1 − cos θ)/θ²·φ^² (Rodrigues, θ = |φ|); Log goes through the unit
//! quaternion (Shepperd's method, then θ = 2·atan2(|v|, w)), which keeps full relative precision
//! for small angles where acos((tr R − 1)/2) would not, and is defined for θ ∈ [0, π].
//! The right Jacobian J_r(φ) = I − (1 − cos θ)/θ²·φ^ + (θ − sin θ)/θ³·φ^² satisfies
//! Exp(φ + δ) ≈ Exp(φ)·Exp(J_r(φ)·δ), and J_r⁻¹ gives Log(Exp(φ)·Exp(δ)) ≈ φ + J_r⁻¹(φ)·δ;
//! the left Jacobians are J_l(φ) = J_r(−φ) = J_r(φ)ᵀ (Barfoot, "State Estimation for Robotics",
//! §7.1.3; Sola et al., "A micro Lie theory", eqs. 143–146). Below [`SMALL_ANGLE_RAD`] every
//! coefficient switches to its Taylor series, accurate to rounding there.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// Angle below which the closed forms are replaced by their Taylor series (their truncation error
/// is then below θ⁴/720 ≈ 1e-19 relative, under f64 rounding).
pub const SMALL_ANGLE_RAD: f64 = 1e-4;

/// The skew-symmetric matrix φ^ with φ^·v = φ × v.
pub fn hat(phi: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -phi.z, phi.y, phi.z, 0.0, -phi.x, -phi.y, phi.x, 0.0)
}

/// The vector of a skew-symmetric matrix (inverse of [`hat`]; the antisymmetric part otherwise).
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(0.5 * (m[(2, 1)] - m[(1, 2)]), 0.5 * (m[(0, 2)] - m[(2, 0)]), 0.5 * (m[(1, 0)] - m[(0, 1)]))
}

/// Exp: rotation vector (rad) → rotation.
pub fn exp(phi: &Vector3<f64>) -> Rotation3<f64> {
    let theta2 = phi.norm_squared();
    let theta = theta2.sqrt();
    let (a, b) = if theta < SMALL_ANGLE_RAD {
        (1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0)
    } else {
        (theta.sin() / theta, (1.0 - theta.cos()) / theta2)
    };
    let k = hat(phi);
    Rotation3::from_matrix_unchecked(Matrix3::identity() + k * a + k * k * b)
}

/// Log: rotation → rotation vector (rad), angle in [0, π].
pub fn log(rotation: &Rotation3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(rotation);
    let (w, v) = if q.w < 0.0 { (-q.w, -q.vector()) } else { (q.w, q.vector().into_owned()) };
    let s = v.norm();
    let scale = if s < 0.5 * SMALL_ANGLE_RAD {
        // θ = 2·atan2(s, w) ≈ 2s/w·(1 − s²/(3w²)); θ/s to rounding.
        2.0 / w * (1.0 - s * s / (3.0 * w * w))
    } else {
        2.0 * s.atan2(w) / s
    };
    v * scale
}

/// Coefficients (a, b) of J_r(φ) = I − a·φ^ + b·φ^².
fn right_jacobian_coefficients(phi: &Vector3<f64>) -> (f64, f64) {
    let theta2 = phi.norm_squared();
    let theta = theta2.sqrt();
    if theta < SMALL_ANGLE_RAD {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        ((1.0 - theta.cos()) / theta2, (theta - theta.sin()) / (theta2 * theta))
    }
}

/// Right Jacobian: Exp(φ + δ) ≈ Exp(φ)·Exp(J_r(φ)·δ).
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let (a, b) = right_jacobian_coefficients(phi);
    let k = hat(phi);
    Matrix3::identity() - k * a + k * k * b
}

/// Left Jacobian: Exp(φ + δ) ≈ Exp(J_l(φ)·δ)·Exp(φ); equals J_r(φ)ᵀ.
pub fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    right_jacobian(&-phi)
}

/// Inverse right Jacobian: Log(Exp(φ)·Exp(δ)) ≈ φ + J_r⁻¹(φ)·δ (θ < π).
pub fn right_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = phi.norm_squared();
    let theta = theta2.sqrt();
    let c = if theta < SMALL_ANGLE_RAD {
        1.0 / 12.0 + theta2 / 720.0
    } else {
        1.0 / theta2 - (1.0 + theta.cos()) / (2.0 * theta * theta.sin())
    };
    let k = hat(phi);
    Matrix3::identity() + k * 0.5 + k * k * c
}

/// Inverse left Jacobian: Log(Exp(δ)·Exp(φ)) ≈ φ + J_l⁻¹(φ)·δ; equals J_r⁻¹(φ)ᵀ.
pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
    right_jacobian_inverse(&-phi)
}

/// Re-orthonormalises a rotation matrix that accumulated rounding, through the quaternion.
/// `UnitQuaternion::from_rotation_matrix` neither removes a scale nor normalises (a matrix
/// scaled by s gives a quaternion of norm ≈ √s, whose matrix is scaled by s again), so the
/// matrix is first divided by its RMS singular value (‖M‖_F/√3) and the quaternion then
/// normalised; a non-finite or zero matrix comes back non-finite, for the callers' guards.
pub fn renormalize(rotation: &Rotation3<f64>) -> Rotation3<f64> {
    let m = rotation.matrix();
    let unscaled = Rotation3::from_matrix_unchecked(m / (m.norm() / 3f64.sqrt()));
    UnitQuaternion::new_normalize(UnitQuaternion::from_rotation_matrix(&unscaled).into_inner()).to_rotation_matrix()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central differences at step 1e-6 on O(1) functions: truncation ~1e-12, rounding ~1e-10.
    const JACOBIAN_TOLERANCE: f64 = 1e-8;

    fn vectors() -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(0.3, -0.7, 0.5),
            Vector3::new(1e-6, 2e-7, -3e-6),
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(2.0, 1.0, -1.5),
            Vector3::new(3e-5, -2e-5, 5e-5),
        ]
    }

    #[test]
    fn exp_and_log_invert_each_other_and_match_nalgebra() {
        for phi in vectors() {
            let r = exp(&phi);
            let reference = Rotation3::from_scaled_axis(phi);
            assert!((r.matrix() - reference.matrix()).norm() < 1e-14, "{phi:?}");
            assert!((log(&r) - phi).norm() <= 1e-14 * (1.0 + phi.norm()), "{phi:?} → {:?}", log(&r));
            assert!((r.matrix() * r.matrix().transpose() - Matrix3::identity()).norm() < 1e-14);
        }
        let near_pi = Vector3::new(0.0, 3.1, 0.2);
        assert!((log(&exp(&near_pi)) - near_pi).norm() < 1e-12);
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let h = 1e-6;
        for phi in vectors() {
            let jr = right_jacobian(&phi);
            let jr_inv = right_jacobian_inverse(&phi);
            let jl = left_jacobian(&phi);
            assert!((jr * jr_inv - Matrix3::identity()).norm() < 1e-12);
            assert!((jl - jr.transpose()).norm() < 1e-15);
            assert!((left_jacobian_inverse(&phi) - jr_inv.transpose()).norm() < 1e-15);
            for axis in 0..3 {
                let e = Vector3::ith(axis, h);
                // J_r column: Log(Exp(φ)ᵀ·Exp(φ + h·e)) / h.
                let plus = log(&(exp(&phi).inverse() * exp(&(phi + e))));
                let minus = log(&(exp(&phi).inverse() * exp(&(phi - e))));
                let column = (plus - minus) / (2.0 * h);
                assert!((column - jr.column(axis)).norm() < JACOBIAN_TOLERANCE, "J_r {phi:?} axis {axis}");
                let plus = log(&(exp(&phi) * exp(&e)));
                let minus = log(&(exp(&phi) * exp(&-e)));
                let column = (plus - minus) / (2.0 * h);
                assert!((column - jr_inv.column(axis)).norm() < JACOBIAN_TOLERANCE, "J_r⁻¹ {phi:?} axis {axis}");
            }
        }
    }

    #[test]
    fn hat_and_vee_are_the_cross_product() {
        let (a, b) = (Vector3::new(0.1, -2.0, 3.0), Vector3::new(-1.0, 0.5, 0.25));
        assert!((hat(&a) * b - a.cross(&b)).norm() < 1e-15);
        assert_eq!(vee(&hat(&a)), a);
    }

    /// A matrix that is off SO(3) (scaled, sheared: what accumulated rounding or a corrupted
    /// update leaves) comes back orthonormal with det 1, and repeated re-orthonormalisation is
    /// a fixed point, never a growth. The walk of BENCHMARKS.md had quaternions of norm 1e72
    /// in `tracked.tum` after its loss.
    #[test]
    fn renormalize_returns_a_proper_rotation_from_a_matrix_off_so3() {
        let r = exp(&Vector3::new(0.4, -1.1, 0.7));
        let shear = Matrix3::new(1.0, 0.02, 0.0, 0.0, 1.0, -0.01, 0.03, 0.0, 1.0);
        for m in [r.matrix() * 1.5, r.matrix() * shear, r.matrix() * 1e30] {
            let fixed = renormalize(&Rotation3::from_matrix_unchecked(m));
            let orthonormality = (fixed.matrix().transpose() * fixed.matrix() - Matrix3::identity()).norm();
            assert!(orthonormality < 1e-12 && (fixed.matrix().determinant() - 1.0).abs() < 1e-12, "{orthonormality}");
            assert!(log(&(r.inverse() * fixed)).norm() < 0.05, "close to the rotation it came from");
        }
        let mut q = Rotation3::from_matrix_unchecked(r.matrix() * 1.000001);
        for _ in 0..200 {
            q = renormalize(&q);
        }
        assert!((q.matrix().transpose() * q.matrix() - Matrix3::identity()).norm() < 1e-12);
    }
}
