//! fortune-fleet: plan + path updates → fleet state every slot, and the
//! mission record at the end (the executor of the online issue, as a
//! process).
//!
//! Lock-step (SPEC §5): at each boundary `b` it publishes the state, waits
//! until the adjuster has decided boundary `b`, applies that boundary's path
//! updates and flies slot `b`. Real time: boundary `b` comes at
//! `(b − t0)·dt / speedup` of wall-clock; the fleet closes it, waits briefly
//! for the adjuster, applies the updates and flies on.

use crate::common::{Heartbeat, Loaded, received};
use crate::routes::{code_method, msgs_to_routes};
use crate::wire::{msg_to_alert, msg_to_decision, msgs_to_paths, msgs_to_plan, state_to_msg};
use anyhow::{Context, Result};
use fortune_fleet::mission::{
    DecisionTiming, MissionRecord, OfflineSummary, RecordLabels, Timings,
};
use fortune_fleet::{Decided, Mission, PathUpdate, PlanRevision, Replanned};
use fortune_interfaces::{
    AlertMsg, ClockMsg, DecisionMsg, FleetHeader, PlanHeader, Ports, RouteStepMsg, SegmentMsg,
    Transport, UpdateHeader, Wake, clock, phase, role, state,
};
use fortune_model::{Scenario, UavId};
use fortune_wire::gate::{Gate, Refusal, check};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
pub enum Clock {
    Lockstep,
    /// Wall-clock slots, `dt / speedup` long.
    Realtime {
        speedup: f64,
    },
}

#[derive(Clone, Debug)]
pub struct FleetConfig {
    pub clock: Clock,
    /// Online method name (labels the record and the realised plan).
    pub online: String,
    pub record: Option<PathBuf>,
    /// How long a boundary waits for the adjuster in real time.
    pub boundary_timeout: Duration,
    /// Lock-step pacing: each boundary lasts at least this long (0: as fast
    /// as the services answer), so operators and tests can watch a mission.
    pub min_slot: Duration,
    /// How long to stay up after the mission (so late subscribers see the
    /// final state), unless terminated earlier.
    pub linger: Duration,
}

/// Everything heard on the wire and not yet applied.
#[derive(Default)]
struct Heard {
    gates: Gates,
    alerts: BTreeMap<u32, AlertMsg>,
    /// Decisions in arrival order, first one per alert.
    decisions: Vec<DecisionMsg>,
    first: HashSet<u32>,
    updates: HashMap<u32, (UpdateHeader, Vec<SegmentMsg>)>,
    update_routes: HashMap<u32, Vec<RouteStepMsg>>,
    done: HashSet<u32>,
    /// Closed-loop re-plans by the boundary they are for.
    replans: BTreeMap<u32, Replanned>,
}

/// The checks of what the fleet hears during the mission.
struct Gates {
    alerts: Gate,
    decisions: Gate,
    updates: Gate,
    update_routes: Gate,
    done: Gate,
    replans: Gate,
}

impl Default for Gates {
    fn default() -> Self {
        use fortune_interfaces::topics::*;
        Self {
            alerts: Gate::new(ALERTS.name),
            decisions: Gate::new(DECISIONS.name),
            updates: Gate::new(UPDATES.name),
            update_routes: Gate::new(UPDATE_ROUTES.name),
            done: Gate::new(SLOT_DONE.name),
            replans: Gate::new(REPLANS.name),
        }
    }
}

/// What the fleet has done with the decisions.
#[derive(Default)]
struct Applied {
    /// Path updates flown.
    updates: u32,
    /// Compute time of every decision logged, in the mission's order.
    timings: Vec<DecisionTiming>,
}

/// A plan revision from its wire parts, checked; `Err` says why it is
/// refused.
fn revision_of(
    sc: &Scenario,
    h: &PlanHeader,
    segments: &[SegmentMsg],
    steps: &[RouteStepMsg],
) -> Result<PlanRevision, String> {
    let method = code_method(h.method)
        .ok_or_else(|| format!("plan names unknown method code {}", h.method))?;
    Ok(PlanRevision {
        revision: h.revision,
        routes: msgs_to_routes(sc, None, steps).map_err(|e| e.to_string())?,
        plan: msgs_to_plan(sc, method.name(), Some(h.seed), segments).map_err(|e| e.to_string())?,
        summary: OfflineSummary {
            method: method.to_string(),
            fitness: h.fitness,
            decoder_calls: h.decoder_calls,
            generations: h.generations,
        },
    })
}

pub fn serve<S: Transport>(
    node: &fortune_interfaces::iceoryx2::prelude::Node<S>,
    loaded: &Loaded,
    cfg: &FleetConfig,
) -> Result<Option<MissionRecord>> {
    let sc = &loaded.scenario;
    let p = &sc.params;
    let ports = Ports::new(node, role::FLEET);
    let mut hb = Heartbeat::new(&ports)?;
    hb.tick()?;
    let plan_in = ports.plan_in()?;
    let routes_in = ports.routes_in()?;
    let alerts_in = ports.alerts_in()?;
    let decisions_in = ports.decisions_in()?;
    let updates_in = ports.updates_in()?;
    let update_routes_in = ports.update_routes_in()?;
    let done_in = ports.slot_done_in()?;
    let replans_in = ports.replans_in()?;
    let mut state_out = ports.fleet_out()?;
    let mut clock_out = ports.clock_out()?;
    let ws = fortune_interfaces::waitset::<S>()?;
    let _g = [
        S::attach(&ws, plan_in.listener())?,
        S::attach(&ws, routes_in.listener())?,
        S::attach(&ws, alerts_in.listener())?,
        S::attach(&ws, decisions_in.listener())?,
        S::attach(&ws, updates_in.listener())?,
        S::attach(&ws, update_routes_in.listener())?,
        S::attach(&ws, done_in.listener())?,
        S::attach(&ws, replans_in.listener())?,
    ];

    // The plan: a revision's segments and its routes.
    let mut plan: Option<(PlanHeader, Vec<SegmentMsg>)> = None;
    let mut routes: HashMap<u64, Vec<RouteStepMsg>> = HashMap::new();
    let mut refused: Option<u64> = None;
    let mut g_plan = Gate::new(plan_in.topic);
    let mut g_routes = Gate::new(routes_in.topic);
    let revision = loop {
        plan_in.clear_events();
        while let Some(s) = received(plan_in.receive()) {
            let h = *s.user_header();
            if g_plan.admit(&h.header, || check::plan(sc, loaded.hash, &h, s.payload())) {
                plan = Some((h, s.payload().to_vec()));
            }
        }
        routes_in.clear_events();
        while let Some(s) = received(routes_in.receive()) {
            let h = s.user_header();
            if g_routes.admit(&h.header, || check::routes(sc, loaded.hash, h, s.payload())) {
                routes.insert(h.revision, s.payload().to_vec());
            }
        }
        if let Some((h, segs)) = &plan
            && refused != Some(h.revision)
            && let Some(steps) = routes.get(&h.revision)
        {
            match revision_of(sc, h, segs, steps) {
                Ok(r) => break r,
                Err(e) => {
                    tracing::error!(revision = h.revision, "plan revision refused: {e}");
                    refused = Some(h.revision);
                }
            }
        }
        if fortune_interfaces::wait(&ws, Duration::from_millis(50))? == Wake::Terminate {
            fortune_wire::gate::log_summary();
            return Ok(None);
        }
        hb.tick()?;
    };
    let mut plan_revision = revision.revision;
    let replan_every = plan.as_ref().map_or(0, |(h, _)| h.replan_every);
    if replan_every > 0 && matches!(cfg.clock, Clock::Realtime { .. }) {
        return Err(crate::common::bad(
            "the plan is re-planned in closed loop, which runs in lock-step only; \
             restart the mission without --realtime or without --replan-every",
        ));
    }
    let due = |b: u32| fortune_fleet::mission::replan_due(sc, replan_every, b);
    tracing::info!(revision = plan_revision, method = %revision.summary.method, "plan adopted");
    let labels = RecordLabels {
        offline: revision.summary.method.clone(),
        online: cfg.online.clone(),
        seed: revision.plan.seed.unwrap_or_default(),
    };
    let offline_plan_s = plan
        .as_ref()
        .map_or(0.0, |(h, _)| h.runtime_ns as f64 / 1e9);
    let mut mission = Mission::executor(sc, revision, labels);
    let mut heard = Heard::default();
    let mut applied = Applied::default();
    hb.plan_revision = plan_revision;
    hb.set(state::READY)?;

    let drain = |heard: &mut Heard| -> Result<()> {
        let g = &mut heard.gates;
        alerts_in.clear_events();
        while let Some(s) = received(alerts_in.receive()) {
            if g.alerts
                .admit(&s.header, || check::alert(sc, &s).map_err(|(_, r)| r))
            {
                heard.alerts.entry(s.id).or_insert(*s);
            }
        }
        update_routes_in.clear_events();
        while let Some(s) = received(update_routes_in.receive()) {
            let h = s.user_header();
            if g.update_routes
                .admit(&h.header, || check::update_routes(sc, h, s.payload()))
            {
                heard
                    .update_routes
                    .entry(h.alert)
                    .or_insert_with(|| s.payload().to_vec());
            }
        }
        updates_in.clear_events();
        while let Some(s) = received(updates_in.receive()) {
            let h = s.user_header();
            if g.updates
                .admit(&h.header, || check::update(sc, h, s.payload()))
            {
                heard
                    .updates
                    .entry(h.alert)
                    .or_insert_with(|| (*h, s.payload().to_vec()));
            }
        }
        decisions_in.clear_events();
        while let Some(s) = received(decisions_in.receive()) {
            let d = *s;
            // Refusals on the wire never reached the mission.
            if g.decisions.admit(&d.header, || check::decision(sc, &d))
                && d.refused_on_wire == 0
                && heard.first.insert(d.alert)
            {
                heard.decisions.push(d);
            }
        }
        replans_in.clear_events();
        while let Some(s) = replans_in.receive()? {
            let mut replan = None;
            let _ = g.replans.judge(&s.user_header().header, || {
                crate::routes::replan_from_msg(sc, loaded.hash, None, s.user_header(), s.payload())
                    .map(|r| replan = Some(r))
                    .map_err(|e| Refusal::invalid(format!("re-plan: {e}")))
            });
            if let Some(r) = replan {
                heard.replans.entry(r.slot).or_insert(r);
            }
        }
        done_in.clear_events();
        while let Some(s) = received(done_in.receive()) {
            if g.done.admit(&s.header, || check::slot_done(sc, &s)) {
                heard.done.insert(s.slot);
            }
        }
        Ok(())
    };

    let publish =
        |out: &mut fortune_interfaces::Out<S, [fortune_interfaces::UavStateMsg], FleetHeader>,
         st: fortune_model::state::FleetState,
         open: u32,
         ph: u32,
         applied: u32,
         plan_revision: u64|
         -> Result<()> {
            let msgs: Vec<_> = st.uavs.iter().map(state_to_msg).collect();
            out.send_slice(
                FleetHeader {
                    slot: st.slot,
                    open,
                    phase: ph,
                    n_uavs: msgs.len() as u32,
                    plan_revision,
                    updates_applied: applied,
                    ..Default::default()
                },
                &msgs,
            )?;
            Ok(())
        };

    let t_mission = Instant::now();
    let mut terminated = false;
    let slot_len = match cfg.clock {
        Clock::Lockstep => Duration::ZERO,
        Clock::Realtime { speedup } => Duration::try_from_secs_f64(p.dt_s / speedup)
            .ok()
            .filter(|d| {
                d.checked_mul(p.slots)
                    .and_then(|m| Instant::now().checked_add(m))
                    .is_some()
            })
            .ok_or_else(|| {
                crate::common::bad(format!(
                    "--realtime {speedup:e}: slots of {} s / {speedup:e} do not give a usable slot length",
                    p.dt_s
                ))
            })?,
    };
    'slots: for b in p.t0..p.slots {
        hb.slot = b;
        match cfg.clock {
            Clock::Lockstep => {
                let paced = Instant::now() + cfg.min_slot;
                publish(
                    &mut state_out,
                    mission.state(),
                    b,
                    phase::BOUNDARY,
                    applied.updates,
                    plan_revision,
                )?;
                let mut since = Instant::now();
                loop {
                    drain(&mut heard)?;
                    // The adjuster decides a re-plan boundary on the
                    // re-plan, which the planner published before.
                    if heard.done.contains(&b) && (!due(b) || heard.replans.contains_key(&b)) {
                        // The adjuster sends a boundary's decisions and
                        // paths before its done, but this pass read their
                        // topics before the done's: read them once more.
                        drain(&mut heard)?;
                        break;
                    }
                    match fortune_interfaces::wait(&ws, Duration::from_millis(200))? {
                        Wake::Terminate => {
                            terminated = true;
                            break 'slots;
                        }
                        _ => {
                            // Peers that restarted need the boundary again.
                            if since.elapsed() > Duration::from_secs(1) {
                                publish(
                                    &mut state_out,
                                    mission.state(),
                                    b,
                                    phase::BOUNDARY,
                                    applied.updates,
                                    plan_revision,
                                )?;
                                since = Instant::now();
                            }
                        }
                    }
                    state_out.update_connections();
                    hb.tick()?;
                }
                while Instant::now() < paced {
                    drain(&mut heard)?;
                    let left = paced.saturating_duration_since(Instant::now());
                    if fortune_interfaces::wait(&ws, left)? == Wake::Terminate {
                        terminated = true;
                        break 'slots;
                    }
                }
            }
            Clock::Realtime { .. } => {
                let at = t_mission + slot_len * (b - p.t0); // checked above
                loop {
                    drain(&mut heard)?;
                    let now = Instant::now();
                    if now >= at {
                        break;
                    }
                    if fortune_interfaces::wait(&ws, (at - now).min(Duration::from_millis(200)))?
                        == Wake::Terminate
                    {
                        terminated = true;
                        break 'slots;
                    }
                    hb.tick()?;
                }
                clock_out.send(ClockMsg {
                    kind: clock::CLOSE,
                    slot: b,
                    ..Default::default()
                })?;
                let deadline = Instant::now() + cfg.boundary_timeout;
                loop {
                    drain(&mut heard)?;
                    if heard.done.contains(&b) {
                        // The adjuster sends a boundary's decisions and
                        // paths before its done, but this pass read their
                        // topics before the done's: read them once more.
                        drain(&mut heard)?;
                        break;
                    }
                    let now = Instant::now();
                    if now >= deadline {
                        tracing::warn!(
                            slot = b,
                            "adjuster did not confirm the boundary in time; flying on"
                        );
                        break;
                    }
                    if fortune_interfaces::wait(&ws, deadline - now)? == Wake::Terminate {
                        terminated = true;
                        break 'slots;
                    }
                }
            }
        }
        if due(b)
            && let Some(r) = heard.replans.remove(&b)
        {
            match mission.adopt(&r) {
                Ok(()) => {
                    plan_revision = r.revision;
                    hb.plan_revision = r.revision;
                    tracing::info!(slot = b, revision = r.revision, "re-plan adopted");
                }
                Err(e) => tracing::error!(slot = b, "re-plan not adopted: {e}"),
            }
        }
        apply(sc, &mut mission, &mut heard, &mut applied);
        if let Clock::Realtime { .. } = cfg.clock {
            publish(
                &mut state_out,
                mission.state(),
                b + 1,
                phase::RUNNING,
                applied.updates,
                plan_revision,
            )?;
        }
        mission.advance();
        hb.tick()?;
    }
    let mission_s = t_mission.elapsed().as_secs_f64();
    if terminated {
        hb.set(state::STOPPING)?;
        tracing::warn!("terminated before the mission ended; no record written");
        fortune_wire::gate::log_summary();
        return Ok(None);
    }
    // Every alert heard should be decided; give stragglers a moment.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        drain(&mut heard)?;
        let undecided = heard
            .alerts
            .keys()
            .filter(|id| !heard.first.contains(id))
            .count();
        if undecided == 0 || Instant::now() >= deadline {
            if undecided > 0 {
                tracing::error!(
                    undecided,
                    "alerts without a decision at the end of the mission"
                );
            }
            break;
        }
        if fortune_interfaces::wait(&ws, Duration::from_millis(100))? == Wake::Terminate {
            break;
        }
    }
    // Decided after the last boundary: part of what happened, flown by none.
    apply(sc, &mut mission, &mut heard, &mut applied);
    let truth = scoring_scenario(sc, heard.alerts.values().map(msg_to_alert));
    let record = mission.finish(
        &truth,
        Timings {
            offline_plan_s,
            mission_s,
            decisions: applied.timings,
            replans_s: Vec::new(),
        },
    );
    if let Some(path) = &cfg.record {
        // Write then rename: a reader never sees half a record.
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, record.to_json())
            .and_then(|_| std::fs::rename(&tmp, path))
            .with_context(|| format!("writing the mission record to {}", path.display()))?;
    }
    publish(
        &mut state_out,
        mission.state(),
        p.slots,
        phase::DONE,
        applied.updates,
        plan_revision,
    )?;
    tracing::info!(
        alerts = record.metrics.alerts,
        accepted = record.metrics.accepted,
        prc_nr = record.metrics.prc_nr,
        violations = record.metrics.violations,
        "mission complete"
    );
    let until = Instant::now() + cfg.linger;
    while Instant::now() < until {
        if fortune_interfaces::wait(&ws, Duration::from_millis(100))? == Wake::Terminate {
            break;
        }
        drain(&mut heard)?;
        state_out.update_connections();
        hb.tick()?;
    }
    hb.set(state::STOPPING)?;
    fortune_wire::gate::log_summary();
    Ok(Some(record))
}

/// The scenario a mission is scored on: the static scenario with the
/// alerts heard, built through `Scenario::validate` like any scenario.
/// Malformed alerts (the adjuster rejected them with a reason, and the
/// record keeps that decision) are no emergencies the fleet could serve:
/// they are left out of the ground truth, and logged.
fn scoring_scenario(sc: &Scenario, heard: impl Iterator<Item = fortune_model::Alert>) -> Scenario {
    let mut truth = sc.clone();
    truth.alerts = heard
        .filter(
            |a| match fortune_model::alerts::check_alert(sc, a, a.start) {
                Ok(()) => true,
                Err(why) => {
                    tracing::warn!(
                        alert = a.id.0,
                        ?why,
                        "malformed alert left out of the ground truth"
                    );
                    false
                }
            },
        )
        .collect();
    if let Err(e) = truth.validate() {
        // Cannot happen for alerts that passed the check above (heard in id
        // order); never score on a scenario that is not valid.
        tracing::error!("heard alerts do not form a valid scenario ({e}); scored without them");
        truth.alerts.clear();
    }
    truth
}

/// Apply the decisions that take effect at the mission's boundary, in the
/// order they were taken, each with its paths; decisions for a later
/// boundary wait. A decision that is late (its boundary was flown) or that
/// the mission refuses is logged with its reason and recorded as not flown:
/// a bad message from a peer never stops the fleet.
fn apply(sc: &Scenario, mission: &mut Mission<'_>, heard: &mut Heard, applied: &mut Applied) {
    let b = mission.slot();
    let over = mission.is_over();
    for d in std::mem::take(&mut heard.decisions) {
        if d.slot > b && !over {
            heard.decisions.push(d);
            continue;
        }
        let Some(alert) = heard.alerts.get(&d.alert).map(msg_to_alert) else {
            tracing::error!(
                alert = d.alert,
                "decision for an alert never heard; left out of the record"
            );
            continue;
        };
        let record = match msg_to_decision(&d) {
            Ok(r) => r,
            Err(e) => {
                tracing::error!(alert = d.alert, "decision refused: {e}");
                continue;
            }
        };
        applied.timings.push(DecisionTiming {
            alert: d.alert,
            accepted: d.accepted(),
            compute_us: d.compute_ns as f64 / 1e3,
        });
        let updates = if d.accepted() {
            match path_updates(sc, heard, d.alert) {
                Ok(u) => u,
                Err(e) => {
                    tracing::error!(alert = d.alert, "path update refused: {e}");
                    mission.record_late(&alert, record);
                    continue;
                }
            }
        } else {
            Vec::new()
        };
        let n = updates.len() as u32;
        let decided = Decided {
            record,
            updates,
            repeat: false,
        };
        match mission.apply(&alert, &decided) {
            Ok(()) => applied.updates += n,
            Err(e) => {
                tracing::error!(alert = d.alert, now = b, "decision not flown: {e}");
                mission.record_late(&alert, decided.record);
            }
        }
    }
}

/// The new routes and paths of an accepted alert's group, from the update
/// messages heard for it.
fn path_updates(sc: &Scenario, heard: &Heard, alert: u32) -> Result<Vec<PathUpdate>, String> {
    let (h, segs) = heard
        .updates
        .get(&alert)
        .ok_or("no path update heard for it")?;
    let steps = heard
        .update_routes
        .get(&alert)
        .ok_or("no route update heard for it")?;
    let paths = msgs_to_paths(sc, segs).map_err(|e| e.to_string())?;
    let routes = msgs_to_routes(sc, None, steps).map_err(|e| e.to_string())?;
    let n = (h.n_uavs as usize).min(h.uavs.len());
    h.uavs[..n]
        .iter()
        .map(|&u| {
            let route = routes
                .get(u as usize)
                .cloned()
                .ok_or_else(|| format!("UAV {u} is not in the scenario"))?;
            let segments = paths
                .iter()
                .find(|(id, _)| id.0 == u)
                .map(|(_, s)| s.clone())
                .unwrap_or_default();
            Ok(PathUpdate {
                uav: UavId(u),
                route,
                segments,
            })
        })
        .collect()
}
