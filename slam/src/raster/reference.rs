//! The brute-force reference renderer: every pixel blends every projected Gaussian, sorted by
//! (depth, index), with the same per-pixel rules as the tiled renderer and no tiles at all.
//! It is slow and obviously right, the oracle of the tiled renderer's tests; it also reports
//! which (pixel, Gaussian) pairs were blended, so finite-difference tests can tell when a
//! step crosses a discontinuity (α reaching 1/255 or the 1e-4 transmittance stop).

use crate::raster::blend::alpha_at;
use crate::raster::camera::View;
use crate::raster::gaussians::GaussianMap;
use crate::raster::projection::{project, CameraParams};
use crate::raster::T_MIN;
use crate::real::Real;

/// Reference images and the blended pairs.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceRender<R: Real> {
    /// Intensity.
    pub intensity: Vec<R>,
    /// Depth.
    pub depth: Vec<R>,
    /// Opacity.
    pub opacity: Vec<R>,
    /// Per pixel, the Gaussians blended (front to back).
    pub blended: Vec<Vec<u32>>,
}

/// Renders by brute force.
pub fn render<R: Real>(map: &GaussianMap<R>, view: &View) -> ReferenceRender<R> {
    let cam = CameraParams::<R>::new(view);
    let [w, h] = cam.size;
    let mut splats: Vec<(u32, crate::raster::projection::Splat<R>)> =
        (0..map.len()).filter_map(|i| project(map, i, &cam).map(|s| (i as u32, s))).collect();
    splats.sort_by(|a, b| a.1.depth.partial_cmp(&b.1.depth).unwrap_or(std::cmp::Ordering::Equal).then(a.0.cmp(&b.0)));
    let n = w * h;
    let mut out = ReferenceRender {
        intensity: vec![R::zero(); n],
        depth: vec![R::zero(); n],
        opacity: vec![R::zero(); n],
        blended: vec![Vec::new(); n],
    };
    for py in 0..h {
        for px in 0..w {
            let p = py * w + px;
            let mut t = R::one();
            for (id, s) in &splats {
                let Some((alpha, ..)) = alpha_at(s, px, py) else { continue };
                let t_next = t * (R::one() - alpha);
                if t_next < R::of(T_MIN) {
                    break;
                }
                out.intensity[p] += alpha * t * s.intensity;
                out.depth[p] += alpha * t * s.depth;
                out.blended[p].push(*id);
                t = t_next;
            }
            out.opacity[p] = R::one() - t;
        }
    }
    out
}
