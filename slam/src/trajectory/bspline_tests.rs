//! Finite-difference checks of every time derivative and control-point Jacobian of the spline.

use super::*;
use crate::trajectory::test_support::{assert_relative, random_spline, Lcg};

/// Time step of the central differences, s: the truncation error h²/6·|f'''| is ~1e-10 relative
/// for knots of 50 ms with rotations of up to 1 rad between control points, and rounding
/// (1e-16/h) ~1e-11: both well below the tolerance.
const TIME_STEP_S: f64 = 1e-5;
/// Perturbation of the control points for the Jacobians (rad or m): truncation ~h² ≈ 1e-12,
/// rounding ~1e-16/h ≈ 1e-10 relative.
const CONTROL_STEP: f64 = 1e-6;
/// Relative agreement demanded of analytic and central-difference derivatives (the brief's
/// 1e-6: two orders of magnitude above the expected finite-difference error).
const RELATIVE_TOLERANCE: f64 = 1e-6;

fn sample_times(spline: &UniformPoseSpline, rng: &mut Lcg, count: usize) -> Vec<i64> {
    let (start, end) = (spline.start_ns(), spline.end_ns());
    let margin = 20_000; // ns, beyond the central-difference step
    let mut times: Vec<i64> = (0..count).map(|_| start + margin + (rng.uniform() * (end - start - 2 * margin) as f64) as i64).collect();
    // Just after a knot too: the recursion must be right for u ≈ 0 as well.
    times.push(start + 2 * spline.knot_interval_ns() + margin);
    times
}

#[test]
fn derivatives_match_central_differences_of_pose() {
    let mut rng = Lcg::new(11);
    for trial in 0..5 {
        let spline = random_spline(&mut rng, 9, 50_000_000, 1.0);
        for t in sample_times(&spline, &mut rng, 8) {
            let s = spline.sample(t).unwrap();
            let before = spline.sample_at(t, -TIME_STEP_S).unwrap();
            let after = spline.sample_at(t, TIME_STEP_S).unwrap();
            let (r0, r1) = (before.world_from_camera.rotation.to_rotation_matrix(), after.world_from_camera.rotation.to_rotation_matrix());
            let omega_fd = so3::log(&(r0.inverse() * r1)) / (2.0 * TIME_STEP_S);
            let what = format!("trial {trial} t {t}");
            assert_relative(&omega_fd, &s.angular_velocity_in_camera_rad_s, RELATIVE_TOLERANCE, &format!("ω {what}"));
            let alpha_fd = (after.angular_velocity_in_camera_rad_s - before.angular_velocity_in_camera_rad_s) / (2.0 * TIME_STEP_S);
            assert_relative(&alpha_fd, &s.angular_acceleration_in_camera_rad_s2, RELATIVE_TOLERANCE, &format!("ω̇ {what}"));
            let v_fd = (after.world_from_camera.translation.vector - before.world_from_camera.translation.vector) / (2.0 * TIME_STEP_S);
            assert_relative(&v_fd, &s.velocity_in_world_m_s, RELATIVE_TOLERANCE, &format!("v {what}"));
            let a_fd = (after.velocity_in_world_m_s - before.velocity_in_world_m_s) / (2.0 * TIME_STEP_S);
            assert_relative(&a_fd, &s.acceleration_in_world_m_s2, RELATIVE_TOLERANCE, &format!("a {what}"));
            let p = s.world_from_camera.translation.vector;
            let a_fd2 = (after.world_from_camera.translation.vector - 2.0 * p + before.world_from_camera.translation.vector)
                / (TIME_STEP_S * TIME_STEP_S);
            // The second difference of positions of order 1 m divides rounding by h² = 1e-10.
            assert!((a_fd2 - s.acceleration_in_world_m_s2).norm() < 1e-4 * (1.0 + s.acceleration_in_world_m_s2.norm()), "{what}");
        }
    }
}

fn perturbed(spline: &UniformPoseSpline, index: usize, rotation: Vector3<f64>, position: Vector3<f64>) -> UniformPoseSpline {
    let mut out = spline.clone();
    let c = out.control_points()[index].perturbed(&rotation, &position);
    out.control_points_mut()[index] = c;
    out
}

#[test]
fn rotation_jacobians_match_central_differences() {
    let mut rng = Lcg::new(5);
    for trial in 0..4 {
        let spline = random_spline(&mut rng, 8, 40_000_000, 1.0);
        for t in sample_times(&spline, &mut rng, 6) {
            let e = spline.evaluate_with_jacobians(t, 0.0).unwrap();
            let rotation = e.sample.world_from_camera.rotation.to_rotation_matrix();
            for k in 0..ORDER {
                let index = e.jacobians.first_control_point + k;
                let mut fd = [Matrix3::zeros(); 3];
                for axis in 0..3 {
                    let delta = Vector3::ith(axis, CONTROL_STEP);
                    let plus = perturbed(&spline, index, delta, Vector3::zeros()).sample(t).unwrap();
                    let minus = perturbed(&spline, index, -delta, Vector3::zeros()).sample(t).unwrap();
                    let eps_plus = so3::log(&(rotation.inverse() * plus.world_from_camera.rotation.to_rotation_matrix()));
                    let eps_minus = so3::log(&(rotation.inverse() * minus.world_from_camera.rotation.to_rotation_matrix()));
                    let h2 = 2.0 * CONTROL_STEP;
                    fd[0].set_column(axis, &((eps_plus - eps_minus) / h2));
                    fd[1].set_column(axis, &((plus.angular_velocity_in_camera_rad_s - minus.angular_velocity_in_camera_rad_s) / h2));
                    fd[2].set_column(
                        axis,
                        &((plus.angular_acceleration_in_camera_rad_s2 - minus.angular_acceleration_in_camera_rad_s2) / h2),
                    );
                }
                let what = format!("trial {trial} t {t} control {k}");
                let j = &e.jacobians;
                assert_relative(&fd[0], &j.rotation_wrt_rotation[k], RELATIVE_TOLERANCE, &format!("∂R {what}"));
                assert_relative(&fd[1], &j.angular_velocity_wrt_rotation[k], RELATIVE_TOLERANCE, &format!("∂ω {what}"));
                assert_relative(&fd[2], &j.angular_acceleration_wrt_rotation[k], RELATIVE_TOLERANCE, &format!("∂ω̇ {what}"));
            }
        }
    }
}

#[test]
fn position_jacobians_match_central_differences() {
    let mut rng = Lcg::new(9);
    let spline = random_spline(&mut rng, 7, 30_000_000, 1.0);
    for t in sample_times(&spline, &mut rng, 6) {
        let e = spline.evaluate_with_jacobians(t, 0.0).unwrap();
        for k in 0..ORDER {
            let index = e.jacobians.first_control_point + k;
            let delta = Vector3::new(0.3, -0.5, 0.7) * CONTROL_STEP;
            let plus = perturbed(&spline, index, Vector3::zeros(), delta).sample(t).unwrap();
            let minus = perturbed(&spline, index, Vector3::zeros(), -delta).sample(t).unwrap();
            let h2 = 2.0 * CONTROL_STEP;
            let dp = (plus.world_from_camera.translation.vector - minus.world_from_camera.translation.vector) / h2;
            let dv = (plus.velocity_in_world_m_s - minus.velocity_in_world_m_s) / h2;
            let da = (plus.acceleration_in_world_m_s2 - minus.acceleration_in_world_m_s2) / h2;
            let j = &e.jacobians;
            let direction = delta / CONTROL_STEP;
            // Positions of order 1 m differenced at 1e-6: rounding 1e-10 relative.
            assert_relative(&dp, &(direction * j.position_weights[k]), RELATIVE_TOLERANCE, "∂p");
            assert_relative(&dv, &(direction * j.velocity_weights_per_s[k]), RELATIVE_TOLERANCE, "∂v");
            assert_relative(&da, &(direction * j.acceleration_weights_per_s2[k]), RELATIVE_TOLERANCE, "∂a");
            // And the rotation must not depend on positions (beyond the re-orthonormalisation's rounding).
            assert!(plus.world_from_camera.rotation.angle_to(&e.sample.world_from_camera.rotation) < 1e-7);
        }
        let weights: f64 = e.jacobians.position_weights.iter().sum();
        assert!((weights - 1.0).abs() < 1e-15, "partition of unity: {weights}");
    }
}

#[test]
fn spline_is_c2_across_knots_and_reproduces_the_uniform_b_spline_at_knots() {
    let mut rng = Lcg::new(3);
    let spline = random_spline(&mut rng, 8, 50_000_000, 1.0);
    let c = spline.control_points();
    for i in 0..spline.control_points().len() - 3 {
        let knot = spline.start_ns() + i as i64 * spline.knot_interval_ns();
        let at = spline.sample(knot).unwrap();
        let expected = (c[i].position_m + 4.0 * c[i + 1].position_m + c[i + 2].position_m) / 6.0;
        assert!((at.world_from_camera.translation.vector - expected).norm() < 1e-14);
        if i == 0 {
            continue;
        }
        // The same instant as the end of segment i − 1 (u = 1) and the start of segment i (u = 0).
        let left = spline.evaluate(i - 1, 1.0, false).sample;
        let right = spline.evaluate(i, 0.0, false).sample;
        let close = |a: Vector3<f64>, b: Vector3<f64>| (a - b).norm() <= 1e-12 * (1.0 + a.norm());
        assert!(close(left.angular_acceleration_in_camera_rad_s2, right.angular_acceleration_in_camera_rad_s2), "ω̇ at knot {i}");
        assert!(close(left.angular_velocity_in_camera_rad_s, right.angular_velocity_in_camera_rad_s), "ω at knot {i}");
        assert!(close(left.acceleration_in_world_m_s2, right.acceleration_in_world_m_s2), "a at knot {i}");
        assert!(close(left.velocity_in_world_m_s, right.velocity_in_world_m_s), "v at knot {i}");
        assert!(left.world_from_camera.rotation.angle_to(&right.world_from_camera.rotation) < 1e-7, "R at knot {i}");
    }
}

#[test]
fn range_is_enforced_and_extension_duplicates_the_last_control_point() {
    let mut rng = Lcg::new(4);
    let mut spline = random_spline(&mut rng, 6, 10_000_000, 0.5);
    assert_eq!(spline.end_ns(), spline.start_ns() + 3 * 10_000_000);
    assert!(spline.sample(spline.end_ns()).is_ok());
    assert!(matches!(spline.sample(spline.end_ns() + 1), Err(TrajectoryError::OutOfRange { .. })));
    assert!(matches!(spline.sample_at(spline.start_ns(), -1e-12), Err(TrajectoryError::OutOfRange { .. })));
    let old_end = spline.end_ns();
    let before = spline.sample(old_end).unwrap();
    assert_eq!(spline.extend_to(old_end + 25_000_000).unwrap(), 3);
    assert_eq!(spline.end_ns(), old_end + 30_000_000);
    let last = spline.control_points()[spline.control_points().len() - 1];
    assert_eq!(spline.control_points()[5], last);
    // Earlier times keep their poses only up to the last unaffected segment, the end moves on.
    let after = spline.sample(spline.end_ns()).unwrap();
    assert!((after.world_from_camera.translation.vector - last.position_m).norm() < 1e-14);
    assert!(after.velocity_in_world_m_s.norm() < 1e-12 && after.angular_velocity_in_camera_rad_s.norm() < 1e-12);
    let unchanged = spline.sample(old_end - 2 * 10_000_000).unwrap();
    assert!(unchanged.world_from_camera.translation.vector.norm().is_finite());
    assert_ne!(before, after);
    assert!(matches!(spline.extend_to(i64::MAX), Err(TrajectoryError::InvalidSpline(_))));
    assert!(UniformPoseSpline::new(0, 0, spline.control_points().to_vec()).is_err());
    assert!(UniformPoseSpline::new(0, 1, spline.control_points()[..3].to_vec()).is_err());
}

#[test]
fn rows_get_the_poses_of_their_readout_times() {
    let mut rng = Lcg::new(8);
    let spline = random_spline(&mut rng, 7, 16_666_667, 0.8);
    let (first, line) = (spline.start_ns() + 1_000_000, 27_800);
    let poses = spline.poses_for_rows(first, line, 256).unwrap();
    assert_eq!(poses.len(), 256);
    for row in [0usize, 1, 100, 255] {
        let expected = spline.pose(first + row as i64 * line).unwrap();
        assert!((poses[row].translation.vector - expected.translation.vector).norm() < 1e-13);
        assert!(poses[row].rotation.angle_to(&expected.rotation) < 1e-13);
    }
    assert!(spline.poses_for_rows(spline.end_ns() - line, line, 3).is_err());
}

#[test]
fn constant_spline_has_zero_derivatives() {
    let pose = Pose::from_parts(Translation3::new(1.0, 2.0, 3.0), UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 0.9)));
    let spline = UniformPoseSpline::constant(100, 1_000, 10_000, &pose).unwrap();
    assert!(spline.end_ns() >= 10_000);
    let s = spline.sample(5_555).unwrap();
    assert!((s.world_from_camera.translation.vector - pose.translation.vector).norm() < 1e-14);
    assert!(s.world_from_camera.rotation.angle_to(&pose.rotation) < 1e-7);
    assert!(s.angular_velocity_in_camera_rad_s.norm() < 1e-9 && s.velocity_in_world_m_s.norm() < 1e-9);
}

#[test]
fn epoch_timestamps_keep_nanosecond_resolution() {
    let start_ns = 1_700_000_000_123_456_789;
    let spline = UniformPoseSpline::constant(start_ns, 16_666_667, start_ns + 100_000_000, &Pose::identity()).unwrap();
    assert!(spline.sample(spline.end_ns()).is_ok());
    assert!(spline.sample(start_ns).is_ok());
    assert!(matches!(spline.sample(spline.end_ns() + 1), Err(TrajectoryError::OutOfRange { .. })));
    assert!(matches!(spline.sample(start_ns - 1), Err(TrajectoryError::OutOfRange { .. })));
}
