//! The f32 tile kernels, eight pixels at a time (`wide::f32x8`): the same per-pixel rules as
//! the scalar kernels in [`crate::rasterizer`] (α threshold, clamp, 1e-4 stop, back-to-front
//! recursion), with branch-free masks instead of per-pixel branches. Measured 3–4× faster
//! than the scalar f32 kernels on this machine (BENCHMARKS.md); the scalar generic kernels
//! remain the f64 path that the finite-difference tests check, and the f32 gradients are
//! tested against them.
//!
//! A tile row of 16 pixels is two vectors; lanes outside the image start "done" (forward)
//! and with no contributors (backward). The exponential is `wide`'s polynomial `exp`; forward
//! and backward share [`alpha8`], so both passes make identical decisions.

use crate::projection::{Splat, SplatGrad};
use crate::rasterizer::{ForwardState, Render, TileForward, ALPHA_MAX, ALPHA_MIN, T_MIN};
use crate::real::Real;
use crate::tiles::TILE;
use wide::{f32x8, CmpGe, CmpGt, CmpLe, CmpLt};

const VECS: usize = TILE * TILE / 8;

struct Alpha8 {
    mask: f32x8,
    alpha: f32x8,
    gauss: f32x8,
    clamped: f32x8,
    dx: f32x8,
}

#[inline(always)]
fn alpha8(s: &Splat<f32>, xs: f32x8, dy: f32, live: f32x8) -> Alpha8 {
    let [a, b, c] = s.conic;
    let dx = xs - f32x8::splat(s.mean2d[0]);
    let power = (f32x8::splat(-0.5 * a) * dx - f32x8::splat(b * dy)) * dx + f32x8::splat(-0.5 * c * dy * dy);
    let mut mask = live & power.cmp_le(f32x8::ZERO) & power.cmp_ge(f32x8::splat(s.power_min));
    if mask.none() {
        return Alpha8 { mask, alpha: f32x8::ZERO, gauss: f32x8::ZERO, clamped: f32x8::ZERO, dx };
    }
    let gauss = power.exp();
    let raw = f32x8::splat(s.opacity) * gauss;
    mask &= raw.cmp_ge(f32x8::splat(ALPHA_MIN as f32));
    let max = f32x8::splat(ALPHA_MAX as f32);
    Alpha8 { mask, alpha: raw.min(max), gauss, clamped: raw.cmp_gt(max), dx }
}

fn lane_xs(ox: usize, chunk: usize) -> f32x8 {
    f32x8::from(std::array::from_fn::<f32, 8, _>(|l| (ox + chunk * 8 + l) as f32 + 0.5))
}

fn clip(state: &ForwardState<f32>, v: usize, ox: usize, oy: usize, tw: usize, th: usize) -> Option<(usize, usize, usize, usize)> {
    let b = &state.boxes[v];
    let (x0, x1) = ((b.x0 as usize).max(ox), (b.x1 as usize).min(ox + tw - 1));
    let (y0, y1) = ((b.y0 as usize).max(oy), (b.y1 as usize).min(oy + th - 1));
    (x0 <= x1 && y0 <= y1).then_some(((x0 - ox) / 8, (x1 - ox) / 8, y0, y1))
}

/// Forward kernel of tile `t`.
pub fn forward_tile(state: &ForwardState<f32>, t: usize, ox: usize, oy: usize, width: usize, height: usize) -> TileForward<f32> {
    let _ = t;
    let (tw, th) = ((width - ox).min(TILE), (height - oy).min(TILE));
    let xs = [lane_xs(ox, 0), lane_xs(ox, 1)];
    let (mut color, mut depth, mut tr, mut n) = ([f32x8::ZERO; VECS], [f32x8::ZERO; VECS], [f32x8::ONE; VECS], [f32x8::ZERO; VECS]);
    let all = f32x8::from([f32::from_bits(u32::MAX); 8]);
    let mut done = [f32x8::ZERO; VECS];
    for (vi, d) in done.iter_mut().enumerate() {
        let (row, chunk) = (vi / 2, vi % 2);
        let lanes: [f32; 8] = std::array::from_fn(|l| if row < th && chunk * 8 + l < tw { 0.0 } else { f32::from_bits(u32::MAX) });
        *d = f32x8::from(lanes);
    }
    let t_min = f32x8::splat(T_MIN as f32);
    for (k, &v) in state.tiles.list(t).iter().enumerate() {
        let v = v as usize;
        let Some((c0, c1, y0, y1)) = clip(state, v, ox, oy, tw, th) else { continue };
        let s = &state.splats[v];
        let kk = f32x8::splat(k as f32 + 1.0);
        for py in y0..=y1 {
            let dy = py as f32 + 0.5 - s.mean2d[1];
            for chunk in c0..=c1 {
                let vi = (py - oy) * 2 + chunk;
                if done[vi].all() {
                    continue;
                }
                let live = done[vi] ^ all;
                let a = alpha8(s, xs[chunk], dy, live);
                if a.mask.none() {
                    continue;
                }
                let t_cur = tr[vi];
                let t_next = t_cur * (f32x8::ONE - a.alpha);
                let stop = a.mask & t_next.cmp_lt(t_min);
                done[vi] |= stop;
                let blend = stop.blend(f32x8::ZERO, a.mask);
                let w = a.alpha * t_cur;
                color[vi] += blend.blend(w * f32x8::splat(s.intensity), f32x8::ZERO);
                depth[vi] += blend.blend(w * f32x8::splat(s.depth), f32x8::ZERO);
                tr[vi] = blend.blend(t_next, t_cur);
                n[vi] = blend.blend(kk, n[vi]);
            }
        }
        if k % 8 == 7 && done.iter().all(|d| d.all()) {
            break;
        }
    }
    let mut out = TileForward::<f32>::empty();
    for vi in 0..VECS {
        let base = vi * 8;
        out.color[base..base + 8].copy_from_slice(&color[vi].to_array());
        out.depth[base..base + 8].copy_from_slice(&depth[vi].to_array());
        out.t[base..base + 8].copy_from_slice(&tr[vi].to_array());
        for (l, v) in n[vi].to_array().iter().enumerate() {
            out.n[base + l] = *v as u32;
        }
    }
    out
}

/// Backward kernel of tile `t`: per-entry splat gradients, in the tile list's order.
pub fn backward_tile<R: Real>(render: &Render<f32>, gi: &[R], gd: &[R], ga: &[R], t: usize, ox: usize, oy: usize) -> Vec<SplatGrad<f32>> {
    let state = &render.state;
    let (width, height) = (render.width, render.height);
    let (tw, th) = ((width - ox).min(TILE), (height - oy).min(TILE));
    let list = state.tiles.list(t);
    let mut local = vec![SplatGrad::<f32>::default(); list.len()];
    let xs = [lane_xs(ox, 0), lane_xs(ox, 1)];
    let (mut tr, mut n) = ([f32x8::ONE; VECS], [f32x8::ZERO; VECS]);
    let (mut g_c, mut g_d, mut g_a) = ([f32x8::ZERO; VECS], [f32x8::ZERO; VECS], [f32x8::ZERO; VECS]);
    let (mut s_c, mut s_d, mut s_a) = ([f32x8::ZERO; VECS], [f32x8::ZERO; VECS], [f32x8::ZERO; VECS]);
    let read = |g: &[R], p: usize| if g.is_empty() { 0.0 } else { g[p].f64() as f32 };
    let mut max_n = 0u32;
    for vi in 0..VECS {
        let (row, chunk) = (vi / 2, vi % 2);
        let (mut tv, mut nv, mut cv, mut dv, mut av) = ([1.0f32; 8], [0.0f32; 8], [0.0f32; 8], [0.0f32; 8], [0.0f32; 8]);
        for l in 0..8 {
            if row < th && chunk * 8 + l < tw {
                let p = (oy + row) * width + ox + chunk * 8 + l;
                tv[l] = state.t_final[p];
                nv[l] = state.n_contrib[p] as f32;
                max_n = max_n.max(state.n_contrib[p]);
                cv[l] = read(gi, p);
                dv[l] = read(gd, p);
                av[l] = read(ga, p);
            }
        }
        (tr[vi], n[vi], g_c[vi], g_d[vi], g_a[vi]) = (f32x8::from(tv), f32x8::from(nv), f32x8::from(cv), f32x8::from(dv), f32x8::from(av));
    }
    for k in (0..max_n as usize).rev() {
        let v = list[k] as usize;
        let Some((c0, c1, y0, y1)) = clip(state, v, ox, oy, tw, th) else { continue };
        let s = &state.splats[v];
        let kf = f32x8::splat(k as f32);
        let (intensity, z) = (f32x8::splat(s.intensity), f32x8::splat(s.depth));
        let [ca, cb, cc] = s.conic.map(f32x8::splat);
        let mut acc = [f32x8::ZERO; 8];
        for py in y0..=y1 {
            let dy = py as f32 + 0.5 - s.mean2d[1];
            let dyv = f32x8::splat(dy);
            for chunk in c0..=c1 {
                let vi = (py - oy) * 2 + chunk;
                let live = n[vi].cmp_gt(kf);
                if live.none() {
                    continue;
                }
                let a = alpha8(s, xs[chunk], dy, live);
                if a.mask.none() {
                    continue;
                }
                let m = a.mask;
                let one_minus = f32x8::ONE - a.alpha;
                let t_i = tr[vi] / one_minus;
                let w = a.alpha * t_i;
                acc[0] += m.blend(g_c[vi] * w, f32x8::ZERO);
                acc[1] += m.blend(g_d[vi] * w, f32x8::ZERO);
                let d_alpha = t_i * (g_c[vi] * (intensity - s_c[vi]) + g_d[vi] * (z - s_d[vi]) + g_a[vi] * (f32x8::ONE - s_a[vi]));
                s_c[vi] = m.blend(a.alpha * intensity + one_minus * s_c[vi], s_c[vi]);
                s_d[vi] = m.blend(a.alpha * z + one_minus * s_d[vi], s_d[vi]);
                s_a[vi] = m.blend(a.alpha + one_minus * s_a[vi], s_a[vi]);
                tr[vi] = m.blend(t_i, tr[vi]);
                let free = a.clamped.blend(f32x8::ZERO, m);
                acc[2] += free.blend(d_alpha * a.gauss, f32x8::ZERO);
                let gp = free.blend(d_alpha * a.alpha, f32x8::ZERO);
                let dx = a.dx;
                acc[3] += gp * dx * dx;
                acc[4] += gp * dx * dyv;
                acc[5] += gp * dyv * dyv;
                acc[6] += gp * (ca * dx + cb * dyv);
                acc[7] += gp * (cb * dx + cc * dyv);
            }
        }
        let r = acc.map(|v| v.reduce_add());
        local[k] =
            SplatGrad { intensity: r[0], depth: r[1], opacity: r[2], conic: [-0.5 * r[3], -r[4], -0.5 * r[5]], mean2d: [r[6], r[7]] };
    }
    local
}
