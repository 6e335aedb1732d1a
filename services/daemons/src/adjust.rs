//! fortune-adjust: plan + fleet state + alerts → path updates and alert
//! decisions (Module C).
//!
//! Lock-step: alerts for boundary `b` are queued until the injector closes
//! `b`, then decided in the method's order at `b`. Real time: each alert is
//! decided on arrival at the first boundary still open; the fleet closes a
//! boundary when it reaches it. Either way "boundary decided" follows the
//! last path update of that boundary on the wire.
//!
//! Every decision is appended to a journal before it is published. A
//! restarted adjuster rebuilds the decoder's routes from the plan's priority
//! vector, replays the journal (the adjuster is deterministic), and answers
//! re-sent alerts with their earlier decision: decisions are idempotent by
//! alert id.

use crate::common::{Heartbeat, Loaded, bad};
use crate::wire::{decision_to_msg, msg_to_alert, msgs_to_windows, same_alert, segment_to_msg};
use anyhow::{Context, Result};
use fortune_adjust::{Adjuster, AdjusterConfig, Decision, DecisionRecord, OnlineMethod};
use fortune_interfaces::{
    AlertMsg, DecisionMsg, Header, MAX_GROUP, Ports, SegmentMsg, SlotDoneMsg, Transport,
    UpdateHeader, Wake, clock, opt_to_wire, phase, reason, role, state,
};
use fortune_model::{AlertId, UavId};
use fortune_plan::decoder::{Decoder, Scratch};
use fortune_plan::route::Route;
use fortune_plan::{Method, Problem, decoder_config};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Clone, Debug)]
pub struct AdjustConfig {
    pub online: OnlineMethod,
    pub seed: u64,
    /// Decide on arrival (real time) instead of at the injector's close.
    pub realtime: bool,
    /// Latency mode: keep polling this long after activity before blocking
    /// (a blocking wake-up costs 15-70 µs on small VMs, a poll ~1 µs).
    pub spin: Duration,
    pub journal: Option<PathBuf>,
    pub adjuster: AdjusterConfig,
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
}

struct Journal {
    file: Option<std::fs::File>,
}

impl Journal {
    fn append(&mut self, e: &Entry) -> Result<()> {
        if let Some(f) = &mut self.file {
            let mut line = serde_json::to_string(e).expect("journal entries serialize");
            line.push('\n');
            // One write per entry: a killed process loses at most the entry
            // being written, and a torn last line is skipped on replay.
            f.write_all(line.as_bytes())
                .context("writing the journal")?;
        }
        Ok(())
    }
}

fn read_journal(path: &PathBuf) -> Result<Vec<Entry>> {
    let f = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(bad(format!("{}: cannot read journal: {e}", path.display()))),
    };
    let mut out = Vec::new();
    for line in std::io::BufReader::new(f).lines() {
        let line = line.context("reading the journal")?;
        match serde_json::from_str(&line) {
            Ok(e) => out.push(e),
            Err(_) => tracing::warn!("torn journal line skipped"),
        }
    }
    Ok(out)
}

/// What the adjuster needs before it can serve: windows, and a plan revision
/// with its priority vector.
struct Inputs {
    windows: Option<crate::wire::Windows>,
    priority: HashMap<u64, Vec<f64>>,
    plan: Option<fortune_interfaces::PlanHeader>,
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
    let priority_in = ports.priority_in()?;
    let plan_in = ports.plan_in()?;
    let fleet_in = ports.fleet_in()?;
    let alerts_in = ports.alerts_in()?;
    let clock_in = ports.clock_in()?;
    let control = ports.control_in()?;
    let mut decisions_out = ports.decisions_out()?;
    let mut updates_out = ports.updates_out()?;
    let mut done_out = ports.slot_done_out()?;
    let ws = fortune_interfaces::waitset::<S>()?;
    let _g = [
        S::attach(&ws, windows_in.listener())?,
        S::attach(&ws, priority_in.listener())?,
        S::attach(&ws, plan_in.listener())?,
        S::attach(&ws, fleet_in.listener())?,
        S::attach(&ws, alerts_in.listener())?,
        S::attach(&ws, clock_in.listener())?,
        S::attach(&ws, control.listener())?,
    ];

    // Phase 1: wait for the plan. Alerts wait in their (lossless) queue.
    let mut inp = Inputs {
        windows: None,
        priority: HashMap::new(),
        plan: None,
    };
    let mut plan_segments = 0usize;
    loop {
        windows_in.clear_events();
        while let Some(s) = windows_in.receive()? {
            let h = s.user_header();
            if h.header.schema_ok() && h.scenario_hash == loaded.hash {
                inp.windows = Some(msgs_to_windows(sc, s.payload()));
            }
        }
        priority_in.clear_events();
        while let Some(s) = priority_in.receive()? {
            if s.user_header().header.schema_ok() {
                inp.priority
                    .insert(s.user_header().revision, s.payload().to_vec());
            }
        }
        plan_in.clear_events();
        while let Some(s) = plan_in.receive()? {
            let h = *s.user_header();
            if !h.header.schema_ok() || h.scenario_hash != loaded.hash {
                tracing::error!("plan for another schema or scenario ignored");
                continue;
            }
            plan_segments = s.payload().len();
            inp.plan = Some(h);
        }
        if let (Some(_), Some(p)) = (&inp.windows, &inp.plan)
            && inp.priority.contains_key(&p.revision)
        {
            break;
        }
        if fortune_interfaces::wait(&ws, Duration::from_millis(50))? == Wake::Terminate {
            return Ok(());
        }
        hb.tick()?;
    }
    let plan_h = inp.plan.expect("checked above");
    let priority = inp
        .priority
        .remove(&plan_h.revision)
        .expect("checked above");
    let method = *Method::ALL
        .get(plan_h.method as usize)
        .ok_or_else(|| bad(format!("plan names unknown method code {}", plan_h.method)))?;
    let tasks = sc.tasks_with_windows(inp.windows.as_ref().expect("checked above"));
    let pb = Problem::new(sc, tasks).map_err(|e| bad(format!("cannot build the problem: {e}")))?;
    let decoder = Decoder::new(&pb, decoder_config(method));
    let decoded = decoder.decode(&priority, &mut Scratch::default());
    if decoded.fitness.to_bits() != plan_h.fitness.to_bits() {
        return Err(anyhow::anyhow!(
            "plan revision {} does not decode to its fitness ({} here, {} published): planner and adjuster disagree on the problem",
            plan_h.revision,
            decoded.fitness,
            plan_h.fitness
        ));
    }
    let routes = Route::from_decoded(&pb, &decoded);
    let mut adj = Adjuster::new(&pb, routes, cfg.online, cfg.adjuster.clone(), cfg.seed);
    tracing::info!(
        revision = plan_h.revision,
        method = %method,
        segments = plan_segments,
        "plan adopted"
    );

    // Phase 2: replay the journal of a predecessor.
    let mut open = sc.params.t0;
    let mut seen: HashMap<u32, AlertMsg> = HashMap::new();
    if let Some(path) = &cfg.journal {
        let entries = read_journal(path)?;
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
                    adj.decide(&msg_to_alert(&m), now);
                    seen.insert(id, m);
                }
                Entry::Close { slot } => open = open.max(slot + 1),
            }
        }
        if n > 0 {
            tracing::info!(entries = n, open, "journal replayed");
        }
    }
    let mut journal = Journal {
        file: match &cfg.journal {
            Some(p) => Some(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)
                    .map_err(|e| bad(format!("{}: cannot open journal: {e}", p.display())))?,
            ),
            None => None,
        },
    };

    hb.plan_revision = plan_h.revision;
    hb.slot = open;
    hb.set(state::READY)?;
    let mut pending: Vec<AlertMsg> = Vec::new();
    let mut per_slot: HashMap<u32, (u32, u32)> = HashMap::new();
    let mut ctx = Ctx {
        decisions_out: &mut decisions_out,
        updates_out: &mut updates_out,
        journal: &mut journal,
        plan_revision: plan_h.revision,
    };
    let mut last_activity = Instant::now();
    let mut received: HashMap<u32, std::collections::HashSet<u32>> = HashMap::new();
    for (id, m) in &seen {
        received
            .entry(m.start.max(sc.params.t0))
            .or_default()
            .insert(*id);
    }
    let mut closes: Vec<fortune_interfaces::ClockMsg> = Vec::new();
    loop {
        fleet_in.clear_events();
        while let Some(s) = fleet_in.receive()? {
            let h = s.user_header();
            if h.header.schema_ok() && h.phase != phase::DONE {
                open = open.max(h.open);
            }
        }
        alerts_in.clear_events();
        let mut any = false;
        while let Some(s) = alerts_in.receive()? {
            any = true;
            let m = *s;
            if !m.header.schema_ok() {
                ctx.reject(&m, open, reason::SCHEMA_MISMATCH)?;
                continue;
            }
            match seen.get(&m.id) {
                Some(prev) if !same_alert(prev, &m) => ctx.reject(&m, open, reason::ID_CONFLICT)?,
                Some(_) => {
                    if let Some(rec) = adj.decided(AlertId(m.id)).cloned() {
                        ctx.publish(&adj, &rec, &m.header, 0, true, rec.slot >= open)?;
                    } // else: still pending (a duplicate send); one decision follows.
                }
                None => {
                    seen.insert(m.id, m);
                    received
                        .entry(m.start.max(sc.params.t0))
                        .or_default()
                        .insert(m.id);
                    pending.push(m);
                }
            }
        }
        if cfg.realtime && !pending.is_empty() {
            // A boundary close that arrives meanwhile is answered first: the
            // fleet waits for it, the queued alerts can wait for the next
            // boundary.
            let n = ctx.decide_all(&mut adj, &mut pending, open, &|| clock_in.has_samples())?;
            let e = per_slot.entry(open).or_default();
            e.0 += n.0;
            e.1 += n.1;
        }
        clock_in.clear_events();
        while let Some(c) = clock_in.receive()? {
            any = true;
            if c.header.schema_ok() && c.kind == clock::CLOSE {
                closes.push(*c);
            }
        }
        // A close names how many alerts were sent for its boundary: one that
        // overtook some of them waits until they are all here.
        let ready: Vec<fortune_interfaces::ClockMsg> = {
            let mut r = Vec::new();
            closes.retain(|c| {
                let have = received.get(&c.slot).map_or(0, |s| s.len()) as u32;
                if c.slot < open || have >= c.alerts {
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
            if b >= open {
                // Lock-step: the close ends this boundary's batch. Real time:
                // alerts still queued missed boundary b and are decided at
                // the next one, after the fleet has its answer.
                if !cfg.realtime && !pending.is_empty() {
                    let n = ctx.decide_all(&mut adj, &mut pending, b, &|| false)?;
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
        control.clear_events();
        let mut stop = false;
        while let Some(c) = control.receive()? {
            stop |= c.header.schema_ok() && c.command == fortune_interfaces::command::SHUTDOWN;
        }
        if stop {
            break;
        }
        if any {
            last_activity = Instant::now();
        }
        hb.tick()?;
        // Latency mode: poll while activity is recent, block otherwise.
        if last_activity.elapsed() < cfg.spin {
            let until = Instant::now() + (cfg.spin - last_activity.elapsed().min(cfg.spin));
            while Instant::now() < until && !alerts_in.has_samples() && !clock_in.has_samples() {
                std::hint::spin_loop();
            }
            if alerts_in.has_samples() || clock_in.has_samples() {
                continue;
            }
        }
        if fortune_interfaces::wait(&ws, Duration::from_millis(200))? == Wake::Terminate {
            break;
        }
    }
    hb.set(state::STOPPING)?;
    tracing::info!("stopped");
    Ok(())
}

struct Ctx<'a, S: Transport> {
    decisions_out: &'a mut fortune_interfaces::Out<S, DecisionMsg, ()>,
    updates_out: &'a mut fortune_interfaces::Out<S, [SegmentMsg], UpdateHeader>,
    journal: &'a mut Journal,
    plan_revision: u64,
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
            ..Default::default()
        })?;
        Ok(())
    }

    /// Decide `pending` at boundary `now` in the method's order until
    /// `interrupt` says stop (the rest stays pending); returns (decisions,
    /// updates).
    fn decide_all(
        &mut self,
        adj: &mut Adjuster<'_>,
        pending: &mut Vec<AlertMsg>,
        now: u32,
        interrupt: &dyn Fn() -> bool,
    ) -> Result<(u32, u32)> {
        let batch: HashMap<u32, AlertMsg> = pending.drain(..).map(|m| (m.id, m)).collect();
        let alerts: Vec<fortune_model::Alert> = batch.values().map(msg_to_alert).collect();
        let order: Vec<fortune_model::Alert> =
            adj.slot_order(&alerts).into_iter().cloned().collect();
        let mut n = (0, 0);
        for (k, a) in order.iter().enumerate() {
            if k > 0 && interrupt() {
                pending.extend(order[k..].iter().map(|a| batch[&a.id.0]));
                break;
            }
            let m = &batch[&a.id.0];
            let clock = Instant::now();
            let rec = adj.decide(a, now);
            let compute_ns = clock.elapsed().as_nanos() as u64;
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
            n.0 += 1;
            if rec.accepted() {
                n.1 += 1;
            }
            self.publish(adj, &rec, &m.header, compute_ns, false, true)?;
        }
        Ok(n)
    }

    /// Publish a decision (and, when accepted and `with_update`, the group's
    /// new paths first, so the fleet has them when it sees the decision).
    fn publish(
        &mut self,
        adj: &Adjuster<'_>,
        rec: &DecisionRecord,
        alert: &Header,
        compute_ns: u64,
        repeat: bool,
        with_update: bool,
    ) -> Result<()> {
        if let Decision::Accepted { group, .. } = &rec.decision
            && with_update
        {
            let mut uavs = [0u32; MAX_GROUP];
            let mut segs = Vec::new();
            for (i, &UavId(m)) in group.iter().enumerate().take(MAX_GROUP) {
                uavs[i] = m;
                segs.extend(
                    adj.segments_of(m as usize)
                        .iter()
                        .map(|s| segment_to_msg(UavId(m), s)),
                );
            }
            self.updates_out.send_slice(
                UpdateHeader {
                    slot: rec.slot,
                    alert: rec.alert.0,
                    n_uavs: group.len().min(MAX_GROUP) as u32,
                    uavs,
                    plan_revision: self.plan_revision,
                    ..Default::default()
                },
                &segs,
            )?;
        }
        let mut d = decision_to_msg(rec);
        d.compute_ns = compute_ns;
        d.alert_sent_ns = alert.sent_ns;
        d.alert_seq = alert.seq;
        d.repeat = repeat as u32;
        self.decisions_out.send(d)?;
        tracing::debug!(
            alert = rec.alert.0,
            slot = rec.slot,
            accepted = rec.accepted(),
            compute_us = compute_ns as f64 / 1e3,
            "decided"
        );
        Ok(())
    }
}
