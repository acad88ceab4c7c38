//! The microbolometer-aware render and its backward pass, generic over any
//! [`Rasterizer`] and over the scalar type (f32 in production, f64 for the finite-difference
//! tests).
//!
//! Forward: the L rasters R_l = R(T(t_l)) are rendered in parallel (rayon), then each raw pixel
//! combines its L × 4 bilinear taps, n̂_p = Σ_l w_{p,l} Σ_k b_{p,k}·R_l(q_{p,k}) + o_p(t) + g(t).
//! Backward: ∂L/∂R_l(q) = Σ_{(p, b) ∈ taps⁻¹(q)} b·w_{p,l}·∂L/∂n̂_p is a gather over the
//! precomputed transpose (parallel over raster rows, each sum in increasing raw-pixel order),
//! then each raster's backward runs in parallel; map gradients are summed over l = 0 … L − 1
//! in that order, so results do not depend on the thread count.

use super::fpn::{OffsetGradients, SensorOffsets};
use super::weights::PixelWeights;
use super::{MicrobolometerError, Result};
use crate::raster::camera::{Intrinsics, View};
use crate::raster::gaussians::GaussianMap;
use crate::raster::{PixelGrads, Rasterizer, Render};
use crate::real::Real;
use isotherm_sequence::Pose;
use rayon::prelude::*;

/// One frame to render: the raster intrinsics, the pose at each raster time and the frame time.
#[derive(Debug, Clone, Copy)]
pub struct FrameInput<'a, T: Real> {
    /// Pinhole intrinsics of the rasters (the weights' raster grid).
    pub intrinsics: Intrinsics,
    /// camera_from_world at each raster time (`weights.schedule.offsets_s`), L poses.
    pub poses: &'a [Pose],
    /// Time at which the offsets o_p(t) + g(t) are evaluated (the first pixel's readout), ns.
    pub timestamp_ns: i64,
    /// The offset splines; `None` renders without offsets.
    pub offsets: Option<&'a SensorOffsets<T>>,
}

/// A rendered raw frame and what the backward pass needs.
#[derive(Debug, Clone)]
pub struct MicrobolometerRender<T: Real> {
    /// Raw columns.
    pub width: usize,
    /// Raw rows.
    pub height: usize,
    /// n̂: the blurred, rolling-shutter, distorted image plus offsets (row-major).
    pub image: Vec<T>,
    /// Σ_l w_{p,l}·R_l: the same without offsets.
    pub clean: Vec<T>,
    /// The L sharp rasters.
    pub rasters: Vec<Render<T>>,
}

/// Gradients of a loss w.r.t. everything the render depends on.
#[derive(Debug, Clone, PartialEq)]
pub struct MicrobolometerGradients<T: Real> {
    /// ∂L/∂ each map parameter, summed over the rasters.
    pub map: GaussianMap<T>,
    /// ∂L/∂(ρ, θ) of each raster pose, left perturbation camera_from_world ← exp(δ)·camera_from_world
    /// (as [`crate::raster::Gradients::pose`]).
    pub poses: Vec<[f64; 6]>,
    /// ∂L/∂ offset control points (zero-length when rendered without offsets).
    pub offsets: OffsetGradients<T>,
}

fn check_frame<T: Real>(weights: &PixelWeights, frame: &FrameInput<T>) -> Result<()> {
    weights.check_intrinsics(&frame.intrinsics)?;
    if frame.poses.len() != weights.num_rasters() {
        return Err(MicrobolometerError::SizeMismatch { what: "raster poses", expected: weights.num_rasters(), found: frame.poses.len() });
    }
    if let Some(o) = frame.offsets {
        let n = weights.raw_width * weights.raw_height;
        if o.intensity.channels != 1 {
            return Err(MicrobolometerError::SizeMismatch { what: "intensity spline channels", expected: 1, found: o.intensity.channels });
        }
        if o.fpn.channels != n {
            return Err(MicrobolometerError::SizeMismatch { what: "FPN spline channels (raw pixels)", expected: n, found: o.fpn.channels });
        }
    }
    Ok(())
}

/// Σ_l w_{p,l} Σ_k b_{p,k}·R_l(q_{p,k}) for every raw pixel.
pub fn combine<T: Real>(weights: &PixelWeights, rasters: &[&[T]]) -> Vec<T> {
    let (w, l) = (weights.raw_width, weights.num_rasters());
    let mut out = vec![T::zero(); w * weights.raw_height];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            let p = y * w + x;
            let (taps, b) = (&weights.taps[p], &weights.tap_weights[p]);
            let mut acc = T::zero();
            for (i, r) in rasters.iter().enumerate() {
                let mut s = T::zero();
                for k in 0..4 {
                    s += T::of(b[k]) * r[taps[k] as usize];
                }
                acc += T::of(weights.temporal[p * l + i]) * s;
            }
            *o = acc;
        }
    });
    out
}

/// The adjoint of [`combine`]: ∂L/∂R_l for every raster given ∂L/∂n̂.
pub fn combine_backward<T: Real>(weights: &PixelWeights, grad_image: &[T]) -> Vec<Vec<T>> {
    let (rw, l) = (weights.raster_width, weights.num_rasters());
    let n = rw * weights.raster_height;
    // Raster-pixel-major L values, then split per raster.
    let mut interleaved = vec![T::zero(); n * l];
    interleaved.par_chunks_mut(rw * l).enumerate().for_each(|(y, row)| {
        for x in 0..rw {
            let q = y * rw + x;
            let acc = &mut row[x * l..(x + 1) * l];
            let range = weights.transpose_start[q] as usize..weights.transpose_start[q + 1] as usize;
            for e in &weights.transpose[range] {
                let p = e.raw as usize;
                let g = T::of(e.weight) * grad_image[p];
                for i in 0..l {
                    acc[i] += T::of(weights.temporal[p * l + i]) * g;
                }
            }
        }
    });
    (0..l).map(|i| (0..n).map(|q| interleaved[q * l + i]).collect()).collect()
}

/// Renders a frame. Errors on mismatched sizes (intrinsics vs weights, L poses, FPN channels)
/// and on a timestamp outside the offset splines.
pub fn render<T: Real, Ras: Rasterizer<T> + Sync + ?Sized>(
    rasterizer: &Ras,
    map: &GaussianMap<T>,
    weights: &PixelWeights,
    frame: &FrameInput<T>,
) -> Result<MicrobolometerRender<T>> {
    check_frame(weights, frame)?;
    let offsets = frame.offsets.map(|o| o.eval(frame.timestamp_ns)).transpose()?;
    let raster_views: Vec<View> = frame.poses.iter().map(|pose| View { intrinsics: frame.intrinsics, camera_from_world: *pose }).collect();
    let rasters: Vec<Render<T>> = rasterizer.render_views(map, &raster_views)?;
    let views: Vec<&[T]> = rasters.iter().map(|r| r.intensity.as_slice()).collect();
    let clean = combine(weights, &views);
    let image = match &offsets {
        Some(o) => clean.iter().zip(o).map(|(&c, &o)| c + o).collect(),
        None => clean.clone(),
    };
    Ok(MicrobolometerRender { width: weights.raw_width, height: weights.raw_height, image, clean, rasters })
}

/// `acc += g` element-wise over every map buffer.
fn add_map<T: Real>(acc: &mut GaussianMap<T>, g: &GaussianMap<T>) {
    fn add<T: Real, const N: usize>(a: &mut [[T; N]], b: &[[T; N]]) {
        a.par_iter_mut().zip(b).with_min_len(4096).for_each(|(x, y)| {
            for k in 0..N {
                x[k] += y[k];
            }
        });
    }
    add(&mut acc.means, &g.means);
    add(&mut acc.log_scales, &g.log_scales);
    add(&mut acc.rotations, &g.rotations);
    acc.opacity_logits.par_iter_mut().zip(&g.opacity_logits).with_min_len(4096).for_each(|(x, y)| *x += *y);
    acc.intensities.par_iter_mut().zip(&g.intensities).with_min_len(4096).for_each(|(x, y)| *x += *y);
}

/// Gradients of a loss given ∂L/∂n̂ (`grad_image`, raw pixels) on `out`, the [`render`] of
/// the same rasterizer, map, weights and frame.
pub fn backward<T: Real, Ras: Rasterizer<T> + Sync + ?Sized>(
    rasterizer: &Ras,
    map: &GaussianMap<T>,
    weights: &PixelWeights,
    frame: &FrameInput<T>,
    out: &MicrobolometerRender<T>,
    grad_image: &[T],
) -> Result<MicrobolometerGradients<T>> {
    check_frame(weights, frame)?;
    let n = weights.raw_width * weights.raw_height;
    if grad_image.len() != n {
        return Err(MicrobolometerError::SizeMismatch { what: "image gradient", expected: n, found: grad_image.len() });
    }
    if out.rasters.len() != frame.poses.len() {
        return Err(MicrobolometerError::SizeMismatch {
            what: "rasters of the render",
            expected: frame.poses.len(),
            found: out.rasters.len(),
        });
    }
    let offsets = match frame.offsets {
        Some(o) => {
            let mut g = o.zero_gradients();
            o.accumulate_gradient(frame.timestamp_ns, grad_image, &mut g)?;
            g
        }
        None => OffsetGradients { fpn: Vec::new(), intensity: Vec::new() },
    };
    let per_raster = combine_backward(weights, grad_image);
    let grads: Vec<_> = frame
        .poses
        .par_iter()
        .zip(&out.rasters)
        .zip(&per_raster)
        .map(|((pose, r), g)| {
            let view = View { intrinsics: frame.intrinsics, camera_from_world: *pose };
            rasterizer.backward(map, &view, r, &PixelGrads { intensity: g, ..Default::default() })
        })
        .collect();
    let mut iter = grads.into_iter();
    let first = iter.next().ok_or(MicrobolometerError::NoRasters)??;
    let mut poses = vec![first.pose];
    let mut total = first.map;
    for g in iter {
        let g = g?;
        add_map(&mut total, &g.map);
        poses.push(g.pose);
    }
    Ok(MicrobolometerGradients { map: total, poses, offsets })
}
