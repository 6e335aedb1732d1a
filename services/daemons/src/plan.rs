//! fortune-plan: scenario + Type-II windows → offline plan (Module B), and
//! in closed loop the re-plans of what is not yet flown.
//!
//! Plans when the first windows arrive, publishes the routes and then the
//! segments of revision 1 (history 1, for late joiners). Open loop it plans
//! again (revision + 1) on new windows or a `REPLAN` request.
//!
//! Closed loop (`--replan-every`) the planner keeps a replica of
//! the mission — the same state machine as every driver, with the online
//! method as its decider — and advances it with the adjuster's decisions
//! (it re-decides each one; the mission is deterministic, and a decision
//! that comes out differently is logged as a divergence). At each boundary
//! `b` that [`replan_due`] names, once the adjuster has finished boundary
//! `b − 1` and the forecast from the counts seen by `b` is here, it
//! re-plans from the replica, exactly as `fortune mission --replan-every`
//! does in process, adopts the result and publishes it on
//! `fortune/plan/replans`. The adjuster and the fleet wait for it before
//! they decide and fly boundary `b`. With `--replan-lag 1` (real time) the
//! re-plan due at `d` is made once the adjuster has answered `d`, from the
//! replica at `d + 1`, and lands there ([`replan_lands`]): the fleet flies
//! slot `d` meanwhile, and `--replan-wall-ms` caps the re-plan.
//!
//! With `--journal` the closed loop journals the take-off windows, each
//! decision before the replica follows it and each re-plan before it is
//! published. A restarted planner makes the take-off plan again from the
//! journalled windows (same seed and budget ⇒ same plan), replays the
//! journal into a new replica (re-plans are adopted as journalled, not
//! re-made: a wall-clock cap makes them irreproducible), publishes the
//! last re-plan again in case it died before sending it, and hears what
//! it missed from the topics' history.

use crate::common::{Heartbeat, Loaded, bad};
use crate::journal::{Journal, read};
use crate::routes::{method_code, routes_to_msgs};
use crate::wire::{msg_to_alert, msgs_to_sets, plan_to_msgs};
use anyhow::{Context as _, Result};
use fortune_adjust::{AdjusterConfig, OnlineMethod};
use fortune_fleet::mission::{RecordLabels, replan_lands, replan_seed};
use fortune_fleet::{Mission, PlanRevision, Replanned};
use fortune_forecast::live::{slots_per_step, steps_seen};
use fortune_interfaces::{
    AlertMsg, DecisionMsg, PlanHeader, Ports, ReplanHeader, RoutesHeader, Transport, Wake,
    WindowsHeader, role, state,
};
use fortune_model::Scenario;
use fortune_plan::opt::Stopping;
use fortune_plan::route::Route;
use fortune_plan::{Context, Method, PlanOutcome, Problem, Realisations};
use fortune_wire::gate::{Gate, check};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet, VecDeque};
use std::path::PathBuf;
use std::time::Duration;

#[derive(Clone, Debug)]
pub struct PlanConfig {
    pub method: Method,
    pub seed: u64,
    pub stop: Stopping,
    pub threads: Option<usize>,
    /// Closed loop: re-plan period in slots (0: open loop).
    pub replan_every: u32,
    /// Budget of each re-plan (in real time with a wall-clock cap too).
    pub replan_stop: Stopping,
    /// Slots from a re-plan's due boundary to the one it lands at
    /// ([`replan_lands`]): 0 lock-step, 1 real time.
    pub replan_lag: u32,
    /// The adjuster's online method and configuration, for the replica.
    pub online: OnlineMethod,
    pub adjuster: AdjusterConfig,
    /// Closed loop: the journal a restart resumes from.
    pub journal: Option<PathBuf>,
}

/// The stopping rule of `fortune plan` / `fortune mission` for a budget.
pub fn stopping(budget: Option<u64>) -> Result<Stopping> {
    Stopping::with_limits(budget, None).map_err(bad)
}

/// One windows revision as heard.
struct Heard {
    header: WindowsHeader,
    payload: Vec<fortune_interfaces::PoiWindowMsg>,
}

/// One line of the closed loop's journal.
#[derive(Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Entry {
    /// The windows the take-off plan was made on (always the first line).
    TakeOff {
        header: WindowsHeader,
        payload: Vec<fortune_interfaces::PoiWindowMsg>,
    },
    /// A decision of the adjuster's, followed in the replica.
    Follow {
        alert: AlertMsg,
        decision: DecisionMsg,
    },
    /// A re-plan made and adopted in the replica, then published.
    Replan {
        replan: Box<Replanned>,
        windows_revision: u64,
    },
}

/// A journal's take-off windows, checked like windows off the wire: a
/// journal kept from another scenario is the user's mistake.
fn journalled_take_off(
    loaded: &Loaded,
    path: &std::path::Path,
    header: WindowsHeader,
    payload: Vec<fortune_interfaces::PoiWindowMsg>,
) -> Result<Heard> {
    check::windows(&loaded.scenario, loaded.hash, &header, &payload).map_err(|r| {
        bad(format!(
            "{}: its take-off windows are refused: {r}",
            path.display()
        ))
    })?;
    Ok(Heard { header, payload })
}

/// The tasks and realisations `method` plans on from a windows revision
/// (the true windows for a method that does not see forecasts).
fn inputs(
    sc: &Scenario,
    method: Method,
    w: &Heard,
) -> (Vec<fortune_model::Task>, Option<Realisations>) {
    let (planning, real) = msgs_to_sets(sc, &w.payload, w.header.sets);
    if !method.sees_forecast() {
        return (fortune_plan::planning_tasks(sc, method, None), None);
    }
    fortune_plan::plan_input(sc, &planning, real.as_deref())
}

pub fn serve<S: Transport>(
    node: &fortune_interfaces::iceoryx2::prelude::Node<S>,
    loaded: &Loaded,
    cfg: &PlanConfig,
) -> Result<()> {
    let sc = &loaded.scenario;
    let ports = Ports::new(node, role::PLAN);
    let mut hb = Heartbeat::new(&ports)?;
    hb.tick()?;
    let windows_in = ports.windows_in()?;
    let control = ports.control_in()?;
    let mut routes_out = ports.routes_out()?;
    let mut plan_out = ports.plan_out()?;
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = cfg.threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build().context("starting the planner threads")?;
    let ws = fortune_interfaces::waitset::<S>()?;
    let _g1 = S::attach(&ws, windows_in.listener())?;
    let _g2 = S::attach(&ws, control.listener())?;
    // Closed-loop inputs, subscribed before the first plan is published so
    // that no decision can pass unheard.
    let closed = cfg.replan_every > 0 && cfg.method.sees_forecast();
    let loop_ports = if closed {
        Some((
            ports.alerts_in()?,
            ports.decisions_in()?,
            ports.slot_done_in()?,
            ports.replans_out()?,
        ))
    } else {
        None
    };

    let mut windows: Option<Heard> = None;
    let mut windows_revision = 0;
    let mut revision = 0u64;
    let mut replan = false;
    // Only the closed loop has a state worth journalling: open loop, a
    // restart plans on the newest windows again.
    let journal_path = cfg.journal.as_deref().filter(|_| closed);
    let mut replay = match journal_path {
        Some(p) => read::<Entry>(p)?,
        None => Vec::new(),
    }
    .into_iter();
    let resumed = match replay.next() {
        None => false,
        Some(Entry::TakeOff { header, payload }) => {
            let path = journal_path.expect("read from it");
            let w = journalled_take_off(loaded, path, header, payload)?;
            tracing::info!(
                windows_revision = w.header.revision,
                "resuming the closed loop from the journal"
            );
            windows_revision = w.header.revision;
            windows = Some(w);
            replan = true;
            true
        }
        Some(_) => {
            return Err(bad(format!(
                "{}: not a planner journal (its first line is not the take-off windows)",
                journal_path.expect("read from it").display()
            )));
        }
    };
    let mut journal = Journal::open(journal_path)?;
    let receive_windows = receive_windows_fn(&windows_in, loaded);
    let mut g_control = Gate::new(control.topic);
    loop {
        // Resumed, the take-off plan is made again on the journalled windows.
        if !resumed
            && let Some(w) = receive_windows()?
            && w.header.revision != windows_revision
        {
            windows_revision = w.header.revision;
            tracing::info!(
                revision = windows_revision,
                steps = w.header.steps,
                "windows received"
            );
            windows = Some(w);
            replan = true;
        }
        let asked = fortune_wire::gate::control_requests(&control, &mut g_control)?;
        if asked.shutdown {
            break;
        }
        if asked.replan {
            tracing::info!("re-plan requested");
            replan = true;
        }
        if replan && let Some(w) = &windows {
            replan = false;
            hb.set(state::STARTING)?;
            let (tasks, real) = inputs(sc, cfg.method, w);
            // A closed loop re-plans on other task sets over the same legs:
            // the problem then covers every PoI.
            let pb = if closed {
                Problem::for_replanning(sc, tasks)
            } else {
                Problem::new(sc, tasks)
            }
            .map_err(|e| bad(format!("cannot plan this scenario: {e}")))?;
            tracing::info!(method = %cfg.method, tasks = pb.tasks.len(), "planning");
            let ctx = Context {
                realisations: real.as_ref(),
                ..Context::default()
            };
            let out = pool.install(|| {
                fortune_plan::run_in(&pb, cfg.method, cfg.seed, &cfg.stop, ctx, &mut |_| {})
            });
            revision += 1;
            if closed && !resumed {
                journal.append(&Entry::TakeOff {
                    header: w.header,
                    payload: w.payload.clone(),
                })?;
            }
            publish_plan(
                loaded,
                cfg,
                &pb,
                &out,
                revision,
                windows_revision,
                &mut routes_out,
                &mut plan_out,
            )?;
            hb.plan_revision = revision;
            hb.set(state::READY)?;
            if let Some((alerts_in, decisions_in, done_in, replans_out)) = loop_ports {
                let gates = [
                    Gate::new(alerts_in.topic),
                    Gate::new(decisions_in.topic),
                    Gate::new(done_in.topic),
                ];
                let lp = LoopPorts {
                    alerts_in,
                    decisions_in,
                    done_in,
                    replans_out,
                    gates,
                };
                return closed_loop(
                    loaded,
                    cfg,
                    &pool,
                    &ws,
                    &pb,
                    &out,
                    lp,
                    windows.take().expect("windows planned on"),
                    &receive_windows,
                    (&control, &mut g_control),
                    &mut hb,
                    (&routes_out, &plan_out),
                    (replay.collect(), journal),
                );
            }
        }
        match fortune_interfaces::wait(&ws, Duration::from_millis(200))? {
            Wake::Terminate => break,
            Wake::Activity | Wake::Timeout => {}
        }
        routes_out.update_connections();
        plan_out.update_connections();
        hb.tick()?;
    }
    hb.set(state::STOPPING)?;
    fortune_wire::gate::log_summary();
    tracing::info!("stopped");
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn publish_plan<S: Transport>(
    loaded: &Loaded,
    cfg: &PlanConfig,
    pb: &Problem,
    out: &PlanOutcome,
    revision: u64,
    windows_revision: u64,
    routes_out: &mut RoutesOut<S>,
    plan_out: &mut PlanOut<S>,
) -> Result<()> {
    let sc = &loaded.scenario;
    let closed = cfg.replan_every > 0 && cfg.method.sees_forecast();
    let steps = routes_to_msgs(&Route::from_decoded(pb, &out.decoded));
    routes_out.send_slice(
        RoutesHeader {
            revision,
            n_steps: steps.len() as u32,
            n_uavs: sc.uavs.len() as u32,
            scenario_hash: loaded.hash,
            ..Default::default()
        },
        &steps,
    )?;
    let segs = plan_to_msgs(&out.plan);
    plan_out.send_slice(
        PlanHeader {
            revision,
            windows_revision,
            seed: cfg.seed,
            method: method_code(cfg.method),
            n_uavs: sc.uavs.len() as u32,
            n_tasks: pb.tasks.len() as u32,
            n_segments: segs.len() as u32,
            fitness: out.fitness,
            decoder_calls: out.decoder_calls,
            generations: out.generations,
            replan_every: if closed { cfg.replan_every } else { 0 },
            replan_lag: if closed { cfg.replan_lag } else { 0 },
            runtime_ns: out.runtime.as_nanos() as u64,
            scenario_hash: loaded.hash,
            ..Default::default()
        },
        &segs,
    )?;
    tracing::info!(
        revision,
        fitness = out.fitness,
        decoder_calls = out.decoder_calls,
        runtime_s = out.runtime.as_secs_f64(),
        segments = segs.len(),
        "plan published"
    );
    Ok(())
}

type RoutesOut<S> = fortune_interfaces::Out<S, [fortune_interfaces::RouteStepMsg], RoutesHeader>;
type PlanOut<S> = fortune_interfaces::Out<S, [fortune_interfaces::SegmentMsg], PlanHeader>;

struct LoopPorts<S: Transport> {
    alerts_in: fortune_interfaces::In<S, AlertMsg, ()>,
    decisions_in: fortune_interfaces::In<S, DecisionMsg, ()>,
    done_in: fortune_interfaces::In<S, fortune_interfaces::SlotDoneMsg, ()>,
    replans_out: fortune_interfaces::Out<S, [u8], ReplanHeader>,
    /// The gates of the three inputs, in their order.
    gates: [Gate; 3],
}

/// Reads the windows topic: the newest revision, if a new one came.
type ReceiveWindows<'a> = dyn Fn() -> Result<Option<Heard>> + 'a;

fn receive_windows_fn<'a, S: Transport>(
    windows_in: &'a fortune_interfaces::In<S, [fortune_interfaces::PoiWindowMsg], WindowsHeader>,
    loaded: &'a Loaded,
) -> impl Fn() -> Result<Option<Heard>> + 'a {
    // A `Fn` for the closed loop to share: the gate's sequence state lives
    // in a cell.
    let gate = std::cell::RefCell::new(Gate::new(windows_in.topic));
    move || {
        let mut newest = None;
        let mut gate = gate.borrow_mut();
        windows_in.clear_events();
        while let Some(s) = windows_in.receive()? {
            let h = *s.user_header();
            if gate.admit(&h.header, || {
                check::windows(&loaded.scenario, loaded.hash, &h, s.payload())
            }) {
                newest = Some(Heard {
                    header: h,
                    payload: s.payload().to_vec(),
                });
            }
        }
        Ok(newest)
    }
}

/// The closed loop after take-off: follow the adjuster's decisions in the
/// replica, re-plan at every due boundary. Returns when the mission is over
/// or on SIGTERM / `SHUTDOWN`.
#[allow(clippy::too_many_arguments)]
fn closed_loop<S: Transport>(
    loaded: &Loaded,
    cfg: &PlanConfig,
    pool: &rayon::ThreadPool,
    ws: &fortune_interfaces::Waiter<S>,
    base: &Problem,
    off: &PlanOutcome,
    mut lp: LoopPorts<S>,
    take_off: Heard,
    receive_windows: &ReceiveWindows<'_>,
    (control, g_control): (
        &fortune_interfaces::In<S, fortune_interfaces::ControlMsg, ()>,
        &mut Gate,
    ),
    hb: &mut Heartbeat<S>,
    (routes_out, plan_out): (&RoutesOut<S>, &PlanOut<S>),
    (replay, mut journal): (Vec<Entry>, Journal),
) -> Result<()> {
    let sc = &loaded.scenario;
    let labels = RecordLabels {
        offline: cfg.method.to_string(),
        online: cfg.online.to_string(),
        seed: cfg.seed,
    };
    let mut replica = Mission::with_decider(
        sc,
        base,
        PlanRevision::from_outcome(base, off, 1),
        labels,
        cfg.online,
        cfg.adjuster.clone(),
        cfg.seed,
    );
    let sps = slots_per_step(sc);
    let lag = cfg.replan_lag;
    // The boundaries a re-plan lands at; each is made on what was known at
    // `b − lag`.
    let next_due = |after: u32| {
        (after + 1..sc.params.slots).find(|&b| replan_lands(sc, cfg.replan_every, lag, b))
    };
    let mut due = next_due(sc.params.t0);
    let mut alerts: BTreeMap<u32, AlertMsg> = BTreeMap::new();
    let mut decisions: VecDeque<DecisionMsg> = VecDeque::new();
    let mut seen: HashSet<u32> = HashSet::new();
    let mut done: HashSet<u32> = HashSet::new();
    let mut newest = take_off;
    let mut diverged = 0u64;
    // Replay a predecessor's journal: the replica follows what it followed
    // and adopts what it re-planned.
    let n = replay.len();
    let mut last: Option<(Replanned, u64)> = None;
    for e in replay {
        match e {
            Entry::TakeOff { .. } => {
                return Err(anyhow::anyhow!(
                    "replaying the journal: a second take-off line"
                ));
            }
            Entry::Follow { alert, decision } => {
                alerts.insert(alert.id, alert);
                seen.insert(decision.alert);
                follow(&mut replica, &alert, &decision, &mut diverged);
            }
            Entry::Replan {
                replan,
                windows_revision,
            } => {
                let b = replan.slot;
                while replica.slot() < b && !replica.is_over() {
                    replica.advance();
                }
                replica
                    .adopt(&replan)
                    .map_err(|e| anyhow::anyhow!("replaying the journal at boundary {b}: {e}"))?;
                due = next_due(b);
                last = Some((*replan, windows_revision));
            }
        }
    }
    if n > 0 {
        tracing::info!(entries = n, diverged, "journal replayed");
    }
    // It may have died between journalling its last re-plan and sending it.
    if let Some((r, windows_revision)) = &last {
        publish_replan(loaded, &mut lp, r, *windows_revision)?;
        hb.plan_revision = r.revision;
        hb.set(state::READY)?;
    }
    let drain = |alerts: &mut BTreeMap<u32, AlertMsg>,
                 decisions: &mut VecDeque<DecisionMsg>,
                 seen: &mut HashSet<u32>,
                 done: &mut HashSet<u32>,
                 lp: &mut LoopPorts<S>|
     -> Result<()> {
        lp.alerts_in.clear_events();
        while let Some(s) = lp.alerts_in.receive()? {
            if lp.gates[0].admit(&s.header, || check::alert(sc, &s).map_err(|(_, r)| r)) {
                alerts.entry(s.id).or_insert(*s);
            }
        }
        lp.decisions_in.clear_events();
        while let Some(s) = lp.decisions_in.receive()? {
            let d = *s;
            // Refusals on the wire never reached the mission; a repeat is
            // an earlier decision sent again.
            if lp.gates[1].admit(&d.header, || check::decision(sc, &d))
                && d.refused_on_wire == 0
                && d.repeat == 0
                && seen.insert(d.alert)
            {
                decisions.push_back(d);
            }
        }
        lp.done_in.clear_events();
        while let Some(s) = lp.done_in.receive()? {
            if lp.gates[2].admit(&s.header, || check::slot_done(sc, &s)) {
                done.insert(s.slot);
            }
        }
        Ok(())
    };
    loop {
        drain(&mut alerts, &mut decisions, &mut seen, &mut done, &mut lp)?;
        if let Some(w) = receive_windows()? {
            newest = w;
        }
        // Follow the decisions up to the next re-plan.
        let limit = due.unwrap_or(u32::MAX);
        while decisions.front().is_some_and(|d| d.slot < limit) {
            let d = decisions.pop_front().expect("checked");
            let Some(a) = alerts.get(&d.alert).copied() else {
                tracing::error!(
                    alert = d.alert,
                    "decision for an alert never heard; the replica skips it"
                );
                diverged += 1;
                continue;
            };
            journal.append(&Entry::Follow {
                alert: a,
                decision: d,
            })?;
            follow(&mut replica, &a, &d, &mut diverged);
        }
        if let Some(b) = due {
            let steps = steps_seen(sps, b - lag) as u32;
            if done.contains(&(b - 1)) && newest.header.steps == steps {
                // The adjuster sends a boundary's decisions before its done;
                // this pass may have read the decisions first.
                drain(&mut alerts, &mut decisions, &mut seen, &mut done, &mut lp)?;
                if decisions.front().is_some_and(|d| d.slot < b) {
                    continue;
                }
                while replica.slot() < b && !replica.is_over() {
                    replica.advance();
                }
                hb.set(state::STARTING)?;
                let (tasks, real) = inputs(sc, cfg.method, &newest);
                let (r, out) = pool
                    .install(|| {
                        replica.replan(
                            base,
                            tasks,
                            real.as_ref(),
                            cfg.method,
                            replan_seed(cfg.seed, b - lag),
                            &cfg.replan_stop,
                        )
                    })
                    .map_err(|e| anyhow::anyhow!("re-plan at boundary {b}: {e}"))?;
                replica
                    .adopt(&r)
                    .map_err(|e| anyhow::anyhow!("adopting the re-plan at boundary {b}: {e}"))?;
                tracing::info!(
                    slot = b,
                    revision = r.revision,
                    decoder_calls = out.decoder_calls,
                    runtime_s = out.runtime.as_secs_f64(),
                    changed = r.summary.changed.len(),
                    "re-planned"
                );
                journal.append(&Entry::Replan {
                    replan: Box::new(r.clone()),
                    windows_revision: newest.header.revision,
                })?;
                publish_replan(loaded, &mut lp, &r, newest.header.revision)?;
                hb.plan_revision = r.revision;
                hb.set(state::READY)?;
                due = next_due(b);
                continue;
            }
        }
        if fortune_wire::gate::control_requests(control, g_control)?.shutdown {
            break;
        }
        match fortune_interfaces::wait(ws, Duration::from_millis(200))? {
            Wake::Terminate => break,
            Wake::Activity | Wake::Timeout => {}
        }
        routes_out.update_connections();
        plan_out.update_connections();
        // A restarted fleet gets the history of re-plans.
        lp.replans_out.update_connections();
        hb.tick()?;
    }
    hb.set(state::STOPPING)?;
    fortune_wire::gate::log_summary();
    tracing::info!(diverged, "stopped");
    Ok(())
}

/// The replica re-decides the adjuster's decision `d` of `alert` at its
/// slot; a different outcome is counted and logged.
fn follow(replica: &mut Mission<'_>, alert: &AlertMsg, d: &DecisionMsg, diverged: &mut u64) {
    while replica.slot() < d.slot && !replica.is_over() {
        replica.advance();
    }
    match replica.decide(&msg_to_alert(alert)) {
        Ok(mine) if mine.record.accepted() == d.accepted() => {}
        Ok(_) => {
            *diverged += 1;
            tracing::error!(
                alert = d.alert,
                diverged = *diverged,
                "the replica decided this alert otherwise than the adjuster"
            );
        }
        Err(e) => {
            *diverged += 1;
            tracing::error!(
                alert = d.alert,
                diverged = *diverged,
                "the replica cannot decide it: {e}"
            );
        }
    }
}

/// Send a re-plan on `fortune/plan/replans`.
fn publish_replan<S: Transport>(
    loaded: &Loaded,
    lp: &mut LoopPorts<S>,
    r: &Replanned,
    windows_revision: u64,
) -> Result<()> {
    let bytes = serde_json::to_vec(r).expect("a re-plan serializes");
    lp.replans_out.send_slice(
        ReplanHeader {
            slot: r.slot,
            revision: r.revision,
            windows_revision,
            len: bytes.len() as u64,
            scenario_hash: loaded.hash,
            ..Default::default()
        },
        &bytes,
    )?;
    tracing::info!(slot = r.slot, revision = r.revision, "re-plan published");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use fortune_model::presets::{Preset, generate};

    #[test]
    fn a_journal_from_another_scenario_is_refused_with_its_path() {
        let sc = generate(Preset::S1, 4, None).unwrap();
        let loaded = Loaded {
            hash: crate::wire::fnv1a(sc.to_json().as_bytes()),
            scenario: sc,
        };
        let path = std::path::Path::new("/tmp/plan.journal");
        let header = WindowsHeader {
            scenario_hash: loaded.hash ^ 1,
            ..Default::default()
        };
        let e = journalled_take_off(&loaded, path, header, Vec::new())
            .err()
            .expect("refused");
        assert!(e.to_string().contains("/tmp/plan.journal"), "{e}");
        let header = WindowsHeader {
            scenario_hash: loaded.hash,
            ..header
        };
        assert!(journalled_take_off(&loaded, path, header, Vec::new()).is_ok());
    }
}
