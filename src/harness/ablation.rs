//! `isotherm ablation`: every scenario × every ablation variant × K seeds, one trial each, and
//! the ablation table (the paper's Table V, per scenario) from them.
//!
//! A variant is the scenario's built-in system (`[slam] system = "pi-eat"`) with extra `--set`
//! overrides appended to its `slam.set`; the simulation part of the scenario is untouched, so
//! all variants of a scenario share one cached sequence per seed. The default variants are the
//! full system and PI-EAT-SLAM's switches ([`isotherm_slam::pi_eat::ABLATION_SWITCHES`]).
//!
//! Writes `ablation.md` (the tables: ATE RMSE per scenario and variant, mean over seeds, with
//! lost frames; the geometric-mean ATE ratio of each variant to the full system; PSNR/SSIM;
//! tracking time and FPS), `ablation.csv` (one row per trial), `ablation.json`, `ablation.html` (the
//! tables and a bar chart) and the usual `summary.json` / `report.html`.

use super::run::{self, Job, RunOptions, ScenarioResult};
use super::scenario::HarnessScenario;
use super::trial::{Trial, TrialOutcome};
use crate::error::{HarnessError, Result};
use crate::evaluation::METRICS;
use std::fmt::Write as _;
use std::path::Path;

/// One column of the ablation table.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Variant {
    /// File-safe name (`full`, `no-ge-klt`, …).
    pub name: String,
    /// Column label.
    pub label: String,
    /// `key=value` overrides of the system's configuration (empty: the full system).
    pub set: Vec<String>,
}

/// The full system (no overrides): the first column of every table.
pub fn full_variant() -> Variant {
    Variant { name: "full".into(), label: "full".into(), set: Vec::new() }
}

/// The full system followed by the switches of a built-in system (`"trgs"`: TRGS-SLAM's,
/// anything else PI-EAT-SLAM's).
pub fn default_variants(system: &str) -> Vec<Variant> {
    let full = full_variant();
    let list: &[isotherm_slam::pi_eat::AblationSwitch] =
        if system == "trgs" { &isotherm_slam::trgs::ABLATION_SWITCHES } else { &isotherm_slam::pi_eat::ABLATION_SWITCHES };
    let switches = list.iter().map(|s| Variant { name: s.name.into(), label: s.label.into(), set: vec![s.set.into()] });
    std::iter::once(full).chain(switches).collect()
}

/// Parses `--variant NAME:KEY=VALUE[;KEY=VALUE…]`.
pub fn parse_variant(text: &str) -> Result<Variant> {
    let bad = || HarnessError::Other(format!("--variant {text:?}: expected NAME:KEY=VALUE[;KEY=VALUE...]"));
    let (name, sets) = text.split_once(':').ok_or_else(bad)?;
    let name = name.trim();
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
        return Err(HarnessError::Other(format!("--variant {text:?}: the name must be letters, digits, '-', '_' or '.'")));
    }
    let set: Vec<String> = sets.split(';').map(|s| s.trim().to_owned()).filter(|s| !s.is_empty()).collect();
    if set.is_empty() || set.iter().any(|s| !s.contains('=')) {
        return Err(bad());
    }
    Ok(Variant { name: name.into(), label: name.into(), set })
}

/// The scenario run as `variant`: its `slam.set` extended by the variant's overrides.
pub fn variant_scenario(base: &HarnessScenario, variant: &Variant) -> Result<HarnessScenario> {
    let path = &base.loaded.path;
    let table: toml::Table = toml::from_str(&base.loaded.text).map_err(|e| HarnessError::Other(format!("{}: {e}", path.display())))?;
    let slam = table.get("slam").and_then(|s| s.as_table());
    if slam.and_then(|s| s.get("system")).is_none() {
        return Err(HarnessError::config(
            path,
            None,
            "slam.system",
            "an ablation needs a built-in system (`[slam] system = \"pi-eat\"`): command templates take no overrides",
        ));
    }
    let mut set: Vec<toml::Value> = slam.and_then(|s| s.get("set")).and_then(|s| s.as_array()).cloned().unwrap_or_default();
    set.extend(variant.set.iter().map(|s| toml::Value::String(s.clone())));
    super::sweep::variant(base, &[("slam.set".to_owned(), toml::Value::Array(set))])
}

/// The jobs: scenarios (slowest) × variants.
pub fn jobs(scenarios: &[HarnessScenario], variants: &[Variant]) -> Result<Vec<Job>> {
    let mut jobs = Vec::new();
    for base in scenarios {
        for v in variants {
            let parameters = vec![("variant".to_owned(), toml::Value::String(v.name.clone()))];
            jobs.push(Job { name: format!("{}[{}]", base.name(), v.name), scenario: variant_scenario(base, v)?, parameters });
        }
    }
    Ok(jobs)
}

/// What [`ablation`] returns.
#[derive(Debug, Clone)]
pub struct AblationRun {
    /// The results, scenario-major as [`jobs`] (empty for a sharded run).
    pub results: Vec<ScenarioResult>,
    /// The tables of `ablation.md` (empty for a sharded run).
    pub markdown: String,
}

/// Runs the ablation and writes its outputs.
pub fn ablation(scenarios: &[HarnessScenario], variants: &[Variant], options: &RunOptions) -> Result<AblationRun> {
    let jobs = jobs(scenarios, variants)?;
    let results = run::execute(&jobs, options)?;
    if options.shard.is_some() {
        return Ok(AblationRun { results, markdown: String::new() });
    }
    let out = &options.out;
    let table = Table::new(scenarios, variants, &results, out);
    let markdown = table.markdown();
    isotherm_sequence::atomic::write_file(&out.join("ablation.md"), markdown.as_bytes())?;
    isotherm_sequence::atomic::write_file(&out.join("ablation.csv"), table.csv().as_bytes())?;
    isotherm_sequence::atomic::write_file(&out.join("ablation.html"), table.html(&markdown).as_bytes())?;
    let summary = run::summary_json(&results, options.seeds);
    run::write_json(&out.join("summary.json"), &summary)?;
    run::write_json(
        &out.join("ablation.json"),
        &serde_json::json!({ "variants": variants, "cells": table.cells_json(), "summary": summary }),
    )?;
    super::report::write(out, "isotherm ablation", &results)?;
    Ok(AblationRun { results, markdown })
}

/// What a trial's SLAM output folder says about it (each file read once; `None` where the
/// system did not write it).
#[derive(Debug, Clone, Copy, Default)]
struct TrialOutput {
    /// Lost frames (`frames.csv`).
    lost_frames: Option<usize>,
    /// Tracking time, ms per frame (`timing.json`).
    tracking_ms: Option<f64>,
    /// Whole-system frames per second (`timing.json`).
    fps: Option<f64>,
}

impl TrialOutput {
    fn read(out: &Path, trial: &Trial) -> Self {
        let dir = out.join(&trial.dir).join("output");
        let lost_frames = std::fs::read_to_string(dir.join("frames.csv")).ok().and_then(|text| {
            let mut lines = text.lines();
            let column = lines.next()?.split(',').position(|c| c == "lost")?;
            Some(lines.filter(|l| l.split(',').nth(column) == Some("1")).count())
        });
        let timing: Option<serde_json::Value> =
            std::fs::read_to_string(dir.join("timing.json")).ok().and_then(|text| serde_json::from_str(&text).ok());
        let number = |key: &str| timing.as_ref().and_then(|t| t.get(key)?.as_f64());
        Self { lost_frames, tracking_ms: number("tracking_ms"), fps: number("fps") }
    }
}

/// One scenario × variant cell: its trials and their outputs (in the same order).
struct Cell<'a> {
    result: &'a ScenarioResult,
    outputs: Vec<TrialOutput>,
}

impl Cell<'_> {
    fn mean(&self, metric: &str) -> Option<f64> {
        self.result.metrics.get(metric).map(|s| s.mean).filter(|v| v.is_finite())
    }

    fn all_scored(&self) -> bool {
        !self.result.trials.is_empty() && self.result.trials.iter().all(|t| t.outcome == TrialOutcome::Scored)
    }

    /// Lost frames summed over the trials that report them.
    fn lost_frames(&self) -> Option<usize> {
        let known: Vec<usize> = self.outputs.iter().filter_map(|o| o.lost_frames).collect();
        (!known.is_empty()).then(|| known.iter().sum())
    }

    /// Mean over the trials that report it.
    fn output_mean(&self, value: impl Fn(&TrialOutput) -> Option<f64>) -> Option<f64> {
        let known: Vec<f64> = self.outputs.iter().filter_map(value).collect();
        (!known.is_empty()).then(|| known.iter().sum::<f64>() / known.len() as f64)
    }
}

/// The ablation table.
pub struct Table<'a> {
    scenarios: Vec<String>,
    variants: &'a [Variant],
    /// `cells[scenario][variant]`.
    cells: Vec<Vec<Cell<'a>>>,
}

impl<'a> Table<'a> {
    /// The table of `results` (as returned by [`ablation`]); trial outputs are read from `out`.
    pub fn new(scenarios: &[HarnessScenario], variants: &'a [Variant], results: &'a [ScenarioResult], out: &Path) -> Self {
        let cells = results
            .chunks(variants.len().max(1))
            .map(|row| {
                row.iter()
                    .map(|result| Cell { result, outputs: result.trials.iter().map(|t| TrialOutput::read(out, t)).collect() })
                    .collect()
            })
            .collect();
        Self { scenarios: scenarios.iter().map(|s| s.name().to_owned()).collect(), variants, cells }
    }

    /// Geometric mean over scenarios of ATE(variant) / ATE(full), where both were measured.
    fn ratio_to_full(&self, v: usize) -> Option<f64> {
        let logs: Vec<f64> = self
            .cells
            .iter()
            .filter_map(|row| Some((row[v].mean("ate_rmse_m")? / row[0].mean("ate_rmse_m")?).ln()))
            .filter(|l| l.is_finite())
            .collect();
        (!logs.is_empty()).then(|| (logs.iter().sum::<f64>() / logs.len() as f64).exp())
    }

    fn ate_cell(cell: &Cell) -> String {
        let mut text = cell.mean("ate_rmse_m").map_or("—".into(), |m| format!("{:.2}", m * 100.0));
        if !cell.all_scored() {
            text += " ✗";
        }
        if let Some(lost) = cell.lost_frames().filter(|&l| l > 0) {
            let _ = write!(text, " ({lost} lost)");
        }
        text
    }

    fn rows(&self, value: impl Fn(&Cell) -> String) -> String {
        let mut out = String::new();
        for (name, row) in self.scenarios.iter().zip(&self.cells) {
            let cells: Vec<String> = row.iter().map(&value).collect();
            let _ = writeln!(out, "| {name} | {} |", cells.join(" | "));
        }
        out
    }

    fn header(&self, first: &str) -> String {
        let labels: Vec<&str> = self.variants.iter().map(|v| v.label.as_str()).collect();
        format!("| {first} | {} |\n|---|{}\n", labels.join(" | "), "---|".repeat(labels.len()))
    }

    /// `ablation.md`: ATE, the ratio row, PSNR/SSIM and tracking time.
    pub fn markdown(&self) -> String {
        let seeds = self.cells.first().and_then(|r| r.first()).map_or(0, |c| c.result.trials.len());
        let mut out = format!(
            "ATE RMSE (SE(3) alignment) in cm, mean over {seeds} seed(s); ✗: a trial failed or errored; (N lost): lost frames over all seeds.\n\n"
        );
        out += &self.header("scenario");
        out += &self.rows(Self::ate_cell);
        let ratios: Vec<String> =
            (0..self.variants.len()).map(|v| self.ratio_to_full(v).map_or("—".into(), |r| format!("{r:.2}×"))).collect();
        let _ = writeln!(out, "| ATE / full (geometric mean) | {} |", ratios.join(" | "));
        out += "\nNovel-view PSNR (dB) / SSIM of the final map at non-keyframe frames, mean over seeds.\n\n";
        out += &self.header("scenario");
        out += &self.rows(|c| match (c.mean("psnr_db"), c.mean("ssim")) {
            (Some(p), Some(s)) => format!("{p:.1} / {s:.2}"),
            _ => "—".into(),
        });
        out += "\nTracking ms per frame / whole-system FPS (mapping alongside), mean over seeds, as the trials measured them on this machine (BENCHMARKS.md has controlled timings).\n\n";
        out += &self.header("scenario");
        out += &self.rows(|c| match (c.output_mean(|o| o.tracking_ms), c.output_mean(|o| o.fps)) {
            (Some(m), Some(f)) => format!("{m:.0} / {f:.1}"),
            _ => "—".into(),
        });
        out
    }

    /// `ablation.csv`: one row per trial.
    pub fn csv(&self) -> String {
        let mut out = format!("scenario,variant,seed,status,lost_frames,tracking_ms,fps,{}\n", METRICS.join(","));
        for (name, row) in self.scenarios.iter().zip(&self.cells) {
            for (variant, cell) in self.variants.iter().zip(row) {
                for (t, output) in cell.result.trials.iter().zip(&cell.outputs) {
                    let status = t.outcome.status();
                    let lost = output.lost_frames.map(|l| l.to_string()).unwrap_or_default();
                    let ms = output.tracking_ms.map(|m| format!("{m:.3}")).unwrap_or_default();
                    let fps = output.fps.map(|f| format!("{f:.3}")).unwrap_or_default();
                    let metrics: Vec<String> = METRICS
                        .iter()
                        .map(|m| t.score.as_ref().and_then(|s| s.metric(m)).map(|v| format!("{v:.9}")).unwrap_or_default())
                        .collect();
                    let _ = writeln!(out, "{name},{},{},{status},{lost},{ms},{fps},{}", variant.name, t.seed, metrics.join(","));
                }
            }
        }
        out
    }

    fn cells_json(&self) -> serde_json::Value {
        let cells: Vec<serde_json::Value> = self
            .scenarios
            .iter()
            .zip(&self.cells)
            .flat_map(|(name, row)| {
                self.variants.iter().zip(row).map(move |(v, c)| {
                    serde_json::json!({
                        "scenario": name, "variant": v.name, "verdict": c.result.verdict.as_str(),
                        "ate_rmse_m": c.mean("ate_rmse_m"), "psnr_db": c.mean("psnr_db"), "ssim": c.mean("ssim"),
                        "lost_frames": c.lost_frames(), "tracking_ms": c.output_mean(|o| o.tracking_ms), "fps": c.output_mean(|o| o.fps), "trials": c.result.trials.len(),
                    })
                })
            })
            .collect();
        serde_json::Value::Array(cells)
    }

    /// `ablation.html`: a bar chart of ATE and the tables (`markdown`, from [`Table::markdown`]).
    pub fn html(&self, markdown: &str) -> String {
        let mut body = String::from("<!DOCTYPE html><html><head><meta charset='utf-8'><title>isotherm ablation</title></head><body style='font-family:sans-serif'><h1>isotherm ablation</h1>");
        let categories: Vec<String> = self.scenarios.clone();
        let series: Vec<(String, Vec<Option<f64>>)> = self
            .variants
            .iter()
            .enumerate()
            .map(|(v, variant)| {
                (variant.label.clone(), self.cells.iter().map(|row| row[v].mean("ate_rmse_m").map(|m| m * 100.0)).collect())
            })
            .collect();
        body += &super::plots::bars("ATE RMSE per scenario and variant", "ATE RMSE [cm]", &categories, &series);
        body += "<pre>";
        body += &super::report::escape(markdown);
        body += "</pre></body></html>\n";
        body
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_built_in_system_brings_its_own_switches_after_the_full_system() {
        let trgs = default_variants("trgs");
        assert_eq!(trgs.len(), 1 + isotherm_slam::trgs::ABLATION_SWITCHES.len());
        assert_eq!(trgs[0].name, "full");
        assert!(trgs.iter().any(|v| v.set == ["ablation.motion_model=false"]));
        let pi_eat = default_variants("pi-eat");
        assert_eq!(pi_eat.len(), 1 + isotherm_slam::pi_eat::ABLATION_SWITCHES.len());
        assert!(pi_eat.iter().any(|v| v.set == ["ablation.ge_klt=false"]));
    }
}
