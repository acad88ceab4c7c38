//! Procedural rooms for randomised training data: a box room of random size with gradient
//! walls, a cold window above a hot radiator, desks with warm monitors, people, pipes and
//! shelves, all drawn from the scenario seed (stream `Procedural`), so the same seed gives
//! the same room.

use super::material::{HeatingConfig, MaterialConfig, Reflection, TemperatureConfig, TemperatureKind};
use super::{EnvironmentConfig, ObjectConfig, SceneFile, ShapeKind};
use crate::rng::{RandomStream, Stream};
use serde::{Deserialize, Serialize};

/// `[scene.procedural_room]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProceduralRoomConfig {
    /// Extra seed mixed with the scenario seed.
    #[serde(default)]
    pub seed: u64,
    /// Number of desks (each with a monitor), default 2.
    #[serde(default = "two")]
    pub desks: usize,
    /// Number of people, default 1.
    #[serde(default = "one")]
    pub people: usize,
}

fn two() -> usize {
    2
}
fn one() -> usize {
    1
}

struct Draw {
    stream: RandomStream,
    counter: u64,
}

impl Draw {
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        self.counter += 1;
        lo + (hi - lo) * self.stream.uniform(self.counter)
    }
}

fn temperature(kind: TemperatureKind, value_k: f64) -> TemperatureConfig {
    TemperatureConfig {
        kind,
        value_k,
        gradient_k_per_m: [0.0; 3],
        amplitude_k: 0.0,
        scale_m: 0.5,
        octaves: 3,
        seed: 0,
        path: None,
        min_k: 0.0,
        max_k: 0.0,
        size_m: [1.0, 1.0],
    }
}

fn material(emissivity: f64, t: TemperatureConfig) -> MaterialConfig {
    MaterialConfig { emissivity, grazing_exponent: 0.0, reflection: Reflection::Diffuse, temperature: t, heating: None }
}

fn object(
    name: String,
    shape: ShapeKind,
    size_m: Vec<f64>,
    position_m: [f64; 3],
    rotation_deg: [f64; 3],
    material: MaterialConfig,
) -> ObjectConfig {
    ObjectConfig {
        name,
        shape,
        size_m,
        radius_m: 0.0,
        height_m: 0.0,
        path: None,
        scale: 1.0,
        position_m,
        rotation_deg,
        material,
        motion: None,
    }
}

/// Generates a room.
pub fn generate(config: &ProceduralRoomConfig, scenario_seed: u64) -> SceneFile {
    let mut d = Draw { stream: RandomStream::new(scenario_seed, Stream::Procedural).substream(config.seed), counter: 0 };
    let (sx, sy, sz) = (d.range(5.0, 9.0), d.range(4.0, 8.0), d.range(2.5, 3.2));
    let air = d.range(291.0, 295.0);
    let mut objects = Vec::new();
    let mut wall = |d: &mut Draw, name: &str, size: [f64; 2], pos: [f64; 3], yaw: f64| {
        let mut t = temperature(TemperatureKind::Gradient, air + d.range(-1.0, 0.5));
        t.gradient_k_per_m = [d.range(-0.1, 0.1), d.range(0.2, 0.7), 0.0];
        objects.push(object(name.into(), ShapeKind::Plane, size.to_vec(), pos, [90.0, 0.0, yaw], material(0.93, t)));
    };
    wall(&mut d, "wall_north", [sx, sz], [0.0, sy / 2.0, sz / 2.0], 0.0);
    wall(&mut d, "wall_south", [sx, sz], [0.0, -sy / 2.0, sz / 2.0], 180.0);
    wall(&mut d, "wall_east", [sy, sz], [sx / 2.0, 0.0, sz / 2.0], -90.0);
    wall(&mut d, "wall_west", [sy, sz], [-sx / 2.0, 0.0, sz / 2.0], 90.0);
    let mut floor_t = temperature(TemperatureKind::Noise, air - 0.5);
    floor_t.amplitude_k = d.range(0.2, 0.6);
    floor_t.seed = 1;
    objects.push(object("floor".into(), ShapeKind::Plane, vec![sx, sy], [0.0, 0.0, 0.0], [0.0; 3], material(0.94, floor_t)));
    objects.push(object(
        "ceiling".into(),
        ShapeKind::Plane,
        vec![sx, sy],
        [0.0, 0.0, sz],
        [180.0, 0.0, 0.0],
        material(0.93, temperature(TemperatureKind::Constant, air + 1.2)),
    ));
    let window_x = d.range(-sx / 4.0, sx / 4.0);
    let mut window = material(0.84, temperature(TemperatureKind::Constant, d.range(278.0, 288.0)));
    window.reflection = Reflection::Specular;
    window.grazing_exponent = 3.0;
    objects.push(object(
        "window".into(),
        ShapeKind::Plane,
        vec![d.range(1.2, 2.4), 1.3],
        [window_x, sy / 2.0 - 0.01, 1.6],
        [90.0, 0.0, 0.0],
        window,
    ));
    let mut radiator = material(0.9, temperature(TemperatureKind::Constant, d.range(315.0, 335.0)));
    radiator.heating = Some(HeatingConfig { start_s: d.range(0.0, 5.0), delta_k: d.range(-3.0, 5.0), time_constant_s: 30.0 });
    objects.push(object("radiator".into(), ShapeKind::Box, vec![1.4, 0.1, 0.6], [window_x, sy / 2.0 - 0.12, 0.45], [0.0; 3], radiator));
    let mut pipe = object(
        "pipe".into(),
        ShapeKind::Cylinder,
        vec![],
        [0.0, sy / 2.0 - 0.06, 0.12],
        [0.0, 90.0, 0.0],
        material(0.85, temperature(TemperatureKind::Constant, d.range(310.0, 325.0))),
    );
    pipe.radius_m = 0.025;
    pipe.height_m = sx - 0.2;
    objects.push(pipe);
    for k in 0..config.desks {
        let (x, y, yaw) = (d.range(-sx / 3.0, sx / 3.0), d.range(-sy / 3.0, sy / 4.0), d.range(-30.0, 30.0));
        objects.push(object(
            format!("desk_{k}"),
            ShapeKind::Box,
            vec![1.4, 0.7, 0.04],
            [x, y, 0.74],
            [0.0, 0.0, yaw],
            material(0.9, temperature(TemperatureKind::Constant, air + 0.8)),
        ));
        let mut screen = temperature(TemperatureKind::Gradient, d.range(300.0, 306.0));
        screen.gradient_k_per_m = [0.0, 0.0, 8.0];
        objects.push(object(
            format!("monitor_{k}"),
            ShapeKind::Box,
            vec![0.55, 0.04, 0.34],
            [x, y + 0.15, 1.05],
            [0.0, 0.0, yaw],
            material(0.92, screen),
        ));
    }
    for k in 0..config.people {
        let (x, y) = (d.range(-sx / 3.0, sx / 3.0), d.range(-sy / 3.0, sy / 3.0));
        let mut torso = object(
            format!("person_{k}_torso"),
            ShapeKind::Cylinder,
            vec![],
            [x, y, 1.05],
            [0.0; 3],
            material(0.97, temperature(TemperatureKind::Constant, d.range(303.0, 307.0))),
        );
        torso.radius_m = 0.18;
        torso.height_m = 0.7;
        objects.push(torso);
        let mut head = object(
            format!("person_{k}_head"),
            ShapeKind::Sphere,
            vec![],
            [x, y, 1.6],
            [0.0; 3],
            material(0.98, temperature(TemperatureKind::Constant, d.range(306.0, 308.5))),
        );
        head.radius_m = 0.11;
        objects.push(head);
        objects.push(object(
            format!("person_{k}_legs"),
            ShapeKind::Box,
            vec![0.3, 0.25, 0.7],
            [x, y, 0.35],
            [0.0; 3],
            material(0.96, temperature(TemperatureKind::Constant, air + 7.0)),
        ));
    }
    let mut shelf = temperature(TemperatureKind::Noise, air - 0.3);
    shelf.amplitude_k = 0.6;
    shelf.scale_m = 0.25;
    objects.push(object(
        "shelf".into(),
        ShapeKind::Box,
        vec![0.4, d.range(1.0, 2.0), 1.9],
        [-sx / 2.0 + 0.25, d.range(-sy / 4.0, sy / 4.0), 0.95],
        [0.0; 3],
        material(0.9, shelf),
    ));
    SceneFile {
        environment: EnvironmentConfig { air_temperature_k: air, reflected_temperature_k: Some(air + 0.5), ..EnvironmentConfig::default() },
        object: objects,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rooms_are_deterministic_per_seed_and_enclose_the_centre() {
        let config = ProceduralRoomConfig { seed: 0, desks: 2, people: 1 };
        assert_eq!(generate(&config, 5), generate(&config, 5));
        assert_ne!(generate(&config, 5), generate(&config, 6));
        let scene = crate::scene::Scene::build(&generate(&config, 5), std::path::Path::new("."), 5).unwrap();
        let origin = nalgebra::Vector3::new(0.0, 0.0, 1.2);
        for dir in [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]] {
            assert!(scene.intersect(&origin, &nalgebra::Vector3::from(dir), 1e-6, 0.0).is_some(), "ray {dir:?} escapes the room");
        }
    }
}
