// Tile ranges and front-to-back blending (prepended: common.wgsl).
//
// `tile_ranges`: after the sort, each tile's entries are contiguous; a tile's [start, end) is
// found where the tile key changes. `forward`: one 16×16 workgroup per tile, one thread per
// pixel, splats staged 256 at a time in workgroup memory; per pixel the CPU rules of
// blend.rs (Kerbl et al. 2023, Eq. 3): C = Σ cᵢαᵢTᵢ, D = Σ zᵢαᵢTᵢ, A = 1 − T_end, stop before
// a splat that would take T below 1e-4. Writes four planes (intensity, depth, opacity,
// final T), per pixel 1 + the tile-list position of the last blended splat, and per tile the
// largest of those (`reach`, for `touched`).

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> splats: array<Splat>;
@group(0) @binding(2) var<storage, read> values: array<u32>;
@group(0) @binding(3) var<storage, read_write> ranges: array<vec2u>;
@group(0) @binding(4) var<storage, read_write> image: array<f32>;
@group(0) @binding(5) var<storage, read_write> n_contrib: array<u32>;
@group(0) @binding(6) var<storage, read> key_tile: array<u32>;
// Per tile, the largest 1 + list position any pixel blended (0: none).
@group(0) @binding(7) var<storage, read_write> reach: array<u32>;
// Per Gaussian, 1 where some pixel reached it (`touched`).
@group(0) @binding(8) var<storage, read_write> touched_flags: array<atomic<u32>>;

@compute @workgroup_size(256)
fn tile_ranges(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let e = group_index(wid, nwg) * 256u + li;
    let n = cam.n_entries;
    if e >= n {
        return;
    }
    let t = key_tile[e];
    if e == 0u || key_tile[e - 1u] != t {
        ranges[t].x = e;
    }
    if e == n - 1u || key_tile[e + 1u] != t {
        ranges[t].y = e + 1u;
    }
}

var<workgroup> staged: array<Splat, 256>;
var<workgroup> sh_start: u32;
var<workgroup> sh_count: u32;
var<workgroup> sh_done_u: u32;
var<workgroup> sh_done: atomic<u32>;
var<workgroup> sh_reach: atomic<u32>;

@compute @workgroup_size(16, 16)
fn forward(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_id) lid: vec3u, @builtin(local_invocation_index) li: u32) {
    let tile = wid.y * cam.tiles_x + wid.x;
    let px = wid.x * TILE + lid.x;
    let py = wid.y * TILE + lid.y;
    let inside = px < cam.width && py < cam.height;
    let n_pixels = min(cam.width - wid.x * TILE, TILE) * min(cam.height - wid.y * TILE, TILE);
    if li == 0u {
        let r = ranges[tile];
        sh_start = r.x;
        sh_count = r.y - r.x;
        atomicStore(&sh_done, 0u);
        atomicStore(&sh_reach, 0u);
    }
    let start = workgroupUniformLoad(&sh_start);
    let count = workgroupUniformLoad(&sh_count);
    var done = !inside;
    var t = 1.0;
    var color = 0.0;
    var depth = 0.0;
    var last = 0u;
    for (var b = 0u; b < count; b += 256u) {
        if li == 0u {
            sh_done_u = atomicLoad(&sh_done);
        }
        if workgroupUniformLoad(&sh_done_u) == n_pixels {
            break;
        }
        if b + li < count {
            staged[li] = splats[values[start + b + li]];
        }
        workgroupBarrier();
        if !done {
            let m = min(256u, count - b);
            for (var j = 0u; j < m; j++) {
                let s = staged[j];
                let a = alpha_at(s, px, py);
                if !a.hit {
                    continue;
                }
                let t_next = t * (1.0 - a.alpha);
                if t_next < T_MIN {
                    done = true;
                    atomicAdd(&sh_done, 1u);
                    break;
                }
                let w = a.alpha * t;
                color += w * s.intensity;
                depth += w * s.depth;
                t = t_next;
                last = b + j + 1u;
            }
        }
        workgroupBarrier();
    }
    atomicMax(&sh_reach, last);
    workgroupBarrier();
    if li == 0u {
        reach[tile] = atomicLoad(&sh_reach);
    }
    if inside {
        let plane = cam.width * cam.height;
        let p = py * cam.width + px;
        image[p] = color;
        image[plane + p] = depth;
        image[2u * plane + p] = 1.0 - t;
        image[3u * plane + p] = t;
        n_contrib[p] = last;
    }
}

// The Gaussians some pixel of their tile reached before its transmittance ran out: entry e of
// tile t counts when its list position is below the tile's reach (MonoGS's n_touched > 0).
@compute @workgroup_size(256)
fn touched(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let e = group_index(wid, nwg) * 256u + li;
    if e >= cam.n_entries {
        return;
    }
    let t = key_tile[e];
    if e - ranges[t].x < reach[t] {
        atomicStore(&touched_flags[values[e]], 1u);
    }
}
