//! Sobel gradients and the Canny edge detector (Canny 1986) as OpenCV's `cv::Canny` with a
//! 3 × 3 aperture and the L1 magnitude |gx| + |gy|:
//!
//! 1. 3 × 3 Sobel derivatives with `BORDER_REPLICATE` (exact integers);
//! 2. non-maximum suppression along the gradient direction quantised to 0°, 45°, 90°, 135°
//!    with tan 22.5° (a pixel survives if its magnitude exceeds `low` and is greater than the
//!    neighbour before it and at least the one after it, as OpenCV breaks ties);
//! 3. hysteresis: survivors above `high` seed edges that grow through 8-connected survivors.
//!
//! [`gradient_normals`] gives the unit gradient n = ∇I/|∇I| of Eq. 7 of PI-EAT-SLAM.

use super::{replicate, Gray8, Image};
use rayon::prelude::*;

/// Canny thresholds on the L1 gradient magnitude (OpenCV's convention).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CannyParams {
    /// Hysteresis low threshold.
    pub low: f64,
    /// Hysteresis high threshold.
    pub high: f64,
}

impl Default for CannyParams {
    fn default() -> Self {
        Self { low: 50.0, high: 150.0 }
    }
}

impl CannyParams {
    /// Both thresholds multiplied by `factor`.
    pub fn scaled(self, factor: f64) -> Self {
        Self { low: self.low * factor, high: self.high * factor }
    }
}

/// Integer Sobel derivatives.
#[derive(Debug, Clone, PartialEq)]
pub struct Sobel {
    /// ∂I/∂x (kernel [−1 0 1] ⊗ [1 2 1]ᵀ).
    pub gx: Image<i32>,
    /// ∂I/∂y.
    pub gy: Image<i32>,
}

/// 3 × 3 Sobel derivatives with replicated borders.
pub fn sobel(image: &Gray8) -> Sobel {
    let (w, h) = (image.width, image.height);
    let px = |x: isize, y: isize| i32::from(image.data[replicate(y, h) * w + replicate(x, w)]);
    let mut gx = Image::filled(w, h, 0i32);
    let mut gy = Image::filled(w, h, 0i32);
    gx.data.par_chunks_mut(w.max(1)).zip(gy.data.par_chunks_mut(w.max(1))).enumerate().for_each(|(y, (rx, ry))| {
        let y = y as isize;
        for x in 0..w {
            let x = x as isize;
            let (a, b, c) = (px(x - 1, y - 1), px(x, y - 1), px(x + 1, y - 1));
            let (d, f) = (px(x - 1, y), px(x + 1, y));
            let (g, hh, i) = (px(x - 1, y + 1), px(x, y + 1), px(x + 1, y + 1));
            rx[x as usize] = (c + 2 * f + i) - (a + 2 * d + g);
            ry[x as usize] = (g + 2 * hh + i) - (a + 2 * b + c);
        }
    });
    Sobel { gx, gy }
}

/// Unit gradient directions (Eq. 7); zero where the gradient vanishes.
pub fn gradient_normals(sobel: &Sobel) -> Image<[f32; 2]> {
    let data = sobel
        .gx
        .data
        .iter()
        .zip(&sobel.gy.data)
        .map(|(&x, &y)| {
            let (x, y) = (x as f32, y as f32);
            let n = (x * x + y * y).sqrt();
            if n > 0.0 {
                [x / n, y / n]
            } else {
                [0.0, 0.0]
            }
        })
        .collect();
    Image { width: sobel.gx.width, height: sobel.gx.height, data }
}

/// Canny edges: 255 on edges, 0 elsewhere.
pub fn canny(image: &Gray8, params: &CannyParams) -> Gray8 {
    canny_from_sobel(&sobel(image), params)
}

/// Canny edges from precomputed Sobel derivatives.
pub fn canny_from_sobel(s: &Sobel, params: &CannyParams) -> Gray8 {
    let (w, h) = (s.gx.width, s.gx.height);
    let (low, high) = (params.low.floor() as i32, params.high.floor() as i32);
    let (low, high) = (low.min(high), high.max(low));
    let mag: Vec<i32> = s.gx.data.iter().zip(&s.gy.data).map(|(x, y)| x.abs() + y.abs()).collect();
    let m = |x: isize, y: isize| if x < 0 || y < 0 || x >= w as isize || y >= h as isize { 0 } else { mag[y as usize * w + x as usize] };
    // tan 22.5° in Q15, as OpenCV.
    const TG22: i64 = 13573;
    // 0: not an edge, 1: weak, 2: strong.
    let mut class = vec![0u8; w * h];
    class.par_chunks_mut(w.max(1)).enumerate().for_each(|(y, row)| {
        let y = y as isize;
        for (x, c) in row.iter_mut().enumerate() {
            let i = y as usize * w + x;
            let v = mag[i];
            if v <= low {
                continue;
            }
            let x = x as isize;
            let (xs, ys) = (i64::from(s.gx.data[i]), i64::from(s.gy.data[i]));
            let ax = xs.abs();
            let ay = ys.abs() << 15;
            let tg22x = ax * TG22;
            let keep = if ay < tg22x {
                v > m(x - 1, y) && v >= m(x + 1, y)
            } else if ay > tg22x + (ax << 16) {
                v > m(x, y - 1) && v >= m(x, y + 1)
            } else {
                let sgn = if (xs ^ ys) < 0 { -1 } else { 1 };
                v > m(x - sgn, y - 1) && v > m(x + sgn, y + 1)
            };
            if keep {
                *c = if v > high { 2 } else { 1 };
            }
        }
    });
    let mut stack: Vec<usize> = (0..w * h).filter(|&i| class[i] == 2).collect();
    while let Some(i) = stack.pop() {
        let (x, y) = ((i % w) as isize, (i / w) as isize);
        for dy in -1..=1 {
            for dx in -1..=1 {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx >= w as isize || ny >= h as isize {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if class[j] == 1 {
                    class[j] = 2;
                    stack.push(j);
                }
            }
        }
    }
    Gray8 { width: w, height: h, data: class.into_iter().map(|c| if c == 2 { 255 } else { 0 }).collect() }
}

/// Pixel coordinates (x, y) of the edge pixels, row by row.
pub fn edge_points(edges: &Gray8) -> Vec<[usize; 2]> {
    (0..edges.data.len()).filter(|&i| edges.data[i] != 0).map(|i| [i % edges.width, i / edges.width]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobel_of_a_ramp_and_canny_of_a_square() {
        let ramp = Gray8 { width: 8, height: 4, data: (0..32).map(|i| (i % 8 * 10) as u8).collect() };
        let s = sobel(&ramp);
        assert_eq!(s.gx.at(3, 2), 80);
        assert_eq!(s.gy.at(3, 2), 0);
        assert_eq!(s.gx.at(0, 0), 40); // replicated border: (10 − 0)·4
        let n = gradient_normals(&s);
        assert_eq!(n.at(3, 2), [1.0, 0.0]);
        // A bright square: edges are exactly one pixel thick on its outline.
        let (w, h) = (32, 32);
        let data = (0..w * h).map(|i| if (8..24).contains(&(i % w)) && (8..24).contains(&(i / w)) { 200 } else { 10 }).collect();
        let e = canny(&Gray8 { width: w, height: h, data }, &CannyParams::default());
        let points = edge_points(&e);
        assert!(points.iter().all(|&[x, y]| (7..=24).contains(&x) && (7..=24).contains(&y)));
        assert!(points.len() >= 4 * 14 && points.len() <= 4 * 18, "{}", points.len());
        for y in 10..22 {
            assert_eq!((0..w).filter(|&x| e.at(x, y) != 0).count(), 2, "row {y}");
        }
    }
}
