//! The scene packed for the GPU kernels: the static hierarchy's skip-link nodes (boxes rounded
//! outwards to f32, so no ray the f64 boxes admit is culled), its shapes followed by the moving
//! objects' shapes, one record per object (pose, material, motion), and one float array holding
//! the band-radiance table and every temperature texture. The records' time-dependent fields
//! (heating, motion phase) are relative to each dispatch's base time: [`ObjectRecord::at`].

use crate::error::{Result, SimError};
use crate::radiometry::BandRadiance;
use crate::scene::geometry::Primitive;
use crate::scene::material::{Reflection, TemperatureKind};
use crate::scene::Scene;
use bytemuck::{Pod, Zeroable};
use nalgebra::Vector3;

/// The most fBm octaves the GPU record holds.
pub(crate) const MAX_OCTAVES: usize = 8;

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct NodeRecord {
    lo: [f32; 3],
    entry: u32,
    hi: [f32; 3],
    exit: u32,
    shape: u32,
    pad: [u32; 3],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct ShapeRecord {
    a: [f32; 4],
    b: [f32; 4],
    c: [f32; 4],
    kind: u32,
    object: u32,
    pad: [u32; 2],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct ObjectRecord {
    rows: [[f32; 4]; 3],
    gradient: [f32; 4],
    motion: [f32; 4],
    kind: u32,
    reflection: u32,
    octaves: u32,
    has_motion: u32,
    value_k: f32,
    amplitude_k: f32,
    inv_scale: f32,
    emissivity: f32,
    grazing: f32,
    heat_delta_k: f32,
    heat_tau_s: f32,
    heat_since_s: f32,
    motion_phase: f32,
    tex_offset: u32,
    tex_w: u32,
    tex_h: u32,
    tex_size: [f32; 2],
    pad: [f32; 2],
    streams: [u32; 2 * MAX_OCTAVES],
}

/// What changes an object's record with the dispatch's base time.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ObjectTiming {
    heat_start_s: f64,
    angular_rate_rad_s: f64,
    phase_rad: f64,
}

/// The packed scene.
pub(crate) struct SceneBuffers {
    pub(crate) nodes: Vec<NodeRecord>,
    pub(crate) shapes: Vec<ShapeRecord>,
    pub(crate) n_static_shapes: u32,
    pub(crate) objects: Vec<ObjectRecord>,
    pub(crate) timing: Vec<ObjectTiming>,
    pub(crate) floats: Vec<f32>,
    pub(crate) band_len: u32,
}

fn down(x: f64) -> f32 {
    let f = x as f32;
    if f64::from(f) > x {
        f.next_down()
    } else {
        f
    }
}

fn up(x: f64) -> f32 {
    let f = x as f32;
    if f64::from(f) < x {
        f.next_up()
    } else {
        f
    }
}

fn v4(v: &Vector3<f64>, w: f64) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w as f32]
}

fn shape_record(primitive: &Primitive, object: u32) -> ShapeRecord {
    let (kind, a, b, c) = match *primitive {
        Primitive::Triangle { v0, e1, e2, normal } => (0, v4(&v0, normal.x), v4(&e1, normal.y), v4(&e2, normal.z)),
        Primitive::Sphere { center, radius } => (1, v4(&center, radius), [0.0; 4], [0.0; 4]),
        Primitive::Cylinder { base, axis, radius, height } => (2, v4(&base, radius), v4(&axis, height), [0.0; 4]),
    };
    ShapeRecord { a, b, c, kind, object, pad: [0; 2] }
}

impl ObjectRecord {
    /// The record with its time-dependent fields for a dispatch at `base_s`.
    pub(crate) fn at(mut self, timing: &ObjectTiming, base_s: f64) -> Self {
        self.heat_since_s = (base_s - timing.heat_start_s) as f32;
        self.motion_phase = (timing.angular_rate_rad_s * base_s + timing.phase_rad).rem_euclid(std::f64::consts::TAU) as f32;
        self
    }
}

impl SceneBuffers {
    /// Packs `scene`; errors name the object whose material the GPU record cannot hold.
    pub(crate) fn new(scene: &Scene, band: &BandRadiance) -> Result<Self> {
        let (flat_nodes, static_shapes) = scene.accelerator().flat();
        let nodes = flat_nodes
            .iter()
            .map(|n| NodeRecord {
                lo: [down(n.min.x), down(n.min.y), down(n.min.z)],
                entry: n.entry_index,
                hi: [up(n.max.x), up(n.max.y), up(n.max.z)],
                exit: n.exit_index,
                shape: n.shape_index,
                pad: [0; 3],
            })
            .collect();
        let mut shapes: Vec<ShapeRecord> = static_shapes.iter().map(|s| shape_record(&s.primitive, s.object)).collect();
        let n_static_shapes = shapes.len() as u32;
        shapes.extend(scene.moving_shapes().map(|s| shape_record(&s.primitive, s.object)));
        let mut floats: Vec<f32> = band.table().iter().flat_map(|[l, dl]| [*l as f32, *dl as f32]).collect();
        let band_len = band.table().len() as u32;
        let mut objects = Vec::with_capacity(scene.objects.len());
        let mut timing = Vec::with_capacity(scene.objects.len());
        for i in 0..scene.objects.len() {
            let (record, time) = object_record(scene, i, &mut floats)?;
            objects.push(record);
            timing.push(time);
        }
        Ok(Self { nodes, shapes, n_static_shapes, objects, timing, floats, band_len })
    }
}

fn object_record(scene: &Scene, i: usize, floats: &mut Vec<f32>) -> Result<(ObjectRecord, ObjectTiming)> {
    let object = &scene.objects[i];
    let material = &object.material;
    let config = material.config();
    let t = &config.temperature;
    let keys: Vec<u64> = material.octave_keys().collect();
    if keys.len() > MAX_OCTAVES {
        return Err(SimError::config(
            format!("object[{i}].material.temperature.octaves"),
            format!("the wgpu backend evaluates at most {MAX_OCTAVES} octaves, found {}", keys.len()),
        ));
    }
    let mut streams = [0u32; 2 * MAX_OCTAVES];
    for (o, key) in keys.iter().enumerate() {
        streams[2 * o] = *key as u32;
        streams[2 * o + 1] = (key >> 32) as u32;
    }
    let m = object.object_from_world.to_homogeneous();
    let rows = [0, 1, 2].map(|r| [m[(r, 0)] as f32, m[(r, 1)] as f32, m[(r, 2)] as f32, m[(r, 3)] as f32]);
    let (mut tex_offset, mut tex_w, mut tex_h) = (0, 0, 0);
    if let Some((w, h, kelvin)) = material.texture() {
        (tex_offset, tex_w, tex_h) = (floats.len() as u32, w as u32, h as u32);
        floats.extend_from_slice(kelvin);
    }
    let kind = match t.kind {
        TemperatureKind::Constant => 0,
        TemperatureKind::Gradient => 1,
        TemperatureKind::Noise => 2,
        TemperatureKind::Texture => 3,
    };
    let heating = config.heating.as_ref();
    let motion = object.motion.as_ref();
    let angular_rate = motion.map_or(0.0, |m| std::f64::consts::TAU / m.period_s);
    let record = ObjectRecord {
        rows,
        gradient: [t.gradient_k_per_m[0] as f32, t.gradient_k_per_m[1] as f32, t.gradient_k_per_m[2] as f32, 0.0],
        motion: motion
            .map_or([0.0; 4], |m| [m.amplitude_m[0] as f32, m.amplitude_m[1] as f32, m.amplitude_m[2] as f32, angular_rate as f32]),
        kind,
        reflection: u32::from(config.reflection == Reflection::Specular),
        octaves: keys.len() as u32,
        has_motion: u32::from(motion.is_some()),
        value_k: t.value_k as f32,
        amplitude_k: t.amplitude_k as f32,
        inv_scale: if t.scale_m > 0.0 { (1.0 / t.scale_m) as f32 } else { 0.0 },
        emissivity: config.emissivity as f32,
        grazing: config.grazing_exponent as f32,
        heat_delta_k: heating.map_or(0.0, |h| h.delta_k as f32),
        heat_tau_s: heating.map_or(0.0, |h| h.time_constant_s as f32),
        heat_since_s: 0.0,
        motion_phase: 0.0,
        tex_offset,
        tex_w,
        tex_h,
        tex_size: [t.size_m[0] as f32, t.size_m[1] as f32],
        pad: [0.0; 2],
        streams,
    };
    let timing = ObjectTiming {
        heat_start_s: heating.map_or(0.0, |h| h.start_s),
        angular_rate_rad_s: angular_rate,
        phase_rad: motion.map_or(0.0, |m| m.phase_deg.to_radians()),
    };
    Ok((record, timing))
}
