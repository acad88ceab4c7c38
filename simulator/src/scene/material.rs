//! Thermal materials: a surface temperature field T(point_in_object, t) — constant, linear
//! gradient, procedural value noise (fBm) or a 16-bit temperature texture projected on the
//! object's local xy plane — plus an optional first-order heating term
//! ΔT·(1 − exp(−(t − t_on)/τ_heat)); an emissivity with optional grazing fall-off
//! ε(θ) = ε₀·(1 − (1 − cos θ)^n); and a diffuse or specular reflection kind.

use crate::error::{Result, SimError};
use crate::rng::{RandomStream, Stream};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// How a surface reflects its surroundings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reflection {
    /// Lambertian.
    #[default]
    Diffuse,
    /// Mirror.
    Specular,
}

/// Kinds of temperature field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TemperatureKind {
    /// `value_k` everywhere.
    #[default]
    Constant,
    /// `value_k + gradient_k_per_m · point_in_object`.
    Gradient,
    /// `value_k + amplitude_k · fbm(point_in_object / scale_m)`.
    Noise,
    /// A 16-bit PNG mapped linearly to [min_k, max_k] over `size_m` of the local xy plane.
    Texture,
}

/// `material.temperature`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TemperatureConfig {
    /// Field kind.
    #[serde(default)]
    pub kind: TemperatureKind,
    /// Base temperature, K (constant, gradient, noise).
    #[serde(default)]
    pub value_k: f64,
    /// Gradient, K/m in object coordinates.
    #[serde(default)]
    pub gradient_k_per_m: [f64; 3],
    /// Noise amplitude, K.
    #[serde(default)]
    pub amplitude_k: f64,
    /// Noise feature size, m.
    #[serde(default = "default_noise_scale")]
    pub scale_m: f64,
    /// Noise octaves.
    #[serde(default = "default_octaves")]
    pub octaves: u32,
    /// Noise seed (mixed with the scenario seed).
    #[serde(default)]
    pub seed: u64,
    /// Texture file (relative to the scene file).
    #[serde(default)]
    pub path: Option<PathBuf>,
    /// Texture temperature at 0, K.
    #[serde(default)]
    pub min_k: f64,
    /// Texture temperature at 65535, K.
    #[serde(default)]
    pub max_k: f64,
    /// Texture extent on the local xy plane, m.
    #[serde(default = "default_texture_size")]
    pub size_m: [f64; 2],
}

fn default_noise_scale() -> f64 {
    0.5
}
fn default_octaves() -> u32 {
    3
}
fn default_texture_size() -> [f64; 2] {
    [1.0, 1.0]
}

/// `material.heating`: a heater switched on at `start_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeatingConfig {
    /// Switch-on time, s.
    #[serde(default)]
    pub start_s: f64,
    /// Final temperature rise, K.
    pub delta_k: f64,
    /// Time constant, s.
    pub time_constant_s: f64,
}

/// `object.material`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    /// Normal emissivity in [0, 1].
    #[serde(default = "default_emissivity")]
    pub emissivity: f64,
    /// Grazing fall-off exponent n (0 = none).
    #[serde(default)]
    pub grazing_exponent: f64,
    /// Diffuse or specular.
    #[serde(default)]
    pub reflection: Reflection,
    /// Temperature field.
    pub temperature: TemperatureConfig,
    /// Optional heating.
    #[serde(default)]
    pub heating: Option<HeatingConfig>,
}

fn default_emissivity() -> f64 {
    0.95
}

struct Texture {
    width: usize,
    height: usize,
    kelvin: Vec<f32>,
}

/// A material ready to evaluate.
pub struct Material {
    config: MaterialConfig,
    /// One noise stream per fBm octave (precomputed: this is on the shading hot path).
    octave_streams: Vec<RandomStream>,
    texture: Option<Texture>,
}

impl Material {
    /// Validates and loads a material; `key` prefixes error keys, `base_dir` resolves texture paths.
    pub fn new(config: &MaterialConfig, key: &str, base_dir: &Path, seed: u64) -> Result<Self> {
        if !(0.0..=1.0).contains(&config.emissivity) {
            return Err(SimError::config(format!("{key}.emissivity"), format!("must be in [0, 1], found {}", config.emissivity)));
        }
        if !(config.grazing_exponent >= 0.0) {
            return Err(SimError::config(format!("{key}.grazing_exponent"), "must be >= 0"));
        }
        let t = &config.temperature;
        let tkey = format!("{key}.temperature");
        if t.gradient_k_per_m.iter().chain([&t.amplitude_k]).any(|v| !v.is_finite()) {
            return Err(SimError::config(format!("{tkey}.gradient_k_per_m"), "gradient and noise amplitude must be finite"));
        }
        let mut texture = None;
        match t.kind {
            TemperatureKind::Constant | TemperatureKind::Gradient | TemperatureKind::Noise => {
                if !(t.value_k > 0.0 && t.value_k < 5000.0) {
                    return Err(SimError::config(format!("{tkey}.value_k"), format!("must be in (0, 5000) K, found {}", t.value_k)));
                }
                if t.kind == TemperatureKind::Noise && !(t.scale_m > 0.0) {
                    return Err(SimError::config(format!("{tkey}.scale_m"), "must be positive"));
                }
            }
            TemperatureKind::Texture => {
                let Some(rel) = &t.path else {
                    return Err(SimError::config(format!("{tkey}.path"), "a texture needs a path"));
                };
                if !(t.min_k > 0.0 && t.max_k >= t.min_k && t.size_m[0] > 0.0 && t.size_m[1] > 0.0) {
                    return Err(SimError::config(format!("{tkey}.min_k"), "need 0 < min_k <= max_k and a positive size_m"));
                }
                let path = base_dir.join(rel);
                if !path.exists() {
                    return Err(SimError::config(format!("{tkey}.path"), format!("texture file not found: {}", path.display())));
                }
                let image = isotherm_sequence::image_io::read_png16(&path)?;
                let kelvin = image.data.iter().map(|&v| (t.min_k + (t.max_k - t.min_k) * f64::from(v) / 65535.0) as f32).collect();
                texture = Some(Texture { width: image.width, height: image.height, kelvin });
            }
        }
        if let Some(h) = &config.heating {
            if !(h.time_constant_s > 0.0 && h.delta_k.is_finite()) {
                return Err(SimError::config(format!("{key}.heating.time_constant_s"), "must be positive"));
            }
        }
        let noise = RandomStream::new(seed, Stream::SurfaceNoise).substream(t.seed);
        let octave_streams = (0..t.octaves.max(1)).map(|o| noise.substream(u64::from(o))).collect();
        Ok(Self { config: config.clone(), octave_streams, texture })
    }

    /// The configuration it was built from.
    pub(crate) fn config(&self) -> &MaterialConfig {
        &self.config
    }

    /// The fBm octaves' stream keys.
    pub(crate) fn octave_keys(&self) -> impl Iterator<Item = u64> + '_ {
        self.octave_streams.iter().map(|s| s.key())
    }

    /// The temperature texture (width, height, kelvin row-major), if any.
    pub(crate) fn texture(&self) -> Option<(usize, usize, &[f32])> {
        self.texture.as_ref().map(|t| (t.width, t.height, t.kelvin.as_slice()))
    }

    /// Reflection kind.
    pub fn reflection(&self) -> Reflection {
        self.config.reflection
    }

    /// Emissivity at incidence cosine `cos_theta`.
    #[inline]
    pub fn emissivity(&self, cos_theta: f64) -> f64 {
        let e = self.config.emissivity;
        if self.config.grazing_exponent > 0.0 {
            e * (1.0 - (1.0 - cos_theta.clamp(0.0, 1.0)).powf(self.config.grazing_exponent))
        } else {
            e
        }
    }

    /// Surface temperature at a point (object frame) and time.
    pub fn temperature_k(&self, point_in_object: &Vector3<f64>, t_s: f64) -> f64 {
        let c = &self.config.temperature;
        let base = match c.kind {
            TemperatureKind::Constant => c.value_k,
            TemperatureKind::Gradient => c.value_k + Vector3::from(c.gradient_k_per_m).dot(point_in_object),
            TemperatureKind::Noise => c.value_k + c.amplitude_k * self.fbm(&(point_in_object / c.scale_m)),
            TemperatureKind::Texture => self.texture_k(point_in_object),
        };
        let heating = match &self.config.heating {
            Some(h) if t_s > h.start_s => h.delta_k * (1.0 - (-(t_s - h.start_s) / h.time_constant_s).exp()),
            _ => 0.0,
        };
        base + heating
    }

    fn texture_k(&self, p: &Vector3<f64>) -> f64 {
        let Some(tex) = &self.texture else { return self.config.temperature.min_k };
        let size = self.config.temperature.size_m;
        let u = ((p.x / size[0] + 0.5) * tex.width as f64 - 0.5).clamp(0.0, (tex.width - 1) as f64);
        let v = ((0.5 - p.y / size[1]) * tex.height as f64 - 0.5).clamp(0.0, (tex.height - 1) as f64);
        let (x0, y0) = (u.floor() as usize, v.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(tex.width - 1), (y0 + 1).min(tex.height - 1));
        let (fx, fy) = (u - x0 as f64, v - y0 as f64);
        let at = |x: usize, y: usize| f64::from(tex.kelvin[y * tex.width + x]);
        (at(x0, y0) * (1.0 - fx) + at(x1, y0) * fx) * (1.0 - fy) + (at(x0, y1) * (1.0 - fx) + at(x1, y1) * fx) * fy
    }

    /// Fractal value noise in about [-1, 1].
    fn fbm(&self, p: &Vector3<f64>) -> f64 {
        let (mut sum, mut amp, mut freq, mut norm) = (0.0, 1.0, 1.0, 0.0);
        for &stream in &self.octave_streams {
            sum += amp * value_noise(&(p * freq), stream);
            norm += amp;
            amp *= 0.5;
            freq *= 2.0;
        }
        sum / norm
    }
}

/// ⌊x⌋ without the libm call `f64::floor` makes on the x86-64 baseline (no SSE4.1 rounding
/// instruction; it was 1.3 % of a CPU frame): exact for |x| < 2⁶³, the lattice's range.
#[inline]
fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// Trilinearly interpolated lattice noise in [-1, 1] with smoothstep weights.
fn value_noise(p: &Vector3<f64>, stream: RandomStream) -> f64 {
    let cell = p.map(floor);
    let f = p - cell;
    let smooth = f.map(|x| x * x * (3.0 - 2.0 * x));
    let lattice = |dx: i64, dy: i64, dz: i64| {
        let (x, y, z) = (cell.x as i64 + dx, cell.y as i64 + dy, cell.z as i64 + dz);
        let key = (x as u64).wrapping_mul(0x9E37_79B1)
            ^ (y as u64).wrapping_mul(0x85EB_CA77_C2B2_AE63)
            ^ (z as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        2.0 * stream.uniform_fast(key) - 1.0
    };
    let lerp = |a: f64, b: f64, t: f64| a + (b - a) * t;
    let x00 = lerp(lattice(0, 0, 0), lattice(1, 0, 0), smooth.x);
    let x10 = lerp(lattice(0, 1, 0), lattice(1, 1, 0), smooth.x);
    let x01 = lerp(lattice(0, 0, 1), lattice(1, 0, 1), smooth.x);
    let x11 = lerp(lattice(0, 1, 1), lattice(1, 1, 1), smooth.x);
    lerp(lerp(x00, x10, smooth.y), lerp(x01, x11, smooth.y), smooth.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lattice_floor_is_f64_floor() {
        let stream = RandomStream::new(5, crate::rng::Stream::Hemisphere);
        let edges = [0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 1e-300, -1e-300, 4503599627370495.5, -4503599627370495.5, 1e15, -1e15];
        let draws = (0..10_000u64).map(|i| (stream.uniform(i) - 0.5) * 10f64.powi((i % 12) as i32));
        for x in edges.into_iter().chain(draws) {
            assert_eq!(floor(x), x.floor(), "{x}");
        }
    }

    fn material(temperature: TemperatureConfig, dir: &Path) -> Result<Material> {
        let config = MaterialConfig { emissivity: 0.9, grazing_exponent: 0.0, reflection: Reflection::Diffuse, temperature, heating: None };
        Material::new(&config, "object[0].material", dir, 1)
    }

    #[test]
    fn texture_maps_counts_linearly_onto_the_local_plane() {
        let dir = std::env::temp_dir().join(format!("isotherm-texture-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // 2×1 texture: left texel 0 (min_k), right texel 65535 (max_k).
        let image = isotherm_sequence::GrayImageU16 { width: 2, height: 1, data: vec![0, 65535] };
        isotherm_sequence::image_io::write_png16(&dir.join("t.png"), &image).unwrap();
        let t = TemperatureConfig {
            kind: TemperatureKind::Texture,
            path: Some("t.png".into()),
            min_k: 290.0,
            max_k: 310.0,
            size_m: [2.0, 1.0],
            ..toml::from_str("").unwrap()
        };
        let m = material(t.clone(), &dir).unwrap();
        // Texel centres sit at x = -0.5 and x = +0.5; halfway between is the mean.
        assert!((m.temperature_k(&Vector3::new(-0.5, 0.0, 0.0), 0.0) - 290.0).abs() < 1e-4);
        assert!((m.temperature_k(&Vector3::new(0.5, 0.0, 0.0), 0.0) - 310.0).abs() < 1e-4);
        assert!((m.temperature_k(&Vector3::new(0.0, 0.0, 0.0), 0.0) - 300.0).abs() < 1e-4);
        let missing = TemperatureConfig { path: Some("missing.png".into()), ..t };
        assert!(material(missing, &dir).err().unwrap().to_string().contains("not found"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn heating_follows_a_first_order_rise_and_grazing_emissivity_falls_off() {
        let mut config = MaterialConfig {
            emissivity: 0.9,
            grazing_exponent: 2.0,
            reflection: Reflection::Diffuse,
            temperature: TemperatureConfig { value_k: 300.0, ..toml::from_str("").unwrap() },
            heating: Some(HeatingConfig { start_s: 1.0, delta_k: 10.0, time_constant_s: 2.0 }),
        };
        let m = Material::new(&config, "m", Path::new("."), 0).unwrap();
        let p = Vector3::zeros();
        assert_eq!(m.temperature_k(&p, 0.5), 300.0);
        assert!((m.temperature_k(&p, 3.0) - (300.0 + 10.0 * (1.0 - (-1.0f64).exp()))).abs() < 1e-12);
        assert!((m.emissivity(1.0) - 0.9).abs() < 1e-12);
        assert!((m.emissivity(0.5) - 0.9 * 0.75).abs() < 1e-12);
        assert_eq!(m.emissivity(0.0), 0.0);
        config.emissivity = 1.2;
        assert!(Material::new(&config, "m", Path::new("."), 0).err().unwrap().to_string().contains("m.emissivity"));
    }
}
