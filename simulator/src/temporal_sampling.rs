//! How many global-shutter renders the microbolometer integration takes per frame interval
//! (ESIM-style adaptive sampling: no point of the image may move more than
//! `max_motion_px_per_sample` between two renders of the pixel it lies on).
//!
//! * [`samples_for_interval`], the global bound: one count for the whole image, from the
//!   trajectory's angular and linear speed at the image corner and the nearest depth of the last
//!   frame. It is the fine grid: no pixel is sampled more often.
//! * [`per_pixel_steps`], the per-pixel plan (`sampling = "per-pixel"`): the surface point seen
//!   by each pixel in the last depth frame is projected into the camera at five times of the
//!   interval (lens distortion included), which gives that point's own image motion. A pixel
//!   can be crossed during the interval only by surfaces that are, at its start, within one
//!   interval's largest image motion F of it (or by what enters from outside the view), so the
//!   count of pixel i is the largest need within a window of radius 2F + 2 around it (2F: the
//!   depth frame is half an interval old and the flow of the window's points is itself
//!   sampled). The depth frame also covers a ring [`PlanMargin`] beyond the image (on the CPU
//!   backend 1/16 of its width by default), so what enters the view is known too; only the
//!   band of the global bound's motion along the outer edge of that ring — inside the image
//!   where the motion outruns the ring — takes the global count. Where the plan cannot be made — no depth frame yet, objects that
//!   move on their own (their motion is not in the camera's flow), a point behind the camera,
//!   a ring pixel the lens model cannot map — it falls back to the global count for those
//!   pixels or the whole image. Invariant: every pixel's count lies in
//!   [min_samples_per_frame, global count]; with the global plan the integration is bit for
//!   bit the former render-by-render one.

use crate::camera::PinholeRadtan;
use crate::microbolometer::{step_time, MicrobolometerConfig, Sampling};
use crate::rolling_shutter::Readout;
use crate::thermal_camera::CameraRig;
use crate::trajectory::Trajectory;
use isotherm_sequence::Pose;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// Renders per frame interval, global bound: enough that image motion per render stays under
/// the limit at the image corner and at the nearest depth.
pub fn samples_for_interval(
    config: &MicrobolometerConfig,
    trajectory: &Trajectory,
    t0_s: f64,
    t1_s: f64,
    focal_px: f64,
    half_diagonal_px: f64,
    min_depth_m: f64,
) -> usize {
    let mut max_rate_px_s: f64 = 0.0;
    for k in 0..=4 {
        let s = trajectory.sample(t0_s + (t1_s - t0_s) * k as f64 / 4.0);
        let corner = 1.0 + (half_diagonal_px / focal_px).powi(2);
        let rotation = focal_px * corner * s.angular_velocity_in_camera_rad_s.norm();
        let translation = focal_px * corner.sqrt() * s.velocity_in_world_m_s.norm() / min_depth_m.max(0.05);
        max_rate_px_s = max_rate_px_s.max(rotation + translation);
    }
    let needed = (max_rate_px_s * (t1_s - t0_s) / config.max_motion_px_per_sample).ceil() as usize;
    needed.clamp(config.min_samples_per_frame, config.max_samples_per_frame)
}

/// The last depth frame: the exact z of every pixel centre and the pose it was taken from.
#[derive(Debug, Clone)]
pub struct DepthSnapshot {
    /// Its time, s.
    pub time_s: f64,
    /// Pose of the camera at the depth frame.
    pub world_from_camera: Pose,
    /// z (optical axis) of the surface at each pixel centre, m; ∞ where the ray misses.
    pub depth_m: Vec<f32>,
    /// z of the ring pixels beyond the image, in [`PlanMargin::ring`]'s order.
    pub margin_depth_m: Vec<f32>,
}

/// Pixels beyond the image whose depth is taken with each depth frame, for the plan: a ring
/// `margin_px` wide around the image, so the points that can enter the view during an
/// interval are known rather than assumed to move at the global bound. A ring pixel is kept
/// where its ray projects back onto it (the distortion model is only trusted where it
/// inverts); the others are unknown to the plan.
#[derive(Debug, Clone)]
pub struct PlanMargin {
    /// Ring width, px.
    pub margin_px: usize,
    /// Columns of the extended grid (the image and the ring).
    pub width: usize,
    /// Rows of the extended grid.
    pub height: usize,
    /// Extended-grid index and camera-frame centre ray of each kept ring pixel.
    pub ring: Vec<(usize, Vector3<f64>)>,
    /// Centre ray of every extended-grid pixel (None: a ring pixel not kept).
    rays: Vec<Option<Vector3<f64>>>,
    /// Position in `ring` of every extended-grid pixel (`u32::MAX`: an image pixel or one not
    /// kept).
    ring_slot: Vec<u32>,
}

impl PlanMargin {
    /// The ring of `camera` (pixel-centre rays `centre`), `margin_px` wide (0: none).
    pub fn new(camera: &PinholeRadtan, centre: &[Vector3<f64>], margin_px: usize) -> Self {
        let (width, height) = (camera.width + 2 * margin_px, camera.height + 2 * margin_px);
        let rays: Vec<Option<Vector3<f64>>> = (0..width * height)
            .into_par_iter()
            .map(|i| {
                let (col, row) = ((i % width) as isize - margin_px as isize, (i / width) as isize - margin_px as isize);
                if (0..camera.width as isize).contains(&col) && (0..camera.height as isize).contains(&row) {
                    return Some(centre[row as usize * camera.width + col as usize]);
                }
                let (u, v) = (col as f64, row as f64);
                let ray = camera.ray(u, v);
                let back = camera.project(&ray)?;
                (ray.iter().all(|c| c.is_finite()) && (back.0 - u).abs() < 1e-3 && (back.1 - v).abs() < 1e-3).then_some(ray)
            })
            .collect();
        let inside = |i: usize| {
            let (row, col) = (i / width, i % width);
            (margin_px..margin_px + camera.height).contains(&row) && (margin_px..margin_px + camera.width).contains(&col)
        };
        let ring: Vec<(usize, Vector3<f64>)> =
            rays.iter().enumerate().filter(|(i, _)| !inside(*i)).filter_map(|(i, ray)| ray.map(|r| (i, r))).collect();
        let mut ring_slot = vec![u32::MAX; width * height];
        for (slot, &(index, _)) in ring.iter().enumerate() {
            ring_slot[index] = slot as u32;
        }
        Self { margin_px, width, height, ring, rays, ring_slot }
    }
}

/// Times at which the flow of a point is sampled over an interval (the global bound's five).
const FLOW_SAMPLES: usize = 5;

/// Image motion of the point seen by one pixel over the interval.
struct PointMotion {
    /// Largest motion between two of the [`FLOW_SAMPLES`] times, px.
    largest_segment_px: f64,
    /// Path length over the interval, px.
    path_px: f64,
}

/// A flow-sample camera seen from the depth frame's camera: point_in_camera =
/// rotation · point_in_snapshot + translation (one matrix product per pixel and sample instead
/// of the world round trip through two quaternions).
struct CameraFromSnapshot {
    rotation: Matrix3<f64>,
    translation: Vector3<f64>,
}

/// The image motion of the surface point behind a pixel of centre ray `ray` and depth
/// `depth_m` in the depth frame (None: it leaves the front of the camera, so the plan cannot
/// bound it).
fn point_motion(camera: &PinholeRadtan, ray: &Vector3<f64>, depth_m: f32, cameras: &[CameraFromSnapshot]) -> Option<PointMotion> {
    let depth_m = f64::from(depth_m);
    // The surface point in the depth frame's camera; a miss is a direction at infinity, moved
    // by rotation only.
    let seen = (depth_m.is_finite() && depth_m > 0.0).then(|| ray * (depth_m / ray.z));
    let mut previous: Option<(f64, f64)> = None;
    let mut motion = PointMotion { largest_segment_px: 0.0, path_px: 0.0 };
    for c in cameras {
        let point_in_camera = match seen {
            Some(point_in_snapshot) => c.rotation * point_in_snapshot + c.translation,
            None => c.rotation * ray,
        };
        let pixel = camera.project(&point_in_camera)?;
        if let Some(p) = previous {
            let d = ((pixel.0 - p.0).powi(2) + (pixel.1 - p.1).powi(2)).sqrt();
            motion.largest_segment_px = motion.largest_segment_px.max(d);
            motion.path_px += d;
        }
        previous = Some(pixel);
    }
    Some(motion)
}

/// What the per-pixel plan of one interval is made from.
pub struct PlanInputs<'a> {
    /// Sampling settings.
    pub config: &'a MicrobolometerConfig,
    /// Intrinsics.
    pub camera: &'a PinholeRadtan,
    /// The image's and the ring's pixel-centre rays.
    pub margin: &'a PlanMargin,
    /// The camera's trajectory.
    pub trajectory: &'a Trajectory,
    /// The last depth frame.
    pub snapshot: &'a DepthSnapshot,
    /// World boxes of the moving objects from the snapshot to the interval's end
    /// ([`crate::scene::Scene::moving_bounds`]).
    pub moving_bounds: &'a [[Vector3<f64>; 2]],
}

/// Per-pixel render counts for the interval [t0_s, t1_s] (see the module documentation);
/// `global` is the global bound.
pub fn per_pixel_steps(inputs: &PlanInputs, t0_s: f64, t1_s: f64, global: usize) -> Vec<u32> {
    let PlanInputs { config, camera, margin, trajectory, snapshot, moving_bounds } = *inputs;
    let (w, h) = (camera.width, camera.height);
    let n = w * h;
    let floor = config.min_samples_per_frame.min(global);
    if global <= floor || snapshot.depth_m.len() != n || snapshot.margin_depth_m.len() != margin.ring.len() {
        return vec![global as u32; n];
    }
    let cameras_from_world: Vec<Pose> =
        (0..FLOW_SAMPLES).map(|k| trajectory.pose(t0_s + (t1_s - t0_s) * k as f64 / (FLOW_SAMPLES - 1) as f64).inverse()).collect();
    let cameras: Vec<CameraFromSnapshot> = cameras_from_world
        .iter()
        .map(|camera_from_world| {
            let camera_from_snapshot = camera_from_world * snapshot.world_from_camera;
            CameraFromSnapshot {
                rotation: camera_from_snapshot.rotation.to_rotation_matrix().into_inner(),
                translation: camera_from_snapshot.translation.vector,
            }
        })
        .collect();
    let (ew, eh, m) = (margin.width, margin.height, margin.margin_px);
    let (need, largest_flow_px) = point_needs(inputs, &cameras, floor, global);
    let radius = (2.0 * largest_flow_px).ceil() as usize + 2;
    let dilated = dilate(&need, ew, eh, radius);
    // Within `border` of the extended grid's edge, points from beyond it may arrive.
    let border = ((global as f64 * config.max_motion_px_per_sample).ceil() as usize).max(radius);
    let mut steps = vec![0u32; n];
    steps.par_chunks_mut(w).enumerate().for_each(|(row, line)| {
        let r = row + m;
        for (col, value) in line.iter_mut().enumerate() {
            let c = col + m;
            *value = if r < border || c < border || r + border >= eh || c + border >= ew { global as u32 } else { dilated[r * ew + c] };
        }
    });
    for bounds in moving_bounds {
        let [u0, v0, u1, v1] = match image_of_box(camera, bounds, &cameras_from_world) {
            BoxImage::Hidden => continue,
            BoxImage::Bounded(image) => image,
            BoxImage::Unbounded => return vec![global as u32; n],
        };
        let r = radius as f64;
        let (c0, c1) = (((u0 - r).floor().max(0.0)) as usize, ((u1 + r).ceil().max(0.0) as usize).min(w));
        let (r0, r1) = (((v0 - r).floor().max(0.0)) as usize, ((v1 + r).ceil().max(0.0) as usize).min(h));
        for row in r0..r1 {
            steps[row * w + c0.min(c1)..row * w + c1].fill(global as u32);
        }
    }
    steps
}

/// Each extended-grid point's render count from its own motion over the interval (the
/// global count where its motion is unknown), and, in the same pass, the largest flow of all.
fn point_needs(inputs: &PlanInputs, cameras: &[CameraFromSnapshot], floor: usize, global: usize) -> (Vec<u32>, f64) {
    let PlanInputs { config, camera, margin, snapshot, .. } = *inputs;
    let (w, h) = (camera.width, camera.height);
    let (ew, m) = (margin.width, margin.margin_px);
    let segments = (FLOW_SAMPLES - 1) as f64;
    // z of an extended-grid pixel: the image's, or the ring's.
    let depth_at = |i: usize| {
        let (row, col) = (i / ew, i % ew);
        if (m..m + h).contains(&row) && (m..m + w).contains(&col) {
            snapshot.depth_m[(row - m) * w + col - m]
        } else {
            snapshot.margin_depth_m.get(margin.ring_slot[i] as usize).copied().unwrap_or(f32::NAN)
        }
    };
    let mut need = vec![0u32; ew * margin.height];
    let largest_flow_px = need
        .par_chunks_mut(ew)
        .enumerate()
        .map(|(row, line)| {
            let mut largest = 0.0f64;
            for (col, value) in line.iter_mut().enumerate() {
                let i = row * ew + col;
                let motion = margin.rays[i].as_ref().and_then(|ray| point_motion(camera, ray, depth_at(i), cameras));
                *value = match motion {
                    Some(motion) => {
                        largest = largest.max(motion.path_px);
                        ((segments * motion.largest_segment_px / config.max_motion_px_per_sample).ceil() as usize).clamp(floor, global)
                            as u32
                    }
                    None => global as u32,
                };
            }
            largest
        })
        .reduce(|| 0.0, f64::max);
    (need, largest_flow_px)
}

/// One interval's temporal sampling.
pub struct SamplingPlan {
    /// Renders of the global (fine) grid.
    pub global: usize,
    /// Each pixel's steps.
    pub steps: Vec<u32>,
    /// Grid times, the first the focal plane's current time.
    pub times: Vec<f64>,
    /// Poses at `times` (the first at the readout start).
    pub poses: Vec<Pose>,
}

/// What the camera knows when it plans an interval.
pub struct PlanState<'a> {
    /// The last depth frame (None: none yet, the global count everywhere).
    pub last_depth: Option<&'a DepthSnapshot>,
    /// Nearest depth of the last frame, m (the global bound's).
    pub min_depth_m: f64,
    /// The focal plane's time when the interval starts (the previous interval's end), s.
    pub plane_time_s: f64,
}

/// The sampling plan of the interval from `readout`'s start to `t_next`: the global grid and
/// each pixel's steps (per-pixel where the last depth frame allows it). A pure function of its
/// inputs, so the camera may run it while it finishes an earlier frame.
pub fn plan_interval(rig: &CameraRig, config: &MicrobolometerConfig, state: &PlanState, readout: &Readout, t_next: f64) -> SamplingPlan {
    let camera = &rig.camera;
    let t_k = readout.first_row_s;
    let focal_px = camera.intrinsics[0].max(camera.intrinsics[1]);
    let half_diagonal_px = 0.5 * ((camera.width * camera.width + camera.height * camera.height) as f64).sqrt();
    let global = samples_for_interval(config, rig.trajectory, t_k, t_next, focal_px, half_diagonal_px, state.min_depth_m);
    let steps = match (state.last_depth, config.sampling) {
        (Some(snapshot), Sampling::PerPixel) => {
            let moving_bounds = rig.renderer.scene.moving_bounds(snapshot.time_s, t_next);
            let inputs =
                PlanInputs { config, camera, margin: &rig.margin, trajectory: rig.trajectory, snapshot, moving_bounds: &moving_bounds };
            per_pixel_steps(&inputs, t_k, t_next, global)
        }
        _ => vec![global as u32; camera.width * camera.height],
    };
    let n = global as u32;
    let mut times: Vec<f64> = (1..=n).map(|j| step_time(t_k, t_next, j, n)).collect();
    times.insert(0, state.plane_time_s);
    let poses: Vec<Pose> = std::iter::once(rig.trajectory.pose(t_k)).chain(times[1..].iter().map(|&t| rig.trajectory.pose(t))).collect();
    SamplingPlan { global, steps, times, poses }
}

/// Where a world box appears over the interval.
enum BoxImage {
    /// Every corner behind every camera pose: never in view.
    Hidden,
    /// Pixel bounding box [u0, v0, u1, v1].
    Bounded([f64; 4]),
    /// Partly behind the camera: its image is unbounded.
    Unbounded,
}

/// The image of a world box seen from each of `cameras_from_world`.
fn image_of_box(camera: &PinholeRadtan, bounds: &[Vector3<f64>; 2], cameras_from_world: &[Pose]) -> BoxImage {
    let mut image = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    let (mut behind, mut total) = (0, 0);
    for camera_from_world in cameras_from_world {
        for corner in 0..8 {
            let pick = |axis: usize| bounds[(corner >> axis) & 1][axis];
            let point_in_camera = camera_from_world * nalgebra::Point3::new(pick(0), pick(1), pick(2));
            total += 1;
            match camera.project(&point_in_camera.coords) {
                Some((u, v)) => image = [image[0].min(u), image[1].min(v), image[2].max(u), image[3].max(v)],
                None => behind += 1,
            }
        }
    }
    match behind {
        0 => BoxImage::Bounded(image),
        b if b == total => BoxImage::Hidden,
        _ => BoxImage::Unbounded,
    }
}

/// Largest value within a (2·radius + 1)² square, separably: rows, then (through a transpose)
/// columns. Each pass is van Herk / Gil-Werman's running maximum, three comparisons per value
/// whatever the radius; the plain window scan it replaced cost 2·radius + 1 per value and was
/// most of the plan at 640×512 (radius 50–100 px in fast motion; `isotherm bench` shows the
/// plan's share).
fn dilate(values: &[u32], w: usize, h: usize, radius: usize) -> Vec<u32> {
    let rows = max_along_rows(values, w, radius);
    let columns = max_along_rows(&transpose(&rows, w, h), h, radius);
    transpose(&columns, h, w)
}

/// Each row of a `w`-wide image replaced by its sliding maximum of radius `radius`.
fn max_along_rows(values: &[u32], w: usize, radius: usize) -> Vec<u32> {
    let mut out = vec![0u32; values.len()];
    out.par_chunks_mut(w).zip(values.par_chunks(w)).for_each(|(out, line)| sliding_max(line, radius, out));
    out
}

/// `image` (`w` wide, `h` high) transposed.
fn transpose(image: &[u32], w: usize, h: usize) -> Vec<u32> {
    let mut out = vec![0u32; image.len()];
    out.par_chunks_mut(h).enumerate().for_each(|(col, line)| {
        for (row, o) in line.iter_mut().enumerate() {
            *o = image[row * w + col];
        }
    });
    out
}

/// out[x] = max(line[x − radius ..= x + radius] ∩ line). The line is padded by `radius` zeros
/// on both sides (the values are counts ≥ 0, so the padding never wins) and cut into blocks of
/// k = 2·radius + 1; a window of k then spans at most two blocks, and its maximum is the
/// suffix maximum of its first block's part with the prefix maximum of its second's.
fn sliding_max(line: &[u32], radius: usize, out: &mut [u32]) {
    let (n, k) = (line.len(), 2 * radius + 1);
    let padded_len = n + 2 * radius;
    let at = |i: usize| if i < radius || i >= radius + n { 0 } else { line[i - radius] };
    let mut prefix = vec![0u32; padded_len];
    let mut suffix = vec![0u32; padded_len];
    for i in 0..padded_len {
        prefix[i] = if i % k == 0 { at(i) } else { prefix[i - 1].max(at(i)) };
    }
    for i in (0..padded_len).rev() {
        suffix[i] = if i + 1 == padded_len || (i + 1) % k == 0 { at(i) } else { suffix[i + 1].max(at(i)) };
    }
    for (x, o) in out.iter_mut().enumerate() {
        *o = suffix[x].max(prefix[x + 2 * radius]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraGeometryConfig;

    #[test]
    fn the_plan_ring_surrounds_the_image_and_its_rays_land_on_their_pixels() {
        let geometry = CameraGeometryConfig { width: 64, height: 48, ..Default::default() };
        let camera = PinholeRadtan::from_config(&geometry).unwrap();
        let centre: Vec<Vector3<f64>> = (0..64 * 48).map(|i| camera.ray((i % 64) as f64, (i / 64) as f64)).collect();
        let margin = PlanMargin::new(&camera, &centre, 4);
        assert_eq!((margin.margin_px, margin.width, margin.height), (4, 72, 56));
        assert_eq!(margin.ring.len(), 72 * 56 - 64 * 48, "every ring pixel of a mild lens is kept");
        for &(index, ray) in &margin.ring {
            let (u, v) = ((index % 72) as f64 - 4.0, (index / 72) as f64 - 4.0);
            assert!(!((0.0..64.0).contains(&u) && (0.0..48.0).contains(&v)), "({u}, {v}) is inside the image");
            let (pu, pv) = camera.project(&(ray * 2.0)).unwrap();
            assert!((pu - u).abs() < 1e-3 && (pv - v).abs() < 1e-3, "({u}, {v}) -> ({pu}, {pv})");
        }
        let none = PlanMargin::new(&camera, &centre, 0);
        assert_eq!((none.margin_px, none.width, none.height, none.ring.len()), (0, 64, 48, 0));
        // A lens whose model folds back beyond the image: the ring keeps only what inverts.
        let folded = PinholeRadtan::from_config(&CameraGeometryConfig { distortion: [-1.5, 0.0, 0.0, 0.0], ..geometry }).unwrap();
        let kept = PlanMargin::new(&folded, &centre, 4).ring.len();
        assert!(kept < 72 * 56 - 64 * 48, "{kept} ring pixels kept through a folding lens");
    }

    #[test]
    fn dilation_takes_the_largest_value_of_the_square_window() {
        let (w, h) = (7, 5);
        let mut values = vec![1u32; w * h];
        values[2 * w + 3] = 9;
        let out = dilate(&values, w, h, 1);
        for row in 0..h {
            for col in 0..w {
                let inside = row.abs_diff(2) <= 1 && col.abs_diff(3) <= 1;
                assert_eq!(out[row * w + col], if inside { 9 } else { 1 }, "({col}, {row})");
            }
        }
    }

    /// The window scan the running maximum replaced, as the reference.
    fn dilate_by_scanning(values: &[u32], w: usize, h: usize, radius: usize) -> Vec<u32> {
        let window = |lo: usize, hi: usize, f: &dyn Fn(usize) -> u32| (lo..hi).map(f).max().unwrap_or(0);
        let rows: Vec<u32> = (0..w * h)
            .map(|i| {
                let (row, col) = (i / w, i % w);
                window(col.saturating_sub(radius), (col + radius + 1).min(w), &|c| values[row * w + c])
            })
            .collect();
        (0..w * h)
            .map(|i| {
                let (row, col) = (i / w, i % w);
                window(row.saturating_sub(radius), (row + radius + 1).min(h), &|r| rows[r * w + col])
            })
            .collect()
    }

    #[test]
    fn running_maximum_equals_the_window_scan_at_every_radius() {
        let (w, h) = (37, 23);
        let values: Vec<u32> = (0..w * h).map(|i| ((i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 54) as u32).collect();
        for radius in [0, 1, 2, 3, 5, 11, 18, 22, 36, 37, 80] {
            assert_eq!(dilate(&values, w, h, radius), dilate_by_scanning(&values, w, h, radius), "radius {radius}");
        }
    }
}
