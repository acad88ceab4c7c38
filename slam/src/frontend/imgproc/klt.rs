//! Pyramidal Lucas–Kanade tracking (Bouguet 2001), as OpenCV's `cv::calcOpticalFlowPyrLK`:
//!
//! - pyramids by the 5-tap binomial kernel [1 4 6 4 1]/16 with `BORDER_REFLECT_101`, each
//!   level ⌈n/2⌉ on a side;
//! - Scharr derivatives of the first image (÷32, so a unit ramp has gradient 1);
//! - per level, coarse to fine, Gauss–Newton on the window's brightness constancy:
//!   G = Σ ∇I∇Iᵀ, b = Σ (J − I)∇I, d ← d − G⁻¹b, until |δ| ≤ ε or the iteration limit, with
//!   OpenCV's damping of a step that undoes the previous one;
//! - a point fails where its window leaves the image or the smaller eigenvalue of G per
//!   window pixel (in OpenCV's fixed-point units) is below `min_eigen_threshold`.
//!
//! The window is sampled bilinearly at `p − (w − 1)/2 + (i, j)`, exactly OpenCV's grid.

use super::{reflect_101, Gray8, Image};
use rayon::prelude::*;

/// KLT parameters; the defaults are OpenCV's.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KltParams {
    /// Window side, px (odd).
    pub window_px: usize,
    /// Pyramid levels above the image (OpenCV's `maxLevel`).
    pub max_level: usize,
    /// Iteration limit per level.
    pub max_iterations: usize,
    /// Stop when a step is shorter than this, px.
    pub epsilon_px: f32,
    /// Minimum eigenvalue of the normal matrix per window pixel (OpenCV units).
    pub min_eigen_threshold: f32,
}

impl Default for KltParams {
    fn default() -> Self {
        Self { window_px: 21, max_level: 3, max_iterations: 30, epsilon_px: 0.01, min_eigen_threshold: 1e-4 }
    }
}

/// An image pyramid, level 0 the image itself.
#[derive(Debug, Clone)]
pub struct Pyramid {
    /// Levels, finest first.
    pub levels: Vec<Image<f32>>,
}

/// One 5-tap [1 4 6 4 1] tap sum at `taps` (left to right, the order of the reference
/// definition, so every path gives the same bits).
#[inline(always)]
fn taps5(t: [f32; 5]) -> f32 {
    const K: [f32; 5] = [1.0, 4.0, 6.0, 4.0, 1.0];
    K[0] * t[0] + K[1] * t[1] + K[2] * t[2] + K[3] * t[3] + K[4] * t[4]
}

/// OpenCV's `pyrDown`: the 5×5 binomial kernel ÷ 256 at the even pixels, reflected borders.
/// Interior pixels read slices directly; only the outer two columns and rows reflect
/// (reflecting every tap spent a division per tap).
fn pyr_down(src: &Image<f32>) -> Image<f32> {
    let (w, h) = (src.width, src.height);
    let (dw, dh) = (w.div_ceil(2), h.div_ceil(2));
    // Horizontal pass at the even columns, then vertical at the even rows.
    let mut horizontal = Image::filled(dw, h, 0.0f32);
    horizontal.data.par_chunks_mut(dw.max(1)).enumerate().for_each(|(y, row)| {
        let line = &src.data[y * w..][..w];
        for (x, o) in row.iter_mut().enumerate() {
            let c = 2 * x;
            *o = if c >= 2 && c + 2 < w {
                taps5([line[c - 2], line[c - 1], line[c], line[c + 1], line[c + 2]])
            } else {
                taps5(std::array::from_fn(|k| line[reflect_101(c as isize + k as isize - 2, w)]))
            };
        }
    });
    let mut out = Image::filled(dw, dh, 0.0f32);
    out.data.par_chunks_mut(dw.max(1)).enumerate().for_each(|(y, row)| {
        let rows: [&[f32]; 5] = std::array::from_fn(|k| &horizontal.data[reflect_101(2 * y as isize + k as isize - 2, h) * dw..][..dw]);
        for (x, o) in row.iter_mut().enumerate() {
            *o = taps5(std::array::from_fn(|k| rows[k][x])) / 256.0;
        }
    });
    out
}

impl Pyramid {
    /// Builds `max_level + 1` levels (fewer if the image gets smaller than 2 px).
    pub fn new(image: &Gray8, max_level: usize) -> Self {
        let mut levels = vec![Image { width: image.width, height: image.height, data: image.data.iter().map(|&v| f32::from(v)).collect() }];
        while levels.len() <= max_level {
            let last = &levels[levels.len() - 1];
            if last.width < 2 || last.height < 2 {
                break;
            }
            levels.push(pyr_down(last));
        }
        Self { levels }
    }
}

/// Scharr derivatives ÷ 32 (reflected borders). Interior pixels read three row slices in a
/// loop the compiler vectorises (measured 4× faster than reflecting every lookup, with the
/// same arithmetic, so the same bits); the border columns and rows reflect.
fn scharr(image: &Image<f32>) -> (Image<f32>, Image<f32>) {
    let (w, h) = (image.width, image.height);
    let px = |x: isize, y: isize| image.data[reflect_101(y, h) * w + reflect_101(x, w)];
    let mut gx = Image::filled(w, h, 0.0f32);
    let mut gy = Image::filled(w, h, 0.0f32);
    gx.data.par_chunks_mut(w.max(1)).zip(gy.data.par_chunks_mut(w.max(1))).enumerate().for_each(|(y, (rx, ry))| {
        let yi = y as isize;
        let at = |xi: isize| {
            let col = |dx: isize| 3.0 * px(xi + dx, yi - 1) + 10.0 * px(xi + dx, yi) + 3.0 * px(xi + dx, yi + 1);
            let row = |dy: isize| 3.0 * px(xi - 1, yi + dy) + 10.0 * px(xi, yi + dy) + 3.0 * px(xi + 1, yi + dy);
            ((col(1) - col(-1)) / 32.0, (row(1) - row(-1)) / 32.0)
        };
        if y == 0 || y + 1 >= h || w < 3 {
            for x in 0..w {
                (rx[x], ry[x]) = at(x as isize);
            }
            return;
        }
        let (up, mid, down) = (&image.data[(y - 1) * w..y * w], &image.data[y * w..(y + 1) * w], &image.data[(y + 1) * w..(y + 2) * w]);
        for x in 1..w - 1 {
            let col = |c: usize| 3.0 * up[c] + 10.0 * mid[c] + 3.0 * down[c];
            rx[x] = (col(x + 1) - col(x - 1)) / 32.0;
            let row = |r: &[f32]| 3.0 * r[x - 1] + 10.0 * r[x] + 3.0 * r[x + 1];
            ry[x] = (row(down) - row(up)) / 32.0;
        }
        (rx[0], ry[0]) = at(0);
        (rx[w - 1], ry[w - 1]) = at(w as isize - 1);
    });
    (gx, gy)
}

#[inline(always)]
fn weights(fx: f32, fy: f32) -> [f32; 4] {
    [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy]
}

/// A tracked point: where it went, or `None` where tracking failed.
pub type Track = Option<[f32; 2]>;

/// Tracks `points` of `prev` into `next`, starting each at its own position.
pub fn track(prev: &Pyramid, next: &Pyramid, points: &[[f32; 2]], params: &KltParams) -> Vec<Track> {
    let levels = prev.levels.len().min(next.levels.len());
    let derivatives: Vec<(Image<f32>, Image<f32>)> = prev.levels[..levels].iter().map(scharr).collect();
    let avx2 = crate::cpu_features::use_avx2();
    points
        .par_iter()
        .map(|&p| {
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: `use_avx2` checked at run time that this CPU has AVX2 and FMA.
                return unsafe { track_point_avx2(prev, next, &derivatives, p, params) };
            }
            let _ = avx2;
            track_point(prev, next, &derivatives, p, params)
        })
        .collect()
}

/// [`track_point`] compiled for AVX2: the window loops become 8-lane vectors. The compiler
/// never fuses a multiply and an add on its own, so both builds perform the same IEEE
/// operations per lane in the same order and give identical bits (tested); measured
/// faster on this machine's KLT (`BENCHMARKS.md`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn track_point_avx2(
    prev: &Pyramid,
    next: &Pyramid,
    derivatives: &[(Image<f32>, Image<f32>)],
    point: [f32; 2],
    params: &KltParams,
) -> Track {
    track_point(prev, next, derivatives, point, params)
}

/// Samples the `win`×`win` window with top-left pixel (x0, y0) bilinearly into `out` (row
/// major). Windows inside the image, the usual case, read row slices in a loop the compiler
/// vectorises; this made tracking 6× faster than a per-pixel bounds-checked lookup (measured
/// with `perf` on a 320×256 sequence). Other windows reflect at the border
/// (`BORDER_REFLECT_101`) through column and row indices computed once per window, not per
/// pixel (at the coarsest level of a 320×256 pyramid most windows touch the border).
#[inline(always)]
fn sample_window(image: &Image<f32>, x0: isize, y0: isize, wts: [f32; 4], win: usize, out: &mut [f32]) {
    let (w, h) = (image.width, image.height);
    if x0 >= 0 && y0 >= 0 && x0 as usize + win < w && y0 as usize + win < h {
        let (x0, y0) = (x0 as usize, y0 as usize);
        for (j, row) in out.chunks_exact_mut(win).enumerate() {
            let top = &image.data[(y0 + j) * w + x0..][..win + 1];
            let bottom = &image.data[(y0 + j + 1) * w + x0..][..win + 1];
            for (i, o) in row.iter_mut().enumerate() {
                *o = wts[0] * top[i] + wts[1] * top[i + 1] + wts[2] * bottom[i] + wts[3] * bottom[i + 1];
            }
        }
    } else {
        let columns: Vec<usize> = (0..=win).map(|i| reflect_101(x0 + i as isize, w)).collect();
        // Columns i whose two taps x0 + i, x0 + i + 1 are both inside need no reflection.
        let inside_lo = (-x0).clamp(0, win as isize) as usize;
        let inside_hi = (w as isize - 1 - x0).clamp(inside_lo as isize, win as isize) as usize;
        for (j, row) in out.chunks_exact_mut(win).enumerate() {
            let top = &image.data[reflect_101(y0 + j as isize, h) * w..][..w];
            let bottom = &image.data[reflect_101(y0 + j as isize + 1, h) * w..][..w];
            let sample = |a: usize, b: usize| wts[0] * top[a] + wts[1] * top[b] + wts[2] * bottom[a] + wts[3] * bottom[b];
            for i in (0..inside_lo).chain(inside_hi..win) {
                row[i] = sample(columns[i], columns[i + 1]);
            }
            if inside_hi > inside_lo {
                let start = (x0 + inside_lo as isize) as usize;
                let n = inside_hi - inside_lo;
                let (t, b) = (&top[start..][..n + 1], &bottom[start..][..n + 1]);
                for (i, o) in row[inside_lo..inside_hi].iter_mut().enumerate() {
                    *o = wts[0] * t[i] + wts[1] * t[i + 1] + wts[2] * b[i] + wts[3] * b[i + 1];
                }
            }
        }
    }
}

/// Σ a·b with eight independent partial sums, which the compiler keeps in vector registers
/// (a single running sum is a serial dependency it may not reorder).
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            lanes[k] += x[k] * y[k];
        }
    }
    lanes.iter().sum::<f32>() + tail
}

/// A window of the first image: intensity and derivatives, structure-of-arrays.
struct Patch {
    intensity: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
    /// Samples of the second image.
    next: Vec<f32>,
}

#[inline(always)]
fn track_point(prev: &Pyramid, next: &Pyramid, derivatives: &[(Image<f32>, Image<f32>)], point: [f32; 2], params: &KltParams) -> Track {
    let win = params.window_px.max(3);
    let half = (win as f32 - 1.0) * 0.5;
    let n = win * win;
    let mut patch = Patch { intensity: vec![0.0; n], gx: vec![0.0; n], gy: vec![0.0; n], next: vec![0.0; n] };
    let mut guess = [0.0f32; 2];
    let levels = derivatives.len();
    for level in (0..levels).rev() {
        let scale = 1.0 / (1u32 << level) as f32;
        let (img_i, img_j) = (&prev.levels[level], &next.levels[level]);
        let (gx, gy) = &derivatives[level];
        let origin = [point[0] * scale - half, point[1] * scale - half];
        guess = if level == levels - 1 { [point[0] * scale, point[1] * scale] } else { [guess[0] * 2.0, guess[1] * 2.0] };
        let (ix, iy) = (origin[0].floor(), origin[1].floor());
        if ix < -(win as f32) || ix >= img_i.width as f32 || iy < -(win as f32) || iy >= img_i.height as f32 {
            if level == 0 {
                return None;
            }
            continue;
        }
        let wts = weights(origin[0] - ix, origin[1] - iy);
        sample_window(img_i, ix as isize, iy as isize, wts, win, &mut patch.intensity);
        sample_window(gx, ix as isize, iy as isize, wts, win, &mut patch.gx);
        sample_window(gy, ix as isize, iy as isize, wts, win, &mut patch.gy);
        let [a11, a12, a22] = [dot(&patch.gx, &patch.gx), dot(&patch.gx, &patch.gy), dot(&patch.gy, &patch.gy)];
        // OpenCV's eigenvalue is in units of (32·gradient)²/2²⁰ per window pixel.
        let min_eig = (a22 + a11 - ((a11 - a22) * (a11 - a22) + 4.0 * a12 * a12).sqrt()) / (2.0 * n as f32) / 1024.0;
        let det = a11 * a22 - a12 * a12;
        if min_eig < params.min_eigen_threshold || det < f32::EPSILON {
            if level == 0 {
                return None;
            }
            continue;
        }
        let inv_det = 1.0 / det;
        let mut previous_delta = [0.0f32; 2];
        for iteration in 0..params.max_iterations {
            let (ox, oy) = (guess[0] - half, guess[1] - half);
            let (jx, jy) = (ox.floor(), oy.floor());
            if jx < -(win as f32) || jx >= img_j.width as f32 || jy < -(win as f32) || jy >= img_j.height as f32 {
                if level == 0 {
                    return None;
                }
                break;
            }
            sample_window(img_j, jx as isize, jy as isize, weights(ox - jx, oy - jy), win, &mut patch.next);
            for (j, &i) in patch.next.iter_mut().zip(&patch.intensity) {
                *j -= i;
            }
            let (b1, b2) = (dot(&patch.next, &patch.gx), dot(&patch.next, &patch.gy));
            let delta = [(a12 * b2 - a22 * b1) * inv_det, (a12 * b1 - a11 * b2) * inv_det];
            guess[0] += delta[0];
            guess[1] += delta[1];
            if delta[0] * delta[0] + delta[1] * delta[1] <= params.epsilon_px * params.epsilon_px {
                break;
            }
            if iteration > 0 && (delta[0] + previous_delta[0]).abs() < 0.01 && (delta[1] + previous_delta[1]).abs() < 0.01 {
                guess[0] -= delta[0] * 0.5;
                guess[1] -= delta[1] * 0.5;
                break;
            }
            previous_delta = delta;
        }
    }
    (guess[0].is_finite() && guess[1].is_finite()).then_some(guess)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(w: usize, h: usize, shift: [f32; 2]) -> Gray8 {
        let f = |x: f32, y: f32| {
            128.0 + 50.0 * (0.21 * x + 0.05 * y).sin() + 40.0 * (0.17 * y - 0.07 * x).cos() + 20.0 * (0.31 * (x + y)).sin()
        };
        let data = (0..w * h).map(|i| f((i % w) as f32 - shift[0], (i / w) as f32 - shift[1]).round().clamp(0.0, 255.0) as u8).collect();
        Gray8 { width: w, height: h, data }
    }

    #[test]
    fn recovers_a_known_subpixel_shift() {
        let (w, h) = (128, 96);
        let shift = [3.3f32, -2.6];
        let prev = Pyramid::new(&texture(w, h, [0.0, 0.0]), 3);
        let next = Pyramid::new(&texture(w, h, shift), 3);
        let points: Vec<[f32; 2]> = (0..5).flat_map(|i| (0..4).map(move |j| [30.0 + 15.0 * i as f32, 25.0 + 15.0 * j as f32])).collect();
        let tracks = track(&prev, &next, &points, &KltParams::default());
        for (p, t) in points.iter().zip(&tracks) {
            let t = t.expect("tracked");
            assert!((t[0] - p[0] - shift[0]).abs() < 0.05 && (t[1] - p[1] - shift[1]).abs() < 0.05, "{p:?} -> {t:?}");
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx2_build_gives_the_baseline_bits() {
        if !(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")) {
            return;
        }
        let (w, h) = (128, 96);
        let prev = Pyramid::new(&texture(w, h, [0.0, 0.0]), 3);
        let next = Pyramid::new(&texture(w, h, [2.7, 1.9]), 3);
        let derivatives: Vec<(Image<f32>, Image<f32>)> = prev.levels.iter().map(scharr).collect();
        let params = KltParams::default();
        // Interior windows, and windows over the border (the reflecting path).
        let mut tracked = 0;
        for p in [[40.3f32, 33.8], [64.0, 48.0], [3.2, 5.9], [125.5, 90.1], [90.7, 20.2]] {
            let baseline = track_point(&prev, &next, &derivatives, p, &params);
            // SAFETY: AVX2 and FMA were detected above.
            let avx2 = unsafe { track_point_avx2(&prev, &next, &derivatives, p, &params) };
            assert_eq!(baseline.map(|t| t.map(f32::to_bits)), avx2.map(|t| t.map(f32::to_bits)), "{p:?}");
            tracked += usize::from(baseline.is_some());
        }
        assert!(tracked >= 4, "{tracked}");
    }

    #[test]
    fn scharr_matches_the_reflecting_definition_bit_for_bit() {
        let img = texture(37, 23, [0.4, 0.0]);
        let image = Image { width: img.width, height: img.height, data: img.data.iter().map(|&v| f32::from(v)).collect() };
        let (gx, gy) = scharr(&image);
        let (w, h) = (37isize, 23isize);
        let px = |x: isize, y: isize| image.data[reflect_101(y, 23) * 37 + reflect_101(x, 37)];
        for y in 0..h {
            for x in 0..w {
                let col = |dx: isize| 3.0 * px(x + dx, y - 1) + 10.0 * px(x + dx, y) + 3.0 * px(x + dx, y + 1);
                let row = |dy: isize| 3.0 * px(x - 1, y + dy) + 10.0 * px(x, y + dy) + 3.0 * px(x + 1, y + dy);
                let i = (y * w + x) as usize;
                assert_eq!(gx.data[i].to_bits(), ((col(1) - col(-1)) / 32.0f32).to_bits(), "gx at {x},{y}");
                assert_eq!(gy.data[i].to_bits(), ((row(1) - row(-1)) / 32.0f32).to_bits(), "gy at {x},{y}");
            }
        }
    }

    #[test]
    fn border_windows_sample_the_reflected_image_bit_for_bit() {
        let img = texture(30, 20, [0.0, 0.0]);
        let image = Image { width: 30, height: 20, data: img.data.iter().map(|&v| f32::from(v)).collect() };
        let wts = weights(0.3, 0.8);
        let px = |x: isize, y: isize| image.data[reflect_101(y, 20) * 30 + reflect_101(x, 30)];
        let win = 7;
        let mut out = vec![0.0f32; win * win];
        for (x0, y0) in [(-3isize, -2isize), (25, 15), (-6, 10), (27, -1), (10, 16), (5, 5), (23, 4)] {
            sample_window(&image, x0, y0, wts, win, &mut out);
            for j in 0..win as isize {
                for i in 0..win as isize {
                    let (x, y) = (x0 + i, y0 + j);
                    let want = wts[0] * px(x, y) + wts[1] * px(x + 1, y) + wts[2] * px(x, y + 1) + wts[3] * px(x + 1, y + 1);
                    assert_eq!(out[(j * win as isize + i) as usize].to_bits(), want.to_bits(), "window at {x0},{y0}: pixel {i},{j}");
                }
            }
        }
    }

    #[test]
    fn pyr_down_matches_the_reflecting_definition_bit_for_bit() {
        const K: [f32; 5] = [1.0, 4.0, 6.0, 4.0, 1.0];
        for (w, h) in [(37usize, 23usize), (8, 6), (5, 4)] {
            let img = texture(w, h, [0.7, 0.2]);
            let image = Image { width: w, height: h, data: img.data.iter().map(|&v| f32::from(v) + 0.25).collect() };
            let down = pyr_down(&image);
            let (dw, dh) = (w.div_ceil(2), h.div_ceil(2));
            let horizontal: Vec<f32> = (0..h * dw)
                .map(|i| (0..5).map(|k| K[k] * image.data[(i / dw) * w + reflect_101(2 * (i % dw) as isize + k as isize - 2, w)]).sum())
                .collect();
            for y in 0..dh {
                for x in 0..dw {
                    let want =
                        (0..5).map(|k| K[k] * horizontal[reflect_101(2 * y as isize + k as isize - 2, h) * dw + x]).sum::<f32>() / 256.0;
                    assert_eq!(down.data[y * dw + x].to_bits(), want.to_bits(), "{w}×{h} at {x},{y}");
                }
            }
        }
    }
}
