//! Suppression of stripe fixed-pattern noise (FPN) before undistortion (issue 14, item 3).
//!
//! An uncooled focal plane adds an offset pattern to every frame that drifts with the sensor
//! temperature and does not move with the scene; its column stripes (one random offset per
//! column read-out amplifier) survive Stefan–Boltzmann rescaling, are amplified by CLAHE in
//! flat regions, and become false Canny edges that GE-KLT matches at zero image motion.
//!
//! **Algorithm** (per frame, on the raw counts S of the *sensor* grid, i.e. before
//! undistortion, where a stripe is still one column; H rows, W columns):
//!
//! 1. *Column steps.* For each column x ≥ 1 the rows' differences d_y = S(x, y) − S(x − 1, y)
//!    are taken; their median m and robust spread σ_y (1.4826 × the median absolute deviation)
//!    are computed, and the step Δ(x) is the mean of the d_y within 2.5σ_y of m (a trimmed
//!    mean: a stripe adds the same step to every row, a scene edge only to the rows it
//!    crosses — a curved or slanted edge crosses a column in a few rows — and those fall out;
//!    a plain median would be noisier, and its error under the per-pixel noise would sum in
//!    step 3 into a wander that changes from frame to frame). Its squared standard error
//!    σ_ε²(x) is the kept values' variance over their number. The step is *consistent* when
//!    each of 4 bands of rows agrees with it: at least 75 % of the band's rows are kept, and
//!    the band's own trimmed mean is within 4 standard errors (σ_y/√n) of Δ(x).
//! 2. *Stripe or scene.* The typical step (the median of Δ over the columns: the scene's
//!    horizontal gradient) is taken out. A step further than `outlier_sigmas` robust standard
//!    deviations σ_Δ (1.4826 × the median absolute deviation of Δ over the columns) from it
//!    that is not consistent, or one further than 6σ_Δ, is a straight vertical scene edge in
//!    much of the column (a door frame) and is set to 0, so the edge stays in the image; a
//!    consistent step in the stripes' Gaussian tail is corrected (left alone, one such column
//!    keeps a stripe many times the typical one). With `shrink` the remaining steps are
//!    multiplied by the Wiener gain max(0, 1 − σ_ε²/σ_Δ²), σ_ε² the median over the columns of
//!    σ_ε²(x): near 1 under strong stripes, near 0 where the steps are no larger than their own
//!    estimation error, so a frame without stripes is left nearly untouched.
//! 3. *Profile.* The steps are summed into a profile C(x) and its smooth part is removed:
//!    ĉ(x) = C(x) − ℓₓ(x), ℓₓ the weighted least-squares line through C with Gaussian weights
//!    exp(−(j − x)²/2s²) on the columns j within 3s (s = `smoothing_sigma_px`; cut off at the
//!    image border, where a line fit, unlike an average, stays unbiased on a ramp). The smooth
//!    part holds the slow random walk that the per-step errors sum to and the low-frequency
//!    part of the stripes, which makes no edges (a Gaussian's smooth output has steps ∝ s^−3/2
//!    of the stripes'; a moving average's would fall only as 1/s).
//! 4. ĉ(x) is subtracted from column x.
//!
//! With `rows`, row stripes are removed the same way, rows and columns swapped, after the
//! columns. What is left of a stripe step is the error of a mean over H rows, about σ·√2/√H
//! for per-pixel noise σ (0.09σ at 256 rows): far below the stripes it removes. What no single
//! frame can tell from a stripe is a straight vertical scene step spanning (nearly) the whole
//! column and no larger than the stripes: it is weakened.
//!
//! **Invariants.** The output depends on this frame alone (stateless), is computed
//! sequentially in a fixed order (the same bits whatever the thread count), and has the
//! input's size; with `enabled = false`, or neither direction chosen, the input is returned
//! unchanged. The correction is one constant per column (and per row with `rows`), in counts,
//! with zero mean over the columns: nothing but stripes is added or removed, the frame's mean
//! is kept, and an image S(x, y) = f(y) + a·x (any vertical profile, one horizontal slope) is
//! unchanged up to rounding.

use crate::frontend::imgproc::Image;

/// FPN suppression parameters (`[preprocess.fpn]`, `preprocess.fpn.enabled=true` to switch it
/// on). Off by default, as measured (BENCHMARKS.md, issue 14): on a strong column-stripe
/// sequence it removes 46× of the FPN edges, but on the generalisation suite's tune half it
/// makes no scenario's ATE better — within 0.12 cm on the corrected sensor, the tune FPN
/// warm-up orbit included, where it removes 10× of the FPN edges (fifth pass, 2026-12-24).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FpnSuppressionParams {
    /// Whether the suppression runs at all.
    pub enabled: bool,
    /// Remove column stripes (the simulator's and most microbolometers' dominant pattern).
    pub columns: bool,
    /// Remove row stripes too (off by default: the simulator has none, and wide horizontal
    /// scene structure is commoner than tall vertical structure).
    pub rows: bool,
    /// σ of the Gaussian weights of the local line fit that is the smooth part of the stripe
    /// profile, px (at least 0.5).
    pub smoothing_sigma_px: f32,
    /// Line-to-line steps further than this many robust standard deviations from the typical
    /// one are scene edges, not stripes, unless every band of the line agrees with them.
    pub outlier_sigmas: f32,
    /// Shrink the steps by 1 − σ_ε²/σ_Δ² (the share of their spread that is stripes, not the
    /// error of their estimate), so a frame without stripes is left nearly untouched.
    pub shrink: bool,
}

impl Default for FpnSuppressionParams {
    fn default() -> Self {
        Self { enabled: false, columns: true, rows: false, smoothing_sigma_px: 8.0, outlier_sigmas: 3.0, shrink: true }
    }
}

/// Row differences further than this many robust standard deviations from their median are
/// left out of a column step's mean (scene edges crossing the column).
const TRIM: f32 = 2.5;

/// The rows are cut into this many bands for the consistency test of a step.
const BANDS: usize = 4;

/// A band agrees with its column's step when at least this share of its rows are kept by the
/// trimmed mean …
const MIN_BAND_SHARE: f32 = 0.75;

/// … and its own trimmed mean is within this many standard errors of the column's.
const BAND_Z: f32 = 4.0;

/// A step further than this many robust standard deviations from the typical one is a scene
/// edge even when every band agrees (Gaussian stripes never get there).
const MAX_STRIPE_SIGMAS: f32 = 6.0;

/// One column step estimate.
struct Step {
    /// The trimmed mean of the rows' differences.
    mean: f32,
    /// Its squared standard error.
    error2: f32,
    /// Whether every band of rows agrees with it.
    consistent: bool,
}

/// The step of one column from its rows' differences `d` (`scratch` is as long).
fn trimmed_step(d: &[f32], scratch: &mut [f32]) -> Step {
    let h = d.len();
    scratch.copy_from_slice(d);
    let centre = median(scratch);
    scratch.iter_mut().zip(d).for_each(|(s, v)| *s = (v - centre).abs());
    let sigma = 1.4826 * median(scratch);
    let keep = |v: f32| (v - centre).abs() <= TRIM * sigma;
    let band_sums: Vec<(f64, f64, usize, usize)> = (0..BANDS)
        .map(|b| {
            let rows = &d[b * h / BANDS..(b + 1) * h / BANDS];
            let (mut sum, mut sum2, mut n) = (0.0f64, 0.0f64, 0usize);
            for &v in rows.iter().filter(|&&v| keep(v)) {
                sum += f64::from(v);
                sum2 += f64::from(v).powi(2);
                n += 1;
            }
            (sum, sum2, n, rows.len())
        })
        .collect();
    let (sum, sum2, n) = band_sums.iter().fold((0.0, 0.0, 0), |(a, b, c), &(s, s2, k, _)| (a + s, b + s2, c + k));
    let n_f = n.max(1) as f64;
    let mean = sum / n_f;
    let error2 = ((sum2 / n_f - mean * mean).max(0.0) / n_f) as f32;
    let consistent = band_sums.iter().all(|&(s, _, k, rows)| {
        rows == 0
            || (k as f32 >= MIN_BAND_SHARE * rows as f32
                && ((s / k as f64 - mean).abs() as f32) <= BAND_Z * sigma / (k as f32).sqrt() + 1e-3 * (mean.abs() as f32 + 1.0))
    });
    Step { mean: mean as f32, error2, consistent }
}

/// Median of `values` (the mean of the two middle values for an even count; 0 for none).
/// Reorders `values`.
fn median(values: &mut [f32]) -> f32 {
    let n = values.len();
    if n == 0 {
        return 0.0;
    }
    let (_, &mut upper, _) = values.select_nth_unstable_by(n / 2, f32::total_cmp);
    if n % 2 == 1 {
        return upper;
    }
    let lower = values[..n / 2].iter().copied().fold(f32::NEG_INFINITY, f32::max);
    0.5 * (lower + upper)
}

/// ĉ(x) of every column of `image` (steps 1–3 of the module documentation).
pub fn column_offsets(image: &Image<f32>, params: &FpnSuppressionParams) -> Vec<f32> {
    let (w, h) = (image.width, image.height);
    if w < 2 || h == 0 {
        return vec![0.0; w];
    }
    // 1. Column-to-column steps (see the module documentation).
    let mut column = vec![0.0f32; h];
    let mut deviations = vec![0.0f32; h];
    let mut consistent = Vec::with_capacity(w);
    let (mut steps, mut errors2): (Vec<f32>, Vec<f32>) = (1..w)
        .map(|x| {
            for (y, d) in column.iter_mut().enumerate() {
                *d = image.data[y * w + x] - image.data[y * w + x - 1];
            }
            let step = trimmed_step(&column, &mut deviations);
            consistent.push(step.consistent);
            (step.mean, step.error2)
        })
        .unzip();
    // 2. The typical step out; scene edges to 0; the rest shrunk by the share of their spread
    //    that is not estimation error.
    let typical = median(&mut steps.clone());
    let mut deviations: Vec<f32> = steps.iter().map(|s| (s - typical).abs()).collect();
    let spread = 1.4826 * median(&mut deviations);
    let (limit, hard_limit) = (params.outlier_sigmas * spread, MAX_STRIPE_SIGMAS * spread);
    let gain = if params.shrink && spread > 0.0 { (1.0 - median(&mut errors2) / (spread * spread)).max(0.0) } else { 1.0 };
    for (s, &consistent) in steps.iter_mut().zip(&consistent) {
        *s -= typical;
        let scene = s.abs() > hard_limit || (s.abs() > limit && !consistent);
        *s = if scene { 0.0 } else { gain * *s };
    }
    // 3. Profile and its high-pass.
    let mut profile = Vec::with_capacity(w);
    let mut sum = 0.0f64;
    profile.push(0.0f64);
    for &s in &steps {
        sum += f64::from(s);
        profile.push(sum);
    }
    // Gaussian-weighted line fits (σ = `smoothing_sigma_px`, cut at 3σ and at the border).
    let sigma = f64::from(params.smoothing_sigma_px).max(0.5);
    let reach = (3.0 * sigma).ceil() as usize;
    let weights: Vec<f64> = (0..=reach).map(|d| (-0.5 * (d as f64 / sigma).powi(2)).exp()).collect();
    let offsets: Vec<f64> = (0..w)
        .map(|x| {
            let (a, b) = (x.saturating_sub(reach), (x + reach).min(w - 1));
            let (mut s0, mut s1, mut s2, mut sc, mut sxc) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for (j, &c) in profile.iter().enumerate().take(b + 1).skip(a) {
                let (wt, u) = (weights[j.abs_diff(x)], j as f64 - x as f64);
                s0 += wt;
                s1 += wt * u;
                s2 += wt * u * u;
                sc += wt * c;
                sxc += wt * u * c;
            }
            // The fit's value at u = 0: (s2·Σwc − s1·Σwuc) / (s0·s2 − s1²).
            let det = s0 * s2 - s1 * s1;
            let fit = if det > 1e-12 * s0 * s0 { (s2 * sc - s1 * sxc) / det } else { sc / s0 };
            profile[x] - fit
        })
        .collect();
    let mean = offsets.iter().sum::<f64>() / w as f64;
    offsets.iter().map(|&c| (c - mean) as f32).collect()
}

fn transpose(image: &Image<f32>) -> Image<f32> {
    let (w, h) = (image.width, image.height);
    let mut data = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            data[x * h + y] = image.data[y * w + x];
        }
    }
    Image { width: h, height: w, data }
}

fn remove_column_offsets(image: &mut Image<f32>, params: &FpnSuppressionParams) {
    let offsets = column_offsets(image, params);
    if image.width == 0 {
        return;
    }
    for row in image.data.chunks_mut(image.width) {
        for (v, c) in row.iter_mut().zip(&offsets) {
            *v -= c;
        }
    }
}

/// The frame with its stripe FPN suppressed (the input itself when disabled).
pub fn suppress(image: &Image<f32>, params: &FpnSuppressionParams) -> Image<f32> {
    let mut out = image.clone();
    if !params.enabled || out.width == 0 || out.height == 0 {
        return out;
    }
    if params.columns {
        remove_column_offsets(&mut out, params);
    }
    if params.rows {
        let mut t = transpose(&out);
        remove_column_offsets(&mut t, params);
        out = transpose(&t);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults, switched on.
    fn on() -> FpnSuppressionParams {
        FpnSuppressionParams { enabled: true, ..Default::default() }
    }

    /// A deterministic pseudo-random value in [−1, 1] for index i.
    fn hash_unit(i: u64) -> f32 {
        let mut z = i.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 40) as f32 / (1u64 << 23) as f32 - 1.0
    }

    fn image(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> Image<f32> {
        Image { width: w, height: h, data: (0..w * h).map(|i| f(i % w, i / w)).collect() }
    }

    fn rms(a: &[f32]) -> f32 {
        (a.iter().map(|v| v * v).sum::<f32>() / a.len() as f32).sqrt()
    }

    #[test]
    fn median_of_odd_even_and_empty() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&mut []), 0.0);
    }

    #[test]
    fn stripes_are_removed_and_a_step_edge_and_a_ramp_are_kept() {
        // Scene: a horizontal ramp (2 counts/px) with a 200-count vertical step edge at x = 70
        // over the rows 10..90 of 100 (a door frame: in most rows, and between 3 and 6 times the
        // stripes' step spread, so only the band test tells it from a stripe) and a 300-count
        // disc; plus random column stripes of RMS 35 counts (steps' RMS 49), one of them (x = 40)
        // 200 counts further out (a consistent step in the tail), and ±5-count pixel noise.
        let (w, h) = (160, 100);
        let scene = |x: usize, y: usize| {
            let (dx, dy) = (x as f32 - 120.0, y as f32 - 50.0);
            let step = if x >= 70 && (10..90).contains(&y) { 200.0 } else { 0.0 };
            let disc = if dx * dx + dy * dy < 400.0 { 300.0 } else { 0.0 };
            7000.0 + 2.0 * x as f32 + step + disc
        };
        let stripe = |x: usize| 60.0 * hash_unit(x as u64) + if x == 40 { 200.0 } else { 0.0 };
        let noise = |x: usize, y: usize| 5.0 * hash_unit(1_000_000 + (y * w + x) as u64);
        let observed = image(w, h, |x, y| scene(x, y) + stripe(x) + noise(x, y));
        let out = suppress(&observed, &on());
        assert_eq!((out.width, out.height), (w, h));
        // The correction is one offset per column: out − observed is column-constant, so the
        // residual stripe of column x is e(x) = out − scene − noise in any row.
        let residual: Vec<f32> = (0..w).map(|x| out.at(x, 0) - scene(x, 0) - noise(x, 0)).collect();
        for x in 0..w {
            let spread = (0..h).map(|y| out.at(x, y) - scene(x, y) - noise(x, y) - residual[x]).fold(0.0f32, |m, v| m.max(v.abs()));
            assert!(spread < 1e-2, "column {x}: the correction is not one offset per column ({spread})");
        }
        // The column-to-column jumps of the stripes (the false edges) shrink > 10×, the tail
        // stripe's included.
        let jumps = |c: &[f32]| rms(&c.windows(2).map(|p| p[1] - p[0]).collect::<Vec<_>>());
        let (before, after) = (jumps(&(0..w).map(stripe).collect::<Vec<_>>()), jumps(&residual));
        assert!(before > 40.0 && after < before / 10.0, "stripe jumps rms {before} -> {after}");
        let tail = (residual[40] - residual[39]).abs().max((residual[41] - residual[40]).abs());
        assert!(tail < 15.0, "the tail stripe's steps are left: {tail}");
        // The step edge keeps its height within 5 % in the rows it spans (its own column's
        // stripe step is left, unseen under the edge), and the ramp its slope.
        let edge = |img: &Image<f32>| (10..90).map(|y| img.at(71, y) - img.at(69, y)).sum::<f32>() / 80.0;
        let clean = image(w, h, |x, y| scene(x, y) + noise(x, y));
        let unseen = stripe(70) - stripe(69);
        assert!((edge(&out) - edge(&clean) - unseen).abs() < 0.05 * 200.0, "step {} -> {} ({unseen})", edge(&clean), edge(&out));
        let slope = |img: &Image<f32>| {
            // Least-squares slope of the mean of rows 0..10 (no step, no disc) over x.
            let profile: Vec<f32> = (0..w).map(|x| (0..10).map(|y| img.at(x, y)).sum::<f32>() / 10.0).collect();
            let mx = (w - 1) as f32 / 2.0;
            let mp = profile.iter().sum::<f32>() / w as f32;
            let sxy: f32 = profile.iter().enumerate().map(|(x, p)| (x as f32 - mx) * (p - mp)).sum();
            sxy / (0..w).map(|x| (x as f32 - mx).powi(2)).sum::<f32>()
        };
        assert!((slope(&out) - slope(&clean)).abs() < 0.1, "ramp {} -> {}", slope(&clean), slope(&out));
        // Without the band test (every step within 6σ taken for a stripe) the door frame would
        // be flattened: the test above is not vacuous.
        let all = FpnSuppressionParams { outlier_sigmas: 6.0, ..on() };
        let flattened = suppress(&observed, &all);
        assert!(edge(&flattened) < 0.8 * edge(&clean), "{}", edge(&flattened));
        // Deterministic.
        assert_eq!(suppress(&observed, &on()), out);
    }

    #[test]
    fn disabled_or_stripe_free_input_is_unchanged_and_rows_work_like_columns() {
        let img = image(40, 30, |x, y| 5000.0 + 20.0 * hash_unit((y * 40 + x) as u64));
        assert_eq!(suppress(&img, &FpnSuppressionParams { enabled: false, ..on() }), img);
        assert_eq!(suppress(&img, &FpnSuppressionParams { columns: false, ..on() }), img);
        // f(y) + a·x with exact (integer) values: unchanged.
        let ramp = image(40, 30, |x, y| 6000.0 + 3.0 * x as f32 + (y * y % 17) as f32);
        assert_eq!(suppress(&ramp, &on()), ramp);
        // Row stripes are left alone by the default and removed with `rows`.
        let striped = image(40, 100, |_, y| 6000.0 + 50.0 * hash_unit(y as u64));
        let jump_rms = |img: &Image<f32>| rms(&(1..100).map(|y| img.at(20, y) - img.at(20, y - 1)).collect::<Vec<_>>());
        assert_eq!(suppress(&striped, &on()), striped);
        let rows = FpnSuppressionParams { columns: false, rows: true, ..on() };
        assert!(jump_rms(&suppress(&striped, &rows)) < jump_rms(&striped) / 10.0);
        // Tiny images do not panic.
        for (w, h) in [(1, 1), (1, 5), (5, 1)] {
            let tiny = image(w, h, |x, y| (x + 7 * y) as f32);
            assert_eq!(suppress(&tiny, &FpnSuppressionParams { rows: true, ..on() }).data.len(), w * h);
        }
    }
}
