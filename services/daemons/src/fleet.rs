//! fortune-fleet: plan + path updates → fleet state every slot, and the
//! mission record at the end (the executor of the online issue, as a
//! process).
//!
//! Lock-step (SPEC §5): at each boundary `b` it publishes the state, waits
//! until the adjuster has decided boundary `b`, applies that boundary's path
//! updates and flies slot `b`. Real time: take-off is closed by the
//! injector as in lock-step, and the clock starts on the adjuster's answer;
//! boundary `b` comes `(b − t0)·dt / speedup` of wall-clock later; the
//! fleet closes it, waits briefly for the adjuster, applies the updates and
//! flies on.
//!
//! With `--journal` every state change of the mission is journalled
//! ([`fortune_fleet::journal`]) and synced before the boundary it leads to
//! is announced. A restarted fleet (`--resume`) replays the journal through
//! the same state machine and is at the boundary after the last synced
//! one. What it had heard for that boundary died with it: its peers answer
//! again (the supervisor restarts the injector, which re-sends the alerts
//! up to the fleet's boundary; the adjuster answers each re-sent alert with
//! its decision, and with its paths while the fleet has not flown its
//! boundary), and the adjuster's "boundary decided" names how many
//! decisions to wait for. Decisions for alerts already journalled are not
//! applied twice.

use crate::common::{Heartbeat, Loaded, received};
use crate::routes::{code_method, msgs_to_routes};
use crate::wire::alert_to_msg;
use crate::wire::{msg_to_alert, msg_to_decision, msgs_to_paths, msgs_to_plan, state_to_msg};
use anyhow::{Context, Result};
use fortune_adjust::OnlineMethod;
use fortune_fleet::journal::{JournalHeader, JournalWriter, TakeOff};
use fortune_fleet::mission::{
    DecisionTiming, MissionRecord, OfflineSummary, RecordLabels, Timings,
};
use fortune_fleet::{
    Decided, JournalError, JournaledMission, PathUpdate, PlanRevision, Replanned, StepError,
};
use fortune_interfaces::{
    AlertMsg, ClockMsg, DecisionMsg, FleetHeader, PlanHeader, Ports, RouteStepMsg, SegmentMsg,
    Transport, UpdateHeader, Wake, clock, phase, role, state,
};
use fortune_model::{Scenario, UavId};
use fortune_wire::gate::{Gate, Refusal, check};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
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
    /// The online method whose decisions the fleet executes (labels the
    /// record; orders a boundary's decisions in lock-step).
    pub online: OnlineMethod,
    pub record: Option<PathBuf>,
    /// How long a boundary waits for the adjuster in real time.
    pub boundary_timeout: Duration,
    /// Real time: how long take-off waits for an injector's close of t0
    /// before the clock starts anyway.
    pub take_off_wait: Duration,
    /// Lock-step pacing: each boundary lasts at least this long (0: as fast
    /// as the services answer), so operators and tests can watch a mission.
    pub min_slot: Duration,
    /// How long to stay up after the mission (so late subscribers see the
    /// final state), unless terminated earlier.
    pub linger: Duration,
    /// Journal of the mission's state changes.
    pub journal: Option<PathBuf>,
    /// Resume the mission of `journal` (a missing or empty one starts
    /// afresh); without it an existing journal is refused.
    pub resume: bool,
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
    /// "Boundary decided" by boundary: how many decisions it took there,
    /// and how many of them were accepted.
    done: HashMap<u32, (u32, u32)>,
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

impl Heard {
    /// Whether everything boundary `b` needs was heard: the adjuster's
    /// "boundary decided", as many of its decisions as that names, the
    /// paths of every accepted one, and its re-plan where one is due.
    fn boundary_complete(&self, b: u32, replan_due: bool) -> bool {
        let Some(&(decided, accepted)) = self.done.get(&b) else {
            return false;
        };
        if replan_due && !self.replans.contains_key(&b) {
            return false;
        }
        let here = || self.decisions.iter().filter(|d| d.slot == b);
        let yes = || here().filter(|d| d.accepted());
        here().count() >= decided as usize
            && yes().count() >= accepted as usize
            && yes().all(|d| {
                self.updates.contains_key(&d.alert) && self.update_routes.contains_key(&d.alert)
            })
    }
}

/// How long a lock-step boundary whose "boundary decided" was heard waits
/// for the decisions and paths it names before flying on without them.
const COMPLETE_WAIT: Duration = Duration::from_secs(10);

/// A journal the fleet cannot resume from is the user's input error (exit
/// 2), unless the file system failed.
fn journal_error(e: JournalError) -> anyhow::Error {
    match e {
        JournalError::Io { .. } => anyhow::Error::new(e),
        e => crate::common::bad(e.to_string()),
    }
}

/// The journal of a fresh mission, refused if one is there already.
fn new_journal(path: &Path, loaded: &Loaded, online: OnlineMethod) -> Result<JournalWriter> {
    if std::fs::metadata(path).is_ok_and(|m| m.len() > 0) {
        return Err(crate::common::bad(format!(
            "{}: a fleet journal is already there: pass --resume to continue its mission, or remove it",
            path.display()
        )));
    }
    JournalWriter::create(path, &JournalHeader::new(loaded.hash, online.name()))
        .map_err(journal_error)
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

type PlanIn<S> = fortune_interfaces::In<S, [SegmentMsg], PlanHeader>;
type RoutesIn<S> = fortune_interfaces::In<S, [RouteStepMsg], fortune_interfaces::RoutesHeader>;

/// Wait for a plan revision that fits the scenario, with its routes;
/// `None` on SIGTERM.
fn wait_for_plan<S: Transport>(
    loaded: &Loaded,
    plan_in: &PlanIn<S>,
    routes_in: &RoutesIn<S>,
    ws: &fortune_interfaces::Waiter<S>,
    hb: &mut Heartbeat<S>,
) -> Result<Option<(PlanRevision, PlanHeader)>> {
    let sc = &loaded.scenario;
    let mut plan: Option<(PlanHeader, Vec<SegmentMsg>)> = None;
    let mut routes: HashMap<u64, Vec<RouteStepMsg>> = HashMap::new();
    let mut refused: Option<u64> = None;
    let mut g_plan = Gate::new(plan_in.topic);
    let mut g_routes = Gate::new(routes_in.topic);
    loop {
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
                Ok(r) => return Ok(Some((r, *h))),
                Err(e) => {
                    tracing::error!(revision = h.revision, "plan revision refused: {e}");
                    refused = Some(h.revision);
                }
            }
        }
        if fortune_interfaces::wait(ws, Duration::from_millis(50))? == Wake::Terminate {
            fortune_wire::gate::log_summary();
            return Ok(None);
        }
        hb.tick()?;
    }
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

    // A restarted fleet resumes from its journal; a fresh one waits for the
    // plan.
    let resumed_mission = match &cfg.journal {
        Some(path) if cfg.resume => {
            JournaledMission::resume(sc, path, loaded.hash, cfg.online.name())
                .map_err(journal_error)?
        }
        _ => None,
    };
    let resumed = resumed_mission.is_some();
    let mut mission = match resumed_mission {
        Some((m, contents)) => {
            tracing::info!(
                slot = m.mission().slot(),
                decisions = m.mission().decisions().len(),
                entries = contents.entries.len(),
                dropped = contents.dropped,
                torn = contents.torn,
                "mission resumed from the journal"
            );
            m
        }
        None => {
            let writer = match &cfg.journal {
                // Nothing to resume (the fleet died before take-off).
                Some(path) if cfg.resume => Some(
                    JournalWriter::create(
                        path,
                        &JournalHeader::new(loaded.hash, cfg.online.name()),
                    )
                    .map_err(journal_error)?,
                ),
                Some(path) => Some(new_journal(path, loaded, cfg.online)?),
                None => None,
            };
            let Some((revision, header)) =
                wait_for_plan(loaded, &plan_in, &routes_in, &ws, &mut hb)?
            else {
                return Ok(None);
            };
            tracing::info!(revision = revision.revision, method = %revision.summary.method, "plan adopted");
            let take_off = TakeOff {
                labels: RecordLabels {
                    offline: revision.summary.method.clone(),
                    online: cfg.online.to_string(),
                    seed: revision.plan.seed.unwrap_or_default(),
                },
                replan_every: header.replan_every,
                replan_lag: header.replan_lag,
                offline_plan_s: header.runtime_ns as f64 / 1e9,
            };
            JournaledMission::start(sc, revision, take_off, writer).map_err(journal_error)?
        }
    };
    let replan_every = mission.take_off().replan_every;
    // A resumed closed-loop fleet gets the re-plans it had not heard from
    // the re-plans topic's history (a fleet at boundary b holds the
    // planner back at the next due boundary, so the history reaches).
    let replan_lag = mission.take_off().replan_lag;
    let due = |b: u32| fortune_fleet::mission::replan_lands(sc, replan_every, replan_lag, b);
    let offline_plan_s = mission.take_off().offline_plan_s;
    let mut plan_revision = mission.mission().revision();
    let mut heard = Heard::default();
    // What the journal logged is decided: a decision heard again for it
    // (a re-sent alert's) is not applied twice.
    for a in mission.alerts() {
        heard.alerts.insert(a.id.0, alert_to_msg(a));
        heard.first.insert(a.id.0);
    }
    // Lock-step: a boundary's decisions are applied in the order the
    // adjuster took them, its method's, whatever order they were heard in.
    let order = matches!(cfg.clock, Clock::Lockstep).then_some(cfg.online);
    hb.plan_revision = plan_revision;
    hb.slot = mission.mission().slot();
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
                // A restarted adjuster answers a retry without the counts.
                let e = heard.done.entry(s.slot).or_default();
                *e = (e.0.max(s.decided), e.1.max(s.updates));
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
    // The fleet waiting at boundary `b` (sent again for peers that start or
    // restart late).
    let at_boundary =
        |out: &mut fortune_interfaces::Out<S, [fortune_interfaces::UavStateMsg], FleetHeader>,
         m: &JournaledMission<'_>,
         b: u32,
         plan_revision: u64|
         -> Result<()> {
            publish(
                out,
                m.mission().state(),
                b,
                phase::BOUNDARY,
                m.updates(),
                plan_revision,
            )
        };

    let mut t_mission = Instant::now();
    let mut terminated = false;
    let slot_len = match cfg.clock {
        Clock::Lockstep => Duration::ZERO,
        Clock::Realtime { speedup } => Duration::try_from_secs_f64(p.dt_s / speedup)
            .ok()
            .filter(|d| {
                // The clock starts after take-off, up to its wait later.
                d.checked_mul(p.slots)
                    .and_then(|m| m.checked_add(cfg.take_off_wait))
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
    // The first boundary this instance flies (later than t0 when resumed).
    let first = mission.mission().slot();
    'slots: for b in first..p.slots {
        hb.slot = b;
        match cfg.clock {
            Clock::Lockstep => {
                let paced = Instant::now() + cfg.min_slot;
                at_boundary(&mut state_out, &mission, b, plan_revision)?;
                let mut since = Instant::now();
                let mut done_at: Option<Instant> = None;
                let mut waited = 0u32;
                loop {
                    drain(&mut heard)?;
                    // The adjuster decides a re-plan boundary on the
                    // re-plan, which the planner published before.
                    if heard.done.contains_key(&b) && (!due(b) || heard.replans.contains_key(&b)) {
                        // The adjuster sends a boundary's decisions and
                        // paths before its done, but this pass read their
                        // topics before the done's: read them once more.
                        drain(&mut heard)?;
                        // After a restart they are answers to re-sent
                        // alerts, which may come after a retry's done.
                        if heard.boundary_complete(b, due(b)) {
                            break;
                        }
                        let t = *done_at.get_or_insert_with(Instant::now);
                        if t.elapsed() > COMPLETE_WAIT {
                            tracing::error!(
                                slot = b,
                                "not every decision or path the adjuster named for this boundary arrived; flying on without them"
                            );
                            break;
                        }
                    }
                    match fortune_interfaces::wait(&ws, Duration::from_millis(200))? {
                        Wake::Terminate => {
                            terminated = true;
                            break 'slots;
                        }
                        _ => {
                            // Peers that restarted need the boundary again.
                            if since.elapsed() > Duration::from_secs(1) {
                                at_boundary(&mut state_out, &mission, b, plan_revision)?;
                                since = Instant::now();
                                waited += 1;
                                if b == first && resumed && waited.is_multiple_of(10) {
                                    // Its answers died with the fleet
                                    // before it: only re-sent alerts get
                                    // them again.
                                    tracing::warn!(
                                        slot = b,
                                        waited_s = waited,
                                        "resumed at a boundary with no answer yet; the injector must re-send its alerts (fortune up restarts it)"
                                    );
                                }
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
                // Take-off is a lock-step boundary: the clock starts once
                // the injector has closed t0 and the adjuster answered it,
                // i.e. the adjuster has the plan and the take-off alerts
                // are decided. Started on its own, the clock ran while the
                // adjuster was still loading and those alerts were decided
                // slots late.
                let mut taken_off = false;
                if b == first && !resumed {
                    at_boundary(&mut state_out, &mission, b, plan_revision)?;
                    let until = Instant::now() + cfg.take_off_wait;
                    let mut since = Instant::now();
                    loop {
                        drain(&mut heard)?;
                        if heard.done.contains_key(&b) {
                            // Its decisions came before the done.
                            drain(&mut heard)?;
                            taken_off = true;
                            break;
                        }
                        let now = Instant::now();
                        if now >= until {
                            tracing::warn!(
                                slot = b,
                                waited_ms = cfg.take_off_wait.as_millis() as u64,
                                "no injector closed take-off; the clock starts without it"
                            );
                            break;
                        }
                        if fortune_interfaces::wait(
                            &ws,
                            (until - now).min(Duration::from_millis(200)),
                        )? == Wake::Terminate
                        {
                            terminated = true;
                            break 'slots;
                        }
                        // Peers that started late need the boundary again.
                        if since.elapsed() > Duration::from_secs(1) {
                            at_boundary(&mut state_out, &mission, b, plan_revision)?;
                            since = Instant::now();
                        }
                        state_out.update_connections();
                        hb.tick()?;
                    }
                    t_mission = Instant::now();
                }
                if taken_off {
                    tracing::info!(
                        slot = b,
                        "take-off closed by the injector; the clock starts"
                    );
                } else {
                    let at = t_mission + slot_len * (b - first); // checked above
                    loop {
                        drain(&mut heard)?;
                        let now = Instant::now();
                        if now >= at {
                            break;
                        }
                        if fortune_interfaces::wait(
                            &ws,
                            (at - now).min(Duration::from_millis(200)),
                        )? == Wake::Terminate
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
                        if heard.done.contains_key(&b) {
                            // The adjuster sends a boundary's decisions and
                            // paths before its done (and adopts a re-plan
                            // before it decides), but this pass read their
                            // topics before the done's: read them once more.
                            drain(&mut heard)?;
                            if due(b) && !heard.replans.contains_key(&b) {
                                tracing::error!(
                                    slot = b,
                                    "the adjuster closed a re-plan boundary whose re-plan this fleet has not heard; flying on without it"
                                );
                            }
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
                Err(StepError::Refused(e)) => tracing::error!(slot = b, "re-plan not adopted: {e}"),
                Err(StepError::Journal(e)) => return Err(journal_error(e)),
            }
        }
        apply(sc, order, &mut mission, &mut heard)?;
        if let Clock::Realtime { .. } = cfg.clock {
            publish(
                &mut state_out,
                mission.mission().state(),
                b + 1,
                phase::RUNNING,
                mission.updates(),
                plan_revision,
            )?;
        }
        mission.advance().map_err(journal_error)?;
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
    apply(sc, order, &mut mission, &mut heard)?;
    let truth = scoring_scenario(sc, heard.alerts.values().map(msg_to_alert));
    let record = mission.mission().finish(
        &truth,
        Timings {
            offline_plan_s,
            mission_s,
            decisions: mission.timings().to_vec(),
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
        mission.mission().state(),
        p.slots,
        phase::DONE,
        mission.updates(),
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
/// a bad message from a peer never stops the fleet. With `order` (lock-step)
/// the boundary's own decisions are applied in that method's order, the
/// order the adjuster took them in, even when they were heard in another
/// (answers to alerts re-sent after a restart). Errs only when the journal
/// cannot be written.
fn apply(
    sc: &Scenario,
    order: Option<OnlineMethod>,
    mission: &mut JournaledMission<'_>,
    heard: &mut Heard,
) -> Result<()> {
    let b = mission.mission().slot();
    let over = mission.mission().is_over();
    let (mut now, later): (Vec<DecisionMsg>, Vec<DecisionMsg>) =
        std::mem::take(&mut heard.decisions)
            .into_iter()
            .partition(|d| d.slot <= b || over);
    heard.decisions = later;
    if let Some(online) = order {
        let mut alerts: Vec<fortune_model::Alert> = (now.iter())
            .filter(|d| d.slot == b)
            .filter_map(|d| heard.alerts.get(&d.alert).map(msg_to_alert))
            .collect();
        online.decision_order(&mut alerts);
        let rank: HashMap<u32, usize> = (alerts.iter().enumerate())
            .map(|(k, a)| (a.id.0, k))
            .collect();
        // Stable: late decisions first, as heard; unknown alerts last.
        now.sort_by_key(|d| match d.slot == b {
            false => (0, 0),
            true => (1, rank.get(&d.alert).copied().unwrap_or(usize::MAX)),
        });
    }
    for d in now {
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
        let timing = DecisionTiming {
            alert: d.alert,
            accepted: d.accepted(),
            compute_us: d.compute_ns as f64 / 1e3,
        };
        let updates = if d.accepted() {
            match path_updates(sc, heard, d.alert) {
                Ok(u) => u,
                Err(e) => {
                    tracing::error!(alert = d.alert, "path update refused: {e}");
                    late(mission, &alert, record, timing)?;
                    continue;
                }
            }
        } else {
            Vec::new()
        };
        let decided = Decided {
            record,
            updates,
            repeat: false,
        };
        match mission.apply(&alert, &decided, timing.clone()) {
            Ok(()) => {}
            Err(StepError::Refused(e)) => {
                tracing::error!(alert = d.alert, now = b, "decision not flown: {e}");
                late(mission, &alert, decided.record, timing)?;
            }
            Err(StepError::Journal(e)) => return Err(journal_error(e)),
        }
    }
    Ok(())
}

fn late(
    mission: &mut JournaledMission<'_>,
    alert: &fortune_model::Alert,
    record: fortune_adjust::DecisionRecord,
    timing: DecisionTiming,
) -> Result<()> {
    match mission.record_late(alert, record, timing) {
        Ok(()) => Ok(()),
        // record_late refuses nothing; only the journal can fail.
        Err(StepError::Refused(e)) => Err(anyhow::Error::new(e)),
        Err(StepError::Journal(e)) => Err(journal_error(e)),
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
