//! Order statistics: percentiles and medians, one definition each, named
//! by the rule it follows.
//!
//! The project uses three definitions, and they are not interchangeable:
//!
//! * [`percentile_linear`]: numpy's default percentile (`np.percentile`,
//!   `method="linear"`), interpolating between the two neighbouring
//!   values. SPEC §2 defines `o*` with it, and the Python forecaster uses
//!   it, so it is reproduced to the bit.
//! * [`nearest_rank`]: always one of the values (the smallest with at least
//!   `q` % of the values at or below it). Latency percentiles (p50, p99,
//!   p99.9) use it: a reported p99 is a latency that was measured.
//! * [`median`]: the middle value, or the mean of the two middle values for
//!   an even count. Benchmark tables report it over repeats.
//!
//! Every function takes values already sorted ascending, because callers
//! read several statistics from one sort; [`sorted`] sorts `f64` the way
//! they all do (IEEE total order, so a NaN sorts last and cannot panic the
//! sort). An empty slice has no statistic: `None`.

/// A sorted copy of `xs` in IEEE total order (`-0` before `+0`, NaN last).
pub fn sorted(xs: &[f64]) -> Vec<f64> {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    v
}

/// numpy's linear percentile `pct` in [0, 100] of `sorted`, to the bit:
/// with `n` values, `p = (n − 1)·pct/100`, `i = ⌊p⌋`, `g = p − i`,
/// `a = v[i]`, `b = v[min(i + 1, n − 1)]`, the result is `a + (b − a)·g` if
/// `g < 0.5`, else `b − (b − a)·(1 − g)` (numpy's `_lerp` switches form at
/// 0.5, and the two forms differ in the last bit).
///
/// `None` when `sorted` is empty. `pct` outside [0, 100] is not clamped:
/// pass a constant in range.
pub fn percentile_linear(sorted: &[f64], pct: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let q = pct / 100.0;
    let p = (n - 1) as f64 * q;
    let i = p.floor();
    let g = p - i;
    let i = i as usize;
    let a = sorted[i];
    let b = sorted[(i + 1).min(n - 1)];
    let d = b - a;
    Some(if g >= 0.5 {
        b - d * (1.0 - g)
    } else {
        a + d * g
    })
}

/// Nearest-rank percentile `pct` in (0, 100] of `sorted`: the value at rank
/// `⌈pct·n/100⌉` (1-based), i.e. the smallest value with at least `pct` %
/// of the values at or below it. A `pct` outside (0, 100] is clamped to the
/// first or last value. `None` when `sorted` is empty.
///
/// A percentile written in decimal (99.9) is not exact in binary, and
/// `99.9·41000/100` evaluates to `40959.00000000001`; the `1e-9` taken off
/// before rounding up keeps such a rank at 40959. It cannot move a rank that
/// is truly fractional: with `pct` given to three decimals the fraction of
/// `pct·n/100` is a multiple of 1e-5.
pub fn nearest_rank<T: Copy>(sorted: &[T], pct: f64) -> Option<T> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    let rank = (pct * n as f64 / 100.0 - 1e-9).ceil() as usize;
    Some(sorted[rank.clamp(1, n) - 1])
}

/// Median of `sorted`: the middle value, or the mean of the two middle
/// values for an even count. `None` when `sorted` is empty.
pub fn median(sorted: &[f64]) -> Option<f64> {
    let n = sorted.len();
    if n == 0 {
        return None;
    }
    Some(if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_linear_matches_numpy_bits() {
        // Values and results from numpy 2.3.2 `np.percentile(v, 75)`.
        let cases: [(&[f64], f64); 5] = [
            (&[0.1, 0.7, 0.3, 0.9, 0.2, 0.6], 0.6749999999999999),
            (&[1.1, 2.3, 5.7, 0.3, 9.1, 4.4, 3.3, 8.8, 1.7], 5.7),
            (&[3.0], 3.0),
            (&[2.5, 7.25], 6.0625),
            // g = 0.75 uses b − (b − a)·0.25, which differs in the last bit
            // from a + (b − a)·0.75 (= 4.76725) here.
            (
                &[1.031, 5.878, 0.049, 1.435, 7.743, 0.443],
                4.767250000000001,
            ),
        ];
        for (v, want) in cases {
            let got = percentile_linear(&sorted(v), 75.0).unwrap();
            assert_eq!(got.to_bits(), want.to_bits(), "{v:?}");
        }
        assert_eq!(percentile_linear(&[1.0, 2.0, 3.0, 4.0], 0.0), Some(1.0));
        assert_eq!(percentile_linear(&[1.0, 2.0, 3.0, 4.0], 100.0), Some(4.0));
        assert_eq!(percentile_linear(&[], 75.0), None);
    }

    #[test]
    fn nearest_rank_is_a_value_of_the_data() {
        let xs: Vec<f64> = (1..=200).map(f64::from).collect();
        assert_eq!(nearest_rank(&xs, 50.0), Some(100.0));
        assert_eq!(nearest_rank(&xs, 99.0), Some(198.0));
        assert_eq!(nearest_rank(&xs, 100.0), Some(200.0));
        assert_eq!(nearest_rank(&[1.0, 5.0], 99.0), Some(5.0));
        assert_eq!(nearest_rank(&[1.0, 5.0], 50.0), Some(1.0));
        let v: Vec<u64> = (1..=1000).collect();
        assert_eq!(nearest_rank(&v, 50.0), Some(500));
        assert_eq!(nearest_rank(&v, 99.0), Some(990));
        assert_eq!(nearest_rank(&v, 99.9), Some(999));
        // 99.9 · 41000 / 100 is 40959.00000000001 in binary.
        let w: Vec<u32> = (1..=41_000).collect();
        assert_eq!(nearest_rank(&w, 99.9), Some(40_959));
        assert_eq!(nearest_rank(&v, 100.0), Some(1000));
        assert_eq!(nearest_rank(&[7u64], 99.9), Some(7));
        assert_eq!(nearest_rank(&v, 0.0), Some(1), "clamped to the first");
        assert_eq!(nearest_rank::<u64>(&[], 50.0), None);
    }

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&sorted(&[3.0, 1.0, 2.0])), Some(2.0));
        assert_eq!(median(&sorted(&[4.0, 1.0, 2.0, 3.0])), Some(2.5));
        assert_eq!(median(&[7.0]), Some(7.0));
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn sorted_puts_nan_last() {
        let v = sorted(&[2.0, f64::NAN, -1.0, 0.0, -0.0]);
        assert_eq!(&v[..4], &[-1.0, -0.0, 0.0, 2.0]);
        assert!(v[1].is_sign_negative());
        assert!(v[4].is_nan());
    }
}
