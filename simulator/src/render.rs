//! Thermal radiance along camera rays (W·m⁻²·sr⁻¹) and exact depth.
//!
//! At the nearest surface: L = ε(θ)·L(T_surface) + (1 − ε(θ))·L_reflected, where specular
//! surfaces trace a mirror ray and diffuse ones use either the reflected ambient temperature
//! (`environment` mode) or a cosine-weighted hemisphere estimate (`hemisphere` mode: N samples
//! at the first diffuse bounce, one per deeper bounce). When the bounce budget is spent the
//! reflected term is L(T_reflected). Misses see the sky/ground background. Every segment is
//! attenuated by the atmosphere: L ← τ·L + (1 − τ)·L(T_air), τ = exp(−β·d).

use crate::radiometry::BandRadiance;
use crate::rng::{RandomStream, Stream};
use crate::scene::material::Reflection;
use crate::scene::Scene;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// How diffuse surfaces reflect.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReflectionMode {
    /// Reflect the ambient reflected temperature (fast; the thermography convention).
    #[default]
    Environment,
    /// Sample the hemisphere with cosine-weighted rays.
    Hemisphere,
}

/// Where the camera's rays are cast and the microbolometer integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RenderBackend {
    /// Rayon over the CPU's cores, in f64 (the reference).
    #[default]
    Cpu,
    /// A wgpu compute device (Vulkan), in f32 ([`crate::gpu`]): environment reflections only.
    Wgpu,
}

/// `[camera.render]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderConfig {
    /// Diffuse reflection model.
    #[serde(default)]
    pub reflection: ReflectionMode,
    /// Hemisphere samples at the first diffuse bounce.
    #[serde(default = "default_hemisphere_samples")]
    pub hemisphere_samples: usize,
    /// Reflection events traced before falling back to the ambient.
    #[serde(default = "default_bounces")]
    pub max_bounces: usize,
    /// Side of the stratified sub-pixel grid (samples per pixel = grid²).
    #[serde(default = "one")]
    pub subpixel_grid: usize,
    /// CPU (default) or wgpu.
    #[serde(default)]
    pub backend: RenderBackend,
}

fn default_hemisphere_samples() -> usize {
    16
}
fn default_bounces() -> usize {
    2
}
fn one() -> usize {
    1
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            reflection: ReflectionMode::Environment,
            hemisphere_samples: default_hemisphere_samples(),
            max_bounces: default_bounces(),
            subpixel_grid: 1,
            backend: RenderBackend::Cpu,
        }
    }
}

/// A primary-ray result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrimaryHit {
    /// Observed radiance.
    pub radiance: f64,
    /// Distance to the first surface (∞ on a miss).
    pub distance_m: f64,
    /// |cos| of the incidence angle at the first surface.
    pub cos_incidence: f64,
    /// Identifies the surfaces along the path (primary object and mirror bounces; 0 = sky).
    /// Radiance is smooth in time while it stays the same and may jump when it changes, which
    /// the microbolometer integration uses to locate edge crossings.
    pub surface: u64,
}

fn surface_key(object: u32, reflected: u64) -> u64 {
    (u64::from(object) + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ reflected.rotate_left(17)
}

/// Shades rays in a scene.
pub struct Renderer<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// Band radiance table.
    pub band: &'a BandRadiance,
    /// Settings.
    pub config: RenderConfig,
    stream: RandomStream,
    reflected_ambient: f64,
    air: f64,
}

const RAY_EPSILON_M: f64 = 1e-6;

fn orthonormal_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let t = n.cross(&helper).normalize();
    (t, n.cross(&t))
}

impl<'a> Renderer<'a> {
    /// A renderer; `seed` keys the hemisphere sampling.
    pub fn new(scene: &'a Scene, band: &'a BandRadiance, config: RenderConfig, seed: u64) -> Self {
        let reflected_ambient = band.radiance(scene.environment.reflected_k());
        let air = band.radiance(scene.environment.air_temperature_k);
        Self { scene, band, config, stream: RandomStream::new(seed, Stream::Hemisphere), reflected_ambient, air }
    }

    /// Radiance along a primary ray at time `t_s`; `key` decorrelates hemisphere samples.
    pub fn primary(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, t_s: f64, key: u64) -> PrimaryHit {
        self.trace(origin, dir, t_s, self.config.max_bounces, key, true)
    }

    /// The nearest surface along a ray at time `t_s`: its distance, m (∞ on a miss), and
    /// |cos| of the incidence angle (0 on a miss) — [`Renderer::primary`]'s `distance_m` and
    /// `cos_incidence` without the shading and its reflected rays.
    pub fn first_surface(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, t_s: f64) -> (f64, f64) {
        match self.scene.intersect(origin, dir, RAY_EPSILON_M, t_s) {
            Some(hit) => (hit.t, (-dir.dot(&hit.normal)).clamp(0.0, 1.0)),
            None => (f64::INFINITY, 0.0),
        }
    }

    fn background(&self, dir: &Vector3<f64>) -> f64 {
        self.band.radiance(self.scene.environment.background_k(dir))
    }

    fn trace(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, t_s: f64, bounces: usize, key: u64, first_diffuse: bool) -> PrimaryHit {
        let Some(hit) = self.scene.intersect(origin, dir, RAY_EPSILON_M, t_s) else {
            return PrimaryHit { radiance: self.background(dir), distance_m: f64::INFINITY, cos_incidence: 0.0, surface: 0 };
        };
        let object = &self.scene.objects[hit.object as usize];
        let point = origin + dir * hit.t;
        let point_in_object = object.object_from_world_at(t_s).transform_point(&point.into()).coords;
        let temperature_k = object.material.temperature_k(&point_in_object, t_s);
        let cos_incidence = (-dir.dot(&hit.normal)).clamp(0.0, 1.0);
        let emissivity = object.material.emissivity(cos_incidence);
        let emitted = emissivity * self.band.radiance(temperature_k);
        let mut reflected_surface = 0;
        let reflected = if emissivity >= 1.0 {
            0.0
        } else if bounces == 0 {
            self.reflected_ambient
        } else {
            let start = point + hit.normal * RAY_EPSILON_M;
            match object.material.reflection() {
                Reflection::Specular => {
                    let mirror = dir - hit.normal * (2.0 * dir.dot(&hit.normal));
                    let bounce = self.trace(&start, &mirror, t_s, bounces - 1, key.wrapping_mul(31).wrapping_add(1), first_diffuse);
                    reflected_surface = bounce.surface;
                    bounce.radiance
                }
                Reflection::Diffuse => match self.config.reflection {
                    ReflectionMode::Environment => self.reflected_ambient,
                    ReflectionMode::Hemisphere => {
                        let n = if first_diffuse { self.config.hemisphere_samples.max(1) } else { 1 };
                        let (t1, t2) = orthonormal_basis(&hit.normal);
                        let stream = self.stream.substream(key).substream(bounces as u64);
                        let mut sum = 0.0;
                        for s in 0..n as u64 {
                            let (u1, u2) = (stream.uniform(2 * s), stream.uniform(2 * s + 1));
                            let r = u1.sqrt();
                            let phi = std::f64::consts::TAU * u2;
                            let d = t1 * (r * phi.cos()) + t2 * (r * phi.sin()) + hit.normal * (1.0 - u1).max(0.0).sqrt();
                            sum += self.trace(&start, &d, t_s, bounces - 1, key.wrapping_mul(1_000_003).wrapping_add(s), false).radiance;
                        }
                        sum / n as f64
                    }
                },
            }
        };
        let surface = emitted + (1.0 - emissivity) * reflected;
        let beta = self.scene.environment.extinction_per_m;
        let radiance = if beta > 0.0 {
            let tau = (-beta * hit.t).exp();
            tau * surface + (1.0 - tau) * self.air
        } else {
            surface
        };
        PrimaryHit { radiance, distance_m: hit.t, cos_incidence, surface: surface_key(hit.object, reflected_surface) }
    }
}
