//! The model card's windows of the Basel data, for fitting and scoring the
//! ridge forecaster and the residual calibration. Same rules as
//! [`crate::eval`]: a train or validation window lies on a non-outage day
//! of its split whose previous calendar day is present and usable; the test
//! window of a series is 06:00 on its last day (unless an outage), with the
//! previous-day fallback.

use crate::eval::day_refs;
use crate::features::{SeriesStats, build_features, n_train, n_val, usable_prev};
use crate::{ForecastError, ForecastInput, L_PRED, PLANNER_ORIGIN};
use fortune_model::flows::{is_outage_day, o_star};
use fortune_model::presets::{BaselData, BaselSeries};

/// Which days of each series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    Train,
    Val,
}

/// One window with what the probabilistic scores need.
#[derive(Clone, Debug)]
pub struct SplitWindow {
    pub series: usize,
    pub origin: usize,
    pub input: ForecastInput,
    pub stats: SeriesStats,
    /// Normalised true counts of steps `origin .. origin + 40`.
    pub target: [f64; L_PRED],
    /// True counts of the 06:00–09:20 horizon of that day.
    pub horizon_counts: [f64; L_PRED],
    /// `o*` from the series' days before this one (`None` without a
    /// non-outage earlier day).
    pub o_star: Option<f64>,
    /// The series passes the `basel` busy filter.
    pub busy: bool,
}

/// The Basel series as fcommon groups them (ids with at least one day).
pub fn basel_series(series_csv: &str, flows_csv: &str) -> Result<BaselData, ForecastError> {
    Ok(BaselData::from_csv(series_csv, flows_csv)?)
}

fn with_days(data: &BaselData) -> Vec<&BaselSeries> {
    data.series()
        .iter()
        .filter(|s| !s.days.is_empty())
        .collect()
}

/// Windows of `split` at `origins`, in series, day, origin order (the
/// order is part of the contract: calibration subsamples by position).
pub fn split_windows(
    data: &BaselData,
    split: Split,
    origins: &[usize],
) -> Result<Vec<SplitWindow>, ForecastError> {
    let mut out = Vec::new();
    for (si, s) in with_days(data).into_iter().enumerate() {
        let days = day_refs(s)?;
        let n = days.len();
        let stats = SeriesStats::from_days(&days, n)?;
        let busy = s.is_busy();
        let range = match split {
            Split::Train => 0..n_train(n),
            Split::Val => n_train(n)..n_train(n) + n_val(n),
        };
        for i in range {
            let d = &days[i];
            if is_outage_day(d.counts) {
                continue;
            }
            let Some(prev) = usable_prev(&days, i) else {
                continue;
            };
            let hist: Vec<&[f64]> = days[..i].iter().map(|d| d.counts).collect();
            let os = o_star(&hist);
            for &o in origins {
                out.push(SplitWindow {
                    series: si,
                    origin: o,
                    input: build_features(&stats, d, Some(prev), o)?,
                    stats,
                    target: std::array::from_fn(|h| stats.norm(d.counts[o + h])),
                    horizon_counts: std::array::from_fn(|h| d.counts[PLANNER_ORIGIN + h]),
                    o_star: os,
                    busy,
                });
            }
        }
    }
    Ok(out)
}

/// Test (b) of the model card: the 06:00 window of every series' last day
/// that is not an outage, with the previous-day fallback.
pub fn last_day_windows(data: &BaselData) -> Result<Vec<SplitWindow>, ForecastError> {
    let mut out = Vec::new();
    for (si, s) in with_days(data).into_iter().enumerate() {
        let days = day_refs(s)?;
        let n = days.len();
        let last = &days[n - 1];
        if is_outage_day(last.counts) {
            continue;
        }
        let stats = SeriesStats::from_days(&days, n)?;
        let prev = usable_prev(&days, n - 1);
        let hist: Vec<&[f64]> = days[..n - 1].iter().map(|d| d.counts).collect();
        let o = PLANNER_ORIGIN;
        out.push(SplitWindow {
            series: si,
            origin: o,
            input: build_features(&stats, last, prev, o)?,
            stats,
            target: std::array::from_fn(|h| stats.norm(last.counts[o + h])),
            horizon_counts: std::array::from_fn(|h| last.counts[o + h]),
            o_star: o_star(&hist),
            busy: s.is_busy(),
        });
    }
    Ok(out)
}

/// The ids of the series [`split_windows`] numbers `0..`.
pub fn series_ids(data: &BaselData) -> Vec<String> {
    with_days(data).into_iter().map(|s| s.id.clone()).collect()
}
