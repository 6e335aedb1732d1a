//! Scores of probabilistic forecasts on the test split: Brier score and
//! reliability table of P(active), pinball loss of the count quantiles,
//! window agreement (step masks) and MSE, per model with its calibration.
//!
//! The test windows are the model card's test (b): 06:00 on every series'
//! last day that is not an outage, with `o*` from the days before (a series
//! without a non-outage earlier day has no `o*` and is left out of every
//! window score). Labels follow SPEC §7: a step is active when it lies in
//! the final true windows of [`fortune_model::flows::active_windows`].

use crate::prob::{Calibration, N_Q, QUANTILE_LEVELS, StepDistribution, sample_distribution};
use crate::split::{SplitWindow, last_day_windows, series_ids};
use crate::{ForecastError, ForecastInput, Forecaster, L_PRED};
use fortune_model::flows::active_windows;
use fortune_model::presets::BaselData;
use rand::SeedableRng;
use serde::Serialize;

/// Bins of the reliability table.
pub const RELIABILITY_BINS: usize = 10;

/// One bin of a reliability table: forecasts with `lo ≤ p < hi` (the last
/// bin includes 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ReliabilityBin {
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
    /// Mean forecast probability in the bin (NaN when empty).
    pub mean_p: f64,
    /// Fraction of the bin's steps that were active (NaN when empty).
    pub freq: f64,
}

/// Mean of `(p − y)²`; NaN for no forecast.
pub fn brier(p: &[f64], y: &[bool]) -> f64 {
    let s: f64 = p
        .iter()
        .zip(y)
        .map(|(&p, &y)| {
            let d = p - f64::from(u8::from(y));
            d * d
        })
        .sum();
    s / p.len().min(y.len()) as f64
}

/// `bins` equal-width bins over [0, 1].
pub fn reliability(p: &[f64], y: &[bool], bins: usize) -> Vec<ReliabilityBin> {
    let mut acc = vec![(0usize, 0.0f64, 0usize); bins];
    for (&p, &y) in p.iter().zip(y) {
        // p = 1 belongs to the last bin.
        let b = ((p * bins as f64).floor().max(0.0) as usize).min(bins - 1);
        acc[b].0 += 1;
        acc[b].1 += p;
        acc[b].2 += usize::from(y);
    }
    acc.iter()
        .enumerate()
        .map(|(b, &(n, sp, ny))| ReliabilityBin {
            lo: b as f64 / bins as f64,
            hi: (b + 1) as f64 / bins as f64,
            n,
            mean_p: if n == 0 { f64::NAN } else { sp / n as f64 },
            freq: if n == 0 {
                f64::NAN
            } else {
                ny as f64 / n as f64
            },
        })
        .collect()
}

/// Mean pinball loss over [`QUANTILE_LEVELS`] of quantiles `q` for truth `y`.
pub fn pinball(q: &[f64; N_Q], y: f64) -> f64 {
    q.iter()
        .zip(&QUANTILE_LEVELS)
        .map(|(&q, &tau)| {
            let d = y - q;
            if d >= 0.0 { tau * d } else { (tau - 1.0) * d }
        })
        .sum::<f64>()
        / N_Q as f64
}

/// Step-mask agreement of a predicted and a true activity mask.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MaskAgreement {
    pub tp: usize,
    pub fp: usize,
    #[serde(rename = "fn")]
    pub fn_: usize,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    /// tp / (tp + fp + fn).
    pub iou: f64,
}

impl MaskAgreement {
    pub fn add(&mut self, pred: &[bool], truth: &[bool]) {
        for (&p, &t) in pred.iter().zip(truth) {
            self.tp += usize::from(p && t);
            self.fp += usize::from(p && !t);
            self.fn_ += usize::from(!p && t);
        }
    }

    pub fn finish(mut self) -> Self {
        let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        self.precision = ratio(self.tp, self.tp + self.fp);
        self.recall = ratio(self.tp, self.tp + self.fn_);
        let s = self.precision + self.recall;
        self.f1 = if s > 0.0 {
            2.0 * self.precision * self.recall / s
        } else {
            0.0
        };
        self.iou = ratio(self.tp, self.tp + self.fp + self.fn_);
        self
    }
}

/// The activity mask of step windows over the horizon.
pub fn mask(windows: &[[u32; 2]]) -> [bool; L_PRED] {
    let mut m = [false; L_PRED];
    for &[s, e] in windows {
        let e = (e as usize).min(L_PRED - 1);
        for v in &mut m[(s as usize).min(e)..=e] {
            *v = true;
        }
    }
    m
}

/// The scores of one subset of the test windows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ProbScores {
    pub windows: usize,
    pub brier: f64,
    /// Brier of a constant forecast at the subset's base rate: what
    /// knowing nothing but the climatology scores.
    pub brier_climatology: f64,
    pub base_rate: f64,
    pub reliability: Vec<ReliabilityBin>,
    /// Mean pinball loss over the quantile levels, normalised units.
    pub pinball: f64,
    /// Point forecast's windows vs the true windows.
    pub point_windows: MaskAgreement,
    /// The mask P(active) ≥ 0.5 vs the true windows.
    pub p50_windows: MaskAgreement,
    /// MSE of the point forecast (normalised, targets as f32 as in the
    /// model card).
    pub mse: f64,
}

/// One test window's forecast and truth.
#[derive(Clone, Debug)]
pub struct WindowResult {
    pub series: String,
    pub busy: bool,
    pub o_star: f64,
    /// True counts over the horizon.
    pub truth: [f64; L_PRED],
    /// Normalised targets as the model card stores them (f32).
    pub target: [f64; L_PRED],
    /// The normalised point prediction.
    pub pred: [f64; L_PRED],
    /// Sum over the steps of the mean pinball loss, normalised units
    /// (quiet and busy series weigh the same, as in the MSE).
    pub pinball_sum: f64,
    pub dist: StepDistribution,
}

/// A model's scores on the test split.
#[derive(Clone, Debug, Serialize)]
pub struct ProbEval {
    pub forecaster: String,
    pub samples: usize,
    pub seed: u64,
    /// Test windows without `o*` (left out).
    pub no_o_star: usize,
    pub all: ProbScores,
    /// The series of the `basel` pool (the planner's).
    pub busy: ProbScores,
    /// An isotonic recalibration of P(active) fitted on validation, if
    /// asked for ([`recalibrate`]).
    pub isotonic: Option<Recalibration>,
    #[serde(skip)]
    pub windows: Vec<WindowResult>,
}

/// The scores of a set of windows.
pub fn scores<'a>(ws: impl IntoIterator<Item = &'a WindowResult>) -> ProbScores {
    let (mut p, mut y) = (Vec::new(), Vec::new());
    let (mut pin, mut se, mut n) = (0.0, 0.0, 0usize);
    let (mut point, mut p50) = (MaskAgreement::default(), MaskAgreement::default());
    for w in ws {
        let truth = mask(&active_windows(&w.truth, w.o_star));
        p.extend_from_slice(&w.dist.p_active);
        y.extend_from_slice(&truth);
        point.add(&mask(&w.dist.point), &truth);
        p50.add(&w.dist.p_active.map(|p| p >= 0.5), &truth);
        se += w
            .pred
            .iter()
            .zip(&w.target)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>();
        pin += w.pinball_sum;
        n += 1;
    }
    let steps = (n * L_PRED).max(1) as f64;
    let base = y.iter().filter(|&&v| v).count() as f64 / y.len().max(1) as f64;
    ProbScores {
        windows: n,
        brier: brier(&p, &y),
        brier_climatology: base * (1.0 - base),
        base_rate: base,
        reliability: reliability(&p, &y, RELIABILITY_BINS),
        pinball: pin / steps,
        point_windows: point.finish(),
        p50_windows: p50.finish(),
        mse: se / steps,
    }
}

/// Score `f` with `cal` on the test windows of `data`: `k` samples per
/// window from a ChaCha8 stream seeded with `seed` (windows in series
/// order), one batched `predict` call.
pub fn evaluate_prob(
    data: &BaselData,
    f: &dyn Forecaster,
    cal: &Calibration,
    k: usize,
    seed: u64,
) -> Result<ProbEval, ForecastError> {
    let ids = series_ids(data);
    let all = last_day_windows(data)?;
    let no_o_star = all.iter().filter(|w| w.o_star.is_none()).count();
    let ws: Vec<(&SplitWindow, f64)> = all
        .iter()
        .filter_map(|w| w.o_star.map(|o| (w, o)))
        .collect();
    let inputs: Vec<ForecastInput> = ws.iter().map(|(w, _)| w.input.clone()).collect();
    let preds = f.predict(&inputs)?;
    if preds.len() != inputs.len() {
        return Err(ForecastError::ShapeMismatch {
            name: f.name().to_string(),
            msg: format!("{} predictions for {} inputs", preds.len(), inputs.len()),
        });
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(ws.len());
    for ((w, o_star), pred) in ws.iter().zip(&preds) {
        let dist = sample_distribution(pred, &w.stats, *o_star, &[], cal, k, &mut rng);
        let pinball_sum = (0..L_PRED)
            .map(|h| {
                let q = dist.quantiles[h].map(|c| w.stats.norm(c));
                pinball(&q, w.stats.norm(w.horizon_counts[h]))
            })
            .sum();
        out.push(WindowResult {
            series: ids.get(w.series).cloned().unwrap_or_default(),
            busy: w.busy,
            o_star: *o_star,
            truth: w.horizon_counts,
            // The model card keeps targets as float32.
            target: w.target.map(|t| t as f32 as f64),
            pred: *pred,
            pinball_sum,
            dist,
        });
    }
    Ok(ProbEval {
        forecaster: f.name().to_string(),
        samples: k,
        seed,
        no_o_star,
        all: scores(&out),
        busy: scores(out.iter().filter(|w| w.busy)),
        isotonic: None,
        windows: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four forecasts worked by hand:
    /// (0.05, no) 0.0025, (0.15, yes) 0.7225, (0.95, yes) 0.0025,
    /// (1.0, no) 1.0; Brier = 1.7275 / 4 = 0.431875. Bins: [0, 0.1) holds
    /// 0.05 (freq 0), [0.1, 0.2) holds 0.15 (freq 1), [0.9, 1] holds 0.95
    /// and 1.0 (mean 0.975, freq 0.5).
    #[test]
    fn brier_and_reliability_by_hand() {
        let p = [0.05, 0.15, 0.95, 1.0];
        let y = [false, true, true, false];
        assert!((brier(&p, &y) - 0.431875).abs() < 1e-15);
        let r = reliability(&p, &y, 10);
        assert_eq!(r.len(), 10);
        assert_eq!(
            r.iter().map(|b| b.n).collect::<Vec<_>>(),
            [1, 1, 0, 0, 0, 0, 0, 0, 0, 2]
        );
        assert_eq!((r[0].mean_p, r[0].freq), (0.05, 0.0));
        assert_eq!((r[1].mean_p, r[1].freq), (0.15, 1.0));
        assert!((r[9].mean_p - 0.975).abs() < 1e-15 && r[9].freq == 0.5);
        assert!(r[4].mean_p.is_nan() && r[4].freq.is_nan());
        assert_eq!((r[9].lo, r[9].hi), (0.9, 1.0));
    }

    /// Pinball of the median is half the absolute error; a truth above
    /// every quantile costs Σ τ·(y − q) / N_Q.
    #[test]
    fn pinball_by_hand() {
        let q = [1.0; N_Q];
        let want: f64 = QUANTILE_LEVELS.iter().map(|t| t * 2.0).sum::<f64>() / N_Q as f64;
        assert!((pinball(&q, 3.0) - want).abs() < 1e-15);
        let want: f64 = QUANTILE_LEVELS.iter().map(|t| (1.0 - t) * 2.0).sum::<f64>() / N_Q as f64;
        assert!((pinball(&q, -1.0) - want).abs() < 1e-15);
        assert_eq!(pinball(&q, 1.0), 0.0);
    }

    #[test]
    fn mask_agreement_by_hand() {
        let mut a = MaskAgreement::default();
        a.add(&mask(&[[0, 3]]), &mask(&[[2, 5]]));
        let a = a.finish();
        // tp 2 (steps 2, 3), fp 2 (0, 1), fn 2 (4, 5).
        assert_eq!((a.tp, a.fp, a.fn_), (2, 2, 2));
        assert_eq!((a.precision, a.recall, a.f1), (0.5, 0.5, 0.5));
        assert!((a.iou - 1.0 / 3.0).abs() < 1e-15);
    }
}

/// An isotonic (pool-adjacent-violators) map of P(active) to the observed
/// frequency: knots `(mean p of a block, frequency of the block)`, sorted
/// by p; [`isotonic_apply`] interpolates between them.
pub fn isotonic_fit(p: &[f64], y: &[bool]) -> Vec<[f64; 2]> {
    let mut pairs: Vec<(f64, f64)> = p
        .iter()
        .zip(y)
        .map(|(&p, &y)| (p, f64::from(u8::from(y))))
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Blocks of (Σp, Σy, n); equal p values share a block first, so ties
    // map to one value.
    let mut blocks: Vec<(f64, f64, f64)> = Vec::new();
    for (i, &(pi, yi)) in pairs.iter().enumerate() {
        if i > 0 && pairs[i - 1].0 == pi {
            if let Some(b) = blocks.last_mut() {
                *b = (b.0 + pi, b.1 + yi, b.2 + 1.0);
            }
        } else {
            blocks.push((pi, yi, 1.0));
        }
        while blocks.len() >= 2 {
            let (b, a) = (blocks[blocks.len() - 1], blocks[blocks.len() - 2]);
            if a.1 / a.2 <= b.1 / b.2 {
                break;
            }
            blocks.pop();
            blocks.pop();
            blocks.push((a.0 + b.0, a.1 + b.1, a.2 + b.2));
        }
    }
    blocks.iter().map(|b| [b.0 / b.2, b.1 / b.2]).collect()
}

/// The isotonic map at `p` (linear between knots, flat beyond the ends;
/// `p` itself without knots).
pub fn isotonic_apply(knots: &[[f64; 2]], p: f64) -> f64 {
    let (Some(first), Some(last)) = (knots.first(), knots.last()) else {
        return p;
    };
    if p <= first[0] {
        return first[1];
    }
    if p >= last[0] {
        return last[1];
    }
    let i = knots.partition_point(|k| k[0] <= p);
    let (a, b) = (knots[i - 1], knots[i]);
    a[1] + (b[1] - a[1]) * (p - a[0]) / (b[0] - a[0])
}

/// One validation window for a recalibration: series index, P(active) and
/// the true labels per step.
pub type ValWindow = (usize, [f64; L_PRED], [bool; L_PRED]);

/// P(active) and labels of `f` with `cal` on the validation windows at
/// 06:00 (origin 72, `o*` from the days before each), with their series
/// index, for fitting a recalibration.
pub fn validation_p_active(
    data: &BaselData,
    f: &dyn Forecaster,
    cal: &Calibration,
    k: usize,
    seed: u64,
) -> Result<Vec<ValWindow>, ForecastError> {
    let ws: Vec<SplitWindow> =
        crate::split::split_windows(data, crate::split::Split::Val, &[crate::PLANNER_ORIGIN])?
            .into_iter()
            .filter(|w| w.o_star.is_some())
            .collect();
    let inputs: Vec<ForecastInput> = ws.iter().map(|w| w.input.clone()).collect();
    let preds = f.predict(&inputs)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    Ok(ws
        .iter()
        .zip(&preds)
        .filter_map(|(w, pred)| {
            let os = w.o_star?;
            let d = sample_distribution(pred, &w.stats, os, &[], cal, k, &mut rng);
            Some((
                w.series,
                d.p_active,
                mask(&active_windows(&w.horizon_counts, os)),
            ))
        })
        .collect())
}

#[cfg(test)]
mod isotonic_tests {
    use super::*;

    /// By hand: p = 0.1, 0.2, 0.3, 0.4 with y = 0, 1, 0, 1: the pair
    /// (0.2, 1), (0.3, 0) violates order and pools to 0.5 at p 0.25.
    #[test]
    fn pav_by_hand() {
        let k = isotonic_fit(&[0.3, 0.1, 0.4, 0.2], &[false, false, true, true]);
        assert_eq!(k, vec![[0.1, 0.0], [0.25, 0.5], [0.4, 1.0]]);
        assert_eq!(isotonic_apply(&k, 0.0), 0.0);
        assert!((isotonic_apply(&k, 0.325) - 0.75).abs() < 1e-12);
        assert_eq!(isotonic_apply(&k, 0.9), 1.0);
        assert_eq!(isotonic_apply(&[], 0.3), 0.3);
        // Ties share one block.
        let k = isotonic_fit(&[0.5, 0.5], &[true, false]);
        assert_eq!(k, vec![[0.5, 0.5]]);
    }
}

/// What an isotonic recalibration of P(active) does.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Recalibration {
    /// Validation windows at 06:00 it is fitted on.
    pub val_windows: usize,
    pub val_brier: f64,
    /// Validation Brier with a 2-fold fit across series (even/odd series
    /// index): each half recalibrated by the map fitted on the other, so
    /// the figure is out of sample.
    pub val_brier_isotonic_crossfit: f64,
    pub test_brier: f64,
    /// Test Brier with the map fitted on all validation windows.
    pub test_brier_isotonic: f64,
    pub test_busy_brier: f64,
    pub test_busy_brier_isotonic: f64,
    pub knots: Vec<[f64; 2]>,
}

/// Fit the isotonic map on `val` (from [`validation_p_active`]) and score
/// it on validation (cross-fitted) and on the test windows of `e`.
pub fn recalibrate(val: &[ValWindow], e: &ProbEval) -> Recalibration {
    let flat = |it: &mut dyn Iterator<Item = &ValWindow>| {
        let (mut p, mut y) = (Vec::new(), Vec::new());
        for (_, pa, la) in it {
            p.extend_from_slice(pa);
            y.extend_from_slice(la);
        }
        (p, y)
    };
    let (vp, vy) = flat(&mut val.iter());
    let knots = isotonic_fit(&vp, &vy);
    let (mut cp, mut cy) = (Vec::new(), Vec::new());
    for fold in 0..2 {
        let (fp, fy) = flat(&mut val.iter().filter(|w| w.0 % 2 != fold));
        let k = isotonic_fit(&fp, &fy);
        let (hp, hy) = flat(&mut val.iter().filter(|w| w.0 % 2 == fold));
        cp.extend(hp.iter().map(|&p| isotonic_apply(&k, p)));
        cy.extend(hy);
    }
    let test = |busy_only: bool, recal: bool| {
        let (mut p, mut y) = (Vec::new(), Vec::new());
        for w in e.windows.iter().filter(|w| !busy_only || w.busy) {
            let truth = mask(&active_windows(&w.truth, w.o_star));
            p.extend(w.dist.p_active.iter().map(
                |&p| {
                    if recal { isotonic_apply(&knots, p) } else { p }
                },
            ));
            y.extend_from_slice(&truth);
        }
        brier(&p, &y)
    };
    Recalibration {
        val_windows: val.len(),
        val_brier: brier(&vp, &vy),
        val_brier_isotonic_crossfit: brier(&cp, &cy),
        test_brier: test(false, false),
        test_brier_isotonic: test(false, true),
        test_busy_brier: test(true, false),
        test_busy_brier_isotonic: test(true, true),
        knots: knots.clone(),
    }
}
