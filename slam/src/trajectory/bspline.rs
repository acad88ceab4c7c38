//! Uniform cumulative cubic B-spline pose trajectory (TRGS-SLAM §3, the position and rotation
//! splines) with exact time derivatives and control-point Jacobians.
//!
//! Control points c_0 … c_{N−1} (a rotation R_k and a position p_k each, `world_from_camera`);
//! segment i covers [t_0 + i·Δt, t_0 + (i + 1)·Δt] and uses c_i … c_{i+3}, so the spline is
//! defined on [t_0, t_0 + (N − 3)·Δt] (the last instant belongs to the last segment, u = 1).
//! With u = (t − t_i)/Δt and the cumulative basis B̃_0 = 1, B̃_1 = (5 + 3u − 3u² + u³)/6,
//! B̃_2 = (1 + 3u + 3u² − 2u³)/6, B̃_3 = u³/6:
//! p(t) = p_i + Σ_j B̃_j·(p_{i+j} − p_{i+j−1}), R(t) = R_i·A_1·A_2·A_3 with A_j = Exp(B̃_j·d_j),
//! d_j = Log(R_{i+j−1}⁻¹·R_{i+j}).
//! Derivatives follow the recursion of Sommer et al., "Efficient derivative computation for
//! cumulative B-splines on Lie groups" (CVPR 2020, eqs. 6–8): ω_j = A_jᵀ·ω_{j−1} + dB̃_j/dt·d_j,
//! ω̇_j = A_jᵀ·ω̇_{j−1} + d²B̃_j/dt²·d_j + dB̃_j/dt·ω_j × d_j, ω = ω_3 the body (camera-frame)
//! angular velocity. The same recursion carries the Jacobians of ω and ω̇ with respect to each
//! d_j, which are chained to the control-point perturbations through
//! ∂d_j/∂δ_{i+j} = J_r⁻¹(d_j) and ∂d_j/∂δ_{i+j−1} = −J_l⁻¹(d_j) (perturbation conventions in
//! [`super`]); no derivative of J_r is needed. Invariants: N ≥ 4, Δt > 0, rotations orthonormal.

use super::so3;
use super::{Result, TrajectoryError};
use isotherm_sequence::Pose;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Spline order (cubic: 4 control points per segment).
pub const ORDER: usize = 4;

/// Most control points one [`UniformPoseSpline::extend_to`] call may append (a guard against a
/// corrupt timestamp allocating without bound: 10⁶ knots are 4.6 h at the default 1/60 s).
pub const MAX_EXTENSION: usize = 1_000_000;

/// Rows of the cumulative basis matrix (times 6): B̃_j(u) = Σ_n M[j][n]·uⁿ / 6.
const CUMULATIVE_BASIS: [[f64; 4]; 4] = [[6.0, 0.0, 0.0, 0.0], [5.0, 3.0, -3.0, 1.0], [1.0, 3.0, 3.0, -2.0], [0.0, 0.0, 0.0, 1.0]];

/// One control point of both splines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlPoint {
    /// Rotation control point (world_from_camera).
    pub rotation: Rotation3<f64>,
    /// Position control point (camera centre in the world), m.
    pub position_m: Vector3<f64>,
}

impl ControlPoint {
    /// The control point of a pose.
    pub fn from_pose(world_from_camera: &Pose) -> Self {
        Self { rotation: world_from_camera.rotation.to_rotation_matrix(), position_m: world_from_camera.translation.vector }
    }

    /// R ← R·Exp(rotation_delta), p ← p + position_delta (the module's perturbation convention).
    pub fn perturbed(&self, rotation_delta_rad: &Vector3<f64>, position_delta_m: &Vector3<f64>) -> Self {
        Self { rotation: so3::renormalize(&(self.rotation * so3::exp(rotation_delta_rad))), position_m: self.position_m + position_delta_m }
    }
}

/// The state of the spline at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplineSample {
    /// Pose mapping camera-frame points into the world.
    pub world_from_camera: Pose,
    /// Velocity of the camera centre in the world frame, m/s.
    pub velocity_in_world_m_s: Vector3<f64>,
    /// Acceleration of the camera centre in the world frame, m/s².
    pub acceleration_in_world_m_s2: Vector3<f64>,
    /// Angular velocity in the camera frame (ω^ = Rᵀ·Ṙ), rad/s.
    pub angular_velocity_in_camera_rad_s: Vector3<f64>,
    /// Time derivative of the camera-frame angular velocity, rad/s².
    pub angular_acceleration_in_camera_rad_s2: Vector3<f64>,
}

/// Jacobians of a [`SplineSample`] with respect to its 4 active control points
/// c_{first}, …, c_{first+3} (index k below is relative to `first_control_point`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplineJacobians {
    /// Index of the first active control point.
    pub first_control_point: usize,
    /// ∂ε/∂δ_k, where R(t) ← R(t)·Exp(ε) and R_k ← R_k·Exp(δ_k).
    pub rotation_wrt_rotation: [Matrix3<f64>; ORDER],
    /// ∂ω/∂δ_k (camera-frame angular velocity), rad/s per rad.
    pub angular_velocity_wrt_rotation: [Matrix3<f64>; ORDER],
    /// ∂ω̇/∂δ_k (camera-frame angular acceleration), rad/s² per rad.
    pub angular_acceleration_wrt_rotation: [Matrix3<f64>; ORDER],
    /// ∂p/∂p_k = `position_weights[k]`·I₃ (dimensionless).
    pub position_weights: [f64; ORDER],
    /// ∂v/∂p_k = `velocity_weights_per_s[k]`·I₃, 1/s.
    pub velocity_weights_per_s: [f64; ORDER],
    /// ∂a/∂p_k = `acceleration_weights_per_s2[k]`·I₃, 1/s².
    pub acceleration_weights_per_s2: [f64; ORDER],
}

/// A sample with its Jacobians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplineEvaluation {
    /// The spline's state.
    pub sample: SplineSample,
    /// Its Jacobians with respect to the active control points.
    pub jacobians: SplineJacobians,
}

/// Cumulative basis values and their time derivatives at one instant.
struct Basis {
    value: [f64; ORDER],
    first_per_s: [f64; ORDER],
    second_per_s2: [f64; ORDER],
}

impl Basis {
    fn new(u: f64, knot_interval_s: f64) -> Self {
        let powers = [1.0, u, u * u, u * u * u];
        let d_powers = [0.0, 1.0, 2.0 * u, 3.0 * u * u];
        let dd_powers = [0.0, 0.0, 2.0, 6.0 * u];
        let row = |j: usize, p: &[f64; 4]| CUMULATIVE_BASIS[j].iter().zip(p).map(|(m, x)| m * x).sum::<f64>() / 6.0;
        let inv = 1.0 / knot_interval_s;
        Self {
            value: std::array::from_fn(|j| row(j, &powers)),
            first_per_s: std::array::from_fn(|j| row(j, &d_powers) * inv),
            second_per_s2: std::array::from_fn(|j| row(j, &dd_powers) * inv * inv),
        }
    }

    /// Weights of the control points themselves: w_k = B̃_k − B̃_{k+1} (B̃_4 = 0).
    fn control_weights(cumulative: &[f64; ORDER]) -> [f64; ORDER] {
        std::array::from_fn(|k| cumulative[k] - if k + 1 < ORDER { cumulative[k + 1] } else { 0.0 })
    }
}

/// Rotation part of an evaluation and, optionally, its Jacobians with respect to d_1, d_2, d_3.
struct RotationState {
    rotation: Rotation3<f64>,
    omega: Vector3<f64>,
    omega_dot: Vector3<f64>,
    /// ∂ε/∂d_j, ∂ω/∂d_j, ∂ω̇/∂d_j for j = 1..3 (index j − 1).
    d_jacobians: Option<[[Matrix3<f64>; 3]; 3]>,
    /// (A_1·A_2·A_3)ᵀ: the direct ∂ε/∂δ_0.
    tail_transpose: Matrix3<f64>,
    /// d_j for j = 1..3.
    deltas: [Vector3<f64>; 3],
}

/// A uniform cumulative cubic B-spline of `world_from_camera` poses.
#[derive(Debug, Clone, PartialEq)]
pub struct UniformPoseSpline {
    start_ns: i64,
    knot_interval_ns: i64,
    control_points: Vec<ControlPoint>,
}

impl UniformPoseSpline {
    /// A spline from its control points (at least [`ORDER`]) and a positive knot interval.
    pub fn new(start_ns: i64, knot_interval_ns: i64, control_points: Vec<ControlPoint>) -> Result<Self> {
        if knot_interval_ns <= 0 {
            return Err(TrajectoryError::InvalidSpline(format!("knot interval must be positive, found {knot_interval_ns} ns")));
        }
        if control_points.len() < ORDER {
            return Err(TrajectoryError::InvalidSpline(format!("need at least {ORDER} control points, found {}", control_points.len())));
        }
        let span = (control_points.len() as i128 - 3) * knot_interval_ns as i128 + start_ns as i128;
        if span > i64::MAX as i128 {
            return Err(TrajectoryError::InvalidSpline("the spline's end overflows i64 nanoseconds".into()));
        }
        Ok(Self { start_ns, knot_interval_ns, control_points })
    }

    /// A constant spline at `world_from_camera` covering [start_ns, at least end_ns].
    pub fn constant(start_ns: i64, knot_interval_ns: i64, end_ns: i64, world_from_camera: &Pose) -> Result<Self> {
        let mut spline = Self::new(start_ns, knot_interval_ns, vec![ControlPoint::from_pose(world_from_camera); ORDER])?;
        spline.extend_to(end_ns)?;
        Ok(spline)
    }

    /// First covered time, ns.
    pub fn start_ns(&self) -> i64 {
        self.start_ns
    }

    /// Last covered time, ns: start + (N − 3)·Δt.
    pub fn end_ns(&self) -> i64 {
        self.start_ns + (self.control_points.len() as i64 - 3) * self.knot_interval_ns
    }

    /// Knot interval Δt, ns.
    pub fn knot_interval_ns(&self) -> i64 {
        self.knot_interval_ns
    }

    /// Knot interval Δt, s.
    pub fn knot_interval_s(&self) -> f64 {
        self.knot_interval_ns as f64 * 1e-9
    }

    /// The control points.
    pub fn control_points(&self) -> &[ControlPoint] {
        &self.control_points
    }

    /// The control points, for in-place updates (their number is fixed here; see [`Self::extend_to`]).
    pub fn control_points_mut(&mut self) -> &mut [ControlPoint] {
        &mut self.control_points
    }

    /// Appends copies of the last control point until the spline covers `timestamp_ns` (TRGS's
    /// extension by duplication); returns how many were added.
    pub fn extend_to(&mut self, timestamp_ns: i64) -> Result<usize> {
        if timestamp_ns <= self.end_ns() {
            return Ok(0);
        }
        let missing_ns = timestamp_ns as i128 - self.end_ns() as i128;
        let added = (missing_ns + self.knot_interval_ns as i128 - 1) / self.knot_interval_ns as i128;
        if added > MAX_EXTENSION as i128 {
            return Err(TrajectoryError::InvalidSpline(format!(
                "extending to {timestamp_ns} ns needs {added} control points (at most {MAX_EXTENSION} per call)"
            )));
        }
        let added = added as usize;
        let last = self.control_points[self.control_points.len() - 1];
        self.control_points.extend(std::iter::repeat_n(last, added));
        Ok(added)
    }

    /// Segment index and u ∈ [0, 1] of `timestamp_ns + offset_s`.
    fn locate(&self, timestamp_ns: i64, offset_s: f64) -> Result<(usize, f64)> {
        let segments = self.control_points.len() - 3;
        // Subtract in integers first: epoch timestamps (~1.7e18 ns) are not exact in f64, while
        // t − t₀ is below 2⁵³ ns (104 days), so the ends of the range are hit exactly.
        let relative_ns = (timestamp_ns as i128 - self.start_ns as i128) as f64;
        let x = (relative_ns + offset_s * 1e9) / self.knot_interval_ns as f64;
        if !(x >= 0.0 && x <= segments as f64) {
            return Err(TrajectoryError::OutOfRange { timestamp_ns, offset_s, start_ns: self.start_ns, end_ns: self.end_ns() });
        }
        let segment = (x.floor() as usize).min(segments - 1);
        Ok((segment, x - segment as f64))
    }

    /// The spline's state at `timestamp_ns`.
    pub fn sample(&self, timestamp_ns: i64) -> Result<SplineSample> {
        self.sample_at(timestamp_ns, 0.0)
    }

    /// The spline's state at `timestamp_ns + offset_s` (offset in seconds, for time shifts that
    /// are not whole nanoseconds).
    pub fn sample_at(&self, timestamp_ns: i64, offset_s: f64) -> Result<SplineSample> {
        let (segment, u) = self.locate(timestamp_ns, offset_s)?;
        Ok(self.evaluate(segment, u, false).sample)
    }

    /// The pose at `timestamp_ns`.
    pub fn pose(&self, timestamp_ns: i64) -> Result<Pose> {
        Ok(self.sample(timestamp_ns)?.world_from_camera)
    }

    /// State and Jacobians at `timestamp_ns + offset_s`.
    pub fn evaluate_with_jacobians(&self, timestamp_ns: i64, offset_s: f64) -> Result<SplineEvaluation> {
        let (segment, u) = self.locate(timestamp_ns, offset_s)?;
        Ok(self.evaluate(segment, u, true))
    }

    /// Poses of `rows` rolling-shutter rows read at first_row_ns + r·line_time_ns.
    pub fn poses_for_rows(&self, first_row_ns: i64, line_time_ns: i64, rows: usize) -> Result<Vec<Pose>> {
        (0..rows).map(|r| Ok(self.sample_at(first_row_ns, (r as f64 * line_time_ns as f64) * 1e-9)?.world_from_camera)).collect()
    }

    fn evaluate(&self, segment: usize, u: f64, with_jacobians: bool) -> SplineEvaluation {
        let basis = Basis::new(u, self.knot_interval_s());
        let active = &self.control_points[segment..segment + ORDER];
        let position_weights = Basis::control_weights(&basis.value);
        let velocity_weights_per_s = Basis::control_weights(&basis.first_per_s);
        let acceleration_weights_per_s2 = Basis::control_weights(&basis.second_per_s2);
        let combine = |w: &[f64; ORDER]| active.iter().zip(w).fold(Vector3::zeros(), |acc, (c, wk)| acc + c.position_m * *wk);
        let rotation = rotation_state(active, &basis, with_jacobians);
        let sample = SplineSample {
            world_from_camera: Pose::from_parts(
                Translation3::from(combine(&position_weights)),
                UnitQuaternion::from_rotation_matrix(&rotation.rotation),
            ),
            velocity_in_world_m_s: combine(&velocity_weights_per_s),
            acceleration_in_world_m_s2: combine(&acceleration_weights_per_s2),
            angular_velocity_in_camera_rad_s: rotation.omega,
            angular_acceleration_in_camera_rad_s2: rotation.omega_dot,
        };
        let [rotation_wrt_rotation, angular_velocity_wrt_rotation, angular_acceleration_wrt_rotation] = chain_to_control_points(&rotation);
        SplineEvaluation {
            sample,
            jacobians: SplineJacobians {
                first_control_point: segment,
                rotation_wrt_rotation,
                angular_velocity_wrt_rotation,
                angular_acceleration_wrt_rotation,
                position_weights,
                velocity_weights_per_s,
                acceleration_weights_per_s2,
            },
        }
    }
}

/// Rotation, ω, ω̇ by the Sommer recursion, with the Jacobians with respect to d_j if asked.
fn rotation_state(active: &[ControlPoint], basis: &Basis, with_jacobians: bool) -> RotationState {
    let deltas: [Vector3<f64>; 3] = std::array::from_fn(|j| so3::log(&(active[j].rotation.inverse() * active[j + 1].rotation)));
    let factors: [Rotation3<f64>; 3] = std::array::from_fn(|j| so3::exp(&(deltas[j] * basis.value[j + 1])));
    let mut omega = Vector3::zeros();
    let mut omega_dot = Vector3::zeros();
    // wrt[0][m] = ∂ω/∂d_m, wrt[1][m] = ∂ω̇/∂d_m.
    let mut wrt = [[Matrix3::zeros(); 3]; 2];
    let mut factor_jacobians = [Matrix3::zeros(); 3];
    for j in 0..3 {
        let (lambda, lambda_dot, lambda_ddot) = (basis.value[j + 1], basis.first_per_s[j + 1], basis.second_per_s2[j + 1]);
        let a_t = factors[j].matrix().transpose();
        let d = deltas[j];
        let carried = a_t * omega;
        let carried_dot = a_t * omega_dot;
        omega = carried + d * lambda_dot;
        omega_dot = carried_dot + d * lambda_ddot + omega.cross(&d) * lambda_dot;
        if with_jacobians {
            let d_hat = so3::hat(&d);
            factor_jacobians[j] = so3::right_jacobian(&(d * lambda)) * lambda;
            for m in 0..j {
                wrt[0][m] = a_t * wrt[0][m];
                wrt[1][m] = a_t * wrt[1][m] - d_hat * wrt[0][m] * lambda_dot;
            }
            wrt[0][j] = so3::hat(&carried) * factor_jacobians[j] + Matrix3::identity() * lambda_dot;
            wrt[1][j] = so3::hat(&carried_dot) * factor_jacobians[j]
                + Matrix3::identity() * lambda_ddot
                + (so3::hat(&omega) - d_hat * wrt[0][j]) * lambda_dot;
        }
    }
    let tail = factors[0] * factors[1] * factors[2];
    let d_jacobians = with_jacobians.then(|| {
        // ∂ε/∂d_j = (A_{j+1}·…·A_3)ᵀ·λ_j·J_r(λ_j·d_j).
        let after = [factors[1] * factors[2], factors[2], Rotation3::identity()];
        let orientation: [Matrix3<f64>; 3] = std::array::from_fn(|j| after[j].matrix().transpose() * factor_jacobians[j]);
        [orientation, wrt[0], wrt[1]]
    });
    RotationState {
        rotation: so3::renormalize(&(active[0].rotation * tail)),
        omega,
        omega_dot,
        d_jacobians,
        tail_transpose: tail.matrix().transpose(),
        deltas,
    }
}

/// Chains ∂(ε, ω, ω̇)/∂d_j to the control-point perturbations δ_0 … δ_3 (zeros when the
/// Jacobians were not computed).
fn chain_to_control_points(state: &RotationState) -> [[Matrix3<f64>; ORDER]; 3] {
    let mut out = [[Matrix3::zeros(); ORDER]; 3];
    let Some(d_jacobians) = &state.d_jacobians else {
        return out;
    };
    out[0][0] = state.tail_transpose;
    for j in 0..3 {
        // d_{j+1} = Log(R_jᵀ·R_{j+1}): ∂/∂δ_{j+1} = J_r⁻¹, ∂/∂δ_j = −J_l⁻¹.
        let later = so3::right_jacobian_inverse(&state.deltas[j]);
        let earlier = -so3::left_jacobian_inverse(&state.deltas[j]);
        for (quantity, jacobians) in out.iter_mut().zip(d_jacobians) {
            quantity[j + 1] += jacobians[j] * later;
            quantity[j] += jacobians[j] * earlier;
        }
    }
    out
}

#[cfg(test)]
#[path = "bspline_tests.rs"]
mod tests;
