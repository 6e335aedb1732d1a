//! Normalisation and the model input tensor, exactly as
//! `tools/forecast/fcommon.py` (`prepare_series`, `build_features`) builds
//! them. The rules, from `models/parity_fixture.json` → `spec`:
//!
//! * **split**: a series with `n` days (sorted by date) has
//!   `n_train = ⌊0.7 n⌋` train days, the first ones;
//! * **normalisation**: `min`/`max` over all 288 counts of the non-outage
//!   train days (all train days if every one is an outage day),
//!   `scale = max − min` (1 if 0), `norm(c) = (c − min) / scale`,
//!   `train_mean_norm = norm(mean of those counts)`, all in f64;
//! * **features** per token `t = 0..72`, step `k = o − 72 + t`:
//!   `[norm(x_d[k]), norm(x_prev[k + 40]), sin(2πk/288), cos(2πk/288),
//!   weekend(d)]`, with `train_mean_norm` for feature 1 when the previous
//!   calendar day is absent or an outage day.
//!
//! The ONNX models do not ship per-series `min`/`max` (they were computed in
//! Python from the training split), and neither does a scenario. They are
//! recomputed here from the days themselves with the Python rule. For a
//! `basel` scenario PoI the history holds every day of the series before its
//! last day, so `n = history + 1` and the recomputed statistics are exactly
//! the ones the model was trained and evaluated with (see
//! [`crate::scenario`]).

use crate::{ForecastError, L_HIS, L_PRED, N_FEATURES, Prediction};
use fortune_model::flows::{STEPS_PER_DAY, is_outage_day};

/// One day of a series, borrowed: its date as a day number (days since
/// 1970-01-01), ISO weekday and counts (288, or fewer for the mission day).
#[derive(Clone, Copy, Debug)]
pub struct DayRef<'a> {
    pub day: i64,
    pub isoweekday: u8,
    pub counts: &'a [f64],
}

/// Per-series normalisation (fcommon `prepare_series`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeriesStats {
    pub min: f64,
    pub max: f64,
    /// `max − min`, or 1 when they are equal.
    pub scale: f64,
    /// `norm(mean)` of the counts `min`/`max` were taken over: feature 1
    /// when there is no usable previous day.
    pub train_mean_norm: f64,
}

/// `n_train = ⌊0.7 n⌋` (fcommon `split_sizes`; integer arithmetic as there).
pub fn n_train(n_days_in_series: usize) -> usize {
    (7 * n_days_in_series) / 10
}

/// `n_val = ⌊0.2 n⌋`.
pub fn n_val(n_days_in_series: usize) -> usize {
    (2 * n_days_in_series) / 10
}

impl SeriesStats {
    /// Statistics of a series whose first days (sorted by date) are `days`
    /// and which has `n_days_in_series` days in all (`days` may stop early,
    /// but must hold every train day). Train days must be full days.
    pub fn from_days(days: &[DayRef], n_days_in_series: usize) -> Result<Self, ForecastError> {
        let nt = n_train(n_days_in_series);
        if nt == 0 || days.len() < nt {
            return Err(ForecastError::ShortHistory {
                at: "normalisation".into(),
                msg: format!(
                    "a series of {n_days_in_series} days has {nt} train days; {} given, at least 1 needed",
                    days.len()
                ),
            });
        }
        let train = &days[..nt];
        if let Some(d) = train.iter().find(|d| d.counts.len() != STEPS_PER_DAY) {
            return Err(ForecastError::ShortHistory {
                at: format!("normalisation, day {}", d.day),
                msg: format!("train day has {} counts, needs 288", d.counts.len()),
            });
        }
        let mut used: Vec<&DayRef> = train.iter().filter(|d| !is_outage_day(d.counts)).collect();
        if used.is_empty() {
            used = train.iter().collect();
        }
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for d in &used {
            for &c in d.counts {
                min = min.min(c);
                max = max.max(c);
                // numpy sums pairwise; counts are integers far below 2^53,
                // so every partial sum is exact and the order does not matter.
                sum += c;
                n += 1;
            }
        }
        let mean = sum / n as f64;
        let scale = if max > min { max - min } else { 1.0 };
        Ok(Self {
            min,
            max,
            scale,
            train_mean_norm: (mean - min) / scale,
        })
    }

    pub fn norm(&self, c: f64) -> f64 {
        (c - self.min) / self.scale
    }

    pub fn denorm(&self, y: f64) -> f64 {
        y * self.scale + self.min
    }

    /// Predicted counts of a prediction (`denorm` of every step).
    pub fn denorm_all(&self, y: &Prediction) -> [f64; L_PRED] {
        y.map(|v| self.denorm(v))
    }
}

/// One model input: the `[72, 5]` feature tensor in f64, before the cast to
/// f32 the ONNX models take. Kept in f64 because the baselines read their
/// predictions from it and Python computes those in f64.
#[derive(Clone, Debug, PartialEq)]
pub struct ForecastInput {
    pub x: [[f64; N_FEATURES]; L_HIS],
}

impl ForecastInput {
    /// The features as the f32 tensor the models were exported with.
    pub fn to_f32(&self) -> [[f32; N_FEATURES]; L_HIS] {
        self.x.map(|tok| tok.map(|v| v as f32))
    }
}

/// fcommon `build_features` for day `d`, origin `origin`.
///
/// `prev` is the previous calendar day of `d` if it is present and not an
/// outage day (see [`usable_prev`]); `None` selects the fallback. `d` needs
/// its counts up to `origin − 1` only (a mission day before 06:00 is
/// enough).
pub fn build_features(
    stats: &SeriesStats,
    d: &DayRef,
    prev: Option<&DayRef>,
    origin: usize,
) -> Result<ForecastInput, ForecastError> {
    if !(L_HIS..=STEPS_PER_DAY - L_PRED).contains(&origin) {
        return Err(ForecastError::BadObservations {
            at: format!("day {}", d.day),
            msg: format!(
                "origin {origin} outside {L_HIS}..={}",
                STEPS_PER_DAY - L_PRED
            ),
        });
    }
    if d.counts.len() < origin {
        return Err(ForecastError::ShortHistory {
            at: format!("day {}", d.day),
            msg: format!("{} counts, the input window needs {origin}", d.counts.len()),
        });
    }
    if let Some(p) = prev
        && p.counts.len() < origin + L_PRED
    {
        return Err(ForecastError::ShortHistory {
            at: format!("previous day {}", p.day),
            msg: format!("{} counts, needs {}", p.counts.len(), origin + L_PRED),
        });
    }
    let weekend = if d.isoweekday >= 6 { 1.0 } else { 0.0 };
    let mut x = [[0.0; N_FEATURES]; L_HIS];
    for (t, tok) in x.iter_mut().enumerate() {
        let k = origin - L_HIS + t;
        // Same operation order as numpy: (2π · k) / 288.
        let ang = 2.0 * std::f64::consts::PI * k as f64 / STEPS_PER_DAY as f64;
        let xp = match prev {
            Some(p) => stats.norm(p.counts[k + L_PRED]),
            None => stats.train_mean_norm,
        };
        *tok = [stats.norm(d.counts[k]), xp, ang.sin(), ang.cos(), weekend];
    }
    Ok(ForecastInput { x })
}

/// The previous calendar day of `days[i]` among `days` (sorted by date), if
/// it is present and not an outage day: fcommon `prev_ok`.
pub fn usable_prev<'a, 'b>(days: &'b [DayRef<'a>], i: usize) -> Option<&'b DayRef<'a>> {
    let want = days.get(i)?.day - 1;
    // Sorted and unique, so the previous calendar day can only be i − 1.
    let p = days.get(i.checked_sub(1)?)?;
    (p.day == want && !is_outage_day(p.counts)).then_some(p)
}

/// Check counts: finite and ≥ 0 (NaN included), naming the first bad one.
pub fn check_counts(at: &str, counts: &[f64]) -> Result<(), ForecastError> {
    match counts.iter().position(|c| !c.is_finite() || *c < 0.0) {
        Some(k) => Err(ForecastError::BadCount {
            at: format!("{at}[{k}]"),
            value: counts[k],
        }),
        None => Ok(()),
    }
}

/// ISO dates as day numbers, shared with the scenario presets.
pub use fortune_model::presets::calendar::parse_iso_date;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates() {
        assert_eq!(parse_iso_date("1970-01-01"), Some(0));
        assert_eq!(
            parse_iso_date("2016-03-01"),
            Some(parse_iso_date("2016-02-29").unwrap() + 1)
        );
        assert_eq!(parse_iso_date("2015-02-29"), None);
        assert_eq!(parse_iso_date("2015-1-01"), None);
    }

    #[test]
    fn split_sizes_match_python() {
        for (n, t, v) in [(5, 3, 1), (6, 4, 1), (13, 9, 2), (14, 9, 2)] {
            assert_eq!((n_train(n), n_val(n)), (t, v));
        }
    }

    #[test]
    fn constant_series_has_unit_scale() {
        let c = vec![3.0; 288];
        let d = DayRef {
            day: 0,
            isoweekday: 1,
            counts: &c,
        };
        let s = SeriesStats::from_days(&[d, d], 3).unwrap();
        assert_eq!(
            (s.min, s.max, s.scale, s.train_mean_norm),
            (3.0, 3.0, 1.0, 0.0)
        );
    }
}
