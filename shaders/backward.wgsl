// Back-to-front gradients per tile (prepended: common.wgsl).
//
// One 16×16 workgroup per tile walks the tile's list from the last contributing splat down,
// per pixel recovering Tᵢ = Tᵢ₊₁/(1 − αᵢ) and ∂X/∂αᵢ = Tᵢ(xᵢ − Sᵢ), Sᵢ₋₁ = αᵢxᵢ + (1 − αᵢ)Sᵢ
// (X ∈ {C, D, A}) as the CPU path does. Each splat's eight per-pixel contributions (∂μ, ∂conic,
// ∂z, ∂o, ∂c) are summed over the tile by a fixed tree in workgroup memory — no float atomics,
// so the result is the same on every run — and written to the splat's entry; `gather` then
// adds a Gaussian's entries over its tiles in tile order.

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> splats: array<Splat>;
@group(0) @binding(2) var<storage, read> values: array<u32>;
@group(0) @binding(3) var<storage, read> ranges: array<vec2u>;
@group(0) @binding(4) var<storage, read> image: array<f32>;
@group(0) @binding(5) var<storage, read> n_contrib: array<u32>;
@group(0) @binding(6) var<storage, read> pixel_grads: array<f32>;
@group(0) @binding(7) var<storage, read_write> entry_grads: array<f32>;

const BATCH: u32 = 128u;
var<workgroup> staged: array<Splat, 128>;
var<workgroup> red: array<f32, 2048>;
var<workgroup> sh_start: u32;
var<workgroup> sh_max_u: u32;
var<workgroup> sh_any_u: u32;
var<workgroup> sh_max: atomic<u32>;
var<workgroup> sh_any: atomic<u32>;

@compute @workgroup_size(16, 16)
fn backward(@builtin(workgroup_id) wid: vec3u, @builtin(local_invocation_id) lid: vec3u, @builtin(local_invocation_index) li: u32) {
    let tile = wid.y * cam.tiles_x + wid.x;
    let px = wid.x * TILE + lid.x;
    let py = wid.y * TILE + lid.y;
    let inside = px < cam.width && py < cam.height;
    if li == 0u {
        sh_start = ranges[tile].x;
        atomicStore(&sh_max, 0u);
        atomicStore(&sh_any, 0u);
    }
    workgroupBarrier();
    let plane = cam.width * cam.height;
    var t = 1.0;
    var nc = 0u;
    var gc = 0.0;
    var gd = 0.0;
    var ga = 0.0;
    if inside {
        let p = py * cam.width + px;
        t = image[3u * plane + p];
        nc = n_contrib[p];
        if (cam.grads_present & 1u) != 0u {
            gc = pixel_grads[p];
        }
        if (cam.grads_present & 2u) != 0u {
            gd = pixel_grads[plane + p];
        }
        if (cam.grads_present & 4u) != 0u {
            ga = pixel_grads[2u * plane + p];
        }
        atomicMax(&sh_max, nc);
    }
    workgroupBarrier();
    if li == 0u {
        sh_max_u = atomicLoad(&sh_max);
    }
    let max_n = workgroupUniformLoad(&sh_max_u);
    let start = workgroupUniformLoad(&sh_start);
    var sc = 0.0;
    var sd = 0.0;
    var sa = 0.0;
    var hi = max_n;
    loop {
        if hi == 0u {
            break;
        }
        let lo = max(hi, BATCH) - BATCH;
        workgroupBarrier();
        if li < BATCH && lo + li < hi {
            staged[li] = splats[values[start + lo + li]];
        }
        workgroupBarrier();
        for (var k = hi; k > lo; k--) {
            let s = staged[k - 1u - lo];
            var g = array<f32, 8>(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            var hit = false;
            if k - 1u < nc {
                let a = alpha_at(s, px, py);
                if a.hit {
                    hit = true;
                    let one_minus = 1.0 - a.alpha;
                    let t_i = t / one_minus;
                    let w = a.alpha * t_i;
                    g[7] = gc * w;
                    g[5] = gd * w;
                    let d_alpha = t_i * (gc * (s.intensity - sc) + gd * (s.depth - sd) + ga * (1.0 - sa));
                    sc = a.alpha * s.intensity + one_minus * sc;
                    sd = a.alpha * s.depth + one_minus * sd;
                    sa = a.alpha + one_minus * sa;
                    t = t_i;
                    if !a.clamped {
                        g[6] = d_alpha * a.gauss;
                        let g_power = d_alpha * a.alpha;
                        g[2] = -g_power * 0.5 * a.dx * a.dx;
                        g[3] = -g_power * a.dx * a.dy;
                        g[4] = -g_power * 0.5 * a.dy * a.dy;
                        g[0] = g_power * (s.ca * a.dx + s.cb * a.dy);
                        g[1] = g_power * (s.cb * a.dx + s.cc * a.dy);
                    }
                }
            }
            if hit {
                atomicStore(&sh_any, 1u);
            }
            workgroupBarrier();
            if li == 0u {
                sh_any_u = atomicLoad(&sh_any);
                atomicStore(&sh_any, 0u);
            }
            if workgroupUniformLoad(&sh_any_u) == 0u {
                continue;
            }
            for (var q = 0u; q < 8u; q++) {
                red[q * 256u + li] = g[q];
            }
            workgroupBarrier();
            for (var stride = 128u; stride > 0u; stride = stride / 2u) {
                if li < stride {
                    for (var q = 0u; q < 8u; q++) {
                        red[q * 256u + li] += red[q * 256u + li + stride];
                    }
                }
                workgroupBarrier();
            }
            if li == 0u {
                let e = start + k - 1u;
                for (var q = 0u; q < 8u; q++) {
                    entry_grads[8u * e + q] = red[q * 256u];
                }
            }
            workgroupBarrier();
        }
        hi = lo;
    }
}
