//! Physics-informed preprocessing of raw thermal counts (PI-EAT-SLAM §IV.A):
//!
//! 1. counts → equivalent blackbody temperature with the camera's Planck constants,
//!    T = B / ln(R / (S − O) + F);
//! 2. Stefan–Boltzmann radiance L = εσT⁴ (Eq. 4); ε and σ cancel in step 3, so L ∝ T⁴;
//! 3. radiance min–max to 8 bits, I = (L − L_min)/(L_max − L_min)·255 (Eq. 5);
//! 4. CLAHE, then the bilateral filter (following ref. 20 of the paper).
//!
//! The ablation baseline ([`Rescaling::MinMaxCounts`]) applies step 3 to the counts directly.
//! L_min and L_max are taken at the `clip_fraction` and 1 − `clip_fraction` quantiles so that
//! neither the dead and hot pixels every uncooled sensor has nor a small hot or cold object
//! sets the scale (it saturates instead); with `clip_fraction = 0` this is exactly Eq. 5.
//!
//! Before all of this, on the sensor grid, [`sensor_to_pinhole`] replaces defective pixels
//! ([`crate::frontend::defective_pixels`], `PreprocessParams::defects`), suppresses stripe FPN
//! ([`crate::frontend::fpn_suppression`], `PreprocessParams::fpn`) and undistorts; [`preprocess`]
//! itself is steps 1–4 on the undistorted counts.

use crate::frontend::defective_pixels::{replace, DefectParams};
use crate::frontend::fpn_suppression::{suppress, FpnSuppressionParams};
use crate::frontend::imgproc::bilateral::{bilateral, BilateralParams};
use crate::frontend::imgproc::clahe::{clahe, ClaheParams};
use crate::frontend::imgproc::Image;
use crate::frontend::imgproc::{saturate_u8, Gray8};
use crate::frontend::undistort::Undistorter;
use isotherm_sequence::Radiometry;

/// How counts become 8-bit intensities before CLAHE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rescaling {
    /// Stefan–Boltzmann rescaling (Eqs. 4–5).
    StefanBoltzmann,
    /// Linear min–max of the raw counts (ref. 8 of the paper).
    MinMaxCounts,
}

/// Preprocessing parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PreprocessParams {
    /// The rescaling.
    pub rescaling: Rescaling,
    /// Fraction of pixels ignored at each end when taking the min and max. 0.01 as measured
    /// (BENCHMARKS.md, issue 14, sixth pass): at 1e-3 a 330 K object covering 0.3 % of the
    /// fast half-sphere's view moves L_max from 307 to 328 K within two frames, the rest of the
    /// image loses two thirds of its grey levels, KLT loses 548 of 583 render edge points
    /// against the map's earlier contrast, and 4 frames are lost (1.65 cm); at 0.01 none are
    /// (1.05 cm), with the other originals and the tune half within −0.15 … +0.11 cm (the
    /// failing shaded facade 76.6 → 77.3 cm).
    pub clip_fraction: f64,
    /// CLAHE (None: skipped).
    pub clahe: Option<ClaheParams>,
    /// Bilateral filter (None: skipped).
    pub bilateral: Option<BilateralParams>,
    /// Stripe FPN suppression on the sensor grid, before undistortion ([`sensor_to_pinhole`];
    /// not part of [`preprocess`]).
    pub fpn: FpnSuppressionParams,
    /// Dead- and hot-pixel replacement on the sensor grid, before the stripe suppression
    /// ([`sensor_to_pinhole`]; not part of [`preprocess`]).
    pub defects: DefectParams,
}

impl Default for PreprocessParams {
    fn default() -> Self {
        Self {
            rescaling: Rescaling::StefanBoltzmann,
            clip_fraction: 0.01,
            clahe: Some(ClaheParams::default()),
            bilateral: Some(BilateralParams::default()),
            fpn: FpnSuppressionParams::default(),
            defects: DefectParams::default(),
        }
    }
}

/// Radiance up to the constant εσ (Eq. 4): T⁴ of the count's blackbody temperature, in K⁴.
/// Counts at or below the offset O (no defined temperature) give 0.
pub fn relative_radiance(radiometry: &Radiometry, counts: f64) -> f64 {
    let t = radiometry.temperature_k(counts);
    if t.is_finite() && t > 0.0 {
        t.powi(4)
    } else {
        0.0
    }
}

/// Eq. 5: min–max scaling of `values` to 0..=255 between `min` and `max` (rounded, saturated).
pub fn min_max_to_u8(values: &[f64], min: f64, max: f64) -> Vec<u8> {
    let span = max - min;
    values.iter().map(|&v| if span > 0.0 { saturate_u8(((v - min) / span * 255.0) as f32) } else { 0 }).collect()
}

/// The `q` and `1 − q` quantiles (by rank) of `values`.
pub fn robust_range(values: &[f64], q: f64) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let mut sorted: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
    if sorted.is_empty() {
        return (0.0, 0.0);
    }
    let k = ((sorted.len() as f64 * q.clamp(0.0, 0.5)) as usize).min(sorted.len() - 1);
    let (_, lo, _) = sorted.select_nth_unstable_by(k, f64::total_cmp);
    let lo = *lo;
    let k_hi = sorted.len() - 1 - k;
    let (_, hi, _) = sorted.select_nth_unstable_by(k_hi, f64::total_cmp);
    (lo, *hi)
}

/// Raw counts (possibly resampled, so not integers).
pub type Counts = Image<f32>;

/// Raw counts of the sensor grid → defect-replaced (`params.defects`), FPN-suppressed
/// (`params.fpn`), undistorted counts of the pinhole grid: what [`preprocess`] takes. (Defects
/// and stripes are removed before undistortion, where each is still one pixel or one column.)
pub fn sensor_to_pinhole(raw: &Counts, undistorter: &Undistorter, params: &PreprocessParams) -> Counts {
    // The replacement copies the frame, so it is skipped (not run as a copy) when off.
    let replaced = params.defects.enabled.then(|| replace(raw, &params.defects));
    undistorter.bilinear(&suppress(replaced.as_ref().unwrap_or(raw), &params.fpn))
}

/// The 8-bit image after rescaling (steps 1–3), before CLAHE.
pub fn rescale(raw: &Counts, radiometry: &Radiometry, params: &PreprocessParams) -> Gray8 {
    let values: Vec<f64> = match params.rescaling {
        Rescaling::StefanBoltzmann => raw.data.iter().map(|&s| relative_radiance(radiometry, f64::from(s))).collect(),
        Rescaling::MinMaxCounts => raw.data.iter().map(|&s| f64::from(s)).collect(),
    };
    let (min, max) = robust_range(&values, params.clip_fraction);
    Gray8 { width: raw.width, height: raw.height, data: min_max_to_u8(&values, min, max) }
}

/// The full preprocessing chain: rescaling, CLAHE, bilateral filter.
pub fn preprocess(raw: &Counts, radiometry: &Radiometry, params: &PreprocessParams) -> Gray8 {
    let mut image = rescale(raw, radiometry, params);
    if let Some(p) = &params.clahe {
        image = clahe(&image, p);
    }
    if let Some(p) = &params.bilateral {
        image = bilateral(&image, p);
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;

    const FLIR: Radiometry = Radiometry { r: 400_000.0, b: 1428.0, f: 1.0, o: -100.0 };

    #[test]
    fn eq4_radiance_is_the_fourth_power_of_the_camera_temperature() {
        // Hand-computed: S = R/(e^{B/T} − F) + O at T = 300 K, then T⁴ = 8.1e9 K⁴.
        let counts = 400_000.0 / ((1428.0f64 / 300.0).exp() - 1.0) - 100.0;
        assert!((counts - 3355.845).abs() < 0.01, "{counts}");
        assert!((relative_radiance(&FLIR, counts) - 8.1e9).abs() < 1.0);
        // The ratio of two radiances is (T₁/T₂)⁴ whatever ε and σ are: 310 K vs 300 K → 1.1401494.
        let ratio = relative_radiance(&FLIR, FLIR.counts(310.0)) / relative_radiance(&FLIR, FLIR.counts(300.0));
        assert!((ratio - (310.0f64 / 300.0).powi(4)).abs() < 1e-12 && (ratio - 1.140_149_4).abs() < 1e-6);
        assert_eq!(relative_radiance(&FLIR, -150.0), 0.0);
    }

    #[test]
    fn eq5_min_max_maps_the_range_to_0_255() {
        // (L − 10)/(30 − 10)·255 for L = 10, 15, 20, 30 → 0, 63.75, 127.5, 255 → 0, 64, 128, 255.
        assert_eq!(min_max_to_u8(&[10.0, 15.0, 20.0, 30.0], 10.0, 30.0), vec![0, 64, 128, 255]);
        assert_eq!(robust_range(&[5.0, 1.0, 9.0, 3.0], 0.0), (1.0, 9.0));
        // 1000 values 0..999 with 1 % clipped at each end: 10 and 989.
        let v: Vec<f64> = (0..1000).map(f64::from).collect();
        assert_eq!(robust_range(&v, 0.01), (10.0, 989.0));
    }

    #[test]
    fn stefan_boltzmann_rescaling_stretches_the_warm_end() {
        // Temperatures 295, 300, 305 K: linear in counts vs T⁴ put the middle at different grey
        // levels; in T⁴ the middle is (300⁴ − 295⁴)/(305⁴ − 295⁴)·255 = 125.0.
        let raw = Counts { width: 3, height: 1, data: [295.0, 300.0, 305.0].iter().map(|&t| FLIR.counts(t) as f32).collect() };
        let params = PreprocessParams { clip_fraction: 0.0, clahe: None, bilateral: None, ..Default::default() };
        let sb = rescale(&raw, &FLIR, &params);
        let expected = ((300.0f64.powi(4) - 295.0f64.powi(4)) / (305.0f64.powi(4) - 295.0f64.powi(4)) * 255.0).round() as i32;
        assert!((i32::from(sb.data[1]) - expected).abs() <= 1, "{:?} vs {expected}", sb.data);
        assert_eq!((sb.data[0], sb.data[2]), (0, 255));
    }
}
