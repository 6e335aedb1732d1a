//! Probabilistic Module A: P(active), count quantiles and sampled window
//! realisations per Type-II PoI, by residual calibration of any point
//! forecaster.
//!
//! A [`Calibration`] is a pool of joint 40-step residual vectors
//! (`true − predicted`, normalised units) of one model on validation-split
//! windows at the origins a mission re-forecasts from (72..=112). A sample
//! trajectory is the point prediction plus one residual vector drawn with
//! the caller's RNG, de-normalised and clamped at 0; the observed prefix
//! replaces the first steps; then the SPEC §2 window rule
//! ([`fortune_model::flows::active_windows`]) on the whole 40-step flow gives
//! one window realisation. Joint vectors keep the residuals' correlation
//! over the horizon, which decides whether a window is fragmented. The
//! label of a step (SPEC §7) is whether it lies inside the final windows,
//! so P(active)[h] is the fraction of realisations whose windows contain h.
//!
//! The residual of origin `o` is applied from the first predicted step on,
//! whatever the number of observed steps: the pool mixes the origins
//! 72..=112, and lead time, not clock time, is what its index means.

use crate::features::{SeriesStats, check_counts};
use crate::scenario::{PoiWindows, poi_input_observed};
use crate::{ForecastError, ForecastInput, Forecaster, L_PRED, PLANNER_ORIGIN, Prediction};
use fortune_model::PoiId;
use fortune_model::flows::{active_windows, steps_to_slots};
use fortune_model::scenario::{PoiKind, Scenario};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Number of count quantiles per step.
pub const N_Q: usize = 7;
/// The quantile levels of [`ProbForecast::quantiles`], in this order.
pub const QUANTILE_LEVELS: [f64; N_Q] = [0.05, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95];
/// The origins the calibration residuals come from: 06:00 to 09:20, every
/// step (the mission re-forecasts after each counted step).
pub const CALIBRATION_ORIGINS: std::ops::RangeInclusive<usize> =
    PLANNER_ORIGIN..=PLANNER_ORIGIN + L_PRED;
/// Residual vectors kept per model in `models/calibration.json`.
pub const CALIBRATION_MAX: usize = 1024;

/// Mission-day counts already seen: horizon steps `0..steps`, the same
/// number for every PoI.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observed {
    pub steps: usize,
    pub counts: Vec<(PoiId, Vec<f64>)>,
}

impl Observed {
    /// Nothing counted yet (take-off planning at 06:00).
    pub fn none() -> Self {
        Self::default()
    }
}

/// The forecast distribution of one Type-II PoI over the 40 horizon steps.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbForecast {
    pub poi: PoiId,
    /// P(step inside a window), per horizon step (40).
    pub p_active: Vec<f64>,
    /// Counts per step at [`QUANTILE_LEVELS`] (observed steps: the count).
    pub quantiles: Vec<[f64; N_Q]>,
    /// Slot windows of the point forecast (with the observed prefix).
    pub point: Vec<[u32; 2]>,
    /// K slot-window realisations.
    pub samples: Vec<Vec<[u32; 2]>>,
    /// The point forecast's counts per step (observed prefix included).
    pub point_counts: Vec<f64>,
    pub o_star: f64,
}

/// A pool of joint residual vectors of one model (normalised units).
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    model: String,
    residuals: Vec<[f64; L_PRED]>,
}

impl Calibration {
    /// A pool for `model` (its [`Forecaster::name`]); at least one vector,
    /// every entry finite.
    pub fn new(
        model: impl Into<String>,
        residuals: Vec<[f64; L_PRED]>,
    ) -> Result<Self, ForecastError> {
        let model = model.into();
        if residuals.is_empty() {
            return Err(ForecastError::Calibration {
                model,
                msg: "no residual vector".into(),
            });
        }
        for (i, r) in residuals.iter().enumerate() {
            if let Some(h) = r.iter().position(|v| !v.is_finite()) {
                return Err(ForecastError::Calibration {
                    model,
                    msg: format!("residuals[{i}][{h}] = {} is not finite", r[h]),
                });
            }
        }
        Ok(Self { model, residuals })
    }

    /// No forecast error at all: every sample is the point forecast.
    pub fn zero(model: impl Into<String>) -> Self {
        Self {
            model: model.into(),
            residuals: vec![[0.0; L_PRED]],
        }
    }

    pub fn model(&self) -> &str {
        &self.model
    }

    pub fn residuals(&self) -> &[[f64; L_PRED]] {
        &self.residuals
    }

    /// The committed calibration of `model` (`models/calibration.json`,
    /// embedded in the binary).
    pub fn embedded(model: &str) -> Result<Self, ForecastError> {
        CalibrationFile::parse(crate::embedded::CALIBRATION_JSON)?.get(model)
    }
}

/// `models/calibration.json`: one residual pool per model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// How the pools were made (split, origins, subsampling).
    pub about: String,
    pub models: BTreeMap<String, CalibrationEntry>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationEntry {
    /// Validation windows the pool was subsampled from.
    pub windows: usize,
    /// Rows of 40 residuals, `true − predicted`, normalised.
    pub residuals: Vec<Vec<f64>>,
}

impl CalibrationFile {
    pub fn parse(text: &str) -> Result<Self, ForecastError> {
        serde_json::from_str(text).map_err(|e| ForecastError::Calibration {
            model: "calibration.json".into(),
            msg: e.to_string(),
        })
    }

    /// The pool of `model`.
    pub fn get(&self, model: &str) -> Result<Calibration, ForecastError> {
        let e = self
            .models
            .get(model)
            .ok_or_else(|| ForecastError::Calibration {
                model: model.into(),
                msg: format!(
                    "not in the calibration file (it has {})",
                    self.models.keys().cloned().collect::<Vec<_>>().join(", ")
                ),
            })?;
        let mut rows = Vec::with_capacity(e.residuals.len());
        for (i, r) in e.residuals.iter().enumerate() {
            let row: [f64; L_PRED] =
                r.as_slice()
                    .try_into()
                    .map_err(|_| ForecastError::Calibration {
                        model: model.into(),
                        msg: format!("residuals[{i}] has {} entries, expected {L_PRED}", r.len()),
                    })?;
            rows.push(row);
        }
        Calibration::new(model, rows)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// One Type-II PoI ready to forecast.
pub(crate) struct Case {
    pub id: PoiId,
    pub input: ForecastInput,
    pub stats: SeriesStats,
    pub o_star: f64,
    pub slots_per_step: u32,
    pub prefix: Vec<f64>,
}

/// Check `obs` against the scenario and build every Type-II PoI's input at
/// origin `72 + obs.steps`.
fn cases(sc: &Scenario, obs: &Observed) -> Result<Vec<Case>, ForecastError> {
    if obs.steps > L_PRED {
        return Err(ForecastError::BadObservations {
            at: "observed.steps".into(),
            msg: format!("{} steps observed, the horizon has {L_PRED}", obs.steps),
        });
    }
    let mut by_poi: BTreeMap<PoiId, &[f64]> = BTreeMap::new();
    for (i, (id, counts)) in obs.counts.iter().enumerate() {
        let at = format!("observed.counts[{i}] (PoI {id})");
        match sc.pois.get(id.idx()) {
            Some(p) if p.id == *id && p.kind == PoiKind::TypeII => {}
            Some(p) if p.id == *id => {
                return Err(ForecastError::BadObservations {
                    at,
                    msg: format!("PoI {id} is {:?}, only Type-II PoIs are counted", p.kind),
                });
            }
            _ => {
                return Err(ForecastError::BadObservations {
                    at,
                    msg: format!("no PoI {id} in the scenario"),
                });
            }
        }
        if counts.len() != obs.steps {
            return Err(ForecastError::BadObservations {
                at,
                msg: format!(
                    "{} counts, but observed.steps is {} (every PoI has the same number)",
                    counts.len(),
                    obs.steps
                ),
            });
        }
        check_counts(&at, counts)?;
        if by_poi.insert(*id, counts).is_some() {
            return Err(ForecastError::BadObservations {
                at,
                msg: format!("PoI {id} is listed twice"),
            });
        }
    }
    let mut out = Vec::new();
    for (i, poi) in sc.pois.iter().enumerate() {
        if poi.kind != PoiKind::TypeII {
            continue;
        }
        let (at, h) = crate::scenario::history(i, poi)?;
        let prefix: &[f64] = match by_poi.get(&poi.id) {
            Some(c) => c,
            None if obs.steps == 0 => &[],
            None => {
                return Err(ForecastError::BadObservations {
                    at: "observed.counts".into(),
                    msg: format!(
                        "{} steps observed but no counts for Type-II PoI {}",
                        obs.steps, poi.id
                    ),
                });
            }
        };
        let p = poi_input_observed(&at, h, prefix)?;
        out.push(Case {
            id: poi.id,
            input: p.input,
            stats: p.stats,
            o_star: h.o_star,
            slots_per_step: h.slots_per_step,
            prefix: prefix.to_vec(),
        });
    }
    Ok(out)
}

/// One batched call, checked for its length.
fn predict_all(f: &dyn Forecaster, cases: &[Case]) -> Result<Vec<Prediction>, ForecastError> {
    let inputs: Vec<ForecastInput> = cases.iter().map(|c| c.input.clone()).collect();
    crate::scenario::predict_checked(f, &inputs)
}

/// The horizon flow of a point forecast: the observed prefix, then the
/// first `40 − k` predicted steps, de-normalised (not clamped, as
/// [`crate::scenario::predicted_windows`]).
pub fn point_flow(pred: &Prediction, stats: &SeriesStats, prefix: &[f64]) -> [f64; L_PRED] {
    let k = prefix.len();
    std::array::from_fn(|h| {
        if h < k {
            prefix[h]
        } else {
            stats.denorm(pred[h - k])
        }
    })
}

/// Point forecast conditioned on the observed prefix: origin 72+k, input =
/// the 72 steps before it (today's counts before 06:00 followed by the
/// observed counts), prediction of the remaining 40−k steps; windows of
/// observed ++ predicted. k = 0 equals [`crate::forecast_windows`] exactly.
pub fn forecast_windows_observed(
    sc: &Scenario,
    f: &dyn Forecaster,
    obs: &Observed,
) -> Result<Vec<PoiWindows>, ForecastError> {
    let cs = cases(sc, obs)?;
    let preds = predict_all(f, &cs)?;
    Ok(cs
        .iter()
        .zip(&preds)
        .map(|(c, y)| {
            let w = active_windows(&point_flow(y, &c.stats, &c.prefix), c.o_star);
            (c.id, steps_to_slots(&w, c.slots_per_step))
        })
        .collect())
}

/// The distribution of one PoI's horizon in step units.
#[derive(Clone, Debug, PartialEq)]
pub struct StepDistribution {
    pub p_active: [f64; L_PRED],
    pub quantiles: [[f64; N_Q]; L_PRED],
    pub point_flow: [f64; L_PRED],
    /// Step windows of the point forecast.
    pub point: Vec<[u32; 2]>,
    /// Step windows of each sample.
    pub samples: Vec<Vec<[u32; 2]>>,
}

/// Sample `k ≥ 1` trajectories of one PoI (see the module docs); `prefix`
/// holds the observed steps.
pub fn sample_distribution(
    pred: &Prediction,
    stats: &SeriesStats,
    o_star: f64,
    prefix: &[f64],
    cal: &Calibration,
    k: usize,
    rng: &mut impl Rng,
) -> StepDistribution {
    let kk = prefix.len().min(L_PRED);
    let pf = point_flow(pred, stats, &prefix[..kk]);
    let mut hits = [0usize; L_PRED];
    let mut columns: Vec<[f64; L_PRED]> = Vec::with_capacity(k);
    let mut samples = Vec::with_capacity(k);
    for _ in 0..k {
        let r = &cal.residuals[rng.random_range(0..cal.residuals.len())];
        let c: [f64; L_PRED] = std::array::from_fn(|h| {
            if h < kk {
                prefix[h]
            } else {
                stats.denorm(pred[h - kk] + r[h - kk]).max(0.0)
            }
        });
        let w = active_windows(&c, o_star);
        for &[s, e] in &w {
            for hit in &mut hits[s as usize..=e as usize] {
                *hit += 1;
            }
        }
        columns.push(c);
        samples.push(w);
    }
    let n = k.max(1) as f64;
    let mut quantiles = [[0.0; N_Q]; L_PRED];
    let mut col = vec![0.0; k];
    for (h, q) in quantiles.iter_mut().enumerate() {
        for (v, c) in col.iter_mut().zip(&columns) {
            *v = c[h];
        }
        col.sort_by(f64::total_cmp);
        for (qi, &tau) in q.iter_mut().zip(&QUANTILE_LEVELS) {
            *qi = quantile_sorted(&col, tau);
        }
    }
    StepDistribution {
        p_active: hits.map(|c| c as f64 / n),
        quantiles,
        point: active_windows(&pf, o_star),
        point_flow: pf,
        samples,
    }
}

/// numpy's default ('linear') quantile of sorted values (0 when empty).
pub fn quantile_sorted(v: &[f64], tau: f64) -> f64 {
    match v.len() {
        0 => 0.0,
        1 => v[0],
        n => {
            let pos = tau * (n - 1) as f64;
            let lo = pos.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
        }
    }
}

/// The forecast distribution of every Type-II PoI, in PoI order, from one
/// batched `predict` call and `k ≥ 1` samples per PoI drawn from `rng`
/// (PoIs in order, samples in order: same seed, same result).
pub fn forecast_distribution(
    sc: &Scenario,
    f: &dyn Forecaster,
    cal: &Calibration,
    obs: &Observed,
    k: usize,
    rng: &mut impl Rng,
) -> Result<Vec<ProbForecast>, ForecastError> {
    if k == 0 {
        return Err(ForecastError::BadObservations {
            at: "samples".into(),
            msg: "K must be at least 1".into(),
        });
    }
    if cal.model != f.name() {
        return Err(ForecastError::Calibration {
            model: cal.model.clone(),
            msg: format!("calibration of '{}' used with '{}'", cal.model, f.name()),
        });
    }
    let cs = cases(sc, obs)?;
    let preds = predict_all(f, &cs)?;
    Ok(cs
        .iter()
        .zip(&preds)
        .map(|(c, y)| {
            let d = sample_distribution(y, &c.stats, c.o_star, &c.prefix, cal, k, rng);
            let slots = |w: &[[u32; 2]]| steps_to_slots(w, c.slots_per_step);
            ProbForecast {
                poi: c.id,
                p_active: d.p_active.to_vec(),
                quantiles: d.quantiles.to_vec(),
                point: slots(&d.point),
                samples: d.samples.iter().map(|w| slots(w)).collect(),
                point_counts: d.point_flow.to_vec(),
                o_star: c.o_star,
            }
        })
        .collect())
}

/// The K realisations regrouped per sample, the form the planner takes:
/// `out[s]` = every Type-II PoI's windows in sample `s` (PoIs in the order
/// of `d`). Sample counts differing between PoIs give the shortest.
pub fn realisations(d: &[ProbForecast]) -> Vec<Vec<PoiWindows>> {
    let k = d.iter().map(|p| p.samples.len()).min().unwrap_or(0);
    (0..k)
        .map(|s| d.iter().map(|p| (p.poi, p.samples[s].clone())).collect())
        .collect()
}

/// Residuals are stored rounded to this many decimals (normalised units;
/// 1e-4 of a series' range is far below one vehicle) to keep the committed
/// file small.
pub const CALIBRATION_DECIMALS: i32 = 4;

/// `fortune forecast calibrate` for one model: the joint residual vectors
/// of `f` on every validation-split window at [`CALIBRATION_ORIGINS`] (one
/// batched call), subsampled to at most `max` by even strides over the
/// windows in series, day, origin order (deterministic, and spread over
/// every series).
pub fn calibrate(
    data: &fortune_model::presets::BaselData,
    f: &dyn Forecaster,
    max: usize,
) -> Result<CalibrationEntry, ForecastError> {
    let origins: Vec<usize> = CALIBRATION_ORIGINS.collect();
    let ws = crate::split::split_windows(data, crate::split::Split::Val, &origins)?;
    let inputs: Vec<ForecastInput> = ws.iter().map(|w| w.input.clone()).collect();
    let preds = crate::scenario::predict_checked(f, &inputs)?;
    let n = ws.len();
    let keep = n.min(max);
    let scale = 10f64.powi(CALIBRATION_DECIMALS);
    let residuals = (0..keep)
        .map(|i| {
            let j = i * n / keep;
            (0..L_PRED)
                .map(|h| ((ws[j].target[h] - preds[j][h]) * scale).round() / scale)
                .collect()
        })
        .collect();
    Ok(CalibrationEntry {
        windows: n,
        residuals,
    })
}
