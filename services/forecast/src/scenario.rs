//! Predicted activation windows of a scenario's Type-II PoIs.
//!
//! Each Type-II PoI of a `city` or `basel` scenario carries its series'
//! history (full days, oldest first) and the mission day's counts before
//! 06:00. The mission day is the series' last day, so the series has
//! `n = history + 1` days and the Python split rule (`n_train = ⌊0.7 n⌋`)
//! picks the train days the normalisation is computed over. For `basel`
//! the history is every day of the series before its last, so this gives
//! the statistics the models were trained and tested with; for `city`
//! (generated series) it applies the same rule to the generated days.

use crate::features::{
    DayRef, ForecastInput, SeriesStats, build_features, check_counts, parse_iso_date, usable_prev,
};
use crate::{ForecastError, Forecaster, L_PRED, PLANNER_ORIGIN, Prediction};
use fortune_model::PoiId;
use fortune_model::flows::{STEPS_PER_DAY, active_windows, steps_to_slots};
use fortune_model::scenario::{ObservationDay, Observations, PoiKind, Scenario};

/// Model input and normalisation of one PoI's mission-day forecast.
#[derive(Clone, Debug)]
pub struct PoiInput {
    pub input: ForecastInput,
    pub stats: SeriesStats,
}

/// Build the 06:00 input window of an observation history. `at` names the
/// PoI in error messages.
pub fn poi_input(at: &str, obs: &Observations) -> Result<PoiInput, ForecastError> {
    poi_input_observed(at, obs, &[])
}

/// The input window at origin `72 + k` once the first `k = observed.len()`
/// horizon steps of the mission day have been counted: the day's counts
/// before 06:00 followed by `observed` (checked by the caller). `k = 0` is
/// [`poi_input`].
pub fn poi_input_observed(
    at: &str,
    obs: &Observations,
    observed: &[f64],
) -> Result<PoiInput, ForecastError> {
    if obs.horizon_start_step as usize != PLANNER_ORIGIN {
        return Err(ForecastError::BadObservations {
            at: format!("{at}.horizon_start_step"),
            msg: format!(
                "the forecasters were trained for a horizon starting at step {PLANNER_ORIGIN}, got {}",
                obs.horizon_start_step
            ),
        });
    }
    if obs.days.is_empty() {
        return Err(ForecastError::ShortHistory {
            at: format!("{at}.days"),
            msg: "no history day; the normalisation needs at least one train day".into(),
        });
    }
    let mut days = Vec::with_capacity(obs.days.len() + 1);
    for (i, d) in obs.days.iter().enumerate() {
        let dat = format!("{at}.days[{i}]");
        if d.counts.len() != STEPS_PER_DAY {
            return Err(ForecastError::ShortHistory {
                at: format!("{dat}.counts"),
                msg: format!(
                    "a history day needs {STEPS_PER_DAY} counts, got {}",
                    d.counts.len()
                ),
            });
        }
        days.push(day_ref(&dat, d)?);
    }
    let tat = format!("{at}.today");
    if obs.today.counts.len() < PLANNER_ORIGIN {
        return Err(ForecastError::ShortHistory {
            at: format!("{tat}.counts"),
            msg: format!(
                "the input window needs the {PLANNER_ORIGIN} counts before 06:00, got {}",
                obs.today.counts.len()
            ),
        });
    }
    let mut today = day_ref(&tat, &obs.today)?;
    let known: Vec<f64> = obs.today.counts[..PLANNER_ORIGIN]
        .iter()
        .chain(observed)
        .copied()
        .collect();
    today.counts = &known;
    days.push(today);
    // fcommon sorts a series by date and looks the previous calendar day up
    // by date; insist on the order the scenario format documents instead of
    // silently re-sorting.
    if let Some(w) = days.windows(2).position(|w| w[0].day >= w[1].day) {
        let which = |i: usize| {
            if i == obs.days.len() {
                tat.clone()
            } else {
                format!("{at}.days[{i}]")
            }
        };
        return Err(ForecastError::BadObservations {
            at: which(w + 1),
            msg: format!("date is not after that of {}", which(w)),
        });
    }
    let n = days.len();
    let stats = SeriesStats::from_days(&days[..n - 1], n)?;
    let prev = usable_prev(&days, n - 1);
    let input = build_features(&stats, &days[n - 1], prev, PLANNER_ORIGIN + observed.len())?;
    Ok(PoiInput { input, stats })
}

fn day_ref<'a>(at: &str, d: &'a ObservationDay) -> Result<DayRef<'a>, ForecastError> {
    let day = parse_iso_date(&d.date).ok_or_else(|| ForecastError::BadObservations {
        at: format!("{at}.date"),
        msg: format!("{:?} is not an ISO date YYYY-MM-DD", d.date),
    })?;
    if !(1..=7).contains(&d.isoweekday) {
        return Err(ForecastError::BadObservations {
            at: format!("{at}.isoweekday"),
            msg: format!("must be 1..=7, got {}", d.isoweekday),
        });
    }
    check_counts(&format!("{at}.counts"), &d.counts)?;
    Ok(DayRef {
        day,
        isoweekday: d.isoweekday,
        counts: &d.counts,
    })
}

/// Step windows of one prediction: de-normalise, then the SPEC §2 flow
/// rules of [`fortune_model::flows::active_windows`] (smooth3, `≥ o*`,
/// merge one-step gaps, drop runs shorter than 2 steps). Inclusive step
/// indices 0..40, step 0 = 06:00.
pub fn predicted_windows(y: &Prediction, stats: &SeriesStats, o_star: f64) -> Vec<[u32; 2]> {
    let counts: [f64; L_PRED] = stats.denorm_all(y);
    active_windows(&counts, o_star)
}

/// The observation history of Type-II PoI `pois[i]`, checked for what
/// every forecast needs (a finite `o*`, whole steps), and its path for
/// error messages.
pub(crate) fn history(
    i: usize,
    poi: &fortune_model::scenario::Poi,
) -> Result<(String, &Observations), ForecastError> {
    let at = format!("pois[{i}].observations");
    let obs = poi
        .observations
        .as_ref()
        .ok_or_else(|| ForecastError::BadObservations {
            at: at.clone(),
            msg: "a Type-II PoI needs an observation history to be forecast".into(),
        })?;
    if !obs.o_star.is_finite() || obs.slots_per_step == 0 {
        return Err(ForecastError::BadObservations {
            at,
            msg: format!(
                "o_star {} / slots_per_step {} invalid",
                obs.o_star, obs.slots_per_step
            ),
        });
    }
    Ok((at, obs))
}

/// One batched `predict` call, checked to give one prediction per input.
pub(crate) fn predict_checked<F: Forecaster + ?Sized>(
    f: &F,
    inputs: &[ForecastInput],
) -> Result<Vec<Prediction>, ForecastError> {
    let preds = f.predict(inputs)?;
    if preds.len() != inputs.len() {
        return Err(ForecastError::ShapeMismatch {
            name: f.name().to_string(),
            msg: format!("{} predictions for {} inputs", preds.len(), inputs.len()),
        });
    }
    Ok(preds)
}

/// Predicted slot windows (inclusive, sorted, disjoint) of one PoI.
pub type PoiWindows = (PoiId, Vec<[u32; 2]>);

/// Predicted slot windows of every Type-II PoI of `scenario`, in PoI order,
/// from one batched `forecaster` call. A Type-II PoI without observations is
/// an error: its windows cannot be forecast.
pub fn forecast_windows<F: Forecaster + ?Sized>(
    scenario: &Scenario,
    forecaster: &F,
) -> Result<Vec<PoiWindows>, ForecastError> {
    let mut ids = Vec::new();
    let mut inputs = Vec::new();
    let mut meta = Vec::new();
    for (i, poi) in scenario.pois.iter().enumerate() {
        if poi.kind != PoiKind::TypeII {
            continue;
        }
        let (at, obs) = history(i, poi)?;
        let p = poi_input(&at, obs)?;
        ids.push(poi.id);
        inputs.push(p.input);
        meta.push((p.stats, obs.o_star, obs.slots_per_step));
    }
    let preds = predict_checked(forecaster, &inputs)?;
    Ok(ids
        .into_iter()
        .zip(preds.iter().zip(meta))
        .map(|(id, (y, (stats, o_star, k)))| {
            (id, steps_to_slots(&predicted_windows(y, &stats, o_star), k))
        })
        .collect())
}
