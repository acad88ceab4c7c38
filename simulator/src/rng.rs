//! Counter-based random numbers: every draw is a pure function of (seed, stream, index), so
//! outputs are identical whatever the thread count or the order of evaluation.
//!
//! The mixer is SplitMix64's finaliser applied in a chain over the key words (a stateless hash
//! with full avalanche). Hand-written because the rand crates' counter-based generators
//! (Philox) are block-oriented and would still need this keying on top; this is 20 lines.

/// Independent streams of the simulator (one per noise source).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    /// FPN column stripes.
    FpnColumn = 1,
    /// FPN per-pixel offsets.
    FpnPixel,
    /// FPN per-pixel gain.
    FpnGain,
    /// FPN residual after each shutter correction.
    FpnResidual,
    /// FPN low-frequency shading.
    FpnShading,
    /// Sensor (focal-plane) temperature random walk.
    SensorTemperature,
    /// Per-pixel temporal noise.
    TemporalNoise,
    /// Per-row temporal noise.
    RowNoise,
    /// Dead and hot pixels.
    DefectPixels,
    /// Gyroscope white noise.
    GyroWhite,
    /// Gyroscope bias walk.
    GyroBias,
    /// Accelerometer white noise.
    AccelWhite,
    /// Accelerometer bias walk.
    AccelBias,
    /// Depth noise.
    DepthNoise,
    /// Diffuse hemisphere sampling.
    Hemisphere,
    /// Handheld trajectory perturbation.
    Handheld,
    /// Procedural scene generation.
    Procedural,
    /// Procedural temperature noise on surfaces.
    SurfaceNoise,
    /// Which camera frames the driver drops.
    FrameDrop,
    /// Bootstrap resampling of paired differences (`isotherm compare`, not the simulator's
    /// outputs: appended last so every other stream keeps its key).
    Bootstrap,
}

#[inline]
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A keyed random stream. Cheap to copy; draws never mutate it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RandomStream {
    key: u64,
}

impl RandomStream {
    /// The stream `stream` of `seed`.
    pub fn new(seed: u64, stream: Stream) -> Self {
        Self { key: mix(mix(seed) ^ (stream as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93)) }
    }

    /// A sub-stream (e.g. per sensor axis, per NUC event).
    pub fn substream(self, id: u64) -> Self {
        Self { key: mix(self.key ^ mix(id.wrapping_add(0x632B_E59B_D9B4_E019))) }
    }

    /// The stream's 64-bit key (the GPU renderer evaluates the same draws).
    pub(crate) fn key(self) -> u64 {
        self.key
    }

    /// A raw 64-bit draw.
    #[inline]
    pub fn bits(self, index: u64) -> u64 {
        mix(self.key ^ mix(index))
    }

    /// Uniform in [0, 1) from a single mixing round: for keys that are already well spread
    /// (lattice hashes of procedural noise, where this sits on the hot path).
    #[inline]
    pub fn uniform_fast(self, key: u64) -> f64 {
        (mix(self.key ^ key) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [0, 1).
    #[inline]
    pub fn uniform(self, index: u64) -> f64 {
        (self.bits(index) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller over two keyed uniforms).
    #[inline]
    pub fn normal(self, index: u64) -> f64 {
        let u1 = 1.0 - self.uniform(index.wrapping_mul(2));
        let u2 = self.uniform(index.wrapping_mul(2).wrapping_add(1));
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_has_unit_moments_and_streams_are_independent() {
        let s = RandomStream::new(42, Stream::TemporalNoise);
        let n = 200_000;
        let (mut sum, mut sum2, mut cross) = (0.0, 0.0, 0.0);
        let other = RandomStream::new(42, Stream::RowNoise);
        for i in 0..n {
            let x = s.normal(i);
            sum += x;
            sum2 += x * x;
            cross += x * other.normal(i);
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.01, "var {var}");
        assert!((cross / n as f64).abs() < 0.01);
        assert_eq!(s.normal(7), RandomStream::new(42, Stream::TemporalNoise).normal(7));
    }
}
