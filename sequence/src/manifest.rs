//! `manifest.toml`: what produced a sequence and what it holds. Written last, so a directory
//! with a manifest is complete.

use crate::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The tool that wrote the sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Generator {
    /// Program name.
    pub name: String,
    /// Program version.
    pub version: String,
    /// Git commit of the program ("unknown" outside a checkout).
    pub git_hash: String,
}

/// How many of each item the sequence holds.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Counts {
    /// Thermal frames.
    pub frames: usize,
    /// Frames frozen by a shutter correction.
    pub nuc_frames: usize,
    /// Shutter-correction events.
    pub nuc_events: usize,
    /// Depth frames.
    pub depth_frames: usize,
    /// IMU samples.
    pub imu_samples: usize,
}

/// The manifest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// On-disk format version ([`crate::layout::FORMAT_VERSION`]).
    pub format_version: u32,
    /// The program that wrote it.
    pub generator: Generator,
    /// Wall-clock creation time (UTC, RFC 3339); the only non-deterministic field.
    #[serde(default)]
    pub created_utc: String,
    /// Random seed.
    pub seed: u64,
    /// Duration of the sequence, s.
    pub duration_s: f64,
    /// Sensors present (`cam0`, `depth0`, `imu0`).
    pub sensors: Vec<String>,
    /// Item counts.
    pub counts: Counts,
    /// Whether ground-truth images were written.
    pub ground_truth_images: bool,
    /// Whether the ROS 2 bag was written.
    pub rosbag: bool,
    /// The fully resolved scenario that produced the sequence.
    pub scenario: toml::Table,
}

impl Manifest {
    /// Writes the manifest.
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = toml::to_string(self).map_err(|e| Error::parse(path, 0, e.to_string()))?;
        crate::atomic::write_file(path, text.as_bytes())
    }

    /// Reads the manifest.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        toml::from_str(&text).map_err(|e| {
            let line = crate::toml_text::error_line(&text, &e).unwrap_or(0);
            Error::parse(path, line, e.message().to_owned())
        })
    }
}
