//! `isotherm score`: files in, a [`Score`] out, as text for people and JSON for machines.

use crate::error::{HarnessError, Result};
use crate::evaluation::groundtruth::GroundTruth;
use crate::evaluation::{estimate, image_metrics, score, Protocol, Score};
use isotherm_sequence::Sequence;
use std::fmt::Write as _;
use std::path::Path;

/// Scores an estimate file against a sequence or a reference TUM file.
pub fn score_files(
    sequence: Option<&Path>,
    reference: Option<&Path>,
    estimate_path: &Path,
    renders: Option<&Path>,
    protocol: &Protocol,
) -> Result<Score> {
    let (estimate, reference) =
        rayon::join(|| estimate::read_tum(estimate_path), || reference.map(|path| (path, estimate::read_tum(path))));
    let estimate = estimate?;
    match (sequence, reference) {
        (Some(dir), _) => {
            let sequence = Sequence::open(dir)?;
            let groundtruth = GroundTruth::from_sequence(&sequence)?;
            let mut result = score(&groundtruth, &estimate, estimate_path, protocol)?;
            if let Some(renders) = renders {
                if !renders.is_dir() {
                    return Err(HarnessError::io(renders, std::io::Error::new(std::io::ErrorKind::NotFound, "renders folder not found")));
                }
                result.images = image_metrics::score_renders(&sequence, renders, protocol.render_reference)?;
            }
            Ok(result)
        }
        (None, Some((path, reference))) => {
            let reference = reference?;
            let groundtruth = GroundTruth::from_reference(reference.poses, path)?;
            score(&groundtruth, &estimate, estimate_path, protocol)
        }
        (None, None) => Err(HarnessError::Other("give --sequence or --reference".into())),
    }
}

/// A JSON document of a score, with the program version.
pub fn to_json(score: &Score) -> serde_json::Value {
    serde_json::json!({
        "isotherm_version": env!("CARGO_PKG_VERSION"),
        "score": score,
    })
}

/// Writes a score as JSON (atomically).
pub fn write_json(path: &Path, score: &Score) -> Result<()> {
    let text = serde_json::to_string_pretty(&to_json(score)).map_err(|e| HarnessError::Other(e.to_string()))?;
    isotherm_sequence::atomic::write_file(path, text.as_bytes())?;
    Ok(())
}

/// A short human-readable summary.
pub fn summary_text(score: &Score) -> String {
    let mut out = String::new();
    let gt = &score.groundtruth;
    let _ = writeln!(
        out,
        "ground truth: {:?} (error bound {:.2e} m, {:.2e} deg){}",
        gt.source,
        gt.error_bound_m,
        gt.error_bound_deg,
        gt.note.as_ref().map(|n| format!(" — {n}")).unwrap_or_default()
    );
    let _ = writeln!(out, "poses: {}, alignment: {:?}", score.poses, score.protocol.alignment);
    if let Some(a) = &score.alignment {
        if let Some(e) = a.scale_error_pct {
            let _ = writeln!(out, "sim3 scale: {:.6} (scale error {:.3} %)", a.scale, e);
        }
    }
    if let Some(ate) = &score.ate {
        let t = &ate.translation_m;
        let _ = writeln!(
            out,
            "ATE  trans: rmse {:.6} m  mean {:.6}  median {:.6}  std {:.6}  max {:.6}",
            t.rmse, t.mean, t.median, t.std, t.max
        );
        let r = &ate.rotation_deg;
        let _ = writeln!(out, "ATE  rot:   rmse {:.4} deg  mean {:.4}  max {:.4}", r.rmse, r.mean, r.max);
    }
    for r in &score.rpe {
        let _ = writeln!(
            out,
            "RPE  delta {} {:?} ({} pairs): trans rmse {:.6} m ({:.3} %), rot rmse {:.4} deg ({:.4} deg/m)",
            r.delta.delta,
            r.delta.unit,
            r.translation_m.count,
            r.translation_m.rmse,
            r.translation_pct,
            r.rotation_deg.rmse,
            r.rotation_deg_per_m
        );
    }
    if let Some(c) = &score.coverage {
        let _ = writeln!(
            out,
            "coverage: {:.1} % of {} frames, longest gap {:.3} s (from {:.3} s), end gap {:.3} s",
            100.0 * c.fraction,
            c.frames,
            c.longest_gap_s,
            c.longest_gap_start_s,
            c.end_gap_s
        );
    }
    if let Some(i) = &score.images {
        let _ = writeln!(out, "renders: {} scored, PSNR {:.2} dB, SSIM {:.4}", i.renders.len(), i.psnr_db, i.ssim);
    }
    if let Some(why) = &score.failed {
        let _ = writeln!(out, "FAILED: {why}");
    }
    out
}
