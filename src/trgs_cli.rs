//! `isotherm slam --system trgs`: runs TRGS-SLAM on a sequence folder or a ROS 2 bag and writes
//! its outputs atomically (a staging folder renamed into place when complete):
//!
//! - `trajectory.tum`, `keyframes.tum`, `map.ply`, `renders/NNNNNN.exr` (restored images:
//!   sharp, FPN-free renders in the raw working grid at every `output.render_every`-th frame),
//!   as every system ([`crate::slam_cli::write_common`]);
//! - `frames.csv`: per frame Gauss–Newton steps, residual, coverage, lost / keyframe /
//!   relocalised flags, whether blur is modelled and the IMU initialised, times;
//! - `tracked.tum`: every frame's pose as tracking left it (before later keyframes' mapping
//!   moved the spline), in the final world frame;
//! - `timing.json`: per-stage medians, FPS, peak memory;
//! - `imu.json`: every IMU initialisation and update (scale, gravity, biases), the refusals;
//! - `fpn.exr`: the estimated pixel-wise FPN at the last frame (working grid);
//! - `config.toml`: the configuration used;
//! - with `--refine` (`refine.enabled`): `renders/` are the refined map's restored images,
//!   `online/renders/` and `online/trajectory.tum` the online run's, and `refinement.json`
//!   says how it went.

use crate::error::{HarnessError, Result};
use crate::slam_cli::{config_text, median_table, open_input, write_common, write_renders, RunSummary, SlamOptions};
use isotherm_sequence::{atomic::StagingDir, records::write_tum, GrayImageF32};
use isotherm_slam::trgs::{self, TrgsConfig, TrgsOutput};
use std::fmt::Write as _;
use std::path::Path;

/// Loads the configuration: the file (if any), then the `--set` overrides.
pub fn load_config(options: &SlamOptions) -> Result<TrgsConfig> {
    let (path, text) = config_text(options, |p, t| TrgsConfig::from_toml(p, t).map(|_| ()).map_err(|e| e.to_string()))?;
    TrgsConfig::from_toml(&path, &text).map_err(|e| {
        HarnessError::Other(if options.set.is_empty() {
            e.to_string()
        } else {
            format!("{e} (with --set {})", options.set.join(", --set "))
        })
    })
}

fn frames_csv(output: &TrgsOutput) -> String {
    let mut text =
        String::from("frame,timestamp_ns,iterations,converged,residual,covered,lost,keyframe,relocalised,motion_model,imu_initialised,gaussians,median_depth,tracking_ms,mapping_ms\n");
    for f in &output.frames {
        let _ = writeln!(
            text,
            "{},{},{},{},{:.6},{:.4},{},{},{},{},{},{},{:.4},{:.2},{:.1}",
            f.frame,
            f.timestamp_ns,
            f.iterations,
            u8::from(f.converged),
            f.residual,
            f.covered,
            u8::from(f.lost),
            u8::from(f.keyframe),
            u8::from(f.relocalised),
            u8::from(f.motion_model),
            u8::from(f.imu_initialised),
            f.gaussians,
            f.median_depth,
            f.tracking_ms,
            f.mapping_ms
        );
    }
    text
}

fn json<T: serde::Serialize>(value: &T) -> Result<Vec<u8>> {
    Ok(serde_json::to_string_pretty(value).map_err(|e| HarnessError::Other(e.to_string()))?.into_bytes())
}

/// Writes every output of a TRGS-SLAM run into `dir`.
pub fn write_outputs(dir: &Path, output: &TrgsOutput, config: &TrgsConfig) -> Result<()> {
    write_common(dir, &output.common)?;
    isotherm_sequence::atomic::write_file(&dir.join("frames.csv"), frames_csv(output).as_bytes())?;
    write_tum(&dir.join("tracked.tum"), &output.tracked)?;
    isotherm_sequence::atomic::write_file(&dir.join("timing.json"), &json(&output.timing)?)?;
    isotherm_sequence::atomic::write_file(&dir.join("imu.json"), &json(&output.imu)?)?;
    if !output.renders_online.is_empty() {
        let online = isotherm_slam::system::SlamOutput { renders: output.renders_online.clone(), ..Default::default() };
        let dir_online = dir.join("online");
        std::fs::create_dir_all(&dir_online).map_err(|e| HarnessError::io(&dir_online, e))?;
        write_renders(&dir_online.join("renders"), &online)?;
        write_tum(&dir_online.join("trajectory.tum"), &output.trajectory_online)?;
        isotherm_sequence::atomic::write_file(&dir.join("refinement.json"), &json(&output.refinement)?)?;
    }
    let fpn = GrayImageF32 { width: output.fpn.width, height: output.fpn.height, data: output.fpn.data.clone() };
    isotherm_sequence::image_io::write_exr(&dir.join("fpn.exr"), &fpn)?;
    let used = toml::to_string(config).map_err(|e| HarnessError::Other(e.to_string()))?;
    isotherm_sequence::atomic::write_file(&dir.join("config.toml"), format!("# the configuration this run used\n{used}").as_bytes())?;
    Ok(())
}

/// Runs TRGS-SLAM and writes its outputs.
pub fn run(sequence_dir: &Path, out: &Path, options: &SlamOptions, progress: impl FnMut(usize, usize)) -> Result<RunSummary> {
    let config = load_config(options)?;
    let sequence = open_input(sequence_dir, options)?;
    let staging = StagingDir::create(out, options.force)?;
    let output = trgs::run(&sequence, &config, progress).map_err(|e| HarnessError::Other(format!("{}: {e}", sequence_dir.display())))?;
    write_outputs(staging.path(), &output, &config)?;
    staging.commit()?;
    if let Some(path) = &options.trajectory {
        write_tum(path, &output.common.trajectory)?;
    }
    let t = &output.timing;
    Ok(RunSummary {
        frames: t.frames,
        keyframes: t.keyframes,
        lost: output.frames.iter().filter(|f| f.lost).count(),
        gaussians: output.common.map.len(),
        fps: t.fps,
        tracking_ms: t.tracking_ms,
        mapping_ms: t.mapping_ms_per_keyframe,
    })
}

/// A column of [`trgs::TrgsTiming`].
type Field<'a> = &'a dyn Fn(&trgs::TrgsTiming) -> f64;

/// `isotherm bench-slam --system trgs`: per-stage medians over `runs` runs, with every run's figure.
pub fn bench(sequence_dir: &Path, options: &SlamOptions, runs: usize) -> Result<String> {
    let config = load_config(options)?;
    let sequence = open_input(sequence_dir, options)?;
    let mut timings = Vec::new();
    for _ in 0..runs {
        let output =
            trgs::run(&sequence, &config, |_, _| {}).map_err(|e| HarnessError::Other(format!("{}: {e}", sequence_dir.display())))?;
        timings.push(output.timing);
    }
    let rows: [(&str, Field); 9] = [
        ("map initialisation (ms)", &|t| t.init_ms),
        ("one microbolometer render, forward (ms)", &|t| t.render_ms),
        ("tracking per frame (ms)", &|t| t.tracking_ms),
        ("Gauss–Newton steps per frame", &|t| t.tracking_iterations),
        ("mapping per keyframe (ms)", &|t| t.mapping_ms_per_keyframe),
        ("IMU initialisation + updates, with second stage (ms)", &|t| t.imu_init_ms),
        ("keyframes", &|t| t.keyframes as f64),
        ("whole system (FPS)", &|t| t.fps),
        ("peak memory (MiB)", &|t| t.peak_memory_mib),
    ];
    let frames = timings.first().map_or(0, |t| t.frames);
    Ok(median_table(&format!("TRGS-SLAM stage ({frames} frames, median of {runs})"), &timings, &rows))
}
