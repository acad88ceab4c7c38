//! `isotherm image …`: the SLAM front end's image operations on PNG files, for inspecting a
//! recording's preprocessing and for the OpenCV conformance tests.

use crate::error::{HarnessError, Result};
use isotherm_sequence::{image_io, Calibration};
use isotherm_slam::frontend::imgproc::bilateral::{bilateral, BilateralParams};
use isotherm_slam::frontend::imgproc::canny::{canny, CannyParams};
use isotherm_slam::frontend::imgproc::clahe::{clahe, ClaheParams};
use isotherm_slam::frontend::imgproc::klt::{track, KltParams, Pyramid};
use isotherm_slam::frontend::imgproc::Gray8;
use isotherm_slam::frontend::preprocess::{preprocess, PreprocessParams, Rescaling};
use std::fmt::Write as _;
use std::path::Path;

/// Reads an 8-bit grey PNG.
pub fn read_gray8(path: &Path) -> Result<Gray8> {
    let png = image_io::read_png16(path)?;
    if let Some(v) = png.data.iter().find(|&&v| v > 255) {
        return Err(HarnessError::Other(format!("{}: expected an 8-bit image, found the value {v}", path.display())));
    }
    Ok(Gray8 { width: png.width, height: png.height, data: png.data.iter().map(|&v| v as u8).collect() })
}

fn write_gray8(path: &Path, image: &Gray8) -> Result<()> {
    Ok(image_io::write_png8(path, image.width, image.height, &image.data)?)
}

/// CLAHE of a PNG.
pub fn run_clahe(input: &Path, output: &Path, params: &ClaheParams) -> Result<()> {
    write_gray8(output, &clahe(&read_gray8(input)?, params))
}

/// Bilateral filter of a PNG.
pub fn run_bilateral(input: &Path, output: &Path, params: &BilateralParams) -> Result<()> {
    write_gray8(output, &bilateral(&read_gray8(input)?, params))
}

/// Canny edges of a PNG (255 on edges).
pub fn run_canny(input: &Path, output: &Path, params: &CannyParams) -> Result<()> {
    write_gray8(output, &canny(&read_gray8(input)?, params))
}

/// Reads `x y` points, one per line.
fn read_points(path: &Path) -> Result<Vec<[f32; 2]>> {
    let text = std::fs::read_to_string(path).map_err(|e| HarnessError::Other(format!("{}: {e}", path.display())))?;
    let mut points = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v: Vec<f32> = line.split([' ', ',', '\t']).filter(|s| !s.is_empty()).filter_map(|s| s.parse().ok()).collect();
        if v.len() != 2 || !v.iter().all(|x| x.is_finite()) {
            return Err(HarnessError::Other(format!("{}:{}: expected two numbers `x y`, found {line:?}", path.display(), i + 1)));
        }
        points.push([v[0], v[1]]);
    }
    Ok(points)
}

/// KLT of the points in `points` from `prev` into `next`; writes `x y status` lines.
pub fn run_klt(prev: &Path, next: &Path, points: &Path, output: &Path, params: &KltParams) -> Result<()> {
    let (a, b) = (read_gray8(prev)?, read_gray8(next)?);
    if (a.width, a.height) != (b.width, b.height) {
        return Err(HarnessError::Other(format!("{} and {} differ in size", prev.display(), next.display())));
    }
    let pts = read_points(points)?;
    let tracks = track(&Pyramid::new(&a, params.max_level), &Pyramid::new(&b, params.max_level), &pts, params);
    let mut text = String::from("# x y status\n");
    for t in tracks {
        let (p, ok) = t.map_or(([f32::NAN, f32::NAN], 0), |p| (p, 1));
        let _ = writeln!(text, "{} {} {ok}", p[0], p[1]);
    }
    Ok(isotherm_sequence::atomic::write_file(output, text.as_bytes())?)
}

/// PI-EAT-SLAM preprocessing of a raw 16-bit frame with a sequence's calibration.
pub fn run_preprocess(raw: &Path, calibration: &Path, output: &Path, rescaling: Rescaling) -> Result<()> {
    let calibration = Calibration::read(calibration)?;
    let png = image_io::read_png16(raw)?;
    let image = isotherm_slam::frontend::preprocess::Counts {
        width: png.width,
        height: png.height,
        data: png.data.iter().map(|&v| f32::from(v)).collect(),
    };
    let params = PreprocessParams { rescaling, ..Default::default() };
    write_gray8(output, &preprocess(&image, &calibration.cam0.thermal.radiometry, &params))
}
