//! Test-split MSE of a forecaster on the Basel data, reproducing
//! `tools/forecast/export.py` / fcommon (`windows_for_split`,
//! `last_day_windows`, `busy_series`, `mse`):
//!
//! * **(a)** every test day (day index ≥ n_train + n_val) that is not an
//!   outage and whose previous calendar day is present and not an outage,
//!   origins 72, 80, …, 248;
//! * **(b)** the 06:00 window of each series' last day unless it is an
//!   outage, with the previous-day fallback where needed;
//! * **busy** subsets: series with ≥ 8 days, no outage on the last day, and
//!   a mean ≥ 10 over steps 72..112 of the non-outage days before the last;
//! * MSE = mean over windows and the 40 steps of `(y_pred − y_true)²` with
//!   `y_true = f32(norm(count))` (Python stores targets as float32);
//! * also `val` (validation days, same origins as (a)) for comparison with
//!   `metrics.json`, and the step-level agreement of the predicted windows
//!   with the true ones on the busy last days (export.py
//!   `active_step_agreement_last_day_busy`).
//!
//! Series are grouped by the `series` column of `flows_5min.csv`, as
//! fcommon does (two ids cover two campaigns each and stay one series with
//! a calendar gap). The files are read by the `basel` preset's reader
//! ([`BaselData::from_csv`]), so both see the same days and reject the same
//! malformed lines.

use crate::features::{
    DayRef, SeriesStats, build_features, n_train, n_val, parse_iso_date, usable_prev,
};
use crate::scenario::predicted_windows;
use crate::{ForecastError, ForecastInput, Forecaster, L_PRED, PLANNER_ORIGIN, Prediction};
use fortune_model::flows::{STEPS_PER_DAY, active_windows, is_outage_day, o_star};
use fortune_model::presets::{BaselData, BaselSeries};
use serde::Serialize;

/// Origin stride of the validation and (a) windows.
pub const EVAL_STRIDE: usize = 8;

/// One MSE figure and the number of windows it averages over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MseStat {
    pub mse: f64,
    pub windows: usize,
}

/// Step-level agreement of predicted and true activation windows: a step
/// counts as active if it lies in a window.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StepAgreement {
    pub tp: usize,
    pub fp: usize,
    #[serde(rename = "fn")]
    pub fn_: usize,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
}

impl StepAgreement {
    fn add(&mut self, pred: &[[u32; 2]], truth: &[[u32; 2]]) {
        let mask = |w: &[[u32; 2]]| {
            let mut m = [false; L_PRED];
            for &[s, e] in w {
                m[s as usize..=e as usize].fill(true);
            }
            m
        };
        let (p, t) = (mask(pred), mask(truth));
        for h in 0..L_PRED {
            self.tp += usize::from(p[h] && t[h]);
            self.fp += usize::from(p[h] && !t[h]);
            self.fn_ += usize::from(!p[h] && t[h]);
        }
    }

    fn finish(mut self) -> Self {
        let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        self.precision = ratio(self.tp, self.tp + self.fp);
        self.recall = ratio(self.tp, self.tp + self.fn_);
        let s = self.precision + self.recall;
        self.f1 = if s > 0.0 {
            2.0 * self.precision * self.recall / s
        } else {
            0.0
        };
        self
    }
}

/// The model-card figures of one forecaster (keys as in `metrics.json`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalStats {
    pub forecaster: String,
    pub val: MseStat,
    pub val_busy: MseStat,
    /// (a)
    pub test_all: MseStat,
    pub test_all_busy: MseStat,
    /// (b)
    pub test_last_0600: MseStat,
    pub test_last_0600_busy: MseStat,
    /// (b) windows that used the previous-day fallback.
    pub last_day_fallback_count: usize,
    /// Predicted vs true windows on the (b) days of busy series, with the
    /// series' `o*` from the days before.
    pub active_step_agreement_last_day_busy: StepAgreement,
    pub n_series: usize,
    pub n_busy_series: usize,
}

/// The days of `s` with their day numbers.
pub(crate) fn day_refs(s: &BaselSeries) -> Result<Vec<DayRef<'_>>, ForecastError> {
    s.days
        .iter()
        .map(|d| {
            // `BaselData::from_csv` accepts real dates only; this cannot fail.
            let day = parse_iso_date(&d.date).ok_or_else(|| ForecastError::BadObservations {
                at: format!("series {}", s.id),
                msg: format!("{:?} is not a date YYYY-MM-DD", d.date),
            })?;
            Ok(DayRef {
                day,
                isoweekday: d.isoweekday,
                counts: &d.counts,
            })
        })
        .collect()
}

#[derive(Default)]
struct Acc {
    inputs: Vec<ForecastInput>,
    targets: Vec<[f64; L_PRED]>,
    busy: Vec<bool>,
}

impl Acc {
    fn push(
        &mut self,
        input: ForecastInput,
        stats: &SeriesStats,
        day: &DayRef,
        o: usize,
        busy: bool,
    ) {
        // Python keeps targets as float32.
        let t = std::array::from_fn(|h| stats.norm(day.counts[o + h]) as f32 as f64);
        self.inputs.push(input);
        self.targets.push(t);
        self.busy.push(busy);
    }

    /// MSE over all windows and over the busy ones, and the predictions.
    fn score<F: Forecaster + ?Sized>(
        &self,
        f: &F,
    ) -> Result<(MseStat, MseStat, Vec<Prediction>), ForecastError> {
        let preds = f.predict(&self.inputs)?;
        if preds.len() != self.inputs.len() {
            return Err(ForecastError::ShapeMismatch {
                name: f.name().to_string(),
                msg: format!(
                    "{} predictions for {} inputs",
                    preds.len(),
                    self.inputs.len()
                ),
            });
        }
        let (mut all, mut busy) = ((0.0, 0usize), (0.0, 0usize));
        for ((p, t), &b) in preds.iter().zip(&self.targets).zip(&self.busy) {
            let se: f64 = p.iter().zip(t).map(|(p, t)| (p - t) * (p - t)).sum();
            all = (all.0 + se, all.1 + 1);
            if b {
                busy = (busy.0 + se, busy.1 + 1);
            }
        }
        let stat = |(s, n): (f64, usize)| MseStat {
            mse: if n == 0 {
                f64::NAN
            } else {
                s / (n * L_PRED) as f64
            },
            windows: n,
        };
        Ok((stat(all), stat(busy), preds))
    }
}

/// Validation, test (a) and test (b) MSE of `forecaster` on the Basel data,
/// the text of `series.csv` and `flows_5min.csv` (read by
/// [`BaselData::from_csv`], the one reader of these files).
///
/// Like fcommon, a series is an id of the `series` column with its days:
/// an id listed twice in `series.csv` (two campaigns) stays one series with
/// a calendar gap here, although the `basel` preset never uses it.
pub fn evaluate_test_split<F: Forecaster + ?Sized>(
    series_csv: &str,
    flows_csv: &str,
    forecaster: &F,
) -> Result<EvalStats, ForecastError> {
    let data = BaselData::from_csv(series_csv, flows_csv)?;
    // A series listed without a single row of counts is not one of fcommon's.
    let series: Vec<&BaselSeries> = data
        .series()
        .iter()
        .filter(|s| !s.days.is_empty())
        .collect();
    let (mut val, mut a, mut b) = (Acc::default(), Acc::default(), Acc::default());
    let mut fallback = 0;
    // Per (b) window of a busy series: normalisation, o*, true counts.
    let mut b_busy: Vec<Option<(SeriesStats, f64, Vec<f64>)>> = Vec::new();
    let mut n_busy = 0;
    for s in &series {
        let days = day_refs(s)?;
        let n = days.len();
        let stats = SeriesStats::from_days(&days, n)?;
        let busy = s.is_busy();
        n_busy += usize::from(busy);
        let first_test = n_train(n) + n_val(n);
        for (i, d) in days.iter().enumerate() {
            if i < n_train(n) || is_outage_day(d.counts) {
                continue;
            }
            let Some(prev) = usable_prev(&days, i) else {
                continue;
            };
            let acc = if i < first_test { &mut val } else { &mut a };
            for o in (PLANNER_ORIGIN..=STEPS_PER_DAY - L_PRED).step_by(EVAL_STRIDE) {
                acc.push(
                    build_features(&stats, d, Some(prev), o)?,
                    &stats,
                    d,
                    o,
                    busy,
                );
            }
        }
        let last = &days[n - 1];
        if !is_outage_day(last.counts) {
            let prev = usable_prev(&days, n - 1);
            fallback += usize::from(prev.is_none());
            let inp = build_features(&stats, last, prev, PLANNER_ORIGIN)?;
            b.push(inp, &stats, last, PLANNER_ORIGIN, busy);
            // A busy series has a non-outage history day, so flows::o_star
            // (which has no all-days fallback) gives fcommon's o*.
            let hist: Vec<&[f64]> = days[..n - 1].iter().map(|d| d.counts).collect();
            b_busy.push(match (busy, o_star(&hist)) {
                (true, Some(os)) => Some((
                    stats,
                    os,
                    last.counts[PLANNER_ORIGIN..PLANNER_ORIGIN + L_PRED].to_vec(),
                )),
                _ => None,
            });
        }
    }
    let (val, val_busy, _) = val.score(forecaster)?;
    let (test_all, test_all_busy, _) = a.score(forecaster)?;
    let (test_last_0600, test_last_0600_busy, preds) = b.score(forecaster)?;
    let mut agree = StepAgreement::default();
    for (y, meta) in preds.iter().zip(&b_busy) {
        if let Some((stats, os, truth)) = meta {
            agree.add(
                &predicted_windows(y, stats, *os),
                &active_windows(truth, *os),
            );
        }
    }
    Ok(EvalStats {
        forecaster: forecaster.name().to_string(),
        val,
        val_busy,
        test_all,
        test_all_busy,
        test_last_0600,
        test_last_0600_busy,
        last_day_fallback_count: fallback,
        active_step_agreement_last_day_busy: agree.finish(),
        n_series: series.len(),
        n_busy_series: n_busy,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SeasonalNaive;
    use fortune_model::presets::BaselError;

    const SERIES: &str = "series,location,direction,first_day,last_day,days\n\
        a-1,Somewhere,1,2015-02-28,2015-02-28,1\n";

    fn flows(isoweekday: u8, count: &str) -> String {
        let mut t = String::from("series,date,isoweekday");
        for k in 0..STEPS_PER_DAY {
            t.push_str(&format!(",s{k:03}"));
        }
        t.push_str(&format!("\na-1,2015-02-28,{isoweekday}"));
        for _ in 0..STEPS_PER_DAY {
            t.push_str(&format!(",{count}"));
        }
        t.push('\n');
        t
    }

    /// The metrics read the files with the `basel` preset's reader: what it
    /// rejects (here a weekday that is not the date's, 2015-02-28 being a
    /// Saturday) is rejected here too, naming the file, line and column.
    #[test]
    fn malformed_flows_are_rejected_naming_line_and_column() {
        let e = evaluate_test_split(SERIES, &flows(5, "3"), &SeasonalNaive).unwrap_err();
        match &e {
            ForecastError::Basel(BaselError::BadValue {
                file, line, column, ..
            }) => assert_eq!(
                (*file, *line, column.as_str()),
                ("flows_5min.csv", 2, "isoweekday")
            ),
            e => panic!("expected a BadValue, got {e}"),
        }
        assert!(
            e.to_string()
                .starts_with("flows_5min.csv line 2, column isoweekday"),
            "{e}"
        );
        let e = evaluate_test_split(SERIES, &flows(6, "-1"), &SeasonalNaive).unwrap_err();
        assert!(e.to_string().contains("column s000"), "{e}");
        // A series missing from series.csv.
        let e = evaluate_test_split(
            "series,location,direction,first_day,last_day,days\n",
            &flows(6, "3"),
            &SeasonalNaive,
        )
        .unwrap_err();
        assert!(
            matches!(
                e,
                ForecastError::Basel(BaselError::UnknownSeries { line: 2, .. })
            ),
            "{e}"
        );
    }
}
