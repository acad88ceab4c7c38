//! Trajectory alignment: the transform `reference_from_estimate` that best maps estimated
//! positions onto ground-truth positions in least squares.
//!
//! - `se3` and `sim3`: Umeyama (1991), "Least-squares estimation of transformation parameters
//!   between two point patterns", Eqs. 38–42: with centred points x (estimate) and y (truth),
//!   Σ = (1/n) Σ y xᵀ = U D Vᵀ, S = diag(1, 1, det(U)det(V)), R = U S Vᵀ,
//!   c = tr(D S) / σ²ₓ (Sim(3) only), t = ȳ − c R x̄.
//! - `posyaw`: 4 DoF (yaw about world z + translation), what a thermal-inertial system can
//!   observe: θ = atan2(Σ xₓy_y − x_y yₓ, Σ xₓyₓ + x_y y_y) on centred points.
//! - `none`: identity.
//!
//! Optionally only the first N pairs are used; the transform is then applied to all.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Which alignment to apply before the absolute error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Alignment {
    /// Rotation + translation (Umeyama without scale).
    #[default]
    Se3,
    /// Rotation + translation + scale (monocular systems).
    Sim3,
    /// Yaw + translation (inertial systems: gravity fixes roll and pitch).
    Posyaw,
    /// No alignment (the estimate is already in the world frame).
    None,
}

impl std::str::FromStr for Alignment {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "se3" => Ok(Self::Se3),
            "sim3" => Ok(Self::Sim3),
            "posyaw" => Ok(Self::Posyaw),
            "none" => Ok(Self::None),
            other => Err(format!("unknown alignment {other:?} (expected se3, sim3, posyaw or none)")),
        }
    }
}

/// A similarity `reference_from_estimate`: p ↦ s·R·p + t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    /// Rotation.
    pub rotation: UnitQuaternion<f64>,
    /// Translation, m.
    pub translation: Vector3<f64>,
    /// Scale (1 except for Sim(3)).
    pub scale: f64,
}

impl Similarity {
    /// The identity.
    pub fn identity() -> Self {
        Self { rotation: UnitQuaternion::identity(), translation: Vector3::zeros(), scale: 1.0 }
    }

    /// Applies the similarity to a point.
    pub fn apply(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p * self.scale + self.translation
    }
}

/// Computes the alignment of `estimate` onto `reference` positions (same length ≥ 3, or ≥ 2 for posyaw).
pub fn align(estimate: &[Vector3<f64>], reference: &[Vector3<f64>], mode: Alignment) -> Similarity {
    let n = estimate.len().min(reference.len());
    if mode == Alignment::None || n == 0 {
        return Similarity::identity();
    }
    let inv_n = 1.0 / n as f64;
    let mean_x = estimate[..n].iter().sum::<Vector3<f64>>() * inv_n;
    let mean_y = reference[..n].iter().sum::<Vector3<f64>>() * inv_n;
    if mode == Alignment::Posyaw {
        let (mut sin_sum, mut cos_sum) = (0.0, 0.0);
        for (x, y) in estimate[..n].iter().zip(&reference[..n]) {
            let (x, y) = (x - mean_x, y - mean_y);
            sin_sum += x.x * y.y - x.y * y.x;
            cos_sum += x.x * y.x + x.y * y.y;
        }
        let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), sin_sum.atan2(cos_sum));
        return Similarity { rotation, translation: mean_y - rotation * mean_x, scale: 1.0 };
    }
    let mut covariance = Matrix3::zeros();
    let mut sigma_x = 0.0;
    for (x, y) in estimate[..n].iter().zip(&reference[..n]) {
        let (x, y) = (x - mean_x, y - mean_y);
        covariance += y * x.transpose();
        sigma_x += x.norm_squared();
    }
    covariance *= inv_n;
    sigma_x *= inv_n;
    let svd = covariance.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else { return Similarity::identity() };
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * v_t;
    let scale =
        if mode == Alignment::Sim3 && sigma_x > 0.0 { (Matrix3::from_diagonal(&svd.singular_values) * s).trace() / sigma_x } else { 1.0 };
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Similarity { rotation, translation: mean_y - rotation * mean_x * scale, scale }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud() -> Vec<Vector3<f64>> {
        (0..50)
            .map(|i| Vector3::new((i as f64 * 0.37).sin() * 2.0, (i as f64 * 0.11).cos(), 0.1 * i as f64 - (i % 7) as f64 * 0.2))
            .collect()
    }

    #[test]
    fn recovers_a_known_similarity() {
        let truth = Similarity {
            rotation: UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
            translation: Vector3::new(0.5, -1.0, 2.0),
            scale: 1.7,
        };
        let reference = cloud();
        let inverse_rotation = truth.rotation.inverse();
        let estimate: Vec<_> = reference.iter().map(|p| inverse_rotation * (p - truth.translation) / truth.scale).collect();
        let found = align(&estimate, &reference, Alignment::Sim3);
        assert!((found.scale - truth.scale).abs() < 1e-9);
        assert!(found.rotation.angle_to(&truth.rotation) < 1e-9);
        assert!((found.translation - truth.translation).norm() < 1e-9);
        let se3 = align(&estimate, &reference, Alignment::Se3);
        assert_eq!(se3.scale, 1.0);
        assert!(se3.rotation.angle_to(&truth.rotation) < 1e-9, "rotation does not depend on scale");
    }

    #[test]
    fn posyaw_recovers_yaw_and_ignores_nothing_else() {
        let reference = cloud();
        let yaw = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -2.5);
        let estimate: Vec<_> = reference.iter().map(|p| yaw.inverse() * (p - Vector3::new(1.0, 2.0, 3.0))).collect();
        let found = align(&estimate, &reference, Alignment::Posyaw);
        assert!(found.rotation.angle_to(&yaw) < 1e-12);
        assert!((found.translation - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-12);
        // A roll cannot be undone by a yaw.
        let roll = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2);
        let rolled: Vec<_> = reference.iter().map(|p| roll * p).collect();
        let found = align(&rolled, &reference, Alignment::Posyaw);
        let residual: f64 = rolled.iter().zip(&reference).map(|(e, r)| (found.apply(e) - r).norm_squared()).sum();
        assert!(residual > 1e-2);
    }
}
