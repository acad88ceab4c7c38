//! The thermal camera chain, frame by frame: adaptive global-shutter renders feed the
//! microbolometer filter (read at rolling-shutter times), then gain and FPN, temporal noise,
//! defects and quantisation to counts; shutter corrections freeze the output. Writing the
//! results is `generate`'s job.

use crate::adc::Adc;
use crate::camera::{PinholeRadtan, RayTable};
use crate::error::{Result, SimError};
use crate::fpn::FixedPatternNoise;
use crate::gpu::{GpuCamera, IntervalPlan, ShutterSpan};
use crate::interval_source::IntervalSource;
use crate::microbolometer::{FocalPlane, Incident, Sampling};
use crate::noise::TemporalNoise;
use crate::nuc::{NucController, NucEvent, SensorTemperature};
use crate::radiometry::BandRadiance;
use crate::render::{RenderBackend, Renderer};
use crate::rolling_shutter::Readout;
use crate::scenario::CameraConfig;
use crate::scene::Scene;
use crate::sensor_chain::{SensorChain, SignalFrame};
use crate::temporal_sampling::{plan_interval, DepthSnapshot, PlanMargin, PlanState};
use crate::trajectory::Trajectory;
use isotherm_sequence::calibration::pose_to_matrix;
use isotherm_sequence::{CameraCalibration, Pose, ThermalCalibration};
use rayon::prelude::*;

/// The camera's geometry and renderer on its trajectory.
pub struct CameraRig<'a> {
    /// Intrinsics.
    pub camera: PinholeRadtan,
    /// Precomputed rays.
    pub rays: RayTable,
    /// The ring beyond the image whose depth the sampling plan also takes.
    pub margin: PlanMargin,
    /// Shading.
    pub renderer: Renderer<'a>,
    /// The trajectory.
    pub trajectory: &'a Trajectory,
}

impl CameraRig<'_> {
    /// Incident radiance of sub-pixel sample `sub` (pixel·spp + s).
    pub(crate) fn incident(&self, sub: usize, pose: &Pose, t_s: f64, render_index: u64) -> Incident {
        let subs = self.rays.samples.len() as u64;
        let dir = pose.rotation * self.rays.samples[sub];
        let hit = self.renderer.primary(&pose.translation.vector, &dir, t_s, render_index * subs + sub as u64);
        Incident { radiance: hit.radiance, surface: hit.surface }
    }

    fn render_pixel(&self, i: usize, pose: &Pose, t_s: f64, render_index: u64) -> f64 {
        let spp = self.rays.samples_per_pixel;
        (0..spp).map(|s| self.incident(i * spp + s, pose, t_s, render_index).radiance).sum::<f64>() / spp as f64
    }

    fn render_row(&self, row: usize, pose: &Pose, t_s: f64, render_index: u64, out: &mut [f64]) {
        let w = self.camera.width;
        for (col, value) in out.iter_mut().enumerate() {
            *value = self.render_pixel(row * w + col, pose, t_s, render_index);
        }
    }

    /// Sharp radiance with every row (and pixel) at its own readout time.
    pub fn render_rolling(&self, readout: &Readout, render_index: u64) -> Vec<f32> {
        let w = self.camera.width;
        let mut image = vec![0.0f32; w * self.camera.height];
        image.par_chunks_mut(w).enumerate().for_each(|(row, out)| {
            let mut values = vec![0.0; w];
            if readout.pixel_time_s == 0.0 {
                let t = readout.time_s(0, row);
                self.render_row(row, &self.trajectory.pose(t), t, render_index, &mut values);
            } else {
                for (col, value) in values.iter_mut().enumerate() {
                    let t = readout.time_s(col, row);
                    *value = self.render_pixel(row * w + col, &self.trajectory.pose(t), t, render_index);
                }
            }
            for (o, v) in out.iter_mut().zip(values) {
                *o = v as f32;
            }
        });
        image
    }

    /// Exact depth (z) of the plan's ring pixels ([`PlanMargin::ring`]), global shutter.
    pub fn render_margin_depth(&self, pose: &Pose, t_s: f64) -> Vec<f32> {
        self.margin
            .ring
            .par_iter()
            .map(|(_, ray)| (self.renderer.first_surface(&pose.translation.vector, &(pose.rotation * ray), t_s).0 * ray.z) as f32)
            .collect()
    }

    /// Exact depth (z) and incidence cosine at the pixel centres, global shutter (geometry
    /// only: no shading, no reflected rays).
    pub fn render_depth(&self, pose: &Pose, t_s: f64) -> (Vec<f32>, Vec<f32>) {
        let results: Vec<(f32, f32)> = self
            .rays
            .centre
            .par_iter()
            .map(|ray| {
                let (distance_m, cos_incidence) = self.renderer.first_surface(&pose.translation.vector, &(pose.rotation * ray), t_s);
                ((distance_m * ray.z) as f32, cos_incidence as f32)
            })
            .collect();
        results.into_iter().unzip()
    }
}

/// One simulated thermal frame.
pub struct ThermalFrame {
    /// Its readout schedule.
    pub readout: Readout,
    /// Frozen by a shutter correction (counts repeat the previous frame).
    pub frozen: bool,
    /// Microbolometer signal (radiance units) at each pixel's readout time.
    pub signal: Vec<f64>,
    /// FPN offsets applied, counts.
    pub offsets: Vec<f64>,
    /// The quantised counts.
    pub counts: Vec<u16>,
}

/// Where the focal plane is integrated.
enum Integrator {
    /// On the CPU's cores (f64).
    Cpu(FocalPlane),
    /// On a wgpu device (f32; [`crate::gpu`]).
    Gpu(Box<GpuCamera>),
}

/// The stateful camera: focal-plane filter, FPN, sensor temperature and NUC.
pub struct ThermalCamera<'a> {
    /// Geometry and renderer.
    pub rig: CameraRig<'a>,
    config: &'a CameraConfig,
    band: &'a BandRadiance,
    /// Gain, FPN, noise and quantisation.
    chain: SensorChain<'a>,
    sensor: SensorTemperature,
    nuc: NucController,
    plane: Integrator,
    render_index: u64,
    min_depth_m: f64,
    last_depth: Option<DepthSnapshot>,
    /// Renders of the global grid so far (`temporal_sampling`: pixels of a per-pixel plan take
    /// fewer; `primary_rays` counts the rays cast).
    pub renders: usize,
    /// Primary rays so far.
    pub primary_rays: u64,
    /// Wall time spent planning the temporal sampling, s (diagnostics, no output depends on it).
    pub plan_s: f64,
    /// Wall time spent rendering and integrating the focal plane, s (likewise; on the GPU
    /// backend: submitting the frame and waiting for it, its depth and sharp renders included).
    pub integrate_s: f64,
    /// Wall time of the CPU backend's exact depth render, s.
    pub depth_s: f64,
    /// Wall time of the CPU backend's sharp render, s.
    pub sharp_s: f64,
    /// Submitted frames not yet collected, oldest first (at most [`MAX_PENDING`]).
    pending: std::collections::VecDeque<PendingFrame>,
}

/// Frames submitted and not yet collected, at most: on the GPU backend, one being finished on
/// the CPU while the next renders on the device and a third is planned (see
/// [`ThermalCamera::submit`]).
pub const MAX_PENDING: usize = 3;

/// Exact z depth (∞ where the ray misses) and incidence cosine at the pixel centres.
type DepthImages = (Vec<f32>, Vec<f32>);

/// A frame between [`ThermalCamera::submit`] and [`ThermalCamera::collect`].
struct PendingFrame {
    k: usize,
    frozen: bool,
    readout: Readout,
    t_next: f64,
    t_mid_s: f64,
    mid_pose: Pose,
    sharp: bool,
    /// The shutter correction in force at the frame's start.
    event: NucEvent,
    /// The focal plane's drift since that correction at mid-readout, K.
    drift_k: f64,
    /// GPU backend: its exact depth, once read back.
    depth: Option<DepthImages>,
    /// GPU backend: the frame finished ahead of its collection, while a later frame was planned.
    finished: Option<CollectedFrame>,
}

/// A finished frame with its ground truth.
pub struct CollectedFrame {
    /// The thermal frame.
    pub frame: ThermalFrame,
    /// Mid-readout time, s.
    pub t_mid_s: f64,
    /// The camera pose at mid-readout.
    pub mid_pose: Pose,
    /// Exact z depth at the pixel centres at mid-readout (∞ where the ray misses).
    pub exact_z: Vec<f32>,
    /// Incidence cosine at the pixel centres.
    pub cos_incidence: Vec<f32>,
    /// Sharp radiance at every pixel's readout time, where asked for.
    pub sharp: Option<Vec<f32>>,
}

impl<'a> ThermalCamera<'a> {
    /// Sets the camera up in steady state on the t = 0 view.
    pub fn new(
        config: &'a CameraConfig,
        scene: &'a Scene,
        band: &'a BandRadiance,
        trajectory: &'a Trajectory,
        seed: u64,
        duration_s: f64,
    ) -> Result<Self> {
        let camera = PinholeRadtan::from_config(&config.geometry())?;
        let rays = RayTable::new(&camera, config.render.subpixel_grid);
        let margin_px = match (config.microbolometer.sampling, config.microbolometer.plan_margin_px, config.render.backend) {
            (Sampling::Global, _, _) => 0,
            (Sampling::PerPixel, Some(margin_px), _) => margin_px,
            (Sampling::PerPixel, None, RenderBackend::Cpu) => camera.width.div_ceil(16),
            (Sampling::PerPixel, None, RenderBackend::Wgpu) => 0,
        };
        let margin = PlanMargin::new(&camera, &rays.centre, margin_px);
        let renderer = Renderer::new(scene, band, config.render.clone(), seed);
        let rig = CameraRig { camera, rays, margin, renderer, trajectory };
        let adc = Adc::new(&config.adc, band)?;
        let n_pixels = camera.width * camera.height;
        let sensor = SensorTemperature::new(&config.sensor_temperature, duration_s + 1.0, seed)?;
        let nuc = NucController::new(&config.nuc, &sensor)?;
        let noise = TemporalNoise::new(&config.noise, n_pixels, seed)?;
        let initial_pose = trajectory.pose(0.0);
        let plane = match config.render.backend {
            RenderBackend::Cpu => {
                let initial: Vec<Incident> =
                    (0..rig.rays.samples.len()).into_par_iter().map(|sub| rig.incident(sub, &initial_pose, 0.0, 0)).collect();
                Integrator::Cpu(FocalPlane::new(camera.width, rig.rays.samples_per_pixel, config.microbolometer.tau_s, 0.0, initial))
            }
            RenderBackend::Wgpu => {
                let size = [camera.width, camera.height];
                let mut gpu = GpuCamera::new(scene, band, &rig.rays, &rig.margin, size, &config.render, &config.microbolometer)?;
                gpu.steady(&initial_pose, 0.0)?;
                Integrator::Gpu(Box::new(gpu))
            }
        };
        let fpn = FixedPatternNoise::new(&config.fpn, camera.width, camera.height, seed);
        Ok(Self {
            rig,
            config,
            band,
            chain: SensorChain::new(adc, fpn, noise, band, camera.width),
            sensor,
            nuc,
            plane,
            render_index: 1,
            min_depth_m: 0.3,
            last_depth: None,
            renders: 0,
            primary_rays: 0,
            plan_s: 0.0,
            integrate_s: 0.0,
            depth_s: 0.0,
            sharp_s: 0.0,
            pending: std::collections::VecDeque::new(),
        })
    }

    /// The last depth frame the sampling plan holds (the image's and the plan ring's z).
    pub fn last_depth(&self) -> Option<&DepthSnapshot> {
        self.last_depth.as_ref()
    }

    /// Radiance → counts of this camera.
    pub fn adc(&self) -> &Adc {
        &self.chain.adc
    }

    /// Shutter corrections so far.
    pub fn nuc_events(&self) -> usize {
        self.nuc.count
    }

    /// The published calibration of this camera.
    pub fn calibration(&self, camera_from_imu: &Pose, timeshift_s: f64) -> CameraCalibration {
        let (c, m, camera) = (self.config, &self.config.microbolometer, &self.rig.camera);
        CameraCalibration {
            camera_model: "pinhole".into(),
            intrinsics: camera.intrinsics,
            distortion_model: "radtan".into(),
            distortion_coeffs: camera.distortion,
            resolution: [camera.width, camera.height],
            t_cam_imu: pose_to_matrix(camera_from_imu),
            timeshift_cam_imu: timeshift_s,
            rostopic: "/cam0/image_raw".into(),
            thermal: ThermalCalibration {
                tau_s: m.tau_s,
                line_time_s: m.line_time_s,
                pixel_time_s: m.pixel_time_s,
                frame_rate_hz: c.rate_hz,
                adc_bits: c.adc.bits,
                counts_per_radiance: self.adc().gain,
                counts_offset: self.adc().offset,
                radiometry: self.adc().radiometry,
                netd_k: c.noise.netd_k,
                band_um: c.band.response.first().zip(c.band.response.last()).map_or(c.band.band_um, |(a, b)| [a[0], b[0]]),
            },
        }
    }

    /// The wgpu adapter the camera renders on (None: the CPU backend).
    pub fn gpu_adapter(&self) -> Option<&str> {
        match &self.plane {
            Integrator::Cpu(_) => None,
            Integrator::Gpu(camera) => Some(camera.adapter()),
        }
    }

    /// Starts frame `k` (readout starting at k / rate): the shutter controller steps to it and
    /// the frame's shutter and FPN state are kept for [`ThermalCamera::collect`]. On the CPU
    /// backend that is all (`collect` does the work, frame by frame). On the GPU backend the
    /// previous frame's depth is read (the plan needs it) and the frame's whole render — depth
    /// at mid-readout first, then the focal plane over the interval and, with `sharp`, the
    /// ground-truth sharp render — is queued on the device. Callers submit up to
    /// [`MAX_PENDING`] frames ahead: submit 0 and 1, then for each k: submit k + 2, collect k,
    /// write k. Submitting a frame while two wait also finishes the oldest of them (FPN, noise
    /// and counts) on the CPU while the new one is planned, and the device renders the middle
    /// one meanwhile, so the host's two per-frame jobs overlap each other and the device. The
    /// frames do not depend on how far ahead they are submitted.
    pub fn submit(&mut self, k: usize, sharp: bool) -> Result<()> {
        if self.pending.len() >= MAX_PENDING {
            return Err(SimError::OutOfOrder("a frame was submitted while three wait to be collected"));
        }
        let (c, m) = (self.config, &self.config.microbolometer);
        let (w, h) = (self.rig.camera.width, self.rig.camera.height);
        let t_k = k as f64 / c.rate_hz;
        let t_next = (k + 1) as f64 / c.rate_hz;
        let frozen = self.nuc.update(t_k, &self.sensor);
        let readout = Readout { first_row_s: t_k, line_time_s: m.line_time_s, pixel_time_s: m.pixel_time_s };
        let t_mid_s = readout.mid_s(w, h);
        let mid_pose = self.rig.trajectory.pose(t_mid_s);
        let event = self.nuc.current;
        let drift_k = self.nuc.drift_k(t_mid_s, &self.sensor);
        let frame = PendingFrame { k, frozen, readout, t_next, t_mid_s, mid_pose, sharp, event, drift_k, depth: None, finished: None };
        if matches!(self.plane, Integrator::Gpu(_)) {
            self.submit_to_gpu(&frame)?;
        }
        self.pending.push_back(frame);
        Ok(())
    }

    /// Plans `frame`'s interval — finishing the oldest pending frame meanwhile, when two are
    /// pending — and queues its depth, advance and sharp render on the device.
    fn submit_to_gpu(&mut self, frame: &PendingFrame) -> Result<()> {
        if let Some(previous) = self.pending.back().filter(|p| p.depth.is_none()) {
            let depth = self.read_gpu_depth((previous.mid_pose, previous.t_mid_s))?;
            if let Some(previous) = self.pending.back_mut() {
                previous.depth = depth;
            }
        }
        let Self { rig, config, band, chain, sensor, plane, last_depth, min_depth_m, pending, .. } = self;
        let Integrator::Gpu(gpu) = plane else { return Ok(()) };
        let (rig, band) = (&*rig, *band);
        let state = PlanState { last_depth: last_depth.as_ref(), min_depth_m: *min_depth_m, plane_time_s: gpu.time_s() };
        let plan_frame = || {
            let planning = std::time::Instant::now();
            let plan = plan_interval(rig, &config.microbolometer, &state, &frame.readout, frame.t_next);
            (plan, planning.elapsed().as_secs_f64())
        };
        let n_pending = pending.len();
        let ((plan, plan_s), finished) = match pending.front_mut().filter(|p| n_pending + 1 == MAX_PENDING && p.finished.is_none()) {
            Some(oldest) => {
                let (planned, finished) = rayon::join(plan_frame, || finish_on_gpu(gpu, chain, oldest));
                (planned, Some(finished?))
            }
            None => (plan_frame(), None),
        };
        let submitting = std::time::Instant::now();
        let plane_time_s = plan.times[0];
        let (event, t_next) = (frame.event, frame.t_next);
        let overlaps = event.start_s < t_next && event.end_s > plane_time_s;
        let shutter = overlaps.then(|| ShutterSpan {
            start_s: event.start_s,
            end_s: event.end_s,
            radiance_start: band.radiance(sensor.at(plane_time_s)),
            radiance_end: band.radiance(sensor.at(t_next)),
        });
        let advance = IntervalPlan {
            t_first_s: frame.readout.first_row_s,
            t_end_s: t_next,
            steps: &plan.steps,
            fine_steps: plan.global as u32,
            readout: &frame.readout,
            grid_times_s: &plan.times,
            grid_poses: &plan.poses,
            shutter,
        };
        gpu.submit_depth(&frame.mid_pose, frame.t_mid_s)?;
        gpu.submit_plane(&advance, frame.sharp.then_some((&frame.readout, rig.trajectory)))?;
        let submit_s = submitting.elapsed().as_secs_f64();
        if let (Some(oldest), Some((done, readback))) = (pending.front_mut(), finished) {
            oldest.finished = Some(done);
            self.account_readback(readback);
        }
        self.render_index += plan.global as u64 + u64::from(frame.sharp);
        self.renders += plan.global;
        self.plan_s += plan_s;
        self.integrate_s += submit_s;
        Ok(())
    }

    /// Adds a frame read back from the device to the ray count and the time spent waiting.
    fn account_readback(&mut self, readback: Readback) {
        self.primary_rays += readback.rays;
        self.integrate_s += readback.wait_s;
    }

    /// On the GPU backend, reads the queued depth render of the frame at `depth_at` (pose,
    /// time), if one is queued, and keeps it for the next frame's plan.
    fn read_gpu_depth(&mut self, depth_at: (Pose, f64)) -> Result<Option<DepthImages>> {
        let Integrator::Gpu(gpu) = &mut self.plane else { return Ok(None) };
        if !gpu.depth_pending() {
            return Ok(None);
        }
        let depth = gpu.read_depth()?;
        self.note_depth(&depth.z, depth.margin_z, depth_at);
        Ok(Some((depth.z, depth.cos_incidence)))
    }

    /// Keeps a frame's exact depth `z` and the ring's `margin_z` (taken from `depth_at` =
    /// (pose, time)) for the next frame's sampling plan and depth bound.
    fn note_depth(&mut self, z: &[f32], margin_z: Vec<f32>, depth_at: (Pose, f64)) {
        self.primary_rays += (z.len() + margin_z.len()) as u64;
        self.min_depth_m = f64::from(z.iter().copied().filter(|z| z.is_finite() && *z > 0.0).fold(f32::INFINITY, f32::min).min(50.0));
        self.last_depth =
            Some(DepthSnapshot { time_s: depth_at.1, world_from_camera: depth_at.0, depth_m: z.to_vec(), margin_depth_m: margin_z });
    }

    /// Finishes the oldest submitted frame: its signal (rendered now on the CPU backend, read
    /// back on the GPU), FPN, noise and counts, the exact depth (which also sets the next
    /// frame's sampling plan) and the sharp render. On the GPU backend a frame finished ahead
    /// (see [`ThermalCamera::submit`]) is returned as it is.
    pub fn collect(&mut self) -> Result<CollectedFrame> {
        let mut p = self.pending.pop_front().ok_or(SimError::OutOfOrder("no submitted frame to collect"))?;
        let done = if let Some(done) = p.finished.take() {
            done
        } else if matches!(self.plane, Integrator::Gpu(_)) {
            if p.depth.is_none() {
                // The last frame: no later submission has read its depth.
                p.depth = self.read_gpu_depth((p.mid_pose, p.t_mid_s))?;
            }
            let Integrator::Gpu(gpu) = &mut self.plane else { return Err(SimError::OutOfOrder("the GPU backend's frame")) };
            let (done, readback) = finish_on_gpu(gpu, &mut self.chain, &mut p)?;
            self.account_readback(readback);
            done
        } else {
            self.finish_on_cpu(&p)
        };
        if done.sharp.is_some() {
            self.primary_rays += self.rig.rays.samples.len() as u64;
        }
        Ok(done)
    }

    /// The CPU backend's frame: the focal plane over the interval, the exact depth, the sharp
    /// render and the sensor chain.
    fn finish_on_cpu(&mut self, p: &PendingFrame) -> CollectedFrame {
        let signal = self.integrate_on_cpu(&p.readout, p.t_next, p.event);
        let depth_started = std::time::Instant::now();
        let (z, cos) = self.rig.render_depth(&p.mid_pose, p.t_mid_s);
        let margin_z = self.rig.render_margin_depth(&p.mid_pose, p.t_mid_s);
        self.note_depth(&z, margin_z, (p.mid_pose, p.t_mid_s));
        let sharp_started = std::time::Instant::now();
        self.depth_s += (sharp_started - depth_started).as_secs_f64();
        let sharp = p.sharp.then(|| self.rig.render_rolling(&p.readout, self.render_index));
        self.render_index += u64::from(p.sharp);
        self.sharp_s += sharp_started.elapsed().as_secs_f64();
        finish(&mut self.chain, p, signal, sharp, (z, cos))
    }

    /// Runs the CPU focal plane over [readout start, t_next) and returns each pixel's signal.
    fn integrate_on_cpu(&mut self, readout: &Readout, t_next: f64, event: NucEvent) -> Vec<f64> {
        let planning = std::time::Instant::now();
        let Integrator::Cpu(plane) = &mut self.plane else { unreachable!("the CPU backend's integration") };
        let state = PlanState { last_depth: self.last_depth.as_ref(), min_depth_m: self.min_depth_m, plane_time_s: plane.time_s() };
        let mut plan = plan_interval(&self.rig, &self.config.microbolometer, &state, readout, t_next);
        self.plan_s += planning.elapsed().as_secs_f64();
        let integrating = std::time::Instant::now();
        let t_k = readout.first_row_s;
        let (sensor, band) = (&self.sensor, self.band);
        let n = plan.global as u32;
        self.render_index += u64::from(n);
        self.renders += plan.global;
        let mut signal = vec![f64::NAN; self.rig.camera.width * self.rig.camera.height];
        let shutter = |t: f64| event.covers(t).then(|| band.radiance(sensor.at(t)));
        let first_render_index = self.render_index - u64::from(n);
        let steps = std::mem::take(&mut plan.steps);
        let source = IntervalSource::new(&self.rig, plan, first_render_index, &shutter, (t_k, t_next));
        let samples_before = plane.samples_taken();
        plane.advance(t_k, t_next, &steps, n, readout, &source, &mut signal);
        self.primary_rays += plane.samples_taken() - samples_before;
        self.integrate_s += integrating.elapsed().as_secs_f64();
        signal
    }

    /// Device time of the GPU backend's advances and sharp renders so far, s, from timestamps
    /// (None: the CPU backend, or a device without timestamps).
    pub fn gpu_kernel_s(&self) -> Option<f64> {
        match &self.plane {
            Integrator::Cpu(_) => None,
            Integrator::Gpu(camera) => camera.kernel_s(),
        }
    }

    /// Rays spent locating edge crossings so far (included in `primary_rays`).
    pub fn edge_probes(&self) -> u64 {
        match &self.plane {
            Integrator::Cpu(plane) => plane.edge_probes(),
            Integrator::Gpu(camera) => camera.edge_probes(),
        }
    }
}

/// A frame read back from the device: its rays and the time spent waiting for it.
struct Readback {
    rays: u64,
    wait_s: f64,
}

/// Reads frame `p`'s focal plane (and sharp render) back from the device and runs the sensor
/// chain on it.
fn finish_on_gpu(gpu: &mut GpuCamera, chain: &mut SensorChain, p: &mut PendingFrame) -> Result<(CollectedFrame, Readback)> {
    let waiting = std::time::Instant::now();
    let samples_before = gpu.samples_taken();
    let (signal, sharp) = gpu.collect_plane()?;
    let readback = Readback { rays: gpu.samples_taken() - samples_before, wait_s: waiting.elapsed().as_secs_f64() };
    let depth = p.depth.take().ok_or(SimError::OutOfOrder("a frame's depth was not read back"))?;
    Ok((finish(chain, p, signal, sharp, depth), readback))
}

/// The sensor chain on frame `p`'s signal, and the collected frame.
fn finish(chain: &mut SensorChain, p: &PendingFrame, signal: Vec<f64>, sharp: Option<Vec<f32>>, depth: DepthImages) -> CollectedFrame {
    let input = SignalFrame { k: p.k, frozen: p.frozen, signal: &signal, event: p.event, drift_k: p.drift_k };
    let counts = chain.counts(&input);
    let frame = ThermalFrame { readout: p.readout, frozen: p.frozen, signal, offsets: counts.offsets, counts: counts.counts };
    let (exact_z, cos_incidence) = depth;
    CollectedFrame { frame, t_mid_s: p.t_mid_s, mid_pose: p.mid_pose, exact_z, cos_incidence, sharp }
}
