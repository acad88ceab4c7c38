//! Undistortion of the recorded images to the pinhole camera the rasterizer renders.
//!
//! The calibration is Kalibr `pinhole-radtan` with pixel centres at integer coordinates (the
//! OpenCV convention); the rasterizer's pixel centres are at integer + ½, so its principal point
//! is the calibration's plus ½. Each output pixel (x, y) looks up the distorted position
//! d(x_n, y_n) of its normalised coordinates (x_n = (x − c_x)/f_x, …), with
//! d = x_n(1 + k₁r² + k₂r⁴) + 2p₁x_n y_n + p₂(r² + 2x_n²) (and likewise for y), and samples the
//! recorded image there: bilinearly for thermal counts, nearest-neighbour for depth (so depth
//! is never blended across an occlusion boundary).

use crate::frontend::imgproc::Image;
use crate::raster::camera::Intrinsics;
use isotherm_sequence::lens::Radtan;
use isotherm_sequence::CameraCalibration;

/// A precomputed undistortion map.
#[derive(Debug, Clone)]
pub struct Undistorter {
    width: usize,
    height: usize,
    /// Source position (calibration pixel coordinates) per output pixel.
    source: Vec<[f32; 2]>,
    identity: bool,
}

/// The rasterizer's intrinsics for a calibrated camera.
pub fn intrinsics(camera: &CameraCalibration) -> Intrinsics {
    let [fx, fy, cx, cy] = camera.intrinsics;
    Intrinsics { fx, fy, cx: cx + 0.5, cy: cy + 0.5, width: camera.resolution[0], height: camera.resolution[1] }
}

impl Undistorter {
    /// The map of a calibrated camera.
    pub fn new(camera: &CameraCalibration) -> Self {
        let [fx, fy, cx, cy] = camera.intrinsics;
        let lens = Radtan::from_coeffs(camera.distortion_coeffs);
        let [width, height] = camera.resolution;
        let identity = lens.is_identity();
        let source = (0..width * height)
            .map(|i| {
                let xn = ((i % width) as f64 - cx) / fx;
                let yn = ((i / width) as f64 - cy) / fy;
                let [xd, yd] = lens.distort(xn, yn);
                [(fx * xd + cx) as f32, (fy * yd + cy) as f32]
            })
            .collect();
        Self { width, height, source, identity }
    }

    /// The source position (calibration pixel coordinates, centres at integers) of every
    /// output pixel, row-major.
    pub fn source(&self) -> &[[f32; 2]] {
        &self.source
    }

    /// Bilinear resampling; output pixels whose source is outside take the nearest edge pixel.
    pub fn bilinear(&self, image: &Image<f32>) -> Image<f32> {
        if self.identity {
            return image.clone();
        }
        let (w, h) = (image.width, image.height);
        let data = self
            .source
            .iter()
            .map(|&[x, y]| {
                let x = x.clamp(0.0, (w - 1) as f32);
                let y = y.clamp(0.0, (h - 1) as f32);
                let (x0, y0) = (x.floor() as usize, y.floor() as usize);
                let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
                let (fx, fy) = (x - x0 as f32, y - y0 as f32);
                let at = |xx: usize, yy: usize| image.data[yy * w + xx];
                (at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx) * (1.0 - fy) + (at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx) * fy
            })
            .collect();
        Image { width: self.width, height: self.height, data }
    }

    /// Nearest-neighbour resampling; outside the image gives NaN (invalid depth).
    pub fn nearest(&self, image: &Image<f32>) -> Image<f32> {
        if self.identity {
            return image.clone();
        }
        let (w, h) = (image.width as isize, image.height as isize);
        let data = self
            .source
            .iter()
            .map(|&[x, y]| {
                let (xi, yi) = (x.round() as isize, y.round() as isize);
                if xi < 0 || yi < 0 || xi >= w || yi >= h {
                    f32::NAN
                } else {
                    image.data[(yi * w + xi) as usize]
                }
            })
            .collect();
        Image { width: self.width, height: self.height, data }
    }
}
