// Per-Gaussian gradients (prepended: common.wgsl, geometry.wgsl).
//
// `gather`: one thread per Gaussian adds its entries' splat gradients over its tiles in
// row-major tile order (each entry found by binary search on (depth bits, index) inside the
// tile's sorted range — the same order the CPU path sums in), then runs the backward of the
// EWA projection (projection.rs, `project_backward`): ∂mean, ∂log-scale, ∂quaternion,
// ∂opacity logit, ∂intensity, and the Gaussian's share of the pose gradient for the left
// perturbation camera_from_world ← exp(δ)·camera_from_world, δ = (ρ, θ).
// `pose_reduce`: sums the shares 256 at a time by a fixed tree; the host adds the partial sums
// in f64.
//
// `out` holds 12 floats per Gaussian (the map's gradient, packed like `params`) and then 6 per
// Gaussian (the pose shares).

@group(0) @binding(0) var<uniform> cam: Camera;
@group(0) @binding(1) var<storage, read> params: array<f32>;
@group(0) @binding(2) var<storage, read> splats: array<Splat>;
@group(0) @binding(3) var<storage, read> ranges: array<vec2u>;
@group(0) @binding(4) var<storage, read> key_depth: array<u32>;
@group(0) @binding(5) var<storage, read> values: array<u32>;
@group(0) @binding(6) var<storage, read> entry_grads: array<f32>;
@group(0) @binding(7) var<storage, read_write> out: array<f32>;

// ∂L/∂q_raw from ∂L/∂R (rows g0, g1, g2) for R(q/|q|).
fn quaternion_backward(g0: vec3f, g1: vec3f, g2: vec3f, q: vec4f, norm: f32) -> vec4f {
    let w = q.x;
    let x = q.y;
    let y = q.z;
    let z = q.w;
    let dw = g0.y * (-2.0 * z) + g0.z * (2.0 * y) + g1.x * (2.0 * z) + g1.z * (-2.0 * x) + g2.x * (-2.0 * y) + g2.y * (2.0 * x);
    let dx = g0.y * (2.0 * y) + g0.z * (2.0 * z) + g1.x * (2.0 * y) + g1.y * (-4.0 * x) + g1.z * (-2.0 * w) + g2.x * (2.0 * z)
        + g2.y * (2.0 * w) + g2.z * (-4.0 * x);
    let dy = g0.x * (-4.0 * y) + g0.y * (2.0 * x) + g0.z * (2.0 * w) + g1.x * (2.0 * x) + g1.z * (2.0 * z) + g2.x * (-2.0 * w)
        + g2.y * (2.0 * z) + g2.z * (-4.0 * y);
    let dz = g0.x * (-4.0 * z) + g0.y * (-2.0 * w) + g0.z * (2.0 * x) + g1.x * (2.0 * w) + g1.y * (-4.0 * z) + g1.z * (2.0 * y)
        + g2.x * (2.0 * x) + g2.y * (2.0 * y);
    let gu = vec4f(dw, dx, dy, dz);
    let proj = dot(gu, q);
    return (gu - proj * q) / norm;
}

fn write_zero(i: u32) {
    for (var q = 0u; q < PARAMS; q++) {
        out[PARAMS * i + q] = 0.0;
    }
    for (var q = 0u; q < 6u; q++) {
        out[PARAMS * cam.n + 6u * i + q] = 0.0;
    }
}

// The splat's summed gradient: ∂μ (2), ∂conic (3), ∂z, ∂o, ∂c.
fn summed(i: u32, s: Splat) -> array<f32, 8> {
    var acc = array<f32, 8>(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let depth_bits = bitcast<u32>(s.depth);
    for (var ty = s.y0 / TILE; ty <= s.y1 / TILE; ty++) {
        for (var tx = s.x0 / TILE; tx <= s.x1 / TILE; tx++) {
            let r = ranges[ty * cam.tiles_x + tx];
            var lo = r.x;
            var hi = r.y;
            while lo < hi {
                let mid = (lo + hi) / 2u;
                let kd = key_depth[mid];
                if kd < depth_bits || (kd == depth_bits && values[mid] < i) {
                    lo = mid + 1u;
                } else {
                    hi = mid;
                }
            }
            if lo < r.y && values[lo] == i {
                for (var q = 0u; q < 8u; q++) {
                    acc[q] += entry_grads[8u * lo + q];
                }
            }
        }
    }
    return acc;
}

@compute @workgroup_size(256)
fn gather(@builtin(workgroup_id) wid: vec3u, @builtin(num_workgroups) nwg: vec3u, @builtin(local_invocation_index) li: u32) {
    let i = group_index(wid, nwg) * 256u + li;
    if i >= cam.n {
        return;
    }
    let s = splats[i];
    let g = geometry(i, cam);
    if s.x0 > s.x1 || !g.valid {
        write_zero(i);
        return;
    }
    let sg = summed(i, s);
    let fx = cam.f.x;
    let fy = cam.f.y;
    let x = g.pc.x;
    let y = g.pc.y;
    let z = g.pc.z;
    // Conic → Σ₂: G_Σ = −Q G_Q Q.
    let a = g.sigma2.x;
    let b = g.sigma2.y;
    let c = g.sigma2.z;
    let det = a * c - b * b;
    let q00 = c / det;
    let q01 = -b / det;
    let q11 = a / det;
    let gq00 = sg[2];
    let gq01 = sg[3] * 0.5;
    let gq11 = sg[4];
    let qg00 = q00 * gq00 + q01 * gq01;
    let qg01 = q00 * gq01 + q01 * gq11;
    let qg10 = q01 * gq00 + q11 * gq01;
    let qg11 = q01 * gq01 + q11 * gq11;
    let gs00 = -(qg00 * q00 + qg01 * q01);
    let gs01 = -(qg00 * q01 + qg01 * q11);
    let gs10 = -(qg10 * q00 + qg11 * q01);
    let gs11 = -(qg10 * q01 + qg11 * q11);
    // Σ₂ = T Σ₃ Tᵀ: G_Σ₃ = Tᵀ G_Σ T (rows), G_T = 2 G_Σ T Σ₃.
    let t0 = g.t0;
    let t1 = g.t1;
    let u0 = gs00 * t0 + gs01 * t1;
    let u1 = gs10 * t0 + gs11 * t1;
    let gS0 = t0.x * u0 + t1.x * u1;
    let gS1 = t0.y * u0 + t1.y * u1;
    let gS2 = t0.z * u0 + t1.z * u1;
    let ts0 = t0.x * g.s0 + t0.y * g.s1 + t0.z * g.s2;
    let ts1 = t1.x * g.s0 + t1.y * g.s1 + t1.z * g.s2;
    let gt0 = 2.0 * (gs00 * ts0 + gs01 * ts1);
    let gt1 = 2.0 * (gs10 * ts0 + gs11 * ts1);
    // T = J W: G_J = G_T Wᵀ, G_W = Jᵀ G_T.
    let w0 = cam.w0.xyz;
    let w1 = cam.w1.xyz;
    let w2 = cam.w2.xyz;
    let gj0 = vec3f(dot(gt0, w0), dot(gt0, w1), dot(gt0, w2));
    let gj1 = vec3f(dot(gt1, w0), dot(gt1, w1), dot(gt1, w2));
    let j00 = fx / z;
    let j02 = -fx * g.tx / (z * z);
    let j11 = fy / z;
    let j12 = -fy * g.ty / (z * z);
    let gw0 = j00 * gt0;
    let gw1 = j11 * gt1;
    let gw2 = j02 * gt0 + j12 * gt1;
    // J, μ and depth → p_c.
    let z2 = z * z;
    let z3 = z2 * z;
    var gpc = vec3f(0.0, 0.0, sg[5]);
    gpc.z += gj0.x * (-fx / z2) + gj0.z * (2.0 * fx * g.tx / z3) + gj1.y * (-fy / z2) + gj1.z * (2.0 * fy * g.ty / z3);
    let g_tx = gj0.z * (-fx / z2);
    let g_ty = gj1.z * (-fy / z2);
    if g.clamp_x == 0 {
        gpc.x += g_tx;
    } else if g.clamp_x < 0 {
        gpc.z += g_tx * (-cam.lim.x);
    } else {
        gpc.z += g_tx * cam.lim.y;
    }
    if g.clamp_y == 0 {
        gpc.y += g_ty;
    } else if g.clamp_y < 0 {
        gpc.z += g_ty * (-cam.lim.z);
    } else {
        gpc.z += g_ty * cam.lim.w;
    }
    gpc.x += sg[0] * fx / z;
    gpc.z += sg[0] * (-fx * x / z2);
    gpc.y += sg[1] * fy / z;
    gpc.z += sg[1] * (-fy * y / z2);
    let mean = gpc.x * w0 + gpc.y * w1 + gpc.z * w2;
    // Pose: P = W G_Wᵀ, P[r][c] = w_r · gw_c.
    let p01 = dot(w0, gw1);
    let p02 = dot(w0, gw2);
    let p10 = dot(w1, gw0);
    let p12 = dot(w1, gw2);
    let p20 = dot(w2, gw0);
    let p21 = dot(w2, gw1);
    // Σ₃ = M Mᵀ, M = R_g S: G_M = 2 G_Σ₃ M.
    let m0 = g.r0 * g.s;
    let m1 = g.r1 * g.s;
    let m2 = g.r2 * g.s;
    let gm0 = 2.0 * (gS0.x * m0 + gS0.y * m1 + gS0.z * m2);
    let gm1 = 2.0 * (gS1.x * m0 + gS1.y * m1 + gS1.z * m2);
    let gm2 = 2.0 * (gS2.x * m0 + gS2.y * m1 + gS2.z * m2);
    let log_scale = (g.r0 * gm0 + g.r1 * gm1 + g.r2 * gm2) * g.s;
    let rot = quaternion_backward(gm0 * g.s, gm1 * g.s, gm2 * g.s, g.q, g.q_norm);
    let o = sigmoid(params[PARAMS * i + 10u]);
    let base = PARAMS * i;
    out[base] = mean.x;
    out[base + 1u] = mean.y;
    out[base + 2u] = mean.z;
    out[base + 3u] = log_scale.x;
    out[base + 4u] = log_scale.y;
    out[base + 5u] = log_scale.z;
    out[base + 6u] = rot.x;
    out[base + 7u] = rot.y;
    out[base + 8u] = rot.z;
    out[base + 9u] = rot.w;
    out[base + 10u] = sg[6] * o * (1.0 - o);
    out[base + 11u] = sg[7];
    let pb = PARAMS * cam.n + 6u * i;
    out[pb] = gpc.x;
    out[pb + 1u] = gpc.y;
    out[pb + 2u] = gpc.z;
    out[pb + 3u] = y * gpc.z - z * gpc.y + p12 - p21;
    out[pb + 4u] = z * gpc.x - x * gpc.z + p20 - p02;
    out[pb + 5u] = x * gpc.y - y * gpc.x + p01 - p10;
}
