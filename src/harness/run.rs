//! `isotherm run`: scenarios × seeds → trials → verdicts, written as `summary.json`, a JUnit
//! file and `report.html`. Trials run `--jobs` at a time; the exit status says whether every
//! scenario passed.

use super::cache::Cache;
use super::judge::{self, CriterionResult, Verdict};
use super::scenario::{HarnessScenario, SlamConfig};
use super::trial::{self, Trial, TrialSpec};
use crate::error::{HarnessError, Result};
use crate::evaluation::stats::TrialStats;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Options of a run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Sequence cache folder.
    pub cache: PathBuf,
    /// Trials at a time.
    pub jobs: usize,
    /// Seeds per scenario (the scenario seed, +1, …).
    pub seeds: usize,
    /// A command template that replaces every scenario's `[slam]`.
    pub system: Option<String>,
    /// Show a progress bar.
    pub progress: bool,
    /// Reuse trials already stored in `out` (their `trial.json`) instead of running them again.
    pub resume: bool,
    /// Run only this shard of the trials (and write nothing but their folders).
    pub shard: Option<super::batch::Shard>,
}

/// A scenario to run (a file, or a sweep point of one).
#[derive(Debug, Clone)]
pub struct Job {
    /// Display name (unique in a run).
    pub name: String,
    /// The scenario.
    pub scenario: HarnessScenario,
    /// Sweep parameters of this point (empty for a plain run).
    pub parameters: Vec<(String, toml::Value)>,
}

/// The result of one scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioResult {
    /// Display name.
    pub name: String,
    /// Scenario file.
    pub file: PathBuf,
    /// Sweep parameters.
    pub parameters: BTreeMap<String, toml::Value>,
    /// Verdict.
    pub verdict: Verdict,
    /// Why, when not PASS.
    pub reason: Option<String>,
    /// Criteria.
    pub criteria: Vec<CriterionResult>,
    /// Metric statistics over trials.
    pub metrics: BTreeMap<String, TrialStats>,
    /// The trials.
    pub trials: Vec<Trial>,
}

/// Collects scenario files: files as given, folders searched recursively for `*.toml`.
pub fn collect(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for path in paths {
        if path.is_dir() {
            let mut found = Vec::new();
            walk(path, &mut found)?;
            found.sort();
            out.extend(found);
        } else if path.is_file() {
            out.push(path.clone());
        } else {
            return Err(HarnessError::io(path, std::io::Error::new(std::io::ErrorKind::NotFound, "scenario file or folder not found")));
        }
    }
    Ok(out)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
    for entry in std::fs::read_dir(dir).map_err(|e| HarnessError::io(dir, e))? {
        let path = entry.map_err(|e| HarnessError::io(dir, e))?.path();
        if path.is_dir() {
            walk(&path, out)?;
        } else if path.extension().is_some_and(|e| e == "toml") {
            out.push(path);
        }
    }
    Ok(())
}

/// Runs jobs × seeds and judges them. Results are in job order; a sharded run only runs and
/// stores its trials and returns no results (a later `resume` run over all shards judges them).
pub fn execute(jobs: &[Job], options: &RunOptions) -> Result<Vec<ScenarioResult>> {
    let mut names = std::collections::HashSet::new();
    for job in jobs {
        if !names.insert(super::file_safe(&job.name, "-_.=")) {
            return Err(HarnessError::Other(format!("two scenarios are named {:?}; names must be unique in a run", job.name)));
        }
    }
    std::fs::create_dir_all(&options.out).map_err(|e| HarnessError::io(&options.out, e))?;
    let override_system = options.system.as_ref().map(|c| SlamConfig { command: c.clone(), time_limit_s: 3600.0 });
    let mut specs = Vec::new();
    for (j, job) in jobs.iter().enumerate() {
        let base_seed = job.scenario.loaded.scenario.seed;
        for k in 0..options.seeds.max(1) as u64 {
            let seed = base_seed.wrapping_add(k);
            let dir = PathBuf::from("trials").join(super::file_safe(&job.name, "-_.=")).join(format!("seed-{seed}"));
            specs.push((j, TrialSpec { scenario: &job.scenario, name: job.name.clone(), seed, out: &options.out, dir }));
        }
    }
    let cache = Cache::new(options.cache.clone());
    let bar = if options.progress { ProgressBar::new(specs.len() as u64) } else { ProgressBar::hidden() };
    bar.set_style(
        ProgressStyle::with_template("{spinner} trials [{bar:30}] {pos}/{len}  {elapsed}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    let next = AtomicUsize::new(0);
    let mut stored: Vec<Option<Trial>> = vec![None; specs.len()];
    if options.resume {
        for (slot, (_, spec)) in stored.iter_mut().zip(&specs) {
            *slot = trial::load(&options.out.join(&spec.dir)).filter(|t| t.scenario == spec.name && t.seed == spec.seed);
        }
    }
    let todo: Vec<usize> =
        (0..specs.len()).filter(|&i| stored[i].is_none() && options.shard.is_none_or(|s| i as u64 % s.count == s.index)).collect();
    bar.set_length(todo.len() as u64);
    let results: Mutex<Vec<Option<Trial>>> = Mutex::new(stored);
    std::thread::scope(|scope| {
        for _ in 0..options.jobs.max(1).min(todo.len().max(1)) {
            scope.spawn(|| {
                while let Some(&i) = todo.get(next.fetch_add(1, Ordering::SeqCst)) {
                    let (j, spec) = &specs[i];
                    bar.set_message(format!("{} seed {}", spec.name, spec.seed));
                    let system = override_system.as_ref().or(jobs[*j].scenario.slam.as_ref());
                    let t = trial::run(spec, system, &cache);
                    results.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(t);
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    let trials: Vec<Option<Trial>> = results.into_inner().unwrap_or_else(|p| p.into_inner());
    if options.shard.is_some() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for (j, job) in jobs.iter().enumerate() {
        let mine: Vec<Trial> = specs.iter().zip(&trials).filter(|((jj, _), _)| *jj == j).filter_map(|(_, t)| t.clone()).collect();
        out.push(judge_job(job, mine));
    }
    Ok(out)
}

fn judge_job(job: &Job, trials: Vec<Trial>) -> ScenarioResult {
    let metrics = judge::metric_stats(&trials);
    let errored = trials.iter().any(|t| matches!(t.outcome, trial::TrialOutcome::Error(_)));
    let how = job.scenario.evaluation.aggregate;
    let criteria: Vec<CriterionResult> = job.scenario.criteria.iter().map(|c| judge::judge(c, &metrics, how, errored)).collect();
    let (verdict, reason) = judge::scenario_verdict(&trials, &criteria);
    ScenarioResult {
        name: job.name.clone(),
        file: job.scenario.loaded.path.clone(),
        parameters: job.parameters.iter().cloned().collect(),
        verdict,
        reason,
        criteria,
        metrics,
        trials,
    }
}

/// The `summary.json` document.
pub fn summary_json(results: &[ScenarioResult], seeds: usize) -> serde_json::Value {
    let count = |v: Verdict| results.iter().filter(|r| r.verdict == v).count();
    serde_json::json!({
        "isotherm_version": env!("CARGO_PKG_VERSION"),
        "protocol_version": crate::evaluation::PROTOCOL_VERSION,
        "seeds": seeds,
        "totals": {
            "scenarios": results.len(),
            "pass": count(Verdict::Pass),
            "acceptable": count(Verdict::Acceptable),
            "fail": count(Verdict::Fail),
            "error": count(Verdict::Error),
        },
        "scenarios": results,
    })
}

/// Writes a JSON document atomically.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| HarnessError::Other(e.to_string()))?;
    isotherm_sequence::atomic::write_file(path, text.as_bytes())?;
    Ok(())
}

/// True when no scenario failed or errored.
pub fn all_passed(results: &[ScenarioResult]) -> bool {
    results.iter().all(|r| r.verdict <= Verdict::Acceptable)
}
