//! GE-KLT edge correspondences (PI-EAT-SLAM §IV.B, Eqs. 6–11).
//!
//! Canny edge points p_rend of the rendered image are tracked into the observed image with
//! pyramidal KLT (p_track), kept if ‖p_track − p_rend‖ < τ_dist (Eq. 6), matched to the
//! nearest observed Canny edge point p_gt (an exact Euclidean nearest-edge map, Felzenszwalb
//! & Huttenlocher 2012), and kept if ‖p_gt − p_track‖ < τ_dist (Eq. 8) and the Sobel normals
//! (Eq. 7) at p_track and p_gt differ by θ < τ_angle (Eq. 9). Each match carries the residual
//! r = ‖p_gt − p_rend‖·arccos(n(p_rend)·n(p_gt)) (Eq. 10); the loss is mean r² over inliers
//! (Eq. 11). The pose optimisation that uses these matches lives in [`crate::pi_eat::tracking`].
//!
//! **Noise-adaptive Canny thresholds** (not in the paper; `noise_factor`, 0 switches it off).
//! CLAHE equalises contrast per tile, so on a view of low contrast (a blank wall 5 m away, a
//! facade at air temperature) it lifts the temporal noise until a third of the pixels pass
//! Canny's fixed thresholds: edges that are not the scene's, do not repeat from frame to frame,
//! and still yield hundreds of "inliers" because a dense edge map always has an edge within a
//! pixel of any KLT track. The median L1 Sobel magnitude of the image is the noise gauge (edges
//! are a small minority of the pixels of a textured view, so the median is set by its flat
//! regions; on a view of noise it is the noise), and both thresholds are scaled by
//! clamp(k · median / high, 1, `noise_max_scale`): unchanged where the median is low, raised
//! above the noise where it is not, so a low-contrast view gives its few real edges (a facade's
//! window outlines) instead of thousands of noise edges that outvote them.
//!
//! **Sparse views lower them** (not in the paper; `min_edge_fraction`, 0 switches it off). The
//! opposite failure: a view of few, faint outlines — a facade seen obliquely whose door and
//! window panels step by 15 grey levels over 4 px (L1 Sobel ≈ 30 against the paper's high
//! threshold of 150), or a shaded wall whose only strong edge is the wall–ground line along
//! the walk. At the paper's thresholds such a view keeps only the one or two lines that run
//! along the motion, and the motion along them is free. When the observed image has fewer than
//! `min_edge_fraction` of its pixels on edges, both thresholds are lowered in steps of
//! `lowering_step` until it has, but never below the noise rule's own level (high ≥ k · the
//! median L1 gradient) nor below `min_threshold_scale`: the strongest structure present comes
//! first, and a view whose only texture is under the noise (the shaded wall) keeps its few
//! real edges instead of thousands of noise edges. The render is matched with its own
//! thresholds times the same factor, so both images keep the same edges.

use crate::frontend::imgproc::canny::{canny_from_sobel, gradient_normals, sobel, CannyParams, Sobel};
use crate::frontend::imgproc::klt::{track, KltParams, Pyramid};
use crate::frontend::imgproc::{Gray8, Image};

/// GE-KLT parameters (the paper's thresholds by default).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeKltParams {
    /// τ_dist of Eqs. 6 and 8, px.
    pub tau_dist_px: f32,
    /// τ_angle of Eq. 9, degrees.
    pub tau_angle_deg: f32,
    /// Canny thresholds for both images.
    pub canny: CannyParams,
    /// KLT parameters.
    pub klt: KltParams,
    /// At most this many rendered edge points are tracked (evenly subsampled).
    pub max_points: usize,
    /// k of the noise-adaptive thresholds: Canny's thresholds are scaled by
    /// clamp(k · median L1 gradient / `canny.high`, 1, `noise_max_scale`) per image (0: the fixed thresholds). 4 as
    /// measured on the generalisation suite's tune half (BENCHMARKS.md, issue 14): the desk,
    /// person and room views (medians 24–36) keep the paper's thresholds, the half-sphere and
    /// NUC sequences (72–78) get about 2×, the courtyard facades (90–96) 2.4–2.5× — the sunlit
    /// facade walk 5.06 → 3.17 cm (k = 3: 4.79 cm; k = 6: 26.6 cm, 21 frames lost, its window
    /// outlines thinned out).
    pub noise_factor: f64,
    /// The thresholds are raised at most this many times. 2.5 as measured: on a nearly blank
    /// room (median 214) the uncapped 5.7× left 5–70 inliers and 57 of 120 frames lost
    /// (1.85 → 3.11 cm), capped at 2.5× none lost (1.89 cm): the room's few edges are real
    /// (95 % of them found again in the next frame) and the cap keeps enough of them; the
    /// facades need 2.4×.
    pub noise_max_scale: f64,
    /// Below this fraction of edge pixels the observed image's thresholds are lowered (0: off).
    /// 0.008 as measured on the generalisation suite's tune half (BENCHMARKS.md, issue 14,
    /// sixth pass): every view that tracks has ≥ 0.87 % of its pixels on edges (714 of a
    /// 320×256 frame; the desk, room and NUC views 1–5 %), the two courtyard facades that do
    /// not 0.2–0.8 %.
    pub min_edge_fraction: f64,
    /// Each lowering multiplies both thresholds by this.
    pub lowering_step: f64,
    /// The thresholds are lowered at most to this times the noise-adapted ones (and never below
    /// `noise_factor` × the median L1 gradient).
    pub min_threshold_scale: f64,
}

impl Default for GeKltParams {
    fn default() -> Self {
        Self {
            tau_dist_px: 25.0,
            tau_angle_deg: 45.0,
            canny: CannyParams::default(),
            klt: KltParams::default(),
            max_points: 600,
            noise_factor: 4.0,
            noise_max_scale: 2.5,
            min_edge_fraction: 0.008,
            lowering_step: 0.75,
            min_threshold_scale: 0.1,
        }
    }
}

/// The median L1 Sobel magnitude |gx| + |gy| of an image: its gradient noise gauge.
pub fn median_gradient_l1(s: &Sobel) -> f64 {
    // A histogram, not a sort: the magnitudes of 8-bit Sobel derivatives are integers in 0..=2040.
    let mut histogram = vec![0usize; 2041];
    for (x, y) in s.gx.data.iter().zip(&s.gy.data) {
        histogram[((x.abs() + y.abs()) as usize).min(2040)] += 1;
    }
    let half = s.gx.data.len().div_ceil(2);
    let mut seen = 0;
    for (magnitude, count) in histogram.iter().enumerate() {
        seen += count;
        if seen >= half.max(1) {
            return magnitude as f64;
        }
    }
    0.0
}

/// Canny's thresholds for an image whose median L1 gradient is `median_gradient`.
pub fn adapted_canny(params: &GeKltParams, median_gradient: f64) -> CannyParams {
    let scale = (params.noise_factor * median_gradient / params.canny.high.max(1.0)).clamp(1.0, params.noise_max_scale.max(1.0));
    CannyParams { low: params.canny.low * scale, high: params.canny.high * scale }
}

/// One image's edge features: Canny edges, unit normals, the nearest-edge map.
#[derive(Debug, Clone)]
pub struct EdgeImage {
    /// The 8-bit image.
    pub image: Gray8,
    /// Canny edge pixels (x, y).
    pub edges: Vec<[usize; 2]>,
    /// Unit Sobel gradient per pixel (Eq. 7).
    pub normals: Image<[f32; 2]>,
    /// KLT pyramid.
    pub pyramid: Pyramid,
    /// The median L1 Sobel magnitude (the noise gauge).
    pub median_gradient: f64,
    /// The Canny thresholds used (the configured ones, raised above the noise, or lowered on a
    /// sparse view).
    pub canny: CannyParams,
    /// The factor by which the thresholds were lowered (1: not lowered).
    pub lowering: f64,
}

/// The Canny edge pixels of an image with Sobel derivatives `s` at thresholds `canny`.
fn edges_at(s: &Sobel, canny: &CannyParams) -> Vec<[usize; 2]> {
    crate::frontend::imgproc::canny::edge_points(&canny_from_sobel(s, canny))
}

impl EdgeImage {
    /// Extracts the features of an observed image: noise-adapted thresholds, lowered while the
    /// view has fewer than `min_edge_fraction` of its pixels on edges.
    pub fn new(image: Gray8, params: &GeKltParams) -> Self {
        let s = sobel(&image);
        let median_gradient = median_gradient_l1(&s);
        let adapted = adapted_canny(params, median_gradient);
        let target = params.min_edge_fraction * (image.width * image.height) as f64;
        let step = params.lowering_step.clamp(0.05, 0.99);
        let floor = params.min_threshold_scale.max(params.noise_factor * median_gradient / adapted.high.max(1.0));
        let mut lowering = 1.0;
        let mut edges = edges_at(&s, &adapted);
        while (edges.len() as f64) < target && lowering * step >= floor {
            lowering *= step;
            edges = edges_at(&s, &adapted.scaled(lowering));
        }
        Self::assemble(image, s, median_gradient, adapted.scaled(lowering), lowering, edges, params)
    }

    /// Extracts the features of a render whose observed image was lowered by `lowering`
    /// ([`EdgeImage::lowering`]): its own noise-adapted thresholds times that factor.
    pub fn with_lowering(image: Gray8, params: &GeKltParams, lowering: f64) -> Self {
        let s = sobel(&image);
        let median_gradient = median_gradient_l1(&s);
        let canny = adapted_canny(params, median_gradient).scaled(lowering);
        let edges = edges_at(&s, &canny);
        Self::assemble(image, s, median_gradient, canny, lowering, edges, params)
    }

    fn assemble(
        image: Gray8,
        s: Sobel,
        median_gradient: f64,
        canny: CannyParams,
        lowering: f64,
        edges: Vec<[usize; 2]>,
        params: &GeKltParams,
    ) -> Self {
        let pyramid = Pyramid::new(&image, params.klt.max_level);
        Self { image, edges, normals: gradient_normals(&s), pyramid, median_gradient, canny, lowering }
    }
}

/// The exact nearest edge pixel of every pixel: index into the edge list, or `u32::MAX`.
#[derive(Debug, Clone)]
pub struct NearestEdge {
    width: usize,
    nearest: Vec<u32>,
}

/// 1-D lower envelope of parabolas (Felzenszwalb & Huttenlocher): for each x the argmin over
/// q of (x − q)² + f(q), with f = ∞ where `f[q]` is None.
fn envelope_1d(f: &[Option<(f64, u32)>], out: &mut [Option<(f64, u32)>]) {
    let n = f.len();
    let mut v: Vec<usize> = Vec::with_capacity(n);
    let mut z: Vec<f64> = Vec::with_capacity(n + 1);
    for q in 0..n {
        let Some((fq, _)) = f[q] else { continue };
        loop {
            let Some(&p) = v.last() else {
                v.push(q);
                z.clear();
                z.push(f64::NEG_INFINITY);
                break;
            };
            let fp = f[p].map_or(f64::INFINITY, |(d, _)| d);
            let s = ((fq + (q * q) as f64) - (fp + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[z.len() - 1] {
                v.pop();
                z.pop();
                continue;
            }
            v.push(q);
            z.push(s);
            break;
        }
    }
    if v.is_empty() {
        out.iter_mut().for_each(|o| *o = None);
        return;
    }
    let mut k = 0;
    for (x, o) in out.iter_mut().enumerate() {
        while k + 1 < v.len() && z[k + 1] < x as f64 {
            k += 1;
        }
        let q = v[k];
        let (fq, id) = f[q].unwrap_or((f64::INFINITY, u32::MAX));
        *o = Some(((x as f64 - q as f64).powi(2) + fq, id));
    }
}

impl NearestEdge {
    /// The nearest-edge map of `edges` on a `width × height` grid.
    pub fn new(width: usize, height: usize, edges: &[[usize; 2]]) -> Self {
        let mut grid: Vec<Option<(f64, u32)>> = vec![None; width * height];
        for (i, &[x, y]) in edges.iter().enumerate() {
            grid[y * width + x] = Some((0.0, i as u32));
        }
        // Columns, then rows.
        let mut column = vec![None; height];
        let mut out = vec![None; height];
        for x in 0..width {
            for y in 0..height {
                column[y] = grid[y * width + x];
            }
            envelope_1d(&column, &mut out);
            for y in 0..height {
                grid[y * width + x] = out[y];
            }
        }
        let mut row_out = vec![None; width];
        for y in 0..height {
            envelope_1d(&grid[y * width..(y + 1) * width], &mut row_out);
            grid[y * width..(y + 1) * width].copy_from_slice(&row_out);
        }
        Self { width, nearest: grid.into_iter().map(|g| g.map_or(u32::MAX, |(_, id)| id)).collect() }
    }

    /// Index of the edge nearest to pixel (x, y).
    pub fn at(&self, x: usize, y: usize) -> Option<usize> {
        let id = self.nearest[y * self.width + x];
        (id != u32::MAX).then_some(id as usize)
    }
}

/// An accepted correspondence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeMatch {
    /// Rendered edge point, px.
    pub rendered: [f32; 2],
    /// Its KLT track in the observed image, px.
    pub tracked: [f32; 2],
    /// The matched observed edge point, px.
    pub observed: [f32; 2],
    /// Unit normal of the observed edge (Eq. 7).
    pub observed_normal: [f32; 2],
    /// Angle between the rendered and observed normals, rad (Eq. 10's factor).
    pub theta_rad: f32,
}

impl EdgeMatch {
    /// Eq. 10: r = ‖p_gt − p_rend‖·θ.
    pub fn residual(&self) -> f32 {
        distance(self.observed, self.rendered) * self.theta_rad
    }
}

fn distance(a: [f32; 2], b: [f32; 2]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Angle between two unit vectors, rad (NaN-free).
pub fn angle_between(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] * b[0] + a[1] * b[1]).clamp(-1.0, 1.0).acos()
}

/// Eq. 11: mean of r² over the matches (0 for none).
pub fn ge_klt_loss(matches: &[EdgeMatch]) -> f64 {
    if matches.is_empty() {
        return 0.0;
    }
    matches.iter().map(|m| f64::from(m.residual()).powi(2)).sum::<f64>() / matches.len() as f64
}

/// Counts of the rejection stages, for diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MatchStats {
    /// Rendered edge points tracked.
    pub candidates: usize,
    /// Lost by KLT or rejected by Eq. 6.
    pub rejected_track: usize,
    /// Rejected by Eq. 8.
    pub rejected_distance: usize,
    /// Rejected by Eq. 9.
    pub rejected_angle: usize,
}

/// Matches the rendered image's edges to the observed image's (Eqs. 6–9).
pub fn match_edges(
    rendered: &EdgeImage,
    observed: &EdgeImage,
    nearest: &NearestEdge,
    params: &GeKltParams,
) -> (Vec<EdgeMatch>, MatchStats) {
    let stride = rendered.edges.len().div_ceil(params.max_points.max(1)).max(1);
    let points: Vec<[f32; 2]> = rendered.edges.iter().step_by(stride).map(|&[x, y]| [x as f32, y as f32]).collect();
    let mut stats = MatchStats { candidates: points.len(), ..Default::default() };
    let tracks = track(&rendered.pyramid, &observed.pyramid, &points, &params.klt);
    let tau_angle = params.tau_angle_deg.to_radians();
    let (w, h) = (observed.image.width, observed.image.height);
    let mut matches = Vec::new();
    for (&p, t) in points.iter().zip(&tracks) {
        let Some(t) = *t else {
            stats.rejected_track += 1;
            continue;
        };
        if distance(t, p) >= params.tau_dist_px || !(t[0] >= 0.0 && t[1] >= 0.0 && t[0] < w as f32 - 0.5 && t[1] < h as f32 - 0.5) {
            stats.rejected_track += 1;
            continue;
        }
        let (tx, ty) = (t[0].round() as usize, t[1].round() as usize);
        let Some(k) = nearest.at(tx, ty) else {
            stats.rejected_distance += 1;
            continue;
        };
        let [gx, gy] = observed.edges[k];
        let g = [gx as f32, gy as f32];
        if distance(g, t) >= params.tau_dist_px {
            stats.rejected_distance += 1;
            continue;
        }
        let n_gt = observed.normals.at(gx, gy);
        let n_track = observed.normals.at(tx, ty);
        if angle_between(n_track, n_gt) >= tau_angle {
            stats.rejected_angle += 1;
            continue;
        }
        let n_rend = rendered.normals.at(p[0] as usize, p[1] as usize);
        matches.push(EdgeMatch { rendered: p, tracked: t, observed: g, observed_normal: n_gt, theta_rad: angle_between(n_rend, n_gt) });
    }
    (matches, stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq10_and_eq11_by_hand() {
        // ‖(3, 4)‖ = 5 px, normals 60° apart: r = 5·π/3 = 5.235988; two such matches and one
        // with aligned normals give L = (2·27.415568 + 0)/3 = 18.277045.
        let m = EdgeMatch {
            rendered: [10.0, 10.0],
            tracked: [12.0, 13.0],
            observed: [13.0, 14.0],
            observed_normal: [1.0, 0.0],
            theta_rad: angle_between([1.0, 0.0], [0.5, 0.75f32.sqrt()]),
        };
        assert!((m.residual() - 5.235_988).abs() < 1e-5);
        let aligned = EdgeMatch { theta_rad: angle_between([0.0, 1.0], [0.0, 1.0]), ..m };
        assert_eq!(aligned.residual(), 0.0);
        assert!((ge_klt_loss(&[m, m, aligned]) - 18.277_045).abs() < 1e-4);
        assert_eq!(ge_klt_loss(&[]), 0.0);
    }

    #[test]
    fn nearest_edge_map_is_exact() {
        let edges = vec![[2, 3], [17, 1], [9, 12], [0, 14]];
        let map = NearestEdge::new(20, 15, &edges);
        for y in 0..15 {
            for x in 0..20 {
                let d = |e: &[usize; 2]| (x as f64 - e[0] as f64).powi(2) + (y as f64 - e[1] as f64).powi(2);
                let best = edges.iter().map(d).fold(f64::INFINITY, f64::min);
                assert_eq!(d(&edges[map.at(x, y).unwrap()]), best, "({x}, {y})");
            }
        }
        assert_eq!(NearestEdge::new(4, 4, &[]).at(1, 1), None);
    }

    #[test]
    fn eqs_6_8_9_reject_what_they_should() {
        // A warm disc of radius 15 px centred at x = 40 (rendered) and x = 43 (observed): every
        // match moves about 3 px right with aligned normals; a flipped-polarity observation
        // (cold disc) fails Eq. 9. (A straight edge alone is rejected by KLT's eigenvalue test:
        // the aperture problem.)
        let step = |cx: f32, flip: bool| {
            let data = (0..96 * 80)
                .map(|i| {
                    let (x, y) = ((i % 96) as f32 - cx, (i / 96) as f32 - 40.0);
                    if (x * x + y * y < 225.0) != flip {
                        200
                    } else {
                        40
                    }
                })
                .collect();
            EdgeImage::new(Gray8 { width: 96, height: 80, data }, &GeKltParams::default())
        };
        let params = GeKltParams::default();
        let rendered = step(40.0, false);
        let observed = step(43.0, false);
        let (matches, stats) = match_edges(&rendered, &observed, &NearestEdge::new(96, 80, &observed.edges), &params);
        assert!(matches.len() > 20, "{stats:?}");
        for m in &matches {
            assert!((m.tracked[0] - m.rendered[0] - 3.0).abs() < 0.5 && (m.tracked[1] - m.rendered[1]).abs() < 0.5, "{m:?}");
            assert!((m.observed[0] - m.tracked[0]).abs() <= 1.0 && m.theta_rad < 0.3, "{m:?}");
        }
        let flipped = step(43.0, true);
        let (matches, stats) = match_edges(&rendered, &flipped, &NearestEdge::new(96, 80, &flipped.edges), &params);
        assert!(matches.is_empty() && stats.rejected_angle + stats.rejected_track == stats.candidates, "{stats:?}");
        // Eq. 6/8: with τ_dist = 2 px a 3 px shift is rejected.
        let tight = GeKltParams { tau_dist_px: 2.0, ..params };
        let (matches, _) = match_edges(&rendered, &observed, &NearestEdge::new(96, 80, &observed.edges), &tight);
        assert!(matches.is_empty());
    }

    /// A deterministic image: `base(x, y)` plus uniform noise of ± `amplitude`.
    fn noisy(base: impl Fn(usize, usize) -> f32, amplitude: f32) -> Gray8 {
        let (w, h) = (160, 128);
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let data = (0..w * h)
            .map(|i| {
                state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                let u = (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0;
                (base(i % w, i / w) + amplitude * u).round().clamp(0.0, 255.0) as u8
            })
            .collect();
        Gray8 { width: w, height: h, data }
    }

    #[test]
    fn canny_thresholds_rise_above_the_noise_and_only_there() {
        let params = GeKltParams::default();
        // The median of |gx| + |gy|, exactly: a ramp of 3 per column has |gx| = 8 · 3 = 24
        // everywhere inside and 12 on the two replicated border columns.
        let ramp = Gray8 { width: 40, height: 10, data: (0..400).map(|i| (i % 40 * 3) as u8).collect() };
        assert_eq!(median_gradient_l1(&sobel(&ramp)), 24.0);
        // A textured view with faint noise keeps the paper's thresholds and its edges.
        let squares = |x: usize, y: usize| if (x / 20 + y / 20).is_multiple_of(2) { 60.0 } else { 190.0 };
        let clean = EdgeImage::new(noisy(squares, 3.0), &params);
        assert_eq!(clean.canny, params.canny, "median {}", clean.median_gradient);
        let fixed = EdgeImage::new(noisy(squares, 3.0), &GeKltParams { noise_factor: 0.0, ..params });
        assert_eq!(clean.edges, fixed.edges);
        // A view of noise alone (a blank wall after CLAHE): the fixed thresholds find edges in
        // a large share of the pixels, the adapted ones few.
        let blank = |_: usize, _: usize| 128.0;
        let fixed = EdgeImage::new(noisy(blank, 25.0), &GeKltParams { noise_factor: 0.0, ..params });
        let adapted = EdgeImage::new(noisy(blank, 25.0), &params);
        let pixels = 160 * 128;
        assert!(fixed.edges.len() * 5 > pixels, "{}", fixed.edges.len());
        assert!(adapted.edges.len() * 50 < fixed.edges.len(), "{} -> {}", fixed.edges.len(), adapted.edges.len());
        let scale = adapted.canny.high / params.canny.high;
        assert!(scale > 1.5 && (adapted.canny.low / params.canny.low - scale).abs() < 1e-12, "{:?}", adapted.canny);
        // The same noise on the squares: their outlines are still found.
        let textured = EdgeImage::new(noisy(squares, 25.0), &params);
        let on_outline = textured.edges.iter().filter(|&&[x, y]| x % 20 <= 1 || x % 20 >= 19 || y % 20 <= 1 || y % 20 >= 19).count();
        assert!(on_outline * 10 >= textured.edges.len() * 9 && on_outline > 1500, "{on_outline} of {}", textured.edges.len());
    }

    #[test]
    fn a_sparse_view_lowers_the_thresholds_to_its_faint_outlines_and_no_further() {
        let params = GeKltParams::default();
        let pixels = 160 * 128;
        // A panel 16 grey levels darker than the wall, its outline a 4 px ramp (L1 Sobel ≈ 32,
        // under the paper's high threshold of 150), with faint noise.
        let ramp = |d: f32| (d / 4.0).clamp(0.0, 1.0);
        let panel = |x: usize, y: usize| {
            let inside = ramp(x as f32 - 40.0).min(ramp(110.0 - x as f32)).min(ramp(y as f32 - 30.0)).min(ramp(100.0 - y as f32));
            150.0 - 16.0 * inside
        };
        let fixed = EdgeImage::new(noisy(panel, 1.0), &GeKltParams { min_edge_fraction: 0.0, ..params });
        assert!(fixed.edges.is_empty() && fixed.lowering == 1.0, "{} edges", fixed.edges.len());
        let lowered = EdgeImage::new(noisy(panel, 1.0), &params);
        assert!(lowered.lowering < 0.5 && lowered.canny.high < 60.0, "{:?}", lowered.canny);
        assert!(lowered.edges.len() as f64 >= params.min_edge_fraction * pixels as f64, "{}", lowered.edges.len());
        let on_outline = lowered
            .edges
            .iter()
            .filter(|&&[x, y]| (36..=114).contains(&x) && (26..=104).contains(&y) && !((46..=104).contains(&x) && (36..=94).contains(&y)))
            .count();
        assert_eq!(on_outline, lowered.edges.len(), "edges off the outline");
        // The render of the same view with the observed image's factor finds the same edges.
        let render = EdgeImage::with_lowering(noisy(panel, 1.0), &params, lowered.lowering);
        assert_eq!(render.edges, lowered.edges);
        // A textured view is not lowered.
        let squares = |x: usize, y: usize| if (x / 20 + y / 20).is_multiple_of(2) { 60.0 } else { 190.0 };
        assert_eq!(EdgeImage::new(noisy(squares, 3.0), &params).lowering, 1.0);
        // A view of noise alone is lowered no further than k × its median gradient: it keeps
        // far fewer edges than thresholds at the floor scale would give it.
        let blank = |_: usize, _: usize| 128.0;
        let noise = EdgeImage::new(noisy(blank, 6.0), &params);
        assert!(
            noise.canny.high >= params.noise_factor * noise.median_gradient * params.lowering_step,
            "{:?} {}",
            noise.canny,
            noise.median_gradient
        );
        let floor = EdgeImage::with_lowering(noisy(blank, 6.0), &params, params.min_threshold_scale);
        assert!(noise.edges.len() * 10 < floor.edges.len(), "{} vs {}", noise.edges.len(), floor.edges.len());
    }
}
