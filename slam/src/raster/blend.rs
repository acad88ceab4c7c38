//! The per-pixel α-blending rules (Kerbl et al. 2023, Eq. 3) shared by every kernel:
//! α_i = min(0.99, o_i·exp(−½ dᵀQ_i d)), skipped when α_i < 1/255 or the exponent is positive
//! or below the splat's cut-off; a pixel stops (without blending i) once T·(1 − α_i) < 1e-4.
//! Forward and backward, scalar and SIMD, all decide through these definitions, so they make
//! identical decisions.

use super::projection::Splat;
use super::tiles::{TileLists, TILE};
use crate::real::Real;

/// Transmittance below which a pixel stops.
pub const T_MIN: f64 = 1e-4;
/// Smallest α that is blended.
pub const ALPHA_MIN: f64 = 1.0 / 255.0;
/// Largest α.
pub const ALPHA_MAX: f64 = 0.99;

/// Evaluates a splat at a pixel: (α, G, clamped), or `None` when skipped.
#[inline(always)]
pub fn alpha_at<R: Real>(s: &Splat<R>, px: usize, py: usize) -> Option<(R, R, R, R, bool)> {
    let dx = R::of(px as f64 + 0.5) - s.mean2d[0];
    let dy = R::of(py as f64 + 0.5) - s.mean2d[1];
    let power = -R::of(0.5) * (s.conic[0] * dx * dx + s.conic[2] * dy * dy) - s.conic[1] * dx * dy;
    if power > R::zero() || power < s.power_min {
        return None;
    }
    let gauss = power.exp();
    let raw = s.opacity * gauss;
    if raw < R::of(ALPHA_MIN) {
        return None;
    }
    let max = R::of(ALPHA_MAX);
    Some(if raw > max { (max, gauss, dx, dy, true) } else { (raw, gauss, dx, dy, false) })
}

pub(crate) fn tile_origin(tiles: &TileLists, t: usize) -> (usize, usize) {
    ((t % tiles.tiles_x) * TILE, (t / tiles.tiles_x) * TILE)
}

/// One tile's forward outputs (row-major 16×16, lanes outside the image unused).
pub(crate) struct TileForward<R: Real> {
    pub(crate) color: [R; TILE * TILE],
    pub(crate) depth: [R; TILE * TILE],
    pub(crate) t: [R; TILE * TILE],
    pub(crate) n: [u32; TILE * TILE],
}

impl<R: Real> TileForward<R> {
    pub(crate) fn empty() -> Self {
        Self { color: [R::zero(); TILE * TILE], depth: [R::zero(); TILE * TILE], t: [R::one(); TILE * TILE], n: [0; TILE * TILE] }
    }
}
