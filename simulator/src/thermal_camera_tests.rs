//! The camera's submit / collect protocol: the frames do not depend on how far ahead frames are
//! submitted, and calls out of order are errors.

use crate::error::SimError;
use crate::generate::{load_scene, load_trajectory};
use crate::radiometry::BandRadiance;
use crate::scenario::LoadedScenario;
use crate::thermal_camera::ThermalCamera;
use std::path::Path;

/// 9 frames of 32×24 on the office orbit, a shutter correction every 0.1 s (frozen frames).
const SCENARIO: &str = r#"name = "pipeline"
seed = 3
duration_s = 0.3

[scene]
file = "builtin:office"

[trajectory]
speed = "fast"

[trajectory.orbit]
center_m = [0.0, 0.0, 0.9]
radius_m = 2.2
height_m = 1.5
period_s = 20.0

[camera]
width = 32
height = 24

[camera.nuc]
interval_s = 0.1
freeze_s = 0.04

[depth]
enabled = true
"#;

/// The plan ring both backends take in these tests (the CPU backend's default at 32 px).
const PLAN_MARGIN: &str = "[camera.microbolometer]\nplan_margin_px = 2\n";

/// What a collected frame holds, compared bit for bit.
#[derive(Debug, PartialEq)]
struct FrameOutputs {
    counts: Vec<u16>,
    signal_bits: Vec<u64>,
    depth_m: Vec<f32>,
    sharp: Vec<f32>,
}

/// Every frame's outputs on `backend` ("cpu" or "wgpu"), submitting `ahead` frames before
/// collecting (1: frame by frame; 3: the generator's order).
fn frames(backend: &str, ahead: usize) -> Vec<FrameOutputs> {
    with_camera(backend, |camera| frames_of(camera, ahead))
}

/// Runs `f` on a camera of [`SCENARIO`] rendering on `backend`.
fn with_camera<T>(backend: &str, f: impl FnOnce(&mut ThermalCamera) -> T) -> T {
    let text = format!("{SCENARIO}\n{PLAN_MARGIN}[camera.render]\nbackend = \"{backend}\"\n");
    let loaded = LoadedScenario::from_text(Path::new("pipeline.toml"), text).unwrap();
    let scenario = &loaded.scenario;
    let scene = load_scene(scenario, &loaded).unwrap();
    let trajectory = load_trajectory(scenario, &loaded).unwrap();
    let band = BandRadiance::new(&scenario.camera.band);
    let mut camera = ThermalCamera::new(&scenario.camera, &scene, &band, &trajectory, scenario.seed, scenario.duration_s).unwrap();
    f(&mut camera)
}

/// The frames of `camera`, `ahead` submitted before each collection.
fn frames_of(camera: &mut ThermalCamera, ahead: usize) -> Vec<FrameOutputs> {
    let n = 9;
    let mut out = Vec::new();
    let mut submitted = 0;
    for _ in 0..n {
        while submitted < n && submitted < out.len() + ahead {
            camera.submit(submitted, true).unwrap();
            submitted += 1;
        }
        let c = camera.collect().unwrap();
        out.push(FrameOutputs {
            counts: c.frame.counts,
            signal_bits: c.frame.signal.iter().map(|s| s.to_bits()).collect(),
            depth_m: c.exact_z,
            sharp: c.sharp.unwrap(),
        });
    }
    assert!(camera.nuc_events() >= 2, "the scenario exercises shutter corrections");
    out
}

/// The frames of `ahead` = 1, 2 and 3 on `backend`, compared bit for bit.
fn assert_independent_of_submission(backend: &str) {
    let one = frames(backend, 1);
    assert_eq!(one.len(), 9);
    for ahead in [2, 3] {
        for (k, (a, b)) in one.iter().zip(&frames(backend, ahead)).enumerate() {
            assert!(a == b, "{backend}: frame {k} differs submitted {ahead} ahead");
        }
    }
}

#[test]
fn frames_are_the_same_whether_submitted_one_two_or_three_ahead() {
    assert_independent_of_submission("cpu");
}

/// On the GPU backend three ahead finishes a frame while the next is planned: the frames stay
/// those of the frame-by-frame loop (lavapipe in CI).
#[test]
fn gpu_frames_are_the_same_whether_submitted_one_two_or_three_ahead() {
    assert_independent_of_submission("wgpu");
}

/// The plan ring's depth after two frames on `backend`.
fn ring_depth(backend: &str) -> Vec<f32> {
    with_camera(backend, |camera| {
        for k in 0..2 {
            camera.submit(k, false).unwrap();
            camera.collect().unwrap();
        }
        camera.last_depth().unwrap().margin_depth_m.clone()
    })
}

/// The depth beyond the image that the sampling plan reads comes from the GPU's depth kernel
/// on that backend: it equals the CPU's within f32 rounding (lavapipe in CI).
#[test]
fn the_gpu_renders_the_plan_ring_as_the_cpu_does() {
    let (cpu, gpu) = (ring_depth("cpu"), ring_depth("wgpu"));
    // 32×24 with a 2-pixel ring: 36 × 28 − 32 × 24 pixels.
    assert_eq!(cpu.len(), 36 * 28 - 32 * 24);
    assert_eq!(gpu.len(), cpu.len());
    let finite = cpu.iter().filter(|z| z.is_finite()).count();
    assert!(finite > cpu.len() / 2, "{finite} of {} ring rays hit the office", cpu.len());
    let apart = cpu.iter().zip(&gpu).filter(|(a, b)| !(a == b || (*a - *b).abs() <= 1e-4 * a.abs())).count();
    assert!(apart <= cpu.len() / 100, "{apart} of {} ring depths differ", cpu.len());
}

#[test]
fn collecting_before_submitting_or_submitting_four_ahead_is_an_error() {
    with_camera("cpu", |camera| {
        assert!(matches!(camera.collect(), Err(SimError::OutOfOrder(_))));
        for k in 0..3 {
            camera.submit(k, false).unwrap();
        }
        assert!(matches!(camera.submit(3, false), Err(SimError::OutOfOrder(_))));
        for _ in 0..3 {
            assert!(camera.collect().is_ok());
        }
        assert!(matches!(camera.collect(), Err(SimError::OutOfOrder(_))));
    });
}
