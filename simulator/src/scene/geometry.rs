//! World-space primitives (triangles, spheres, capped cylinders) and nearest-hit ray casting
//! through a bounding-volume hierarchy.
//!
//! The hierarchy is built by the `bvh` crate (SAH) and flattened into its skip-link layout;
//! traversal is our own 30-line loop because the crate's nearest-hit iterator allocates a
//! binary heap per ray, and stackless skip-link traversal with a shrinking t_max needs none.

use bvh::aabb::{Aabb, Bounded};
use bvh::bounding_hierarchy::BHShape;
use bvh::flat_bvh::FlatNode;
use nalgebra::{Point3, Vector3};

/// A primitive in world coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    /// Triangle: first vertex, two edges, unit geometric normal.
    Triangle { v0: Vector3<f64>, e1: Vector3<f64>, e2: Vector3<f64>, normal: Vector3<f64> },
    /// Sphere.
    Sphere { center: Vector3<f64>, radius: f64 },
    /// Capped cylinder from `base` along unit `axis` for `height`.
    Cylinder { base: Vector3<f64>, axis: Vector3<f64>, radius: f64, height: f64 },
}

/// A primitive belonging to a scene object.
#[derive(Debug, Clone)]
pub struct Shape {
    /// Geometry.
    pub primitive: Primitive,
    /// Index of the owning object.
    pub object: u32,
    node_index: usize,
}

/// A ray–surface intersection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter (distance for unit directions).
    pub t: f64,
    /// Unit surface normal, oriented against the ray.
    pub normal: Vector3<f64>,
    /// Owning object.
    pub object: u32,
}

impl Shape {
    /// Wraps a primitive of `object`.
    pub fn new(primitive: Primitive, object: u32) -> Self {
        Self { primitive, object, node_index: 0 }
    }

    /// Nearest intersection with t in (t_min, t_max).
    #[inline]
    pub fn intersect(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, t_min: f64, t_max: f64) -> Option<(f64, Vector3<f64>)> {
        match self.primitive {
            Primitive::Triangle { v0, e1, e2, normal } => {
                let p = dir.cross(&e2);
                let det = e1.dot(&p);
                if det.abs() < 1e-14 {
                    return None;
                }
                let inv = 1.0 / det;
                let s = origin - v0;
                let u = s.dot(&p) * inv;
                if !(0.0..=1.0).contains(&u) {
                    return None;
                }
                let q = s.cross(&e1);
                let v = dir.dot(&q) * inv;
                if v < 0.0 || u + v > 1.0 {
                    return None;
                }
                let t = e2.dot(&q) * inv;
                (t > t_min && t < t_max).then_some((t, normal))
            }
            Primitive::Sphere { center, radius } => {
                let oc = origin - center;
                let b = oc.dot(dir);
                let c = oc.norm_squared() - radius * radius;
                let a = dir.norm_squared();
                let disc = b * b - a * c;
                if disc < 0.0 {
                    return None;
                }
                let sq = disc.sqrt();
                for t in [(-b - sq) / a, (-b + sq) / a] {
                    if t > t_min && t < t_max {
                        return Some((t, (oc + dir * t) / radius));
                    }
                }
                None
            }
            Primitive::Cylinder { base, axis, radius, height } => intersect_cylinder(origin, dir, base, axis, radius, height, t_min, t_max),
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn intersect_cylinder(
    origin: &Vector3<f64>,
    dir: &Vector3<f64>,
    base: Vector3<f64>,
    axis: Vector3<f64>,
    radius: f64,
    height: f64,
    t_min: f64,
    mut t_max: f64,
) -> Option<(f64, Vector3<f64>)> {
    let oc = origin - base;
    let (d_ax, o_ax) = (dir.dot(&axis), oc.dot(&axis));
    let d_perp = dir - axis * d_ax;
    let o_perp = oc - axis * o_ax;
    let mut best = None;
    let a = d_perp.norm_squared();
    if a > 1e-18 {
        let b = o_perp.dot(&d_perp);
        let c = o_perp.norm_squared() - radius * radius;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            for t in [(-b - sq) / a, (-b + sq) / a] {
                let h = o_ax + t * d_ax;
                if t > t_min && t < t_max && (0.0..=height).contains(&h) {
                    best = Some((t, (o_perp + d_perp * t) / radius));
                    t_max = t;
                    break;
                }
            }
        }
    }
    if d_ax.abs() > 1e-18 {
        for (cap_h, n) in [(0.0, -axis), (height, axis)] {
            let t = (cap_h - o_ax) / d_ax;
            if t > t_min && t < t_max && (o_perp + d_perp * t).norm_squared() <= radius * radius {
                best = Some((t, n));
                t_max = t;
            }
        }
    }
    best
}

impl Bounded<f64, 3> for Shape {
    fn aabb(&self) -> Aabb<f64, 3> {
        let (lo, hi) = match self.primitive {
            Primitive::Triangle { v0, e1, e2, .. } => {
                let (a, b) = (v0 + e1, v0 + e2);
                (v0.inf(&a).inf(&b), v0.sup(&a).sup(&b))
            }
            Primitive::Sphere { center, radius } => (center.add_scalar(-radius), center.add_scalar(radius)),
            Primitive::Cylinder { base, axis, radius, height } => {
                let top = base + axis * height;
                let ext = Vector3::from_fn(|i, _| radius * (1.0 - axis[i] * axis[i]).max(0.0).sqrt());
                (base.inf(&top) - ext, base.sup(&top) + ext)
            }
        };
        let pad = 1e-9;
        Aabb::with_bounds(Point3::from(lo.add_scalar(-pad)), Point3::from(hi.add_scalar(pad)))
    }
}

impl BHShape<f64, 3> for Shape {
    fn set_bh_node_index(&mut self, index: usize) {
        self.node_index = index;
    }
    fn bh_node_index(&self) -> usize {
        self.node_index
    }
}

/// One node of the flattened (skip-link) hierarchy: a leaf (`entry_index` = u32::MAX) holds
/// `shape_index`; an inner node is entered at `entry_index` when its box is hit, else skipped
/// to `exit_index`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Node {
    pub(crate) min: Vector3<f64>,
    pub(crate) max: Vector3<f64>,
    pub(crate) entry_index: u32,
    pub(crate) exit_index: u32,
    pub(crate) shape_index: u32,
}

/// Shapes plus their flattened hierarchy.
#[derive(Debug, Clone)]
pub struct Accelerator {
    shapes: Vec<Shape>,
    nodes: Vec<Node>,
}

/// Whether the ray enters the node's box within (0, t_max): the slab test, all three axes
/// without early exits (branch-free min/max; the entry distance only grows and the exit only
/// shrinks from axis to axis, so this is the early-exit test's answer; a NaN slab, 0 · ∞ at
/// a box face, is ignored by both through `f64::max` / `f64::min`).
#[inline]
fn slab(node: &Node, origin: &Vector3<f64>, inv_dir: &Vector3<f64>, t_max: f64) -> bool {
    let axis = |i: usize| {
        let a = (node.min[i] - origin[i]) * inv_dir[i];
        let b = (node.max[i] - origin[i]) * inv_dir[i];
        if a < b {
            (a, b)
        } else {
            (b, a)
        }
    };
    let ((lo0, hi0), (lo1, hi1), (lo2, hi2)) = (axis(0), axis(1), axis(2));
    let t0 = 0.0f64.max(lo0).max(lo1).max(lo2);
    let t1 = t_max.min(hi0).min(hi1).min(hi2);
    t0 <= t1
}

impl Accelerator {
    /// Builds the hierarchy.
    pub fn new(mut shapes: Vec<Shape>) -> Self {
        if shapes.is_empty() {
            return Self { shapes, nodes: Vec::new() };
        }
        let bvh = bvh::bvh::Bvh::build(&mut shapes);
        let nodes = bvh
            .flatten()
            .iter()
            .map(|n: &FlatNode<f64, 3>| Node {
                min: n.aabb.min.coords,
                max: n.aabb.max.coords,
                entry_index: n.entry_index,
                exit_index: n.exit_index,
                shape_index: n.shape_index,
            })
            .collect();
        Self { shapes, nodes }
    }

    /// Number of primitives.
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// The flattened hierarchy and its shapes (the GPU renderer uploads them).
    pub(crate) fn flat(&self) -> (&[Node], &[Shape]) {
        (&self.nodes, &self.shapes)
    }

    /// Whether there are no primitives.
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// Nearest hit along `origin + t·dir` for t in (t_min, ∞).
    pub fn intersect(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, t_min: f64) -> Option<Hit> {
        let inv_dir = dir.map(|d| if d == 0.0 { f64::INFINITY } else { 1.0 / d });
        let mut best_t = f64::INFINITY;
        let mut best: Option<(Vector3<f64>, u32)> = None;
        let mut index = 0;
        while index < self.nodes.len() {
            let node = &self.nodes[index];
            if node.entry_index == u32::MAX {
                let shape = &self.shapes[node.shape_index as usize];
                if let Some((t, n)) = shape.intersect(origin, dir, t_min, best_t) {
                    best_t = t;
                    best = Some((n, shape.object));
                }
                index = node.exit_index as usize;
            } else if slab(node, origin, &inv_dir, best_t) {
                index = node.entry_index as usize;
            } else {
                index = node.exit_index as usize;
            }
        }
        best.map(|(n, object)| Hit { t: best_t, normal: if n.dot(dir) > 0.0 { -n } else { n }, object })
    }

    /// Brute-force nearest hit (the reference for tests).
    pub fn intersect_brute_force(&self, origin: &Vector3<f64>, dir: &Vector3<f64>, t_min: f64) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for s in &self.shapes {
            let t_max = best.map_or(f64::INFINITY, |b| b.t);
            if let Some((t, n)) = s.intersect(origin, dir, t_min, t_max) {
                best = Some(Hit { t, normal: if n.dot(dir) > 0.0 { -n } else { n }, object: s.object });
            }
        }
        best
    }
}
