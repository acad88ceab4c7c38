//! `isotherm` command line.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use isotherm::evaluation::metrics::{PairMode, PairsFrom};
use isotherm_sim::generate::{generate, GenerateOptions};
use isotherm_sim::scenario::LoadedScenario;
use std::path::PathBuf;
use std::time::Instant;

/// isotherm: thermal SLAM research toolkit.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run PI-EAT-SLAM on a sequence folder.
    Slam {
        /// Sequence folder, or a ROS 2 bag (folder with metadata.yaml, or an .mcap file).
        sequence: PathBuf,
        /// Output folder (appears only when complete).
        #[arg(long)]
        out: PathBuf,
        /// Configuration TOML (every key optional; see `isotherm_slam::pi_eat::PiEatConfig`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Override a configuration key: KEY=VALUE (TOML value), repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also write the trajectory to this file.
        #[arg(long)]
        trajectory: Option<PathBuf>,
        /// Replace an existing non-empty output folder.
        #[arg(long)]
        force: bool,
        /// Kalibr calibration of a bag input (default: calibration.yaml in the bag folder or next to it).
        #[arg(long)]
        calibration: Option<PathBuf>,
        /// Thermal image topic of a bag input (mono16 / 16UC1).
        #[arg(long, default_value = isotherm_sequence::layout::CAM0_TOPIC)]
        thermal_topic: String,
        /// Depth image topic of a bag input (32FC1 m / 16UC1 mm).
        #[arg(long, default_value = isotherm_sequence::layout::DEPTH0_TOPIC)]
        depth_topic: String,
        /// IMU topic of a bag input.
        #[arg(long, default_value = isotherm_sequence::layout::IMU0_TOPIC)]
        imu_topic: String,
    },
    /// Image operations of the SLAM front end on PNG files.
    Image {
        #[command(subcommand)]
        op: ImageOp,
    },
    /// Simulate a scenario and write a sequence directory.
    Generate {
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
        shard: Option<isotherm::harness::batch::Shard>,
    },
    /// Run scenarios (files or folders): generate, run the system under test, score, judge.
    Run {
        /// Scenario files or folders of them.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        #[command(flatten)]
        common: RunArgs,
        /// JUnit XML file (default: OUT/junit.xml).
        #[arg(long)]
        junit: Option<PathBuf>,
    },
    /// Sweep scenario keys over a grid with K seeds per point (`--set key=v1,v2` or `[sweep]`).
    Sweep {
        /// Scenario file.
        scenario: PathBuf,
        /// An axis: dotted scenario key and its values (repeatable; the grid is their product).
        #[arg(long = "set")]
        sets: Vec<String>,
        #[command(flatten)]
        common: RunArgs,
    },
    /// Ablation table: every scenario under the full system and each ablation switch (K seeds each).
    Ablation {
        /// Scenario files or folders of them (each with `[slam] system = "pi-eat"`).
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// A variant instead of the built-in switches, `NAME:KEY=VALUE[;KEY=VALUE...]`
        /// (repeatable; the full system always comes first).
        #[arg(long = "variant")]
        variants: Vec<String>,
        #[command(flatten)]
        common: RunArgs,
    },
    /// Score a trajectory estimate against a sequence's exact ground truth (or a reference TUM file).
    Score {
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
        align: isotherm::evaluation::alignment::Alignment,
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
        render_reference: isotherm::evaluation::RenderReference,
        /// Write the full score as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Read a 3DGS PLY map (ours or another tool's) and write it in isotherm's layout.
    MapConvert {
        /// Input PLY.
        input: PathBuf,
        /// Output PLY.
        output: PathBuf,
    },
    /// Print a summary of a 3DGS PLY map.
    MapInfo {
        /// PLY file.
        map: PathBuf,
    },
    /// Measure PI-EAT-SLAM per component on a sequence (median of several runs).
    BenchSlam {
        /// Sequence folder.
        sequence: PathBuf,
        /// Runs (median reported).
        #[arg(long, default_value_t = 3)]
        runs: usize,
        /// Configuration overrides KEY=VALUE.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Measure the rasterizer: forward and forward + backward, 10k/50k/200k Gaussians.
    BenchRasterizer {
        /// Runs per configuration (median reported).
        #[arg(long, default_value_t = 7)]
        runs: usize,
        /// Gaussian counts.
        #[arg(long, value_delimiter = ',', default_values_t = [10_000, 30_000, 50_000, 200_000])]
        counts: Vec<usize>,
        /// Scenes: `surface` (SLAM-like room) and/or `volume` (dense large splats).
        #[arg(long, value_delimiter = ',', default_values_t = ["surface".to_string(), "volume".to_string()])]
        scenes: Vec<String>,
        /// Instead, time the microbolometer-aware render (L = 5, 30k Gaussians, 160×128 and 320×256).
        #[arg(long)]
        microbolometer: bool,
    },
    /// Print the band radiance L(T) (W·m⁻²·sr⁻¹) and dL/dT of blackbody temperatures (K).
    Radiance {
        /// Temperatures, K.
        #[arg(required = true)]
        temperatures_k: Vec<f64>,
        /// Flat band lower and upper wavelength, µm.
        #[arg(long, num_args = 2, default_values_t = [8.0, 14.0])]
        band_um: Vec<f64>,
    },
    /// Measure simulator throughput (median of runs; 1-thread baseline in the same run).
    Bench {
        /// Scenario TOML file.
        #[arg(default_value = "scenarios/quickstart.toml")]
        scenario: PathBuf,
        /// Frames per run.
        #[arg(long, default_value_t = 30)]
        frames: usize,
        /// Runs per configuration.
        #[arg(long, default_value_t = 3)]
        runs: usize,
    },
}

/// `isotherm image` operations.
#[derive(Subcommand)]
enum ImageOp {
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

/// Options shared by `run` and `sweep`.
#[derive(clap::Args)]
struct RunArgs {
    /// Output folder (summary.json, junit.xml, report.html, trials/).
    #[arg(long, default_value = "out/run")]
    out: PathBuf,
    /// Trials at a time.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Seeds per scenario (scenario seed, +1, ...).
    #[arg(long, default_value_t = 1)]
    seeds: usize,
    /// Sequence cache (default: $ISOTHERM_CACHE or ~/.cache/isotherm/sequences).
    #[arg(long)]
    cache: Option<PathBuf>,
    /// System under test for every scenario, as a command template (overrides [slam]).
    #[arg(long)]
    system: Option<String>,
    /// Keep trials already finished in OUT (their trial.json) instead of running them again.
    #[arg(long)]
    resume: bool,
    /// Run only shard I of N (0-based) of the trials, storing them in OUT/trials; then run
    /// once more with --resume (no --shard) to judge and report them all.
    #[arg(long)]
    shard: Option<isotherm::harness::batch::Shard>,
}

impl RunArgs {
    fn options(&self) -> Result<isotherm::harness::run::RunOptions> {
        anyhow::ensure!(self.jobs >= 1, "--jobs must be at least 1");
        anyhow::ensure!(self.seeds >= 1, "--seeds must be at least 1");
        if let Some(system) = &self.system {
            isotherm::harness::scenario::check_template(system).map_err(|m| anyhow::anyhow!("--system: {m}"))?;
        }
        Ok(isotherm::harness::run::RunOptions {
            out: self.out.clone(),
            cache: self.cache.clone().unwrap_or_else(isotherm::harness::cache::default_dir),
            jobs: self.jobs,
            seeds: self.seeds,
            system: self.system.clone(),
            progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
            resume: self.resume,
            shard: self.shard,
        })
    }
}

/// Scenario files (or folders of them) loaded; at least one.
fn load_scenarios(paths: &[PathBuf]) -> Result<Vec<isotherm::harness::scenario::HarnessScenario>> {
    let files = isotherm::harness::run::collect(paths)?;
    anyhow::ensure!(!files.is_empty(), "no scenario files (*.toml) found in {paths:?}");
    Ok(files.iter().map(|f| isotherm::harness::scenario::HarnessScenario::load(f)).collect::<Result<Vec<_>, _>>()?)
}

/// For a sharded run: says where its trials are and returns true (nothing else is written).
fn shard_stored(options: &isotherm::harness::run::RunOptions) -> bool {
    let Some(shard) = options.shard else { return false };
    println!("shard {}/{}: trials stored in {}", shard.index, shard.count, options.out.join("trials").display());
    true
}

fn print_results(results: &[isotherm::harness::run::ScenarioResult]) {
    for r in results {
        let ate = r.metrics.get("ate_rmse_m").map(|s| format!("  ATE {:.4} m", s.mean)).unwrap_or_default();
        println!("{:<10} {}{}{}", r.verdict.as_str(), r.name, ate, r.reason.as_ref().map(|w| format!("  — {w}")).unwrap_or_default());
    }
}

fn image_op(op: ImageOp) -> Result<()> {
    use isotherm::image_ops as ops;
    match op {
        ImageOp::Clahe { input, output, clip_limit, tiles } => {
            anyhow::ensure!(tiles >= 1, "--tiles must be at least 1");
            ops::run_clahe(&input, &output, &isotherm_slam::imgproc::clahe::ClaheParams { clip_limit, tiles: [tiles, tiles] })?
        }
        ImageOp::Bilateral { input, output, diameter, sigma_color, sigma_space } => ops::run_bilateral(
            &input,
            &output,
            &isotherm_slam::imgproc::bilateral::BilateralParams { diameter_px: diameter, sigma_color, sigma_space_px: sigma_space },
        )?,
        ImageOp::Canny { input, output, low, high } => {
            ops::run_canny(&input, &output, &isotherm_slam::imgproc::canny::CannyParams { low, high })?
        }
        ImageOp::Klt { prev, next, points, out, window, max_level } => {
            anyhow::ensure!(window >= 3 && window % 2 == 1, "--window must be odd and at least 3");
            let params = isotherm_slam::imgproc::klt::KltParams { window_px: window, max_level, ..Default::default() };
            ops::run_klt(&prev, &next, &points, &out, &params)?
        }
        ImageOp::Preprocess { raw, calibration, output, min_max_counts } => {
            use isotherm_slam::preprocess::Rescaling;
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

fn parse_render_reference(text: &str) -> Result<isotherm::evaluation::RenderReference, String> {
    match text {
        "radiance" => Ok(isotherm::evaluation::RenderReference::Radiance),
        "pi-eat-preprocessed" => Ok(isotherm::evaluation::RenderReference::PiEatPreprocessed),
        other => Err(format!("unknown reference {other:?} (expected radiance or pi-eat-preprocessed)")),
    }
}

fn main() {
    if let Err(error) = run() {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    if let Some(threads) = cli.threads {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build_global().context("configuring the thread pool")?;
    }
    match cli.command {
        Command::Generate { scenario, out, seed, frames, force, no_ground_truth_images, no_rosbag, count, seed_start, shard } => {
            let mut loaded = LoadedScenario::load(&scenario)?;
            if no_ground_truth_images {
                loaded.scenario.output.ground_truth_images = false;
            }
            if no_rosbag {
                loaded.scenario.output.rosbag = false;
            }
            if let Some(count) = count {
                let shard = shard.unwrap_or(isotherm::harness::batch::Shard { index: 0, count: 1 });
                let start = seed_start.unwrap_or(loaded.scenario.seed);
                let bar = ProgressBar::new(0);
                bar.set_style(
                    ProgressStyle::with_template("{spinner} sequences [{bar:40}] {pos}/{len}  ETA {eta}")
                        .unwrap_or_else(|_| ProgressStyle::default_bar())
                        .progress_chars("=> "),
                );
                let summary = isotherm::harness::batch::generate_batch(&loaded, count, start, shard, &out, &|done, total| {
                    bar.set_length(total as u64);
                    bar.set_position(done as u64);
                })?;
                bar.finish_and_clear();
                println!(
                    "{}: {} generated, {} already complete (shard {}/{})",
                    out.display(),
                    summary.generated.len(),
                    summary.skipped.len(),
                    shard.index,
                    shard.count
                );
                return Ok(());
            }
            let bar = ProgressBar::new(0);
            bar.set_style(
                ProgressStyle::with_template("{spinner} generating [{bar:40}] {pos}/{len} frames  {per_sec}  ETA {eta}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            let start = Instant::now();
            let options = GenerateOptions { out, force, seed, frames };
            let summary = generate(&loaded, &options, &|done, total| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            })?;
            bar.finish_and_clear();
            let elapsed = start.elapsed().as_secs_f64();
            println!(
                "wrote {}: {} frames ({} frozen by {} NUC), {} depth frames, {} IMU samples in {:.1} s ({:.1} frames/s, {:.2} M primary rays/s, {:.1} renders/frame, {:.1} % of rays on edge probes)",
                summary.out.display(),
                summary.frames,
                summary.nuc_frames,
                summary.nuc_events,
                summary.depth_frames,
                summary.imu_samples,
                elapsed,
                summary.frames as f64 / elapsed,
                summary.primary_rays as f64 / elapsed / 1e6,
                summary.renders as f64 / summary.frames.max(1) as f64,
                100.0 * summary.edge_probes as f64 / summary.primary_rays.max(1) as f64
            );
        }
        Command::Run { paths, common, junit } => {
            let options = common.options()?;
            let jobs: Vec<_> = load_scenarios(&paths)?
                .into_iter()
                .map(|scenario| isotherm::harness::run::Job { name: scenario.name().to_owned(), scenario, parameters: Vec::new() })
                .collect();
            let results = isotherm::harness::run::execute(&jobs, &options)?;
            if shard_stored(&options) {
                return Ok(());
            }
            let out = &options.out;
            isotherm::harness::run::write_json(&out.join("summary.json"), &isotherm::harness::run::summary_json(&results, options.seeds))?;
            isotherm::harness::junit::write(&junit.unwrap_or_else(|| out.join("junit.xml")), &results)?;
            isotherm::harness::report::write(out, "isotherm run", &results)?;
            print_results(&results);
            println!("report: {}", out.join("report.html").display());
            if !isotherm::harness::run::all_passed(&results) {
                std::process::exit(2);
            }
        }
        Command::Sweep { scenario, sets, common } => {
            let options = common.options()?;
            let base = isotherm::harness::scenario::HarnessScenario::load(&scenario)?;
            anyhow::ensure!(
                base.slam.is_some() || common.system.is_some(),
                "{}: no system under test: add a [slam] table with a command, or pass --system \"COMMAND TEMPLATE\"",
                scenario.display()
            );
            let axes = isotherm::harness::sweep::axes(&base, &sets)?;
            let results = isotherm::harness::sweep::sweep(&base, &axes, &options)?;
            if shard_stored(&options) {
                return Ok(());
            }
            print_results(&results);
            println!("sweep: {} and {}", options.out.join("sweep.csv").display(), options.out.join("sweep.html").display());
        }
        Command::Ablation { paths, variants, common } => {
            anyhow::ensure!(
                common.system.is_none(),
                "--system does not go with ablation: variants override the built-in system's configuration"
            );
            let options = common.options()?;
            let scenarios = load_scenarios(&paths)?;
            let variants = if variants.is_empty() {
                isotherm::harness::ablation::default_variants()
            } else {
                let parsed = variants.iter().map(|v| isotherm::harness::ablation::parse_variant(v)).collect::<Result<Vec<_>, _>>()?;
                std::iter::once(isotherm::harness::ablation::full_variant()).chain(parsed).collect()
            };
            let run = isotherm::harness::ablation::ablation(&scenarios, &variants, &options)?;
            if shard_stored(&options) {
                return Ok(());
            }
            print!("{}", run.markdown);
            println!("ablation: {} (also .csv, .json, .html)", options.out.join("ablation.md").display());
            anyhow::ensure!(
                run.results.iter().all(|r| r.verdict != isotherm::harness::judge::Verdict::Error),
                "some trials errored: see {}",
                options.out.join("report.html").display()
            );
        }
        Command::Score {
            sequence,
            reference,
            estimate,
            align,
            align_first_n,
            rpe_deltas,
            all_pairs,
            pairs_from_estimate,
            renders,
            render_reference,
            json,
        } => {
            let protocol = isotherm::evaluation::Protocol {
                render_reference,
                alignment: align,
                align_first_n,
                rpe: rpe_deltas
                    .iter()
                    .map(|d| isotherm::evaluation::metrics::parse_delta(d))
                    .collect::<Result<_, _>>()
                    .map_err(anyhow::Error::msg)?,
                rpe_pairs: if all_pairs { PairMode::All } else { PairMode::Consecutive },
                rpe_pairs_from: if pairs_from_estimate { PairsFrom::Estimate } else { PairsFrom::Reference },
                ..Default::default()
            };
            protocol.validate().map_err(|(key, message)| anyhow::anyhow!("--{key}: {message}"))?;
            let score =
                isotherm::scoring::score_files(sequence.as_deref(), reference.as_deref(), &estimate, renders.as_deref(), &protocol)?;
            print!("{}", isotherm::scoring::summary_text(&score));
            if let Some(path) = json {
                isotherm::scoring::write_json(&path, &score)?;
            }
            if let Some(why) = &score.failed {
                anyhow::bail!("the run failed: {why}");
            }
        }
        Command::Image { op } => image_op(op)?,
        Command::Slam { sequence, out, config, set, trajectory, force, calibration, thermal_topic, depth_topic, imu_topic } => {
            let topics = isotherm_sequence::bag_reader::BagTopics { thermal: thermal_topic, depth: depth_topic, imu: imu_topic };
            let options = isotherm::slam_cli::SlamOptions { config, set, force, trajectory, calibration, topics };
            let bar = ProgressBar::new(0);
            if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
                bar.set_style(
                    ProgressStyle::with_template("{bar:40} {pos}/{len} frames {elapsed} eta {eta}")
                        .unwrap_or_else(|_| ProgressStyle::default_bar()),
                );
            } else {
                bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
            }
            let output = isotherm::slam_cli::run(&sequence, &out, &options, |done, total| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            })?;
            bar.finish_and_clear();
            let t = &output.timing;
            let lost = output.frames.iter().filter(|f| f.lost).count();
            println!(
                "{}: {} frames, {} keyframes, {} lost, {} Gaussians, {:.2} FPS (tracking {:.1} ms/frame, mapping {:.1} ms/frame alongside)",
                out.display(),
                t.frames,
                output.keyframes.len(),
                lost,
                output.map.len(),
                t.fps,
                t.tracking_ms,
                t.mapping_ms
            );
        }
        Command::MapConvert { input, output } => {
            let map: isotherm_slam::GaussianMap<f32> = isotherm_slam::ply::read(&input)?;
            isotherm_slam::ply::write(&output, &map)?;
            println!("{}: {} Gaussians", output.display(), map.len());
        }
        Command::MapInfo { map } => {
            let m: isotherm_slam::GaussianMap<f32> = isotherm_slam::ply::read(&map)?;
            println!("{}", isotherm::bench_raster::map_summary(&m));
        }
        Command::BenchSlam { sequence, runs, set } => {
            anyhow::ensure!(runs >= 1, "--runs must be at least 1");
            let options = isotherm::slam_cli::SlamOptions { set, ..Default::default() };
            print!("{}", isotherm::slam_cli::bench(&sequence, &options, runs)?);
        }
        Command::BenchRasterizer { runs, counts, scenes, microbolometer } => {
            anyhow::ensure!(runs >= 1, "--runs must be at least 1");
            if microbolometer {
                print!("{}", isotherm::bench_raster::microbolometer(30_000, runs));
                return Ok(());
            }
            if let Some(bad) = scenes.iter().find(|s| !["surface", "volume"].contains(&s.as_str())) {
                anyhow::bail!("--scenes: unknown scene {bad:?} (expected surface or volume)");
            }
            print!("{}", isotherm::bench_raster::rasterizer(&scenes, &counts, runs));
        }
        Command::Radiance { temperatures_k, band_um } => {
            let band = isotherm_sim::radiometry::BandRadiance::new(&isotherm_sim::radiometry::BandConfig {
                band_um: [band_um[0], band_um[1]],
                response: Vec::new(),
            });
            for t in temperatures_k {
                anyhow::ensure!(t > 0.0 && t.is_finite(), "temperature must be positive, found {t}");
                let (l, dl) = band.radiance_and_derivative(t);
                println!("{t} {l:.12e} {dl:.12e}");
            }
        }
        Command::Bench { scenario, frames, runs } => {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            println!("| resolution | threads | frames/s (median of {runs}) | Mrays/s | runs (s) |\n|---|---|---|---|---|");
            for (w, h) in [(320, 256), (640, 512)] {
                for threads in [1, cores] {
                    let r = isotherm::bench::run(&scenario, w, h, frames, runs, threads)?;
                    let runs_s: Vec<String> = r.runs_s.iter().map(|t| format!("{t:.2}")).collect();
                    println!("| {w}x{h} | {threads} | {:.2} | {:.2} | {} |", r.frames_per_s, r.rays_per_s / 1e6, runs_s.join(", "));
                }
            }
        }
    }
    Ok(())
}
