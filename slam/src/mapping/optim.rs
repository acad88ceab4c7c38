//! Adam (Kingma & Ba 2015) over selected Gaussian parameters with per-group learning rates
//! (what mapping and tracking need: a group with rate 0 is frozen), Adam on the 6-vector pose
//! tangent, and the isotropic-scale regulariser of PI-EAT-SLAM / MonoGS:
//! L_iso = mean over Gaussians and axes of |s_k − mean(s)|, on s = exp(log_scale).

use crate::raster::gaussians::GaussianMap;
use crate::real::Real;

/// Learning rates per parameter group (0 freezes a group).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearningRates {
    /// Means.
    pub means: f64,
    /// Log-scales.
    pub log_scales: f64,
    /// Rotations.
    pub rotations: f64,
    /// Opacity logits.
    pub opacity_logits: f64,
    /// Intensities.
    pub intensities: f64,
}

impl Default for LearningRates {
    /// 3DGS's defaults (means 1.6e-4 is scene-scaled there; here in metres).
    fn default() -> Self {
        Self { means: 1.6e-4, log_scales: 5e-3, rotations: 1e-3, opacity_logits: 5e-2, intensities: 2.5e-3 }
    }
}

/// Adam hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamConfig {
    /// β₁.
    pub beta1: f64,
    /// β₂.
    pub beta2: f64,
    /// ε.
    pub epsilon: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self { beta1: 0.9, beta2: 0.999, epsilon: 1e-15 }
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
struct Moments {
    m: Vec<f64>,
    v: Vec<f64>,
}

impl Moments {
    fn step(&mut self, values: &mut [f64], grads: &[f64], lr: f64, c: &AdamConfig, t: i32) {
        if self.m.len() != values.len() {
            self.m.resize(values.len(), 0.0);
            self.v.resize(values.len(), 0.0);
        }
        let (b1t, b2t) = (1.0 - c.beta1.powi(t), 1.0 - c.beta2.powi(t));
        for ((x, &g), (m, v)) in values.iter_mut().zip(grads).zip(self.m.iter_mut().zip(self.v.iter_mut())) {
            *m = c.beta1 * *m + (1.0 - c.beta1) * g;
            *v = c.beta2 * *v + (1.0 - c.beta2) * g * g;
            *x -= lr * (*m / b1t) / ((*v / b2t).sqrt() + c.epsilon);
        }
    }
}

/// Adam over a Gaussian map.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapAdam {
    /// Rates.
    pub rates: LearningRates,
    /// Hyper-parameters.
    pub config: AdamConfig,
    step: i32,
    moments: [Moments; 5],
}

fn flat<R: Real, const N: usize>(v: &[[R; N]]) -> Vec<f64> {
    v.iter().flat_map(|a| a.iter().map(|x| x.f64())).collect()
}

fn unflat<R: Real, const N: usize>(dst: &mut [[R; N]], src: &[f64]) {
    for (a, chunk) in dst.iter_mut().zip(src.chunks_exact(N)) {
        for (x, &s) in a.iter_mut().zip(chunk) {
            *x = R::of(s);
        }
    }
}

impl MapAdam {
    /// A new optimiser.
    pub fn new(rates: LearningRates) -> Self {
        Self { rates, ..Default::default() }
    }

    /// Keeps the moments of the Gaussians where `keep[i]` (call with the same mask as
    /// [`GaussianMap::retain`]). Gaussians appended later start from zero moments, as 3DGS does
    /// when it densifies.
    pub fn retain(&mut self, keep: &[bool]) {
        for (moments, width) in self.moments.iter_mut().zip([3usize, 3, 4, 1, 1]) {
            for buffer in [&mut moments.m, &mut moments.v] {
                if buffer.len() < keep.len() * width {
                    continue;
                }
                let mut kept = Vec::with_capacity(buffer.len());
                for (chunk, &k) in buffer.chunks_exact(width).zip(keep) {
                    if k {
                        kept.extend_from_slice(chunk);
                    }
                }
                *buffer = kept;
            }
        }
    }

    /// Zeroes the moments of the Gaussians at `indices` (TRGS's opacity reset clears their
    /// optimiser state); the step count is kept.
    pub fn zero_moments(&mut self, indices: &[usize]) {
        for (moments, width) in self.moments.iter_mut().zip([3usize, 3, 4, 1, 1]) {
            for buffer in [&mut moments.m, &mut moments.v] {
                for &i in indices {
                    if let Some(chunk) = buffer.get_mut(i * width..(i + 1) * width) {
                        chunk.iter_mut().for_each(|x| *x = 0.0);
                    }
                }
            }
        }
    }

    /// Forgets the moments and the step count.
    pub fn reset(&mut self) {
        self.moments = Default::default();
        self.step = 0;
    }

    /// One step: `map −= lr · m̂ / (√v̂ + ε)` for every group with a non-zero rate.
    pub fn step<R: Real>(&mut self, map: &mut GaussianMap<R>, grads: &GaussianMap<R>) {
        self.step += 1;
        let (t, c, r) = (self.step, self.config, self.rates);
        let [m0, m1, m2, m3, m4] = &mut self.moments;
        if r.means != 0.0 {
            let mut v = flat(&map.means);
            m0.step(&mut v, &flat(&grads.means), r.means, &c, t);
            unflat(&mut map.means, &v);
        }
        if r.log_scales != 0.0 {
            let mut v = flat(&map.log_scales);
            m1.step(&mut v, &flat(&grads.log_scales), r.log_scales, &c, t);
            unflat(&mut map.log_scales, &v);
        }
        if r.rotations != 0.0 {
            let mut v = flat(&map.rotations);
            m2.step(&mut v, &flat(&grads.rotations), r.rotations, &c, t);
            unflat(&mut map.rotations, &v);
        }
        let scalar = |values: &mut Vec<R>, grads: &[R], m: &mut Moments, lr: f64| {
            let mut v: Vec<f64> = values.iter().map(|x| x.f64()).collect();
            let g: Vec<f64> = grads.iter().map(|x| x.f64()).collect();
            m.step(&mut v, &g, lr, &c, t);
            for (x, s) in values.iter_mut().zip(v) {
                *x = R::of(s);
            }
        };
        if r.opacity_logits != 0.0 {
            scalar(&mut map.opacity_logits, &grads.opacity_logits, m3, r.opacity_logits);
        }
        if r.intensities != 0.0 {
            scalar(&mut map.intensities, &grads.intensities, m4, r.intensities);
        }
    }
}

/// Adam over a few scalars, each with its own rate.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScalarAdam {
    /// Hyper-parameters.
    pub config: AdamConfig,
    step: i32,
    moments: Moments,
}

impl ScalarAdam {
    /// One step of `values` down `grads`, `rates[k]` for value k.
    pub fn step(&mut self, values: &mut [f64], grads: &[f64], rates: &[f64]) {
        self.step += 1;
        let mut delta = vec![0.0; values.len()];
        let config = AdamConfig { epsilon: 1e-12, ..self.config };
        self.moments.step(&mut delta, grads, 1.0, &config, self.step);
        for ((v, d), r) in values.iter_mut().zip(&delta).zip(rates) {
            *v += d * r;
        }
    }
}

/// Adam on a pose tangent: returns the step δ to apply as camera_from_world ← exp(δ)·camera_from_world.
#[derive(Debug, Clone, Default)]
pub struct PoseAdam {
    /// Learning rates of (translation, rotation).
    pub rates: [f64; 2],
    /// Hyper-parameters.
    pub config: AdamConfig,
    step: i32,
    moments: Moments,
}

impl PoseAdam {
    /// A new optimiser (MonoGS uses 1e-3 for translation and 3e-3 for rotation).
    pub fn new(translation_rate: f64, rotation_rate: f64) -> Self {
        Self { rates: [translation_rate, rotation_rate], config: AdamConfig { epsilon: 1e-12, ..Default::default() }, ..Default::default() }
    }

    /// The update for a pose gradient.
    pub fn step(&mut self, grad: &[f64; 6]) -> [f64; 6] {
        self.step += 1;
        // Adam with unit rate from zero gives −m̂/(√v̂ + ε); each half is then scaled by its rate.
        let mut delta = [0.0; 6];
        self.moments.step(&mut delta, grad, 1.0, &self.config, self.step);
        for (k, d) in delta.iter_mut().enumerate() {
            *d *= self.rates[k / 3];
        }
        delta
    }
}

/// The isotropic regulariser and its gradient on the log-scales (added into `grad_log_scales`).
pub fn isotropic_loss<R: Real>(map: &GaussianMap<R>, weight: f64, grad_log_scales: &mut [[R; 3]]) -> f64 {
    let n = map.len();
    if n == 0 {
        return 0.0;
    }
    let norm = weight / (3 * n) as f64;
    let mut loss = 0.0;
    for (ls, g) in map.log_scales.iter().zip(grad_log_scales.iter_mut()) {
        let s = ls.map(|v| v.f64().exp());
        let mean = (s[0] + s[1] + s[2]) / 3.0;
        let sign: [f64; 3] = std::array::from_fn(|k| (s[k] - mean).signum() * if s[k] == mean { 0.0 } else { 1.0 });
        loss += s.iter().map(|v| (v - mean).abs()).sum::<f64>();
        let sign_mean = (sign[0] + sign[1] + sign[2]) / 3.0;
        for k in 0..3 {
            g[k] += R::of(norm * (sign[k] - sign_mean) * s[k]);
        }
    }
    loss * norm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::gaussians::Gaussian;

    #[test]
    fn isotropic_gradient_matches_finite_differences() {
        let mut map = GaussianMap::<f64>::new();
        map.push(Gaussian {
            mean: [0.0; 3],
            log_scale: [-3.0, -2.5, -4.0],
            rotation: [1.0, 0.0, 0.0, 0.0],
            opacity_logit: 0.0,
            intensity: 1.0,
        });
        map.push(Gaussian {
            mean: [0.0; 3],
            log_scale: [-2.0, -2.2, -1.9],
            rotation: [1.0, 0.0, 0.0, 0.0],
            opacity_logit: 0.0,
            intensity: 1.0,
        });
        let mut grad = vec![[0.0; 3]; 2];
        isotropic_loss(&map, 2.0, &mut grad);
        for i in 0..2 {
            for k in 0..3 {
                let h = 1e-7;
                let mut plus = map.clone();
                plus.log_scales[i][k] += h;
                let mut minus = map.clone();
                minus.log_scales[i][k] -= h;
                let fd = (isotropic_loss(&plus, 2.0, &mut [[0.0; 3]; 2]) - isotropic_loss(&minus, 2.0, &mut [[0.0; 3]; 2])) / (2.0 * h);
                assert!((fd - grad[i][k]).abs() < 1e-7 * fd.abs().max(1e-3), "{i} {k}: {fd} vs {}", grad[i][k]);
            }
        }
    }

    #[test]
    fn pruning_keeps_the_moments_of_the_survivors() {
        let mut map = GaussianMap::<f64>::new();
        for i in 0..3 {
            let f = i as f64;
            map.push(Gaussian {
                mean: [f, -f, 2.0 * f],
                log_scale: [0.0; 3],
                rotation: [1.0, 0.0, 0.0, 0.0],
                opacity_logit: f,
                intensity: f,
            });
        }
        let rates = LearningRates { means: 0.1, log_scales: 0.0, rotations: 0.0, opacity_logits: 0.1, intensities: 0.1 };
        let (mut pruned, mut full) = (MapAdam::new(rates), MapAdam::new(rates));
        let (mut a, mut b) = (map.clone(), map.clone());
        for _ in 0..5 {
            let (ga, gb) = (a.clone(), b.clone());
            pruned.step(&mut a, &ga);
            full.step(&mut b, &gb);
        }
        let keep = [true, false, true];
        a.retain(&keep);
        pruned.retain(&keep);
        for _ in 0..5 {
            let (ga, gb) = (a.clone(), b.clone());
            pruned.step(&mut a, &ga);
            full.step(&mut b, &gb);
        }
        b.retain(&keep);
        assert_eq!(a, b, "the survivors follow the same path as without pruning");
    }

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut map = GaussianMap::<f64>::new();
        map.push(Gaussian {
            mean: [1.0, -2.0, 0.5],
            log_scale: [0.0; 3],
            rotation: [1.0, 0.0, 0.0, 0.0],
            opacity_logit: 0.0,
            intensity: 3.0,
        });
        let rates = LearningRates { means: 0.05, log_scales: 0.0, rotations: 0.0, opacity_logits: 0.0, intensities: 0.05 };
        let mut adam = MapAdam::new(rates);
        for _ in 0..500 {
            let mut g = map.clone();
            g.log_scales[0] = [1.0; 3];
            g.rotations[0] = [1.0; 4];
            g.opacity_logits[0] = 1.0;
            adam.step(&mut map, &g);
        }
        assert!(map.means[0].iter().all(|v| v.abs() < 1e-2) && map.intensities[0].abs() < 1e-2, "{:?}", map.means[0]);
        assert_eq!(map.log_scales[0], [0.0; 3], "a frozen group does not move");
    }
}
