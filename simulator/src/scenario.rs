//! Scenario files (`scenarios/README.md`): what to simulate and how. Unknown keys are
//! rejected; every range error names the file, the dotted key and its line.

use crate::adc::AdcConfig;
use crate::camera::{CameraGeometryConfig, PinholeRadtan};
use crate::depth::DepthConfig;
use crate::error::{Result, SimError};
use crate::fpn::FpnConfig;
use crate::imu::ImuConfig;
use crate::microbolometer::MicrobolometerConfig;
use crate::noise::NoiseConfig;
use crate::nuc::{NucConfig, SensorTemperatureConfig};
use crate::radiometry::BandConfig;
use crate::render::RenderConfig;
use crate::scene::procedural::ProceduralRoomConfig;
use crate::trajectory::TrajectoryConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// `[scene]`: a file / built-in, or a procedural room.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneChoice {
    /// `builtin:office`, `builtin:courtyard` or a path relative to the scenario.
    pub file: Option<String>,
    /// A procedural room.
    pub procedural_room: Option<ProceduralRoomConfig>,
}

/// `[camera]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraConfig {
    /// Whether to simulate the thermal camera.
    #[serde(default = "yes")]
    pub enabled: bool,
    /// Frame rate, Hz.
    #[serde(default = "d_rate")]
    pub rate_hz: f64,
    /// Columns.
    #[serde(default = "d_width")]
    pub width: usize,
    /// Rows.
    #[serde(default = "d_height")]
    pub height: usize,
    /// Horizontal field of view, degrees.
    #[serde(default = "d_hfov")]
    pub hfov_deg: f64,
    /// Explicit fx, fy, cx, cy.
    #[serde(default)]
    pub intrinsics: Option<[f64; 4]>,
    /// k1, k2, p1, p2.
    #[serde(default = "d_distortion")]
    pub distortion: [f64; 4],
    /// Fraction of the frames that the driver drops, in [0, 1): they are simulated but not
    /// delivered (absent from `cam0/frames.csv`, the images, the ground truth at frame times
    /// and the bag; the others and their timestamps unchanged). See [`crate::dropouts`].
    #[serde(default)]
    pub drop_fraction: f64,
    /// Spectral band.
    #[serde(default)]
    pub band: BandConfig,
    /// Thermal response and readout.
    #[serde(default)]
    pub microbolometer: MicrobolometerConfig,
    /// Fixed-pattern noise.
    #[serde(default)]
    pub fpn: FpnConfig,
    /// Focal-plane temperature.
    #[serde(default)]
    pub sensor_temperature: SensorTemperatureConfig,
    /// Shutter correction.
    #[serde(default)]
    pub nuc: NucConfig,
    /// Temporal noise and defects.
    #[serde(default)]
    pub noise: NoiseConfig,
    /// Counts.
    #[serde(default)]
    pub adc: AdcConfig,
    /// Rendering.
    #[serde(default)]
    pub render: RenderConfig,
}

fn yes() -> bool {
    true
}
fn d_rate() -> f64 {
    30.0
}
fn d_width() -> usize {
    320
}
fn d_height() -> usize {
    256
}
fn d_hfov() -> f64 {
    50.0
}
fn d_distortion() -> [f64; 4] {
    CameraGeometryConfig::default().distortion
}

impl Default for CameraConfig {
    fn default() -> Self {
        toml::from_str("").unwrap_or_else(|_| unreachable!("all fields have defaults"))
    }
}

impl CameraConfig {
    /// The camera geometry.
    pub fn geometry(&self) -> CameraGeometryConfig {
        CameraGeometryConfig {
            width: self.width,
            height: self.height,
            hfov_deg: self.hfov_deg,
            intrinsics: self.intrinsics,
            distortion: self.distortion,
        }
    }
}

/// `[output]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Write ground-truth EXR images (radiance, signal, FPN, depth).
    #[serde(default = "yes")]
    pub ground_truth_images: bool,
    /// Write the ROS 2 bag.
    #[serde(default = "yes")]
    pub rosbag: bool,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self { ground_truth_images: true, rosbag: true }
    }
}

/// A scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// Seed of every random stream.
    #[serde(default)]
    pub seed: u64,
    /// Duration, s.
    pub duration_s: f64,
    /// Scene.
    #[serde(default)]
    pub scene: SceneChoice,
    /// Trajectory.
    pub trajectory: TrajectoryConfig,
    /// Thermal camera.
    #[serde(default)]
    pub camera: CameraConfig,
    /// Depth sensor.
    #[serde(default)]
    pub depth: DepthConfig,
    /// IMU.
    #[serde(default)]
    pub imu: ImuConfig,
    /// What to write.
    #[serde(default)]
    pub output: OutputConfig,
}

/// A scenario with where it came from.
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The scenario.
    pub scenario: Scenario,
    /// Its file.
    pub path: PathBuf,
    /// Directory for relative paths.
    pub base_dir: PathBuf,
    /// Source text (for locating keys).
    pub text: String,
}

impl LoadedScenario {
    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::io(path, e))?;
        Self::from_text(path, text)
    }

    /// Parses and validates scenario text that belongs to `path` (for relative paths and errors).
    pub fn from_text(path: &Path, text: String) -> Result<Self> {
        let scenario: Scenario = crate::config::parse_toml(path, &text)?;
        let base_dir = path.parent().map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        let loaded = Self { scenario, path: path.to_path_buf(), base_dir, text };
        loaded.scenario.validate().map_err(|e| loaded.locate(e))?;
        Ok(loaded)
    }

    /// Adds file and line to a configuration error.
    pub fn locate(&self, error: SimError) -> SimError {
        crate::config::locate(error, &self.path, &self.text)
    }

    /// The resolved scenario as a TOML table (defaults filled in).
    pub fn resolved(&self) -> toml::Table {
        toml::Table::try_from(&self.scenario).unwrap_or_default()
    }
}

impl Scenario {
    /// The true camera–IMU clock offset of the data, s: t_imu = t_cam + this (the IMU clock is
    /// the simulation time); 0 without an IMU. See [`ImuConfig::true_timeshift_s`].
    pub fn true_timeshift_s(&self) -> f64 {
        if self.imu.enabled {
            self.imu.true_timeshift_s()
        } else {
            0.0
        }
    }

    /// Checks every range that a struct type cannot.
    pub fn validate(&self) -> Result<()> {
        if !(self.duration_s > 0.0 && self.duration_s <= 86_400.0) {
            return Err(SimError::config("duration_s", format!("must be in (0, 86400] s, found {}", self.duration_s)));
        }
        let choices = usize::from(self.scene.file.is_some()) + usize::from(self.scene.procedural_room.is_some());
        if choices != 1 && self.camera.enabled {
            return Err(SimError::config("scene", "give exactly one of scene.file or [scene.procedural_room]"));
        }
        let c = &self.camera;
        if c.enabled {
            let camera = PinholeRadtan::from_config(&c.geometry())?;
            if !(c.rate_hz > 0.0 && c.rate_hz <= 1000.0) {
                return Err(SimError::config("camera.rate_hz", format!("must be in (0, 1000] Hz, found {}", c.rate_hz)));
            }
            if !(c.drop_fraction >= 0.0 && c.drop_fraction < 1.0) {
                return Err(SimError::config("camera.drop_fraction", format!("must be in [0, 1), found {}", c.drop_fraction)));
            }
            c.microbolometer.validate()?;
            let m = &c.microbolometer;
            let readout_s = camera.height as f64 * m.line_time_s + camera.width as f64 * m.pixel_time_s;
            if readout_s > 1.0 / c.rate_hz {
                return Err(SimError::config(
                    "camera.microbolometer.line_time_s",
                    format!(
                        "frame period {:.6} s is shorter than the readout {readout_s:.6} s (height × line_time_s + width × pixel_time_s)",
                        1.0 / c.rate_hz
                    ),
                ));
            }
            let [lo, hi] = c.band.band_um;
            if c.band.response.is_empty() && !(lo > 0.5 && hi > lo && hi < 100.0) {
                return Err(SimError::config("camera.band.band_um", "need 0.5 < lower < upper < 100 µm"));
            }
            if !c.band.response.is_empty()
                && (c.band.response.len() < 2
                    || c.band.response.windows(2).any(|w| !(w[1][0] > w[0][0]))
                    || c.band.response.iter().any(|p| p[0] <= 0.5 || p[1] < 0.0))
            {
                return Err(SimError::config(
                    "camera.band.response",
                    "need >= 2 [µm, response] pairs with increasing wavelengths > 0.5 µm and response >= 0",
                ));
            }
            let r = &c.render;
            if !(1..=8).contains(&r.subpixel_grid) || r.hemisphere_samples == 0 || r.max_bounces > 8 {
                return Err(SimError::config(
                    "camera.render.subpixel_grid",
                    "need subpixel_grid in 1..=8, hemisphere_samples >= 1, max_bounces <= 8",
                ));
            }
            if r.backend == crate::render::RenderBackend::Wgpu && r.reflection == crate::render::ReflectionMode::Hemisphere {
                return Err(SimError::config(
                    "camera.render.backend",
                    "the wgpu backend renders reflection = \"environment\" only (hemisphere sampling runs on the CPU backend)",
                ));
            }
            let f = &c.fpn;
            if [f.column_counts_per_k, f.shading_counts_per_k, f.pixel_counts_per_k, f.global_counts_per_k].iter().any(|v| !v.is_finite()) {
                return Err(SimError::config("camera.fpn", "FPN amplitudes must be finite"));
            }
            let s = &c.sensor_temperature;
            if !(s.warmup_k.is_finite() && s.random_walk_k_per_sqrt_s.is_finite()) {
                return Err(SimError::config("camera.sensor_temperature.warmup_k", "must be finite"));
            }
            if !(c.fpn.gain_sigma >= 0.0 && c.fpn.residual_counts >= 0.0) {
                return Err(SimError::config("camera.fpn.gain_sigma", "must be >= 0"));
            }
        }
        if self.depth.enabled {
            self.depth.validate()?;
        }
        if self.imu.enabled {
            self.imu.validate()?;
        }
        Ok(())
    }
}
