// Projection and tile binning (prepended: common.wgsl, geometry.wgsl).
//
// `project`: one thread per Gaussian — the CPU path's culls (near plane, invisible opacity,
// degenerate or non-finite conic, off-image), the opacity-aware extent, the pixel box, and the
// number of 16×16 tiles the box touches (0 when culled; the scan turns counts into offsets).
// `emit`: writes one (tile, depth) key per touched tile at the Gaussian's offset, tiles in
// row-major order, so that a stable sort orders each tile by (depth, Gaussian index) as the CPU
// path does.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> params: array<f32>;
@group(0) @binding(2) var<storage, read_write> splats: array<Splat>;
@group(0) @binding(3) var<storage, read_write> counts: array<u32>;
@group(0) @binding(4) var<storage, read_write> key_tile: array<u32>;
@group(0) @binding(5) var<storage, read_write> key_depth: array<u32>;
@group(0) @binding(6) var<storage, read_write> values: array<u32>;

fn culled() -> Splat {
    var s: Splat;
    s.x0 = 1u;
    s.x1 = 0u;
    s.y0 = 1u;
    s.y1 = 0u;
    return s;
}

fn project_one(i: u32) -> Splat {
    let g = geometry(i, cam);
    if !g.valid {
        return culled();
    }
    let opacity = sigmoid(params[i * PARAMS + 10u]);
    let k = 2.0 * log(255.0 * opacity);
    if !(k > 0.0) {
        return culled();
    }
    let a = g.sigma2.x;
    let b = g.sigma2.y;
    let c = g.sigma2.z;
    let det = a * c - b * b;
    if !(det > 0.0) || !is_finite(det) {
        return culled();
    }
    var s: Splat;
    s.ca = c / det;
    s.cb = -b / det;
    s.cc = a / det;
    let z = g.pc.z;
    s.mx = cam.f.x * g.pc.x / z + cam.f.z;
    s.my = cam.f.y * g.pc.y / z + cam.f.w;
    let margin = 1.0 + 1e-4;
    let ex = sqrt(k * a) * margin + 1e-3;
    let ey = sqrt(k * c) * margin + 1e-3;
    let w = f32(cam.width);
    let h = f32(cam.height);
    let finite = is_finite(s.mx) && is_finite(s.my) && is_finite(s.ca) && is_finite(s.cb) && is_finite(s.cc)
        && is_finite(ex) && is_finite(ey);
    if !finite || s.mx + ex < 0.0 || s.mx - ex > w || s.my + ey < 0.0 || s.my - ey > h {
        return culled();
    }
    s.depth = z;
    s.opacity = opacity;
    s.intensity = params[i * PARAMS + 11u];
    s.power_min = -(0.5 * k);
    // The pixel box: centres (x + ½) inside the extent, clipped to the image.
    let lo_x = max(ceil(s.mx - ex - 0.5), 0.0);
    let hi_x = min(floor(s.mx + ex - 0.5), w - 1.0);
    let lo_y = max(ceil(s.my - ey - 0.5), 0.0);
    let hi_y = min(floor(s.my + ey - 0.5), h - 1.0);
    if !(lo_x <= hi_x && lo_y <= hi_y) {
        return culled();
    }
    s.x0 = u32(lo_x);
    s.x1 = u32(hi_x);
    s.y0 = u32(lo_y);
    s.y1 = u32(hi_y);
    return s;
}

@compute @workgroup_size(256)
fn project(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let i = group_index(wid, nwg) * 256u + li;
    if i >= cam.n {
        return;
    }
    let s = project_one(i);
    splats[i] = s;
    var count = 0u;
    if s.x0 <= s.x1 {
        count = (s.x1 / TILE - s.x0 / TILE + 1u) * (s.y1 / TILE - s.y0 / TILE + 1u);
    }
    counts[i] = count;
}

@compute @workgroup_size(256)
fn emit(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let i = group_index(wid, nwg) * 256u + li;
    if i >= cam.n {
        return;
    }
    let s = splats[i];
    if s.x0 > s.x1 {
        return;
    }
    var at = counts[i];
    let depth_bits = bitcast<u32>(s.depth);
    for (var ty = s.y0 / TILE; ty <= s.y1 / TILE; ty++) {
        for (var tx = s.x0 / TILE; tx <= s.x1 / TILE; tx++) {
            key_tile[at] = ty * cam.tiles_x + tx;
            key_depth[at] = depth_bits;
            values[at] = i;
            at++;
        }
    }
}
