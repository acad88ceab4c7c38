//! The f32 tile kernels, eight pixels at a time: the same per-pixel rules as the scalar
//! kernels in [`super::cpu`] (α threshold, clamp, 1e-4 stop, back-to-front recursion),
//! with branch-free lane masks instead of per-pixel branches. Measured 2.5× faster than the
//! scalar f32 kernels on this machine (BENCHMARKS.md); the scalar generic kernels remain the
//! f64 path that the finite-difference tests check, and the f32 gradients are tested against
//! them.
//!
//! The kernels are generic over [`Lane8`] and instantiated twice: with `wide::f32x8` for the
//! baseline target, and with [`Avx8`] (raw AVX2 intrinsics) inside
//! `#[target_feature(enable = "avx2,fma")]` functions chosen at run time — `wide` picks its
//! instructions at compile time, so it cannot serve the run-time path. Both instantiations
//! perform the same IEEE operations in the same order (the exponential is written here from
//! separate multiplies and adds, never fused), so they give identical bits;
//! `ISOTHERM_SIMD=baseline` forces the baseline path.
//!
//! A tile row of 16 pixels is two vectors; lanes outside the image start "done" (forward)
//! and with no contributors (backward). Forward and backward share [`alpha8`], so both passes
//! make identical decisions.

use super::blend::{TileForward, ALPHA_MAX, ALPHA_MIN, T_MIN};
use super::projection::{Splat, SplatGrad};
use super::tiles::TILE;
use super::{ForwardState, Render};
use crate::real::Real;

/// Eight f32 lanes; comparison results are all-ones / all-zeros lane masks of the same type.
pub(crate) trait Lane8: Copy {
    fn splat(x: f32) -> Self;
    fn from_array(a: [f32; 8]) -> Self;
    fn to_array(self) -> [f32; 8];
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    fn div(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    fn max(self, o: Self) -> Self;
    fn le(self, o: Self) -> Self;
    fn ge(self, o: Self) -> Self;
    fn gt(self, o: Self) -> Self;
    fn lt(self, o: Self) -> Self;
    fn and(self, o: Self) -> Self;
    fn or(self, o: Self) -> Self;
    fn xor(self, o: Self) -> Self;
    /// Lanes of `t` where `self` is set, of `f` elsewhere.
    fn select(self, t: Self, f: Self) -> Self;
    fn any(self) -> bool;
    fn all(self) -> bool;
    /// Round to nearest (even).
    fn round(self) -> Self;
    /// 2^n for integral n in [−126, 127] (bit construction).
    fn pow2n(self) -> Self;
    fn reduce_add(self) -> f32 {
        let a = self.to_array();
        ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
    }
    fn none(self) -> bool {
        !self.any()
    }
    fn zero() -> Self {
        Self::splat(0.0)
    }
    fn one() -> Self {
        Self::splat(1.0)
    }
    fn ones_mask() -> Self {
        Self::splat(f32::from_bits(u32::MAX))
    }
    /// e^x for x ≤ 0 (clamped at −87): x = n·ln2 + r, e^r by a degree-6 Taylor polynomial,
    /// 2^n through the exponent bits (|relative error| < 3e-7, tested below).
    #[inline(always)]
    fn exp_neg(self) -> Self {
        let x = self.max(Self::splat(-87.0));
        let n = x.mul(Self::splat(std::f32::consts::LOG2_E)).round();
        let r = x.sub(n.mul(Self::splat(0.693_145_75))).sub(n.mul(Self::splat(1.428_606_8e-6)));
        let c = |v: f64| Self::splat(v as f32);
        let p = c(1.0 / 720.0);
        let p = p.mul(r).add(c(1.0 / 120.0));
        let p = p.mul(r).add(c(1.0 / 24.0));
        let p = p.mul(r).add(c(1.0 / 6.0));
        let p = p.mul(r).add(c(0.5));
        let p = p.mul(r).add(c(1.0));
        let p = p.mul(r).add(c(1.0));
        p.mul(n.pow2n())
    }
}

impl Lane8 for wide::f32x8 {
    #[inline(always)]
    fn splat(x: f32) -> Self {
        wide::f32x8::splat(x)
    }
    #[inline(always)]
    fn from_array(a: [f32; 8]) -> Self {
        wide::f32x8::from(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f32; 8] {
        wide::f32x8::to_array(self)
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self + o
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self * o
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self / o
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        wide::f32x8::min(self, o)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        wide::f32x8::max(self, o)
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self {
        wide::CmpLe::cmp_le(self, o)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Self {
        wide::CmpGe::cmp_ge(self, o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self {
        wide::CmpGt::cmp_gt(self, o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        wide::CmpLt::cmp_lt(self, o)
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        self & o
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        self | o
    }
    #[inline(always)]
    fn xor(self, o: Self) -> Self {
        self ^ o
    }
    #[inline(always)]
    fn select(self, t: Self, f: Self) -> Self {
        self.blend(t, f)
    }
    #[inline(always)]
    fn any(self) -> bool {
        wide::f32x8::any(self)
    }
    #[inline(always)]
    fn all(self) -> bool {
        wide::f32x8::all(self)
    }
    #[inline(always)]
    fn round(self) -> Self {
        wide::f32x8::round(self)
    }
    #[inline(always)]
    fn pow2n(self) -> Self {
        let biased = self + wide::f32x8::splat(127.0 + 8_388_608.0);
        let bits: wide::i32x8 = bytemuck_cast(biased);
        bytemuck_cast(bits << 23)
    }
}

#[inline(always)]
fn bytemuck_cast<A: Copy, B: Copy>(a: A) -> B {
    const { assert!(std::mem::size_of::<A>() == std::mem::size_of::<B>()) };
    // SAFETY: both are 32-byte plain-old-data SIMD vectors of the same size (checked above).
    unsafe { std::mem::transmute_copy(&a) }
}

/// Eight lanes in an AVX register. Its methods use AVX/AVX2 intrinsics and are only ever
/// inlined into the `#[target_feature(enable = "avx2,fma")]` kernels below.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub(crate) struct Avx8(std::arch::x86_64::__m256);

#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Avx8, Lane8};
    use std::arch::x86_64::*;
    // SAFETY (every block below): these methods run only inside functions compiled with
    // `avx2,fma` enabled, which are called only after run-time detection (`use_avx2`).
    impl Lane8 for Avx8 {
        #[inline(always)]
        fn splat(x: f32) -> Self {
            unsafe { Avx8(_mm256_set1_ps(x)) }
        }
        #[inline(always)]
        fn from_array(a: [f32; 8]) -> Self {
            unsafe { Avx8(_mm256_loadu_ps(a.as_ptr())) }
        }
        #[inline(always)]
        fn to_array(self) -> [f32; 8] {
            let mut a = [0.0f32; 8];
            unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_add_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_sub_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_mul_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn div(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_div_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn min(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_min_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_max_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn le(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn ge(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_cmp_ps::<_CMP_GE_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn gt(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_cmp_ps::<_CMP_GT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_cmp_ps::<_CMP_LT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn and(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_and_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn or(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_or_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn xor(self, o: Self) -> Self {
            unsafe { Avx8(_mm256_xor_ps(self.0, o.0)) }
        }
        #[inline(always)]
        fn select(self, t: Self, f: Self) -> Self {
            unsafe { Avx8(_mm256_blendv_ps(f.0, t.0, self.0)) }
        }
        #[inline(always)]
        fn any(self) -> bool {
            unsafe { _mm256_movemask_ps(self.0) != 0 }
        }
        #[inline(always)]
        fn all(self) -> bool {
            unsafe { _mm256_movemask_ps(self.0) == 0xFF }
        }
        #[inline(always)]
        fn round(self) -> Self {
            unsafe { Avx8(_mm256_round_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(self.0)) }
        }
        #[inline(always)]
        fn pow2n(self) -> Self {
            unsafe {
                let biased = _mm256_add_ps(self.0, _mm256_set1_ps(127.0 + 8_388_608.0));
                Avx8(_mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_castps_si256(biased))))
            }
        }
    }
}

const VECS: usize = TILE * TILE / 8;

struct Alpha8<V> {
    mask: V,
    alpha: V,
    gauss: V,
    clamped: V,
    dx: V,
}

#[inline(always)]
fn alpha8<V: Lane8>(s: &Splat<f32>, xs: V, dy: f32, live: V) -> Option<Alpha8<V>> {
    let [a, b, c] = s.conic;
    let dx = xs.sub(V::splat(s.mean2d[0]));
    let power = V::splat(-0.5 * a).mul(dx).sub(V::splat(b * dy)).mul(dx).add(V::splat(-0.5 * c * dy * dy));
    let mask = live.and(power.le(V::zero())).and(power.ge(V::splat(s.power_min)));
    if mask.none() {
        return None;
    }
    let gauss = power.exp_neg();
    let raw = V::splat(s.opacity).mul(gauss);
    let max = V::splat(ALPHA_MAX as f32);
    Some(Alpha8 { mask: mask.and(raw.ge(V::splat(ALPHA_MIN as f32))), alpha: raw.min(max), gauss, clamped: raw.gt(max), dx })
}

fn lane_xs<V: Lane8>(ox: usize, chunk: usize) -> V {
    V::from_array(std::array::from_fn::<f32, 8, _>(|l| (ox + chunk * 8 + l) as f32 + 0.5))
}

fn clip(state: &ForwardState<f32>, v: usize, ox: usize, oy: usize, tw: usize, th: usize) -> Option<(usize, usize, usize, usize)> {
    let b = &state.boxes[v];
    let (x0, x1) = ((b.x0 as usize).max(ox), (b.x1 as usize).min(ox + tw - 1));
    let (y0, y1) = ((b.y0 as usize).max(oy), (b.y1 as usize).min(oy + th - 1));
    (x0 <= x1 && y0 <= y1).then_some(((x0 - ox) / 8, (x1 - ox) / 8, y0, y1))
}

#[inline(always)]
fn forward_impl<V: Lane8>(state: &ForwardState<f32>, t: usize, ox: usize, oy: usize, width: usize, height: usize) -> TileForward<f32> {
    let (tw, th) = ((width - ox).min(TILE), (height - oy).min(TILE));
    let xs: [V; 2] = [lane_xs(ox, 0), lane_xs(ox, 1)];
    let (mut color, mut depth, mut tr, mut n) = ([V::zero(); VECS], [V::zero(); VECS], [V::one(); VECS], [V::zero(); VECS]);
    let all = V::ones_mask();
    let done_init: [V; VECS] = std::array::from_fn(|vi| {
        let (row, chunk) = (vi / 2, vi % 2);
        V::from_array(std::array::from_fn(|l| if row < th && chunk * 8 + l < tw { 0.0 } else { f32::from_bits(u32::MAX) }))
    });
    let mut done = done_init;
    let t_min = V::splat(T_MIN as f32);
    for (k, &v) in state.tiles.list(t).iter().enumerate() {
        let v = v as usize;
        let Some((c0, c1, y0, y1)) = clip(state, v, ox, oy, tw, th) else { continue };
        let s = &state.splats[v];
        let kk = V::splat(k as f32 + 1.0);
        let (intensity, z) = (V::splat(s.intensity), V::splat(s.depth));
        for py in y0..=y1 {
            let dy = py as f32 + 0.5 - s.mean2d[1];
            for chunk in c0..=c1 {
                let vi = (py - oy) * 2 + chunk;
                if done[vi].all() {
                    continue;
                }
                let Some(a) = alpha8(s, xs[chunk], dy, done[vi].xor(all)) else { continue };
                let t_cur = tr[vi];
                let t_next = t_cur.mul(V::one().sub(a.alpha));
                let stop = a.mask.and(t_next.lt(t_min));
                done[vi] = done[vi].or(stop);
                let blend = stop.select(V::zero(), a.mask);
                let w = a.alpha.mul(t_cur);
                color[vi] = color[vi].add(blend.select(w.mul(intensity), V::zero()));
                depth[vi] = depth[vi].add(blend.select(w.mul(z), V::zero()));
                tr[vi] = blend.select(t_next, t_cur);
                n[vi] = blend.select(kk, n[vi]);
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

#[inline(always)]
fn backward_impl<V: Lane8, R: Real>(
    render: &Render<f32>,
    gi: &[R],
    gd: &[R],
    ga: &[R],
    t: usize,
    ox: usize,
    oy: usize,
) -> Vec<SplatGrad<f32>> {
    let state = &render.state;
    let (width, height) = (render.width, render.height);
    let (tw, th) = ((width - ox).min(TILE), (height - oy).min(TILE));
    let list = state.tiles.list(t);
    let mut local = vec![SplatGrad::<f32>::default(); list.len()];
    let xs: [V; 2] = [lane_xs(ox, 0), lane_xs(ox, 1)];
    let (mut tr, mut n) = ([V::one(); VECS], [V::zero(); VECS]);
    let (mut g_c, mut g_d, mut g_a) = ([V::zero(); VECS], [V::zero(); VECS], [V::zero(); VECS]);
    let (mut s_c, mut s_d, mut s_a) = ([V::zero(); VECS], [V::zero(); VECS], [V::zero(); VECS]);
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
        (tr[vi], n[vi], g_c[vi], g_d[vi], g_a[vi]) =
            (V::from_array(tv), V::from_array(nv), V::from_array(cv), V::from_array(dv), V::from_array(av));
    }
    let (zero, one) = (V::zero(), V::one());
    for k in (0..max_n as usize).rev() {
        let v = list[k] as usize;
        let Some((c0, c1, y0, y1)) = clip(state, v, ox, oy, tw, th) else { continue };
        let s = &state.splats[v];
        let kf = V::splat(k as f32);
        let (intensity, z) = (V::splat(s.intensity), V::splat(s.depth));
        let [ca, cb, cc] = s.conic.map(V::splat);
        let mut acc = [zero; 8];
        for py in y0..=y1 {
            let dy = py as f32 + 0.5 - s.mean2d[1];
            let dyv = V::splat(dy);
            for chunk in c0..=c1 {
                let vi = (py - oy) * 2 + chunk;
                let live = n[vi].gt(kf);
                if live.none() {
                    continue;
                }
                let Some(a) = alpha8(s, xs[chunk], dy, live) else { continue };
                let m = a.mask;
                let one_minus = one.sub(a.alpha);
                let t_i = tr[vi].div(one_minus);
                let w = a.alpha.mul(t_i);
                acc[0] = acc[0].add(m.select(g_c[vi].mul(w), zero));
                acc[1] = acc[1].add(m.select(g_d[vi].mul(w), zero));
                let d_alpha =
                    t_i.mul(g_c[vi].mul(intensity.sub(s_c[vi])).add(g_d[vi].mul(z.sub(s_d[vi]))).add(g_a[vi].mul(one.sub(s_a[vi]))));
                s_c[vi] = m.select(a.alpha.mul(intensity).add(one_minus.mul(s_c[vi])), s_c[vi]);
                s_d[vi] = m.select(a.alpha.mul(z).add(one_minus.mul(s_d[vi])), s_d[vi]);
                s_a[vi] = m.select(a.alpha.add(one_minus.mul(s_a[vi])), s_a[vi]);
                tr[vi] = m.select(t_i, tr[vi]);
                let free = a.clamped.select(zero, m);
                acc[2] = acc[2].add(free.select(d_alpha.mul(a.gauss), zero));
                let gp = free.select(d_alpha.mul(a.alpha), zero);
                let dx = a.dx;
                acc[3] = acc[3].add(gp.mul(dx).mul(dx));
                acc[4] = acc[4].add(gp.mul(dx).mul(dyv));
                acc[5] = acc[5].add(gp.mul(dyv).mul(dyv));
                acc[6] = acc[6].add(gp.mul(ca.mul(dx).add(cb.mul(dyv))));
                acc[7] = acc[7].add(gp.mul(cb.mul(dx).add(cc.mul(dyv))));
            }
        }
        let r = acc.map(|v| v.reduce_add());
        local[k] =
            SplatGrad { intensity: r[0], depth: r[1], opacity: r[2], conic: [-0.5 * r[3], -r[4], -0.5 * r[5]], mean2d: [r[6], r[7]] };
    }
    local
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn forward_avx2(state: &ForwardState<f32>, t: usize, ox: usize, oy: usize, w: usize, h: usize) -> TileForward<f32> {
    forward_impl::<Avx8>(state, t, ox, oy, w, h)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn backward_avx2<R: Real>(render: &Render<f32>, gi: &[R], gd: &[R], ga: &[R], t: usize, ox: usize, oy: usize) -> Vec<SplatGrad<f32>> {
    backward_impl::<Avx8, R>(render, gi, gd, ga, t, ox, oy)
}

/// Forward kernel of tile `t` at origin (`ox`, `oy`).
pub fn forward_tile(state: &ForwardState<f32>, t: usize, ox: usize, oy: usize, width: usize, height: usize) -> TileForward<f32> {
    #[cfg(target_arch = "x86_64")]
    if crate::cpu_features::use_avx2() {
        // SAFETY: the CPU has AVX2 and FMA (run-time detection in `use_avx2`).
        return unsafe { forward_avx2(state, t, ox, oy, width, height) };
    }
    forward_impl::<wide::f32x8>(state, t, ox, oy, width, height)
}

/// Backward kernel of tile `t`: per-entry splat gradients, in the tile list's order.
pub fn backward_tile<R: Real>(render: &Render<f32>, gi: &[R], gd: &[R], ga: &[R], t: usize, ox: usize, oy: usize) -> Vec<SplatGrad<f32>> {
    #[cfg(target_arch = "x86_64")]
    if crate::cpu_features::use_avx2() {
        // SAFETY: as in `forward_tile`.
        return unsafe { backward_avx2(render, gi, gd, ga, t, ox, oy) };
    }
    backward_impl::<wide::f32x8, R>(render, gi, gd, ga, t, ox, oy)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp_of<V: Lane8>(x: [f32; 8]) -> [f32; 8] {
        V::from_array(x).exp_neg().to_array()
    }

    #[test]
    fn exponential_is_accurate_and_identical_on_both_paths() {
        for i in 0..2_000 {
            let x: [f32; 8] = std::array::from_fn(|l| -((i * 8 + l) as f32) * 0.005);
            let base = exp_of::<wide::f32x8>(x);
            for l in 0..8 {
                assert!((base[l] / x[l].exp() - 1.0).abs() < 3e-7, "{}", x[l]);
            }
            #[cfg(target_arch = "x86_64")]
            if crate::cpu_features::use_avx2() {
                // SAFETY: AVX2 detected.
                let avx = unsafe { exp_avx2(x) };
                assert_eq!(avx.map(f32::to_bits), base.map(f32::to_bits));
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn exp_avx2(x: [f32; 8]) -> [f32; 8] {
        exp_of::<Avx8>(x)
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn both_instantiations_give_identical_bits() {
        use crate::raster::CpuRasterizer;
        use crate::{Gaussian, GaussianMap, Intrinsics, View};
        if !crate::cpu_features::use_avx2() {
            eprintln!("no AVX2 here: only the baseline kernels run");
            return;
        }
        let mut map = GaussianMap::<f32>::new();
        for i in 0..400 {
            let f = i as f32;
            map.push(Gaussian {
                mean: [((f * 0.37).sin()) * 1.2, ((f * 0.71).cos()) * 0.9, 1.0 + (f * 0.13).sin().abs() * 3.0],
                log_scale: [-3.5 + (f * 0.3).sin(), -3.2 + (f * 0.5).cos(), -3.8],
                rotation: [1.0, (f * 0.2).sin(), 0.3, (f * 0.1).cos()],
                opacity_logit: 2.0 * (f * 0.9).sin(),
                intensity: (f * 0.05).cos().abs(),
            });
        }
        let view = View { intrinsics: Intrinsics::from_hfov(83, 61, 60.0), camera_from_world: isotherm_sequence::Pose::identity() };
        let render = CpuRasterizer.render(&map, &view);
        let grads: Vec<f32> = (0..83 * 61).map(|i| ((i % 13) as f32 - 6.0) * 0.01).collect();
        let tiles = &render.state.tiles;
        for t in 0..tiles.tiles_x * tiles.tiles_y {
            let (ox, oy) = ((t % tiles.tiles_x) * TILE, (t / tiles.tiles_x) * TILE);
            let a = forward_impl::<wide::f32x8>(&render.state, t, ox, oy, 83, 61);
            // SAFETY: AVX2 detected above.
            let b = unsafe { forward_avx2(&render.state, t, ox, oy, 83, 61) };
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.color), bits(&b.color));
            assert_eq!(bits(&a.depth), bits(&b.depth));
            assert_eq!(bits(&a.t), bits(&b.t));
            assert_eq!(a.n, b.n);
            let ga = backward_impl::<wide::f32x8, f32>(&render, &grads, &grads, &grads, t, ox, oy);
            // SAFETY: as above.
            let gb = unsafe { backward_avx2(&render, &grads, &grads, &grads, t, ox, oy) };
            assert_eq!(ga, gb, "tile {t}");
        }
        assert!(render.opacity.iter().filter(|&&a| a > 0.1).count() > 1000, "the scene should cover the image");
    }
}
