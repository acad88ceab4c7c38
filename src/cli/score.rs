//! `isotherm score`: a trajectory (and renders) against a sequence's exact ground truth or a
//! reference TUM file.

use anyhow::Result;
use isotherm::evaluation::alignment::Alignment;
use isotherm::evaluation::metrics::{parse_delta, PairMode, PairsFrom};
use isotherm::evaluation::{Protocol, RenderReference};
use std::path::PathBuf;

/// Score a trajectory estimate against a sequence's exact ground truth (or a reference TUM file).
#[derive(clap::Args)]
pub struct ScoreArgs {
    /// Sequence directory (ground truth re-created from its manifest).
    #[arg(long, required_unless_present = "reference", conflicts_with = "reference")]
    sequence: Option<PathBuf>,
    /// Reference TUM file instead of a sequence (interpolated on SE(3)).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Estimated world_from_camera, TUM format.
    #[arg(long)]
    estimate: PathBuf,
    /// Alignment before the ATE: se3, sim3, posyaw or none.
    #[arg(long, default_value = "se3")]
    align: Alignment,
    /// Align on the first N poses only (0: all).
    #[arg(long, default_value_t = 0)]
    align_first_n: usize,
    /// RPE delta (repeatable), e.g. `1f` (frames), `0.5m` (metres), `1s` (seconds).
    #[arg(long = "rpe-delta", default_values_t = ["1f".to_string()])]
    rpe_deltas: Vec<String>,
    /// RPE over all pairs instead of consecutive non-overlapping pairs.
    #[arg(long)]
    all_pairs: bool,
    /// Choose metre-delta pairs on the aligned estimate's path instead of the ground truth's.
    #[arg(long)]
    pairs_from_estimate: bool,
    /// Folder of renders (`NNNNNN.png|exr`, frame index) to score with PSNR/SSIM.
    #[arg(long)]
    renders: Option<PathBuf>,
    /// Reference of the renders: `radiance` (min–max normalised) or `pi-eat-preprocessed`.
    #[arg(long, default_value = "radiance", value_parser = parse_render_reference)]
    render_reference: RenderReference,
    /// Write the full score as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn parse_render_reference(text: &str) -> Result<RenderReference, String> {
    match text {
        "radiance" => Ok(RenderReference::Radiance),
        "pi-eat-preprocessed" => Ok(RenderReference::PiEatPreprocessed),
        other => Err(format!("unknown reference {other:?} (expected radiance or pi-eat-preprocessed)")),
    }
}

impl ScoreArgs {
    pub fn run(self) -> Result<()> {
        let protocol = Protocol {
            render_reference: self.render_reference,
            alignment: self.align,
            align_first_n: self.align_first_n,
            rpe: self.rpe_deltas.iter().map(|d| parse_delta(d)).collect::<Result<_, _>>().map_err(anyhow::Error::msg)?,
            rpe_pairs: if self.all_pairs { PairMode::All } else { PairMode::Consecutive },
            rpe_pairs_from: if self.pairs_from_estimate { PairsFrom::Estimate } else { PairsFrom::Reference },
            ..Default::default()
        };
        protocol.validate().map_err(|(key, message)| anyhow::anyhow!("--{key}: {message}"))?;
        let score = isotherm::scoring::score_files(
            self.sequence.as_deref(),
            self.reference.as_deref(),
            &self.estimate,
            self.renders.as_deref(),
            &protocol,
        )?;
        print!("{}", isotherm::scoring::summary_text(&score));
        if let Some(path) = &self.json {
            isotherm::scoring::write_json(path, &score)?;
        }
        if let Some(why) = &score.failed {
            anyhow::bail!("the run failed: {why}");
        }
        Ok(())
    }
}
