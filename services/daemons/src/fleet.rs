//! fortune-fleet: plan + path updates → fleet state every slot, and the
//! mission record at the end (the executor of the online issue, as a
//! process).
//!
//! Lock-step (SPEC §5): at each boundary `b` it publishes the state, waits
//! until the adjuster has decided boundary `b`, applies that boundary's path
//! updates and flies slot `b`. Real time: boundary `b` comes at
//! `(b − t0)·dt / speedup` of wall-clock; the fleet closes it, waits briefly
//! for the adjuster, applies the updates and flies on.

use crate::common::{Heartbeat, Loaded, bad};
use crate::wire::{msg_to_alert, msg_to_decision, msgs_to_paths, msgs_to_plan, state_to_msg};
use anyhow::{Context, Result};
use fortune_fleet::Fleet;
use fortune_fleet::mission::{
    DecisionTiming, MissionRecord, OfflineSummary, RecordLabels, Timings, finish_record,
};
use fortune_interfaces::{
    AlertMsg, ClockMsg, DecisionMsg, FleetHeader, PlanHeader, Ports, SegmentMsg, Transport,
    UpdateHeader, Wake, clock, phase, reason, role, state,
};
use fortune_model::UavId;
use fortune_plan::Method;
use std::collections::{BTreeMap, HashSet};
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

/// Everything heard on the wire during the mission.
#[derive(Default)]
struct Heard {
    alerts: BTreeMap<u32, AlertMsg>,
    decisions: Vec<DecisionMsg>,
    decided: HashSet<u32>,
    updates: Vec<(UpdateHeader, Vec<SegmentMsg>)>,
    applied: HashSet<u32>,
    done: HashSet<u32>,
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
    let alerts_in = ports.alerts_in()?;
    let decisions_in = ports.decisions_in()?;
    let updates_in = ports.updates_in()?;
    let done_in = ports.slot_done_in()?;
    let mut state_out = ports.fleet_out()?;
    let mut clock_out = ports.clock_out()?;
    let ws = fortune_interfaces::waitset::<S>()?;
    let _g = [
        S::attach(&ws, plan_in.listener())?,
        S::attach(&ws, alerts_in.listener())?,
        S::attach(&ws, decisions_in.listener())?,
        S::attach(&ws, updates_in.listener())?,
        S::attach(&ws, done_in.listener())?,
    ];

    // The plan.
    let (plan_h, plan) = loop {
        plan_in.clear_events();
        let mut got: Option<(PlanHeader, Vec<SegmentMsg>)> = None;
        while let Some(s) = plan_in.receive()? {
            let h = *s.user_header();
            if h.header.schema_ok() && h.scenario_hash == loaded.hash {
                got = Some((h, s.payload().to_vec()));
            } else {
                tracing::error!("plan for another schema or scenario ignored");
            }
        }
        if let Some((h, segs)) = got {
            let method = Method::ALL
                .get(h.method as usize)
                .ok_or_else(|| bad(format!("plan names unknown method code {}", h.method)))?;
            let plan = msgs_to_plan(sc, method.name(), Some(h.seed), &segs)
                .map_err(|e| anyhow::anyhow!("plan revision {}: {e}", h.revision))?;
            break (h, plan);
        }
        if fortune_interfaces::wait(&ws, Duration::from_millis(50))? == Wake::Terminate {
            return Ok(None);
        }
        hb.tick()?;
    };
    let method = Method::ALL[plan_h.method as usize];
    tracing::info!(revision = plan_h.revision, method = %method, "plan adopted");
    let mut fleet = Fleet::new(sc, &plan);
    let mut heard = Heard::default();
    hb.plan_revision = plan_h.revision;
    hb.set(state::READY)?;

    let drain = |heard: &mut Heard| -> Result<()> {
        alerts_in.clear_events();
        while let Some(s) = alerts_in.receive()? {
            if s.header.schema_ok() {
                heard.alerts.entry(s.id).or_insert(*s);
            }
        }
        decisions_in.clear_events();
        while let Some(s) = decisions_in.receive()? {
            let d = *s;
            let foreign = matches!(d.code, reason::SCHEMA_MISMATCH | reason::ID_CONFLICT);
            if d.header.schema_ok() && !foreign && heard.decided.insert(d.alert) {
                heard.decisions.push(d);
            }
        }
        updates_in.clear_events();
        while let Some(s) = updates_in.receive()? {
            if s.user_header().header.schema_ok() {
                heard.updates.push((*s.user_header(), s.payload().to_vec()));
            }
        }
        done_in.clear_events();
        while let Some(s) = done_in.receive()? {
            if s.header.schema_ok() {
                heard.done.insert(s.slot);
            }
        }
        Ok(())
    };

    let publish =
        |out: &mut fortune_interfaces::Out<S, [fortune_interfaces::UavStateMsg], FleetHeader>,
         fleet: &Fleet<'_>,
         open: u32,
         ph: u32,
         applied: u32|
         -> Result<()> {
            let st = fleet.state(fleet.slot());
            let msgs: Vec<_> = st.uavs.iter().map(state_to_msg).collect();
            out.send_slice(
                FleetHeader {
                    slot: st.slot,
                    open,
                    phase: ph,
                    n_uavs: msgs.len() as u32,
                    plan_revision: plan_h.revision,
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
        Clock::Realtime { speedup } => Duration::from_secs_f64(p.dt_s / speedup),
    };
    'slots: for b in p.t0..p.slots {
        hb.slot = b;
        match cfg.clock {
            Clock::Lockstep => {
                let paced = Instant::now() + cfg.min_slot;
                publish(
                    &mut state_out,
                    &fleet,
                    b,
                    phase::BOUNDARY,
                    heard.applied.len() as u32,
                )?;
                let mut since = Instant::now();
                loop {
                    drain(&mut heard)?;
                    if heard.done.contains(&b) {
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
                                    &fleet,
                                    b,
                                    phase::BOUNDARY,
                                    heard.applied.len() as u32,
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
                let at = t_mission + slot_len * (b - p.t0);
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
        apply(&mut fleet, &mut heard, sc, b)?;
        if let Clock::Realtime { .. } = cfg.clock {
            publish(
                &mut state_out,
                &fleet,
                b + 1,
                phase::RUNNING,
                heard.applied.len() as u32,
            )?;
        }
        fleet.advance();
        hb.tick()?;
    }
    let mission_s = t_mission.elapsed().as_secs_f64();
    if terminated {
        hb.set(state::STOPPING)?;
        tracing::warn!("terminated before the mission ended; no record written");
        return Ok(None);
    }
    // Every alert heard should be decided; give stragglers a moment.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        drain(&mut heard)?;
        let undecided = heard
            .alerts
            .keys()
            .filter(|id| !heard.decided.contains(id))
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
    let online = &cfg.online;
    let realised = fleet.realised(&format!("{method}+{online}"), Some(plan_h.seed));
    let mut truth = sc.clone();
    truth.alerts = heard.alerts.values().map(msg_to_alert).collect();
    let mut decided = Vec::new();
    let mut timings = Vec::new();
    for d in &heard.decisions {
        let Some(a) = heard.alerts.get(&d.alert) else {
            tracing::error!(
                alert = d.alert,
                "decision for an alert never heard; left out of the record"
            );
            continue;
        };
        let rec = msg_to_decision(d).map_err(|e| anyhow::anyhow!("{e}"))?;
        timings.push(DecisionTiming {
            alert: d.alert,
            accepted: d.accepted(),
            compute_us: d.compute_ns as f64 / 1e3,
        });
        decided.push((rec, msg_to_alert(a)));
    }
    let record = finish_record(
        &truth,
        &RecordLabels {
            offline: method.to_string(),
            online: online.clone(),
            seed: plan_h.seed,
        },
        &plan,
        OfflineSummary {
            method: method.to_string(),
            fitness: plan_h.fitness,
            decoder_calls: plan_h.decoder_calls,
            generations: plan_h.generations,
        },
        decided,
        realised,
        Timings {
            offline_plan_s: plan_h.runtime_ns as f64 / 1e9,
            mission_s,
            decisions: timings,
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
        &fleet,
        p.slots,
        phase::DONE,
        heard.applied.len() as u32,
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
    Ok(Some(record))
}

/// Apply the path updates that take effect at boundary `b`, in the order
/// they were decided; each alert's update once.
fn apply(
    fleet: &mut Fleet<'_>,
    heard: &mut Heard,
    sc: &fortune_model::Scenario,
    b: u32,
) -> Result<()> {
    let updates = std::mem::take(&mut heard.updates);
    for (h, segs) in updates {
        if h.slot > b {
            heard.updates.push((h, segs));
            continue;
        }
        if !heard.applied.insert(h.alert) {
            continue;
        }
        if h.slot < b {
            tracing::error!(
                alert = h.alert,
                slot = h.slot,
                now = b,
                "path update arrived after its boundary; refused"
            );
            continue;
        }
        let paths = msgs_to_paths(sc, &segs)
            .map_err(|e| anyhow::anyhow!("update of alert {}: {e}", h.alert))?;
        for &u in &h.uavs[..(h.n_uavs as usize).min(h.uavs.len())] {
            let path = paths
                .iter()
                .find(|(id, _)| id.0 == u)
                .map(|(_, s)| s.clone())
                .unwrap_or_default();
            fleet
                .apply_update(UavId(u), b, path)
                .map_err(|e| anyhow::anyhow!("update of alert {}: {e}", h.alert))?;
        }
    }
    Ok(())
}
