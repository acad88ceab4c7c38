//! The GPU camera's buffers: the per-dispatch slots (parameters, objects, grid, output and
//! two readbacks each), the buffers every dispatch shares, and the pass timestamps.

use super::context::Context;
use super::scene_buffers::ObjectRecord;
use super::{GridPose, Params};
use bytemuck::Pod;
use wgpu::util::DeviceExt;

/// A dispatch's own inputs and output: every kernel of a frame has its slot, so that one
/// submission holds the advance, the depth and the sharp render (`queue.write_buffer` lands
/// before the whole submission, so dispatches in it cannot share a parameter block).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SlotId {
    /// The advance and the steady state.
    Plane = 0,
    Depth = 1,
    Sharp = 2,
}

pub(super) struct Slot {
    pub(super) params: wgpu::Buffer,
    pub(super) objects: wgpu::Buffer,
    pub(super) grid: wgpu::Buffer,
    pub(super) grid_capacity: usize,
    pub(super) out: wgpu::Buffer,
    /// Two, by frame parity: frame k + 1's copy may run before frame k is mapped.
    pub(super) readback: [wgpu::Buffer; 2],
    pub(super) bind: wgpu::BindGroup,
}

/// The shared buffers' bindings (1 nodes, 2 shapes, 4 floats, 6 rays, 7 steps, 8 state,
/// 9 incident); a slot adds 0 params, 3 objects, 5 grid and 10 out.
pub(super) struct Shared<'a> {
    pub(super) nodes: &'a wgpu::Buffer,
    pub(super) shapes: &'a wgpu::Buffer,
    pub(super) floats: &'a wgpu::Buffer,
    pub(super) rays: &'a wgpu::Buffer,
    pub(super) steps: &'a wgpu::Buffer,
    pub(super) state: &'a wgpu::Buffer,
    pub(super) incident: &'a wgpu::Buffer,
}

impl Slot {
    pub(super) fn new(ctx: &Context, shared: &Shared, objects: &[ObjectRecord], grid_capacity: usize, n_pixels: usize) -> Self {
        let out_bytes = n_pixels * 16;
        let params = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: std::mem::size_of::<Params>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let objects = filled(ctx, "objects", objects);
        let grid = storage(ctx, "grid", grid_capacity * std::mem::size_of::<GridPose>());
        let out = storage(ctx, "out", out_bytes);
        let readback = [0, 1].map(|_| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: (out_bytes as u64).max(16).next_multiple_of(16),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        let all = [
            &params,
            shared.nodes,
            shared.shapes,
            &objects,
            shared.floats,
            &grid,
            shared.rays,
            shared.steps,
            shared.state,
            shared.incident,
            &out,
        ];
        let entries: Vec<wgpu::BindGroupEntry<'_>> =
            all.iter().enumerate().map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() }).collect();
        let bind =
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor { label: Some("simulator"), layout: &ctx.layout, entries: &entries });
        Self { params, objects, grid, grid_capacity, out, readback, bind }
    }
}

/// Timestamps around the passes of the plane submissions (where the device has them): per
/// parity p, queries 4p … 4p + 3 (advance begin, end; sharp begin, end), resolved at byte
/// 256·p (the resolve alignment) and copied to a mappable buffer of that parity.
pub(super) struct Timer {
    pub(super) set: wgpu::QuerySet,
    pub(super) resolve: wgpu::Buffer,
    pub(super) read: [wgpu::Buffer; 2],
    /// Nanoseconds per tick.
    pub(super) period_ns: f64,
}

pub(super) const TIMER_BYTES: u64 = 32;

impl Timer {
    pub(super) fn new(ctx: &Context) -> Option<Self> {
        if !ctx.timestamps {
            return None;
        }
        let set =
            ctx.device.create_query_set(&wgpu::QuerySetDescriptor { label: Some("passes"), ty: wgpu::QueryType::Timestamp, count: 8 });
        let resolve = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("timestamps"),
            size: 512,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let read = [0, 1].map(|_| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps readback"),
                size: TIMER_BYTES,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        });
        Some(Self { set, resolve, read, period_ns: f64::from(ctx.queue.get_timestamp_period()) })
    }
}

pub(super) fn storage(ctx: &Context, label: &str, bytes: usize) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: (bytes as u64).max(16).next_multiple_of(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

pub(super) fn filled<T: Pod>(ctx: &Context, label: &str, data: &[T]) -> wgpu::Buffer {
    let mut bytes = bytemuck::cast_slice::<T, u8>(data).to_vec();
    bytes.resize(bytes.len().max(16).next_multiple_of(16), 0);
    ctx.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: &bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
    })
}
