// The microbolometer on the GPU: one invocation per pixel runs `FocalPlane::advance`
// (simulator/src/microbolometer.rs) over the frame interval — the pixel's own uniform steps, the
// exact first-order filter update for piecewise-linear incident radiance, edge crossings
// bisected (8 probes) and steps whose surface changes re-integrated over the fine grid's
// sub-steps — and reads the pixel out at its rolling-shutter time. Also the steady state at
// t = 0, the exact depth and the sharp rolling-shutter radiance. Needs `sim_scene.wgsl` in
// front. Every invocation writes only its own pixel, so the output does not depend on the
// scheduling: runs are byte-identical.

const EDGE_BISECTIONS: u32 = 8u;

// A workgroup is an 8 × 8 tile of pixels (`GpuCamera::submit` dispatches one per tile, x and
// y): neighbouring rays traverse the same BVH nodes and neighbouring pixels have similar step
// counts (the plan is dilated), so a tile diverges less than a row of 64. Pixels past the
// image's right or bottom edge get an index ≥ n_pixels.
fn pixel_index(tile: vec3<u32>, local: u32) -> u32 {
    let col = tile.x * 8u + local % 8u;
    let row = tile.y * 8u + local / 8u;
    if col >= params.width || row >= params.height {
        return params.n_pixels;
    }
    return row * params.width + col;
}

struct Incident { radiance: f32, surface: u32, }

// The grid step holding t (its right end included), as `IntervalSource::grid_step`.
fn grid_step(t: f32) -> u32 {
    let last = params.n_grid - 2u;
    let t_first = grid[0].p.w;
    let span = grid[last + 1u].p.w - t_first;
    var a = min(u32(max((t - t_first) / span * f32(last + 1u), 0.0)), last);
    while a > 0u && t <= grid[a].p.w {
        a -= 1u;
    }
    while a < last && t > grid[a + 1u].p.w {
        a += 1u;
    }
    return a;
}

// What sub-pixel sample `sub` sees at time t of the interval: the closed shutter, or the scene
// from the grid's interpolated pose.
fn incident_at(sub: u32, t: f32) -> Incident {
    if t >= params.shutter_start && t < params.shutter_end {
        let s = clamp((t - params.t_start) / max(params.t_end - params.t_start, 1e-9), 0.0, 1.0);
        return Incident(mix(params.shutter_l0, params.shutter_l1, s), SHUTTER_SURFACE);
    }
    let a = grid_step(t);
    let g0 = grid[a]; let g1 = grid[a + 1u];
    var pose = g1;
    if t < g1.p.w {
        pose = lerp_slerp(g0, g1, (t - g0.p.w) / (g1.p.w - g0.p.w));
    }
    let r = trace(pose.p.xyz, rotate(pose.q, rays[sub].xyz), t);
    return Incident(r.radiance, r.surface);
}

fn filtered(m0: f32, p0: f32, p1: f32, u: f32, h: f32) -> f32 {
    let decay = exp(-u / params.tau);
    let slope = select(0.0, (p1 - p0) / h, h > 0.0);
    return decay * m0 + (1.0 - decay) * p0 + slope * (u - params.tau * (1.0 - decay));
}

// The forced response of a step's history, built piece by piece: at the step's end and at the
// pixel's readout time (`forced_response` of the CPU, streamed instead of stored).
struct Response { at_end: f32, at_read: f32, t_read: f32, is_read: bool, read_done: bool, probes: u32, }

fn piece(r: ptr<function, Response>, t0: f32, p0: f32, t1: f32, p1: f32) {
    (*r).at_end = filtered((*r).at_end, p0, p1, t1 - t0, t1 - t0);
    if (*r).is_read && !(*r).read_done {
        if (*r).t_read <= t0 {
            (*r).read_done = true;
        } else {
            let end = min((*r).t_read, t1);
            (*r).at_read = filtered((*r).at_read, p0, p1, end - t0, t1 - t0);
            if end < t1 {
                (*r).read_done = true;
            }
        }
    }
}

// `history`: linear while the surface stays the same, else the crossing bisected and a jump.
fn history(r: ptr<function, Response>, sub: u32, old: Incident, next: Incident, t0: f32, t1: f32) {
    if old.surface == next.surface {
        piece(r, t0, old.radiance, t1, next.radiance);
        return;
    }
    var lo_t = t0; var lo = old;
    var hi_t = t1; var hi = next;
    for (var i = 0u; i < EDGE_BISECTIONS; i++) {
        let mid = 0.5 * (lo_t + hi_t);
        let sample = incident_at(sub, mid);
        if sample.surface == old.surface {
            lo_t = mid; lo = sample;
        } else {
            hi_t = mid; hi = sample;
        }
    }
    (*r).probes += EDGE_BISECTIONS;
    let crossing = 0.5 * (lo_t + hi_t);
    piece(r, t0, old.radiance, lo_t, lo.radiance);
    piece(r, lo_t, lo.radiance, crossing, lo.radiance);
    piece(r, crossing, hi.radiance, hi_t, hi.radiance);
    piece(r, hi_t, hi.radiance, t1, next.radiance);
}

// `refined_history`: `refine` equal sub-steps, each linear or bisected.
fn refined_history(r: ptr<function, Response>, sub: u32, old: Incident, next: Incident, t0: f32, t1: f32, refine: u32) {
    var a = t0; var before = old;
    for (var i = 1u; i <= refine; i++) {
        var b = t1; var after = next;
        if i < refine {
            b = t0 + (t1 - t0) * f32(i) / f32(refine);
            after = incident_at(sub, b);
            (*r).probes += 1u;
        }
        history(r, sub, before, after, a, b);
        a = b; before = after;
    }
}

fn load_incident(sub: u32) -> Incident {
    let v = incident[sub];
    return Incident(bitcast<f32>(v.x), v.y);
}

fn step_time(j: u32, n: u32) -> f32 {
    if j >= n {
        return params.t_end;
    }
    return params.t_end * f32(j) / f32(n);
}

// One pixel over [now, t_end): writes its signal (bits, or NaN where not read) and returns its
// (samples, probes).
fn advance_pixel(pixel: u32) -> vec2<u32> {
    let row = pixel / params.width; let col = pixel % params.width;
    let t_read = params.first_row + f32(row) * params.line_time + f32(col) * params.pixel_time;
    let n = max(steps[pixel], 1u);
    let refine = (params.n_fine + n - 1u) / n;
    let spp = params.spp;
    var m = state[pixel];
    var signal = 0.0;
    var was_read = false;
    var probes = 0u;
    var t0 = params.t_start;
    for (var j = 1u; j <= n; j++) {
        let t1 = step_time(j, n);
        let is_read = t_read >= t0 && t_read < t1;
        var end_sum = 0.0; var read_sum = 0.0;
        for (var s = 0u; s < spp; s++) {
            let sub = pixel * spp + s;
            let old = load_incident(sub);
            let next = incident_at(sub, t1);
            var r = Response(0.0, 0.0, t_read, is_read, false, 0u);
            if old.surface != next.surface && refine > 1u {
                refined_history(&r, sub, old, next, t0, t1, refine);
            } else {
                history(&r, sub, old, next, t0, t1);
            }
            probes += r.probes;
            end_sum += r.at_end;
            read_sum += r.at_read;
            incident[sub] = vec2<u32>(bitcast<u32>(next.radiance), next.surface);
        }
        if is_read {
            signal = exp(-(t_read - t0) / params.tau) * m + read_sum / f32(spp);
            was_read = true;
        }
        m = exp(-(t1 - t0) / params.tau) * m + end_sum / f32(spp);
        t0 = t1;
    }
    state[pixel] = m;
    outputs[pixel] = select(0x7fc00000u, bitcast<u32>(signal), was_read);
    return vec2<u32>(n * spp, probes);
}

var<workgroup> tile_samples: atomic<u32>;
var<workgroup> tile_probes: atomic<u32>;

// The tile's pixels over the interval; its sample and probe counts summed in workgroup memory
// (integer sums: the same whatever the order) and written after the signals.
@compute @workgroup_size(64)
fn advance(@builtin(workgroup_id) tile: vec3<u32>, @builtin(local_invocation_index) local: u32,
           @builtin(num_workgroups) tiles: vec3<u32>) {
    let pixel = pixel_index(tile, local);
    if local == 0u {
        atomicStore(&tile_samples, 0u);
        atomicStore(&tile_probes, 0u);
    }
    workgroupBarrier();
    if pixel < params.n_pixels {
        let counts = advance_pixel(pixel);
        atomicAdd(&tile_samples, counts.x);
        atomicAdd(&tile_probes, counts.y);
    }
    workgroupBarrier();
    if local == 0u {
        let t = tile.x + tile.y * tiles.x;
        outputs[params.n_pixels + 2u * t] = atomicLoad(&tile_samples);
        outputs[params.n_pixels + 2u * t + 1u] = atomicLoad(&tile_probes);
    }
}

// Steady state on the view of grid[0]: every sample's incident radiance, the filter at their mean.
@compute @workgroup_size(64)
fn steady(@builtin(workgroup_id) tile: vec3<u32>, @builtin(local_invocation_index) local: u32) {
    let pixel = pixel_index(tile, local);
    if pixel >= params.n_pixels {
        return;
    }
    let pose = grid[0];
    var sum = 0.0;
    for (var s = 0u; s < params.spp; s++) {
        let sub = pixel * params.spp + s;
        let r = trace(pose.p.xyz, rotate(pose.q, rays[sub].xyz), pose.p.w);
        incident[sub] = vec2<u32>(bitcast<u32>(r.radiance), r.surface);
        sum += r.radiance;
    }
    state[pixel] = sum / f32(params.spp);
}

// Exact z depth and incidence cosine at the pixel centres from grid[0] (global shutter), and
// z of the plan's ring pixels.
@compute @workgroup_size(64)
fn depth(@builtin(workgroup_id) tile: vec3<u32>, @builtin(local_invocation_index) local: u32) {
    let pixel = pixel_index(tile, local);
    if pixel >= params.n_pixels {
        return;
    }
    let pose = grid[0];
    let ray = rays[params.n_pixels * params.spp + pixel].xyz;
    let r = trace(pose.p.xyz, rotate(pose.q, ray), pose.p.w);
    var z = 0x7f800000u;
    if r.distance < NO_HIT {
        z = bitcast<u32>(r.distance * ray.z);
    }
    outputs[2u * pixel] = z;
    outputs[2u * pixel + 1u] = bitcast<u32>(r.cos_incidence);
    // The sampling plan's ring beyond the image (at most 2 n_pixels rays), z only, after the
    // image's pairs.
    for (var k = pixel; k < params.n_ring; k += params.n_pixels) {
        let ring_ray = rays[params.n_pixels * (params.spp + 1u) + k].xyz;
        let hit = trace(pose.p.xyz, rotate(pose.q, ring_ray), pose.p.w);
        var ring_z = 0x7f800000u;
        if hit.distance < NO_HIT {
            ring_z = bitcast<u32>(hit.distance * ring_ray.z);
        }
        outputs[2u * params.n_pixels + k] = ring_z;
    }
}

// Sharp radiance, each row (or pixel) from its own pose and time in `grid`.
@compute @workgroup_size(64)
fn sharp(@builtin(workgroup_id) tile: vec3<u32>, @builtin(local_invocation_index) local: u32) {
    let pixel = pixel_index(tile, local);
    if pixel >= params.n_pixels {
        return;
    }
    let pose = grid[select(pixel / params.width, pixel, params.pose_per_pixel != 0u)];
    var sum = 0.0;
    for (var s = 0u; s < params.spp; s++) {
        let sub = pixel * params.spp + s;
        sum += trace(pose.p.xyz, rotate(pose.q, rays[sub].xyz), pose.p.w).radiance;
    }
    outputs[pixel] = bitcast<u32>(sum / f32(params.spp));
}
