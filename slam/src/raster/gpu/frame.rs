//! One render's GPU buffers, reused across renders through a pool (no allocation on the hot
//! path once the capacities have grown to the scene), and the command encoding of the
//! forward and backward passes.
//!
//! Capacities grow by 1.5× when a render needs more (Gaussians, pixels or tile entries) and
//! never shrink. Every uniform value used within one submission has its own buffer, because
//! `Queue::write_buffer` lands before the whole submission.

use super::context::{Context, Kernel};
use super::GpuError;
use bytemuck::{Pod, Zeroable};

/// Floats per Gaussian in the packed map (mean 3, log-scale 3, rotation 4, logit, intensity).
pub(crate) const PARAMS: usize = 12;
/// Bytes of one projected splat (13 × 4, `Splat` in common.wgsl).
const SPLAT_BYTES: u64 = 52;
/// Radix-sort passes over the depth bits (4 bits each).
const DEPTH_PASSES: u32 = 8;
/// Threads of the 1D kernels.
const GROUP: usize = 256;

/// The camera uniform (`Camera` in common.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub(crate) struct CameraUniform {
    pub(crate) w: [[f32; 4]; 3],
    pub(crate) t: [f32; 4],
    pub(crate) f: [f32; 4],
    pub(crate) lim: [f32; 4],
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) tiles_x: u32,
    pub(crate) tiles_y: u32,
    pub(crate) n: u32,
    pub(crate) n_entries: u32,
    pub(crate) grads_present: u32,
    pub(crate) pad: u32,
}

fn storage(ctx: &Context, label: &str, bytes: u64) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16).next_multiple_of(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn uniform(ctx: &Context, label: &str, bytes: u64) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.next_multiple_of(16),
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

fn grown(need: usize) -> usize {
    (need + need / 2).max(64)
}

/// Workgroups for `n` threads of 256, split over two dimensions past 65535.
fn groups(n: usize) -> (u32, u32) {
    let g = n.div_ceil(GROUP);
    let x = g.min(65535);
    (x as u32, g.div_ceil(x.max(1)) as u32)
}

fn dispatch(ctx: &Context, enc: &mut wgpu::CommandEncoder, k: Kernel, bind: &wgpu::BindGroup, (x, y): (u32, u32)) {
    if x == 0 || y == 0 {
        return;
    }
    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: None, timestamp_writes: None });
    pass.set_pipeline(ctx.pipeline(k));
    pass.set_bind_group(0, bind, &[]);
    pass.dispatch_workgroups(x, y, 1);
}

/// The level buffers of an exclusive scan of up to `capacity` u32.
struct Scan {
    sums: Vec<wgpu::Buffer>,
    params: Vec<wgpu::Buffer>,
}

impl Scan {
    fn new(ctx: &Context, capacity: usize) -> Self {
        let (mut sums, mut params) = (Vec::new(), Vec::new());
        let mut n = capacity;
        loop {
            let blocks = n.div_ceil(GROUP);
            sums.push(storage(ctx, "scan sums", 4 * blocks as u64));
            params.push(uniform(ctx, "scan params", 16));
            if blocks <= 1 {
                break;
            }
            n = blocks;
        }
        Self { sums, params }
    }

    /// Encodes an exclusive scan of `data[0..n]`, in place.
    fn encode(&self, ctx: &Context, enc: &mut wgpu::CommandEncoder, data: &wgpu::Buffer, n: usize) {
        self.level(ctx, enc, data, n, 0);
    }

    fn level(&self, ctx: &Context, enc: &mut wgpu::CommandEncoder, data: &wgpu::Buffer, n: usize, l: usize) {
        let blocks = n.div_ceil(GROUP);
        ctx.queue.write_buffer(&self.params[l], 0, bytemuck::cast_slice(&[n as u32, 0, 0, 0]));
        let bind = ctx.bind(Kernel::ScanBlock, &[(0, &self.params[l]), (1, data), (2, &self.sums[l])]);
        dispatch(ctx, enc, Kernel::ScanBlock, &bind, groups(n));
        if blocks > 1 {
            self.level(ctx, enc, &self.sums[l], blocks, l + 1);
            let bind = ctx.bind(Kernel::ScanAdd, &[(0, &self.params[l]), (1, data), (2, &self.sums[l])]);
            dispatch(ctx, enc, Kernel::ScanAdd, &bind, groups(n));
        }
    }
}

/// Sort keys and values of every tile entry.
struct Keys {
    tile: wgpu::Buffer,
    depth: wgpu::Buffer,
    value: wgpu::Buffer,
}

/// Buffers sized by the number of Gaussians.
struct GaussianBuffers {
    capacity: usize,
    params: wgpu::Buffer,
    splats: wgpu::Buffer,
    counts: wgpu::Buffer,
    touched: wgpu::Buffer,
    count_scan: Scan,
    out: wgpu::Buffer,
    partials: wgpu::Buffer,
}

impl GaussianBuffers {
    fn new(ctx: &Context, capacity: usize) -> Self {
        let c = capacity as u64;
        Self {
            capacity,
            params: storage(ctx, "params", 4 * PARAMS as u64 * c),
            splats: storage(ctx, "splats", SPLAT_BYTES * c),
            counts: storage(ctx, "counts", 4 * (c + 1)),
            touched: storage(ctx, "touched", 4 * c),
            count_scan: Scan::new(ctx, capacity + 1),
            out: storage(ctx, "gradients", 4 * (PARAMS as u64 + 6) * c),
            partials: storage(ctx, "pose partials", 4 * 6 * capacity.div_ceil(GROUP) as u64),
        }
    }
}

/// Buffers sized by the image.
struct PixelBuffers {
    pixels: usize,
    tiles: usize,
    ranges: wgpu::Buffer,
    reach: wgpu::Buffer,
    image: wgpu::Buffer,
    n_contrib: wgpu::Buffer,
    pixel_grads: wgpu::Buffer,
}

impl PixelBuffers {
    fn new(ctx: &Context, pixels: usize, tiles: usize) -> Self {
        let p = pixels as u64;
        Self {
            pixels,
            tiles,
            ranges: storage(ctx, "tile ranges", 8 * tiles as u64),
            reach: storage(ctx, "tile reach", 4 * tiles as u64),
            image: storage(ctx, "image planes", 16 * p),
            n_contrib: storage(ctx, "n_contrib", 4 * p),
            pixel_grads: storage(ctx, "pixel gradients", 12 * p),
        }
    }
}

/// Buffers sized by the number of tile entries.
struct EntryBuffers {
    capacity: usize,
    keys: [Keys; 2],
    hist: wgpu::Buffer,
    hist_scan: Scan,
    entry_grads: wgpu::Buffer,
}

impl EntryBuffers {
    fn new(ctx: &Context, capacity: usize) -> Self {
        let c = capacity as u64;
        let keys = || Keys {
            tile: storage(ctx, "key tile", 4 * c),
            depth: storage(ctx, "key depth", 4 * c),
            value: storage(ctx, "values", 4 * c),
        };
        let blocks = capacity.div_ceil(GROUP);
        Self {
            capacity,
            keys: [keys(), keys()],
            hist: storage(ctx, "histogram", 4 * 16 * blocks as u64),
            hist_scan: Scan::new(ctx, 16 * blocks),
            entry_grads: storage(ctx, "entry gradients", 32 * c),
        }
    }
}

/// What one render leaves on the GPU for its backward pass.
pub(crate) struct Frame {
    camera: wgpu::Buffer,
    sort_params: Vec<wgpu::Buffer>,
    gaussians: GaussianBuffers,
    pixels: PixelBuffers,
    entries: EntryBuffers,
    readback: wgpu::Buffer,
    readback_bytes: u64,
    /// The render's camera (n, sizes, entry count).
    pub(crate) cam: CameraUniform,
    /// Which key set holds the sorted entries.
    sorted: usize,
    /// Bytes the encoded copies will put in the readback buffer.
    pending: u64,
    /// The bytes of the last readback.
    last_read: Vec<u8>,
}

/// The images and visibility read back from a forward pass.
pub(crate) struct ForwardOut {
    pub(crate) intensity: Vec<f32>,
    pub(crate) depth: Vec<f32>,
    pub(crate) opacity: Vec<f32>,
    pub(crate) visible: Vec<u32>,
    pub(crate) touched: Vec<u32>,
}

/// The gradients read back from a backward pass.
pub(crate) struct BackwardOut {
    /// PARAMS floats per Gaussian.
    pub(crate) packed: Vec<f32>,
    pub(crate) pose: [f64; 6],
}

impl Frame {
    pub(crate) fn new(ctx: &Context) -> Self {
        Self {
            camera: uniform(ctx, "camera", std::mem::size_of::<CameraUniform>() as u64),
            sort_params: (0..16).map(|_| uniform(ctx, "sort params", 16)).collect(),
            gaussians: GaussianBuffers::new(ctx, 64),
            pixels: PixelBuffers::new(ctx, 256, 1),
            entries: EntryBuffers::new(ctx, 64),
            readback: readback(ctx, 1024),
            readback_bytes: 1024,
            cam: CameraUniform::zeroed(),
            sorted: 0,
            pending: 0,
            last_read: Vec::new(),
        }
    }

    fn ensure_readback(&mut self, ctx: &Context, bytes: u64) {
        if bytes > self.readback_bytes {
            self.readback_bytes = bytes + bytes / 2;
            self.readback = readback(ctx, self.readback_bytes);
        }
    }

    /// Encodes copies of `[(buffer, offset, bytes)]` into the readback buffer, one after
    /// another; [`read_back`] then submits and collects them.
    fn encode_copies(&mut self, ctx: &Context, mut enc: wgpu::CommandEncoder, parts: &[(&'static str, u64, u64)]) -> wgpu::CommandBuffer {
        let total: u64 = parts.iter().map(|p| p.2).sum();
        self.ensure_readback(ctx, total.max(8));
        let mut at = 0;
        for &(name, offset, bytes) in parts {
            if bytes > 0 {
                enc.copy_buffer_to_buffer(self.buffer(name), offset, &self.readback, at, bytes);
            }
            at += bytes;
        }
        self.pending = total;
        enc.finish()
    }

    fn buffer(&self, name: &str) -> &wgpu::Buffer {
        match name {
            "counts" => &self.gaussians.counts,
            "touched" => &self.gaussians.touched,
            "image" => &self.pixels.image,
            "out" => &self.gaussians.out,
            _ => &self.gaussians.partials,
        }
    }

    /// Phase 1 of a render: uploads the camera and the packed map, projects, counts tiles and
    /// scans the counts (the entry count is read back).
    pub(crate) fn begin_forward(&mut self, ctx: &Context, cam: CameraUniform, params: &[f32]) -> wgpu::CommandBuffer {
        let n = cam.n as usize;
        let pixels = (cam.width * cam.height) as usize;
        let tiles = (cam.tiles_x * cam.tiles_y) as usize;
        if n > self.gaussians.capacity {
            self.gaussians = GaussianBuffers::new(ctx, grown(n));
        }
        if pixels > self.pixels.pixels || tiles > self.pixels.tiles {
            self.pixels = PixelBuffers::new(ctx, pixels, tiles);
        }
        self.cam = cam;
        ctx.queue.write_buffer(&self.camera, 0, bytemuck::bytes_of(&cam));
        if !params.is_empty() {
            ctx.queue.write_buffer(&self.gaussians.params, 0, bytemuck::cast_slice(params));
        }
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let g = &self.gaussians;
        enc.clear_buffer(&g.counts, 4 * n as u64, Some(4));
        let bind = ctx.bind(Kernel::Project, &[(0, &self.camera), (1, &g.params), (2, &g.splats), (3, &g.counts)]);
        dispatch(ctx, &mut enc, Kernel::Project, &bind, groups(n));
        g.count_scan.encode(ctx, &mut enc, &g.counts, n + 1);
        self.encode_copies(ctx, enc, &[("counts", 4 * n as u64, 4)])
    }

    /// Phase 2: with the entry count read back, emits and sorts the keys, finds the tile
    /// ranges and blends (images and offsets are read back).
    pub(crate) fn continue_forward(&mut self, ctx: &Context) -> wgpu::CommandBuffer {
        let bytes = &self.last_read;
        let n_entries = u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as usize;
        if n_entries > self.entries.capacity {
            self.entries = EntryBuffers::new(ctx, grown(n_entries));
        }
        let mut cam = self.cam;
        let (n, pixels, tiles) = (cam.n as usize, (cam.width * cam.height) as usize, (cam.tiles_x * cam.tiles_y) as usize);
        cam.n_entries = n_entries as u32;
        self.cam = cam;
        ctx.queue.write_buffer(&self.camera, 0, bytemuck::bytes_of(&cam));
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        self.sorted = self.encode_sort(ctx, &mut enc, n_entries, tiles);
        let (p, e, g) = (&self.pixels, &self.entries, &self.gaussians);
        let keys = &e.keys[self.sorted];
        enc.clear_buffer(&p.ranges, 0, None);
        let bind = ctx.bind(Kernel::TileRanges, &[(0, &self.camera), (3, &p.ranges), (6, &keys.tile)]);
        dispatch(ctx, &mut enc, Kernel::TileRanges, &bind, groups(n_entries));
        let bind = ctx.bind(
            Kernel::Forward,
            &[(0, &self.camera), (1, &g.splats), (2, &keys.value), (3, &p.ranges), (4, &p.image), (5, &p.n_contrib), (7, &p.reach)],
        );
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: None, timestamp_writes: None });
        pass.set_pipeline(ctx.pipeline(Kernel::Forward));
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(cam.tiles_x, cam.tiles_y, 1);
        drop(pass);
        enc.clear_buffer(&g.touched, 0, None);
        let bind = ctx
            .bind(Kernel::Touched, &[(0, &self.camera), (2, &keys.value), (3, &p.ranges), (6, &keys.tile), (7, &p.reach), (8, &g.touched)]);
        dispatch(ctx, &mut enc, Kernel::Touched, &bind, groups(n_entries));
        let plane = 4 * pixels as u64;
        self.encode_copies(ctx, enc, &[("image", 0, 3 * plane), ("counts", 0, 4 * (n as u64 + 1)), ("touched", 0, 4 * n as u64)])
    }

    /// Phase 3: the images and the visible Gaussians from the readback.
    pub(crate) fn finish_forward(&mut self) -> ForwardOut {
        let (n, pixels) = (self.cam.n as usize, (self.cam.width * self.cam.height) as usize);
        let bytes = std::mem::take(&mut self.last_read);
        let plane = 4 * pixels;
        let floats: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes[..3 * plane]);
        let offsets: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[3 * plane..3 * plane + 4 * (n + 1)]);
        let flags: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[3 * plane + 4 * (n + 1)..3 * plane + 4 * (2 * n + 1)]);
        let visible = (0..n as u32).filter(|&i| offsets[i as usize + 1] > offsets[i as usize]).collect();
        let touched = (0..n as u32).filter(|&i| flags[i as usize] != 0).collect();
        ForwardOut {
            intensity: floats[..pixels].to_vec(),
            depth: floats[pixels..2 * pixels].to_vec(),
            opacity: floats[2 * pixels..].to_vec(),
            visible,
            touched,
        }
    }

    /// Emits the tile entries and radix-sorts them; returns the key set holding the result.
    fn encode_sort(&self, ctx: &Context, enc: &mut wgpu::CommandEncoder, n_entries: usize, tiles: usize) -> usize {
        let (e, g) = (&self.entries, &self.gaussians);
        let k0 = &e.keys[0];
        let bind =
            ctx.bind(Kernel::Emit, &[(0, &self.camera), (2, &g.splats), (3, &g.counts), (4, &k0.tile), (5, &k0.depth), (6, &k0.value)]);
        dispatch(ctx, enc, Kernel::Emit, &bind, groups(self.cam.n as usize));
        if n_entries == 0 {
            return 0;
        }
        let tile_bits = usize::BITS - (tiles.max(2) - 1).leading_zeros();
        let passes = DEPTH_PASSES + tile_bits.div_ceil(4);
        let blocks = n_entries.div_ceil(GROUP);
        for pass in 0..passes {
            let (src, dst) = (&e.keys[pass as usize % 2], &e.keys[(pass as usize + 1) % 2]);
            let (shift, use_tile) = if pass < DEPTH_PASSES { (4 * pass, 0) } else { (4 * (pass - DEPTH_PASSES), 1) };
            let params = &self.sort_params[pass as usize];
            ctx.queue.write_buffer(params, 0, bytemuck::cast_slice(&[n_entries as u32, blocks as u32, shift, use_tile]));
            let bind = ctx.bind(Kernel::SortCount, &[(0, params), (1, &src.tile), (2, &src.depth), (4, &e.hist)]);
            dispatch(ctx, enc, Kernel::SortCount, &bind, groups(n_entries));
            e.hist_scan.encode(ctx, enc, &e.hist, 16 * blocks);
            let bind = ctx.bind(
                Kernel::SortScatter,
                &[
                    (0, params),
                    (1, &src.tile),
                    (2, &src.depth),
                    (3, &src.value),
                    (4, &e.hist),
                    (5, &dst.tile),
                    (6, &dst.depth),
                    (7, &dst.value),
                ],
            );
            dispatch(ctx, enc, Kernel::SortScatter, &bind, groups(n_entries));
        }
        passes as usize % 2
    }

    /// Per-pixel gradients (`None`: zero) → per-Gaussian gradients and the pose gradient.
    pub(crate) fn backward(&mut self, ctx: &Context, grads: [Option<&[f32]>; 3]) -> Result<BackwardOut, GpuError> {
        let mut cam = self.cam;
        let (n, pixels, n_entries) = (cam.n as usize, (cam.width * cam.height) as usize, cam.n_entries as usize);
        cam.grads_present = 0;
        for (k, g) in grads.iter().enumerate() {
            if let Some(g) = g {
                cam.grads_present |= 1 << k;
                ctx.queue.write_buffer(&self.pixels.pixel_grads, 4 * (k * pixels) as u64, bytemuck::cast_slice(g));
            }
        }
        ctx.queue.write_buffer(&self.camera, 0, bytemuck::bytes_of(&cam));
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        let (p, e, g) = (&self.pixels, &self.entries, &self.gaussians);
        let keys = &e.keys[self.sorted];
        if n_entries > 0 {
            enc.clear_buffer(&e.entry_grads, 0, Some(32 * n_entries as u64));
        }
        let bind = ctx.bind(
            Kernel::Backward,
            &[
                (0, &self.camera),
                (1, &g.splats),
                (2, &keys.value),
                (3, &p.ranges),
                (4, &p.image),
                (5, &p.n_contrib),
                (6, &p.pixel_grads),
                (7, &e.entry_grads),
            ],
        );
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: None, timestamp_writes: None });
        pass.set_pipeline(ctx.pipeline(Kernel::Backward));
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(cam.tiles_x, cam.tiles_y, 1);
        drop(pass);
        let bind = ctx.bind(
            Kernel::Gather,
            &[
                (0, &self.camera),
                (1, &g.params),
                (2, &g.splats),
                (3, &p.ranges),
                (4, &keys.depth),
                (5, &keys.value),
                (6, &e.entry_grads),
                (7, &g.out),
            ],
        );
        dispatch(ctx, &mut enc, Kernel::Gather, &bind, groups(n));
        let bind = ctx.bind(Kernel::PoseReduce, &[(0, &self.camera), (1, &g.out), (2, &g.partials)]);
        dispatch(ctx, &mut enc, Kernel::PoseReduce, &bind, groups(n));
        let blocks = n.div_ceil(GROUP);
        let grad_bytes = 4 * (PARAMS * n) as u64;
        let commands = self.encode_copies(ctx, enc, &[("out", 0, grad_bytes), ("partials", 0, 4 * 6 * blocks as u64)]);
        read_back(ctx, &mut [&mut *self], vec![commands])?;
        let bytes = std::mem::take(&mut self.last_read);
        let packed: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes[..grad_bytes as usize]);
        let partials: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes[grad_bytes as usize..]);
        let mut pose = [0.0f64; 6];
        for chunk in partials.chunks_exact(6) {
            for k in 0..6 {
                pose[k] += f64::from(chunk[k]);
            }
        }
        Ok(BackwardOut { packed, pose })
    }
}

/// Submits `commands` (one submission) and waits until every frame's pending readback is
/// mapped; each frame's bytes land in its `last_read`.
pub(crate) fn read_back(ctx: &Context, frames: &mut [&mut Frame], commands: Vec<wgpu::CommandBuffer>) -> Result<(), GpuError> {
    ctx.queue.submit(commands);
    let mut waits = Vec::with_capacity(frames.len());
    for f in frames.iter() {
        let size = f.pending.max(8).next_multiple_of(8);
        let (tx, rx) = std::sync::mpsc::channel();
        f.readback.map_async(wgpu::MapMode::Read, 0..size, move |r| {
            let _ = tx.send(r);
        });
        waits.push((rx, size));
    }
    ctx.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| GpuError::Device(format!("waiting for the GPU: {e}")))?;
    for (f, (rx, size)) in frames.iter_mut().zip(waits) {
        rx.recv()
            .map_err(|_| GpuError::Device("the readback was never mapped".into()))?
            .map_err(|e| GpuError::Device(format!("mapping the readback: {e}")))?;
        f.last_read = {
            let view = f.readback.get_mapped_range(0..size).map_err(|e| GpuError::Device(format!("reading the readback: {e}")))?;
            view[..f.pending as usize].to_vec()
        };
        f.readback.unmap();
    }
    Ok(())
}

fn readback(ctx: &Context, bytes: u64) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: bytes.next_multiple_of(16),
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}
