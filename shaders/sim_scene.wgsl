// The simulator's scene on the GPU (`[camera.render] backend = "wgpu"`): the same ray casting,
// materials, temperature fields, band radiance and mirror reflections as the CPU renderer
// (`simulator/src/render.rs`, `scene/`), in f32 with times relative to the dispatch's base
// time (so that a 30 s sequence keeps microsecond resolution). The counter-based noise keys
// are 64-bit on the CPU; WGSL has no 64-bit integers, so they are carried as vec2<u32>
// (low, high) with exact wrapping add, multiply and shifts: the lattice values are the CPU's
// to the 24 bits an f32 holds.
//
// Concatenated in front of `sim_camera.wgsl` (the entry points).

struct Params {
    width: u32, height: u32, spp: u32, n_fine: u32,
    n_nodes: u32, n_static_shapes: u32, n_moving_shapes: u32, max_bounces: u32,
    t_start: f32, t_end: f32, first_row: f32, line_time: f32,
    pixel_time: f32, tau: f32, shutter_start: f32, shutter_end: f32,
    shutter_l0: f32, shutter_l1: f32, sky_zenith_k: f32, sky_horizon_k: f32,
    ground_k: f32, reflected_l: f32, air_l: f32, extinction: f32,
    band_len: u32, n_grid: u32, pose_per_pixel: u32, n_pixels: u32,
    n_ring: u32, pad0: u32, pad1: u32, pad2: u32,
}

// A node of the skip-link hierarchy (`geometry::Accelerator`); boxes rounded outwards to f32.
struct Node { lo: vec3<f32>, entry: u32, hi: vec3<f32>, exit: u32, shape: u32, p0: u32, p1: u32, p2: u32, }

// kind 0: triangle a = (v0, n.x), b = (e1, n.y), c = (e2, n.z); 1: sphere a = (centre, r);
// 2: cylinder a = (base, r), b = (axis, height).
struct Shape { a: vec4<f32>, b: vec4<f32>, c: vec4<f32>, kind: u32, object: u32, p0: u32, p1: u32, }

struct Object {
    r0: vec4<f32>, r1: vec4<f32>, r2: vec4<f32>,   // object_from_world at rest, rows [R | t]
    gradient: vec4<f32>,                            // K/m
    motion: vec4<f32>,                              // amplitude (m), w = angular frequency (rad/s)
    kind: u32, reflection: u32, octaves: u32, has_motion: u32,
    value_k: f32, amplitude_k: f32, inv_scale: f32, emissivity: f32,
    grazing: f32, heat_delta_k: f32, heat_tau_s: f32, heat_since_s: f32,  // heat_since: base − start (tau 0: none)
    motion_phase: f32, tex_offset: u32, tex_w: u32, tex_h: u32,
    tex_size: vec2<f32>, tex_min_k: f32, pad: f32,
    streams: array<vec4<u32>, 4>,                   // octave keys (lo, hi) × 8
}

// A pose of the interval's grid (or of a row, for the sharp render): q = (x, y, z, w),
// p = (translation, time relative to the base).
struct GridPose { q: vec4<f32>, p: vec4<f32>, }

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> nodes: array<Node>;
@group(0) @binding(2) var<storage, read> shapes: array<Shape>;
@group(0) @binding(3) var<storage, read> objects: array<Object>;
@group(0) @binding(4) var<storage, read> floats: array<f32>;       // band table (L, dL/dT) per K, then textures
@group(0) @binding(5) var<storage, read> grid: array<GridPose>;
@group(0) @binding(6) var<storage, read> rays: array<vec4<f32>>;   // sub-pixel rays, then centre rays
@group(0) @binding(7) var<storage, read> steps: array<u32>;
@group(0) @binding(8) var<storage, read_write> state: array<f32>;
@group(0) @binding(9) var<storage, read_write> incident: array<vec2<u32>>;  // (radiance bits, surface)
// Each kernel's compact results (`GpuCamera` reads back only these words): advance, the
// signal bits per pixel then (samples, probes) per tile; depth, (z, cos) per pixel; sharp, the
// radiance per pixel.
@group(0) @binding(10) var<storage, read_write> outputs: array<u32>;

const BAND_MIN_K: f32 = 150.0;
const RAY_EPSILON_M: f32 = 1e-6;
const NO_HIT: f32 = 3.0e38;
const SHUTTER_SURFACE: u32 = 0xffffffffu;
// Barycentric slack: in f32 a ray along the edge two triangles share can pass between them
// (Möller–Trumbore is not watertight), and a probe that sees the background there is taken for
// an edge crossing. The slack overlaps neighbours by a few µm of a metre-sized triangle.
const BARY_EPSILON: f32 = 1e-6;

// ---- 64-bit words as (lo, hi) ----

fn mul32(a: u32, b: u32) -> vec2<u32> {
    let a0 = a & 0xffffu; let a1 = a >> 16u;
    let b0 = b & 0xffffu; let b1 = b >> 16u;
    let p00 = a0 * b0; let p01 = a0 * b1; let p10 = a1 * b0; let p11 = a1 * b1;
    let mid = (p00 >> 16u) + (p01 & 0xffffu) + (p10 & 0xffffu);
    return vec2<u32>((p00 & 0xffffu) | (mid << 16u), p11 + (p01 >> 16u) + (p10 >> 16u) + (mid >> 16u));
}

fn mul64(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let low = mul32(a.x, b.x);
    return vec2<u32>(low.x, low.y + a.x * b.y + a.y * b.x);
}

fn add64(a: vec2<u32>, b: vec2<u32>) -> vec2<u32> {
    let lo = a.x + b.x;
    return vec2<u32>(lo, a.y + b.y + select(0u, 1u, lo < a.x));
}

// a >> s for 0 < s < 32.
fn shr64(a: vec2<u32>, s: u32) -> vec2<u32> {
    return vec2<u32>((a.x >> s) | (a.y << (32u - s)), a.y >> s);
}

// SplitMix64's finaliser (`rng::mix`).
fn mix64(z0: vec2<u32>) -> vec2<u32> {
    var z = add64(z0, vec2<u32>(0x7f4a7c15u, 0x9e3779b9u));
    z = mul64(z ^ shr64(z, 30u), vec2<u32>(0x1ce4e5b9u, 0xbf58476du));
    z = mul64(z ^ shr64(z, 27u), vec2<u32>(0x133111ebu, 0x94d049bbu));
    return z ^ shr64(z, 31u);
}

// `RandomStream::uniform_fast` to 24 bits.
fn uniform_fast(stream: vec2<u32>, key: vec2<u32>) -> f32 {
    return f32(mix64(stream ^ key).y >> 8u) * (1.0 / 16777216.0);
}

fn sign_extend(x: i32) -> vec2<u32> {
    return vec2<u32>(bitcast<u32>(x), select(0u, 0xffffffffu, x < 0));
}

fn lattice(stream: vec2<u32>, c: vec3<i32>) -> f32 {
    let key = mul64(sign_extend(c.x), vec2<u32>(0x9e3779b1u, 0u))
        ^ mul64(sign_extend(c.y), vec2<u32>(0xc2b2ae63u, 0x85ebca77u))
        ^ mul64(sign_extend(c.z), vec2<u32>(0x27d4eb4fu, 0xc2b2ae3du));
    return 2.0 * uniform_fast(stream, key) - 1.0;
}

// Trilinear lattice noise with smoothstep weights (`material::value_noise`).
fn value_noise(p: vec3<f32>, stream: vec2<u32>) -> f32 {
    let cell = floor(p);
    let f = p - cell;
    let s = f * f * (3.0 - 2.0 * f);
    let c = vec3<i32>(cell);
    let x00 = mix(lattice(stream, c), lattice(stream, c + vec3<i32>(1, 0, 0)), s.x);
    let x10 = mix(lattice(stream, c + vec3<i32>(0, 1, 0)), lattice(stream, c + vec3<i32>(1, 1, 0)), s.x);
    let x01 = mix(lattice(stream, c + vec3<i32>(0, 0, 1)), lattice(stream, c + vec3<i32>(1, 0, 1)), s.x);
    let x11 = mix(lattice(stream, c + vec3<i32>(0, 1, 1)), lattice(stream, c + vec3<i32>(1, 1, 1)), s.x);
    return mix(mix(x00, x10, s.y), mix(x01, x11, s.y), s.z);
}

fn octave_stream(o: u32, i: u32) -> vec2<u32> {
    let pair = objects[o].streams[i / 2u];
    return select(pair.zw, pair.xy, i % 2u == 0u);
}

fn fbm(o: u32, p: vec3<f32>) -> f32 {
    var sum = 0.0; var amp = 1.0; var freq = 1.0; var norm = 0.0;
    for (var i = 0u; i < objects[o].octaves; i++) {
        sum += amp * value_noise(p * freq, octave_stream(o, i));
        norm += amp;
        amp *= 0.5;
        freq *= 2.0;
    }
    return sum / norm;
}

// ---- radiometry ----

// Band radiance by cubic Hermite interpolation of the table (`BandRadiance::radiance`),
// clamped to the table's 150–1500 K.
fn band_radiance(temperature_k: f32) -> f32 {
    let x = clamp(temperature_k - BAND_MIN_K, 0.0, f32(params.band_len - 1u) - 1e-3);
    let i = u32(x);
    let s = x - f32(i);
    let p0 = floats[2u * i]; let m0 = floats[2u * i + 1u];
    let p1 = floats[2u * i + 2u]; let m1 = floats[2u * i + 3u];
    let s2 = s * s; let s3 = s2 * s;
    return (2.0 * s3 - 3.0 * s2 + 1.0) * p0 + (s3 - 2.0 * s2 + s) * m0 + (-2.0 * s3 + 3.0 * s2) * p1 + (s3 - s2) * m1;
}

fn background_k(dir: vec3<f32>) -> f32 {
    if dir.z >= 0.0 {
        let w = pow(1.0 - dir.z, 4.0);
        return params.sky_zenith_k + (params.sky_horizon_k - params.sky_zenith_k) * w;
    }
    return params.ground_k;
}

// ---- materials ----

fn texture_k(o: u32, p: vec3<f32>) -> f32 {
    let w = f32(objects[o].tex_w); let h = f32(objects[o].tex_h);
    let u = clamp((p.x / objects[o].tex_size.x + 0.5) * w - 0.5, 0.0, w - 1.0);
    let v = clamp((0.5 - p.y / objects[o].tex_size.y) * h - 0.5, 0.0, h - 1.0);
    let x0 = u32(floor(u)); let y0 = u32(floor(v));
    let x1 = min(x0 + 1u, objects[o].tex_w - 1u); let y1 = min(y0 + 1u, objects[o].tex_h - 1u);
    let fx = u - f32(x0); let fy = v - f32(y0);
    let base = objects[o].tex_offset;
    let k00 = floats[base + y0 * objects[o].tex_w + x0]; let k10 = floats[base + y0 * objects[o].tex_w + x1];
    let k01 = floats[base + y1 * objects[o].tex_w + x0]; let k11 = floats[base + y1 * objects[o].tex_w + x1];
    return (k00 * (1.0 - fx) + k10 * fx) * (1.0 - fy) + (k01 * (1.0 - fx) + k11 * fx) * fy;
}

fn temperature_k(o: u32, p: vec3<f32>, t: f32) -> f32 {
    var base = objects[o].value_k;
    switch objects[o].kind {
        case 1u: { base = objects[o].value_k + dot(objects[o].gradient.xyz, p); }
        case 2u: { base = objects[o].value_k + objects[o].amplitude_k * fbm(o, p * objects[o].inv_scale); }
        case 3u: { base = texture_k(o, p); }
        default: {}
    }
    let since = t + objects[o].heat_since_s;
    if objects[o].heat_tau_s > 0.0 && since > 0.0 {
        base += objects[o].heat_delta_k * (1.0 - exp(-since / objects[o].heat_tau_s));
    }
    return base;
}

fn emissivity(o: u32, cos_theta: f32) -> f32 {
    if objects[o].grazing > 0.0 {
        let x = 1.0 - clamp(cos_theta, 0.0, 1.0);
        return objects[o].emissivity * (1.0 - select(0.0, pow(x, objects[o].grazing), x > 0.0));
    }
    return objects[o].emissivity;
}

fn displacement(o: u32, t: f32) -> vec3<f32> {
    return objects[o].motion.xyz * sin(objects[o].motion.w * t + objects[o].motion_phase);
}

fn point_in_object(o: u32, world: vec3<f32>, t: f32) -> vec3<f32> {
    var p = world;
    if objects[o].has_motion != 0u {
        p -= displacement(o, t);
    }
    let h = vec4<f32>(p, 1.0);
    return vec3<f32>(dot(objects[o].r0, h), dot(objects[o].r1, h), dot(objects[o].r2, h));
}

// ---- geometry ----

struct Hit { t: f32, normal: vec3<f32>, object: u32, found: bool, }

// b² − a·c of |o + t·d|² = r² without the cancellation of the textbook form: a·(r² − |l|²) with
// l = o − (b/a)·d the closest approach (Ray Tracing Gems, ch. 7). In f32 the textbook form puts a
// thin cylinder's silhouette 1e-3 px off at 6 m, which moves a slow edge crossing by tens of µs.
fn stable_discriminant(o: vec3<f32>, d: vec3<f32>, a: f32, b: f32, r: f32) -> f32 {
    let l = o - (b / a) * d;
    return a * (r * r - dot(l, l));
}

fn intersect_shape(s: Shape, o: vec3<f32>, d: vec3<f32>, t_min: f32, t_max: f32, hit: ptr<function, Hit>) {
    switch s.kind {
        case 0u: {
            let e1 = s.b.xyz; let e2 = s.c.xyz;
            let p = cross(d, e2);
            let det = dot(e1, p);
            if abs(det) < 1e-14 { return; }
            let inv = 1.0 / det;
            let sv = o - s.a.xyz;
            let u = dot(sv, p) * inv;
            if u < -BARY_EPSILON || u > 1.0 + BARY_EPSILON { return; }
            let q = cross(sv, e1);
            let v = dot(d, q) * inv;
            if v < -BARY_EPSILON || u + v > 1.0 + BARY_EPSILON { return; }
            let t = dot(e2, q) * inv;
            if t > t_min && t < t_max {
                *hit = Hit(t, vec3<f32>(s.a.w, s.b.w, s.c.w), s.object, true);
            }
        }
        case 1u: {
            let oc = o - s.a.xyz;
            let b = dot(oc, d);
            let a = dot(d, d);
            let disc = stable_discriminant(oc, d, a, b, s.a.w);
            if disc < 0.0 { return; }
            let sq = sqrt(disc);
            let t0 = (-b - sq) / a;
            let t1 = (-b + sq) / a;
            if t0 > t_min && t0 < t_max {
                *hit = Hit(t0, (oc + d * t0) / s.a.w, s.object, true);
            } else if t1 > t_min && t1 < t_max {
                *hit = Hit(t1, (oc + d * t1) / s.a.w, s.object, true);
            }
        }
        default: { intersect_cylinder(s, o, d, t_min, t_max, hit); }
    }
}

fn intersect_cylinder(s: Shape, o: vec3<f32>, d: vec3<f32>, t_min: f32, t_max0: f32, hit: ptr<function, Hit>) {
    let axis = s.b.xyz; let radius = s.a.w; let height = s.b.w;
    var t_max = t_max0;
    let oc = o - s.a.xyz;
    let d_ax = dot(d, axis); let o_ax = dot(oc, axis);
    let d_perp = d - axis * d_ax; let o_perp = oc - axis * o_ax;
    let a = dot(d_perp, d_perp);
    if a > 1e-18 {
        let b = dot(o_perp, d_perp);
        let disc = stable_discriminant(o_perp, d_perp, a, b, radius);
        if disc >= 0.0 {
            let sq = sqrt(disc);
            for (var k = 0; k < 2; k++) {
                let t = select((-b + sq) / a, (-b - sq) / a, k == 0);
                let h = o_ax + t * d_ax;
                if t > t_min && t < t_max && h >= 0.0 && h <= height {
                    *hit = Hit(t, (o_perp + d_perp * t) / radius, s.object, true);
                    t_max = t;
                    break;
                }
            }
        }
    }
    if abs(d_ax) > 1e-18 {
        for (var k = 0; k < 2; k++) {
            let cap_h = select(height, 0.0, k == 0);
            let n = select(axis, -axis, k == 0);
            let t = (cap_h - o_ax) / d_ax;
            let r = o_perp + d_perp * t;
            if t > t_min && t < t_max && dot(r, r) <= radius * radius {
                *hit = Hit(t, n, s.object, true);
                t_max = t;
            }
        }
    }
}

fn slab(n: Node, o: vec3<f32>, inv_dir: vec3<f32>, t_max: f32) -> bool {
    let a = (n.lo - o) * inv_dir;
    let b = (n.hi - o) * inv_dir;
    let lo = min(a, b); let hi = max(a, b);
    let t0 = max(max(max(lo.x, lo.y), lo.z), 0.0);
    let t1 = min(min(min(hi.x, hi.y), hi.z), t_max);
    return t0 <= t1;
}

fn safe_inverse(x: f32) -> f32 {
    return select(1.0 / x, select(-1e30, 1e30, x >= 0.0), abs(x) < 1e-30);
}

// Nearest hit at time t (static hierarchy, then the moving objects' shapes shifted into their
// rest frame), normal oriented against the ray (`Scene::intersect`).
fn intersect_scene(o: vec3<f32>, d: vec3<f32>, t_min: f32, t: f32) -> Hit {
    var hit = Hit(NO_HIT, vec3<f32>(0.0), 0u, false);
    let inv_dir = vec3<f32>(safe_inverse(d.x), safe_inverse(d.y), safe_inverse(d.z));
    var index = 0u;
    while index < params.n_nodes {
        let node = nodes[index];
        if node.entry == 0xffffffffu {
            intersect_shape(shapes[node.shape], o, d, t_min, hit.t, &hit);
            index = node.exit;
        } else if slab(node, o, inv_dir, hit.t) {
            index = node.entry;
        } else {
            index = node.exit;
        }
    }
    for (var i = 0u; i < params.n_moving_shapes; i++) {
        let s = shapes[params.n_static_shapes + i];
        intersect_shape(s, o - displacement(s.object, t), d, t_min, hit.t, &hit);
    }
    if hit.found && dot(hit.normal, d) > 0.0 {
        hit.normal = -hit.normal;
    }
    return hit;
}

// ---- shading ----

struct Trace { radiance: f32, distance: f32, cos_incidence: f32, surface: u32, }

fn surface_key(object: u32, reflected: u32) -> u32 {
    return ((object + 1u) * 0x9e3779b9u) ^ ((reflected << 17u) | (reflected >> 15u));
}

// Radiance along a ray (`Renderer::trace`, environment reflections): emission, mirror bounces
// up to the budget, the reflected ambient at diffuse surfaces and at the budget's end, and the
// atmosphere on every segment. Iterative: the radiance is linear in what each bounce returns.
fn trace(origin: vec3<f32>, dir: vec3<f32>, t: f32) -> Trace {
    var o = origin; var d = dir;
    var weight = 1.0; var radiance = 0.0;
    var result = Trace(0.0, NO_HIT, 0.0, 0u);
    var chain: array<u32, 9>;
    var depth = 0u;
    for (var bounce = 0u; bounce <= params.max_bounces; bounce++) {
        let hit = intersect_scene(o, d, select(RAY_EPSILON_M, 1e-6, bounce == 0u), t);
        if !hit.found {
            radiance += weight * band_radiance(background_k(d));
            break;
        }
        let point = o + d * hit.t;
        let temperature = temperature_k(hit.object, point_in_object(hit.object, point, t), t);
        let cos_inc = clamp(-dot(d, hit.normal), 0.0, 1.0);
        if bounce == 0u {
            result.distance = hit.t;
            result.cos_incidence = cos_inc;
        }
        let e = emissivity(hit.object, cos_inc);
        let tau = select(1.0, exp(-params.extinction * hit.t), params.extinction > 0.0);
        radiance += weight * (tau * e * band_radiance(temperature) + (1.0 - tau) * params.air_l);
        chain[depth] = hit.object;
        depth += 1u;
        if e >= 1.0 {
            break;
        }
        let reflected = weight * tau * (1.0 - e);
        if bounce == params.max_bounces || objects[hit.object].reflection == 0u {
            radiance += reflected * params.reflected_l;
            break;
        }
        weight = reflected;
        o = point + hit.normal * RAY_EPSILON_M;
        d = d - hit.normal * (2.0 * dot(d, hit.normal));
    }
    var key = 0u;
    for (var i = i32(depth) - 1; i >= 0; i--) {
        key = surface_key(chain[i], key);
    }
    result.radiance = radiance;
    result.surface = key;
    return result;
}

fn rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let u = q.xyz;
    let t = 2.0 * cross(u, v);
    return v + q.w * t + cross(u, t);
}

// nalgebra's `lerp_slerp` (shorter arc). Between grid poses a few ms apart the rotation is
// milliradians, where the normalised linear blend is slerp to φ³/24 (below 1e-8 rad at 5 mrad)
// and needs no sin: GPU drivers evaluate sin approximately (absolute error ~1e-6, which as a
// ratio of sines of milliradian angles de-normalises the quaternion by 1e-3). Larger steps use
// the slerp weights, angle from atan2.
fn lerp_slerp(a: GridPose, b: GridPose, s: f32) -> GridPose {
    var qb = b.q;
    if dot(a.q, qb) < 0.0 {
        qb = -qb;
    }
    let angle = 2.0 * atan2(length(a.q - qb), length(a.q + qb));
    var q = mix(a.q, qb, s);
    if angle > 0.05 {
        let sin_angle = sin(angle);
        q = (sin((1.0 - s) * angle) / sin_angle) * a.q + (sin(s * angle) / sin_angle) * qb;
    }
    return GridPose(normalize(q), vec4<f32>(mix(a.p.xyz, b.p.xyz, s), mix(a.p.w, b.p.w, s)));
}
