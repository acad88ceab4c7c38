// EWA projection geometry, shared by the projection and backward modules; they declare
// `params` (the packed map, PARAMS floats per Gaussian).

struct Geometry {
    valid: bool,
    pc: vec3f,
    // rotation rows, unit quaternion, its norm
    r0: vec3f,
    r1: vec3f,
    r2: vec3f,
    q: vec4f,
    q_norm: f32,
    s: vec3f,
    // Σ₃ rows
    s0: vec3f,
    s1: vec3f,
    s2: vec3f,
    // T = J W rows
    t0: vec3f,
    t1: vec3f,
    tx: f32,
    ty: f32,
    clamp_x: i32,
    clamp_y: i32,
    // Σ₂ (a, b, c)
    sigma2: vec3f,
}

fn geometry(i: u32, cam: Camera) -> Geometry {
    var g: Geometry;
    let b = i * PARAMS;
    let p = vec3f(params[b], params[b + 1u], params[b + 2u]);
    let w0 = cam.w0.xyz;
    let w1 = cam.w1.xyz;
    let w2 = cam.w2.xyz;
    g.pc = vec3f(dot(w0, p) + cam.t.x, dot(w1, p) + cam.t.y, dot(w2, p) + cam.t.z);
    let z = g.pc.z;
    g.valid = z >= NEAR_M;
    if !g.valid {
        return g;
    }
    let q_raw = vec4f(params[b + 6u], params[b + 7u], params[b + 8u], params[b + 9u]);
    let norm = sqrt(dot(q_raw, q_raw));
    var q = vec4f(1.0, 0.0, 0.0, 0.0);
    g.q_norm = 1.0;
    if norm > 0.0 {
        q = q_raw / norm;
        g.q_norm = norm;
    }
    g.q = q;
    let qw = q.x;
    let qx = q.y;
    let qy = q.z;
    let qz = q.w;
    g.r0 = vec3f(1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy));
    g.r1 = vec3f(2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx));
    g.r2 = vec3f(2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy));
    g.s = exp(vec3f(params[b + 3u], params[b + 4u], params[b + 5u]));
    let m0 = g.r0 * g.s;
    let m1 = g.r1 * g.s;
    let m2 = g.r2 * g.s;
    g.s0 = vec3f(dot(m0, m0), dot(m0, m1), dot(m0, m2));
    g.s1 = vec3f(dot(m1, m0), dot(m1, m1), dot(m1, m2));
    g.s2 = vec3f(dot(m2, m0), dot(m2, m1), dot(m2, m2));
    let fx = cam.f.x;
    let fy = cam.f.y;
    var ux = g.pc.x / z;
    var uy = g.pc.y / z;
    g.clamp_x = 0;
    g.clamp_y = 0;
    if ux < -cam.lim.x {
        ux = -cam.lim.x;
        g.clamp_x = -1;
    } else if ux > cam.lim.y {
        ux = cam.lim.y;
        g.clamp_x = 1;
    }
    if uy < -cam.lim.z {
        uy = -cam.lim.z;
        g.clamp_y = -1;
    } else if uy > cam.lim.w {
        uy = cam.lim.w;
        g.clamp_y = 1;
    }
    g.tx = ux * z;
    g.ty = uy * z;
    let j00 = fx / z;
    let j02 = -fx * g.tx / (z * z);
    let j11 = fy / z;
    let j12 = -fy * g.ty / (z * z);
    g.t0 = j00 * w0 + j02 * w2;
    g.t1 = j11 * w1 + j12 * w2;
    let st0 = vec3f(dot(g.s0, g.t0), dot(g.s1, g.t0), dot(g.s2, g.t0));
    let st1 = vec3f(dot(g.s0, g.t1), dot(g.s1, g.t1), dot(g.s2, g.t1));
    g.sigma2 = vec3f(dot(g.t0, st0) + 0.3, dot(g.t0, st1), dot(g.t1, st1) + 0.3);
    return g;
}

