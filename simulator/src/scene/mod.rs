//! Thermal scenes: objects (box, plane, sphere, cylinder, OBJ/PLY mesh) with poses and thermal
//! materials, plus an environment (sky, ground, air, reflected ambient, atmospheric extinction).
//! Scene files are TOML (`scenes/README.md`); `builtin:office`, `builtin:courtyard` and
//! `builtin:mesh-room` (its meshes in [`builtin_meshes`]) are compiled in, and [`procedural`]
//! generates randomised rooms.

pub mod builtin_meshes;
pub mod geometry;
pub mod material;
pub mod mesh;
pub mod motion;
pub mod procedural;

use crate::error::{Result, SimError};
use geometry::{Accelerator, Hit, Primitive, Shape};
use material::{Material, MaterialConfig};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Built-in scenes, by name.
pub const BUILTIN: [(&str, &str); 3] = [
    ("office", include_str!("../../../scenes/office.toml")),
    ("courtyard", include_str!("../../../scenes/courtyard.toml")),
    // Made from trimesh primitives by tools/make_mesh_scene.py; meshes in [`builtin_meshes`].
    ("mesh-room", include_str!("../../../scenes/mesh-room.toml")),
];

/// Where a scene's meshes come from: files beside the scene, or (built-in scenes) the meshes
/// compiled into the binary; other assets (textures) are read from the folder either way.
#[derive(Debug, Clone, Copy)]
enum Assets<'a> {
    Dir(&'a Path),
    Embedded(&'a Path),
}

impl<'a> Assets<'a> {
    fn dir(self) -> &'a Path {
        match self {
            Assets::Dir(d) | Assets::Embedded(d) => d,
        }
    }
}

/// `[environment]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentConfig {
    /// Sky brightness temperature at the zenith, K.
    #[serde(default = "default_sky_zenith")]
    pub sky_zenith_k: f64,
    /// Sky brightness temperature at the horizon, K.
    #[serde(default = "default_sky_horizon")]
    pub sky_horizon_k: f64,
    /// Brightness temperature seen below the horizon when nothing is hit, K.
    #[serde(default = "default_ground")]
    pub ground_k: f64,
    /// Air temperature (path radiance), K.
    #[serde(default = "default_air")]
    pub air_temperature_k: f64,
    /// Reflected ambient temperature used for diffuse reflection in `environment` mode and at
    /// the end of the bounce budget, K (default: the air temperature).
    #[serde(default)]
    pub reflected_temperature_k: Option<f64>,
    /// Atmospheric extinction coefficient β, 1/m.
    #[serde(default)]
    pub extinction_per_m: f64,
}

fn default_sky_zenith() -> f64 {
    235.0
}
fn default_sky_horizon() -> f64 {
    265.0
}
fn default_ground() -> f64 {
    285.0
}
fn default_air() -> f64 {
    293.15
}

impl Default for EnvironmentConfig {
    fn default() -> Self {
        Self {
            sky_zenith_k: default_sky_zenith(),
            sky_horizon_k: default_sky_horizon(),
            ground_k: default_ground(),
            air_temperature_k: default_air(),
            reflected_temperature_k: None,
            extinction_per_m: 0.0,
        }
    }
}

impl EnvironmentConfig {
    /// Brightness temperature of the background in world direction `dir` (unit).
    pub fn background_k(&self, dir: &Vector3<f64>) -> f64 {
        if dir.z >= 0.0 {
            // Sky: horizon→zenith with a (1 − sin e)^4 profile (warm haze near the horizon).
            let w = (1.0 - dir.z).powi(4);
            self.sky_zenith_k + (self.sky_horizon_k - self.sky_zenith_k) * w
        } else {
            self.ground_k
        }
    }

    /// Reflected ambient temperature, K.
    pub fn reflected_k(&self) -> f64 {
        self.reflected_temperature_k.unwrap_or(self.air_temperature_k)
    }
}

/// Shape kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ShapeKind {
    /// Axis-aligned (in object frame) box centred at the origin, `size_m = [x, y, z]`.
    Box,
    /// Rectangle in the object xy plane centred at the origin, `size_m = [x, y]`.
    Plane,
    /// Sphere, `radius_m`.
    Sphere,
    /// Capped cylinder along object z centred at the origin, `radius_m`, `height_m`.
    Cylinder,
    /// Triangle mesh, `path` (.obj/.ply), scaled by `scale`.
    Mesh,
}

/// `[[object]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectConfig {
    /// Name (for errors and ground truth).
    pub name: String,
    /// Shape kind.
    pub shape: ShapeKind,
    /// Box/plane extents, m.
    #[serde(default)]
    pub size_m: Vec<f64>,
    /// Sphere/cylinder radius, m.
    #[serde(default)]
    pub radius_m: f64,
    /// Cylinder height, m.
    #[serde(default)]
    pub height_m: f64,
    /// Mesh file (relative to the scene file).
    #[serde(default)]
    pub path: Option<std::path::PathBuf>,
    /// Mesh scale.
    #[serde(default = "unit_scale")]
    pub scale: f64,
    /// Position of the object origin in the world, m.
    #[serde(default)]
    pub position_m: [f64; 3],
    /// Roll, pitch, yaw in degrees (R = Rz(yaw)·Ry(pitch)·Rx(roll)).
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    /// Thermal material.
    pub material: MaterialConfig,
    /// Rigid motion (none: the object is static).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<motion::MotionConfig>,
}

fn unit_scale() -> f64 {
    1.0
}

/// A scene file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Environment.
    #[serde(default)]
    pub environment: EnvironmentConfig,
    /// Objects.
    #[serde(default)]
    pub object: Vec<ObjectConfig>,
}

/// An object ready for shading.
pub struct SceneObject {
    /// Name.
    pub name: String,
    /// Maps world points into the object frame (at rest, for a moving object).
    pub object_from_world: Isometry3<f64>,
    /// Material.
    pub material: Material,
    /// Rigid motion, if the object moves.
    pub motion: Option<motion::MotionConfig>,
}

impl SceneObject {
    /// Maps world points into the object frame at time `t_s`.
    pub fn object_from_world_at(&self, t_s: f64) -> Isometry3<f64> {
        match &self.motion {
            Some(m) => m.world_from_object(&self.object_from_world.inverse(), t_s).inverse(),
            None => self.object_from_world,
        }
    }
}

/// The primitives of a moving object, at its rest position.
struct MovingShapes {
    shapes: Vec<Shape>,
    motion: motion::MotionConfig,
}

/// A loaded scene.
pub struct Scene {
    /// Environment.
    pub environment: EnvironmentConfig,
    /// Objects.
    pub objects: Vec<SceneObject>,
    accelerator: Accelerator,
    moving: Vec<MovingShapes>,
}

fn box_triangles(size: [f64; 3]) -> Vec<[Vector3<f64>; 3]> {
    let h = Vector3::from(size) * 0.5;
    let c = |x: f64, y: f64, z: f64| Vector3::new(x * h.x, y * h.y, z * h.z);
    let faces = [
        [c(-1., -1., -1.), c(1., -1., -1.), c(1., 1., -1.), c(-1., 1., -1.)],
        [c(-1., -1., 1.), c(1., -1., 1.), c(1., 1., 1.), c(-1., 1., 1.)],
        [c(-1., -1., -1.), c(1., -1., -1.), c(1., -1., 1.), c(-1., -1., 1.)],
        [c(-1., 1., -1.), c(1., 1., -1.), c(1., 1., 1.), c(-1., 1., 1.)],
        [c(-1., -1., -1.), c(-1., 1., -1.), c(-1., 1., 1.), c(-1., -1., 1.)],
        [c(1., -1., -1.), c(1., 1., -1.), c(1., 1., 1.), c(1., -1., 1.)],
    ];
    faces.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect()
}

fn triangle(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> Option<Primitive> {
    let (e1, e2) = (b - a, c - a);
    let n = e1.cross(&e2);
    let norm = n.norm();
    (norm > 1e-14).then(|| Primitive::Triangle { v0: a, e1, e2, normal: n / norm })
}

impl Scene {
    /// Loads `builtin:NAME` or a scene file path.
    pub fn load(spec: &str, base_dir: &Path, seed: u64) -> Result<Self> {
        if let Some(name) = spec.strip_prefix("builtin:") {
            let Some((_, text)) = BUILTIN.iter().find(|(n, _)| *n == name) else {
                let names: Vec<_> = BUILTIN.iter().map(|(n, _)| *n).collect();
                return Err(SimError::config("scene.file", format!("unknown built-in scene {name:?} (have: {})", names.join(", "))));
            };
            let path = Path::new("scenes").join(format!("{name}.toml"));
            let file: SceneFile = crate::config::parse_toml(&path, text)?;
            return Self::build_with(&file, Assets::Embedded(base_dir), seed).map_err(|e| crate::config::locate(e, &path, text));
        }
        let path = base_dir.join(spec);
        if !path.exists() {
            return Err(SimError::config("scene.file", format!("scene file not found: {}", path.display())));
        }
        let (file, text): (SceneFile, String) = crate::config::load_toml(&path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::build(&file, dir, seed).map_err(|e| crate::config::locate(e, &path, &text))
    }

    /// Builds a scene from its description (meshes and textures relative to `base_dir`).
    pub fn build(file: &SceneFile, base_dir: &Path, seed: u64) -> Result<Self> {
        Self::build_with(file, Assets::Dir(base_dir), seed)
    }

    fn build_with(file: &SceneFile, assets: Assets, seed: u64) -> Result<Self> {
        let base_dir = assets.dir();
        let env = &file.environment;
        for (key, v) in [
            ("sky_zenith_k", env.sky_zenith_k),
            ("sky_horizon_k", env.sky_horizon_k),
            ("ground_k", env.ground_k),
            ("air_temperature_k", env.air_temperature_k),
            ("reflected_temperature_k", env.reflected_k()),
        ] {
            if !(0.0..5000.0).contains(&v) {
                return Err(SimError::config(format!("environment.{key}"), format!("must be in [0, 5000) K, found {v}")));
            }
        }
        if !(env.extinction_per_m >= 0.0 && env.extinction_per_m.is_finite()) {
            return Err(SimError::config("environment.extinction_per_m", "must be >= 0"));
        }
        let mut static_shapes = Vec::new();
        let mut moving = Vec::new();
        let mut objects = Vec::new();
        for (i, o) in file.object.iter().enumerate() {
            let mut shapes = Vec::new();
            let key = format!("object[{i}]");
            if o.position_m
                .iter()
                .chain(&o.rotation_deg)
                .chain(&o.size_m)
                .chain([&o.radius_m, &o.height_m, &o.scale])
                .any(|v| !v.is_finite())
            {
                return Err(SimError::config(format!("{key}.position_m"), "position, rotation and sizes must be finite numbers"));
            }
            let rotation = UnitQuaternion::from_euler_angles(
                o.rotation_deg[0].to_radians(),
                o.rotation_deg[1].to_radians(),
                o.rotation_deg[2].to_radians(),
            );
            let world_from_object = Isometry3::from_parts(Translation3::from(Vector3::from(o.position_m)), rotation);
            let id = i as u32;
            let to_world = |p: Vector3<f64>| world_from_object.transform_point(&p.into()).coords;
            let mut add_triangles = |tris: Vec<[Vector3<f64>; 3]>| {
                for t in tris {
                    if let Some(p) = triangle(to_world(t[0]), to_world(t[1]), to_world(t[2])) {
                        shapes.push(Shape::new(p, id));
                    }
                }
            };
            let positive = |name: &str, v: f64| {
                if v > 0.0 && v.is_finite() {
                    Ok(())
                } else {
                    Err(SimError::config(format!("{key}.{name}"), format!("must be positive, found {v}")))
                }
            };
            match o.shape {
                ShapeKind::Box => {
                    let [x, y, z] = <[f64; 3]>::try_from(o.size_m.as_slice())
                        .map_err(|_| SimError::config(format!("{key}.size_m"), "a box needs size_m = [x, y, z]"))?;
                    for v in [x, y, z] {
                        positive("size_m", v)?;
                    }
                    add_triangles(box_triangles([x, y, z]));
                }
                ShapeKind::Plane => {
                    let [x, y] = <[f64; 2]>::try_from(o.size_m.as_slice())
                        .map_err(|_| SimError::config(format!("{key}.size_m"), "a plane needs size_m = [x, y]"))?;
                    positive("size_m", x)?;
                    positive("size_m", y)?;
                    let c = |a: f64, b: f64| Vector3::new(a * x * 0.5, b * y * 0.5, 0.0);
                    add_triangles(vec![[c(-1., -1.), c(1., -1.), c(1., 1.)], [c(-1., -1.), c(1., 1.), c(-1., 1.)]]);
                }
                ShapeKind::Sphere => {
                    positive("radius_m", o.radius_m)?;
                    shapes.push(Shape::new(Primitive::Sphere { center: Vector3::from(o.position_m), radius: o.radius_m }, id));
                }
                ShapeKind::Cylinder => {
                    positive("radius_m", o.radius_m)?;
                    positive("height_m", o.height_m)?;
                    let axis = rotation * Vector3::z();
                    let base = Vector3::from(o.position_m) - axis * (0.5 * o.height_m);
                    shapes.push(Shape::new(Primitive::Cylinder { base, axis, radius: o.radius_m, height: o.height_m }, id));
                }
                ShapeKind::Mesh => {
                    let Some(rel) = &o.path else { return Err(SimError::config(format!("{key}.path"), "a mesh needs a path")) };
                    positive("scale", o.scale)?;
                    let tris = match assets {
                        Assets::Embedded(_) => {
                            let rel_text = rel.to_string_lossy();
                            let bytes = builtin_meshes::get(&rel_text).ok_or_else(|| {
                                SimError::config(format!("{key}.path"), format!("no embedded mesh {rel_text:?} for a built-in scene"))
                            })?;
                            mesh::load_ply_bytes(bytes, &Path::new("scenes").join(rel), &format!("{key}.path"))?
                        }
                        Assets::Dir(dir) => mesh::load(&dir.join(rel), &format!("{key}.path"))?,
                    };
                    add_triangles(tris.into_iter().map(|t| t.map(|v| v * o.scale)).collect());
                }
            }
            let material = Material::new(&o.material, &format!("{key}.material"), base_dir, seed)?;
            match &o.motion {
                Some(m) => {
                    m.validate(&key)?;
                    moving.push(MovingShapes { shapes, motion: *m });
                }
                None => static_shapes.extend(shapes),
            }
            objects.push(SceneObject { name: o.name.clone(), object_from_world: world_from_object.inverse(), material, motion: o.motion });
        }
        Ok(Self { environment: env.clone(), objects, accelerator: Accelerator::new(static_shapes), moving })
    }

    /// Nearest surface along a ray at time `t_s` (moving objects where they are then).
    #[inline]
    pub fn intersect(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, t_min: f64, t_s: f64) -> Option<Hit> {
        let mut best = self.accelerator.intersect(origin, dir, t_min);
        for group in &self.moving {
            let shifted = origin - group.motion.displacement_m(t_s);
            for shape in &group.shapes {
                let t_max = best.map_or(f64::INFINITY, |b| b.t);
                if let Some((t, n)) = shape.intersect(&shifted, dir, t_min, t_max) {
                    best = Some(Hit { t, normal: if n.dot(dir) > 0.0 { -n } else { n }, object: shape.object });
                }
            }
        }
        best
    }

    /// World boxes (min and max corner) that hold each moving object over [t0_s, t1_s]: its
    /// rest box swept along its displacement, sampled at 9 times and padded by the largest
    /// motion between two samples.
    pub fn moving_bounds(&self, t0_s: f64, t1_s: f64) -> Vec<[Vector3<f64>; 2]> {
        const SAMPLES: usize = 9;
        self.moving
            .iter()
            .map(|group| {
                let rest = group.shapes.iter().map(bvh::aabb::Bounded::aabb).fold(None::<[Vector3<f64>; 2]>, |acc, b| {
                    let (lo, hi) = (b.min.coords, b.max.coords);
                    Some(acc.map_or([lo, hi], |[a, c]| [a.inf(&lo), c.sup(&hi)]))
                });
                let Some([lo, hi]) = rest else { return [Vector3::zeros(), Vector3::zeros()] };
                let displacements: Vec<Vector3<f64>> =
                    (0..SAMPLES).map(|k| group.motion.displacement_m(t0_s + (t1_s - t0_s) * k as f64 / (SAMPLES - 1) as f64)).collect();
                let pad = displacements.windows(2).map(|w| (w[1] - w[0]).norm()).fold(0.0, f64::max);
                let (d_lo, d_hi) = displacements.iter().fold((displacements[0], displacements[0]), |(a, b), d| (a.inf(d), b.sup(d)));
                [lo + d_lo.add_scalar(-pad), hi + d_hi.add_scalar(pad)]
            })
            .collect()
    }

    /// The static objects' accelerator (tests compare it with brute force).
    pub fn accelerator(&self) -> &Accelerator {
        &self.accelerator
    }

    /// The moving objects' primitives at their rest positions (each `Shape::object` names the
    /// object whose motion moves it).
    pub(crate) fn moving_shapes(&self) -> impl Iterator<Item = &Shape> {
        self.moving.iter().flat_map(|g| &g.shapes)
    }

    /// Whether any object moves.
    pub fn has_moving_objects(&self) -> bool {
        !self.moving.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_moving_sphere_is_hit_where_its_motion_puts_it() {
        let text = r#"
            [[object]]
            name = "ball"
            shape = "sphere"
            radius_m = 0.5
            position_m = [0.0, 5.0, 1.0]
            material = { temperature = { kind = "gradient", value_k = 300.0, gradient_k_per_m = [10.0, 0.0, 0.0] } }
            motion = { amplitude_m = [2.0, 0.0, 0.0], period_s = 4.0 }
        "#;
        let file: SceneFile = toml::from_str(text).unwrap();
        let scene = Scene::build(&file, Path::new("."), 1).unwrap();
        assert!(scene.has_moving_objects());
        let origin = Vector3::new(0.0, 0.0, 1.0);
        let towards = |x: f64| Vector3::new(x, 5.0, 0.0).normalize();
        // At t = 0 the ball is at rest (x = 0), at t = 1 s at x = +2, at t = 3 s at x = −2.
        let hit = scene.intersect(&origin, &Vector3::y(), 1e-6, 0.0).unwrap();
        assert!((hit.t - 4.5).abs() < 1e-12);
        assert!(scene.intersect(&origin, &Vector3::y(), 1e-6, 1.0).is_none());
        let hit = scene.intersect(&origin, &towards(2.0), 1e-6, 1.0).unwrap();
        assert!((hit.t - (29f64.sqrt() - 0.5)).abs() < 1e-9, "{}", hit.t);
        assert!(scene.intersect(&origin, &towards(-2.0), 1e-6, 3.0).is_some());
        assert!(scene.intersect(&origin, &towards(-2.0), 1e-6, 1.0).is_none());
        // The temperature pattern moves with the object: hit points map onto the sphere at rest,
        // on its side facing the origin.
        let ball = &scene.objects[0];
        for (x, t) in [(0.0, 0.0), (2.0, 1.0), (-2.0, 3.0)] {
            let h = scene.intersect(&origin, &towards(x), 1e-6, t).unwrap();
            let p = ball.object_from_world_at(t).transform_point(&(origin + towards(x) * h.t).into()).coords;
            assert!((p.norm() - 0.5).abs() < 1e-9, "t = {t}: {p:?}");
            assert!(p.x * x <= 0.0 && p.y < 0.0, "t = {t}: {p:?}");
        }
    }

    #[test]
    fn builtin_scenes_load_and_bvh_matches_brute_force() {
        for (name, _) in BUILTIN {
            let scene = Scene::load(&format!("builtin:{name}"), Path::new("."), 1).unwrap();
            let stream = crate::rng::RandomStream::new(9, crate::rng::Stream::Hemisphere);
            for i in 0..2000u64 {
                let origin = Vector3::new(
                    stream.uniform(6 * i) * 4.0 - 2.0,
                    stream.uniform(6 * i + 1) * 4.0 - 2.0,
                    stream.uniform(6 * i + 2) * 2.0 + 0.2,
                );
                let dir = Vector3::new(stream.normal(6 * i + 3), stream.normal(6 * i + 4), stream.normal(6 * i + 5)).normalize();
                let a = scene.intersect(&origin, &dir, 1e-6, 0.0);
                let b = scene.accelerator().intersect_brute_force(&origin, &dir, 1e-6);
                assert_eq!(a.map(|h| (h.t * 1e9).round()), b.map(|h| (h.t * 1e9).round()), "{name} ray {i}");
            }
        }
    }

    #[test]
    fn the_built_in_mesh_room_is_its_scene_file_with_the_meshes_compiled_in() {
        let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
        let builtin = Scene::load("builtin:mesh-room", Path::new("/nonexistent"), 1).unwrap();
        let file = Scene::load("mesh-room.toml", &scenes, 1).unwrap();
        let stream = crate::rng::RandomStream::new(3, crate::rng::Stream::Hemisphere);
        let mut hits = 0;
        for i in 0..500u64 {
            let origin = Vector3::new(stream.uniform(3 * i) * 4.0 - 2.0, stream.uniform(3 * i + 1) * 3.0 - 1.5, 1.2);
            let dir = Vector3::new(stream.normal(3 * i + 2), stream.normal(3 * i + 7), 0.3 * stream.normal(3 * i + 8)).normalize();
            let (a, b) = (builtin.intersect(&origin, &dir, 1e-6, 0.0), file.intersect(&origin, &dir, 1e-6, 0.0));
            assert_eq!(a.map(|h| (h.t, h.object)), b.map(|h| (h.t, h.object)), "ray {i}");
            hits += usize::from(a.is_some());
        }
        assert!(hits > 450, "{hits} of 500 rays hit the room");
    }
}
