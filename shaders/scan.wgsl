// Exclusive prefix sum of u32, in place, any length (prepended: common.wgsl).
//
// `scan_block`: each workgroup scans 256 values (Hillis–Steele in workgroup memory, a fixed
// order) and writes its total to `sums`; the host scans `sums` the same way, level after level,
// then `scan_add` adds each block's scanned total back. Integer sums: exact and deterministic.

struct ScanParams {
    n: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}

@group(0) @binding(0) var<uniform> sp: ScanParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> sums: array<u32>;

var<workgroup> buf: array<u32, 256>;

@compute @workgroup_size(256)
fn scan_block(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let block = group_index(wid, nwg);
    let i = block * 256u + li;
    var own = 0u;
    if i < sp.n {
        own = data[i];
    }
    buf[li] = own;
    workgroupBarrier();
    for (var off = 1u; off < 256u; off = off * 2u) {
        var add = 0u;
        if li >= off {
            add = buf[li - off];
        }
        workgroupBarrier();
        buf[li] = buf[li] + add;
        workgroupBarrier();
    }
    if i < sp.n {
        data[i] = buf[li] - own;
    }
    if li == 255u {
        sums[block] = buf[255];
    }
}

@compute @workgroup_size(256)
fn scan_add(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let block = group_index(wid, nwg);
    let i = block * 256u + li;
    if i < sp.n {
        data[i] = data[i] + sums[block];
    }
}
