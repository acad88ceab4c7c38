//! Summary statistics of an error sequence, with evo's definitions (population std, median
//! of the sorted values, RMSE = sqrt(mean e²)).

use serde::{Deserialize, Serialize};

/// Summary of a list of non-negative errors.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// Number of values.
    pub count: usize,
}

impl ErrorStats {
    /// Statistics of `values` (all zero for an empty list).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Self::default();
        }
        let inv_n = 1.0 / n as f64;
        let mean = values.iter().sum::<f64>() * inv_n;
        let mean_sq = values.iter().map(|v| v * v).sum::<f64>() * inv_n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() * inv_n;
        let (min, max) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        // Median by selection (O(n)); for an even count, the largest of the lower half joins it.
        let mut work = values.to_vec();
        let (lower, &mut upper_mid, _) = work.select_nth_unstable_by(n / 2, f64::total_cmp);
        let median = if n % 2 == 1 { upper_mid } else { 0.5 * (lower.iter().copied().fold(f64::NEG_INFINITY, f64::max) + upper_mid) };
        Self { rmse: mean_sq.sqrt(), mean, median, std: var.sqrt(), min, max, count: n }
    }
}

/// Mean, median, min, max and std of one metric over several trials (seeds).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrialStats {
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Trials that produced a value.
    pub count: usize,
}

impl TrialStats {
    /// Statistics over trials.
    pub fn of(values: &[f64]) -> Self {
        let s = ErrorStats::of(values);
        Self { mean: s.mean, median: s.median, min: s.min, max: s.max, std: s.std, count: s.count }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_hand_computed_values() {
        let s = ErrorStats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((s.mean, s.median, s.min, s.max, s.count), (2.5, 2.5, 1.0, 4.0, 4));
        assert!((s.rmse - 7.5_f64.sqrt()).abs() < 1e-15);
        assert!((s.std - 1.25_f64.sqrt()).abs() < 1e-15);
        assert_eq!(ErrorStats::of(&[3.0, 1.0, 2.0]).median, 2.0);
    }
}
