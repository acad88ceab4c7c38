//! PI-EAT-SLAM's configuration (`isotherm slam --config FILE`, `[slam] set = [...]` in a
//! scenario): one struct per stage with the paper's defaults, the ablation switches of its
//! Table V, and the range checks that name the key a bad value breaks.

use super::evidence::EvidenceParams;
use super::keyframes::KeyframeParams;
use super::photometric::PhotometricParams;
use super::tracking::TrackingParams;
use crate::frontend::ge_klt::GeKltParams;
use crate::frontend::preprocess::{PreprocessParams, Rescaling};
use crate::mapping::map_state::MappingParams;
use crate::raster::Backend;
use crate::{Result, SlamError};
use serde::{Deserialize, Serialize};

/// The paper's ablation switches (all on = the full system).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ablation {
    /// Stefan–Boltzmann rescaling (off: min–max of the counts).
    pub sb_rescaling: bool,
    /// GE-KLT tracking (off: photometric tracking).
    pub ge_klt: bool,
    /// Edge-aware smoothness in mapping.
    pub edge_smoothing: bool,
    /// The rendering modules of §IV.D (which ones: `mapping.rendering`). Off by default: on
    /// the desk scenarios they were measured not to help (`BENCHMARKS.md`).
    pub rendering_modules: bool,
    /// Read the camera's 8-bit AGC stream (`cam0/agc`, `[camera.adc] agc` in the scenario)
    /// instead of the radiometric counts, min–max rescaled: the ordinary 8-bit camera output
    /// that Table V's "w/o S-B" row stands for (S-B rescaling needs radiometric counts).
    pub agc_input: bool,
}

impl Default for Ablation {
    fn default() -> Self {
        Self { sb_rescaling: true, ge_klt: true, edge_smoothing: true, rendering_modules: false, agc_input: false }
    }
}

/// One ablation switch of the paper's Table V, as a configuration override of the full system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AblationSwitch {
    /// Short name (file-safe), e.g. `no-ge-klt`.
    pub name: &'static str,
    /// Row label as in the paper, e.g. `w/o GE-KLT`.
    pub label: &'static str,
    /// The `--set` override that turns the switch, e.g. `ablation.ge_klt=false`.
    pub set: &'static str,
}

/// The ablation switches, in the order of the paper's Table V (the rendering modules are off in
/// the full system, see [`Ablation::rendering_modules`], so their switch turns them on).
pub const ABLATION_SWITCHES: [AblationSwitch; 5] = [
    AblationSwitch { name: "no-sb-rescaling", label: "w/o S-B rescaling", set: "ablation.sb_rescaling=false" },
    AblationSwitch { name: "agc-8bit-input", label: "w/o S-B, 8-bit AGC input", set: "ablation.agc_input=true" },
    AblationSwitch { name: "no-ge-klt", label: "w/o GE-KLT (photometric)", set: "ablation.ge_klt=false" },
    AblationSwitch { name: "no-edge-smoothing", label: "w/o e-smoothing", set: "ablation.edge_smoothing=false" },
    AblationSwitch { name: "with-rendering-modules", label: "with ATF + TCM", set: "ablation.rendering_modules=true" },
];

/// What is written besides the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputParams {
    /// Render the final map at every n-th frame that is not a keyframe (0: none).
    pub render_every: usize,
}

impl Default for OutputParams {
    fn default() -> Self {
        Self { render_every: 15 }
    }
}

/// The whole configuration (`isotherm slam --config FILE`; every key optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct PiEatConfig {
    /// Seed of mapping's random keyframe choice.
    pub seed: u64,
    /// Process only the first n frames of the sequence (0: all).
    pub max_frames: usize,
    /// §IV.A.
    pub preprocess: PreprocessParams,
    /// §IV.B matching.
    pub ge_klt: GeKltParams,
    /// §IV.B pose solve.
    pub tracking: TrackingParams,
    /// The check that loses frames whose motion no scene edge constrains (not in the paper).
    pub evidence: EvidenceParams,
    /// The photometric tracking of the ablation.
    pub photometric: PhotometricParams,
    /// §IV.C.
    pub keyframes: KeyframeParams,
    /// §IV.E.
    pub mapping: MappingParams,
    /// Switches.
    pub ablation: Ablation,
    /// Outputs.
    pub output: OutputParams,
    /// The rasterizer every render goes through (`backend = "cpu"`).
    pub backend: Backend,
}

impl PiEatConfig {
    /// Parses a TOML configuration; errors name the file, line and key.
    pub fn from_toml(path: &std::path::Path, text: &str) -> Result<Self> {
        let config: Self = toml::from_str(text).map_err(|e| {
            let line = isotherm_sequence::toml_text::error_line(text, &e);
            SlamError::Format {
                path: path.to_path_buf(),
                message: format!("{}{}", line.map(|l| format!("line {l}: ")).unwrap_or_default(), e.message()),
            }
        })?;
        config.validate().map_err(|message| SlamError::Format { path: path.to_path_buf(), message })?;
        Ok(config)
    }

    /// Range checks of the keys a bad value would break.
    pub fn validate(&self) -> std::result::Result<(), String> {
        let positive =
            |key: &str, v: f64| if v > 0.0 && v.is_finite() { Ok(()) } else { Err(format!("{key} must be positive, found {v}")) };
        positive("ge_klt.tau_dist_px", f64::from(self.ge_klt.tau_dist_px))?;
        positive("ge_klt.tau_angle_deg", f64::from(self.ge_klt.tau_angle_deg))?;
        positive("ge_klt.max_points", self.ge_klt.max_points as f64)?;
        if self.ge_klt.klt.window_px < 3 || self.ge_klt.klt.window_px.is_multiple_of(2) {
            return Err(format!("ge_klt.klt.window_px must be odd and at least 3, found {}", self.ge_klt.klt.window_px));
        }
        positive("keyframes.window", self.keyframes.window as f64)?;
        positive("mapping.init_stride", self.mapping.init_stride as f64)?;
        positive("tracking.depth_stride", self.tracking.depth_stride as f64)?;
        positive("evidence.repeat_tolerance_px", self.evidence.repeat_tolerance_px)?;
        let e = &self.evidence;
        if e.max_sigma_px > 0.0 && !(e.resume_sigma_px > 0.0 && e.resume_sigma_px <= e.max_sigma_px) {
            return Err(format!(
                "evidence.resume_sigma_px must be positive and at most evidence.max_sigma_px ({}), found {}",
                e.max_sigma_px, e.resume_sigma_px
            ));
        }
        if !(0.0..1.0).contains(&e.depth_min_fraction) {
            return Err(format!("evidence.depth_min_fraction must be in [0, 1), found {}", e.depth_min_fraction));
        }
        let r = &self.mapping.rendering;
        if !(-0.25..=0.25).contains(&r.min_conduction) || !(-0.25..=0.25).contains(&r.max_conduction) || r.min_conduction > r.max_conduction
        {
            return Err(format!(
                "mapping.rendering.min_conduction and max_conduction must satisfy -0.25 <= min <= max <= 0.25 (explicit conduction is unstable beyond), found {} and {}",
                r.min_conduction, r.max_conduction
            ));
        }
        if r.tcm_steps > 16 {
            return Err(format!("mapping.rendering.tcm_steps must be at most 16, found {}", r.tcm_steps));
        }
        if !(0.0..1.0).contains(&self.mapping.init_opacity) || self.mapping.init_opacity <= 0.0 {
            return Err(format!("mapping.init_opacity must be in (0, 1), found {}", self.mapping.init_opacity));
        }
        for (key, v) in [
            ("tracking.lambda_ge_klt", self.tracking.lambda_ge_klt),
            ("tracking.lambda_geo", self.tracking.lambda_geo),
            ("mapping.lambda_pho", self.mapping.lambda_pho),
            ("mapping.lambda_smooth", self.mapping.lambda_smooth),
            ("mapping.lambda_depth", self.mapping.lambda_depth),
            ("mapping.lambda_iso", self.mapping.lambda_iso),
            ("mapping.rendering.extinction_rate", r.extinction_rate),
            ("mapping.rendering.conduction_rate", r.conduction_rate),
            ("evidence.max_sigma_px", self.evidence.max_sigma_px),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("{key} must be non-negative, found {v}"));
            }
        }
        Ok(())
    }

    /// The configuration with the ablation switches applied.
    pub fn effective(&self) -> Self {
        let mut c = self.clone();
        if !c.ablation.sb_rescaling || c.ablation.agc_input {
            c.preprocess.rescaling = Rescaling::MinMaxCounts;
        }
        if !c.ablation.edge_smoothing {
            c.mapping.lambda_smooth = 0.0;
        }
        if !c.ablation.rendering_modules {
            c.mapping.rendering.atf = false;
            c.mapping.rendering.tcm = false;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_ablation_switch_turns_exactly_its_own_switch() {
        let full = Ablation::default();
        for switch in ABLATION_SWITCHES {
            let (key, value) = switch.set.split_once('=').unwrap();
            let field = key.strip_prefix("ablation.").unwrap();
            let config = PiEatConfig::from_toml(std::path::Path::new("t.toml"), &format!("[ablation]\n{field} = {value}\n")).unwrap();
            let a = config.ablation;
            let changed = [
                a.sb_rescaling != full.sb_rescaling,
                a.ge_klt != full.ge_klt,
                a.edge_smoothing != full.edge_smoothing,
                a.rendering_modules != full.rendering_modules,
                a.agc_input != full.agc_input,
            ];
            assert_eq!(changed.iter().filter(|c| **c).count(), 1, "{}", switch.name);
        }
    }
}
