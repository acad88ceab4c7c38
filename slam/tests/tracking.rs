//! Tracking recovers a known camera motion: a map is built from one synthetic keyframe (a
//! wall and boxes with warm and cold patches), the "observed" frame is rendered from a moved
//! camera, and GE-KLT (and the photometric baseline) must find the motion from the previous
//! pose.

use isotherm_sequence::Pose;
use isotherm_slam::frontend::ge_klt::GeKltParams;
use isotherm_slam::mapping::map_state::{Keyframe, MapState, MappingParams};
use isotherm_slam::mapping::rendering_modules::MapRenderer;
use isotherm_slam::pi_eat::gaps;
use isotherm_slam::pi_eat::photometric::{track_photometric, PhotometricParams};
use isotherm_slam::pi_eat::tracking::{render_to_u8, track, TrackingFrame, TrackingParams};
use isotherm_slam::raster::CpuRasterizer;
use isotherm_slam::{GaussianMap, Intrinsics, View};
use nalgebra::{Translation3, UnitQuaternion};

const W: usize = 160;
const H: usize = 128;

/// Depth and intensity of a ray-cast scene: a wall at z = 3 with a checker of warm and cold
/// tiles, a box face at z = 2 in front of it, a floor and a side wall (so that depth alone
/// constrains every direction).
fn keyframe_images(intr: &Intrinsics) -> (Vec<f32>, Vec<f32>) {
    let mut target = vec![0.0f32; W * H];
    let mut depth = vec![0.0f32; W * H];
    for y in 0..H {
        for x in 0..W {
            let (xn, yn) = ((x as f64 + 0.5 - intr.cx) / intr.fx, (y as f64 + 0.5 - intr.cy) / intr.fy);
            let (mut z, mut v) = (3.0, 0.0);
            let (px, py) = (xn * 3.0, yn * 3.0);
            let tile = ((px / 0.35).floor() as i64 + (py / 0.35).floor() as i64).rem_euclid(2);
            v += if tile == 0 { 0.3 } else { 0.6 };
            let (bx, by) = (xn * 2.0, yn * 2.0);
            if (-0.5..0.1).contains(&bx) && (-0.2..0.4).contains(&by) {
                z = 2.0;
                v = 0.9;
            }
            // A floor 0.5 m below the camera (y down) and a side wall at x = −0.9 m.
            if yn > 0.0 && 0.5 / yn < z {
                z = 0.5 / yn;
                v = if ((xn * z / 0.3).floor() as i64 + (z / 0.3).floor() as i64).rem_euclid(2) == 0 { 0.15 } else { 0.45 };
            }
            if xn < 0.0 && -0.9 / xn < z {
                z = -0.9 / xn;
                v = if ((yn * z / 0.25).floor() as i64 + (z / 0.25).floor() as i64).rem_euclid(2) == 0 { 0.7 } else { 0.35 };
            }
            target[y * W + x] = v as f32;
            depth[y * W + x] = z as f32;
        }
    }
    (target, depth)
}

fn setup() -> (GaussianMap<f32>, View) {
    let intr = Intrinsics::from_hfov(W, H, 60.0);
    let (target, depth_m) = keyframe_images(&intr);
    let kf = Keyframe {
        id: 0,
        frame_index: 0,
        timestamp_ns: 0,
        camera_from_world: Pose::identity(),
        target,
        depth_m,
        visible: vec![],
        median_depth_m: 3.0,
    };
    let mut state = MapState::default();
    let params = MappingParams { init_stride: 1, init_opacity: 0.95, ..Default::default() };
    state.densify(&kf, &intr, None, &params, 0);
    (state.map, View { intrinsics: intr, camera_from_world: Pose::identity() })
}

fn moved() -> Pose {
    Pose::from_parts(Translation3::new(0.04, -0.025, 0.03), UnitQuaternion::from_euler_angles(0.01, -0.015, 0.008))
}

/// The frame the camera sees from `truth`: the map's own render and its depth.
fn observe(map: &GaussianMap<f32>, view: &View, truth: &Pose) -> (Vec<f32>, TrackingFrame) {
    let observed = CpuRasterizer.render(map, &View { camera_from_world: *truth, ..*view });
    let depth: Vec<f32> = observed.depth.iter().zip(&observed.opacity).map(|(d, o)| if *o > 0.5 { d / o } else { f32::NAN }).collect();
    let frame = TrackingFrame::new(
        render_to_u8(&observed),
        depth,
        &view.intrinsics,
        TrackingParams::default().depth_stride,
        &GeKltParams::default(),
    );
    (observed.intensity, frame)
}

fn errors(a: &Pose, b: &Pose) -> (f64, f64) {
    let d = a * b.inverse();
    (d.translation.vector.norm(), d.rotation.angle().to_degrees())
}

#[test]
fn ge_klt_tracking_recovers_a_known_motion() {
    let (map, view) = setup();
    let truth = moved();
    let (target, frame) = observe(&map, &view, &truth);
    let ge = GeKltParams::default();
    let start = Pose::identity();
    let (t0, r0) = errors(&start, &truth);
    let result =
        track(&map, &MapRenderer::default(), &view, &frame, &start, &TrackingParams { outer_iterations: 3, ..Default::default() }, &ge)
            .unwrap();
    let (t, r) = errors(&result.camera_from_world, &truth);
    assert!(result.inliers > 100 && !result.lost, "{} inliers, {:?}", result.inliers, result.stats);
    assert!(t < 0.1 * t0 && t < 3e-3 && r < 0.1 * r0, "from {t0:.4} m {r0:.3}° to {t:.5} m {r:.4}°");
    // Edges alone (no depth term) also converge.
    let edges_only = track(
        &map,
        &MapRenderer::default(),
        &view,
        &frame,
        &start,
        &TrackingParams { lambda_geo: 0.0, outer_iterations: 3, ..Default::default() },
        &ge,
    )
    .unwrap();
    let (t, r) = errors(&edges_only.camera_from_world, &truth);
    assert!(t < 0.25 * t0 && r < 0.25 * r0, "edges only: {t:.5} m {r:.4}°");
    // And the photometric baseline.
    let photo = track_photometric(
        &map,
        &MapRenderer::default(),
        &view,
        &target,
        &frame.depth_m,
        &start,
        &PhotometricParams { iterations: 150, ..Default::default() },
    )
    .unwrap();
    let (t, r) = errors(&photo.camera_from_world, &truth);
    assert!(t < 0.5 * t0 && r < 0.5 * r0, "photometric: {t:.5} m {r:.4}°");
}

#[test]
fn depth_only_tracking_recovers_a_known_motion() {
    let (map, view) = setup();
    let truth = moved();
    let (_, frame) = observe(&map, &view, &truth);
    let ge = GeKltParams::default();
    let start = Pose::identity();
    let (t0, r0) = errors(&start, &truth);
    let result = track(
        &map,
        &MapRenderer::default(),
        &view,
        &frame,
        &start,
        &TrackingParams { lambda_ge_klt: 0.0, outer_iterations: 3, ..Default::default() },
        &ge,
    )
    .unwrap();
    let (t, r) = errors(&result.camera_from_world, &truth);
    assert!(t < 0.25 * t0 && r < 0.25 * r0, "depth only: from {t0:.4} m {r0:.3}° to {t:.5} m {r:.4}°");
}

#[test]
fn depth_only_tracking_recovers_motion_along_the_optical_axis() {
    let (map, view) = setup();
    for truth in [
        Pose::from_parts(Translation3::new(0.0, 0.0, 0.04), UnitQuaternion::identity()),
        Pose::from_parts(Translation3::new(0.0, 0.0, -0.04), UnitQuaternion::identity()),
    ] {
        let (_, frame) = observe(&map, &view, &truth);
        let ge = GeKltParams::default();
        let result = track(
            &map,
            &MapRenderer::default(),
            &view,
            &frame,
            &Pose::identity(),
            &TrackingParams { lambda_ge_klt: 0.0, outer_iterations: 3, ..Default::default() },
            &ge,
        )
        .unwrap();
        let (t, r) = errors(&result.camera_from_world, &truth);
        eprintln!("z motion {:?}: -> {:?}", truth.translation.vector.z, result.camera_from_world.translation.vector);
        assert!(t < 4e-3 && r < 0.1, "{t:.5} m {r:.4}°");
    }
}

/// The search of `pi_eat::gaps` with the real tracker, scored as relocalisation scores.
struct Search<'a> {
    map: &'a GaussianMap<f32>,
    view: View,
    frame: &'a TrackingFrame,
    target: &'a [f32],
}

impl gaps::Searcher for Search<'_> {
    type Solution = isotherm_slam::pi_eat::tracking::TrackResult;

    fn residual(&self, camera_from_world: &Pose) -> f64 {
        let r = CpuRasterizer.render(self.map, &View { camera_from_world: *camera_from_world, ..self.view });
        let terms = (0..self.target.len()).filter(|&i| self.frame.depth_m[i] > 0.0).map(|i| match r.opacity[i] > 0.5 {
            true => {
                ((r.depth[i] / r.opacity[i] - self.frame.depth_m[i]).abs() / self.frame.depth_m[i]
                    + (r.intensity[i] - self.target[i]).abs()) as f64
            }
            false => 1.0,
        });
        let (sum, n) = terms.fold((0.0, 0), |(s, n), t| (s + t, n + 1));
        sum / n as f64
    }

    fn solve(&self, start: &Pose) -> Option<Self::Solution> {
        let params = TrackingParams::default();
        let r = track(self.map, &MapRenderer::default(), &self.view, self.frame, start, &params, &GeKltParams::default()).unwrap();
        // Accepted as relocalisation accepts a start: not lost, within 5× the jump allowance.
        let (jump_m, jump_deg) = errors(&r.camera_from_world, start);
        (!r.lost && jump_m <= 5.0 * params.max_jump_m && jump_deg <= 5.0 * params.max_jump_deg).then_some(r)
    }

    fn key(&self, r: &Self::Solution) -> (Pose, [usize; 2]) {
        (r.camera_from_world, [r.inliers, r.depth_residuals])
    }
}

/// A prediction 30 cm and 10° off (a time gap mispredicted): the coarse-to-fine search of
/// `pi_eat::gaps` recovers the pose on the static map where the solve from the prediction
/// alone does not.
#[test]
fn the_gap_search_recovers_from_a_30_cm_10_degree_offset() {
    let (map, view) = setup();
    let truth = moved();
    let (target, frame) = observe(&map, &view, &truth);
    let offset = Pose::from_parts(Translation3::new(0.3, 0.0, 0.0), UnitQuaternion::from_euler_angles(0.0, 10f64.to_radians(), 0.0));
    let prediction = offset * truth;
    let (t0, r0) = errors(&prediction, &truth);
    assert!((t0 - 0.3).abs() < 0.06 && (r0 - 10.0).abs() < 0.1, "{t0} m {r0}°");
    let direct =
        track(&map, &MapRenderer::default(), &view, &frame, &prediction, &TrackingParams::default(), &GeKltParams::default()).unwrap();
    let (t, r) = errors(&direct.camera_from_world, &truth);
    assert!(t > 0.05 || r > 2.0, "the solve from the prediction alone already converges ({t:.4} m {r:.3}°): the test means nothing");
    let search = Search { map: &map, view, frame: &frame, target: &target };
    let found = gaps::search(&search, &prediction, [0.3, 10.0]).expect("a hypothesis converges");
    let (t, r) = errors(&found.camera_from_world, &truth);
    assert!(t < 0.01 && r < 0.5, "search: {t:.4} m {r:.3}° from {t0:.3} m {r0:.2}°");
}
