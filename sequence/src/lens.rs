//! Lens distortion of the Kalibr `pinhole-radtan` model (OpenCV's k1, k2, p1, p2 without k3),
//! on normalised image coordinates (x, y) = (X/Z, Y/Z):
//!   r² = x² + y², radial = 1 + k1·r² + k2·r⁴,
//!   x_d = x·radial + 2·p1·x·y + p2·(r² + 2x²),  y_d = y·radial + p1·(r² + 2y²) + 2·p2·x·y.
//! The one definition the simulator (projecting, casting rays) and the SLAM (undistorting)
//! share.

/// Radial-tangential distortion coefficients, Kalibr order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Radtan {
    /// Radial, r².
    pub k1: f64,
    /// Radial, r⁴.
    pub k2: f64,
    /// Tangential.
    pub p1: f64,
    /// Tangential.
    pub p2: f64,
}

impl Radtan {
    /// From Kalibr's `distortion_coeffs: [k1, k2, p1, p2]`.
    pub fn from_coeffs(coeffs: [f64; 4]) -> Self {
        let [k1, k2, p1, p2] = coeffs;
        Self { k1, k2, p1, p2 }
    }

    /// Whether this is no distortion at all.
    pub fn is_identity(&self) -> bool {
        [self.k1, self.k2, self.p1, self.p2].iter().all(|&k| k == 0.0)
    }

    /// Distorts normalised coordinates: (x, y) → (x_d, y_d).
    pub fn distort(&self, x: f64, y: f64) -> [f64; 2] {
        let Self { k1, k2, p1, p2 } = *self;
        let r2 = x * x + y * y;
        let radial = 1.0 + k1 * r2 + k2 * r2 * r2;
        [x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x), y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y]
    }

    /// Undistorts: the normalised (x, y) whose distortion is (x_d, y_d), by Newton's method
    /// from (x_d, y_d) with a forward-difference Jacobian (at most 30 steps, stopping below
    /// 1e-14 in normalised units; converges for the distortion of real thermal lenses).
    pub fn undistort(&self, xd: f64, yd: f64) -> [f64; 2] {
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let [fxd, fyd] = self.distort(x, y);
            let (ex, ey) = (fxd - xd, fyd - yd);
            if ex.abs() < 1e-14 && ey.abs() < 1e-14 {
                break;
            }
            let h = 1e-7;
            let [ax, ay] = self.distort(x + h, y);
            let [bx, by] = self.distort(x, y + h);
            let (j00, j10, j01, j11) = ((ax - fxd) / h, (ay - fyd) / h, (bx - fxd) / h, (by - fyd) / h);
            let det = j00 * j11 - j01 * j10;
            x -= (j11 * ex - j01 * ey) / det;
            y -= (-j10 * ex + j00 * ey) / det;
        }
        [x, y]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distortion_matches_opencv_project_points_values() {
        // cv2.projectPoints of (0.3, -0.2, 1) with fx = fy = 1, c = 0, dist = (-0.3, 0.1, 1e-3, -2e-3, 0).
        let d = Radtan::from_coeffs([-0.3, 0.1, 1e-3, -2e-3]);
        let [x, y] = d.distort(0.3, -0.2);
        let r2: f64 = 0.13;
        let radial = 1.0 - 0.3 * r2 + 0.1 * r2 * r2;
        assert!((x - (0.3 * radial + 2.0 * 1e-3 * 0.3 * -0.2 - 2e-3 * (r2 + 0.18))).abs() < 1e-15);
        assert!((y - (-0.2 * radial + 1e-3 * (r2 + 0.08) + 2.0 * -2e-3 * 0.3 * -0.2)).abs() < 1e-15);
        assert_eq!(Radtan::from_coeffs([0.0; 4]).distort(0.3, -0.2), [0.3, -0.2]);
        assert!(Radtan::from_coeffs([0.0; 4]).is_identity() && !d.is_identity());
    }

    #[test]
    fn undistortion_inverts_distortion() {
        let d = Radtan::from_coeffs([-0.3, 0.1, 1e-3, -2e-3]);
        for (x, y) in [(0.0, 0.0), (0.3, -0.2), (-0.45, 0.35), (0.5, 0.4)] {
            let [xd, yd] = d.distort(x, y);
            let [ux, uy] = d.undistort(xd, yd);
            assert!((ux - x).abs() < 1e-12 && (uy - y).abs() < 1e-12, "({x}, {y}) -> ({ux}, {uy})");
        }
    }
}
