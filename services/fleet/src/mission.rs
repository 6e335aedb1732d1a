//! Mission records and the lock-step in-process driver (SPEC §5): the
//! offline plan, then slot by slot the alerts that appear are decided before
//! the slot runs, accepted ones update the fleet's paths at that slot
//! boundary, and at the end the realised trajectories are scored against
//! ground truth. The slot loop itself is [`Mission`]'s.

use crate::executor::UpdateError;
use crate::machine::{Mission, PlanRevision, ReplanSummary, Replanned};
use fortune_adjust::{AdjusterConfig, DecisionRecord, OnlineMethod};
use fortune_model::evaluate::{TaskOutcome, evaluate};
use fortune_model::plan::Plan;
use fortune_model::validate::validate;
use fortune_model::{Alert, AlertId, Scenario, Target, Task, UavId};
use fortune_plan::opt::{GenStats, Stopping};
use fortune_plan::{Method, PlanOutcome, Problem, ProblemError};
use serde::{Deserialize, Serialize};
use std::time::Instant;
use thiserror::Error;

pub const MISSION_SCHEMA: &str = "fortune-mission";
/// 2: alerts carry their position (`pos`), so a record can be replayed
/// on its map without the alert stream it was run with.
pub const MISSION_VERSION: u32 = 2;

#[derive(Clone, Debug, PartialEq)]
pub struct MissionConfig {
    pub offline: Method,
    pub online: OnlineMethod,
    pub seed: u64,
    pub stop: Stopping,
    pub adjuster: AdjusterConfig,
}

#[derive(Debug, Error)]
pub enum MissionError {
    #[error(transparent)]
    Problem(#[from] ProblemError),
    #[error("alert {alert}: path update refused: {source}")]
    Update {
        alert: AlertId,
        #[source]
        source: UpdateError,
    },
    #[error("alert {alert}: decision for boundary {slot}, but the mission is at boundary {now}")]
    WrongBoundary { alert: AlertId, slot: u32, now: u32 },
    #[error("alert {alert}: decided before")]
    Duplicate { alert: AlertId },
    #[error("alert {alert}: the update names UAV {uav}, which is not in its accepted group")]
    NotInGroup { alert: AlertId, uav: UavId },
    #[error("alert {alert}: accepted for UAV {uav} but no new path for it")]
    MissingPath { alert: AlertId, uav: UavId },
    #[error("this mission instance only executes decisions; it cannot decide alerts")]
    NoDecider,
    #[error("re-plan: {0}")]
    ReplanStart(#[from] fortune_plan::replan::ReplanError),
    #[error("re-plan refused: {0}")]
    Replan(#[source] UpdateError),
    #[error("re-plan made for boundary {slot}, but the mission is at boundary {now}")]
    ReplanBoundary { slot: u32, now: u32 },
    #[error("re-plan is revision {got}, but the mission is at revision {have}")]
    ReplanRevision { got: u64, have: u64 },
    #[error("re-plan at boundary {slot}: {msg}")]
    ReplanInput { slot: u32, msg: String },
    #[error("re-plan has {routes} routes for {uavs} UAVs")]
    ReplanShape { routes: usize, uavs: usize },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MissionMetrics {
    /// OffF2 and OffTCR of the offline plan (before any adjustment).
    pub off_f2: f64,
    pub off_tcr: Option<f64>,
    /// F3TSR: completed / generated Type-III tasks appearing at t0.
    pub f3tsr: Option<f64>,
    /// PrcNR: realised `R_net` of the whole mission.
    pub prc_nr: f64,
    pub r_plus: f64,
    pub r_minus: f64,
    /// Validator violations of the realised trajectories.
    pub violations: usize,
    pub alerts: usize,
    pub accepted: usize,
    pub completed_type_iii: usize,
    pub completed_type_i_ii: usize,
    pub tasks_type_i_ii: usize,
    pub energy_j: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OfflineSummary {
    pub method: String,
    pub fitness: f64,
    pub decoder_calls: u64,
    pub generations: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlertRecord {
    #[serde(flatten)]
    pub decision: DecisionRecord,
    pub start: u32,
    pub end: u32,
    pub data_mbit: f64,
    pub reward: f64,
    /// Where it is: `[x, y, h]` (h: lowest sensing altitude), metres.
    /// Absent in version-1 records and for alerts with a coordinate that
    /// is not finite (rejected as malformed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pos: Option<[f64; 3]>,
    /// Whether the realised mission completed it.
    pub completed: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DecisionTiming {
    pub alert: u32,
    pub accepted: bool,
    pub compute_us: f64,
}

/// Wall-clock figures: kept apart so that two runs of one seed compare equal
/// without them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timings {
    pub offline_plan_s: f64,
    pub mission_s: f64,
    pub decisions: Vec<DecisionTiming>,
    /// Wall-clock seconds of each re-plan (forecast and planning), in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub replans_s: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MissionRecord {
    pub schema: String,
    pub version: u32,
    pub scenario: String,
    pub offline_method: String,
    pub online_method: String,
    pub seed: u64,
    pub metrics: MissionMetrics,
    pub offline: OfflineSummary,
    pub alerts: Vec<AlertRecord>,
    pub tasks: Vec<TaskOutcome>,
    /// Every UAV's trajectory as flown.
    pub realised: Plan,
    /// Re-plans adopted during the mission (closed loop), in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub replans: Vec<ReplanSummary>,
    pub timings: Timings,
}

impl MissionRecord {
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a mission record serializes");
        s.push('\n');
        s
    }

    pub(crate) fn with_replans(mut self, replans: Vec<ReplanSummary>) -> Self {
        self.replans = replans;
        self
    }

    /// The record without its timings section, for comparing runs.
    pub fn without_timings(&self) -> Self {
        Self {
            timings: Timings::default(),
            ..self.clone()
        }
    }
}

/// Run a whole mission on `sc` (its alerts are the ground truth of Type III)
/// planning offline on `tasks` (true or forecast windows).
pub fn run_mission(
    sc: &Scenario,
    tasks: Vec<Task>,
    cfg: &MissionConfig,
    on_generation: &mut dyn FnMut(&GenStats),
) -> Result<MissionRecord, MissionError> {
    let pb = Problem::new(sc, tasks)?;
    let off = fortune_plan::run(&pb, cfg.offline, cfg.seed, &cfg.stop, on_generation);
    run_mission_from(sc, &pb, &off, cfg)
}

/// Run a mission from an offline plan already made on `pb` (e.g. shared by
/// several online methods); `cfg.offline` and `cfg.stop` only label it. The
/// in-process driver of [`Mission`]: every alert is decided at its due
/// boundary, in the online method's order.
pub fn run_mission_from(
    sc: &Scenario,
    pb: &Problem,
    off: &PlanOutcome,
    cfg: &MissionConfig,
) -> Result<MissionRecord, MissionError> {
    drive(sc, pb, off, cfg, None)
}

/// Whether a closed-loop mission re-plans every `every` slots at boundary
/// `b`: the one rule of every driver (in-process and the services). Not at
/// take-off, which plans anyway, and not once nothing can be flown any more.
pub fn replan_due(sc: &Scenario, every: u32, b: u32) -> bool {
    let p = &sc.params;
    every > 0 && b > p.t0 && b.is_multiple_of(every) && b + 1 < p.slots
}

/// Whether a closed-loop mission whose re-plans land `lag` slots after
/// they are due ([`replan_due`]) adopts one at boundary `b`: the re-plan
/// made on what was known at `b − lag`. Lock-step missions wait for their
/// re-plan (lag 0). In real time the counts of the step ending at `d` are
/// known only at `d` and UAVs cannot hover while the planner works, so the
/// fleet flies slot `d` on the current plan and the re-plan, made from the
/// fleet as it will be at `d + 1`, takes effect there (lag 1).
pub fn replan_lands(sc: &Scenario, every: u32, lag: u32, b: u32) -> bool {
    b >= lag && replan_due(sc, every, b - lag) && b + 1 < sc.params.slots
}

/// The optimizer seed of the re-plan at boundary `b` of a mission seeded
/// `seed` (its own stream, independent of the take-off optimizer's).
pub fn replan_seed(seed: u64, b: u32) -> u64 {
    fortune_model::seed::derive_at(seed, fortune_model::seed::Stream::Replan, u64::from(b))
}

/// Re-plans a running mission (the closed loop). Asked at every boundary
/// before its alerts are decided; what it returns is adopted there.
pub trait Replanner {
    fn replan(&mut self, mission: &Mission<'_>) -> Result<Option<Replanned>, MissionError>;
}

/// [`run_mission_from`] with a re-planner: at each boundary the re-plan it
/// makes (if any) is adopted first, then the alerts due are decided on the
/// new routes.
pub fn run_closed_loop(
    sc: &Scenario,
    pb: &Problem,
    off: &PlanOutcome,
    cfg: &MissionConfig,
    replanner: &mut dyn Replanner,
) -> Result<MissionRecord, MissionError> {
    drive(sc, pb, off, cfg, Some(replanner))
}

fn drive(
    sc: &Scenario,
    pb: &Problem,
    off: &PlanOutcome,
    cfg: &MissionConfig,
    mut replanner: Option<&mut dyn Replanner>,
) -> Result<MissionRecord, MissionError> {
    let revision = PlanRevision::from_outcome(pb, off, 1);
    let labels = RecordLabels {
        offline: cfg.offline.to_string(),
        online: cfg.online.to_string(),
        seed: cfg.seed,
    };
    let mut mission = Mission::with_decider(
        sc,
        pb,
        revision,
        labels,
        cfg.online,
        cfg.adjuster.clone(),
        cfg.seed,
    );
    let mut timings = Vec::new();
    let mut replans_s = Vec::new();
    let t_mission = Instant::now();
    while !mission.is_over() {
        if let Some(rp) = replanner.as_deref_mut() {
            let clock = Instant::now();
            if let Some(r) = rp.replan(&mission)? {
                mission.adopt(&r)?;
                replans_s.push(clock.elapsed().as_secs_f64());
            }
        }
        for a in mission.due_in_order(&sc.alerts) {
            let clock = Instant::now();
            let d = mission.decide(&a)?;
            timings.push(DecisionTiming {
                alert: a.id.0,
                accepted: d.record.accepted(),
                compute_us: clock.elapsed().as_secs_f64() * 1e6,
            });
        }
        mission.advance();
    }
    Ok(mission.finish(
        sc,
        Timings {
            offline_plan_s: off.runtime.as_secs_f64(),
            mission_s: t_mission.elapsed().as_secs_f64(),
            decisions: timings,
            replans_s,
        },
    ))
}

/// Method names and seed of a mission.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordLabels {
    pub offline: String,
    pub online: String,
    pub seed: u64,
}

/// Score a finished mission: the offline plan against `sc` (whose alerts
/// are the Type-III ground truth), the realised trajectories, and every
/// decision (in the order taken) with its alert. Shared by the in-process
/// driver and the fleet service, so both write the same record.
pub fn finish_record(
    sc: &Scenario,
    labels: &RecordLabels,
    offline_plan: &Plan,
    offline: OfflineSummary,
    decided: Vec<(DecisionRecord, Alert)>,
    realised: Plan,
    timings: Timings,
) -> MissionRecord {
    let off_eval = evaluate(sc, offline_plan);
    let ev = evaluate(sc, &realised);
    let violations = validate(sc, &realised).len();
    let completed = |id: fortune_model::AlertId| {
        ev.tasks
            .iter()
            .any(|o| o.target == Target::Alert(id) && o.completed)
    };
    let alerts: Vec<AlertRecord> = decided
        .into_iter()
        .map(|(d, a)| AlertRecord {
            completed: completed(a.id),
            decision: d,
            start: a.start,
            end: a.end,
            data_mbit: a.data_mbit,
            reward: a.reward,
            // A malformed alert's NaN would be written as null, which no
            // reader of an f64 accepts: such an alert has no position.
            pos: [a.x, a.y, a.h]
                .iter()
                .all(|v| v.is_finite())
                .then_some([a.x, a.y, a.h]),
        })
        .collect();
    let accepted = alerts.iter().filter(|a| a.decision.accepted()).count();
    MissionRecord {
        schema: MISSION_SCHEMA.into(),
        version: MISSION_VERSION,
        scenario: sc.name.clone(),
        offline_method: labels.offline.clone(),
        online_method: labels.online.clone(),
        seed: labels.seed,
        metrics: MissionMetrics {
            off_f2: off_eval.off_f2,
            off_tcr: off_eval.off_tcr,
            f3tsr: ev.f3tsr,
            prc_nr: ev.r_net,
            r_plus: ev.r_plus,
            r_minus: ev.r_minus,
            violations,
            alerts: alerts.len(),
            accepted,
            completed_type_iii: ev.completed_type_iii,
            completed_type_i_ii: ev.completed_type_i_ii,
            tasks_type_i_ii: ev.tasks_type_i_ii,
            energy_j: ev.energy_j,
        },
        offline,
        alerts,
        tasks: ev.tasks,
        realised,
        replans: Vec::new(),
        timings,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fortune_model::presets::{Preset, generate};

    /// A re-plan lands `lag` slots after each due boundary and never at or
    /// past the last boundary that can still be flown.
    #[test]
    fn replans_land_lag_slots_after_they_are_due() {
        let sc = generate(Preset::S1, 1, None).unwrap();
        let (t0, slots) = (sc.params.t0, sc.params.slots);
        let due: Vec<u32> = (0..slots).filter(|&b| replan_due(&sc, 5, b)).collect();
        assert!(due.len() > 3 && due.iter().all(|&b| b > t0 && b % 5 == 0));
        let at = |lag| -> Vec<u32> {
            (0..slots)
                .filter(|&b| replan_lands(&sc, 5, lag, b))
                .collect()
        };
        assert_eq!(at(0), due);
        let lag1 = at(1);
        let want: Vec<u32> = due
            .iter()
            .map(|b| b + 1)
            .filter(|b| b + 1 < slots)
            .collect();
        assert_eq!(lag1, want);
        assert!((0..slots).all(|b| !replan_lands(&sc, 0, 1, b)));
    }
}
