//! Live Type-II counts (closed loop, SPEC §7): which observation a ground
//! station may accept, and when a replay reveals each count.
//!
//! A count is identified by its PoI and its forecast step `k` of the
//! horizon (0 = the step that starts at slot 0, i.e. mission-day step
//! `horizon_start_step`). The count of step `k` is known at the end of step
//! `k`, the slot boundary `(k + 1) · slots_per_step`, never earlier: a
//! receiver that accepted it sooner would plan on the future.

use crate::ids::PoiId;
use crate::scenario::{Observations, PoiKind, Scenario};
use thiserror::Error;

/// Slots per forecast step of a Type-II PoI that carries no observation
/// history (one-minute slots, 5-minute counts: SPEC §2).
pub const DEFAULT_SLOTS_PER_STEP: u32 = 5;

/// Why an observation was refused. The receiver logs it and carries on: a
/// bad count must never stop a mission.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ObservationReject {
    #[error("count {count} of PoI {poi} step {step} is not a finite number")]
    NotFinite { poi: PoiId, step: u32, count: f64 },
    #[error("count {count} of PoI {poi} step {step} is negative")]
    Negative { poi: PoiId, step: u32, count: f64 },
    #[error("PoI {poi} is not in the scenario ({n_pois} PoIs)")]
    UnknownPoi { poi: PoiId, n_pois: usize },
    #[error("PoI {poi} is not a Type-II PoI: only Type-II PoIs have counts")]
    NotTypeII { poi: PoiId },
    #[error("step {step} of PoI {poi} is beyond the horizon of {steps} steps")]
    BeyondHorizon { poi: PoiId, step: u32, steps: u32 },
    #[error("step {step} of PoI {poi} was already received (last step {last})")]
    Repeated { poi: PoiId, step: u32, last: u32 },
    #[error("step {step} of PoI {poi} is out of order: step {expected} comes next")]
    OutOfOrder {
        poi: PoiId,
        step: u32,
        expected: u32,
    },
}

impl ObservationReject {
    /// A stable key for logs and counters.
    pub fn reason(&self) -> &'static str {
        match self {
            Self::NotFinite { .. } => "not_finite",
            Self::Negative { .. } => "negative",
            Self::UnknownPoi { .. } => "unknown_poi",
            Self::NotTypeII { .. } => "not_type_ii",
            Self::BeyondHorizon { .. } => "beyond_horizon",
            Self::Repeated { .. } => "repeated",
            Self::OutOfOrder { .. } => "out_of_order",
        }
    }
}

/// Forecast steps of PoI `obs`'s horizon: `slots / slots_per_step` rounded
/// up (with [`DEFAULT_SLOTS_PER_STEP`] when the PoI has no history).
fn horizon_steps(sc: &Scenario, obs: Option<&Observations>) -> u32 {
    match obs {
        Some(o) => o.horizon_steps(sc.params.slots),
        None => sc.params.slots.div_ceil(DEFAULT_SLOTS_PER_STEP),
    }
}

/// Whether the count `count` of step `step` of PoI `poi` may be accepted,
/// given the last step accepted for that PoI (`None`: none yet). Steps of a
/// PoI arrive one at a time from step 0 on: the accepted step must be
/// `last_step + 1`, so a repeat or a gap is refused (a gap would let a
/// forecaster treat a missing count as known).
pub fn check_observation(
    sc: &Scenario,
    poi: PoiId,
    step: u32,
    count: f64,
    last_step: Option<u32>,
) -> Result<(), ObservationReject> {
    if !count.is_finite() {
        return Err(ObservationReject::NotFinite { poi, step, count });
    }
    if count < 0.0 {
        return Err(ObservationReject::Negative { poi, step, count });
    }
    let Some(p) = sc.pois.get(poi.idx()) else {
        return Err(ObservationReject::UnknownPoi {
            poi,
            n_pois: sc.pois.len(),
        });
    };
    if p.kind != PoiKind::TypeII {
        return Err(ObservationReject::NotTypeII { poi });
    }
    let steps = horizon_steps(sc, p.observations.as_ref());
    if step >= steps {
        return Err(ObservationReject::BeyondHorizon { poi, step, steps });
    }
    match last_step {
        Some(last) if step <= last => Err(ObservationReject::Repeated { poi, step, last }),
        _ => {
            let expected = last_step.map_or(0, |l| l + 1);
            if step == expected {
                Ok(())
            } else {
                Err(ObservationReject::OutOfOrder {
                    poi,
                    step,
                    expected,
                })
            }
        }
    }
}

/// One count of a replay, due at a slot boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DueObservation {
    /// The boundary at which it is published: the end of its step, or
    /// take-off for the steps that ended before it (as alerts announced
    /// before take-off are due at take-off, [`crate::Alert::due_slot`]).
    pub slot: u32,
    pub poi: PoiId,
    pub step: u32,
    pub count: f64,
}

/// Why a scenario cannot be replayed as live counts.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum ReplayError {
    #[error("the scenario has no Type-II PoI, so there are no counts to replay")]
    NoTypeII,
    #[error(
        "PoI {0} (pois[{0}]) carries no observations.horizon_counts: the scenario has no mission-day counts to replay (see docs/scenario-format.md)"
    )]
    NoCounts(PoiId),
}

/// Every Type-II PoI's replayed counts ([`Observations::horizon_counts`]),
/// in the order a ground station receives them: by boundary, then step,
/// then PoI. A step ending at boundary `(k + 1) · slots_per_step` is due
/// there, or at take-off `t0` if that boundary lies before it. The last
/// step ends at `T`, when the mission is over.
///
/// Every Type-II PoI must carry the counts: a closed loop that silently
/// lacks some PoIs' counts would plan them open loop without saying so.
pub fn replay_schedule(sc: &Scenario) -> Result<Vec<DueObservation>, ReplayError> {
    if !sc.pois.iter().any(|p| p.kind == PoiKind::TypeII) {
        return Err(ReplayError::NoTypeII);
    }
    let t0 = sc.params.t0;
    let mut due = Vec::new();
    for p in sc.pois.iter().filter(|p| p.kind == PoiKind::TypeII) {
        let obs = p.observations.as_ref();
        let counts = obs
            .and_then(|o| o.horizon_counts.as_deref())
            .ok_or(ReplayError::NoCounts(p.id))?;
        let k = obs.map_or(DEFAULT_SLOTS_PER_STEP, |o| o.slots_per_step);
        for (step, &count) in counts.iter().enumerate() {
            let step = step as u32;
            // A validated scenario has `counts.len() · k == slots`, so the
            // product fits a u32.
            let end = (step + 1).saturating_mul(k);
            due.push(DueObservation {
                slot: end.max(t0),
                poi: p.id,
                step,
                count,
            });
        }
    }
    due.sort_by_key(|d| (d.slot, d.step, d.poi));
    Ok(due)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::{Preset, generate};

    fn city() -> Scenario {
        generate(Preset::City, 1, None).unwrap()
    }

    fn first(sc: &Scenario, kind: PoiKind) -> PoiId {
        sc.pois.iter().find(|p| p.kind == kind).unwrap().id
    }

    #[test]
    fn a_count_in_sequence_is_accepted() {
        let sc = city();
        let q = first(&sc, PoiKind::TypeII);
        assert_eq!(check_observation(&sc, q, 0, 12.0, None), Ok(()));
        assert_eq!(check_observation(&sc, q, 1, 0.0, Some(0)), Ok(()));
        assert_eq!(check_observation(&sc, q, 39, 3.5, Some(38)), Ok(()));
    }

    #[test]
    fn nan_and_infinite_counts_are_refused() {
        let sc = city();
        let q = first(&sc, PoiKind::TypeII);
        for c in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = check_observation(&sc, q, 0, c, None).unwrap_err();
            assert!(matches!(e, ObservationReject::NotFinite { .. }), "{e}");
            assert_eq!(e.reason(), "not_finite");
        }
    }

    #[test]
    fn negative_counts_are_refused() {
        let sc = city();
        let q = first(&sc, PoiKind::TypeII);
        let e = check_observation(&sc, q, 0, -0.5, None).unwrap_err();
        assert_eq!(
            e,
            ObservationReject::Negative {
                poi: q,
                step: 0,
                count: -0.5
            }
        );
        assert_eq!(e.reason(), "negative");
    }

    #[test]
    fn unknown_pois_are_refused() {
        let sc = city();
        let n = sc.pois.len();
        let e = check_observation(&sc, PoiId(n as u32), 0, 1.0, None).unwrap_err();
        assert_eq!(
            e,
            ObservationReject::UnknownPoi {
                poi: PoiId(n as u32),
                n_pois: n
            }
        );
        assert_eq!(e.reason(), "unknown_poi");
    }

    #[test]
    fn type_i_pois_are_refused() {
        let sc = city();
        let q = first(&sc, PoiKind::TypeI);
        let e = check_observation(&sc, q, 0, 1.0, None).unwrap_err();
        assert_eq!(e, ObservationReject::NotTypeII { poi: q });
        assert_eq!(e.reason(), "not_type_ii");
    }

    #[test]
    fn steps_beyond_the_horizon_are_refused() {
        let sc = city();
        let q = first(&sc, PoiKind::TypeII);
        let e = check_observation(&sc, q, 40, 1.0, Some(39)).unwrap_err();
        assert_eq!(
            e,
            ObservationReject::BeyondHorizon {
                poi: q,
                step: 40,
                steps: 40
            }
        );
        assert_eq!(e.reason(), "beyond_horizon");
        // Without a history the horizon is counted in 5-slot steps.
        let mut sc = sc;
        sc.pois[q.idx()].observations = None;
        assert!(check_observation(&sc, q, 39, 1.0, Some(38)).is_ok());
        assert!(check_observation(&sc, q, 40, 1.0, Some(39)).is_err());
    }

    #[test]
    fn repeated_steps_are_refused() {
        let sc = city();
        let q = first(&sc, PoiKind::TypeII);
        for step in [4, 3, 0] {
            let e = check_observation(&sc, q, step, 1.0, Some(4)).unwrap_err();
            assert_eq!(
                e,
                ObservationReject::Repeated {
                    poi: q,
                    step,
                    last: 4
                }
            );
            assert_eq!(e.reason(), "repeated");
        }
    }

    #[test]
    fn gaps_are_out_of_order() {
        let sc = city();
        let q = first(&sc, PoiKind::TypeII);
        let e = check_observation(&sc, q, 6, 1.0, Some(4)).unwrap_err();
        assert_eq!(
            e,
            ObservationReject::OutOfOrder {
                poi: q,
                step: 6,
                expected: 5
            }
        );
        assert_eq!(e.reason(), "out_of_order");
        // The first count of a PoI is step 0.
        let e = check_observation(&sc, q, 1, 1.0, None).unwrap_err();
        assert!(matches!(
            e,
            ObservationReject::OutOfOrder { expected: 0, .. }
        ));
    }

    /// The replay reveals each count at the end of its step (take-off for
    /// earlier steps), never before, and a receiver that checks them in
    /// the order sent accepts every one.
    #[test]
    fn the_replay_reveals_each_count_at_the_end_of_its_step() {
        let sc = city();
        let due = replay_schedule(&sc).unwrap();
        let type_ii: Vec<&crate::Poi> = sc
            .pois
            .iter()
            .filter(|p| p.kind == PoiKind::TypeII)
            .collect();
        assert_eq!(due.len(), type_ii.len() * 40);
        let t0 = sc.params.t0;
        assert_eq!(t0, 60);
        let mut last: std::collections::HashMap<PoiId, u32> = Default::default();
        for d in &due {
            assert_eq!(d.slot, ((d.step + 1) * 5).max(t0), "{d:?}");
            let obs = sc.pois[d.poi.idx()].observations.as_ref().unwrap();
            let counts = obs.horizon_counts.as_ref().unwrap();
            assert_eq!(d.count, counts[d.step as usize]);
            check_observation(&sc, d.poi, d.step, d.count, last.get(&d.poi).copied()).unwrap();
            last.insert(d.poi, d.step);
        }
        assert!(due.windows(2).all(|w| w[0].slot <= w[1].slot));
        // Steps 0..=11 end by take-off (slot 60) and are due there; step
        // 12 ends at 65; the last step ends with the horizon.
        assert_eq!(due.iter().filter(|d| d.slot == 60).count(), 12 * 10);
        assert!(due.iter().any(|d| d.slot == 65 && d.step == 12));
        assert_eq!(due.last().map(|d| (d.slot, d.step)), Some((200, 39)));
    }

    #[test]
    fn a_scenario_without_replay_counts_cannot_be_replayed() {
        let mut sc = city();
        let q = first(&sc, PoiKind::TypeII);
        sc.pois[q.idx()]
            .observations
            .as_mut()
            .unwrap()
            .horizon_counts = None;
        assert_eq!(replay_schedule(&sc), Err(ReplayError::NoCounts(q)));
        let s1 = generate(Preset::S1, 1, None).unwrap();
        assert!(matches!(
            replay_schedule(&s1),
            Err(ReplayError::NoCounts(_))
        ));
        let mut none = s1;
        none.pois.retain(|p| p.kind == PoiKind::TypeI);
        assert_eq!(replay_schedule(&none), Err(ReplayError::NoTypeII));
    }
}
