//! Module A as a running mission uses it (issue 12): the forecaster with
//! its calibration, the counts seen so far, and what a forecast hands the
//! planner — the windows to plan on and, when sampled, the window
//! realisations of the expected reward.
//!
//! One place for both drivers: the in-process closed loop
//! (`fortune_lab::closed_loop`) and the forecast service
//! (`fortune-forecast`) call the same functions with the same seed
//! streams, which is what makes a multi-process lock-step mission equal to
//! the in-process one.
//!
//! Planning on the distribution: `K` window realisations are sampled from
//! the calibrated forecast; the planning task set is the windows of the
//! steps more likely active than not (`P(active) ≥ 0.5`, under the same
//! gap-merge and minimum-length rule as SPEC §2).

use crate::prob::{Calibration, Observed, ProbForecast, forecast_distribution, realisations};
use crate::scenario::PoiWindows;
use crate::{ForecastError, Forecaster, ForecasterKind, forecast_windows_observed};
use fortune_model::flows::HORIZON_STEPS;
use fortune_model::seed::{Stream, derive_at};
use fortune_model::{PoiId, PoiKind, Scenario};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// Window realisations a mission plans on by default.
pub const DEFAULT_SAMPLES: usize = 32;

#[derive(Debug, thiserror::Error)]
pub enum ModuleAError {
    #[error("{0}")]
    Load(String),
    #[error("{0} has no calibration, so it cannot sample windows (use --samples 0)")]
    NoCalibration(ForecasterKind),
    #[error("forecast failed: {0}")]
    Forecast(ForecastError),
}

impl From<ForecastError> for ModuleAError {
    fn from(e: ForecastError) -> Self {
        Self::Forecast(e)
    }
}

/// What one forecast gives the planner.
#[derive(Clone, Debug, PartialEq)]
pub struct ForecastSets {
    /// The windows the planning tasks are made of.
    pub planning: Vec<PoiWindows>,
    /// Sampled window realisations to take the expected reward over
    /// (`None`: plan on `planning` as it is).
    pub realisations: Option<Vec<Vec<PoiWindows>>>,
}

/// The forecaster of a mission and its calibration.
pub struct ModuleA {
    kind: ForecasterKind,
    forecaster: Option<Box<dyn Forecaster>>,
    calibration: Option<Calibration>,
}

impl ModuleA {
    pub fn load(kind: ForecasterKind, models: Option<&Path>) -> Result<Self, ModuleAError> {
        let forecaster = kind
            .forecaster(models)
            .map_err(|e| ModuleAError::Load(e.to_string()))?;
        // Only the calibrated kinds can sample; the others still forecast
        // point windows.
        let calibration = match &forecaster {
            Some(_) if ForecasterKind::CALIBRATED.contains(&kind) => Some(
                Calibration::embedded(kind.name())
                    .map_err(|e| ModuleAError::Load(e.to_string()))?,
            ),
            _ => None,
        };
        Ok(Self {
            kind,
            forecaster,
            calibration,
        })
    }

    pub fn kind(&self) -> ForecasterKind {
        self.kind
    }

    /// The forecast from the counts in `obs`: point windows when `samples`
    /// is 0, else `samples` realisations drawn with `rng` (see
    /// [`samples_rng`]) and the likely windows; `None` for the oracle.
    pub fn forecast(
        &self,
        sc: &Scenario,
        obs: &Observed,
        samples: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Option<ForecastSets>, ModuleAError> {
        let Some(f) = self.forecaster.as_deref() else {
            return Ok(None);
        };
        if samples == 0 {
            return Ok(Some(ForecastSets {
                planning: forecast_windows_observed(sc, f, obs)?,
                realisations: None,
            }));
        }
        let cal = self
            .calibration
            .as_ref()
            .ok_or(ModuleAError::NoCalibration(self.kind))?;
        let dist = forecast_distribution(sc, f, cal, obs, samples, rng)?;
        Ok(Some(ForecastSets {
            planning: likely_windows(sc, &dist),
            realisations: Some(realisations(&dist)),
        }))
    }
}

/// The sampler's RNG of mission seed `seed`: the take-off forecast draws
/// from index 0, the re-forecast for the re-plan at boundary `b` from
/// index `b` (so a re-plan's samples do not depend on how many came
/// before).
pub fn samples_rng(seed: u64, replan_at: Option<u32>) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(derive_at(
        seed,
        Stream::Samples,
        replan_at.map_or(0, u64::from),
    ))
}

/// The sampler's stream of the forecast that the re-plan at boundary `b`
/// plans on: the forecast made when its newest count arrived (boundary
/// `k·slots_per_step` for `k` steps counted), or the take-off forecast's
/// (`None`) when nothing was counted since take-off. The forecast service
/// publishes exactly these, one per counted step.
pub fn replan_draw(sc: &Scenario, b: u32) -> Option<u32> {
    let sps = slots_per_step(sc);
    let k = steps_seen(sps, b);
    (k > steps_seen(sps, sc.params.t0)).then_some(k as u32 * sps)
}

/// Slot windows of the steps with `P(active) ≥ 0.5`, one-step gaps merged
/// and runs shorter than two steps dropped (the SPEC §2 rule on the mask).
pub fn likely_windows(sc: &Scenario, dist: &[ProbForecast]) -> Vec<PoiWindows> {
    dist.iter()
        .map(|d| {
            let k = sc.pois[d.poi.idx()]
                .observations
                .as_ref()
                .map_or(1, |o| o.slots_per_step.max(1));
            let mask: Vec<bool> = d.p_active.iter().map(|&p| p >= 0.5).collect();
            let steps = fortune_model::flows::windows_of_mask(&mask);
            (d.poi, fortune_model::flows::steps_to_slots(&steps, k))
        })
        .collect()
}

/// The mission day's true counts of every Type-II PoI, for replay (`None`
/// when a Type-II PoI has none).
pub fn replay_counts(sc: &Scenario) -> Option<Vec<(PoiId, Vec<f64>)>> {
    sc.pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .map(|p| {
            let obs = p.observations.as_ref()?;
            Some((p.id, obs.horizon_counts.clone()?))
        })
        .collect()
}

/// The horizon steps whose counts are known at slot boundary `b`: those
/// that ended by `b` (no look-ahead).
pub fn steps_seen(slots_per_step: u32, b: u32) -> usize {
    ((b / slots_per_step.max(1)) as usize).min(HORIZON_STEPS)
}

/// Counts visible at slot boundary `b` ([`steps_seen`] of them per PoI).
pub fn visible(truth: &[(PoiId, Vec<f64>)], slots_per_step: u32, b: u32) -> Observed {
    let k = steps_seen(slots_per_step, b);
    Observed {
        steps: k,
        counts: truth
            .iter()
            .map(|(id, c)| (*id, c[..k.min(c.len())].to_vec()))
            .collect(),
    }
}

/// Slots per 5-minute count step of the scenario (5 when it has no
/// observations).
pub fn slots_per_step(sc: &Scenario) -> u32 {
    sc.pois
        .iter()
        .find_map(|p| p.observations.as_ref().map(|o| o.slots_per_step))
        .unwrap_or(5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_seen_only_once_it_has_ended() {
        assert_eq!(steps_seen(5, 0), 0);
        assert_eq!(steps_seen(5, 4), 0);
        assert_eq!(steps_seen(5, 5), 1);
        assert_eq!(steps_seen(5, 64), 12);
        assert_eq!(steps_seen(5, 10_000), HORIZON_STEPS);
        let truth = vec![(PoiId(3), vec![1.0, 2.0, 3.0])];
        let o = visible(&truth, 5, 10);
        assert_eq!((o.steps, o.counts), (2, vec![(PoiId(3), vec![1.0, 2.0])]));
    }

    #[test]
    fn take_off_and_each_replan_draw_from_their_own_streams() {
        use rand::RngCore;
        let first = |r: Option<u32>| samples_rng(7, r).next_u64();
        assert_eq!(first(None), first(Some(0)));
        assert_ne!(first(None), first(Some(65)));
        assert_ne!(first(Some(65)), first(Some(70)));
        assert_eq!(first(Some(65)), first(Some(65)));
    }
}
