//! Order statistics for the benchmark tables: [`fortune_model::stats`] on
//! unsorted values, `NaN` (JSON `null`) when there are none.

use fortune_model::stats;

/// Median of `xs` (mean of the two middle values for an even count);
/// `NaN` when empty.
pub fn median(xs: &[f64]) -> f64 {
    stats::median(&stats::sorted(xs)).unwrap_or(f64::NAN)
}

/// Nearest-rank percentile `q` in (0, 100] of `xs` (sorted or not): the
/// smallest value with at least `q` % of the values at or below it.
/// `NaN` when empty.
pub fn percentile(xs: &[f64], q: f64) -> f64 {
    stats::nearest_rank(&stats::sorted(xs), q).unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median(&[7.0]), 7.0);
        assert!(median(&[]).is_nan());
    }

    #[test]
    fn nearest_rank_percentiles() {
        let xs: Vec<f64> = (1..=200).map(f64::from).collect();
        assert_eq!(percentile(&xs, 50.0), 100.0);
        assert_eq!(percentile(&xs, 99.0), 198.0);
        assert_eq!(percentile(&xs, 100.0), 200.0);
        assert_eq!(percentile(&[5.0, 1.0], 99.0), 5.0);
        assert_eq!(percentile(&[5.0, 1.0], 50.0), 1.0);
    }
}
