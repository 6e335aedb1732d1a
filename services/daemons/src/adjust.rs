//! fortune-adjust: plan + fleet state + alerts → path updates and alert
//! decisions (Module C).
//!
//! Lock-step: alerts for boundary `b` are queued until the injector closes
//! `b`, then decided in the method's order at `b`. Real time: each alert is
//! decided on arrival at the first boundary still open; the fleet closes a
//! boundary when it reaches it. Either way "boundary decided" follows the
//! last path update of that boundary on the wire.
//!
//! The adjuster keeps a replica of the mission ([`Mission`] with the online
//! method as its decider), built from the plan revision's routes and
//! advanced from the same inputs as the fleet's. Every decision is appended
//! to a journal before it is published. A restarted adjuster adopts the
//! revision's routes, replays the journal (the mission is deterministic),
//! and answers re-sent alerts with their earlier decision: decisions are
//! idempotent by alert id.

use crate::common::{Heartbeat, Loaded};
use crate::journal::{Journal, read};
use crate::routes::{code_method, msgs_to_routes, routes_to_msgs};
use crate::wire::{
    decision_to_msg, msg_to_alert, msgs_to_plan, msgs_to_windows, same_alert, segment_to_msg,
};
use anyhow::{Context, Result};
use fortune_adjust::{AdjusterConfig, Backlog, Lookahead, OnlineMethod, PrefetchStats};
use fortune_fleet::mission::{OfflineSummary, RecordLabels, replan_lands};
use fortune_fleet::{Decided, Mission, PathUpdate, PlanRevision, Replanned};
use fortune_interfaces::{
    AlertMsg, DecisionMsg, Header, MAX_GROUP, PlanHeader, Ports, RouteStepMsg, SegmentMsg,
    SlotDoneMsg, Transport, UpdateHeader, Wake, now_ns, opt_to_wire, phase, reason, role, state,
};
use fortune_model::AlertId;
use fortune_plan::Problem;
use fortune_wire::gate::{Gate, Refusal, check};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
pub struct AdjustConfig {
    pub online: OnlineMethod,
    pub seed: u64,
    /// Decide on arrival (real time) instead of at the injector's close.
    pub realtime: bool,
    /// Latency mode: poll at most this long before blocking, in a window
    /// that adapts to the gaps between messages ([`fortune_interfaces::Spin`]).
    pub spin: Duration,
    pub journal: Option<PathBuf>,
    pub adjuster: AdjusterConfig,
    /// Real time: how a backlog of alerts is decided (the same decisions
    /// in every mode; `fortune-adjust --backlog`).
    pub backlog: Backlog,
}

/// One journal line.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Entry {
    Decide {
        id: u32,
        x: f64,
        y: f64,
        h: f64,
        start: u32,
        end: u32,
        data: f64,
        reward: f64,
        now: u32,
    },
    Close {
        slot: u32,
    },
    /// A re-plan adopted at its boundary, before anything was decided
    /// there: a replay needs the routes the later decisions were made on
    /// (the re-plans topic's history holds only the last few).
    Adopt {
        replan: Box<Replanned>,
    },
    /// The windows the first plan revision was made on. In closed loop the
    /// windows topic moves on while the plan topic keeps that revision, so
    /// a restart finds them only here.
    Windows {
        revision: u64,
        payload: Vec<fortune_interfaces::PoiWindowMsg>,
    },
}

/// What the adjuster needs before it can serve: windows, and a plan revision
/// with its routes.
#[derive(Default)]
struct Inputs {
    /// Windows by revision, as sent: a plan names the one it was planned on.
    windows: HashMap<u64, Vec<fortune_interfaces::PoiWindowMsg>>,
    routes: HashMap<u64, Vec<RouteStepMsg>>,
    plan: Option<(PlanHeader, Vec<SegmentMsg>)>,
}

/// The problem a revision was planned on and the revision itself, checked:
/// a revision that names an unknown method or does not fit the problem is
/// refused (and the adjuster waits for another), never trusted.
fn adopt(
    sc: &fortune_model::Scenario,
    windows: &crate::wire::Windows,
    h: &PlanHeader,
    segments: &[SegmentMsg],
    steps: &[RouteStepMsg],
) -> Result<(Problem, PlanRevision), String> {
    let method = code_method(h.method)
        .ok_or_else(|| format!("plan names unknown method code {}", h.method))?;
    let tasks = fortune_plan::planning_tasks(sc, method, Some(windows));
    // A closed-loop plan is re-planned on other task sets over the same
    // legs, as the planner built it.
    let pb = if h.replan_every > 0 {
        Problem::for_replanning(sc, tasks)
    } else {
        Problem::new(sc, tasks)
    }
    .map_err(|e| format!("cannot build the problem: {e}"))?;
    // Before the first alert, not during it: the bands and trees a decision
    // would otherwise be the first to need.
    let t = std::time::Instant::now();
    let (graphs, trees) = pb.warm_adhoc_geometry();
    tracing::debug!(
        graphs,
        trees,
        ms = t.elapsed().as_secs_f64() * 1e3,
        "geometry warmed"
    );
    let routes = msgs_to_routes(sc, Some(&pb), steps).map_err(|e| e.to_string())?;
    let plan =
        msgs_to_plan(sc, method.name(), Some(h.seed), segments).map_err(|e| e.to_string())?;
    let revision = PlanRevision {
        revision: h.revision,
        routes,
        plan,
        summary: OfflineSummary {
            method: method.to_string(),
            fitness: h.fitness,
            decoder_calls: h.decoder_calls,
            generations: h.generations,
        },
    };
    Ok((pb, revision))
}

/// Adopt a re-plan at the mission's boundary and journal it; one the
/// mission refuses is logged and the current plan flown on.
fn adopt_replan<S: Transport>(
    m: &mut Mission<'_>,
    r: Replanned,
    ctx: &mut Ctx<'_, S>,
    hb: &mut Heartbeat<S>,
) -> Result<()> {
    match m.adopt(&r) {
        Ok(()) => {
            ctx.plan_revision = r.revision;
            hb.plan_revision = r.revision;
            tracing::info!(slot = r.slot, revision = r.revision, "re-plan adopted");
            ctx.journal.append(&Entry::Adopt {
                replan: Box::new(r),
            })?;
        }
        Err(e) => tracing::error!(slot = r.slot, "re-plan not adopted: {e}"),
    }
    Ok(())
}

/// Move the replica to boundary `b` (boundaries only move forward).
fn advance_to(m: &mut Mission<'_>, b: u32) {
    while m.slot() < b && !m.is_over() {
        m.advance();
    }
}

pub fn serve<S: Transport>(
    node: &fortune_interfaces::iceoryx2::prelude::Node<S>,
    loaded: &Loaded,
    cfg: &AdjustConfig,
) -> Result<()> {
    let sc = &loaded.scenario;
    let ports = Ports::new(node, role::ADJUST);
    let mut hb = Heartbeat::new(&ports)?;
    hb.tick()?;
    let windows_in = ports.windows_in()?;
    let routes_in = ports.routes_in()?;
    let plan_in = ports.plan_in()?;
    let fleet_in = ports.fleet_in()?;
    let alerts_in = ports.alerts_in()?;
    let clock_in = ports.clock_in()?;
    let control = ports.control_in()?;
    let replans_in = ports.replans_in()?;
    let mut decisions_out = ports.decisions_out()?;
    let mut updates_out = ports.updates_out()?;
    let mut update_routes_out = ports.update_routes_out()?;
    let mut done_out = ports.slot_done_out()?;
    let ws = fortune_interfaces::waitset::<S>()?;
    let _g = [
        S::attach(&ws, windows_in.listener())?,
        S::attach(&ws, routes_in.listener())?,
        S::attach(&ws, plan_in.listener())?,
        S::attach(&ws, fleet_in.listener())?,
        S::attach(&ws, alerts_in.listener())?,
        S::attach(&ws, clock_in.listener())?,
        S::attach(&ws, control.listener())?,
        S::attach(&ws, replans_in.listener())?,
    ];

    let mut g_windows = Gate::new(windows_in.topic);
    let mut g_routes = Gate::new(routes_in.topic);
    let mut g_plan = Gate::new(plan_in.topic);
    let mut g_fleet = Gate::new(fleet_in.topic);
    let mut g_alerts = Gate::new(alerts_in.topic);
    let mut g_clock = Gate::new(clock_in.topic);
    let mut g_control = Gate::new(control.topic);
    let mut g_replans = Gate::new(replans_in.topic);

    // Phase 1: wait for a plan revision that fits. Alerts wait in their
    // (lossless) queue.
    let mut inp = Inputs::default();
    let entries: Vec<Entry> = match &cfg.journal {
        Some(path) => read(path)?,
        None => Vec::new(),
    };
    for e in &entries {
        if let Entry::Windows { revision, payload } = e {
            inp.windows.insert(*revision, payload.clone());
        }
    }
    let mut refused: Option<u64> = None;
    let (pb, revision) = loop {
        windows_in.clear_events();
        while let Some(s) = windows_in.receive()? {
            let h = s.user_header();
            if g_windows.admit(&h.header, || {
                check::windows(sc, loaded.hash, h, s.payload())
            }) {
                inp.windows.insert(h.revision, s.payload().to_vec());
            }
        }
        routes_in.clear_events();
        while let Some(s) = routes_in.receive()? {
            let h = s.user_header();
            if g_routes.admit(&h.header, || check::routes(sc, loaded.hash, h, s.payload())) {
                inp.routes.insert(h.revision, s.payload().to_vec());
            }
        }
        plan_in.clear_events();
        while let Some(s) = plan_in.receive()? {
            let h = *s.user_header();
            if g_plan.admit(&h.header, || check::plan(sc, loaded.hash, &h, s.payload())) {
                inp.plan = Some((h, s.payload().to_vec()));
            }
        }
        if let Some((h, segs)) = &inp.plan
            && let Some(w) = inp.windows.get(&h.windows_revision)
            && refused != Some(h.revision)
            && let Some(steps) = inp.routes.get(&h.revision)
        {
            match adopt(sc, &msgs_to_windows(sc, w), h, segs, steps) {
                Ok(r) => break r,
                Err(e) => {
                    tracing::error!(revision = h.revision, "plan revision refused: {e}");
                    refused = Some(h.revision);
                }
            }
        }
        if fortune_interfaces::wait(&ws, Duration::from_millis(50))? == Wake::Terminate {
            fortune_wire::gate::log_summary();
            return Ok(());
        }
        hb.tick()?;
    };
    let mut plan_revision = revision.revision;
    let replan_every = inp.plan.as_ref().map_or(0, |(h, _)| h.replan_every);
    let replan_lag = inp.plan.as_ref().map_or(0, |(h, _)| h.replan_lag);
    let labels = RecordLabels {
        offline: revision.summary.method.clone(),
        online: cfg.online.to_string(),
        seed: revision.plan.seed.unwrap_or(cfg.seed),
    };
    tracing::info!(
        revision = plan_revision,
        method = %revision.summary.method,
        segments = revision.plan.uavs.iter().map(|u| u.segments.len()).sum::<usize>(),
        "plan adopted"
    );
    // Shared with the backlog prefetch's thread (`backlog_pool`).
    let pb = Arc::new(pb);
    let mut mission = Mission::with_decider(
        sc,
        &pb,
        revision,
        labels,
        cfg.online,
        cfg.adjuster.clone(),
        cfg.seed,
    );

    // Phase 2: replay the journal of a predecessor.
    let mut open = sc.params.t0;
    let mut seen: HashMap<u32, AlertMsg> = HashMap::new();
    // The boundary whose re-plan was adopted last (real time adopts it
    // before the boundary closes).
    let mut adopted: Option<u32> = None;
    let n = entries.len();
    for e in entries {
        match e {
            Entry::Decide {
                id,
                x,
                y,
                h,
                start,
                end,
                data,
                reward,
                now,
            } => {
                let m = AlertMsg {
                    id,
                    x,
                    y,
                    h,
                    start,
                    end,
                    data_mbit: data,
                    reward,
                    ..Default::default()
                };
                advance_to(&mut mission, now);
                mission
                    .decide(&msg_to_alert(&m))
                    .map_err(|e| anyhow::anyhow!("replaying the journal: {e}"))?;
                seen.insert(id, m);
            }
            Entry::Close { slot } => open = open.max(slot + 1),
            Entry::Adopt { replan } => {
                advance_to(&mut mission, replan.slot);
                mission
                    .adopt(&replan)
                    .map_err(|e| anyhow::anyhow!("replaying the journal: {e}"))?;
                plan_revision = replan.revision;
                adopted = Some(replan.slot);
            }
            // Read before phase 1.
            Entry::Windows { .. } => {}
        }
    }
    if n > 0 {
        tracing::info!(entries = n, open, "journal replayed");
    }
    let mut journal = Journal::open(cfg.journal.as_deref())?;
    if n == 0
        && let Some((h, _)) = &inp.plan
        && let Some(w) = inp.windows.remove(&h.windows_revision)
    {
        journal.append(&Entry::Windows {
            revision: h.windows_revision,
            payload: w,
        })?;
    }

    hb.plan_revision = plan_revision;
    hb.slot = open;
    hb.set(state::READY)?;
    let mut pending: Vec<AlertMsg> = Vec::new();
    let mut per_slot: HashMap<u32, (u32, u32)> = HashMap::new();
    let mut ctx = Ctx {
        arrived: HashMap::new(),
        decisions_out: &mut decisions_out,
        updates_out: &mut updates_out,
        update_routes_out: &mut update_routes_out,
        journal: &mut journal,
        plan_revision,
        backlog: if cfg.realtime {
            cfg.backlog
        } else {
            Backlog::Sequential
        },
        pool: match (cfg.realtime, cfg.backlog) {
            (true, Backlog::Prefetch) => Some(backlog_pool(Backlog::Prefetch)?),
            (true, Backlog::Lookahead) => Some(backlog_pool(Backlog::Lookahead)?),
            _ => None,
        },
        pb: Arc::clone(&pb),
        prefetched: PrefetchStats::default(),
    };
    let mut look = Lookahead::new();
    let mut spin = fortune_interfaces::Spin::new(cfg.spin);
    let mut connected_at = Instant::now();
    let mut received: HashMap<u32, std::collections::HashSet<u32>> = HashMap::new();
    for (id, m) in &seen {
        received
            .entry(msg_to_alert(m).due_slot(sc.params.t0))
            .or_default()
            .insert(*id);
    }
    let mut closes: Vec<fortune_interfaces::ClockMsg> = Vec::new();
    let mut replans: BTreeMap<u32, Replanned> = BTreeMap::new();
    let due = |b: u32| replan_lands(sc, replan_every, replan_lag, b);
    // The boundary the fleet last said it is at: a restarted fleet resumes
    // at a boundary this adjuster may have closed already.
    let mut fleet_open = open;
    loop {
        replans_in.clear_events();
        while let Some(s) = replans_in.receive()? {
            let mut replan = None;
            let _ = g_replans.judge(
                &s.user_header().header,
                || match crate::routes::replan_from_msg(
                    sc,
                    loaded.hash,
                    Some(&pb),
                    s.user_header(),
                    s.payload(),
                ) {
                    Ok(r) => {
                        replan = Some(r);
                        Ok(())
                    }
                    Err(e) => Err(Refusal::invalid(format!("re-plan: {e}"))),
                },
            );
            // One adopted before a restart comes again from the history.
            if let Some(r) = replan.filter(|r| r.revision > ctx.plan_revision) {
                replans.insert(r.slot, r);
            }
        }
        // Real time: a re-plan for the open boundary is adopted as soon as
        // it is here (the mission is at that boundary already, and the
        // fleet adopts it there before it applies the boundary's paths), so
        // the alerts held for it wait for the planner, not for the close.
        if cfg.realtime
            && let Some(r) = replans.remove(&open)
        {
            advance_to(&mut mission, open);
            adopt_replan(&mut mission, r, &mut ctx, &mut hb)?;
            adopted = Some(open);
        }
        fleet_in.clear_events();
        while let Some(s) = fleet_in.receive()? {
            let h = s.user_header();
            if g_fleet.admit(&h.header, || check::fleet(sc, h, s.payload()))
                && h.phase != phase::DONE
            {
                open = open.max(h.open);
                fleet_open = h.open;
            }
        }
        alerts_in.clear_events();
        while let Some(s) = alerts_in.receive()? {
            let m = *s;
            let mut code = None;
            let verdict = g_alerts.judge(&m.header, || {
                check::alert(sc, &m).map_err(|(c, r)| {
                    code = Some(c);
                    r
                })
            });
            match verdict {
                Ok(()) => {}
                // The sender learns why; the mission never sees it.
                Err(Refusal::Schema { .. }) => {
                    ctx.reject(&m, open, reason::SCHEMA_MISMATCH)?;
                    continue;
                }
                Err(Refusal::Invalid(_)) if code.is_some() => {
                    ctx.reject(&m, open, code.unwrap_or(reason::BAD_VALUE))?;
                    continue;
                }
                // A replay was answered when it was new.
                Err(_) => continue,
            }
            match seen.get(&m.id) {
                Some(prev) if !same_alert(prev, &m) => ctx.reject(&m, open, reason::ID_CONFLICT)?,
                Some(_) => {
                    if let Some(rec) = mission.decided(AlertId(m.id)).cloned() {
                        // A re-send: the same decision again, and its paths
                        // while its boundary is still open or not yet flown
                        // by the fleet (one that restarted from its journal).
                        let again = Decided {
                            updates: if rec.slot >= open.min(fleet_open) {
                                mission.path_updates(&rec)
                            } else {
                                Vec::new()
                            },
                            record: rec,
                            repeat: true,
                        };
                        ctx.publish(&again, &m.header, Timing::default())?;
                    } // else: still pending (a duplicate send); one decision follows.
                }
                None => {
                    seen.insert(m.id, m);
                    received
                        .entry(msg_to_alert(&m).due_slot(sc.params.t0))
                        .or_default()
                        .insert(m.id);
                    ctx.arrived.insert(m.id, now_ns());
                    pending.push(m);
                }
            }
        }
        // Alerts for a boundary where a re-plan lands wait for it and are
        // decided on it (without the re-plan's arrival, at the close).
        if cfg.realtime && !pending.is_empty() && (!due(open) || adopted == Some(open)) {
            // A boundary close that arrives meanwhile is answered first: the
            // fleet waits for it, the queued alerts can wait for the next
            // boundary.
            let n = ctx.decide_all(&mut mission, &mut look, &mut pending, open, &|| {
                clock_in.has_samples()
            })?;
            let e = per_slot.entry(open).or_default();
            e.0 += n.0;
            e.1 += n.1;
        }
        clock_in.clear_events();
        while let Some(c) = clock_in.receive()? {
            if g_clock.admit(&c.header, || check::clock(sc, &c)) {
                closes.push(*c);
            }
        }
        // A close names how many alerts were sent for its boundary: one that
        // overtook some of them waits until they are all here.
        let ready: Vec<fortune_interfaces::ClockMsg> = {
            let mut r = Vec::new();
            closes.retain(|c| {
                let have = received.get(&c.slot).map_or(0, |s| s.len()) as u32;
                // A boundary that re-plans is decided on the re-plan.
                let planned =
                    !due(c.slot) || replans.contains_key(&c.slot) || adopted == Some(c.slot);
                if c.slot < open || (have >= c.alerts && planned) {
                    r.push(*c);
                    false
                } else {
                    true
                }
            });
            r
        };
        for c in ready {
            let b = c.slot;
            if b >= open
                && let Some(r) = replans.remove(&b)
            {
                advance_to(&mut mission, b);
                adopt_replan(&mut mission, r, &mut ctx, &mut hb)?;
            }
            if b >= open {
                // Lock-step: the close ends this boundary's batch, and so
                // does one that names its alerts in real time (the
                // injector's of take-off: the queue holds just those).
                // Otherwise, in real time, alerts still queued missed
                // boundary b and are decided at the next one, after the
                // fleet has its answer — but at a boundary that adopted a
                // re-plan they were held for it and are decided now.
                if (!cfg.realtime || due(b) || c.alerts > 0) && !pending.is_empty() {
                    let n = ctx.decide_all(&mut mission, &mut look, &mut pending, b, &|| false)?;
                    let e = per_slot.entry(b).or_default();
                    e.0 += n.0;
                    e.1 += n.1;
                }
                ctx.journal.append(&Entry::Close { slot: b })?;
                open = b + 1;
            }
            // A close of an earlier boundary is a retry: answer it again.
            let (decided, updates) = per_slot.get(&b).copied().unwrap_or((0, 0));
            done_out.send(SlotDoneMsg {
                slot: b,
                decided,
                updates,
                ..Default::default()
            })?;
            hb.slot = open;
        }
        if cfg.realtime {
            // Move the fleet state to the open boundary now, while idle,
            // rather than in front of its first alert (it is the state that
            // alert is decided on either way), and copy the lookahead's
            // replica if an accepted alert put it out of step.
            advance_to(&mut mission, open);
            if ctx.backlog == Backlog::Lookahead && pending.is_empty() {
                mission.prepare_lookahead(&mut look);
            }
        }
        if fortune_wire::gate::control_requests(&control, &mut g_control)?.shutdown {
            break;
        }
        if connected_at.elapsed() >= Duration::from_millis(100) {
            // A restarted fleet gets the decisions and paths it missed from
            // the topics' history, handed over here or on the next send.
            connected_at = Instant::now();
            ctx.decisions_out.update_connections();
            ctx.updates_out.update_connections();
            ctx.update_routes_out.update_connections();
            done_out.update_connections();
        }
        hb.tick()?;
        // Latency mode: poll for the adaptive window, then block.
        let idle_from = Instant::now();
        let polled = spin.poll(|| alerts_in.has_samples() || clock_in.has_samples());
        let wake = if polled {
            Wake::Activity
        } else {
            fortune_interfaces::wait(&ws, Duration::from_millis(200))?
        };
        spin.idle(idle_from.elapsed());
        if wake == Wake::Terminate {
            break;
        }
    }
    if !cfg.spin.is_zero() {
        tracing::info!(
            hits = spin.hits,
            misses = spin.misses,
            window_us = spin.window().as_micros() as u64,
            "latency-mode polls"
        );
    }
    if ctx.backlog == Backlog::Lookahead {
        let l = look.stats;
        tracing::info!(
            rounds = l.rounds,
            by_adjuster = l.by_adjuster,
            by_replica = l.by_replica,
            dropped = l.dropped,
            taken_over = l.taken_over,
            copies = l.copies,
            copy_us = l.copy_ns / 1000,
            catch_ups = l.catch_ups,
            catch_up_us = l.catch_up_ns / 1000,
            "backlog lookahead"
        );
    }
    if ctx.backlog == Backlog::Prefetch {
        let p = ctx.prefetched;
        tracing::info!(
            laid_out = p.laid_out,
            bounds = p.bounds_found,
            leg_hits = p.leg_hits,
            leg_misses = p.leg_misses,
            bound_hits = p.bound_hits,
            bound_misses = p.bound_misses,
            "backlog prefetch"
        );
    }
    hb.set(state::STOPPING)?;
    fortune_wire::gate::log_summary();
    tracing::info!("stopped");
    Ok(())
}

/// One thread for the backlog. The prefetch's runs at idle priority: it
/// computes ahead on a CPU nothing else wants, and gives way to the
/// injector, the fleet and the decisions themselves on a 2-core ground
/// station. The lookahead's decides alerts whose answers are kept, so it
/// keeps normal priority.
fn backlog_pool(mode: Backlog) -> Result<rayon::ThreadPool> {
    let idle = mode == Backlog::Prefetch;
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .thread_name(move |_| format!("adjust-{mode}"))
        .start_handler(move |_| {
            if idle && let Err(e) = fortune_interfaces::spin::only_when_idle() {
                tracing::warn!("the prefetch thread keeps normal priority: {e}");
            }
        })
        .build()
        .with_context(|| format!("starting the {mode} thread"))
}

/// Where a decision's time went on the adjuster (the injector splits the
/// end-to-end latency with it).
#[derive(Clone, Copy, Debug, Default)]
struct Timing {
    received_ns: u64,
    queued_ns: u64,
    compute_ns: u64,
}

struct Ctx<'a, S: Transport> {
    /// When each pending alert was taken off the wire.
    arrived: HashMap<u32, u64>,
    decisions_out: &'a mut fortune_interfaces::Out<S, DecisionMsg, ()>,
    updates_out: &'a mut fortune_interfaces::Out<S, [SegmentMsg], UpdateHeader>,
    update_routes_out: &'a mut fortune_interfaces::Out<S, [RouteStepMsg], UpdateHeader>,
    journal: &'a mut Journal,
    plan_revision: u64,
    /// How a backlog is decided, and the thread that helps (none when
    /// sequential).
    backlog: Backlog,
    pool: Option<rayon::ThreadPool>,
    /// Shared with the prefetch's thread.
    pb: Arc<Problem>,
    prefetched: PrefetchStats,
}

impl<S: Transport> Ctx<'_, S> {
    fn reject(&mut self, m: &AlertMsg, open: u32, code: u32) -> Result<()> {
        tracing::warn!(
            alert = m.id,
            reason = reason::name(code),
            "alert rejected on the wire"
        );
        self.decisions_out.send(DecisionMsg {
            alert: m.id,
            slot: open,
            code,
            delta_j: opt_to_wire(None),
            alert_sent_ns: m.header.sent_ns,
            alert_seq: m.header.seq,
            refused_on_wire: 1,
            ..Default::default()
        })?;
        Ok(())
    }

    /// Decide `pending` at boundary `now` in the method's order until
    /// `interrupt` says stop (the rest stays pending); returns (decisions,
    /// updates).
    fn decide_all<'m>(
        &mut self,
        mission: &mut Mission<'m>,
        look: &mut Lookahead<'m>,
        pending: &mut Vec<AlertMsg>,
        now: u32,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<(u32, u32)> {
        let batch: HashMap<u32, AlertMsg> = pending.drain(..).map(|m| (m.id, m)).collect();
        let mut order: Vec<fortune_model::Alert> = batch.values().map(msg_to_alert).collect();
        mission.decision_order(&mut order);
        advance_to(mission, now);
        // A backlog: the decisions are sequential, the legs they need are
        // not (the prefetch stops when the last is decided).
        if self.backlog == Backlog::Prefetch
            && let Some(pool) = &self.pool
            && order.len() > 1
            && let Some(job) = mission.prefetch(&order)
        {
            let pb = Arc::clone(&self.pb);
            pool.spawn(move || job.run(&pb));
        }
        let mut n = (0, 0);
        if self.backlog == Backlog::Lookahead
            && order.len() > 1
            && let Some(pool) = self.pool.take()
        {
            // A decision's compute is the time from when it could begin
            // (its arrival, or the one before it handed out) to its
            // answer: on two threads they overlap.
            let mut last = now_ns();
            let mut failed = None;
            let decided = mission
                .decide_backlog(&order, look, &pool, &mut |a, d| {
                    // After a failed answer the adjuster stops; those still
                    // handed out are not answered (nor journaled).
                    if failed.is_some() {
                        return false;
                    }
                    let m = &batch[&a.id.0];
                    let received_ns = self.arrived.remove(&m.id).unwrap_or(0);
                    let begun = received_ns.max(last);
                    let timing = Timing {
                        received_ns,
                        queued_ns: begun.saturating_sub(received_ns),
                        compute_ns: now_ns().saturating_sub(begun),
                    };
                    n.0 += 1;
                    n.1 += u32::from(d.record.accepted());
                    if let Err(e) = self.answer(m, d, now, timing) {
                        failed.get_or_insert(e);
                        return false;
                    }
                    last = now_ns();
                    !interrupt()
                })
                .map_err(|e| anyhow::anyhow!("deciding a backlog of {}: {e}", order.len()));
            self.pool = Some(pool);
            if let Some(e) = failed {
                return Err(e);
            }
            let decided = decided?;
            pending.extend(order[decided..].iter().map(|a| batch[&a.id.0]));
            return Ok(n);
        }
        for (k, a) in order.iter().enumerate() {
            if k > 0 && interrupt() {
                pending.extend(order[k..].iter().map(|a| batch[&a.id.0]));
                break;
            }
            let m = &batch[&a.id.0];
            let received_ns = self.arrived.remove(&m.id).unwrap_or(0);
            let started_ns = now_ns();
            let clock = Instant::now();
            let d = mission
                .decide(a)
                .map_err(|e| anyhow::anyhow!("deciding alert {}: {e}", m.id))?;
            let timing = Timing {
                received_ns,
                queued_ns: started_ns.saturating_sub(received_ns),
                compute_ns: clock.elapsed().as_nanos() as u64,
            };
            n.0 += 1;
            if d.record.accepted() {
                n.1 += 1;
            }
            self.answer(m, &d, now, timing)?;
        }
        if let Some(st) = mission.end_prefetch() {
            self.prefetched += st;
        }
        Ok(n)
    }

    /// Journal a decision taken at `now`, then publish it.
    fn answer(&mut self, m: &AlertMsg, d: &Decided, now: u32, timing: Timing) -> Result<()> {
        self.journal.append(&Entry::Decide {
            id: m.id,
            x: m.x,
            y: m.y,
            h: m.h,
            start: m.start,
            end: m.end,
            data: m.data_mbit,
            reward: m.reward,
            now,
        })?;
        self.publish(d, &m.header, timing)
    }

    /// Publish a decision (an accepted one's new routes and paths first, so
    /// the fleet has them when it sees the decision).
    fn publish(&mut self, d: &Decided, alert: &Header, t: Timing) -> Result<()> {
        let rec = &d.record;
        if !d.updates.is_empty() {
            let mut uavs = [0u32; MAX_GROUP];
            let n = d.updates.len().min(MAX_GROUP);
            for (slot, u) in uavs.iter_mut().zip(&d.updates) {
                *slot = u.uav.0;
            }
            let header = UpdateHeader {
                slot: rec.slot,
                alert: rec.alert.0,
                n_uavs: n as u32,
                uavs,
                plan_revision: self.plan_revision,
                ..Default::default()
            };
            let routes: Vec<_> = d.updates[..n].iter().map(|u| u.route.clone()).collect();
            self.update_routes_out
                .send_slice(header, &routes_to_msgs(&routes))?;
            let segs: Vec<SegmentMsg> = d.updates[..n]
                .iter()
                .flat_map(|u: &PathUpdate| u.segments.iter().map(|s| segment_to_msg(u.uav, s)))
                .collect();
            self.updates_out.send_slice(header, &segs)?;
        }
        let mut m = decision_to_msg(rec);
        m.compute_ns = t.compute_ns;
        m.received_ns = t.received_ns;
        m.queued_ns = t.queued_ns;
        m.alert_sent_ns = alert.sent_ns;
        m.alert_seq = alert.seq;
        m.repeat = d.repeat as u32;
        self.decisions_out.send(m)?;
        tracing::debug!(
            alert = rec.alert.0,
            slot = rec.slot,
            accepted = rec.accepted(),
            compute_us = t.compute_ns as f64 / 1e3,
            "decided"
        );
        Ok(())
    }
}
