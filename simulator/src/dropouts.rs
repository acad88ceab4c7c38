//! Data a real driver loses: dropped camera frames and gaps in the IMU stream.
//!
//! Both are applied when the sequence is written, never to the simulation itself: a dropped
//! frame is still simulated (the focal plane, the sensor temperature, the shutter corrections
//! and every random stream run on), it is just not delivered, so the frames that remain and
//! their timestamps are identical, bit for bit, to those of the same scenario without drops;
//! likewise an IMU gap removes measured samples while the bias walk goes on and the ground truth
//! (`groundtruth/imu0_clean.csv`, `groundtruth/body.csv`) stays complete.
//!
//! Which frames drop: of the n frames, exactly m = min(round(f·n), n − 1) for a fraction f —
//! the m frames with the smallest keyed draws `bits(k)` of the stream [`Stream::FrameDrop`]
//! (ties broken by index), so the choice is a pure function of (seed, frame index, n).

use crate::rng::{RandomStream, Stream};

/// For each of `n_frames` frames, whether the driver drops it (`fraction` of them, see the
/// module doc).
pub fn dropped_frames(n_frames: usize, fraction: f64, seed: u64) -> Vec<bool> {
    let mut dropped = vec![false; n_frames];
    let count = ((fraction * n_frames as f64).round() as usize).min(n_frames.saturating_sub(1));
    if count == 0 {
        return dropped;
    }
    let stream = RandomStream::new(seed, Stream::FrameDrop);
    let mut order: Vec<(u64, usize)> = (0..n_frames).map(|k| (stream.bits(k as u64), k)).collect();
    order.select_nth_unstable(count - 1);
    for &(_, k) in &order[..count] {
        dropped[k] = true;
    }
    dropped
}

/// Whether an IMU timestamp (ns, IMU clock) falls in one of the gaps `[start_s, duration_s]`
/// (half-open: start ≤ t < start + duration, compared in whole nanoseconds).
pub fn in_imu_gap(gaps: &[[f64; 2]], timestamp_ns: i64) -> bool {
    gaps.iter().any(|&[start_s, duration_s]| {
        let start_ns = isotherm_sequence::seconds_to_ns(start_s);
        let end_ns = isotherm_sequence::seconds_to_ns(start_s + duration_s);
        (start_ns..end_ns).contains(&timestamp_ns)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drops_exactly_the_fraction_deterministically_and_spread_over_the_sequence() {
        let d = dropped_frames(1000, 0.1, 7);
        assert_eq!(d.iter().filter(|&&x| x).count(), 100);
        assert_eq!(d, dropped_frames(1000, 0.1, 7), "deterministic");
        assert_ne!(d, dropped_frames(1000, 0.1, 8), "keyed by the seed");
        // Spread: each tenth of the sequence loses 10 ± 9 frames (binomial-like, σ ≈ 3).
        for tenth in d.chunks(100) {
            let n = tenth.iter().filter(|&&x| x).count();
            assert!((1..=19).contains(&n), "{n} drops in one tenth");
        }
        // The frames dropped at 5 % are among those dropped at 10 % (same draws, lower cut).
        let fewer = dropped_frames(1000, 0.05, 7);
        assert_eq!(fewer.iter().filter(|&&x| x).count(), 50);
        assert!(fewer.iter().zip(&d).all(|(&a, &b)| !a || b));
        assert_eq!(dropped_frames(7, 0.25, 1).iter().filter(|&&x| x).count(), 2, "round(1.75) = 2");
        assert!(dropped_frames(10, 0.0, 1).iter().all(|&x| !x));
        assert_eq!(dropped_frames(4, 0.99, 1).iter().filter(|&&x| !x).count(), 1, "at least one frame remains");
        assert!(dropped_frames(0, 0.5, 1).is_empty());
    }

    #[test]
    fn imu_gaps_are_half_open_in_nanoseconds() {
        let gaps = [[0.5, 0.5], [2.0, 0.0025]];
        let inside = |t_s: f64| in_imu_gap(&gaps, isotherm_sequence::seconds_to_ns(t_s));
        assert!(!inside(0.4975) && inside(0.5) && inside(0.9975) && !inside(1.0));
        assert!(inside(2.0) && !inside(2.0025));
        // At 400 Hz, the 0.5 s gap removes exactly 200 samples.
        let removed = (0..1000).filter(|&k| inside(k as f64 / 400.0)).count();
        assert_eq!(removed, 201, "200 of the first gap and 1 of the second");
    }
}
