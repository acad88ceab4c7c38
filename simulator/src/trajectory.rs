//! Continuous-time camera trajectories with exact derivatives.
//!
//! Every kind is a function of a [`Jet`] time returning the camera position and rotation as
//! jets, so velocity, acceleration, angular velocity and angular acceleration are analytic.
//! All kinds are at least C² in position: closed-form curves (orbit, xyz shake, half-sphere),
//! natural cubic splines (waypoints, TUM files), plus an optional band-limited handheld
//! perturbation (a sum of sinusoids). A speed factor rescales time: pose(t) = base(speed·t).
//! Orientation is look-at with world z up (camera optical frame: x right, y down, z forward)
//! or, for waypoints/TUM, a normalised quaternion spline.

use crate::error::{Result, SimError};
use crate::jet::{Jet, JetMat3, JetVec3};
use crate::rng::{RandomStream, Stream};
use crate::spline::CubicSpline;
use isotherm_sequence::Pose;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::path::PathBuf;

/// Named speed factors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SpeedName {
    /// 0.5×.
    Slow,
    /// 1×.
    Medium,
    /// 2×.
    Fast,
}

/// A time scale: a name or a positive factor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Speed {
    /// slow / medium / fast.
    Named(SpeedName),
    /// Any positive factor.
    Factor(f64),
}

impl Default for Speed {
    fn default() -> Self {
        Speed::Named(SpeedName::Medium)
    }
}

impl Speed {
    /// The factor.
    pub fn factor(self) -> f64 {
        match self {
            Speed::Named(SpeedName::Slow) => 0.5,
            Speed::Named(SpeedName::Medium) => 1.0,
            Speed::Named(SpeedName::Fast) => 2.0,
            Speed::Factor(f) => f,
        }
    }
}

/// A circle around a point, looking at it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrbitConfig {
    /// Centre of the circle (x, y) and the default look-at point, m.
    pub center_m: [f64; 3],
    /// Radius, m.
    pub radius_m: f64,
    /// Camera height (world z), m.
    pub height_m: f64,
    /// Time per revolution, s (negative: clockwise).
    pub period_s: f64,
    /// Start angle, degrees.
    #[serde(default)]
    pub phase_deg: f64,
    /// Look-at point (default `center_m`).
    #[serde(default)]
    pub look_at_m: Option<[f64; 3]>,
}

/// One timed waypoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time, s.
    pub t_s: f64,
    /// Camera position, m.
    pub position_m: [f64; 3],
    /// Look-at target (either this or `quaternion_xyzw`).
    #[serde(default)]
    pub look_at_m: Option<[f64; 3]>,
    /// world_from_camera rotation as x, y, z, w.
    #[serde(default)]
    pub quaternion_xyzw: Option<[f64; 4]>,
}

/// Timed waypoints through which a C² spline passes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointsConfig {
    /// At least two waypoints, strictly increasing in time, all with look-at or all with quaternions.
    pub points: Vec<Waypoint>,
}

/// Sinusoidal translation along x, y and z at fixed orientation (desk "xyz" sequences).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct XyzShakeConfig {
    /// Mean camera position, m.
    pub center_m: [f64; 3],
    /// Look-at point, m.
    pub look_at_m: [f64; 3],
    /// Amplitude per world axis, m.
    pub amplitude_m: [f64; 3],
    /// Frequency per world axis, Hz.
    pub frequency_hz: [f64; 3],
}

/// Motion over a half-sphere around a point, looking at it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalfSphereConfig {
    /// Centre and look-at point, m.
    pub center_m: [f64; 3],
    /// Radius, m.
    pub radius_m: f64,
    /// Azimuth period, s.
    pub azimuth_period_s: f64,
    /// Lowest elevation, degrees.
    pub elevation_min_deg: f64,
    /// Highest elevation, degrees (below 89).
    pub elevation_max_deg: f64,
    /// Elevation oscillation period, s.
    pub elevation_period_s: f64,
}

/// A TUM pose file (world_from_camera) fitted with C² splines.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TumConfig {
    /// The file (relative to the scenario file).
    pub path: PathBuf,
    /// Keep every n-th pose as a spline knot (default 1).
    #[serde(default = "one")]
    pub subsample: usize,
}

fn one() -> usize {
    1
}

/// Band-limited 6-DoF perturbation added to any base trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandheldConfig {
    /// RMS translation per axis, m.
    #[serde(default = "default_handheld_translation")]
    pub translation_rms_m: f64,
    /// RMS rotation per axis, degrees.
    #[serde(default = "default_handheld_rotation")]
    pub rotation_rms_deg: f64,
    /// Highest frequency, Hz (components are spread over [0.1, 1]× of it).
    #[serde(default = "default_handheld_bandwidth")]
    pub bandwidth_hz: f64,
    /// Sinusoids per axis.
    #[serde(default = "default_handheld_components")]
    pub components: usize,
}

fn default_handheld_translation() -> f64 {
    0.005
}
fn default_handheld_rotation() -> f64 {
    0.5
}
fn default_handheld_bandwidth() -> f64 {
    2.0
}
fn default_handheld_components() -> usize {
    6
}

/// `[trajectory]`: exactly one base kind, an optional handheld perturbation and a speed.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryConfig {
    /// slow / medium / fast or a factor.
    #[serde(default)]
    pub speed: Speed,
    /// Orbit base.
    pub orbit: Option<OrbitConfig>,
    /// Waypoint base.
    pub waypoints: Option<WaypointsConfig>,
    /// xyz-shake base.
    pub xyz_shake: Option<XyzShakeConfig>,
    /// Half-sphere base.
    pub half_sphere: Option<HalfSphereConfig>,
    /// TUM-file base.
    pub tum: Option<TumConfig>,
    /// Optional handheld perturbation.
    pub handheld: Option<HandheldConfig>,
}

/// The state of the camera at one instant (world frame z up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectorySample {
    /// Pose mapping camera-frame points into the world.
    pub world_from_camera: Pose,
    /// Velocity of the camera centre in the world frame, m/s.
    pub velocity_in_world_m_s: Vector3<f64>,
    /// Acceleration of the camera centre in the world frame, m/s².
    pub acceleration_in_world_m_s2: Vector3<f64>,
    /// Angular velocity in the camera frame, rad/s.
    pub angular_velocity_in_camera_rad_s: Vector3<f64>,
    /// Angular acceleration in the camera frame, rad/s².
    pub angular_acceleration_in_camera_rad_s2: Vector3<f64>,
}

enum Orientation {
    LookAt([CubicSpline; 3]),
    Quaternion([CubicSpline; 4]),
}

struct SplineBase {
    position: [CubicSpline; 3],
    orientation: Orientation,
}

enum Base {
    Orbit(OrbitConfig),
    Splines(Box<SplineBase>),
    XyzShake(XyzShakeConfig),
    HalfSphere(HalfSphereConfig),
}

struct Sinusoid {
    frequency_hz: f64,
    phase_rad: f64,
    amplitude: f64,
}

/// A continuous-time trajectory.
pub struct Trajectory {
    base: Base,
    speed: f64,
    handheld: Option<[Vec<Sinusoid>; 6]>,
}

fn vec3(v: [f64; 3]) -> JetVec3 {
    JetVec3::constant(v)
}

fn look_at(position: JetVec3, target: JetVec3) -> JetMat3 {
    let forward = target.minus(position).normalize();
    let up = vec3([0.0, 0.0, 1.0]);
    let right = forward.cross(up).normalize();
    let down = forward.cross(right);
    JetMat3::from_columns(right, down, forward)
}

impl Trajectory {
    /// Builds the trajectory; `tum_poses` supplies the parsed TUM file when that kind is used.
    pub fn new(config: &TrajectoryConfig, seed: u64, tum_poses: Option<&[isotherm_sequence::StampedPose]>) -> Result<Self> {
        let speed = config.speed.factor();
        if !(speed.is_finite() && speed > 0.0) {
            return Err(SimError::config("trajectory.speed", "must be slow, medium, fast or a positive number"));
        }
        let chosen = [
            config.orbit.is_some(),
            config.waypoints.is_some(),
            config.xyz_shake.is_some(),
            config.half_sphere.is_some(),
            config.tum.is_some(),
        ];
        if chosen.iter().filter(|&&c| c).count() != 1 {
            return Err(SimError::config(
                "trajectory",
                "give exactly one of [trajectory.orbit], .waypoints, .xyz_shake, .half_sphere, .tum",
            ));
        }
        let base = if let Some(o) = &config.orbit {
            positive("trajectory.orbit.radius_m", o.radius_m)?;
            if !(o.period_s.is_finite() && o.period_s != 0.0) {
                return Err(SimError::config("trajectory.orbit.period_s", "must be non-zero"));
            }
            Base::Orbit(o.clone())
        } else if let Some(w) = &config.waypoints {
            waypoint_base(w)?
        } else if let Some(x) = &config.xyz_shake {
            Base::XyzShake(x.clone())
        } else if let Some(h) = &config.half_sphere {
            positive("trajectory.half_sphere.radius_m", h.radius_m)?;
            positive("trajectory.half_sphere.azimuth_period_s", h.azimuth_period_s)?;
            positive("trajectory.half_sphere.elevation_period_s", h.elevation_period_s)?;
            if !(h.elevation_min_deg >= 0.0 && h.elevation_min_deg <= h.elevation_max_deg && h.elevation_max_deg < 89.0) {
                return Err(SimError::config(
                    "trajectory.half_sphere.elevation_max_deg",
                    "need 0 <= elevation_min_deg <= elevation_max_deg < 89",
                ));
            }
            Base::HalfSphere(h.clone())
        } else {
            let poses = tum_poses.ok_or_else(|| SimError::config("trajectory.tum.path", "TUM poses not loaded"))?;
            let step = config.tum.as_ref().map_or(1, |t| t.subsample.max(1));
            tum_base(poses, step)?
        };
        let handheld = match &config.handheld {
            Some(h) => Some(handheld_components(h, seed)?),
            None => None,
        };
        let trajectory = Self { base, speed, handheld };
        Ok(trajectory)
    }

    /// Checks that the trajectory is defined and non-degenerate over [0, duration].
    pub fn validate(&self, duration_s: f64) -> Result<()> {
        let steps = 400;
        for i in 0..=steps {
            let t = duration_s * i as f64 / steps as f64;
            let (p, r) = self.eval(Jet::variable(t));
            let values = r.parts()[0];
            let finite = p.0.iter().all(|c| c.v.is_finite() && c.d.is_finite() && c.dd.is_finite())
                && values.iter().flatten().all(|v| v.is_finite());
            if !finite {
                return Err(SimError::config(
                    "trajectory",
                    format!("degenerate trajectory at t = {t:.3} s (camera at its look-at target, or looking straight up or down)"),
                ));
            }
        }
        Ok(())
    }

    fn eval(&self, t: Jet) -> (JetVec3, JetMat3) {
        let t = t.scale(self.speed);
        let (mut position, mut rotation) = match &self.base {
            Base::Orbit(o) => {
                let angle = (t * (TAU / o.period_s)) + o.phase_deg.to_radians();
                let p = JetVec3([
                    angle.cos() * o.radius_m + o.center_m[0],
                    angle.sin() * o.radius_m + o.center_m[1],
                    Jet::constant(o.height_m),
                ]);
                (p, look_at(p, vec3(o.look_at_m.unwrap_or(o.center_m))))
            }
            Base::Splines(splines) => {
                let (position, orientation) = (&splines.position, &splines.orientation);
                let p = JetVec3(std::array::from_fn(|i| position[i].eval(t)));
                let r = match orientation {
                    Orientation::LookAt(target) => look_at(p, JetVec3(std::array::from_fn(|i| target[i].eval(t)))),
                    Orientation::Quaternion(q) => JetMat3::from_quaternion(std::array::from_fn(|i| q[i].eval(t))),
                };
                (p, r)
            }
            Base::XyzShake(x) => {
                let p = JetVec3(std::array::from_fn(|i| (t * (TAU * x.frequency_hz[i])).sin() * x.amplitude_m[i] + x.center_m[i]));
                (p, look_at(p, vec3(x.look_at_m)))
            }
            Base::HalfSphere(h) => {
                let azimuth = t * (TAU / h.azimuth_period_s);
                let (e0, e1) = (h.elevation_min_deg.to_radians(), h.elevation_max_deg.to_radians());
                let elevation = (Jet::constant(1.0) - (t * (TAU / h.elevation_period_s)).cos()) * (0.5 * (e1 - e0)) + e0;
                let horizontal = elevation.cos() * h.radius_m;
                let p = JetVec3([
                    azimuth.cos() * horizontal + h.center_m[0],
                    azimuth.sin() * horizontal + h.center_m[1],
                    elevation.sin() * h.radius_m + h.center_m[2],
                ]);
                (p, look_at(p, vec3(h.center_m)))
            }
        };
        if let Some(axes) = &self.handheld {
            let wave = |components: &Vec<Sinusoid>| {
                components.iter().fold(Jet::constant(0.0), |acc, s| acc + (t * (TAU * s.frequency_hz) + s.phase_rad).sin() * s.amplitude)
            };
            let delta = JetVec3([wave(&axes[0]), wave(&axes[1]), wave(&axes[2])]);
            let phi = JetVec3([wave(&axes[3]), wave(&axes[4]), wave(&axes[5])]);
            position = position.plus(delta);
            rotation = rotation.mul(&JetMat3::exp_so3(phi));
        }
        (position, rotation)
    }

    /// Pose and exact derivatives at time `t_s`.
    pub fn sample(&self, t_s: f64) -> TrajectorySample {
        let (p, r) = self.eval(Jet::variable(t_s));
        let [pv, pd, pdd] = p.parts();
        let [rv, rd, rdd] = r.parts();
        let rot = Matrix3::from_fn(|i, j| rv[i][j]);
        let rot_d = Matrix3::from_fn(|i, j| rd[i][j]);
        let rot_dd = Matrix3::from_fn(|i, j| rdd[i][j]);
        let omega_hat = rot.transpose() * rot_d;
        let alpha_full = rot.transpose() * rot_dd;
        let alpha_hat = (alpha_full - alpha_full.transpose()) * 0.5;
        let vee =
            |m: &Matrix3<f64>| Vector3::new(0.5 * (m[(2, 1)] - m[(1, 2)]), 0.5 * (m[(0, 2)] - m[(2, 0)]), 0.5 * (m[(1, 0)] - m[(0, 1)]));
        // `rot` is orthonormal to rounding by construction; `Rotation3::from_matrix` would run an
        // iterative orthonormalisation from the identity that can land on the wrong rotation
        // for orientations far from it, so convert directly (Shepperd's trace method).
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot));
        TrajectorySample {
            world_from_camera: Pose::from_parts(Translation3::new(pv[0], pv[1], pv[2]), rotation),
            velocity_in_world_m_s: Vector3::from(pd),
            acceleration_in_world_m_s2: Vector3::from(pdd),
            angular_velocity_in_camera_rad_s: vee(&omega_hat),
            angular_acceleration_in_camera_rad_s2: vee(&alpha_hat),
        }
    }

    /// world_from_camera at `t_s` (cheaper call sites read the same thing).
    pub fn pose(&self, t_s: f64) -> Pose {
        self.sample(t_s).world_from_camera
    }
}

fn positive(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SimError::config(key, format!("must be positive, found {v}")))
    }
}

fn splines3(times: &[f64], values: &[[f64; 3]]) -> [CubicSpline; 3] {
    std::array::from_fn(|i| CubicSpline::natural(times, &values.iter().map(|v| v[i]).collect::<Vec<_>>()))
}

fn quaternion_splines(times: &[f64], rotations: &[UnitQuaternion<f64>]) -> [CubicSpline; 4] {
    let mut previous: Option<nalgebra::Quaternion<f64>> = None;
    let coeffs: Vec<[f64; 4]> = rotations
        .iter()
        .map(|q| {
            let mut q = *q.quaternion();
            if let Some(p) = previous {
                if p.dot(&q) < 0.0 {
                    q = -q;
                }
            }
            previous = Some(q);
            [q.w, q.i, q.j, q.k]
        })
        .collect();
    std::array::from_fn(|i| CubicSpline::natural(times, &coeffs.iter().map(|c| c[i]).collect::<Vec<_>>()))
}

fn waypoint_base(w: &WaypointsConfig) -> Result<Base> {
    if w.points.len() < 2 {
        return Err(SimError::config("trajectory.waypoints.points", "need at least two waypoints"));
    }
    for (i, pair) in w.points.windows(2).enumerate() {
        if !(pair[1].t_s > pair[0].t_s) {
            return Err(SimError::config(format!("trajectory.waypoints.points[{}].t_s", i + 1), "waypoint times must strictly increase"));
        }
    }
    let times: Vec<f64> = w.points.iter().map(|p| p.t_s).collect();
    let positions: Vec<[f64; 3]> = w.points.iter().map(|p| p.position_m).collect();
    let orientation = if w.points.iter().all(|p| p.look_at_m.is_some() && p.quaternion_xyzw.is_none()) {
        let targets: Vec<[f64; 3]> = w.points.iter().filter_map(|p| p.look_at_m).collect();
        Orientation::LookAt(splines3(&times, &targets))
    } else if w.points.iter().all(|p| p.quaternion_xyzw.is_some() && p.look_at_m.is_none()) {
        let mut rotations = Vec::new();
        for (i, p) in w.points.iter().enumerate() {
            let [x, y, z, qw] = p.quaternion_xyzw.unwrap_or([0.0, 0.0, 0.0, 1.0]);
            let q = nalgebra::Quaternion::new(qw, x, y, z);
            if !(q.norm() > 1e-9) {
                return Err(SimError::config(format!("trajectory.waypoints.points[{i}].quaternion_xyzw"), "zero quaternion"));
            }
            rotations.push(UnitQuaternion::from_quaternion(q));
        }
        Orientation::Quaternion(quaternion_splines(&times, &rotations))
    } else {
        return Err(SimError::config(
            "trajectory.waypoints.points",
            "give every waypoint either look_at_m or quaternion_xyzw (not both, not mixed)",
        ));
    };
    Ok(Base::Splines(Box::new(SplineBase { position: splines3(&times, &positions), orientation })))
}

fn tum_base(poses: &[isotherm_sequence::StampedPose], step: usize) -> Result<Base> {
    let kept: Vec<_> = poses.iter().step_by(step).collect();
    if kept.len() < 2 {
        return Err(SimError::config("trajectory.tum.path", "need at least two poses"));
    }
    let t0 = kept[0].timestamp_ns;
    let times: Vec<f64> = kept.iter().map(|p| (p.timestamp_ns - t0) as f64 * 1e-9).collect();
    if times.windows(2).any(|w| !(w[1] > w[0])) {
        return Err(SimError::config("trajectory.tum.path", "timestamps must strictly increase"));
    }
    let positions: Vec<[f64; 3]> = kept.iter().map(|p| p.pose.translation.vector.into()).collect();
    let rotations: Vec<_> = kept.iter().map(|p| p.pose.rotation).collect();
    Ok(Base::Splines(Box::new(SplineBase {
        position: splines3(&times, &positions),
        orientation: Orientation::Quaternion(quaternion_splines(&times, &rotations)),
    })))
}

fn handheld_components(h: &HandheldConfig, seed: u64) -> Result<[Vec<Sinusoid>; 6]> {
    positive("trajectory.handheld.bandwidth_hz", h.bandwidth_hz)?;
    if h.components == 0 {
        return Err(SimError::config("trajectory.handheld.components", "must be at least 1"));
    }
    if !(h.translation_rms_m >= 0.0 && h.rotation_rms_deg >= 0.0) {
        return Err(SimError::config("trajectory.handheld", "RMS amplitudes must be non-negative"));
    }
    let stream = RandomStream::new(seed, Stream::Handheld);
    let per_component = (2.0 / h.components as f64).sqrt();
    Ok(std::array::from_fn(|axis| {
        let rms = if axis < 3 { h.translation_rms_m } else { h.rotation_rms_deg.to_radians() };
        let s = stream.substream(axis as u64);
        (0..h.components)
            .map(|k| Sinusoid {
                frequency_hz: h.bandwidth_hz * (0.1 + 0.9 * s.uniform(3 * k as u64)),
                phase_rad: TAU * s.uniform(3 * k as u64 + 1),
                amplitude: rms * per_component,
            })
            .collect()
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn orbit_handheld() -> Trajectory {
        let config = TrajectoryConfig {
            orbit: Some(OrbitConfig {
                center_m: [0.0, 0.0, 1.0],
                radius_m: 2.0,
                height_m: 1.5,
                period_s: 10.0,
                phase_deg: 0.0,
                look_at_m: None,
            }),
            handheld: Some(HandheldConfig { translation_rms_m: 0.01, rotation_rms_deg: 1.0, bandwidth_hz: 2.0, components: 4 }),
            speed: Speed::Factor(1.3),
            ..Default::default()
        };
        Trajectory::new(&config, 3, None).unwrap()
    }

    #[test]
    fn derivatives_match_finite_differences_of_the_pose() {
        let traj = orbit_handheld();
        let h = 1e-5;
        for &t in &[0.3, 2.0, 7.7] {
            let s = traj.sample(t);
            let (a, b) = (traj.pose(t - h), traj.pose(t + h));
            let v = (b.translation.vector - a.translation.vector) / (2.0 * h);
            assert!((v - s.velocity_in_world_m_s).norm() < 1e-6);
            let acc = (b.translation.vector - 2.0 * s.world_from_camera.translation.vector + a.translation.vector) / (h * h);
            assert!((acc - s.acceleration_in_world_m_s2).norm() < 1e-3);
            let omega = (a.rotation.inverse() * b.rotation).scaled_axis() / (2.0 * h);
            assert!((omega - s.angular_velocity_in_camera_rad_s).norm() < 1e-6, "{omega} {}", s.angular_velocity_in_camera_rad_s);
            let alpha =
                (traj.sample(t + h).angular_velocity_in_camera_rad_s - traj.sample(t - h).angular_velocity_in_camera_rad_s) / (2.0 * h);
            assert!((alpha - s.angular_acceleration_in_camera_rad_s2).norm() < 1e-5);
        }
    }

    #[test]
    fn look_at_points_the_optical_axis_at_the_target() {
        let config = TrajectoryConfig {
            orbit: Some(OrbitConfig {
                center_m: [1.0, 2.0, 1.0],
                radius_m: 2.0,
                height_m: 1.0,
                period_s: 10.0,
                phase_deg: 30.0,
                look_at_m: None,
            }),
            ..Default::default()
        };
        let pose = Trajectory::new(&config, 0, None).unwrap().pose(1.0);
        let target_in_camera = pose.inverse_transform_point(&nalgebra::Point3::new(1.0, 2.0, 1.0));
        assert!(target_in_camera.x.abs() < 1e-12 && target_in_camera.y.abs() < 1e-12 && target_in_camera.z > 0.0);
        // y (down) points to -z in the world for a level camera.
        assert!((pose.rotation * Vector3::y()).z < -0.99);
    }

    #[test]
    fn tum_spline_passes_through_the_poses() {
        let poses: Vec<isotherm_sequence::StampedPose> = (0..8)
            .map(|i| {
                let t = i as f64 * 0.2;
                isotherm_sequence::StampedPose {
                    timestamp_ns: (1e9 + t * 1e9) as i64,
                    pose: Pose::from_parts(
                        Translation3::new(t.sin(), t * 0.3, 1.0),
                        UnitQuaternion::from_euler_angles(0.1 * t, -0.2 * t, 0.5 * t),
                    ),
                }
            })
            .collect();
        let config = TrajectoryConfig { tum: Some(TumConfig { path: "x.tum".into(), subsample: 1 }), ..Default::default() };
        let traj = Trajectory::new(&config, 0, Some(&poses)).unwrap();
        for (i, p) in poses.iter().enumerate() {
            let q = traj.pose(i as f64 * 0.2);
            assert!((q.translation.vector - p.pose.translation.vector).norm() < 1e-9);
            assert!(q.rotation.angle_to(&p.pose.rotation) < 1e-9);
        }
    }

    #[test]
    fn half_sphere_stays_on_the_sphere_looking_at_its_centre_within_the_elevation_band() {
        let config = TrajectoryConfig {
            half_sphere: Some(HalfSphereConfig {
                center_m: [1.0, -1.0, 0.5],
                radius_m: 2.0,
                azimuth_period_s: 8.0,
                elevation_min_deg: 10.0,
                elevation_max_deg: 60.0,
                elevation_period_s: 5.0,
            }),
            ..Default::default()
        };
        let traj = Trajectory::new(&config, 0, None).unwrap();
        traj.validate(10.0).unwrap();
        let center = nalgebra::Point3::new(1.0, -1.0, 0.5);
        for i in 0..50 {
            let pose = traj.pose(i as f64 * 0.2);
            let offset = pose.translation.vector - center.coords;
            assert!((offset.norm() - 2.0).abs() < 1e-9);
            let elevation = (offset.z / 2.0).asin().to_degrees();
            assert!((10.0 - 1e-9..=60.0 + 1e-9).contains(&elevation), "{elevation}");
            let c = pose.inverse_transform_point(&center);
            assert!(c.x.abs() < 1e-9 && c.y.abs() < 1e-9 && c.z > 0.0, "{c:?} at {i}");
        }
    }
}
