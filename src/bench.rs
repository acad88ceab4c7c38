//! `isotherm bench`: simulator throughput (frames/s and primary rays/s) on a scenario, median
//! of several runs, with the same run at 1 thread as the baseline.

use anyhow::{Context, Result};
use isotherm_sim::generate::{generate, GenerateOptions};
use std::path::Path;
use std::time::Instant;

/// One measured configuration.
#[derive(Debug, Clone)]
pub struct BenchResult {
    /// Label.
    pub label: String,
    /// Median frames per second.
    pub frames_per_s: f64,
    /// Median primary rays per second.
    pub rays_per_s: f64,
    /// All run times, s.
    pub runs_s: Vec<f64>,
    /// The camera loop's stages, summed over the runs.
    pub stages: isotherm_sim::generate::StageTimes,
}

/// Median of a list (mean of the middle two for an even count).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A temporal-sampling plan to measure instead of the scenario's own (the baseline of
/// `isotherm bench --vs-global`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplingOverride {
    /// The plan.
    pub sampling: isotherm_sim::microbolometer::Sampling,
    /// Its `max_motion_px_per_sample`.
    pub max_motion_px_per_sample: f64,
}

/// One configuration of `isotherm bench`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchConfig {
    /// Image width, px.
    pub width: usize,
    /// Image height, px.
    pub height: usize,
    /// Frames per run.
    pub frames: usize,
    /// Rayon threads.
    pub threads: usize,
    /// Where the camera is rendered.
    pub backend: isotherm_sim::render::RenderBackend,
    /// A plan instead of the scenario's own.
    pub sampling: Option<SamplingOverride>,
}

/// Runs `scenario` `runs` times in configuration `config`.
pub fn run(scenario: &Path, config: &BenchConfig, runs: usize) -> Result<BenchResult> {
    let BenchConfig { width, height, frames, threads, backend, sampling } = *config;
    let mut loaded = crate::harness::scenario::HarnessScenario::load(scenario)?.loaded;
    loaded.scenario.camera.render.backend = backend;
    if let Some(o) = sampling {
        loaded.scenario.camera.microbolometer.sampling = o.sampling;
        loaded.scenario.camera.microbolometer.max_motion_px_per_sample = o.max_motion_px_per_sample;
    }
    loaded.scenario.camera.width = width;
    loaded.scenario.camera.height = height;
    loaded.scenario.output.ground_truth_images = false;
    loaded.scenario.output.rosbag = false;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().context("thread pool")?;
    let out = std::env::temp_dir().join(format!("isotherm-bench-{}", std::process::id()));
    let mut times = Vec::new();
    let mut rays = Vec::new();
    let mut stages = isotherm_sim::generate::StageTimes::default();
    for _ in 0..runs.max(1) {
        let options = GenerateOptions { out: out.clone(), force: true, seed: None, frames: Some(frames) };
        let start = Instant::now();
        let summary = pool.install(|| generate(&loaded, &options, &|_, _| {}))?;
        let elapsed = start.elapsed().as_secs_f64();
        times.push(elapsed);
        rays.push(summary.primary_rays as f64 / elapsed);
        stages += summary.stage_times;
        let _ = std::fs::remove_dir_all(&out);
    }
    Ok(BenchResult {
        label: format!("{width}x{height}, {threads} thread(s)"),
        frames_per_s: frames as f64 / median(times.clone()),
        rays_per_s: median(rays),
        runs_s: times,
        stages,
    })
}
