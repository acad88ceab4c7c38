// Stable LSD radix sort of (tile, depth) keys with the Gaussian index as value, 4 bits per
// pass (prepended: common.wgsl). The host runs 8 passes over the depth bits (positive f32,
// so their bit patterns sort as u32) and then as many as the tile count needs, ping-ponging
// between two buffer sets; stability makes equal depths keep the Gaussian order of `emit`.
//
// Per pass: `sort_count` histograms each 256-element block's digits into `hist`, laid out
// digit-major (hist[d · blocks + b]); the host scans `hist` exclusively; `sort_scatter` ranks
// each element among the equal digits before it in its block (an exclusive scan of 16 byte
// counters packed in a vec4u: counts before the last lane are ≤ 255, so no carry crosses
// lanes where it is read) and writes it at hist[d · blocks + b] + rank.

struct SortParams {
    n: u32,
    blocks: u32,
    shift: u32,
    // 0: digit from key_depth, 1: from key_tile
    use_tile: u32,
}

@group(0) @binding(0) var<uniform> so: SortParams;
@group(0) @binding(1) var<storage, read> tile_in: array<u32>;
@group(0) @binding(2) var<storage, read> depth_in: array<u32>;
@group(0) @binding(3) var<storage, read> value_in: array<u32>;
@group(0) @binding(4) var<storage, read_write> hist: array<u32>;
@group(0) @binding(5) var<storage, read_write> tile_out: array<u32>;
@group(0) @binding(6) var<storage, read_write> depth_out: array<u32>;
@group(0) @binding(7) var<storage, read_write> value_out: array<u32>;

var<workgroup> local_hist: array<atomic<u32>, 16>;
var<workgroup> packed: array<vec4u, 256>;

fn digit_of(i: u32) -> u32 {
    if so.use_tile == 1u {
        return (tile_in[i] >> so.shift) & 15u;
    }
    return (depth_in[i] >> so.shift) & 15u;
}

@compute @workgroup_size(256)
fn sort_count(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let block = group_index(wid, nwg);
    if li < 16u {
        atomicStore(&local_hist[li], 0u);
    }
    workgroupBarrier();
    let i = block * 256u + li;
    if i < so.n {
        atomicAdd(&local_hist[digit_of(i)], 1u);
    }
    workgroupBarrier();
    if li < 16u && block < so.blocks {
        hist[li * so.blocks + block] = atomicLoad(&local_hist[li]);
    }
}

@compute @workgroup_size(256)
fn sort_scatter(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let block = group_index(wid, nwg);
    let i = block * 256u + li;
    let valid = i < so.n;
    var d = 0u;
    var own = vec4u(0u);
    if valid {
        d = digit_of(i);
        own[d / 4u] = 1u << (8u * (d % 4u));
    }
    packed[li] = own;
    workgroupBarrier();
    for (var off = 1u; off < 256u; off = off * 2u) {
        var add = vec4u(0u);
        if li >= off {
            add = packed[li - off];
        }
        workgroupBarrier();
        packed[li] = packed[li] + add;
        workgroupBarrier();
    }
    if !valid {
        return;
    }
    var rank = 0u;
    if li > 0u {
        rank = (packed[li - 1u][d / 4u] >> (8u * (d % 4u))) & 255u;
    }
    let at = hist[d * so.blocks + block] + rank;
    tile_out[at] = tile_in[i];
    depth_out[at] = depth_in[i];
    value_out[at] = value_in[i];
}
