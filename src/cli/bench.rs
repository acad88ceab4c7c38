//! `isotherm bench` (simulator throughput) and `isotherm bench-rasterizer`.

use anyhow::{Context as _, Result};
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
    /// Also measure every configuration with the global sampling plan at this motion limit,
    /// px (1.0: the plan before per-pixel sampling), runs alternating, and print the ratio.
    #[arg(long, value_name = "MOTION_PX")]
    vs_global: Option<f64>,
    /// Render on `cpu` (1 thread and all cores) or on `wgpu` (all cores for the CPU-side
    /// work), the CPU backend on all cores measured alongside as the baseline.
    #[arg(long, value_enum, default_value_t = BackendArg::Cpu)]
    backend: BackendArg,
    /// Resolutions, WIDTHxHEIGHT.
    #[arg(long, value_delimiter = ',', default_values_t = ["320x256".to_string(), "640x512".to_string()])]
    resolutions: Vec<String>,
}

fn resolution(text: &str) -> Result<(usize, usize)> {
    let parsed = text.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?)));
    match parsed {
        Some((w, h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => anyhow::bail!("--resolutions: {text:?} is not WIDTHxHEIGHT"),
    }
}

impl BenchArgs {
    pub fn run(self) -> Result<()> {
        use isotherm::bench::{BenchConfig, BenchResult};
        use isotherm_sim::render::RenderBackend;
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let resolutions: Vec<(usize, usize)> = self.resolutions.iter().map(|r| resolution(r)).collect::<Result<_>>()?;
        if self.backend == BackendArg::Wgpu {
            println!("wgpu adapter: {}", isotherm_sim::gpu::probe()?);
        }
        println!(
            "| resolution | backend | threads | plan | frames/s (median of {}) | Mrays/s (mean) | runs (s) | speed-up | ms/frame: camera (plan, integrate), depth, outputs | GPU kernels ms/frame |\n|---|---|---|---|---|---|---|---|---|---|",
            self.runs
        );
        let global = self.vs_global.map(|m| isotherm::bench::SamplingOverride {
            sampling: isotherm_sim::microbolometer::Sampling::Global,
            max_motion_px_per_sample: m,
        });
        for (width, height) in resolutions {
            // Each group: the measured configuration first, its baseline after; runs alternate.
            let base = BenchConfig { width, height, frames: self.frames, threads: cores, backend: RenderBackend::Cpu, sampling: None };
            let groups: Vec<Vec<BenchConfig>> = match self.backend {
                BackendArg::Wgpu => vec![vec![BenchConfig { backend: RenderBackend::Wgpu, ..base }, base]],
                BackendArg::Cpu => [1, cores]
                    .iter()
                    .map(|&threads| {
                        let c = BenchConfig { threads, ..base };
                        std::iter::once(c).chain(global.map(|g| BenchConfig { sampling: Some(g), ..c })).collect()
                    })
                    .collect(),
            };
            for configs in groups {
                let mut results: Vec<BenchResult> = Vec::new();
                for run in 0..self.runs.max(1) {
                    for (i, config) in configs.iter().enumerate() {
                        let r = isotherm::bench::run(&self.scenario, config, 1)?;
                        if run == 0 {
                            results.push(r);
                        } else {
                            results[i].runs_s.extend(r.runs_s);
                            results[i].rays_per_s += r.rays_per_s;
                            results[i].stages += r.stages;
                        }
                    }
                }
                let fps = |r: &BenchResult| self.frames as f64 / isotherm::bench::median(r.runs_s.clone());
                for (config, r) in configs.iter().zip(&results) {
                    let runs_s: Vec<String> = r.runs_s.iter().map(|t| format!("{t:.2}")).collect();
                    let plan = match config.sampling {
                        None => "scenario".to_string(),
                        Some(g) => format!("global {} px", g.max_motion_px_per_sample),
                    };
                    let backend = match config.backend {
                        RenderBackend::Cpu => "cpu",
                        RenderBackend::Wgpu => "wgpu",
                    };
                    let per_frame_ms = |s: f64| 1e3 * s / (r.runs_s.len() * self.frames) as f64;
                    println!(
                        "| {width}x{height} | {backend} | {} | {plan} | {:.2} | {:.2} | {} | {:.2} | {:.1} ({:.1}, {:.1}), {:.1}, {:.1} | {} |",
                        config.threads,
                        fps(r),
                        r.rays_per_s / r.runs_s.len() as f64 / 1e6,
                        runs_s.join(", "),
                        fps(r) / fps(&results[configs.len() - 1]),
                        per_frame_ms(r.stages.camera_s),
                        per_frame_ms(r.stages.plan_s),
                        per_frame_ms(r.stages.integrate_s),
                        per_frame_ms(r.stages.depth_s),
                        per_frame_ms(r.stages.outputs_s),
                        if r.stages.gpu_kernels_s > 0.0 { format!("{:.1}", per_frame_ms(r.stages.gpu_kernels_s)) } else { "—".into() },
                    );
                }
            }
        }
        Ok(())
    }
}

/// Measure the rasterizer: forward and forward + backward (with the pose gradient) on a
/// backend, on synthetic maps or on a given map and view.
#[derive(clap::Args)]
pub struct BenchRasterizerArgs {
    /// Runs per configuration (median reported).
    #[arg(long, default_value_t = 7)]
    runs: usize,
    /// The rasterizer: `cpu` or `wgpu`.
    #[arg(long, value_enum, default_value_t = BackendArg::Cpu)]
    backend: BackendArg,
    /// Gaussian counts.
    #[arg(long, value_delimiter = ',', default_values_t = [10_000, 30_000, 50_000, 200_000])]
    counts: Vec<usize>,
    /// Scenes: `surface` (SLAM-like room) and/or `volume` (dense large splats).
    #[arg(long, value_delimiter = ',', default_values_t = ["surface".to_string(), "volume".to_string()])]
    scenes: Vec<String>,
    /// Instead, time the microbolometer-aware render (L = 5 and 1, 30k Gaussians, 160×128 and 320×256).
    #[arg(long)]
    microbolometer: bool,
    /// Instead, time this map (a 3DGS PLY, e.g. `isotherm slam`'s map.ply) …
    #[arg(long, requires = "view_source")]
    map: Option<PathBuf>,
    /// … from this TUM line (`[timestamp] tx ty tz qx qy qz qw`, world_from_camera) with
    /// `--width`, `--height`, `--hfov` …
    #[arg(long, group = "view_source", allow_hyphen_values = true)]
    view: Option<String>,
    /// … or from a view file (JSON: width, height, fx, fy, cx, cy, camera_from_world 4×4).
    #[arg(long, group = "view_source")]
    view_json: Option<PathBuf>,
    /// Image width for `--view`, px.
    #[arg(long, default_value_t = 320)]
    width: usize,
    /// Image height for `--view`, px.
    #[arg(long, default_value_t = 256)]
    height: usize,
    /// Horizontal field of view for `--view`, degrees.
    #[arg(long, default_value_t = 60.0)]
    hfov: f64,
    /// Also write the `--map` timing as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Instead, write a synthetic case (`map.ply`, `view.json`) for the gsplat comparison:
    /// `--scene`, `--count`, `--width`, `--height` (benches/gsplat_same_map.py).
    #[arg(long)]
    write_case: Option<PathBuf>,
    /// The synthetic scene of `--write-case`.
    #[arg(long, default_value = "surface")]
    scene: String,
    /// Gaussians of `--write-case`.
    #[arg(long, default_value_t = 30_000)]
    count: usize,
}

/// `--backend`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendArg {
    /// The multi-threaded CPU rasterizer.
    Cpu,
    /// The wgpu (Vulkan) rasterizer.
    Wgpu,
}

impl From<BackendArg> for isotherm_slam::raster::Backend {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Cpu => Self::Cpu,
            BackendArg::Wgpu => Self::Wgpu,
        }
    }
}

impl BenchRasterizerArgs {
    pub fn run(self) -> Result<()> {
        use isotherm::bench_raster::{self as br, ViewFile};
        anyhow::ensure!(self.runs >= 1, "--runs must be at least 1");
        let backend: isotherm_slam::raster::Backend = self.backend.into();
        backend.check()?;
        let scenes = ["surface", "volume"];
        if let Some(dir) = &self.write_case {
            anyhow::ensure!(scenes.contains(&self.scene.as_str()), "--scene: unknown scene {:?} (expected surface or volume)", self.scene);
            anyhow::ensure!(self.width > 0 && self.height > 0, "--width and --height must be positive");
            let intrinsics = isotherm_slam::Intrinsics::from_hfov(self.width, self.height, self.hfov);
            let view = isotherm_slam::View { intrinsics, camera_from_world: isotherm_sequence::Pose::identity() };
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            isotherm_slam::mapping::ply::write(&dir.join("map.ply"), &br::synthetic_map(&self.scene, self.count, &intrinsics))?;
            let json = serde_json::to_vec_pretty(&ViewFile::from_view(&view))?;
            isotherm_sequence::atomic::write_file(&dir.join("view.json"), &json)?;
            println!(
                "wrote {}/map.ply and view.json ({} {} Gaussians, {}×{})",
                dir.display(),
                self.scene,
                self.count,
                self.width,
                self.height
            );
            return Ok(());
        }
        if let Some(map_path) = &self.map {
            let map: isotherm_slam::GaussianMap<f32> = isotherm_slam::mapping::ply::read(map_path)?;
            let view = match (&self.view, &self.view_json) {
                (_, Some(path)) => {
                    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
                    let file: ViewFile = serde_json::from_str(&text).with_context(|| format!("{}: not a view file", path.display()))?;
                    file.to_view()
                }
                (Some(line), None) => tum_view(line, self.width, self.height, self.hfov)?,
                (None, None) => anyhow::bail!("--map needs --view or --view-json"),
            };
            let c = br::time_case(backend, &map, &view, self.runs)?;
            println!("| backend | map | resolution | Gaussians | visible | tile entries | forward ms | forward + backward ms |\n|---|---|---|---|---|---|---|---|");
            let k = &view.intrinsics;
            println!(
                "| {} | {} | {}×{} | {} | {} | {} | {:.3} | {:.3} |",
                c.backend,
                map_path.display(),
                k.width,
                k.height,
                map.len(),
                c.visible,
                c.entries,
                c.forward_ms,
                c.forward_backward_ms
            );
            if let Some(out) = &self.json {
                isotherm_sequence::atomic::write_file(out, &serde_json::to_vec_pretty(&c)?)?;
            }
            return Ok(());
        }
        if self.microbolometer {
            print!("{}", br::microbolometer(30_000, self.runs, backend));
            return Ok(());
        }
        if let Some(bad) = self.scenes.iter().find(|s| !scenes.contains(&s.as_str())) {
            anyhow::bail!("--scenes: unknown scene {bad:?} (expected surface or volume)");
        }
        print!("{}", br::rasterizer(&self.scenes, &self.counts, self.runs, backend)?);
        Ok(())
    }
}

/// A TUM line (`[timestamp] tx ty tz qx qy qz qw`, world_from_camera) as a view.
fn tum_view(line: &str, width: usize, height: usize, hfov: f64) -> Result<isotherm_slam::View> {
    let v: Vec<f64> = line
        .split_whitespace()
        .map(|t| t.parse::<f64>().with_context(|| format!("--view: {t:?} is not a number")))
        .collect::<Result<_>>()?;
    let v = match v.len() {
        7 => &v[..],
        8 => &v[1..],
        n => anyhow::bail!("--view: expected 7 numbers (tx ty tz qx qy qz qw) or 8 with a timestamp, found {n}"),
    };
    anyhow::ensure!(width > 0 && height > 0 && hfov > 0.0 && hfov < 180.0, "--width, --height, --hfov out of range");
    let q = nalgebra::Quaternion::new(v[6], v[3], v[4], v[5]);
    anyhow::ensure!(q.norm() > 1e-9, "--view: zero quaternion");
    let world_from_camera =
        isotherm_sequence::Pose::from_parts(nalgebra::Translation3::new(v[0], v[1], v[2]), nalgebra::UnitQuaternion::from_quaternion(q));
    Ok(isotherm_slam::View {
        intrinsics: isotherm_slam::Intrinsics::from_hfov(width, height, hfov),
        camera_from_world: world_from_camera.inverse(),
    })
}
