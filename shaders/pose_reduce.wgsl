// The pose gradient: each workgroup sums 256 Gaussians' shares (gather.wgsl) by a fixed tree
// and writes six partial sums; the host adds the partials in f64, in order (prepended:
// common.wgsl).

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> shares: array<f32>;
@group(0) @binding(2) var<storage, read_write> partials: array<f32>;

var<workgroup> red: array<f32, 1536>;

@compute @workgroup_size(256)
fn pose_reduce(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let block = group_index(wid, nwg);
    let i = block * 256u + li;
    for (var q = 0u; q < 6u; q++) {
        var v = 0.0;
        if i < cam.n {
            v = shares[PARAMS * cam.n + 6u * i + q];
        }
        red[q * 256u + li] = v;
    }
    workgroupBarrier();
    for (var stride = 128u; stride > 0u; stride = stride / 2u) {
        if li < stride {
            for (var q = 0u; q < 6u; q++) {
                red[q * 256u + li] += red[q * 256u + li + stride];
            }
        }
        workgroupBarrier();
    }
    if li < 6u {
        partials[6u * block + li] = red[li * 256u];
    }
}
