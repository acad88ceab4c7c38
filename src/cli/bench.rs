//! `isotherm bench` (simulator throughput) and `isotherm bench-rasterizer`.

use anyhow::Result;
use std::path::PathBuf;

/// Measure simulator throughput (median of runs; 1-thread baseline in the same run).
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Scenario TOML file.
    #[arg(default_value = "scenarios/quickstart.toml")]
    scenario: PathBuf,
    /// Frames per run.
    #[arg(long, default_value_t = 30)]
    frames: usize,
    /// Runs per configuration.
    #[arg(long, default_value_t = 3)]
    runs: usize,
}

impl BenchArgs {
    pub fn run(self) -> Result<()> {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        println!("| resolution | threads | frames/s (median of {}) | Mrays/s | runs (s) |\n|---|---|---|---|---|", self.runs);
        for (w, h) in [(320, 256), (640, 512)] {
            for threads in [1, cores] {
                let r = isotherm::bench::run(&self.scenario, w, h, self.frames, self.runs, threads)?;
                let runs_s: Vec<String> = r.runs_s.iter().map(|t| format!("{t:.2}")).collect();
                println!("| {w}x{h} | {threads} | {:.2} | {:.2} | {} |", r.frames_per_s, r.rays_per_s / 1e6, runs_s.join(", "));
            }
        }
        Ok(())
    }
}

/// Measure the rasterizer: forward and forward + backward, 10k/50k/200k Gaussians.
#[derive(clap::Args)]
pub struct BenchRasterizerArgs {
    /// Runs per configuration (median reported).
    #[arg(long, default_value_t = 7)]
    runs: usize,
    /// Gaussian counts.
    #[arg(long, value_delimiter = ',', default_values_t = [10_000, 30_000, 50_000, 200_000])]
    counts: Vec<usize>,
    /// Scenes: `surface` (SLAM-like room) and/or `volume` (dense large splats).
    #[arg(long, value_delimiter = ',', default_values_t = ["surface".to_string(), "volume".to_string()])]
    scenes: Vec<String>,
    /// Instead, time the microbolometer-aware render (L = 5 and 1, 30k Gaussians, 160×128 and 320×256).
    #[arg(long)]
    microbolometer: bool,
}

impl BenchRasterizerArgs {
    pub fn run(self) -> Result<()> {
        anyhow::ensure!(self.runs >= 1, "--runs must be at least 1");
        if self.microbolometer {
            print!("{}", isotherm::bench_raster::microbolometer(30_000, self.runs));
            return Ok(());
        }
        if let Some(bad) = self.scenes.iter().find(|s| !["surface", "volume"].contains(&s.as_str())) {
            anyhow::bail!("--scenes: unknown scene {bad:?} (expected surface or volume)");
        }
        print!("{}", isotherm::bench_raster::rasterizer(&self.scenes, &self.counts, self.runs));
        Ok(())
    }
}
