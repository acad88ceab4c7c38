//! Pinhole camera with radial-tangential distortion (Kalibr `pinhole-radtan`, OpenCV's
//! k1, k2, p1, p2). Pixel centres sit at integer coordinates; the optical frame is x right,
//! y down, z forward. Rays are precomputed once per pixel (and per sub-pixel sample) by
//! inverting the distortion with Newton iterations.

use crate::error::{Result, SimError};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Intrinsics and distortion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeRadtan {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// fx, fy, cx, cy in pixels.
    pub intrinsics: [f64; 4],
    /// k1, k2, p1, p2.
    pub distortion: [f64; 4],
}

/// `[camera]` geometry keys (also used by the depth sensor, which is registered to it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraGeometryConfig {
    /// Columns (Boson 320: 320).
    pub width: usize,
    /// Rows (Boson 320: 256).
    pub height: usize,
    /// Horizontal field of view, degrees, used when `intrinsics` is absent.
    pub hfov_deg: f64,
    /// Explicit fx, fy, cx, cy.
    pub intrinsics: Option<[f64; 4]>,
    /// k1, k2, p1, p2.
    pub distortion: [f64; 4],
}

impl Default for CameraGeometryConfig {
    fn default() -> Self {
        Self { width: 320, height: 256, hfov_deg: 50.0, intrinsics: None, distortion: [-0.08, 0.02, 0.0005, -0.0003] }
    }
}

impl PinholeRadtan {
    /// Builds the camera from its configuration.
    pub fn from_config(c: &CameraGeometryConfig) -> Result<Self> {
        if c.width == 0 || c.height == 0 || c.width > 8192 || c.height > 8192 {
            return Err(SimError::config(
                "camera.width",
                format!("resolution must be in 1..=8192 per side, found {}x{}", c.width, c.height),
            ));
        }
        let intrinsics = match c.intrinsics {
            Some(k) => {
                if !(k[0] > 0.0 && k[1] > 0.0 && k.iter().all(|v| v.is_finite())) {
                    return Err(SimError::config("camera.intrinsics", "fx and fy must be positive"));
                }
                k
            }
            None => {
                if !(c.hfov_deg > 1.0 && c.hfov_deg < 170.0) {
                    return Err(SimError::config("camera.hfov_deg", format!("must be in (1, 170), found {}", c.hfov_deg)));
                }
                let f = 0.5 * c.width as f64 / (0.5 * c.hfov_deg.to_radians()).tan();
                [f, f, 0.5 * (c.width as f64 - 1.0), 0.5 * (c.height as f64 - 1.0)]
            }
        };
        if c.distortion.iter().any(|d| !d.is_finite() || d.abs() > 2.0) {
            return Err(SimError::config("camera.distortion", "coefficients must be finite and |k| <= 2"));
        }
        Ok(Self { width: c.width, height: c.height, intrinsics, distortion: c.distortion })
    }

    /// Applies radtan distortion to normalised coordinates.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let [xd, yd] = isotherm_sequence::lens::Radtan::from_coeffs(self.distortion).distort(x, y);
        (xd, yd)
    }

    /// Projects a camera-frame point to pixel coordinates (None behind the camera).
    pub fn project(&self, point_in_camera: &Vector3<f64>) -> Option<(f64, f64)> {
        if point_in_camera.z <= 1e-9 {
            return None;
        }
        let (xd, yd) = self.distort(point_in_camera.x / point_in_camera.z, point_in_camera.y / point_in_camera.z);
        let [fx, fy, cx, cy] = self.intrinsics;
        Some((fx * xd + cx, fy * yd + cy))
    }

    /// The unit ray direction in the camera frame through pixel coordinates (u, v).
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let [fx, fy, cx, cy] = self.intrinsics;
        let (xd, yd) = ((u - cx) / fx, (v - cy) / fy);
        let [x, y] = isotherm_sequence::lens::Radtan::from_coeffs(self.distortion).undistort(xd, yd);
        Vector3::new(x, y, 1.0).normalize()
    }
}

/// Per-pixel rays: the pixel-centre ray and `n×n` stratified sub-pixel rays.
#[derive(Debug, Clone)]
pub struct RayTable {
    /// Sub-pixel samples per pixel.
    pub samples_per_pixel: usize,
    /// Centre rays, row-major.
    pub centre: Vec<Vector3<f64>>,
    /// Sub-pixel rays, `samples_per_pixel` per pixel, row-major.
    pub samples: Vec<Vector3<f64>>,
}

impl RayTable {
    /// Precomputes rays; `grid` is the sub-pixel grid side (samples per pixel = grid²).
    pub fn new(camera: &PinholeRadtan, grid: usize) -> Self {
        let grid = grid.max(1);
        let mut centre = Vec::with_capacity(camera.width * camera.height);
        let mut samples = Vec::with_capacity(camera.width * camera.height * grid * grid);
        for v in 0..camera.height {
            for u in 0..camera.width {
                centre.push(camera.ray(u as f64, v as f64));
                for sy in 0..grid {
                    for sx in 0..grid {
                        let du = (sx as f64 + 0.5) / grid as f64 - 0.5;
                        let dv = (sy as f64 + 0.5) / grid as f64 - 0.5;
                        samples.push(camera.ray(u as f64 + du, v as f64 + dv));
                    }
                }
            }
        }
        Self { samples_per_pixel: grid * grid, centre, samples }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ray_inverts_projection() {
        let camera = PinholeRadtan::from_config(&CameraGeometryConfig::default()).unwrap();
        for &(u, v) in &[(0.0, 0.0), (319.0, 255.0), (160.3, 17.9)] {
            let ray = camera.ray(u, v);
            let (pu, pv) = camera.project(&(ray * 3.0)).unwrap();
            assert!((pu - u).abs() < 1e-8 && (pv - v).abs() < 1e-8, "{u},{v} -> {pu},{pv}");
        }
    }
}
