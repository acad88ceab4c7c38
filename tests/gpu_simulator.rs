//! The simulator's wgpu backend (`[camera.render] backend = "wgpu"`) against its CPU backend,
//! on a real Vulkan device where there is one and on Mesa's software device lavapipe in CI
//! (`tests/run.sh` installs it; these tests fail, never skip, without an adapter):
//! - the microbolometer signal (τ blur, rolling shutter, per-pixel temporal sampling, edge
//!   bisection), the sharp radiance and the depth equal the CPU's within 1e-4 relative on the
//!   office (a handheld orbit with warm monitors, mirrors, a thin hot pipe), on a procedural room
//!   through shutter corrections and on a textured wall with a moving heated ball: median
//!   ≤ 1e-6, 99.9th percentile ≤ 1e-4, at most 0.2 % of the pixels above 1e-4 (f32 rays on the
//!   other side of an edge crossing), none above 1e-2; the same rays and edge probes;
//! - the GPU's outputs are byte-identical across runs.

mod common;
use common::{files, office_orbit_scenario, TempDir};
use isotherm_sequence::{layout, Sequence};
use isotherm_sim::generate::{generate, GenerateOptions, GenerateSummary};

/// The medium handheld office orbit of the SLAM tests (1 s) on `scene_table`, rendered on
/// `backend`, with depth, a row time scaled to keep the 256-row readout, and no bag; both
/// backends take the CPU's default plan ring (wgpu's default has none), so their plans match.
fn scenario(scene_table: &str, backend: &str, size: [usize; 2]) -> String {
    let extra = format!(
        "[camera.microbolometer]\ntau_s = 0.008\nline_time_s = {}\nplan_margin_px = {}\n[camera.render]\nbackend = \"{backend}\"\n\
         [depth]\nenabled = true\n[output]\nrosbag = false\n",
        27.8e-6 * 256.0 / size[1] as f64,
        size[0].div_ceil(16)
    );
    office_orbit_scenario("gpu-vs-cpu", 1.0, [size[0] as u32, size[1] as u32], &extra)
        .replace("[scene]\nfile = \"builtin:office\"", scene_table)
}

fn run(dir: &TempDir, name: &str, text: &str, frames: usize) -> (Sequence, GenerateSummary) {
    let path = dir.write(&format!("{name}.toml"), text);
    let loaded = isotherm::harness::scenario::HarnessScenario::load(&path).unwrap().loaded;
    let out = dir.path().join(name);
    let summary =
        generate(&loaded, &GenerateOptions { out: out.clone(), force: true, seed: None, frames: Some(frames) }, &|_, _| {}).unwrap();
    (Sequence::open(&out).unwrap(), summary)
}

/// Relative differences of two images: (median, 99.9th percentile, largest, fraction above 1e-4).
fn relative(a: &[f32], b: &[f32]) -> (f64, f64, f64, f64) {
    let mut d: Vec<f64> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (f64::from(*x) - f64::from(*y)).abs() / f64::from(y.abs()).max(1e-12))
        .collect();
    assert!(d.len() * 10 > a.len() * 9, "fewer than 90 % of the pixels are finite in both");
    d.sort_by(f64::total_cmp);
    let above = d.iter().filter(|v| **v > 1e-4).count() as f64 / d.len() as f64;
    (d[d.len() / 2], d[(d.len() * 999) / 1000], d[d.len() - 1], above)
}

/// CPU against GPU over `frames` frames of `scene_table` (+ `extra` tables); returns the GPU
/// sequence's folder.
fn compare(dir: &TempDir, scene_table: &str, extra: &str, label: &str, frames: usize) -> std::path::PathBuf {
    let size = [96, 72];
    let (cpu, cpu_summary) = run(dir, "cpu", &(scenario(scene_table, "cpu", size) + extra), frames);
    let (gpu, gpu_summary) = run(dir, "gpu", &(scenario(scene_table, "wgpu", size) + extra), frames);
    eprintln!("{label}: rays CPU {} GPU {}, NUC frames {}", cpu_summary.primary_rays, gpu_summary.primary_rays, gpu_summary.nuc_frames);
    for k in (1..frames).step_by(2) {
        for folder in [layout::GT_SIGNAL_DIR, layout::GT_RADIANCE_DIR, layout::GT_DEPTH_DIR] {
            let a = gpu.groundtruth_image(folder, k).unwrap().data;
            let b = cpu.groundtruth_image(folder, k).unwrap().data;
            let (median, p999, max, above) = relative(&a, &b);
            eprintln!(
                "{label} frame {k} {folder}: median {median:.1e}, 99.9 % {p999:.1e}, max {max:.1e}, above 1e-4 {:.3} %",
                100.0 * above
            );
            assert!(median < 1e-6, "{label} frame {k} {folder}: median relative difference {median}");
            assert!(p999 < 1e-4, "{label} frame {k} {folder}: 99.9th percentile {p999}");
            assert!(above <= 0.002, "{label} frame {k} {folder}: {:.3} % of pixels differ by more than 1e-4", 100.0 * above);
            assert!(max < 1e-2, "{label} frame {k} {folder}: largest relative difference {max}");
        }
    }
    assert_eq!(gpu_summary.primary_rays, cpu_summary.primary_rays, "{label}: the backends cast different numbers of rays");
    assert_eq!(gpu_summary.edge_probes, cpu_summary.edge_probes, "{label}: the backends bisected different edges");
    assert_eq!(gpu_summary.nuc_frames, cpu_summary.nuc_frames);
    dir.path().join("gpu")
}

/// The office orbit (mirror window and desk legs, a thin hot pipe, noise and gradient fields),
/// and the GPU's output byte-identical across two runs.
#[test]
fn gpu_frames_equal_cpu_frames_on_the_office_and_repeat_byte_for_byte() {
    let dir = TempDir::new("gpu-sim-office");
    let first = compare(&dir, "[scene]\nfile = \"builtin:office\"", "", "office", 8);
    let again = dir.path().join("gpu-again");
    std::fs::rename(&first, &again).unwrap();
    run(&dir, "gpu", &scenario("[scene]\nfile = \"builtin:office\"", "wgpu", [96, 72]), 8);
    let (a, b) = (files(&again), files(&first));
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 20);
    for (fa, fb) in a.iter().zip(&b) {
        assert_eq!(fa.strip_prefix(&again).unwrap(), fb.strip_prefix(&first).unwrap());
        assert!(std::fs::read(fa).unwrap() == std::fs::read(fb).unwrap(), "{} differs between two GPU runs", fa.display());
    }
}

/// A procedural room with shutter corrections every 0.15 s (the shutter's radiance on the
/// focal plane, and the frames after it opens).
#[test]
fn gpu_frames_equal_cpu_frames_on_a_procedural_room_through_shutter_corrections() {
    let dir = TempDir::new("gpu-sim-room");
    compare(&dir, "[scene]\n[scene.procedural_room]\nseed = 6", "[camera.nuc]\ninterval_s = 0.15\nfreeze_s = 0.06\n", "room", 12);
}

/// A 16-bit temperature texture on a wall and a heated ball moving in front of it: the
/// texture, motion and heating paths of the kernels.
#[test]
fn gpu_frames_equal_cpu_frames_on_a_textured_wall_with_a_moving_ball() {
    let dir = TempDir::new("gpu-sim-texture");
    let (w, h) = (64usize, 48usize);
    let data: Vec<u16> = (0..w * h).map(|i| (((i % w) * 977 + (i / w) * 613) % 65536) as u16).collect();
    isotherm_sequence::image_io::write_png16(&dir.path().join("wall.png"), &isotherm_sequence::GrayImageU16 { width: w, height: h, data })
        .unwrap();
    dir.write(
        "wall.toml",
        "[[object]]\nname = \"wall\"\nshape = \"plane\"\nsize_m = [8.0, 4.0]\nposition_m = [0.0, 3.0, 1.5]\nrotation_deg = [90.0, 0.0, 0.0]\n\
         material = { emissivity = 0.95, temperature = { kind = \"texture\", path = \"wall.png\", min_k = 290.0, max_k = 300.0, size_m = [8.0, 4.0] } }\n\
         [[object]]\nname = \"floor\"\nshape = \"plane\"\nsize_m = [10.0, 10.0]\nmaterial = { temperature = { kind = \"gradient\", value_k = 291.0, gradient_k_per_m = [0.2, 0.1, 0.0] } }\n\
         [[object]]\nname = \"ball\"\nshape = \"sphere\"\nradius_m = 0.3\nposition_m = [0.0, 2.0, 1.4]\n\
         material = { emissivity = 0.98, temperature = { value_k = 309.0 }, heating = { start_s = 0.1, delta_k = 3.0, time_constant_s = 0.5 } }\n\
         motion = { amplitude_m = [1.0, 0.0, 0.0], period_s = 1.5 }\n",
    );
    compare(&dir, "[scene]\nfile = \"wall.toml\"", "", "textured wall", 8);
}
