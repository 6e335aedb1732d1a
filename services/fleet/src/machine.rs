//! The mission as one sans-IO state machine: every driver (the in-process
//! [`run_mission`](crate::mission::run_mission), the fleet service and the
//! adjuster service) advances the same [`Mission`] through the same
//! transitions, so the slot loop and its rules exist once.
//!
//! A mission is at a slot boundary `b` ([`Mission::slot`]). At `b` alerts are
//! decided ([`Mission::decide`], where this instance holds the online
//! adjuster) or decisions taken elsewhere are applied
//! ([`Mission::apply`]); [`Mission::advance`] then flies slot `b` and moves
//! to `b + 1`. Path updates only change what is flown from `b` on: the past
//! is never rewritten. Every transition is deterministic, takes validated
//! inputs and does no I/O; the state is serializable
//! ([`Mission::snapshot`]) so that a process can be rebuilt from it or from
//! the journal of its inputs.

use crate::executor::Fleet;
use crate::mission::{
    MissionError, MissionRecord, OfflineSummary, RecordLabels, Timings, finish_record,
};
use fortune_adjust::{Adjuster, AdjusterConfig, Decision, DecisionRecord, Lookahead, OnlineMethod};
use fortune_model::Task;
use fortune_model::plan::{Plan, Segment};
use fortune_model::state::FleetState;
use fortune_model::{Alert, AlertId, Scenario, UavId};
use fortune_plan::opt::Stopping;
use fortune_plan::replan::{self, Kept};
use fortune_plan::route::{LegSource, Route};
use fortune_plan::{Context, Method, PlanOutcome, Problem, Realisations};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A plan as a mission adopts it: every UAV's route (its visits — the
/// state Module C edits) and the segments those routes fly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanRevision {
    pub revision: u64,
    /// One route per UAV, indexed by UAV.
    pub routes: Vec<Route>,
    pub plan: Plan,
    pub summary: OfflineSummary,
}

impl PlanRevision {
    /// The revision of a planning run on `pb`.
    pub fn from_outcome(pb: &Problem, off: &PlanOutcome, revision: u64) -> Self {
        Self {
            revision,
            routes: Route::from_decoded(pb, &off.decoded),
            plan: off.plan.clone(),
            summary: OfflineSummary {
                method: off.method.to_string(),
                fitness: off.fitness,
                decoder_calls: off.decoder_calls,
                generations: off.generations,
            },
        }
    }
}

/// A UAV's new route and the segments it flies, effective from the
/// decision's boundary on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathUpdate {
    pub uav: UavId,
    pub route: Route,
    pub segments: Vec<Segment>,
}

/// A decision and what it changes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decided {
    pub record: DecisionRecord,
    /// One per UAV of an accepted group; empty otherwise.
    pub updates: Vec<PathUpdate>,
    /// The alert was decided before: this is that decision again and
    /// nothing changed now (decisions are idempotent by alert id).
    pub repeat: bool,
}

/// A re-plan of the part not yet flown ([`Mission::replan`]), to adopt at
/// the boundary it was made for ([`Mission::adopt`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Replanned {
    /// The boundary it starts from.
    pub slot: u32,
    pub revision: u64,
    /// One route per UAV, and the segments each flies (flown part
    /// included, unchanged).
    pub routes: Vec<Route>,
    pub segments: Vec<Vec<Segment>>,
    /// The offline tasks the routes' visits refer to.
    pub tasks: Vec<Task>,
    pub summary: ReplanSummary,
}

/// What a re-plan cost and found (deterministic figures only).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplanSummary {
    pub slot: u32,
    pub decoder_calls: u64,
    /// Credit evaluations on window realisations (0 on point windows).
    pub evaluations: u64,
    /// The decoder's fitness of the new part (expected over the
    /// realisations when planned on them).
    pub fitness: f64,
    /// UAVs whose route changed.
    pub changed: Vec<UavId>,
}

/// Everything a mission is, as data: enough to resume an executing
/// instance ([`Mission::restore`]) or to inspect one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MissionSnapshot {
    pub slot: u32,
    pub revision: u64,
    pub labels: RecordLabels,
    pub offline_plan: Plan,
    pub offline: OfflineSummary,
    pub routes: Vec<Route>,
    /// Every UAV's segments, flown and still to fly.
    pub segments: Vec<Vec<Segment>>,
    /// Decisions in the order they were taken, with their alerts; `flown`
    /// is false for a decision that came too late to change the paths.
    pub decisions: Vec<LoggedDecision>,
    /// Re-plans adopted, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub replans: Vec<ReplanSummary>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoggedDecision {
    pub record: DecisionRecord,
    pub alert: Alert,
    pub flown: bool,
}

/// The state of one mission (see the module docs).
pub struct Mission<'a> {
    sc: &'a Scenario,
    labels: RecordLabels,
    revision: u64,
    offline_plan: Plan,
    offline: OfflineSummary,
    fleet: Fleet<'a>,
    routes: Vec<Route>,
    /// Module C, where this instance decides (in-process, adjuster service).
    decider: Option<(OnlineMethod, Adjuster<'a>)>,
    decisions: Vec<LoggedDecision>,
    /// Index into `decisions` by alert: decisions are idempotent by id.
    decided: HashMap<AlertId, usize>,
    /// Re-plans adopted, in order.
    replans: Vec<ReplanSummary>,
}

/// A decision `adj` just took on `alert`, with the routes and paths of its
/// group as `adj` has them now.
fn decided_by(
    adj: &Adjuster,
    alert: &Alert,
    record: DecisionRecord,
) -> Result<Decided, MissionError> {
    let mut updates = Vec::new();
    if let Decision::Accepted { group, .. } = &record.decision {
        for &uav in group {
            let route = adj.route(uav).cloned().ok_or(MissionError::MissingPath {
                alert: alert.id,
                uav,
            })?;
            updates.push(PathUpdate {
                uav,
                route,
                segments: adj.segments_of(uav),
            });
        }
    }
    Ok(Decided {
        record,
        updates,
        repeat: false,
    })
}

/// Apply a decision to the fleet and log it ([`Mission::commit`], on the
/// fields it changes).
fn commit_to(
    fleet: &mut Fleet<'_>,
    routes: &mut [Route],
    decided: &mut HashMap<AlertId, usize>,
    decisions: &mut Vec<LoggedDecision>,
    alert: &Alert,
    d: &Decided,
) -> Result<(), MissionError> {
    let now = fleet.slot();
    for u in &d.updates {
        fleet
            .apply_update(u.uav, now, u.segments.clone())
            .map_err(|source| MissionError::Update {
                alert: alert.id,
                source,
            })?;
        if let Some(r) = routes.get_mut(u.uav.idx()) {
            *r = u.route.clone();
        }
    }
    decided.insert(alert.id, decisions.len());
    decisions.push(LoggedDecision {
        record: d.record.clone(),
        alert: alert.clone(),
        flown: true,
    });
    Ok(())
}

impl<'a> Mission<'a> {
    /// An instance that executes decisions taken elsewhere (the fleet
    /// service's).
    pub fn executor(sc: &'a Scenario, revision: PlanRevision, labels: RecordLabels) -> Self {
        Self {
            sc,
            labels,
            revision: revision.revision,
            fleet: Fleet::new(sc, &revision.plan),
            offline_plan: revision.plan,
            offline: revision.summary,
            routes: revision.routes,
            decider: None,
            decisions: Vec::new(),
            decided: HashMap::new(),
            replans: Vec::new(),
        }
    }

    /// An instance that decides alerts itself with `online` on `pb` (the
    /// problem the revision was planned on).
    pub fn with_decider(
        sc: &'a Scenario,
        pb: &'a Problem,
        revision: PlanRevision,
        labels: RecordLabels,
        online: OnlineMethod,
        config: AdjusterConfig,
        seed: u64,
    ) -> Self {
        let adj = Adjuster::new(pb, revision.routes.clone(), online, config, seed);
        let mut m = Self::executor(sc, revision, labels);
        m.decider = Some((online, adj));
        m
    }

    /// Resume an executing instance from its snapshot.
    pub fn restore(sc: &'a Scenario, s: MissionSnapshot) -> Self {
        Self {
            sc,
            decided: (s.decisions.iter().enumerate())
                .map(|(i, d)| (d.alert.id, i))
                .collect(),
            labels: s.labels,
            revision: s.revision,
            fleet: Fleet::from_segments(sc, s.segments, s.slot),
            offline_plan: s.offline_plan,
            offline: s.offline,
            routes: s.routes,
            decider: None,
            decisions: s.decisions,
            replans: s.replans,
        }
    }

    pub fn snapshot(&self) -> MissionSnapshot {
        MissionSnapshot {
            slot: self.slot(),
            revision: self.revision,
            labels: self.labels.clone(),
            offline_plan: self.offline_plan.clone(),
            offline: self.offline.clone(),
            routes: self.routes.clone(),
            segments: self.fleet.segments().to_vec(),
            decisions: self.decisions.clone(),
            replans: self.replans.clone(),
        }
    }

    /// The boundary the mission is at: decisions taken now change what is
    /// flown from this slot on.
    pub fn slot(&self) -> u32 {
        self.fleet.slot()
    }

    pub fn is_over(&self) -> bool {
        self.slot() >= self.sc.params.slots
    }

    pub fn revision(&self) -> u64 {
        self.revision
    }

    pub fn routes(&self) -> &[Route] {
        &self.routes
    }

    /// Decisions so far, in the order taken.
    pub fn decisions(&self) -> &[LoggedDecision] {
        &self.decisions
    }

    /// The decision taken on `alert`, if any.
    pub fn decided(&self, alert: AlertId) -> Option<&DecisionRecord> {
        self.decided.get(&alert).map(|&i| &self.decisions[i].record)
    }

    /// The fleet at the current boundary.
    pub fn state(&self) -> FleetState {
        self.fleet.state(self.slot())
    }

    /// The alerts of `alerts` due at the current boundary, in the order the
    /// online method decides them.
    pub fn due_in_order(&self, alerts: &[Alert]) -> Vec<Alert> {
        let t0 = self.sc.params.t0;
        let mut due: Vec<Alert> = alerts
            .iter()
            .filter(|a| a.due_slot(t0) == self.slot())
            .cloned()
            .collect();
        self.decision_order(&mut due);
        due
    }

    /// Put alerts decided at one boundary in the online method's order (id
    /// order on an executing instance, which never chooses the order).
    pub fn decision_order(&self, alerts: &mut [Alert]) {
        match &self.decider {
            Some((online, _)) => online.decision_order(alerts),
            None => alerts.sort_by_key(|a| a.id),
        }
    }

    /// The legs and bounds the decisions of `alerts` (in decision order) at
    /// the current boundary will likely ask for, to compute on another
    /// thread while they are decided ([`Adjuster::prefetch`]); `None` on an
    /// executing instance.
    pub fn prefetch(&mut self, alerts: &[Alert]) -> Option<fortune_adjust::Prefetch> {
        let slot = self.slot();
        let (_, adj) = self.decider.as_mut()?;
        Some(adj.prefetch(alerts, slot))
    }

    /// End the running prefetch ([`Adjuster::end_prefetch`]).
    pub fn end_prefetch(&mut self) -> Option<fortune_adjust::PrefetchStats> {
        self.decider.as_mut()?.1.end_prefetch()
    }

    /// Decide `alert` at the current boundary and apply the outcome.
    pub fn decide(&mut self, alert: &Alert) -> Result<Decided, MissionError> {
        let slot = self.slot();
        let (_, adj) = self.decider.as_mut().ok_or(MissionError::NoDecider)?;
        if let Some(rec) = adj.decided(alert.id) {
            return Ok(Decided {
                record: rec.clone(),
                updates: Vec::new(),
                repeat: true,
            });
        }
        let record = adj.decide(alert, slot);
        self.apply_decided(alert, record)
    }

    /// Decide `alerts` at the current boundary in their order, on this
    /// thread and a thread of `pool` ([`Lookahead::decide_backlog`]), and
    /// apply the outcomes: the same as `decide` on each in turn. Each one
    /// is handed to `emit` once applied, in order; when `emit` returns
    /// `false` no further alert is taken (those being decided are still
    /// handed out). Returns how many were decided, a prefix of `alerts`.
    /// `look` must be used with this mission's adjuster only.
    pub fn decide_backlog(
        &mut self,
        alerts: &[Alert],
        look: &mut Lookahead<'a>,
        pool: &rayon::ThreadPool,
        emit: &mut dyn FnMut(&Alert, &Decided) -> bool,
    ) -> Result<usize, MissionError> {
        // Repeats are answered from the records, not applied again.
        let (_, adj) = self.decider.as_ref().ok_or(MissionError::NoDecider)?;
        if alerts.iter().any(|a| adj.decided(a.id).is_some()) {
            for (k, a) in alerts.iter().enumerate() {
                let d = self.decide(a)?;
                if !emit(a, &d) {
                    return Ok(k + 1);
                }
            }
            return Ok(alerts.len());
        }
        let Mission {
            decider,
            fleet,
            routes,
            decided,
            decisions,
            ..
        } = self;
        let (_, adj) = decider.as_mut().ok_or(MissionError::NoDecider)?;
        let now = fleet.slot();
        let mut failed = None;
        let n = look.decide_backlog(adj, alerts, now, pool, &mut |adj, i, record| {
            let alert = &alerts[i];
            let d = decided_by(adj, alert, record).and_then(|d| {
                commit_to(fleet, routes, decided, decisions, alert, &d)?;
                Ok(d)
            });
            match d {
                Ok(d) => failed.is_none() && emit(alert, &d),
                Err(e) => {
                    failed.get_or_insert(e);
                    false
                }
            }
        });
        match failed {
            Some(e) => Err(e),
            None => Ok(n),
        }
    }

    /// Bring `look`'s replica in step with this instance's adjuster now
    /// ([`Lookahead::prepare`]), while nothing waits.
    pub fn prepare_lookahead(&mut self, look: &mut Lookahead<'a>) {
        if let Some((_, adj)) = self.decider.as_mut() {
            look.prepare(adj);
        }
    }

    /// A new decision of this instance's adjuster, applied.
    fn apply_decided(
        &mut self,
        alert: &Alert,
        record: DecisionRecord,
    ) -> Result<Decided, MissionError> {
        let (_, adj) = self.decider.as_ref().ok_or(MissionError::NoDecider)?;
        let d = decided_by(adj, alert, record)?;
        self.commit(alert, &d)?;
        Ok(d)
    }

    /// The current routes and paths of the UAVs of an accepted decision
    /// (what a re-sent decision carries); empty on an executing instance.
    pub fn path_updates(&self, record: &DecisionRecord) -> Vec<PathUpdate> {
        let (Some((_, adj)), Decision::Accepted { group, .. }) = (&self.decider, &record.decision)
        else {
            return Vec::new();
        };
        group
            .iter()
            .filter_map(|&uav| {
                Some(PathUpdate {
                    uav,
                    route: adj.route(uav)?.clone(),
                    segments: adj.segments_of(uav),
                })
            })
            .collect()
    }

    /// Apply a decision taken elsewhere for `alert` at the current boundary.
    /// Refused, with nothing changed, if it is for another boundary, repeats
    /// a decided alert, or its paths do not match its group or would
    /// rewrite the past.
    pub fn apply(&mut self, alert: &Alert, d: &Decided) -> Result<(), MissionError> {
        let now = self.slot();
        if d.record.slot != now {
            return Err(MissionError::WrongBoundary {
                alert: alert.id,
                slot: d.record.slot,
                now,
            });
        }
        if self.decided.contains_key(&alert.id) || d.record.alert != alert.id {
            return Err(MissionError::Duplicate { alert: alert.id });
        }
        let group: &[UavId] = match &d.record.decision {
            Decision::Accepted { group, .. } => group,
            Decision::Rejected { .. } => &[],
        };
        if let Some(u) = d.updates.iter().find(|u| !group.contains(&u.uav)) {
            return Err(MissionError::NotInGroup {
                alert: alert.id,
                uav: u.uav,
            });
        }
        if let Some(&uav) = group
            .iter()
            .find(|g| !d.updates.iter().any(|u| u.uav == **g))
        {
            return Err(MissionError::MissingPath {
                alert: alert.id,
                uav,
            });
        }
        for u in &d.updates {
            self.fleet
                .check_update(u.uav, now, &u.segments)
                .map_err(|source| MissionError::Update {
                    alert: alert.id,
                    source,
                })?;
        }
        self.commit(alert, d)
    }

    /// Log a decision that arrived after its boundary was flown: it is
    /// part of what happened (its sender acted on it) but changes no path.
    pub fn record_late(&mut self, alert: &Alert, record: DecisionRecord) {
        if !self.decided.contains_key(&alert.id) {
            self.decided.insert(alert.id, self.decisions.len());
            self.decisions.push(LoggedDecision {
                record,
                alert: alert.clone(),
                flown: false,
            });
        }
    }

    fn commit(&mut self, alert: &Alert, d: &Decided) -> Result<(), MissionError> {
        commit_to(
            &mut self.fleet,
            &mut self.routes,
            &mut self.decided,
            &mut self.decisions,
            alert,
            d,
        )
    }

    /// Re-plan what is not yet flown at the current boundary (SPEC §7): the
    /// kept visits of [`replan::Kept`], the rest decoded anew by `method`
    /// on `planned` (the offline tasks on the new windows), from the fleet
    /// as it is, on the expected reward over `realisations` when given.
    /// `base` must be the problem the mission's routes were planned on,
    /// built with [`Problem::for_replanning`]. Changes nothing: adopt the
    /// result with [`Mission::adopt`].
    #[allow(clippy::too_many_arguments)]
    pub fn replan(
        &self,
        base: &Problem,
        planned: Vec<Task>,
        realisations: Option<&Realisations>,
        method: Method,
        seed: u64,
        stop: &Stopping,
    ) -> Result<(Replanned, PlanOutcome), MissionError> {
        let b = self.slot();
        let mut kept = Kept::at(&self.routes, b);
        // Tasks for every current visit, so that the current routes stay
        // expressible on the new problem if the re-plan is not adopted.
        let whole = Kept::whole(&self.routes, b);
        let (tasks, n_planned) = replan::tasks_for(self.sc, planned, &self.routes, &whole);
        let (tasks, _) = replan::tasks_for(self.sc, tasks, &self.routes, &kept);
        let pb = base.with_tasks(tasks)?;
        // Kept visits may include flown alert visits: price and fly them
        // with the adjuster's legs to alerts.
        let view = self.decider.as_ref().map(|(_, adj)| adj.legs());
        let legs: &dyn LegSource = match &view {
            Some(v) => v,
            None => &pb,
        };
        let (start, fixed) = replan::start(&pb, legs, &self.routes, &mut kept, n_planned)?;
        let warm = replan::warm_priority(&pb.tasks, n_planned, &self.routes, &kept);
        let ctx = Context {
            start: Some(&start),
            realisations,
            fixed: &fixed,
            warm: Some(&warm),
        };
        let out = fortune_plan::run_in(&pb, method, seed, stop, ctx, &mut |_| {});
        let mut routes = replan::merge(&pb, &self.routes, &kept, &out.decoded)?;
        // Keep the current plan unless the re-plan is worth more on the
        // same windows (module docs of `replan::value`).
        let point;
        let scoring = match realisations {
            Some(r) => r,
            None => {
                point = Realisations::new(self.sc, &[replan::windows_of(&pb.tasks[..n_planned])]);
                &point
            }
        };
        let current = replan::merge_whole(&pb, &self.routes)?;
        let improves = match (
            replan::value(&pb, legs, &routes, &kept, scoring),
            replan::value(&pb, legs, &current, &kept, scoring),
        ) {
            (Some(new), Some(old)) => new > old + 1e-9,
            _ => true,
        };
        if !improves {
            routes = current;
            kept = whole;
        }
        let current = self.fleet.segments();
        let segments: Vec<Vec<Segment>> = (routes.iter().zip(&kept.keep))
            .map(|(r, k)| match k {
                None => current[r.uav].clone(),
                Some(_) => r.segments(legs),
            })
            .collect();
        let changed = (0..routes.len())
            .filter(|&m| segments[m] != current[m])
            .map(|m| UavId(m as u32))
            .collect();
        Ok((
            Replanned {
                slot: b,
                revision: self.revision + 1,
                summary: ReplanSummary {
                    slot: b,
                    decoder_calls: out.decoder_calls,
                    evaluations: out.evaluations,
                    fitness: out.expected.unwrap_or(out.fitness),
                    changed,
                },
                routes,
                segments,
                tasks: pb.tasks,
            },
            out,
        ))
    }

    /// Adopt a re-plan at the boundary it was made for. Refused, with
    /// nothing changed, at another boundary, for another revision, or if
    /// any UAV's new segments differ from what it has flown.
    pub fn adopt(&mut self, r: &Replanned) -> Result<(), MissionError> {
        let now = self.slot();
        if r.slot != now {
            return Err(MissionError::ReplanBoundary { slot: r.slot, now });
        }
        if r.revision != self.revision + 1 {
            return Err(MissionError::ReplanRevision {
                got: r.revision,
                have: self.revision,
            });
        }
        let n = self.routes.len();
        if r.routes.len() != n || r.segments.len() != n {
            return Err(MissionError::ReplanShape {
                routes: r.routes.len(),
                uavs: n,
            });
        }
        for (m, segs) in r.segments.iter().enumerate() {
            self.fleet
                .check_update(UavId(m as u32), now, segs)
                .map_err(MissionError::Replan)?;
        }
        for (m, segs) in r.segments.iter().enumerate() {
            self.fleet
                .apply_update(UavId(m as u32), now, segs.clone())
                .map_err(MissionError::Replan)?;
        }
        self.routes = r.routes.clone();
        if let Some((_, adj)) = self.decider.as_mut() {
            adj.adopt(r.routes.clone(), r.tasks.clone());
        }
        self.revision = r.revision;
        self.replans.push(r.summary.clone());
        Ok(())
    }

    /// Fly the current slot; returns the fleet at the next boundary.
    pub fn advance(&mut self) -> FleetState {
        self.fleet.advance()
    }

    /// Score the mission against `truth` (the scenario whose alerts are the
    /// Type-III ground truth).
    pub fn finish(&self, truth: &Scenario, timings: Timings) -> MissionRecord {
        let realised = self.fleet.realised(
            &format!("{}+{}", self.labels.offline, self.labels.online),
            Some(self.labels.seed),
        );
        let decided = self
            .decisions
            .iter()
            .map(|d| (d.record.clone(), d.alert.clone()))
            .collect();
        finish_record(
            truth,
            &self.labels,
            &self.offline_plan,
            self.offline.clone(),
            decided,
            realised,
            timings,
        )
        .with_replans(self.replans.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::{MissionConfig, run_mission};
    use fortune_model::presets::{Preset, generate};
    use fortune_plan::Method;

    struct Setup {
        sc: Scenario,
        pb: Problem,
        off: PlanOutcome,
    }

    fn setup(seed: u64) -> Setup {
        let sc = generate(Preset::S1, seed, None).unwrap();
        let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
        let off = fortune_plan::run(&pb, Method::Disg, seed, &Default::default(), &mut |_| {});
        Setup { sc, pb, off }
    }

    fn labels(seed: u64) -> RecordLabels {
        RecordLabels {
            offline: "disg".into(),
            online: "greedy".into(),
            seed,
        }
    }

    fn decider<'a>(s: &'a Setup, seed: u64) -> Mission<'a> {
        Mission::with_decider(
            &s.sc,
            &s.pb,
            PlanRevision::from_outcome(&s.pb, &s.off, 1),
            labels(seed),
            OnlineMethod::Greedy,
            AdjusterConfig::default(),
            seed,
        )
    }

    fn executor(s: &Setup) -> Mission<'_> {
        Mission::executor(
            &s.sc,
            PlanRevision::from_outcome(&s.pb, &s.off, 1),
            labels(2),
        )
    }

    /// The fleet's instance, fed the decider's outputs, ends in the same
    /// state and writes the same record as the decider and as
    /// `run_mission`: one state machine, two roles.
    #[test]
    fn an_executor_fed_the_deciders_outputs_is_its_replica() {
        let s = setup(2);
        let mut dec = decider(&s, 2);
        let mut exe = executor(&s);
        let mut accepted = 0;
        while !dec.is_over() {
            for a in dec.due_in_order(&s.sc.alerts) {
                let d = dec.decide(&a).unwrap();
                accepted += d.record.accepted() as usize;
                exe.apply(&a, &d).unwrap();
                for u in &d.updates {
                    assert_eq!(exe.routes()[u.uav.idx()], u.route, "route not adopted");
                    assert_eq!(dec.routes()[u.uav.idx()], u.route, "route not adopted");
                }
            }
            assert_eq!(exe.state(), dec.state());
            dec.advance();
            exe.advance();
        }
        assert!(accepted > 0, "the test needs accepted alerts");
        let initial = Route::from_decoded(&s.pb, &s.off.decoded);
        assert_ne!(
            exe.routes(),
            &initial[..],
            "accepted alerts changed no route"
        );
        assert_eq!(exe.snapshot(), dec.snapshot());
        let cfg = MissionConfig {
            offline: Method::Disg,
            online: OnlineMethod::Greedy,
            seed: 2,
            stop: Default::default(),
            adjuster: AdjusterConfig::default(),
        };
        let reference = run_mission(&s.sc, s.sc.offline_tasks(), &cfg, &mut |_| {}).unwrap();
        let rec = exe.finish(&s.sc, Timings::default());
        assert_eq!(rec.without_timings(), reference.without_timings());
    }

    /// A backlog decided on two threads (each boundary's alerts, with the
    /// preset's and more drawn on top, the driver stopping after two and
    /// asking again) ends in the same state and snapshot as one decision
    /// after the other, each handed out once, applied, in order; an
    /// executor fed its outputs follows (same routes and decision log).
    #[test]
    fn a_backlog_on_two_threads_decides_as_one_after_the_other() {
        let s = setup(3);
        let mut alerts = s.sc.alerts.clone();
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
        for i in 0..80 {
            let at = s.sc.params.t0 + (i % 20) * 4;
            alerts.push(fortune_model::alerts::random_alert(
                &mut rng,
                &s.sc,
                AlertId(900_000 + i),
                at,
            ));
        }
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let mut look = Lookahead::new().patient();
        let (mut one, mut two) = (decider(&s, 3), decider(&s, 3));
        let mut exe = executor(&s);
        let mut accepted = 0;
        while !two.is_over() {
            let due = two.due_in_order(&alerts);
            let mut done = 0;
            while done < due.len() {
                let mut handed = Vec::new();
                let n = two
                    .decide_backlog(&due[done..], &mut look, &pool, &mut |a, d| {
                        handed.push((a.id, d.clone()));
                        handed.len() < 2
                    })
                    .unwrap();
                assert_eq!(n, handed.len());
                for (k, (id, d)) in handed.into_iter().enumerate() {
                    let a = &due[done + k];
                    assert_eq!(id, a.id, "in order");
                    assert_eq!(one.decide(a).unwrap(), d);
                    exe.apply(a, &d).unwrap();
                    accepted += d.record.accepted() as usize;
                }
                done += n;
            }
            assert_eq!(two.state(), one.state());
            assert_eq!(exe.state(), two.state());
            one.advance();
            two.advance();
            exe.advance();
        }
        assert!(
            accepted > 0 && look.stats.by_replica > 0,
            "{accepted} {:?}",
            look.stats
        );
        assert_eq!(two.snapshot(), one.snapshot());
        assert_eq!(exe.routes(), two.routes());
        assert_eq!(exe.decisions(), two.decisions());
    }

    /// A snapshot taken mid-mission, serialized and restored, carries on to
    /// the same end as the uninterrupted instance.
    #[test]
    fn a_restored_snapshot_resumes_the_mission() {
        let s = setup(2);
        let mut dec = decider(&s, 2);
        let mut outputs: Vec<(Alert, Decided)> = Vec::new();
        let mut snap = None;
        while !dec.is_over() {
            if dec.slot() == 30 {
                snap = Some(serde_json::to_string(&dec.snapshot()).unwrap());
            }
            for a in dec.due_in_order(&s.sc.alerts) {
                let d = dec.decide(&a).unwrap();
                if dec.slot() >= 30 {
                    outputs.push((a, d));
                }
            }
            dec.advance();
        }
        let snap: MissionSnapshot = serde_json::from_str(&snap.unwrap()).unwrap();
        let mut resumed = Mission::restore(&s.sc, snap);
        assert_eq!(resumed.slot(), 30);
        while !resumed.is_over() {
            let now = resumed.slot();
            for (a, d) in outputs.iter().filter(|(_, d)| d.record.slot == now) {
                resumed.apply(a, d).unwrap();
            }
            resumed.advance();
        }
        assert_eq!(resumed.snapshot(), dec.snapshot());
    }

    /// Decisions that do not fit the mission are refused and change
    /// nothing.
    #[test]
    fn bad_decisions_are_refused_without_effect() {
        let s = setup(2);
        let mut dec = decider(&s, 2);
        let mut exe = executor(&s);
        // Find the first accepted decision.
        let (alert, d) = 'found: loop {
            assert!(!dec.is_over(), "no accepted alert");
            for a in dec.due_in_order(&s.sc.alerts) {
                let d = dec.decide(&a).unwrap();
                if d.record.accepted() {
                    break 'found (a, d);
                }
                exe.apply(&a, &d).unwrap();
            }
            dec.advance();
            exe.advance();
        };
        let before = exe.snapshot();

        let mut late = d.clone();
        late.record.slot = exe.slot() + 1;
        assert!(matches!(
            exe.apply(&alert, &late),
            Err(MissionError::WrongBoundary { .. })
        ));
        let mut missing = d.clone();
        missing.updates.pop();
        assert!(matches!(
            exe.apply(&alert, &missing),
            Err(MissionError::MissingPath { .. })
        ));
        let mut stranger = d.clone();
        stranger.updates[0].uav = UavId(s.sc.uavs.len() as u32 - 1);
        if !d.updates.iter().any(|u| u.uav == stranger.updates[0].uav) {
            assert!(matches!(
                exe.apply(&alert, &stranger),
                Err(MissionError::NotInGroup { .. })
            ));
        }
        // Rewriting a flown segment: move the first segment's start.
        let mut rewrite = d.clone();
        if let Some(seg) = rewrite.updates[0].segments.first_mut() {
            seg.from[0] += 10.0;
        }
        if exe.slot() > s.sc.params.t0 {
            assert!(matches!(
                exe.apply(&alert, &rewrite),
                Err(MissionError::Update { .. })
            ));
        }
        assert_eq!(
            exe.snapshot(),
            before,
            "a refused decision changed the state"
        );

        exe.apply(&alert, &d).unwrap();
        assert!(matches!(
            exe.apply(&alert, &d),
            Err(MissionError::Duplicate { .. })
        ));
        let mut no_decider = executor(&s);
        assert!(matches!(
            no_decider.decide(&alert),
            Err(MissionError::NoDecider)
        ));
    }
}
