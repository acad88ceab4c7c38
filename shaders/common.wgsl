// Shared by every rasterizer kernel (the host prepends this file to each module).
//
// The same EWA projection as the CPU path (slam/src/raster/projection.rs): Σ₃ = M Mᵀ with
// M = R_g diag(exp(log_s)); p_c = W p + t; J clamped to 1.3× the field of view; Σ₂ = J W Σ₃ Wᵀ Jᵀ
// + 0.3·I. Matrices are kept as rows (vec3f) so that every product reads like the CPU code.

struct Camera {
    w0: vec4f,
    w1: vec4f,
    w2: vec4f,
    t: vec4f,
    // fx, fy, cx, cy
    f: vec4f,
    // lim_x negative, lim_x positive, lim_y negative, lim_y positive
    lim: vec4f,
    width: u32,
    height: u32,
    tiles_x: u32,
    tiles_y: u32,
    n: u32,
    n_entries: u32,
    grads_present: u32,
    pad: u32,
}

// A projected Gaussian; x0 > x1 marks a culled one.
struct Splat {
    mx: f32,
    my: f32,
    ca: f32,
    cb: f32,
    cc: f32,
    depth: f32,
    opacity: f32,
    intensity: f32,
    power_min: f32,
    x0: u32,
    x1: u32,
    y0: u32,
    y1: u32,
}

const NEAR_M: f32 = 0.01;
const TILE: u32 = 16u;
const T_MIN: f32 = 1e-4;
const ALPHA_MIN: f32 = 0.003921569; // 1/255
const ALPHA_MAX: f32 = 0.99;
// Floats per Gaussian in the packed map: mean 3, log-scale 3, rotation 4, logit, intensity.
const PARAMS: u32 = 12u;


fn sigmoid(x: f32) -> f32 {
    return 1.0 / (1.0 + exp(-x));
}

fn is_finite(x: f32) -> bool {
    return abs(x) <= 3.4028235e38;
}

// Linear workgroup index of a 2D dispatch (1D problems larger than 65535 groups).
fn group_index(wid: vec3u, nwg: vec3u) -> u32 {
    return wid.y * nwg.x + wid.x;
}

struct Alpha {
    hit: bool,
    alpha: f32,
    gauss: f32,
    dx: f32,
    dy: f32,
    clamped: bool,
}

// The per-pixel rule of slam/src/raster/blend.rs (alpha_at).
fn alpha_at(s: Splat, px: u32, py: u32) -> Alpha {
    var a: Alpha;
    a.hit = false;
    if px < s.x0 || px > s.x1 || py < s.y0 || py > s.y1 {
        return a;
    }
    a.dx = f32(px) + 0.5 - s.mx;
    a.dy = f32(py) + 0.5 - s.my;
    let power = -0.5 * (s.ca * a.dx * a.dx + s.cc * a.dy * a.dy) - s.cb * a.dx * a.dy;
    if power > 0.0 || power < s.power_min {
        return a;
    }
    a.gauss = exp(power);
    let raw = s.opacity * a.gauss;
    if raw < ALPHA_MIN {
        return a;
    }
    a.hit = true;
    a.clamped = raw > ALPHA_MAX;
    a.alpha = min(raw, ALPHA_MAX);
    return a;
}
