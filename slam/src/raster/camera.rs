//! The camera a map is rendered from: pinhole intrinsics (optical frame x right, y down,
//! z forward; pixel centres at integer + ½) and the pose `camera_from_world` in f64.

use isotherm_sequence::Pose;

/// Pinhole intrinsics and image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length x, px.
    pub fx: f64,
    /// Focal length y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

impl Intrinsics {
    /// Intrinsics from a horizontal field of view, principal point at the centre.
    pub fn from_hfov(width: usize, height: usize, hfov_deg: f64) -> Self {
        let fx = 0.5 * width as f64 / (0.5 * hfov_deg.to_radians()).tan();
        Self { fx, fy: fx, cx: 0.5 * width as f64, cy: 0.5 * height as f64, width, height }
    }
}

/// A view: intrinsics and `camera_from_world`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Maps world points into the camera frame.
    pub camera_from_world: Pose,
}

/// Near plane, m: Gaussians whose centre is closer are culled.
pub const NEAR_M: f64 = 0.01;
