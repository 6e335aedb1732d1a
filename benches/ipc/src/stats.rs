//! Order statistics of the measured round trips.

use fortune_model::stats;
use serde::Serialize;

/// Nearest-rank percentile `q` in (0, 100] of sorted `v`
/// ([`stats::nearest_rank`]); 0 when empty.
pub fn percentile_sorted(v: &[u64], q: f64) -> u64 {
    stats::nearest_rank(v, q).unwrap_or(0)
}

/// Summary of one run, µs.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub rtt_min_us: f64,
    pub rtt_p50_us: f64,
    pub rtt_p99_us: f64,
    pub rtt_p999_us: f64,
    pub rtt_max_us: f64,
    pub rtt_mean_us: f64,
}

impl Summary {
    pub fn of(rtt_ns: &[u64]) -> Summary {
        let mut v = rtt_ns.to_vec();
        v.sort_unstable();
        let us = |ns: u64| ns as f64 / 1000.0;
        let mean = if v.is_empty() {
            0.0
        } else {
            v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64 / 1000.0
        };
        Summary {
            rtt_min_us: us(v.first().copied().unwrap_or(0)),
            rtt_p50_us: us(percentile_sorted(&v, 50.0)),
            rtt_p99_us: us(percentile_sorted(&v, 99.0)),
            rtt_p999_us: us(percentile_sorted(&v, 99.9)),
            rtt_max_us: us(v.last().copied().unwrap_or(0)),
            rtt_mean_us: mean,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank() {
        let v: Vec<u64> = (1..=1000).collect();
        assert_eq!(percentile_sorted(&v, 50.0), 500);
        assert_eq!(percentile_sorted(&v, 99.0), 990);
        assert_eq!(percentile_sorted(&v, 99.9), 999);
        assert_eq!(percentile_sorted(&v, 100.0), 1000);
        assert_eq!(percentile_sorted(&[7], 99.9), 7);
    }

    #[test]
    fn summary_in_microseconds() {
        let s = Summary::of(&[3000, 1000, 2000]);
        assert_eq!(s.rtt_min_us, 1.0);
        assert_eq!(s.rtt_p50_us, 2.0);
        assert_eq!(s.rtt_max_us, 3.0);
        assert_eq!(s.rtt_mean_us, 2.0);
    }
}
