//! `isotherm generate` (one sequence, or `--count` sharded, resumable batches) and
//! `isotherm radiance`.

use super::progress;
use anyhow::Result;
use isotherm::harness::batch::{generate_batch, Shard};
use isotherm::harness::scenario::HarnessScenario;
use isotherm_sim::generate::{generate, GenerateOptions};
use isotherm_sim::scenario::LoadedScenario;
use std::path::PathBuf;
use std::time::Instant;

/// Simulate a scenario and write a sequence directory.
#[derive(clap::Args)]
pub struct GenerateArgs {
    /// Scenario TOML file.
    scenario: PathBuf,
    /// Output directory (appears only when complete).
    #[arg(long)]
    out: PathBuf,
    /// Override the scenario seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Limit the number of thermal frames.
    #[arg(long)]
    frames: Option<usize>,
    /// Replace an existing non-empty output directory.
    #[arg(long)]
    force: bool,
    /// Skip the ground-truth EXR images (bulk generation).
    #[arg(long)]
    no_ground_truth_images: bool,
    /// Skip the ROS 2 bag.
    #[arg(long)]
    no_rosbag: bool,
    /// Generate N sequences `OUT/<name>-<seed>/` (seeds from --seed-start); resumable.
    #[arg(long, conflicts_with_all = ["seed", "frames", "force"])]
    count: Option<u64>,
    /// First seed of --count (default: the scenario's seed).
    #[arg(long, requires = "count")]
    seed_start: Option<u64>,
    /// Only the seeds of shard I of N (0-based): (seed − seed_start) mod N = I.
    #[arg(long, requires = "count")]
    shard: Option<Shard>,
    /// Render the camera on `cpu` or `wgpu` (overrides `[camera.render] backend`).
    #[arg(long, value_enum)]
    backend: Option<super::bench::BackendArg>,
}

impl GenerateArgs {
    pub fn run(self) -> Result<()> {
        let mut loaded = HarnessScenario::load(&self.scenario)?.loaded;
        if self.no_ground_truth_images {
            loaded.scenario.output.ground_truth_images = false;
        }
        if self.no_rosbag {
            loaded.scenario.output.rosbag = false;
        }
        if let Some(backend) = self.backend {
            loaded.scenario.camera.render.backend = match backend {
                super::bench::BackendArg::Cpu => isotherm_sim::render::RenderBackend::Cpu,
                super::bench::BackendArg::Wgpu => isotherm_sim::render::RenderBackend::Wgpu,
            };
            loaded.scenario.validate().map_err(|e| loaded.locate(e))?;
        }
        match self.count {
            Some(count) => self.batch(&loaded, count),
            None => self.one(&loaded),
        }
    }

    fn batch(&self, loaded: &LoadedScenario, count: u64) -> Result<()> {
        let shard = self.shard.unwrap_or(Shard { index: 0, count: 1 });
        let start = self.seed_start.unwrap_or(loaded.scenario.seed);
        let bar = progress::bar("{spinner} sequences [{bar:40}] {pos}/{len}  ETA {eta}");
        let summary = generate_batch(loaded, count, start, shard, &self.out, &progress::callback(&bar, "sequence"))?;
        bar.finish_and_clear();
        println!(
            "{}: {} generated, {} already complete (shard {}/{})",
            self.out.display(),
            summary.generated.len(),
            summary.skipped.len(),
            shard.index,
            shard.count
        );
        Ok(())
    }

    fn one(self, loaded: &LoadedScenario) -> Result<()> {
        let bar = progress::bar("{spinner} generating [{bar:40}] {pos}/{len} frames  {per_sec}  ETA {eta}");
        let start = Instant::now();
        let options = GenerateOptions { out: self.out, force: self.force, seed: self.seed, frames: self.frames };
        let summary = generate(loaded, &options, &progress::callback(&bar, "frame"))?;
        bar.finish_and_clear();
        let elapsed = start.elapsed().as_secs_f64();
        let simulated = summary.frames + summary.dropped_frames;
        if let Some(adapter) = &summary.gpu_adapter {
            println!("rendered on {adapter}");
        }
        println!(
            "wrote {}: {} frames ({} frozen by {} NUC{}), {} depth frames, {} IMU samples in {:.1} s ({:.1} frames/s, {:.2} M primary rays/s, {:.1} renders/frame, {:.1} % of rays on edge probes)",
            summary.out.display(),
            summary.frames,
            summary.nuc_frames,
            summary.nuc_events,
            if summary.dropped_frames > 0 { format!("; {} more simulated and dropped", summary.dropped_frames) } else { String::new() },
            summary.depth_frames,
            summary.imu_samples,
            elapsed,
            simulated as f64 / elapsed,
            summary.primary_rays as f64 / elapsed / 1e6,
            summary.renders as f64 / simulated.max(1) as f64,
            100.0 * summary.edge_probes as f64 / summary.primary_rays.max(1) as f64
        );
        Ok(())
    }
}

/// Print the band radiance L(T) (W·m⁻²·sr⁻¹) and dL/dT of blackbody temperatures (K).
#[derive(clap::Args)]
pub struct RadianceArgs {
    /// Temperatures, K.
    #[arg(required = true)]
    temperatures_k: Vec<f64>,
    /// Flat band lower and upper wavelength, µm.
    #[arg(long, num_args = 2, default_values_t = [8.0, 14.0])]
    band_um: Vec<f64>,
}

impl RadianceArgs {
    pub fn run(self) -> Result<()> {
        let band = isotherm_sim::radiometry::BandRadiance::new(&isotherm_sim::radiometry::BandConfig {
            band_um: [self.band_um[0], self.band_um[1]],
            response: Vec::new(),
        });
        for t in self.temperatures_k {
            anyhow::ensure!(t > 0.0 && t.is_finite(), "temperature must be positive, found {t}");
            let (l, dl) = band.radiance_and_derivative(t);
            println!("{t} {l:.12e} {dl:.12e}");
        }
        Ok(())
    }
}
