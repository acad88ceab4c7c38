//! `isotherm fpn-edges`: how many of PI-EAT-SLAM's edge features sit on fixed-pattern noise in a
//! simulated sequence, without and with the front end's FPN suppression
//! ([`isotherm::fpn_edges`] defines the counts).

use anyhow::{Context, Result};
use isotherm::fpn_edges::{self, FpnEdgeOptions, FpnEdgeReport};
use isotherm::slam_cli::{self, SlamOptions};
use isotherm_sequence::Sequence;
use std::path::PathBuf;

/// Count the edge pixels and GE-KLT matches that sit on fixed-pattern noise (needs the
/// simulator's ground-truth FPN images), with the FPN suppression off and on (its `[preprocess.fpn]` parameters as configured).
/// Columns: frames; Canny edge pixels; FPN edges and their fraction; false edges (FPN or made
/// by the suppression); scene-edge recall; frame-to-frame GE-KLT matches, those on FPN edges
/// and their fraction; RMS column-to-column stripe step left on the sensor grid (counts, mean
/// over frames).
#[derive(clap::Args)]
pub struct FpnEdgesArgs {
    /// Simulated sequence folder (with groundtruth/cam0/fpn).
    sequence: PathBuf,
    /// PI-EAT-SLAM configuration TOML (its `preprocess` and `ge_klt` tables are used).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Override a configuration key: KEY=VALUE (TOML value), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Only the first N delivered, non-frozen frames (0: all).
    #[arg(long, default_value_t = 0)]
    frames: usize,
    /// An observed edge within this distance of a scene edge is a scene edge, px.
    #[arg(long, default_value_t = 2.0)]
    tolerance_px: f32,
    /// Write both reports (per frame and totals) as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write per-frame overlays (`off/NNNNNN.png`, `on/NNNNNN.png`: FPN edges red, other edges
    /// green; the scene reference on the right, missed scene edges blue).
    #[arg(long)]
    images: Option<PathBuf>,
}

fn row(label: &str, report: &FpnEdgeReport) -> String {
    let (c, (_, left)) = (&report.total, report.mean_step_rms());
    format!(
        "{label:<16} {:>6} {:>9} {:>9} {:>7.3} {:>9} {:>8.3} {:>8} {:>8} {:>7.3} {:>8.1}",
        c.frames,
        c.edges,
        c.fpn_edges,
        c.fpn_edge_fraction(),
        c.false_edges,
        c.scene_recall(),
        c.matches,
        c.fpn_matches,
        c.fpn_match_fraction(),
        left
    )
}

impl FpnEdgesArgs {
    pub fn run(self) -> Result<()> {
        let config = slam_cli::load_config(&SlamOptions { config: self.config, set: self.set, ..Default::default() })?.effective();
        let sequence = Sequence::open(&self.sequence)?;
        let options = |name: &str| FpnEdgeOptions {
            tolerance_px: self.tolerance_px,
            max_frames: self.frames,
            images: self.images.as_ref().map(|d| d.join(name)),
        };
        // Both ways, whatever `preprocess.fpn.enabled` says: the comparison is the point.
        let (mut off, mut on) = (config.preprocess, config.preprocess);
        (off.fpn.enabled, on.fpn.enabled) = (false, true);
        let runs: Vec<(&str, FpnEdgeReport)> = vec![
            ("suppression off", fpn_edges::measure(&sequence, &off, &config.ge_klt, &options("off"))?),
            ("suppression on", fpn_edges::measure(&sequence, &on, &config.ge_klt, &options("on"))?),
        ];
        println!(
            "{:<16} {:>6} {:>9} {:>9} {:>7} {:>9} {:>8} {:>8} {:>8} {:>7} {:>8}",
            "", "frames", "edges", "fpn_edges", "frac", "false", "recall", "matches", "fpn_mat", "frac", "stripes"
        );
        for (label, report) in &runs {
            println!("{}", row(label, report));
        }
        if let [(_, a), (_, b)] = runs.as_slice() {
            let drop = |x: usize, y: usize| if y == 0 { f64::INFINITY } else { x as f64 / y as f64 };
            println!(
                "FPN edges {:.1}× fewer, FPN matches {:.1}× fewer with the suppression",
                drop(a.total.fpn_edges, b.total.fpn_edges),
                drop(a.total.fpn_matches, b.total.fpn_matches)
            );
        }
        if let Some(path) = &self.json {
            let map: serde_json::Map<String, serde_json::Value> =
                runs.iter().map(|(l, r)| Ok((l.replace(' ', "_"), serde_json::to_value(r)?))).collect::<Result<_>>()?;
            let text = serde_json::to_string_pretty(&map)?;
            isotherm_sequence::atomic::write_file(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))?;
        }
        Ok(())
    }
}
