//! The thermal camera on a wgpu compute device (`[camera.render] backend = "wgpu"`): the scene,
//! the microbolometer's per-pixel integration over each frame interval (the CPU plan's steps,
//! edge bisection and fine-grid refinement), the rolling-shutter readout, the exact depth and
//! the sharp radiance, in WGSL (`shaders/sim_scene.wgsl`, `shaders/sim_camera.wgsl`).
//!
//! What stays on the CPU: the per-pixel sampling plan (`temporal_sampling`), the trajectory's
//! poses at the grid times (uploaded; the kernels interpolate between them exactly as the CPU's
//! `IntervalSource` does), the FPN, noise and quantisation. The focal plane's state lives on the
//! device between frames. Kernels run in f32 with times relative to each dispatch's base time;
//! every invocation writes only its own pixel, so runs are byte-identical.
//!
//! Not on the GPU: `reflection = "hemisphere"` (the scenario check refuses it).

mod buffers;
mod context;
mod scene_buffers;

use crate::camera::RayTable;
use crate::error::{Result, SimError};
use crate::microbolometer::MicrobolometerConfig;
use crate::radiometry::BandRadiance;
use crate::render::RenderConfig;
use crate::rolling_shutter::Readout;
use crate::scene::Scene;
use crate::temporal_sampling::PlanMargin;
use crate::trajectory::Trajectory;
use buffers::{filled, storage, Shared, Slot, SlotId, Timer, TIMER_BYTES};
use bytemuck::{Pod, Zeroable};
use context::{Context, Kernel};
use isotherm_sequence::Pose;
use scene_buffers::{ObjectRecord, SceneBuffers};
use std::sync::{Arc, OnceLock};

/// Side of the pixel tile of one workgroup (64 invocations, `shaders/sim_camera.wgsl`).
const TILE: usize = 8;

/// The process's device and compiled kernels, opened once: `generate --count` and the harness
/// make many cameras, and compiling the kernels takes seconds on some drivers (lavapipe).
fn shared_context() -> Result<Arc<Context>> {
    static CONTEXT: OnceLock<std::result::Result<Arc<Context>, String>> = OnceLock::new();
    let opened = CONTEXT.get_or_init(|| {
        Context::new().map(Arc::new).map_err(|e| match e {
            SimError::Gpu(message) => message,
            other => other.to_string(),
        })
    });
    opened.clone().map_err(SimError::Gpu)
}

/// Opens the device the wgpu backend uses and returns its adapter's name and type (an error
/// names what is missing).
pub fn probe() -> Result<String> {
    Ok(shared_context()?.adapter_name.clone())
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
struct Params {
    width: u32,
    height: u32,
    spp: u32,
    n_fine: u32,
    n_nodes: u32,
    n_static_shapes: u32,
    n_moving_shapes: u32,
    max_bounces: u32,
    t_start: f32,
    t_end: f32,
    first_row: f32,
    line_time: f32,
    pixel_time: f32,
    tau: f32,
    shutter_start: f32,
    shutter_end: f32,
    shutter_l0: f32,
    shutter_l1: f32,
    sky_zenith_k: f32,
    sky_horizon_k: f32,
    ground_k: f32,
    reflected_l: f32,
    air_l: f32,
    extinction: f32,
    band_len: u32,
    n_grid: u32,
    pose_per_pixel: u32,
    n_pixels: u32,
    n_ring: u32,
    pad: [u32; 3],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct GridPose {
    q: [f32; 4],
    p: [f32; 4],
}

fn grid_pose(pose: &Pose, t_rel_s: f64) -> GridPose {
    let q = pose.rotation.quaternion().coords;
    let p = pose.translation.vector;
    GridPose { q: [q.x as f32, q.y as f32, q.z as f32, q.w as f32], p: [p.x as f32, p.y as f32, p.z as f32, t_rel_s as f32] }
}

/// The shutter during an interval: it covers the array over [start_s, end_s) and radiates
/// `radiance_start` at the interval's start and `radiance_end` at its end (linear between:
/// the sensor temperature changes by microkelvin within a frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShutterSpan {
    /// Shutter closes, s.
    pub start_s: f64,
    /// Shutter opens, s.
    pub end_s: f64,
    /// Its radiance at the interval's start.
    pub radiance_start: f64,
    /// Its radiance at the interval's end.
    pub radiance_end: f64,
}

/// A depth render read back ([`GpuCamera::read_depth`]).
pub struct DepthRead {
    /// z at each pixel centre, m (∞: miss).
    pub z: Vec<f32>,
    /// Incidence cosine at each pixel centre.
    pub cos_incidence: Vec<f32>,
    /// z at each ring pixel of the plan ([`PlanMargin::ring`]).
    pub margin_z: Vec<f32>,
}

/// One frame interval's work for [`GpuCamera::submit_plane`].
pub struct IntervalPlan<'a> {
    /// Start of the interval's uniform steps (the frame's readout start), s.
    pub t_first_s: f64,
    /// End of the interval, s.
    pub t_end_s: f64,
    /// Steps of each pixel.
    pub steps: &'a [u32],
    /// Steps of the interval's global grid.
    pub fine_steps: u32,
    /// The readout schedule.
    pub readout: &'a Readout,
    /// Grid times (the first is the focal plane's current time) and the poses there.
    pub grid_times_s: &'a [f64],
    /// Poses at `grid_times_s`.
    pub grid_poses: &'a [Pose],
    /// The shutter, where a correction overlaps the interval.
    pub shutter: Option<ShutterSpan>,
}

/// The camera's rays, scene and focal plane on the device.
pub struct GpuCamera {
    ctx: Arc<Context>,
    steps: wgpu::Buffer,
    slots: [Slot; 3],
    base: Params,
    objects: Vec<ObjectRecord>,
    timing: Vec<scene_buffers::ObjectTiming>,
    n_pixels: usize,
    time_s: f64,
    samples_taken: u64,
    edge_probes: u64,
    /// Submitted focal-plane work not yet collected, oldest first (at most two frames).
    pending: std::collections::VecDeque<PendingPlane>,
    /// A submitted depth render not yet read.
    pending_depth: Option<wgpu::SubmissionIndex>,
    /// Parity of the next plane submission's readback buffers.
    parity: usize,
    timer: Option<Timer>,
    /// Device time of the collected advances and sharp renders, s (None: no timestamps).
    kernel_s: Option<f64>,
}

/// A frame's advance (and sharp render) on the device.
struct PendingPlane {
    submission: wgpu::SubmissionIndex,
    parity: usize,
    sharp: bool,
}

impl GpuCamera {
    /// Uploads the scene and the rays of a `size` = [width, height] camera.
    pub fn new(
        scene: &Scene,
        band: &BandRadiance,
        rays: &RayTable,
        margin: &PlanMargin,
        size: [usize; 2],
        render: &RenderConfig,
        sensor: &MicrobolometerConfig,
    ) -> Result<Self> {
        let ctx = shared_context()?;
        let packed = SceneBuffers::new(scene, band)?;
        let [width, height] = size;
        let tau_s = sensor.tau_s;
        let n_pixels = width * height;
        let spp = rays.samples_per_pixel;
        let env = &scene.environment;
        let base = Params {
            width: width as u32,
            height: height as u32,
            spp: spp as u32,
            n_nodes: packed.nodes.len() as u32,
            n_static_shapes: packed.n_static_shapes,
            n_moving_shapes: packed.shapes.len() as u32 - packed.n_static_shapes,
            max_bounces: render.max_bounces as u32,
            tau: tau_s as f32,
            shutter_start: 1.0,
            shutter_end: -1.0,
            sky_zenith_k: env.sky_zenith_k as f32,
            sky_horizon_k: env.sky_horizon_k as f32,
            ground_k: env.ground_k as f32,
            reflected_l: band.radiance(env.reflected_k()) as f32,
            air_l: band.radiance(env.air_temperature_k) as f32,
            extinction: env.extinction_per_m as f32,
            band_len: packed.band_len,
            n_pixels: n_pixels as u32,
            n_ring: margin.ring.len() as u32,
            ..Params::default()
        };
        if margin.ring.len() > 2 * n_pixels {
            return Err(SimError::Gpu(format!(
                "a {}-pixel plan ring does not fit the depth readback of {n_pixels} pixels",
                margin.ring.len()
            )));
        }
        // Sub-pixel rays, centre rays, then the plan ring's rays (the depth kernel's).
        let ray_data: Vec<[f32; 4]> = rays
            .samples
            .iter()
            .chain(&rays.centre)
            .chain(margin.ring.iter().map(|(_, ray)| ray))
            .map(|r| [r.x as f32, r.y as f32, r.z as f32, 0.0])
            .collect();
        // The interval's grid; one pose per row (per pixel where columns are read apart) of the
        // sharp render; one pose of the depth render.
        let per_pixel_poses = if sensor.pixel_time_s > 0.0 { n_pixels } else { 0 };
        let plane_grid = sensor.max_samples_per_frame + 2;
        let sharp_grid = (height + 1).max(per_pixel_poses);
        let largest = [ray_data.len() * 16, n_pixels * spp * 8, n_pixels * 16, sharp_grid.max(plane_grid) * std::mem::size_of::<GridPose>()]
            .into_iter()
            .chain([packed.floats.len() * 4, packed.shapes.len() * 64, packed.nodes.len() * 48])
            .max()
            .unwrap_or(0) as u64;
        let limits = ctx.device.limits();
        let bindable = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        if largest > bindable {
            return Err(SimError::Gpu(format!(
                "a {width}×{height} camera with {spp} samples per pixel needs a {:.0} MiB storage buffer; {} binds at most \
                 {:.0} MiB (lower the resolution or camera.render.subpixel_grid, or use the CPU backend)",
                largest as f64 / 1048576.0,
                ctx.adapter_name,
                bindable as f64 / 1048576.0
            )));
        }
        let nodes = filled(&ctx, "nodes", &packed.nodes);
        let shapes = filled(&ctx, "shapes", &packed.shapes);
        let floats = filled(&ctx, "floats", &packed.floats);
        let ray_buffer = filled(&ctx, "rays", &ray_data);
        let steps = storage(&ctx, "steps", n_pixels * 4);
        let state = storage(&ctx, "state", n_pixels * 4);
        let incident = storage(&ctx, "incident", n_pixels * spp * 8);
        let shared = Shared {
            nodes: &nodes,
            shapes: &shapes,
            floats: &floats,
            rays: &ray_buffer,
            steps: &steps,
            state: &state,
            incident: &incident,
        };
        let slots = [plane_grid, 1, sharp_grid].map(|grid| Slot::new(&ctx, &shared, &packed.objects, grid, n_pixels));
        Ok(Self {
            steps,
            slots,
            base,
            objects: packed.objects,
            timing: packed.timing,
            n_pixels,
            time_s: 0.0,
            samples_taken: 0,
            edge_probes: 0,
            pending: std::collections::VecDeque::new(),
            pending_depth: None,
            parity: 0,
            kernel_s: ctx.timestamps.then_some(0.0),
            timer: Timer::new(&ctx),
            ctx,
        })
    }

    /// The adapter's name and type.
    pub fn adapter(&self) -> &str {
        &self.ctx.adapter_name
    }

    /// The focal plane's current time, s (after the last submitted advance).
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Camera-ray samples of the advances so far (step ends and probes), as
    /// [`crate::microbolometer::FocalPlane::samples_taken`].
    pub fn samples_taken(&self) -> u64 {
        self.samples_taken
    }

    /// Of which edge and sub-step probes.
    pub fn edge_probes(&self) -> u64 {
        self.edge_probes
    }

    /// Writes slot `id`'s inputs: parameters, the objects at `base_s`, and the grid.
    fn upload(&self, id: SlotId, params: &Params, base_s: f64, grid: &[GridPose]) -> Result<()> {
        let slot = &self.slots[id as usize];
        if grid.len() > slot.grid_capacity {
            return Err(SimError::Gpu(format!("{} poses in one dispatch, capacity {}", grid.len(), slot.grid_capacity)));
        }
        let objects: Vec<ObjectRecord> = self.objects.iter().zip(&self.timing).map(|(o, t)| o.at(t, base_s)).collect();
        let queue = &self.ctx.queue;
        queue.write_buffer(&slot.params, 0, bytemuck::bytes_of(params));
        if !objects.is_empty() {
            queue.write_buffer(&slot.objects, 0, bytemuck::cast_slice(&objects));
        }
        queue.write_buffer(&slot.grid, 0, bytemuck::cast_slice(grid));
        Ok(())
    }

    /// Submits `kernels`, in order, each over every pixel with its slot's inputs; those marked
    /// `true` copy their results ([`GpuCamera::result_words`]) to the slot's readback buffer of
    /// `parity`.
    fn submit(&self, kernels: &[(Kernel, SlotId, bool)], parity: usize, timed: bool) -> wgpu::SubmissionIndex {
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("simulator frame") });
        let timer = self.timer.as_ref().filter(|_| timed);
        let first_query = 4 * parity as u32;
        for (i, &(kernel, id, read)) in kernels.iter().enumerate() {
            let slot = &self.slots[id as usize];
            {
                let timestamp_writes = timer.map(|t| wgpu::ComputePassTimestampWrites {
                    query_set: &t.set,
                    beginning_of_pass_write_index: Some(first_query + 2 * i as u32),
                    end_of_pass_write_index: Some(first_query + 2 * i as u32 + 1),
                });
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(kernel.entry()), timestamp_writes });
                pass.set_pipeline(self.ctx.pipeline(kernel));
                pass.set_bind_group(0, &slot.bind, &[]);
                // One workgroup per 8 × 8 tile (`pixel_index` in the shader).
                let [x, y] = self.tile_grid();
                pass.dispatch_workgroups(x as u32, y as u32, 1);
            }
            if read {
                let bytes = 4 * self.result_words(kernel) as u64;
                enc.copy_buffer_to_buffer(&slot.out, 0, &slot.readback[parity], 0, bytes);
            }
        }
        if let Some(t) = timer {
            let queries = 2 * kernels.len().min(2) as u32;
            let offset = 256 * parity as u64;
            enc.resolve_query_set(&t.set, first_query..first_query + queries, &t.resolve, offset);
            enc.copy_buffer_to_buffer(&t.resolve, offset, &t.read[parity], 0, TIMER_BYTES);
        }
        self.ctx.queue.submit([enc.finish()])
    }

    /// The 32-bit words of a kernel's results: advance, the signal of every pixel then
    /// (samples, probes) of every tile; depth, (z, cos) of every pixel; sharp, the radiance of
    /// every pixel (`shaders/sim_camera.wgsl`).
    fn result_words(&self, kernel: Kernel) -> usize {
        let n = self.n_pixels;
        match kernel {
            Kernel::Advance => n + 2 * self.tiles(),
            Kernel::Depth => 2 * n + self.base.n_ring as usize,
            Kernel::Sharp | Kernel::Steady => n,
        }
    }

    /// Workgroups (8 × 8 tiles) of a dispatch, across and down.
    fn tile_grid(&self) -> [usize; 2] {
        [(self.base.width as usize).div_ceil(TILE), (self.base.height as usize).div_ceil(TILE)]
    }

    /// Workgroups of a dispatch.
    fn tiles(&self) -> usize {
        let [x, y] = self.tile_grid();
        x * y
    }

    /// Waits for `submission` and returns the first `words` 32-bit words of each of `buffers`
    /// (mappable).
    fn read(&self, submission: wgpu::SubmissionIndex, buffers: &[(&wgpu::Buffer, usize)]) -> Result<Vec<Vec<u32>>> {
        let (tx, rx) = std::sync::mpsc::channel();
        for &(buffer, words) in buffers {
            let tx = tx.clone();
            buffer.map_async(wgpu::MapMode::Read, ..4 * words as u64, move |r| {
                let _ = tx.send(r);
            });
        }
        self.ctx
            .device
            .poll(wgpu::PollType::Wait { submission_index: Some(submission), timeout: None })
            .map_err(|e| SimError::Gpu(format!("waiting for the device: {e}")))?;
        for _ in buffers {
            rx.recv()
                .map_err(|_| SimError::Gpu("the readback was never mapped".into()))?
                .map_err(|e| SimError::Gpu(format!("mapping the readback: {e}")))?;
        }
        buffers
            .iter()
            .map(|&(buffer, words)| {
                let values = {
                    let view = buffer.get_mapped_range(..4 * words as u64).map_err(|e| SimError::Gpu(format!("reading back: {e}")))?;
                    bytemuck::pod_collect_to_vec::<u8, u32>(&view)
                };
                buffer.unmap();
                Ok(values)
            })
            .collect()
    }

    /// Slot `id`'s readback buffer of `parity`.
    fn readback(&self, id: SlotId, parity: usize) -> &wgpu::Buffer {
        &self.slots[id as usize].readback[parity]
    }

    /// Steady state on the view from `pose` at `t_s`: every sample's incident radiance, the
    /// filter at their mean; the focal plane's time becomes `t_s`.
    pub fn steady(&mut self, pose: &Pose, t_s: f64) -> Result<()> {
        self.upload(SlotId::Plane, &Params { n_grid: 1, ..self.base }, t_s, &[grid_pose(pose, 0.0)])?;
        self.submit(&[(Kernel::Steady, SlotId::Plane, false)], 0, false);
        self.time_s = t_s;
        Ok(())
    }

    /// Queues the exact depth from `pose` at `t_s` and returns without waiting; read it with
    /// [`GpuCamera::read_depth`] before the next depth is queued. Queued ahead of its frame's
    /// advance, it is read while the device still integrates, so the next frame's sampling plan
    /// (which needs it) overlaps the integration.
    pub fn submit_depth(&mut self, pose: &Pose, t_s: f64) -> Result<()> {
        if self.pending_depth.is_some() {
            return Err(SimError::OutOfOrder("a depth render was queued before the previous one was read"));
        }
        self.upload(SlotId::Depth, &Params { n_grid: 1, ..self.base }, t_s, &[grid_pose(pose, 0.0)])?;
        self.pending_depth = Some(self.submit(&[(Kernel::Depth, SlotId::Depth, true)], 0, false));
        Ok(())
    }

    /// Waits for the queued depth render: z depth (∞ where the ray misses) and incidence cosine
    /// at the pixel centres, and z of the plan's ring pixels.
    pub fn read_depth(&mut self) -> Result<DepthRead> {
        let submission = self.pending_depth.take().ok_or(SimError::OutOfOrder("no queued depth render to read"))?;
        let words = self.read(submission, &[(self.readback(SlotId::Depth, 0), self.result_words(Kernel::Depth))])?.concat();
        let (image, ring) = words.split_at(2 * self.n_pixels);
        let (z, cos_incidence) = image.chunks_exact(2).map(|r| (f32::from_bits(r[0]), f32::from_bits(r[1]))).unzip();
        Ok(DepthRead { z, cos_incidence, margin_z: ring.iter().map(|&w| f32::from_bits(w)).collect() })
    }

    /// Device time of the advances and sharp renders collected so far, s, from timestamps at
    /// their passes' boundaries (None: the device writes none).
    pub fn kernel_s(&self) -> Option<f64> {
        self.kernel_s
    }

    /// Whether a depth render is queued and not yet read.
    pub fn depth_pending(&self) -> bool {
        self.pending_depth.is_some()
    }

    /// Queues the focal plane over one interval and, with `sharp`, the sharp render of that
    /// readout, and returns without waiting (at most two frames in flight);
    /// [`GpuCamera::collect_plane`] reads them back in order.
    pub fn submit_plane(&mut self, advance: &IntervalPlan, sharp: Option<(&Readout, &Trajectory)>) -> Result<()> {
        if self.pending.len() >= 2 {
            return Err(SimError::OutOfOrder("a third frame was queued before the first was collected"));
        }
        self.upload_advance(advance)?;
        let mut kernels = vec![(Kernel::Advance, SlotId::Plane, true)];
        if let Some((readout, trajectory)) = sharp {
            self.upload_sharp(readout, trajectory)?;
            kernels.push((Kernel::Sharp, SlotId::Sharp, true));
        }
        let submission = self.submit(&kernels, self.parity, true);
        self.pending.push_back(PendingPlane { submission, parity: self.parity, sharp: sharp.is_some() });
        self.parity ^= 1;
        self.time_s = advance.t_end_s;
        Ok(())
    }

    /// Waits for the oldest queued frame and returns each pixel's signal (NaN where its readout
    /// time is not in the interval) and the sharp render, where queued.
    pub fn collect_plane(&mut self) -> Result<(Vec<f64>, Option<Vec<f32>>)> {
        let p = self.pending.pop_front().ok_or(SimError::OutOfOrder("no queued frame to collect"))?;
        let mut buffers = vec![(self.readback(SlotId::Plane, p.parity), self.result_words(Kernel::Advance))];
        if p.sharp {
            buffers.push((self.readback(SlotId::Sharp, p.parity), self.result_words(Kernel::Sharp)));
        }
        if let Some(t) = &self.timer {
            buffers.push((&t.read[p.parity], TIMER_BYTES as usize / 4));
        }
        let mut contents = self.read(p.submission, &buffers)?.into_iter();
        let plane = contents.next().unwrap_or_default();
        let sharp_records = if p.sharp { contents.next() } else { None };
        if let (Some(t), Some(total), Some(stamps)) = (&self.timer, self.kernel_s.as_mut(), contents.next()) {
            let ticks: Vec<u64> = stamps.chunks_exact(2).map(|w| u64::from(w[0]) | (u64::from(w[1]) << 32)).collect();
            let passes = if p.sharp { 2 } else { 1 };
            *total += (0..passes).map(|i| ticks[2 * i + 1].saturating_sub(ticks[2 * i]) as f64 * t.period_ns * 1e-9).sum::<f64>();
        }
        let (signal_bits, tile_counts) = plane.split_at(self.n_pixels.min(plane.len()));
        for counts in tile_counts.chunks_exact(2) {
            self.samples_taken += u64::from(counts[0]) + u64::from(counts[1]);
            self.edge_probes += u64::from(counts[1]);
        }
        let signal = signal_bits.iter().map(|&bits| f64::from(f32::from_bits(bits))).collect();
        let sharp = sharp_records.map(|r| r.iter().map(|&bits| f32::from_bits(bits)).collect());
        Ok((signal, sharp))
    }

    /// The advance's parameters, grid and steps.
    fn upload_advance(&self, plan: &IntervalPlan) -> Result<()> {
        let base = plan.t_first_s;
        let rel = |t: f64| (t - base) as f32;
        let (shutter_start, shutter_end, shutter_l0, shutter_l1) = match plan.shutter {
            Some(s) => (rel(s.start_s), rel(s.end_s), s.radiance_start as f32, s.radiance_end as f32),
            None => (1.0, -1.0, 0.0, 0.0),
        };
        let params = Params {
            n_fine: plan.fine_steps,
            t_start: rel(self.time_s),
            t_end: rel(plan.t_end_s),
            first_row: rel(plan.readout.first_row_s),
            line_time: plan.readout.line_time_s as f32,
            pixel_time: plan.readout.pixel_time_s as f32,
            shutter_start,
            shutter_end,
            shutter_l0,
            shutter_l1,
            n_grid: plan.grid_times_s.len() as u32,
            ..self.base
        };
        let grid: Vec<GridPose> = plan.grid_times_s.iter().zip(plan.grid_poses).map(|(&t, p)| grid_pose(p, t - base)).collect();
        self.upload(SlotId::Plane, &params, base, &grid)?;
        self.ctx.queue.write_buffer(&self.steps, 0, bytemuck::cast_slice(plan.steps));
        Ok(())
    }

    /// The sharp render's poses: every row (or pixel) at its own readout time.
    fn upload_sharp(&self, readout: &Readout, trajectory: &Trajectory) -> Result<()> {
        let (w, h) = (self.base.width as usize, self.base.height as usize);
        let base = readout.first_row_s;
        let per_pixel = readout.pixel_time_s != 0.0;
        let times: Vec<f64> = if per_pixel {
            (0..w * h).map(|i| readout.time_s(i % w, i / w)).collect()
        } else {
            (0..h).map(|r| readout.time_s(0, r)).collect()
        };
        let grid: Vec<GridPose> = times.iter().map(|&t| grid_pose(&trajectory.pose(t), t - base)).collect();
        let params = Params { n_grid: grid.len() as u32, pose_per_pixel: u32::from(per_pixel), ..self.base };
        self.upload(SlotId::Sharp, &params, base, &grid)
    }
}

#[cfg(test)]
mod tests {
    /// The kernels compile on the device (lavapipe in CI); the frame-level comparison with the
    /// CPU backend is `tests/gpu_simulator.rs`.
    #[test]
    fn the_kernels_compile_on_the_device() {
        let name = super::probe().unwrap();
        assert!(!name.is_empty());
    }
}
