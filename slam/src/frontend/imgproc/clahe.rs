//! CLAHE (Zuiderveld 1994) as OpenCV implements it (`cv::createCLAHE`): the image is split
//! into `tiles × tiles` regions; each region's 256-bin histogram is clipped at
//! `max(⌊clip_limit · area / 256⌋, 1)`, the clipped excess is spread evenly (the remainder one
//! count at a time with a stride of 256 / remainder), and its cumulative sum scaled by
//! 255 / area becomes the region's look-up table. A pixel's output is the bilinear blend of
//! the four nearest regions' tables, with region centres at `(i + ½)·tile_size`. Images not
//! divisible into whole tiles are histogrammed over a `BORDER_REFLECT_101` extension, as in
//! OpenCV.

use super::{reflect_101, saturate_u8, Gray8};
use rayon::prelude::*;

/// CLAHE parameters (OpenCV's defaults are clip 40, 8 × 8 tiles; ref. 20 of the paper and most
/// thermal pipelines use clip 2).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClaheParams {
    /// Contrast limit (multiples of the uniform histogram height).
    pub clip_limit: f64,
    /// Tiles across and down.
    pub tiles: [usize; 2],
}

impl Default for ClaheParams {
    fn default() -> Self {
        Self { clip_limit: 2.0, tiles: [8, 8] }
    }
}

fn tile_lut(hist: &mut [u32; 256], clip: u32, lut_scale: f32) -> [u8; 256] {
    let mut clipped = 0u32;
    for h in hist.iter_mut() {
        if *h > clip {
            clipped += *h - clip;
            *h = clip;
        }
    }
    let batch = clipped / 256;
    let mut residual = clipped - batch * 256;
    for h in hist.iter_mut() {
        *h += batch;
    }
    if residual != 0 {
        let step = (256 / residual as usize).max(1);
        let mut i = 0;
        while i < 256 && residual > 0 {
            hist[i] += 1;
            i += step;
            residual -= 1;
        }
    }
    let mut lut = [0u8; 256];
    let mut sum = 0u32;
    for (l, &h) in lut.iter_mut().zip(hist.iter()) {
        sum += h;
        *l = saturate_u8(sum as f32 * lut_scale);
    }
    lut
}

/// Applies CLAHE.
pub fn clahe(image: &Gray8, params: &ClaheParams) -> Gray8 {
    let (w, h) = (image.width, image.height);
    let [tx, ty] = [params.tiles[0].max(1), params.tiles[1].max(1)];
    // OpenCV extends by `tiles − (n mod tiles)` on both axes when either is not divisible.
    let (ext_w, ext_h) = if w % tx != 0 || h % ty != 0 { (w + tx - w % tx, h + ty - h % ty) } else { (w, h) };
    let (tile_w, tile_h) = (ext_w / tx, ext_h / ty);
    let area = (tile_w * tile_h) as f64;
    let clip = if params.clip_limit > 0.0 { ((params.clip_limit * area / 256.0) as u32).max(1) } else { u32::MAX };
    let lut_scale = (255.0 / area) as f32;
    let luts: Vec<[u8; 256]> = (0..tx * ty)
        .into_par_iter()
        .map(|t| {
            let (cx, cy) = (t % tx, t / tx);
            let mut hist = [0u32; 256];
            for y in cy * tile_h..(cy + 1) * tile_h {
                let sy = reflect_101(y as isize, h);
                for x in cx * tile_w..(cx + 1) * tile_w {
                    hist[image.data[sy * w + reflect_101(x as isize, w)] as usize] += 1;
                }
            }
            tile_lut(&mut hist, clip, lut_scale)
        })
        .collect();
    let (inv_tw, inv_th) = (1.0f32 / tile_w as f32, 1.0f32 / tile_h as f32);
    let mut out = Gray8::filled(w, h, 0);
    out.data.par_chunks_mut(w.max(1)).enumerate().for_each(|(y, row)| {
        let tyf = y as f32 * inv_th - 0.5;
        let ty1f = tyf.floor();
        let ya = tyf - ty1f;
        let ty1 = (ty1f as isize).max(0) as usize;
        let ty2 = ((ty1f as isize + 1) as usize).min(ty - 1);
        for (x, o) in row.iter_mut().enumerate() {
            let txf = x as f32 * inv_tw - 0.5;
            let tx1f = txf.floor();
            let xa = txf - tx1f;
            let tx1 = (tx1f as isize).max(0) as usize;
            let tx2 = ((tx1f as isize + 1) as usize).min(tx - 1);
            let v = image.data[y * w + x] as usize;
            let l = |cy: usize, cx: usize| f32::from(luts[cy * tx + cx][v]);
            let top = l(ty1, tx1) * (1.0 - xa) + l(ty1, tx2) * xa;
            let bottom = l(ty2, tx1) * (1.0 - xa) + l(ty2, tx2) * xa;
            *o = saturate_u8(top * (1.0 - ya) + bottom * ya);
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_image_maps_every_tile_alike_and_a_ramp_stays_monotone() {
        let flat = Gray8::filled(64, 64, 100);
        let out = clahe(&flat, &ClaheParams::default());
        assert!(out.data.iter().all(|&v| v == out.data[0]));
        let ramp = Gray8 { width: 256, height: 8, data: (0..8).flat_map(|_| 0..=255u8).collect() };
        let out = clahe(&ramp, &ClaheParams { clip_limit: 0.0, tiles: [1, 1] });
        // Without clipping a single uniform tile is plain histogram equalisation: v ↦ 255·(v+1)/256.
        for (x, &v) in out.data[..256].iter().enumerate() {
            assert_eq!(v, saturate_u8((x + 1) as f32 * 8.0 * (255.0 / 2048.0)));
        }
    }
}
