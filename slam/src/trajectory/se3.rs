//! SE(3) exponential for pose updates: exp(ρ, θ) = (exp(\[θ\]×), V(θ)·ρ) with
//! V = I + (1 − cos φ)/φ²·\[θ\]× + (φ − sin φ)/φ³·\[θ\]×², φ = |θ| (Barfoot, "State Estimation for
//! Robotics", Eq. 7.86). The rasterizer's pose gradient is with respect to this tangent,
//! applied on the left of camera_from_world.

use isotherm_sequence::Pose;
use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};

/// exp of a tangent (ρ, θ), translation first.
pub fn exp(tangent: &[f64; 6]) -> Pose {
    let rho = Vector3::new(tangent[0], tangent[1], tangent[2]);
    let theta = Vector3::new(tangent[3], tangent[4], tangent[5]);
    let phi = theta.norm();
    let k = theta.cross_matrix();
    let v = if phi < 1e-8 {
        Matrix3::identity() + k * 0.5 + k * k / 6.0
    } else {
        Matrix3::identity() + k * ((1.0 - phi.cos()) / (phi * phi)) + k * k * ((phi - phi.sin()) / (phi * phi * phi))
    };
    Pose::from_parts(Translation3::from(v * rho), UnitQuaternion::from_scaled_axis(theta))
}

/// camera_from_world ← exp(δ)·camera_from_world.
pub fn perturb_left(camera_from_world: &Pose, delta: &[f64; 6]) -> Pose {
    exp(delta) * camera_from_world
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_tangents_act_to_first_order_as_translation_plus_rotation() {
        let d = [1e-6, -2e-6, 3e-6, 2e-6, 1e-6, -1e-6];
        let p = Vector3::new(0.3, -0.2, 2.0);
        let moved = exp(&d) * nalgebra::Point3::from(p);
        let linear = p + Vector3::new(d[0], d[1], d[2]) + Vector3::new(d[3], d[4], d[5]).cross(&p);
        assert!((moved.coords - linear).norm() < 1e-11);
        let big = exp(&[0.1, 0.2, -0.3, 0.5, -0.4, 0.3]);
        assert!((big.rotation.scaled_axis() - Vector3::new(0.5, -0.4, 0.3)).norm() < 1e-12);
    }
}
