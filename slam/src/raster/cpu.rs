//! The CPU backend: tiled front-to-back rasterisation of projected Gaussians (Kerbl et al.
//! 2023, Eq. 3) and its backward pass.
//!
//! Per pixel (centre x + ½, y + ½), over the tile's depth-sorted splats, with the rules of
//! [`super::blend`]: C = Σ c_i α_i T_i, D = Σ z_i α_i T_i, A = Σ α_i T_i = 1 − T_end, with
//! T_i = Π_{j<i}(1 − α_j). Backward walks each pixel back to front, recovering
//! T_i = T_{i+1}/(1 − α_i) and using
//!   ∂X/∂α_i = T_i (x_i − S_i), S_{i−1} = α_i x_i + (1 − α_i) S_i  (X ∈ {C, D, A}, x_A = 1).
//! Tiles run in parallel (rayon); per-splat gradients are summed tile by tile in a fixed order
//! and the pose gradient over fixed chunks, so results do not depend on the thread count.
//! f32 tiles run the 8-lane kernels of `simd`, f64 tiles the scalar kernels here (the
//! finite-difference tests check the f64 path, and the f32 one is tested against it).

use super::blend::{alpha_at, tile_origin, TileForward, T_MIN};
use super::camera::View;
use super::gaussians::GaussianMap;
use super::projection::{project, project_backward, CameraParams, GaussianGrad, Splat, SplatGrad};
use super::tiles::{bin, pixel_box, PixelBox, TILE};
use super::{ForwardState, Gradients, PixelGrads, Rasterizer, Render};
use crate::error::Result;
use crate::real::Real;
use rayon::prelude::*;
use std::any::Any;

/// The multi-threaded CPU implementation.
#[derive(Debug, Clone, Copy, Default)]
pub struct CpuRasterizer;

/// Use the SIMD f32 kernels when `R` is f32, the scalar ones otherwise (f64).
fn forward_dispatch<R: Real>(state: &ForwardState<R>, t: usize, width: usize, height: usize) -> TileForward<R> {
    if let Some(s32) = (state as &dyn Any).downcast_ref::<ForwardState<f32>>() {
        let (ox, oy) = tile_origin(&s32.tiles, t);
        let out: Box<dyn Any> = Box::new(super::simd::forward_tile(s32, t, ox, oy, width, height));
        if let Ok(out) = out.downcast::<TileForward<R>>() {
            return *out;
        }
    }
    forward_tile(state, t, width, height)
}

fn backward_dispatch<R: Real>(render: &Render<R>, grads: &PixelGrads<R>, t: usize) -> Vec<SplatGrad<R>> {
    if let Some(r32) = (render as &dyn Any).downcast_ref::<Render<f32>>() {
        let (ox, oy) = tile_origin(&r32.state.tiles, t);
        let out: Box<dyn Any> = Box::new(super::simd::backward_tile(r32, grads.intensity, grads.depth, grads.opacity, t, ox, oy));
        if let Ok(out) = out.downcast::<Vec<SplatGrad<R>>>() {
            return *out;
        }
    }
    backward_tile(render, grads, t)
}

fn forward_tile<R: Real>(state: &ForwardState<R>, t: usize, width: usize, height: usize) -> TileForward<R> {
    let (ox, oy) = tile_origin(&state.tiles, t);
    let (tw, th) = ((width - ox).min(TILE), (height - oy).min(TILE));
    let mut out =
        TileForward { color: [R::zero(); TILE * TILE], depth: [R::zero(); TILE * TILE], t: [R::one(); TILE * TILE], n: [0; TILE * TILE] };
    let mut done = [false; TILE * TILE];
    let mut remaining = tw * th;
    let t_min = R::of(T_MIN);
    for (k, &v) in state.tiles.list(t).iter().enumerate() {
        let s = &state.splats[v as usize];
        let b = &state.boxes[v as usize];
        let (x0, x1) = ((b.x0 as usize).max(ox), (b.x1 as usize).min(ox + tw - 1));
        let (y0, y1) = ((b.y0 as usize).max(oy), (b.y1 as usize).min(oy + th - 1));
        for py in y0..=y1 {
            for px in x0..=x1 {
                let i = (py - oy) * TILE + (px - ox);
                if done[i] {
                    continue;
                }
                let Some((alpha, ..)) = alpha_at(s, px, py) else { continue };
                let t_next = out.t[i] * (R::one() - alpha);
                if t_next < t_min {
                    done[i] = true;
                    remaining -= 1;
                    continue;
                }
                let w = alpha * out.t[i];
                out.color[i] += w * s.intensity;
                out.depth[i] += w * s.depth;
                out.t[i] = t_next;
                out.n[i] = k as u32 + 1;
            }
        }
        if remaining == 0 {
            break;
        }
    }
    out
}

/// Projects every Gaussian; returns the visible ones with their boxes.
fn project_all<R: Real>(map: &GaussianMap<R>, cam: &CameraParams<R>) -> (Vec<u32>, Vec<Splat<R>>, Vec<PixelBox>) {
    // filter_map + unzip keep the index order on any number of threads.
    let (visible, rest): (Vec<u32>, Vec<(Splat<R>, PixelBox)>) = (0..map.len())
        .into_par_iter()
        .with_min_len(512)
        .filter_map(|i| project(map, i, cam).and_then(|s| pixel_box(&s, cam.size[0], cam.size[1]).map(|b| (i as u32, (s, b)))))
        .unzip();
    let (splats, boxes) = rest.into_par_iter().with_min_len(4096).unzip();
    (visible, splats, boxes)
}

impl CpuRasterizer {
    /// Renders intensity, depth and opacity (the CPU cannot fail to).
    pub fn render<R: Real>(&self, map: &GaussianMap<R>, view: &View) -> Render<R> {
        let cam = CameraParams::<R>::new(view);
        let [width, height] = cam.size;
        let (visible, splats, boxes) = project_all(map, &cam);
        let tiles = bin(&splats, &boxes, width, height);
        let mut state = ForwardState { visible, splats, boxes, tiles, t_final: Vec::new(), n_contrib: Vec::new(), gpu: None };
        let n_tiles = state.tiles.tiles_x * state.tiles.tiles_y;
        let results: Vec<TileForward<R>> = (0..n_tiles).into_par_iter().map(|t| forward_dispatch(&state, t, width, height)).collect();
        let n = width * height;
        let (mut intensity, mut depth, mut opacity) = (vec![R::zero(); n], vec![R::zero(); n], vec![R::zero(); n]);
        let (mut t_final, mut n_contrib) = (vec![R::one(); n], vec![0u32; n]);
        for (t, r) in results.iter().enumerate() {
            let (ox, oy) = tile_origin(&state.tiles, t);
            for ly in 0..(height - oy).min(TILE) {
                for lx in 0..(width - ox).min(TILE) {
                    let (i, p) = (ly * TILE + lx, (oy + ly) * width + ox + lx);
                    intensity[p] = r.color[i];
                    depth[p] = r.depth[i];
                    opacity[p] = R::one() - r.t[i];
                    t_final[p] = r.t[i];
                    n_contrib[p] = r.n[i];
                }
            }
        }
        state.t_final = t_final;
        state.n_contrib = n_contrib;
        Render { width, height, intensity, depth, opacity, state }
    }
}

impl<R: Real> Rasterizer<R> for CpuRasterizer {
    fn render(&self, map: &GaussianMap<R>, view: &View) -> Result<Render<R>> {
        Ok(CpuRasterizer::render(self, map, view))
    }

    fn backward(&self, map: &GaussianMap<R>, view: &View, render: &Render<R>, grads: &PixelGrads<R>) -> Result<Gradients<R>> {
        grads.planes(render)?;
        let cam = CameraParams::<R>::new(view);
        let state = &render.state;
        let n_tiles = state.tiles.tiles_x * state.tiles.tiles_y;
        let per_tile: Vec<Vec<SplatGrad<R>>> = (0..n_tiles).into_par_iter().map(|t| backward_dispatch(render, grads, t)).collect();
        let mut splat_grads = vec![SplatGrad::<R>::default(); state.splats.len()];
        for (t, local) in per_tile.iter().enumerate() {
            for (&v, g) in state.tiles.list(t).iter().zip(local) {
                let acc = &mut splat_grads[v as usize];
                for k in 0..2 {
                    acc.mean2d[k] += g.mean2d[k];
                }
                for k in 0..3 {
                    acc.conic[k] += g.conic[k];
                }
                acc.depth += g.depth;
                acc.opacity += g.opacity;
                acc.intensity += g.intensity;
            }
        }
        let gaussian_grads: Vec<GaussianGrad<R>> = state
            .visible
            .par_iter()
            .zip(&splat_grads)
            .with_min_len(512)
            .map(|(&i, g)| project_backward(map, i as usize, &cam, g))
            .collect();
        let zeros = GaussianMap {
            means: vec![[R::zero(); 3]; map.len()],
            log_scales: vec![[R::zero(); 3]; map.len()],
            rotations: vec![[R::zero(); 4]; map.len()],
            opacity_logits: vec![R::zero(); map.len()],
            intensities: vec![R::zero(); map.len()],
        };
        let mut out = Gradients { map: zeros, pose: [0.0; 6] };
        // Pose: fixed chunks summed in order (deterministic at any thread count).
        let partial: Vec<[f64; 6]> = gaussian_grads
            .par_chunks(1024)
            .map(|chunk| {
                let mut acc = [0.0; 6];
                for g in chunk {
                    for k in 0..6 {
                        acc[k] += g.pose[k].f64();
                    }
                }
                acc
            })
            .collect();
        for p in partial {
            for k in 0..6 {
                out.pose[k] += p[k];
            }
        }
        for (&i, g) in state.visible.iter().zip(&gaussian_grads) {
            let i = i as usize;
            out.map.means[i] = g.mean;
            out.map.log_scales[i] = g.log_scale;
            out.map.rotations[i] = g.rotation;
            out.map.opacity_logits[i] = g.opacity_logit;
            out.map.intensities[i] = g.intensity;
        }
        Ok(out)
    }
}

fn backward_tile<R: Real>(render: &Render<R>, grads: &PixelGrads<R>, t: usize) -> Vec<SplatGrad<R>> {
    let state = &render.state;
    let (width, height) = (render.width, render.height);
    let list = state.tiles.list(t);
    let mut local = vec![SplatGrad::<R>::default(); list.len()];
    let (ox, oy) = tile_origin(&state.tiles, t);
    let (tw, th) = ((width - ox).min(TILE), (height - oy).min(TILE));
    const N: usize = TILE * TILE;
    let (mut tr, mut s_c, mut s_d, mut s_a) = ([R::one(); N], [R::zero(); N], [R::zero(); N], [R::zero(); N]);
    let (mut g_c, mut g_d, mut g_a, mut n_c) = ([R::zero(); N], [R::zero(); N], [R::zero(); N], [0u32; N]);
    let mut max_n = 0;
    let read = |g: &[R], p: usize| if g.is_empty() { R::zero() } else { g[p] };
    for ly in 0..th {
        for lx in 0..tw {
            let (i, p) = (ly * TILE + lx, (oy + ly) * width + ox + lx);
            tr[i] = state.t_final[p];
            n_c[i] = state.n_contrib[p];
            g_c[i] = read(grads.intensity, p);
            g_d[i] = read(grads.depth, p);
            g_a[i] = read(grads.opacity, p);
            max_n = max_n.max(n_c[i] as usize);
        }
    }
    let half = R::of(0.5);
    for k in (0..max_n).rev() {
        let v = list[k] as usize;
        let s = &state.splats[v];
        let b = &state.boxes[v];
        let (x0, x1) = ((b.x0 as usize).max(ox), (b.x1 as usize).min(ox + tw - 1));
        let (y0, y1) = ((b.y0 as usize).max(oy), (b.y1 as usize).min(oy + th - 1));
        let acc = &mut local[k];
        for py in y0..=y1 {
            for px in x0..=x1 {
                let i = (py - oy) * TILE + (px - ox);
                if k as u32 >= n_c[i] {
                    continue;
                }
                let Some((alpha, gauss, dx, dy, clamped)) = alpha_at(s, px, py) else { continue };
                let one_minus = R::one() - alpha;
                let t_i = tr[i] / one_minus;
                let w = alpha * t_i;
                acc.intensity += g_c[i] * w;
                acc.depth += g_d[i] * w;
                let d_alpha = t_i * (g_c[i] * (s.intensity - s_c[i]) + g_d[i] * (s.depth - s_d[i]) + g_a[i] * (R::one() - s_a[i]));
                s_c[i] = alpha * s.intensity + one_minus * s_c[i];
                s_d[i] = alpha * s.depth + one_minus * s_d[i];
                s_a[i] = alpha + one_minus * s_a[i];
                tr[i] = t_i;
                if !clamped {
                    acc.opacity += d_alpha * gauss;
                    let g_power = d_alpha * alpha;
                    acc.conic[0] -= g_power * half * dx * dx;
                    acc.conic[1] -= g_power * dx * dy;
                    acc.conic[2] -= g_power * half * dy * dy;
                    acc.mean2d[0] += g_power * (s.conic[0] * dx + s.conic[1] * dy);
                    acc.mean2d[1] += g_power * (s.conic[1] * dx + s.conic[2] * dy);
                }
            }
        }
    }
    local
}
