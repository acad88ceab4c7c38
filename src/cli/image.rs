//! `isotherm image`: the SLAM front end's image operations on PNG files (what the OpenCV
//! conformance tests drive).

use anyhow::Result;
use clap::Subcommand;
use std::path::PathBuf;

/// `isotherm image` operations.
#[derive(Subcommand)]
pub enum ImageOp {
    /// CLAHE (OpenCV's definition).
    Clahe {
        /// 8-bit grey PNG.
        input: PathBuf,
        /// Output PNG.
        output: PathBuf,
        /// Clip limit.
        #[arg(long, default_value_t = 2.0)]
        clip_limit: f64,
        /// Tiles across and down.
        #[arg(long, default_value_t = 8)]
        tiles: usize,
    },
    /// Bilateral filter (OpenCV's definition).
    Bilateral {
        /// 8-bit grey PNG.
        input: PathBuf,
        /// Output PNG.
        output: PathBuf,
        /// Diameter, px.
        #[arg(long, default_value_t = 5)]
        diameter: i32,
        /// Range σ.
        #[arg(long, default_value_t = 75.0)]
        sigma_color: f64,
        /// Spatial σ, px.
        #[arg(long, default_value_t = 75.0)]
        sigma_space: f64,
    },
    /// Canny edges, L1 magnitude, 3×3 Sobel (OpenCV's definition).
    Canny {
        /// 8-bit grey PNG.
        input: PathBuf,
        /// Output PNG (255 on edges).
        output: PathBuf,
        /// Low threshold.
        #[arg(long, default_value_t = 50.0)]
        low: f64,
        /// High threshold.
        #[arg(long, default_value_t = 150.0)]
        high: f64,
    },
    /// Pyramidal KLT of points (`x y` per line) from PREV into NEXT; writes `x y status`.
    Klt {
        /// First 8-bit PNG.
        prev: PathBuf,
        /// Second 8-bit PNG.
        next: PathBuf,
        /// Points file.
        #[arg(long)]
        points: PathBuf,
        /// Output text file.
        #[arg(long)]
        out: PathBuf,
        /// Window side, px.
        #[arg(long, default_value_t = 21)]
        window: usize,
        /// Pyramid levels above the image.
        #[arg(long, default_value_t = 3)]
        max_level: usize,
    },
    /// PI-EAT-SLAM preprocessing of a raw 16-bit frame (S-B rescaling, CLAHE, bilateral).
    Preprocess {
        /// Raw 16-bit PNG (cam0/raw/NNNNNN.png).
        raw: PathBuf,
        /// The sequence's calibration.yaml.
        #[arg(long)]
        calibration: PathBuf,
        /// Output 8-bit PNG.
        output: PathBuf,
        /// Min–max of the counts instead of S-B rescaling (the ablation baseline).
        #[arg(long)]
        min_max_counts: bool,
    },
}

/// Runs an image operation.
pub fn run(op: ImageOp) -> Result<()> {
    use isotherm::image_ops as ops;
    match op {
        ImageOp::Clahe { input, output, clip_limit, tiles } => {
            anyhow::ensure!(tiles >= 1, "--tiles must be at least 1");
            ops::run_clahe(&input, &output, &isotherm_slam::frontend::imgproc::clahe::ClaheParams { clip_limit, tiles: [tiles, tiles] })?
        }
        ImageOp::Bilateral { input, output, diameter, sigma_color, sigma_space } => ops::run_bilateral(
            &input,
            &output,
            &isotherm_slam::frontend::imgproc::bilateral::BilateralParams {
                diameter_px: diameter,
                sigma_color,
                sigma_space_px: sigma_space,
            },
        )?,
        ImageOp::Canny { input, output, low, high } => {
            ops::run_canny(&input, &output, &isotherm_slam::frontend::imgproc::canny::CannyParams { low, high })?
        }
        ImageOp::Klt { prev, next, points, out, window, max_level } => {
            anyhow::ensure!(window >= 3 && window % 2 == 1, "--window must be odd and at least 3");
            let params = isotherm_slam::frontend::imgproc::klt::KltParams { window_px: window, max_level, ..Default::default() };
            ops::run_klt(&prev, &next, &points, &out, &params)?
        }
        ImageOp::Preprocess { raw, calibration, output, min_max_counts } => {
            use isotherm_slam::frontend::preprocess::Rescaling;
            ops::run_preprocess(
                &raw,
                &calibration,
                &output,
                if min_max_counts { Rescaling::MinMaxCounts } else { Rescaling::StefanBoltzmann },
            )?
        }
    }
    Ok(())
}
