//! The edge-aware smoothness loss of PI-EAT-SLAM (§IV.E, Eqs. 16–17):
//!
//! L = 1/(4M) Σ_ij (|R_{i±1,j} − R_ij| + |R_{i,j±1} − R_ij|)·(1 − w_ij),
//! w_ij = σ(α(|∇R_ij| − β)),
//!
//! on the rendered, rescaled image R in [0, 1] (M pixels; the four neighbour differences of a
//! pixel, those outside the image omitted). |∇R| is the 3 × 3 Sobel magnitude with replicated
//! borders. The edge weight is treated as a constant in the gradient (a stop-gradient): it
//! selects where to smooth, and letting it move would reward sharpening every edge to escape
//! the penalty. The paper's α = 8, β = 0.1.

use crate::frontend::imgproc::replicate;

/// Eq. 17's parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EdgeWeightParams {
    /// Sensitivity α.
    pub alpha: f64,
    /// Threshold β on the Sobel magnitude.
    pub beta: f64,
}

impl Default for EdgeWeightParams {
    fn default() -> Self {
        Self { alpha: 8.0, beta: 0.1 }
    }
}

/// Sobel gradient magnitude of an f32 image (replicated borders).
pub fn sobel_magnitude(image: &[f32], width: usize, height: usize) -> Vec<f32> {
    let px = |x: isize, y: isize| image[replicate(y, height) * width + replicate(x, width)];
    let mut out = vec![0.0; width * height];
    for y in 0..height as isize {
        for x in 0..width as isize {
            let gx = px(x + 1, y - 1) + 2.0 * px(x + 1, y) + px(x + 1, y + 1) - px(x - 1, y - 1) - 2.0 * px(x - 1, y) - px(x - 1, y + 1);
            let gy = px(x - 1, y + 1) + 2.0 * px(x, y + 1) + px(x + 1, y + 1) - px(x - 1, y - 1) - 2.0 * px(x, y - 1) - px(x + 1, y - 1);
            out[y as usize * width + x as usize] = (gx * gx + gy * gy).sqrt();
        }
    }
    out
}

/// Eq. 17: w = σ(α(|∇R| − β)) per pixel.
pub fn edge_weights(image: &[f32], width: usize, height: usize, params: &EdgeWeightParams) -> Vec<f32> {
    sobel_magnitude(image, width, height)
        .iter()
        .map(|&g| (1.0 / (1.0 + (-params.alpha * (f64::from(g) - params.beta)).exp())) as f32)
        .collect()
}

/// Eq. 16 with fixed weights `w`; adds `scale·∂L/∂R` into `grad` and returns L.
pub fn edge_aware_smoothness(image: &[f32], width: usize, height: usize, w: &[f32], scale: f32, grad: &mut [f32]) -> f64 {
    let m = (width * height) as f64;
    let norm = (1.0 / (4.0 * m)) as f32;
    let mut loss = 0.0f64;
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            let c = (1.0 - w[i]) * norm;
            let mut neighbour = |j: usize| {
                let d = image[j] - image[i];
                loss += f64::from(d.abs() * c);
                let s = if d > 0.0 {
                    1.0
                } else if d < 0.0 {
                    -1.0
                } else {
                    0.0
                };
                grad[j] += scale * s * c;
                grad[i] -= scale * s * c;
            };
            if x > 0 {
                neighbour(i - 1);
            }
            if x + 1 < width {
                neighbour(i + 1);
            }
            if y > 0 {
                neighbour(i - width);
            }
            if y + 1 < height {
                neighbour(i + width);
            }
        }
    }
    loss
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq17_weight_by_hand() {
        // A vertical step 0 → 1 between columns 1 and 2 of a 4×3 image: Sobel gx = 4 at
        // columns 1 and 2, so w = σ(8·(4 − 0.1)) ≈ 1; columns 0 and 3 have gx = 0 → w = σ(−0.8).
        let img = [0.0, 0.0, 1.0, 1.0].repeat(3);
        let w = edge_weights(&img, 4, 3, &EdgeWeightParams::default());
        let flat = 1.0 / (1.0 + 0.8f64.exp());
        assert!((f64::from(w[0]) - flat).abs() < 1e-6 && (flat - 0.310_025).abs() < 1e-6);
        assert!(w[1] > 0.999_999 && w[2] > 0.999_999);
    }

    #[test]
    fn eq16_by_hand_and_its_gradient_by_finite_differences() {
        // 2×2 image [0, 1; 0, 0] with w = 0: the pixel 1 differs from its two neighbours by 1,
        // each pair is counted from both ends: Σ = 4 → L = 4/(4·4) = 0.25.
        let mut g = vec![0.0; 4];
        let l = edge_aware_smoothness(&[0.0, 1.0, 0.0, 0.0], 2, 2, &[0.0; 4], 1.0, &mut g);
        assert!((l - 0.25).abs() < 1e-12);
        // With w = 0.5 on the bright pixel its own two terms count half: (2·0.5 + 2)/16.
        let l = edge_aware_smoothness(&[0.0, 1.0, 0.0, 0.0], 2, 2, &[0.0, 0.5, 0.0, 0.0], 1.0, &mut [0.0; 4]);
        assert!((l - 3.0 / 16.0).abs() < 1e-12);
        // Gradient against central differences on a random-ish image (away from kinks).
        let (w, h) = (5, 4);
        let img: Vec<f32> = (0..w * h).map(|i| ((i * 37 % 11) as f32) * 0.09 + (i as f32) * 0.003).collect();
        let weights: Vec<f32> = (0..w * h).map(|i| (i % 3) as f32 * 0.3).collect();
        let mut grad = vec![0.0; w * h];
        edge_aware_smoothness(&img, w, h, &weights, 1.0, &mut grad);
        for k in 0..w * h {
            let e = 1e-3f32;
            let f = |d: f32| {
                let mut im = img.clone();
                im[k] += d;
                edge_aware_smoothness(&im, w, h, &weights, 1.0, &mut vec![0.0; w * h])
            };
            let fd = (f(e) - f(-e)) / (2.0 * f64::from(e));
            assert!((fd - f64::from(grad[k])).abs() < 1e-4, "pixel {k}: {fd} vs {}", grad[k]);
        }
    }
}
