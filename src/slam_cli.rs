//! `isotherm slam`: runs PI-EAT-SLAM (or TRGS-SLAM: [`crate::trgs_cli`]) on a sequence folder or a ROS 2 bag and writes its outputs atomically
//! (a staging folder renamed into place when complete):
//!
//! - `trajectory.tum`: world_from_camera at every tracked frame (NUC freezes and lost frames
//!   skipped; `frames.csv` lists the lost ones);
//! - `keyframes.tum`: world_from_camera at the keyframes;
//! - `map.ply`: the final Gaussian map (3DGS layout);
//! - `renders/NNNNNN.exr`: the final map rendered at non-keyframe frames, in [0, 1];
//! - `frames.csv`: per frame inliers, GE-KLT loss, lost / re-localised / keyframe flags;
//! - `timing.json`: per-component milliseconds per frame, FPS, peak memory;
//! - `rendering_modules.json`: the learned ATF extinction μ (per m) and TCM conduction rate α.

use crate::error::{HarnessError, Result};
use isotherm_sequence::bag_reader::{is_bag, BagTopics};
use isotherm_sequence::layout::CALIBRATION;
use isotherm_sequence::{atomic::StagingDir, records::write_tum, GrayImageF32, Sequence};
use isotherm_slam::pi_eat::{self, PiEatConfig, PiEatOutput};
use isotherm_slam::system::SlamOutput;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options of `isotherm slam`.
#[derive(Debug, Clone, Default)]
pub struct SlamOptions {
    /// Configuration file (TOML; every key optional).
    pub config: Option<PathBuf>,
    /// `key=value` overrides (TOML values, dotted keys).
    pub set: Vec<String>,
    /// Replace a non-empty output folder.
    pub force: bool,
    /// Also write the trajectory here.
    pub trajectory: Option<PathBuf>,
    /// Calibration of a bag input (default: `calibration.yaml` in the bag folder or next to it).
    pub calibration: Option<PathBuf>,
    /// Topics of a bag input.
    pub topics: BagTopics,
    /// The system.
    pub system: SystemChoice,
}

/// What `isotherm slam` prints at the end of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Frames processed.
    pub frames: usize,
    /// Keyframes.
    pub keyframes: usize,
    /// Frames flagged lost.
    pub lost: usize,
    /// Gaussians in the final map.
    pub gaussians: usize,
    /// Frames per second.
    pub fps: f64,
    /// Median / mean tracking time per frame, ms.
    pub tracking_ms: f64,
    /// Mapping time, ms (per frame alongside for PI-EAT, per keyframe for TRGS).
    pub mapping_ms: f64,
}

/// Opens the input: a sequence folder, or a ROS 2 bag (folder with `metadata.yaml`, or an
/// `.mcap` file) with its calibration.
pub fn open_input(path: &Path, options: &SlamOptions) -> Result<Sequence> {
    if !is_bag(path) {
        return Ok(Sequence::open(path)?);
    }
    let calibration = match &options.calibration {
        Some(c) => c.clone(),
        None => {
            let folder = if path.is_file() { path.parent().unwrap_or(Path::new(".")) } else { path };
            let candidates = [folder.join(CALIBRATION), folder.parent().unwrap_or(Path::new(".")).join(CALIBRATION)];
            candidates.iter().find(|c| c.is_file()).cloned().ok_or_else(|| {
                HarnessError::Other(format!(
                    "{}: a bag needs its calibration: pass --calibration FILE (no {} in the bag folder or next to it)",
                    path.display(),
                    CALIBRATION
                ))
            })?
        }
    };
    Ok(Sequence::open_bag(path, &calibration, &options.topics)?)
}

/// Which built-in system `isotherm slam` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum SystemChoice {
    /// PI-EAT-SLAM: thermal + depth.
    #[default]
    PiEat,
    /// TRGS-SLAM: thermal raw counts + IMU.
    Trgs,
}

/// The configuration text: the file (if any), then the `--set` overrides, as one TOML text
/// with the path that names it in errors; `check` validates the file alone first (so its
/// errors carry the file's own line numbers).
pub fn config_text(options: &SlamOptions, check: impl Fn(&Path, &str) -> std::result::Result<(), String>) -> Result<(PathBuf, String)> {
    let (path, mut table) = match &options.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| HarnessError::io(p, e))?;
            check(p, &text).map_err(HarnessError::Other)?;
            (p.clone(), text.parse::<toml::Table>().map_err(|e| HarnessError::Other(format!("{}: {e}", p.display())))?)
        }
        None => (PathBuf::from("--set"), toml::Table::new()),
    };
    for s in &options.set {
        let (key, value) = s.split_once('=').ok_or_else(|| HarnessError::Other(format!("--set {s:?}: expected KEY=VALUE")))?;
        let value: toml::Value = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        crate::harness::sweep::set_dotted(&mut table, key.trim(), value).map_err(|m| HarnessError::Other(format!("--set {key}: {m}")))?;
    }
    let text = toml::to_string(&table).map_err(|e| HarnessError::Other(e.to_string()))?;
    Ok((path, text))
}

/// Loads the configuration: the file (if any), then the `--set` overrides.
pub fn load_config(options: &SlamOptions) -> Result<PiEatConfig> {
    let (path, text) = config_text(options, |p, t| PiEatConfig::from_toml(p, t).map(|_| ()).map_err(|e| e.to_string()))?;
    PiEatConfig::from_toml(&path, &text).map_err(|e| {
        HarnessError::Other(if options.set.is_empty() {
            e.to_string()
        } else {
            format!("{e} (with --set {})", options.set.join(", --set "))
        })
    })
}

fn frames_csv(output: &PiEatOutput) -> String {
    let mut text = String::from("frame,timestamp_ns,inliers,ge_klt_loss,depth_residuals,lost,relocalised,first_inliers,first_jump_m,first_jump_deg,keyframe,gaussians,gap_frames,edges,median_gradient,canny_high,depth_conditioning,edge_repeatability,translation_sigma_m,rotation_sigma_deg,evidence_sigma_px,evidence_edges,unobservable\n");
    for f in &output.frames {
        let _ = writeln!(
            text,
            "{},{},{},{:.6},{},{},{},{},{:.5},{:.3},{},{},{:.2},{},{},{:.1},{:.4},{:.3},{:.3e},{:.3e},{:.3e},{},{}",
            f.frame,
            f.timestamp_ns,
            f.inliers,
            f.ge_klt_loss,
            f.depth_residuals,
            u8::from(f.lost),
            u8::from(f.relocalised),
            f.first_inliers,
            f.first_jump_m,
            f.first_jump_deg,
            u8::from(f.keyframe),
            f.gaussians,
            f.gap_frames,
            f.edges,
            f.median_gradient,
            f.canny_high,
            f.depth_conditioning,
            f.edge_repeatability,
            f.translation_sigma_m,
            f.rotation_sigma_deg,
            f.evidence_sigma_px,
            f.evidence_edges,
            u8::from(f.unobservable)
        );
    }
    text
}

/// Writes what every system produces: `trajectory.tum`, `keyframes.tum`, `map.ply`,
/// `renders/NNNNNN.exr`.
pub fn write_common(dir: &Path, output: &SlamOutput) -> Result<()> {
    write_tum(&dir.join("trajectory.tum"), &output.trajectory)?;
    write_tum(&dir.join("keyframes.tum"), &output.keyframes)?;
    isotherm_slam::mapping::ply::write(&dir.join("map.ply"), &output.map).map_err(|e| HarnessError::Other(e.to_string()))?;
    write_renders(&dir.join("renders"), output)
}

/// Writes `output.renders` as `DIR/NNNNNN.exr`.
pub fn write_renders(renders: &Path, output: &SlamOutput) -> Result<()> {
    std::fs::create_dir_all(renders).map_err(|e| HarnessError::io(renders, e))?;
    for render in &output.renders {
        let image = &render.image;
        let exr = GrayImageF32 { width: image.width, height: image.height, data: image.data.clone() };
        let name = isotherm_sequence::layout::frame_file_name(render.frame_index, "exr");
        isotherm_sequence::image_io::write_exr(&renders.join(name), &exr)?;
    }
    Ok(())
}

/// Writes every output of a PI-EAT-SLAM run into `dir`.
pub fn write_outputs(dir: &Path, output: &PiEatOutput, config: &PiEatConfig) -> Result<()> {
    write_common(dir, &output.common)?;
    isotherm_sequence::atomic::write_file(&dir.join("frames.csv"), frames_csv(output).as_bytes())?;
    let timing = serde_json::to_string_pretty(&output.timing).map_err(|e| HarnessError::Other(e.to_string()))?;
    isotherm_sequence::atomic::write_file(&dir.join("timing.json"), timing.as_bytes())?;
    let modules = serde_json::to_string_pretty(&output.rendering_modules).map_err(|e| HarnessError::Other(e.to_string()))?;
    isotherm_sequence::atomic::write_file(&dir.join("rendering_modules.json"), modules.as_bytes())?;
    let used = toml::to_string(config).map_err(|e| HarnessError::Other(e.to_string()))?;
    isotherm_sequence::atomic::write_file(&dir.join("config.toml"), format!("# the configuration this run used\n{used}").as_bytes())?;
    Ok(())
}

/// Runs the chosen system and writes its outputs; returns what to print.
pub fn run(sequence_dir: &Path, out: &Path, options: &SlamOptions, progress: impl FnMut(usize, usize)) -> Result<RunSummary> {
    if options.system == SystemChoice::Trgs {
        return crate::trgs_cli::run(sequence_dir, out, options, progress);
    }
    let config = load_config(options)?;
    let sequence = open_input(sequence_dir, options)?;
    let staging = StagingDir::create(out, options.force)?;
    let output = pi_eat::run(&sequence, &config, progress).map_err(|e| HarnessError::Other(format!("{}: {e}", sequence_dir.display())))?;
    write_outputs(staging.path(), &output, &config)?;
    staging.commit()?;
    if let Some(path) = &options.trajectory {
        write_tum(path, &output.common.trajectory)?;
    }
    let t = &output.timing;
    Ok(RunSummary {
        frames: t.frames,
        keyframes: output.common.keyframes.len(),
        lost: output.frames.iter().filter(|f| f.lost).count(),
        gaussians: output.common.map.len(),
        fps: t.fps,
        tracking_ms: t.tracking_ms,
        mapping_ms: t.mapping_ms,
    })
}

/// A column of [`pi_eat::Timing`].
type Field<'a> = &'a dyn Fn(&pi_eat::Timing) -> f64;

/// `isotherm bench-slam`: runs the system `runs` times and prints a Markdown table of the
/// per-component milliseconds per frame (median over runs) and FPS, with every run's figure.
pub fn bench(sequence_dir: &Path, options: &SlamOptions, runs: usize) -> Result<String> {
    if options.system == SystemChoice::Trgs {
        return crate::trgs_cli::bench(sequence_dir, options, runs);
    }
    let config = load_config(options)?;
    let sequence = open_input(sequence_dir, options)?;
    let mut timings = Vec::new();
    for _ in 0..runs {
        let output =
            pi_eat::run(&sequence, &config, |_, _| {}).map_err(|e| HarnessError::Other(format!("{}: {e}", sequence_dir.display())))?;
        timings.push(output.timing);
    }
    let rows: [(&str, Field); 13] = [
        ("loading + undistortion (ms/frame)", &|t| t.load_ms),
        ("preprocessing: S-B, CLAHE, bilateral (ms/frame)", &|t| t.preprocessing_ms),
        ("tracking: renders, GE-KLT, pose solve (ms/frame)", &|t| t.tracking_ms),
        ("  renders of the map (ms/frame)", &|t| t.tracking_render_ms),
        ("  Canny, normals, pyramids of the renders (ms/frame)", &|t| t.tracking_features_ms),
        ("  KLT and Eqs. 6–9 (ms/frame)", &|t| t.tracking_matching_ms),
        ("  pose solve (ms/frame)", &|t| t.tracking_solve_ms),
        ("keyframing, densify, prune (ms/frame)", &|t| t.keyframing_ms),
        ("mapping thread busy (ms/frame, alongside)", &|t| t.mapping_ms),
        ("  of which edge-aware smoothing (ms/frame)", &|t| t.smoothing_ms),
        ("waiting for the mapper (ms/frame)", &|t| t.mapping_wait_ms),
        ("whole system (FPS)", &|t| t.fps),
        ("peak memory (MiB)", &|t| t.peak_memory_mib),
    ];
    let frames = timings.first().map_or(0, |t| t.frames);
    Ok(median_table(&format!("component ({frames} frames, median of {runs})"), &timings, &rows))
}

/// A labelled column of a per-run record.
pub type Row<'a, T> = (&'a str, &'a dyn Fn(&T) -> f64);

/// A Markdown table of each row's median over `runs` (one value per run) and every run's value.
pub fn median_table<T>(title: &str, runs: &[T], rows: &[Row<T>]) -> String {
    let mut out = format!("| {title} | median | runs |\n|---|---|---|\n");
    for (name, f) in rows {
        let mut v: Vec<f64> = runs.iter().map(f).collect();
        v.sort_by(f64::total_cmp);
        let all = v.iter().map(|x| format!("{x:.1}")).collect::<Vec<_>>().join(", ");
        let median = v.get(v.len() / 2).copied().unwrap_or(f64::NAN);
        let _ = writeln!(out, "| {name} | {median:.1} | {all} |");
    }
    out
}
