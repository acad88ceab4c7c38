//! The bilateral filter (Tomasi & Manduchi 1998) for 8-bit images, as OpenCV's
//! `cv::bilateralFilter`: out(p) = Σ_q I(q)·w_s(|p − q|)·w_c(|I(q) − I(p)|) / Σ_q w_s·w_c over the
//! disc |p − q| ≤ r, with w_s(d) = exp(−d²/2σ_s²), w_c(c) = exp(−c²/2σ_c²),
//! r = d/2 (or round(1.5·σ_s) when d ≤ 0), and `BORDER_REFLECT_101` outside the image.

use super::{reflect_101, saturate_u8, Gray8};
use rayon::prelude::*;

/// Bilateral filter parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BilateralParams {
    /// Neighbourhood diameter in pixels (≤ 0: from `sigma_space_px`).
    pub diameter_px: i32,
    /// σ of the range (grey-level) weight.
    pub sigma_color: f64,
    /// σ of the spatial weight, px.
    pub sigma_space_px: f64,
}

impl Default for BilateralParams {
    /// A 5-pixel filter (OpenCV's recommended size for real-time use), σ_c = σ_s·15 = 75.
    fn default() -> Self {
        Self { diameter_px: 5, sigma_color: 75.0, sigma_space_px: 75.0 }
    }
}

/// Applies the filter.
pub fn bilateral(image: &Gray8, params: &BilateralParams) -> Gray8 {
    let sigma_color = if params.sigma_color <= 0.0 { 1.0 } else { params.sigma_color };
    let sigma_space = if params.sigma_space_px <= 0.0 { 1.0 } else { params.sigma_space_px };
    let radius = if params.diameter_px <= 0 { (sigma_space * 1.5).round() as i32 } else { params.diameter_px / 2 }.max(1);
    let color_coeff = -0.5 / (sigma_color * sigma_color);
    let space_coeff = -0.5 / (sigma_space * sigma_space);
    let color_weight: Vec<f32> = (0..256).map(|i| ((i * i) as f64 * color_coeff).exp() as f32).collect();
    let mut taps: Vec<(isize, isize, f32)> = Vec::new();
    for i in -radius..=radius {
        for j in -radius..=radius {
            let r2 = f64::from(i * i + j * j);
            if r2.sqrt() > f64::from(radius) {
                continue;
            }
            taps.push((j as isize, i as isize, (r2 * space_coeff).exp() as f32));
        }
    }
    let (w, h) = (image.width, image.height);
    let mut out = Gray8::filled(w, h, 0);
    out.data.par_chunks_mut(w.max(1)).enumerate().for_each(|(y, row)| {
        for (x, o) in row.iter_mut().enumerate() {
            let centre = i32::from(image.data[y * w + x]);
            let (mut sum, mut wsum) = (0.0f32, 0.0f32);
            for &(dx, dy, ws) in &taps {
                let sx = reflect_101(x as isize + dx, w);
                let sy = reflect_101(y as isize + dy, h);
                let v = image.data[sy * w + sx];
                let weight = ws * color_weight[(i32::from(v) - centre).unsigned_abs() as usize];
                sum += f32::from(v) * weight;
                wsum += weight;
            }
            *o = saturate_u8(sum / wsum);
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_a_step_and_averages_a_flat_patch() {
        // A step of 200 grey levels with σ_c = 10 is preserved exactly; ±1 noise is smoothed.
        let (w, h) = (20, 10);
        let data = (0..w * h).map(|i| if i % w < 10 { 20 + (i % 2) as u8 } else { 220 }).collect();
        let out =
            bilateral(&Gray8 { width: w, height: h, data }, &BilateralParams { diameter_px: 5, sigma_color: 10.0, sigma_space_px: 3.0 });
        for y in 0..h {
            assert_eq!(out.at(15, y), 220);
            assert!((20..=21).contains(&out.at(4, y)));
        }
    }
}
