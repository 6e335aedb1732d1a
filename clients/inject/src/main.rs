//! fortune-inject: feeds Type-III alerts into a running deployment and
//! reports, per alert, the end-to-end latency from its send timestamp to
//! the arrival of its decision; with `--observations` it also replays the
//! mission day's Type-II counts on the same slot clock.

mod fuzz;

use anyhow::{Context, Result};
use clap::Parser;
use fortune_interfaces::{
    AlertMsg, ClockMsg, DecisionMsg, Header, ObservationMsg, SCHEMA_VERSION, Wake, clock, now_ns,
    phase, reason, role,
};
use fortune_model::alerts::random_alert;
use fortune_model::observations::{DueObservation, replay_schedule};
use fortune_model::{Alert, AlertId, Scenario};
use fortune_wire::convert::alert_to_msg;
use fortune_wire::gate::{Gate, check};
use fortune_wire::service::{self as common, CommonArgs, bad};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// FORTUNE alert injector. Sends Type-III alerts — from a JSONL file (one
/// alert per line: id, x, y, h, start, end, data, reward), the scenario's
/// own alerts, or a seeded Poisson stream — waits for every decision and
/// prints a JSON report: counts, missing or duplicate decisions, and
/// latency percentiles (µs), and their split into transport (the alert's hop
/// and the decision's), queueing on the adjuster, decision compute (for
/// accepted and rejected alerts separately) and publishing.
#[derive(Parser)]
#[command(name = "fortune-inject", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Alerts from this JSONL file (ids renumbered 0.. in id order, as
    /// `fortune mission --alerts`). Default: the scenario's alerts.
    #[arg(long, value_name = "FILE", conflicts_with = "rate")]
    alerts: Option<PathBuf>,
    /// Lock-step: send the alerts of boundary b when the fleet reaches b,
    /// then close b (SPEC §5). Without it alerts are sent as the open
    /// boundary reaches their first slot, and only take-off is closed (the
    /// fleet's clock starts on the adjuster's answer).
    #[arg(long)]
    lockstep: bool,
    /// Also replay the scenario's mission-day counts (`horizon_counts`) on
    /// fortune/observations, on the alerts' clock (lock-step or real time):
    /// the count of step k of every Type-II PoI at the end of step k, slot
    /// boundary (k+1)·slots_per_step (the steps that ended before take-off
    /// at take-off), before that boundary's alerts.
    #[arg(long, conflicts_with_all = ["rate", "probe_bad"])]
    observations: bool,
    /// With --observations: first send one count of each malformed kind
    /// (NaN, negative, unknown PoI, a step out of order, another scenario
    /// file's), which every receiver must refuse and log without stopping.
    #[arg(long, requires = "observations")]
    probe_bad_observations: bool,
    /// Poisson stream at this many alerts per second (0: as fast as
    /// possible), open loop: no send waits for a decision.
    #[arg(long, value_name = "PER_S")]
    rate: Option<f64>,
    /// Poisson stream: stop after this many alerts.
    #[arg(long, value_name = "N", requires = "rate")]
    count: Option<u64>,
    /// Poisson stream: stop after this many seconds.
    #[arg(long, value_name = "S", requires = "rate")]
    duration_s: Option<f64>,
    /// Seed of the Poisson stream (arrival times and alert contents).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Poisson stream: the first alert's id (a restarted injector moves on
    /// so that it never reuses an id an earlier instance sent).
    #[arg(long, default_value_t = 0, value_name = "ID", requires = "rate")]
    first_id: u32,
    /// Send one alert of each malformed kind (NaN coordinate, outside the
    /// map, end before start, window already past, foreign schema version)
    /// and report how each was answered.
    #[arg(long, conflicts_with_all = ["rate", "alerts", "lockstep"])]
    probe_bad: bool,
    /// Fuzz the deployment with this seed: publish random messages, each
    /// invalid by construction (another schema version, slice lengths
    /// that disagree with their header, NaN and infinities, ids and slots
    /// out of range, replays of real messages), on every topic a peer can
    /// write, until the mission is over; print how many of each kind went
    /// to each topic. A sound deployment refuses, counts and logs every
    /// one and flies the same mission as without them.
    #[arg(long, value_name = "SEED", conflicts_with_all = ["rate", "alerts", "lockstep", "observations", "probe_bad"])]
    fuzz: Option<u64>,
    /// With --fuzz: messages per second.
    #[arg(
        long,
        default_value_t = 1000.0,
        value_name = "PER_S",
        requires = "fuzz"
    )]
    fuzz_rate: f64,
    /// With --fuzz: stop after this many seconds even if the mission goes on.
    #[arg(long, default_value_t = 600.0, value_name = "S", requires = "fuzz")]
    fuzz_max_s: f64,
    /// Re-send an undecided alert after this long without an answer (an
    /// adjuster may have restarted and lost it): in lock-step a boundary's
    /// undecided alerts and its close; in a Poisson stream each alert on its
    /// own. The adjuster answers a re-send with its first decision.
    #[arg(long, default_value_t = 1000, value_name = "MS")]
    retry_ms: u64,
    /// After the last send, wait this long for outstanding decisions.
    #[arg(long, default_value_t = 30.0, value_name = "S")]
    drain_s: f64,
    /// Give up if the deployment shows no fleet state for this long.
    #[arg(long, default_value_t = 120.0, value_name = "S")]
    connect_s: f64,
    /// Print the JSON report on stdout (else a summary line).
    #[arg(long)]
    json: bool,
    /// Also write the per-alert latencies (CSV: id,accepted,code,latency_us,compute_us).
    #[arg(long, value_name = "FILE")]
    latencies: Option<PathBuf>,
    /// Append one JSON line per alert sent (`{"sent":ID,"t_ns":T}`) and per
    /// decision heard (`{"decided":ID,"t_ns":T,"latency_us":L,"accepted":B}`)
    /// to FILE as they happen (CLOCK_MONOTONIC ns). A killed injector's
    /// lines survive it, so a supervisor can account for every alert sent
    /// across restarts (`fortune bench soak`).
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    #[command(flatten)]
    bridge: fortune_wire::bridge::BridgeArgs,
}

/// What became of one alert.
#[derive(Clone, Debug, Default)]
struct Sent {
    /// Of the latest send (a re-send has a header of its own).
    header: Header,
    /// When it was first sent: latency counts from here.
    first_ns: u64,
    msg: AlertMsg,
    boundary: u32,
    decision: Option<(DecisionMsg, u64)>,
    /// Other decisions for it after the first (the adjuster decided twice).
    duplicates: u32,
    /// Its decision sent again (marked as a repeat).
    repeats: u32,
    label: Option<&'static str>,
}

/// The subscriptions (borrowed by the WaitSet for the whole run).
struct Inputs {
    decisions_in: fortune_interfaces::In<fortune_interfaces::Ipc, DecisionMsg, ()>,
    fleet_in: fortune_interfaces::In<
        fortune_interfaces::Ipc,
        [fortune_interfaces::UavStateMsg],
        fortune_interfaces::FleetHeader,
    >,
    done_in: fortune_interfaces::In<fortune_interfaces::Ipc, fortune_interfaces::SlotDoneMsg, ()>,
}

struct Injector<'i> {
    inp: &'i Inputs,
    sc: &'i Scenario,
    /// Gates of the decisions, fleet state and slot-done inputs.
    gates: [Gate; 3],
    alerts_out: fortune_interfaces::Out<fortune_interfaces::Ipc, AlertMsg, ()>,
    clock_out: fortune_interfaces::Out<fortune_interfaces::Ipc, ClockMsg, ()>,
    /// Only with `--observations` (a publisher takes one of the topic's
    /// few publisher places).
    observations_out: Option<fortune_interfaces::Out<fortune_interfaces::Ipc, ObservationMsg, ()>>,
    observations_sent: u64,
    bad_observations_sent: u64,
    sent: BTreeMap<u32, Sent>,
    /// Last decision sequence number per adjuster instance (gap check).
    seqs: HashMap<u32, u64>,
    seq_gaps: u64,
    unknown: u64,
    /// Latest fleet header seen.
    fleet: Option<fortune_interfaces::FleetHeader>,
    done_slots: std::collections::HashSet<u32>,
    /// Alerts without a decision yet (the Poisson stream's re-sends look
    /// only at these).
    undecided: std::collections::BTreeSet<u32>,
    log: Option<std::fs::File>,
    /// When the alerts' publisher last looked for new subscribers.
    connected_at: Instant,
}

impl Injector<'_> {
    fn send(&mut self, a: &AlertMsg, boundary: u32) -> Result<()> {
        let h = self.alerts_out.send(*a)?;
        let e = self.sent.entry(a.id).or_default();
        let first = e.first_ns == 0;
        if first {
            e.first_ns = h.sent_ns;
        }
        e.header = h;
        e.boundary = boundary;
        e.msg = *a;
        if e.decision.is_none() {
            self.undecided.insert(a.id);
        }
        if first {
            self.log_line(&json!({"sent": a.id, "t_ns": h.sent_ns}))?;
        }
        Ok(())
    }

    fn log_line(&mut self, v: &Value) -> Result<()> {
        use std::io::Write;
        if let Some(f) = &mut self.log {
            // One write per line: a SIGKILL never leaves half a line behind
            // in a buffer (at most a torn tail if the machine goes down).
            f.write_all(format!("{v}\n").as_bytes())
                .context("writing the --log file")?;
        }
        Ok(())
    }

    /// Re-send every alert whose latest send is older than `retry` and that
    /// has no decision yet.
    fn resend_stale(&mut self, retry: Duration) -> Result<()> {
        let now = now_ns();
        let retry_ns = u64::try_from(retry.as_nanos()).unwrap_or(u64::MAX);
        let stale: Vec<(AlertMsg, u32)> = self
            .undecided
            .iter()
            .filter_map(|id| self.sent.get(id))
            .filter(|e| now.saturating_sub(e.header.sent_ns) >= retry_ns)
            .map(|e| (e.msg, e.boundary))
            .collect();
        if !stale.is_empty() {
            tracing::warn!(resend = stale.len(), "no answer; re-sending");
        }
        for (m, b) in stale {
            self.send(&m, b)?;
        }
        Ok(())
    }

    fn send_observations(&mut self, batch: &[ObservationMsg]) -> Result<()> {
        let Some(out) = self.observations_out.as_mut() else {
            return Ok(());
        };
        for o in batch {
            out.send(*o)?;
            self.observations_sent += 1;
        }
        Ok(())
    }

    fn poll(&mut self) -> Result<()> {
        let sc = self.sc;
        self.inp.decisions_in.clear_events();
        while let Some(s) = self.inp.decisions_in.receive()? {
            let at = now_ns();
            let d = *s;
            if !self.gates[0].admit(&d.header, || check::decision(sc, &d)) {
                continue;
            }
            let inst = d.header.instance;
            if let Some(&last) = self.seqs.get(&inst)
                && d.header.seq != last + 1
            {
                self.seq_gaps += d.header.seq.saturating_sub(last + 1);
            }
            self.seqs.insert(inst, d.header.seq);
            match self.sent.get_mut(&d.alert) {
                Some(e) if e.decision.is_none() => {
                    e.decision = Some((d, at));
                    let l = at.saturating_sub(e.first_ns) as f64 / 1e3;
                    self.undecided.remove(&d.alert);
                    self.log_line(&json!({"decided": d.alert, "t_ns": at,
                        "latency_us": l, "accepted": d.accepted()}))?;
                }
                // The adjuster answering a re-send (or a restarted
                // subscriber's history) again: the same decision.
                Some(e) if d.repeat == 1 => e.repeats += 1,
                Some(e) => e.duplicates += 1,
                // Another sender's alert refused on the wire.
                None if d.refused_on_wire == 1 => {}
                None => self.unknown += 1,
            }
        }
        self.inp.fleet_in.clear_events();
        while let Some(s) = self.inp.fleet_in.receive()? {
            let h = s.user_header();
            if self.gates[1].admit(&h.header, || check::fleet(sc, h, s.payload())) {
                self.fleet = Some(*h);
            }
        }
        self.inp.done_in.clear_events();
        while let Some(s) = self.inp.done_in.receive()? {
            if self.gates[2].admit(&s.header, || check::slot_done(sc, &s)) {
                self.done_slots.insert(s.slot);
            }
        }
        // The observations topic keeps the counts in its history for a
        // forecaster that subscribes late (or restarts), the alerts topic
        // its latest alerts for a restarted adjuster or fleet; iceoryx2
        // hands the history over on the publisher's next send or update.
        if let Some(out) = &self.observations_out {
            out.update_connections();
        }
        if self.connected_at.elapsed() >= Duration::from_millis(100) {
            self.connected_at = Instant::now();
            self.alerts_out.update_connections();
        }
        Ok(())
    }

    fn undecided(&self) -> usize {
        self.sent.values().filter(|e| e.decision.is_none()).count()
    }
}

fn main() -> ExitCode {
    let a = Args::parse();
    let _log = common::init_logging("inject");
    common::exit(run(&a))
}

/// The flags' values, checked before the deployment is touched: a value no
/// clock can hold is the user's error (exit 2), never a panic.
fn check_flags(a: &Args) -> Result<()> {
    if let Some(rate) = a.rate {
        common::check_rate("--rate", rate)?;
        if a.count.is_none() && a.duration_s.is_none() {
            return Err(bad("--rate needs --count or --duration-s"));
        }
    }
    if let Some(d) = a.duration_s {
        common::seconds("--duration-s", d, common::MAX_WAIT_S)?;
    }
    common::seconds("--drain-s", a.drain_s, common::MAX_WAIT_S)?;
    if a.fuzz.is_some() {
        if !(a.fuzz_rate.is_finite() && (1.0..=1e6).contains(&a.fuzz_rate)) {
            return Err(bad(format!(
                "--fuzz-rate must be between 1 and 1000000 messages per second, got {}",
                a.fuzz_rate
            )));
        }
        common::seconds("--fuzz-max-s", a.fuzz_max_s, common::MAX_WAIT_S)?;
    }
    common::seconds("--connect-s", a.connect_s, common::MAX_WAIT_S)?;
    // Below 10 ms a re-send would race the adjuster's own answer and flood
    // the alerts topic with copies.
    if !(10..=86_400_000).contains(&a.retry_ms) {
        return Err(bad(format!(
            "--retry-ms must be between 10 and 86400000 (a day), got {}",
            a.retry_ms
        )));
    }
    Ok(())
}

fn run(a: &Args) -> Result<()> {
    check_flags(a)?;
    let loaded = common::load_scenario(&a.common.scenario)?;
    let sc = &loaded.scenario;
    // Before touching the deployment: a scenario that cannot be replayed is
    // the user's input error, whatever is running.
    let replay = if a.observations {
        Some(replay_schedule(sc).map_err(|e| {
            bad(format!(
                "{}: --observations needs the mission day's counts: {e}",
                a.common.scenario.display()
            ))
        })?)
    } else {
        None
    };
    let dep = common::deployment(&a.common.deployment)?;
    // A station on another host: through a bridge of this injector's own,
    // on a deployment of its own (dropped last: after the node).
    let field = a
        .bridge
        .start(dep.name(), Duration::from_secs_f64(a.connect_s))?;
    let dep = match &field {
        Some(b) => common::deployment(&b.deployment)?,
        None => dep,
    };
    let refused = common::join_error(&dep);
    let node = dep
        .node::<fortune_interfaces::Ipc>("inject")
        .map_err(&refused)?;
    let ports = fortune_interfaces::Ports::new(&node, role::INJECT);
    if let Some(seed) = a.fuzz {
        let cfg = fuzz::FuzzConfig {
            seed,
            rate: a.fuzz_rate,
            max_s: a.fuzz_max_s,
            connect_s: a.connect_s,
        };
        let report = fuzz::run(&cfg, sc, loaded.hash, &ports)?;
        if a.json {
            println!("{report}");
        } else {
            println!(
                "fuzz seed {seed}: {} messages sent in {:.1} s (mission over: {})",
                report["sent"], report["duration_s"], report["mission_over"]
            );
        }
        return Ok(());
    }
    let inp = Inputs {
        decisions_in: ports.decisions_in().map_err(&refused)?,
        fleet_in: ports.fleet_in().map_err(&refused)?,
        done_in: ports.slot_done_in().map_err(&refused)?,
    };
    let mut inj = Injector {
        inp: &inp,
        sc,
        gates: [
            Gate::new(inp.decisions_in.topic),
            Gate::new(inp.fleet_in.topic),
            Gate::new(inp.done_in.topic),
        ],
        alerts_out: ports.alerts_out().map_err(&refused)?,
        clock_out: ports.clock_out().map_err(&refused)?,
        observations_out: match replay {
            Some(_) => Some(ports.observations_out().map_err(&refused)?),
            None => None,
        },
        observations_sent: 0,
        bad_observations_sent: 0,
        sent: BTreeMap::new(),
        seqs: HashMap::new(),
        seq_gaps: 0,
        unknown: 0,
        fleet: None,
        done_slots: Default::default(),
        undecided: Default::default(),
        connected_at: Instant::now(),
        log: match &a.log {
            Some(p) => Some(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)
                    .map_err(|e| {
                        bad(format!("{}: cannot open the --log file: {e}", p.display()))
                    })?,
            ),
            None => None,
        },
    };
    let ws = fortune_interfaces::waitset::<fortune_interfaces::Ipc>()?;
    let _g = [
        fortune_interfaces::Ipc::attach(&ws, inp.decisions_in.listener())?,
        fortune_interfaces::Ipc::attach(&ws, inp.fleet_in.listener())?,
        fortune_interfaces::Ipc::attach(&ws, inp.done_in.listener())?,
    ];
    use fortune_interfaces::Transport;
    let wait = |ms: u64| fortune_interfaces::wait(&ws, Duration::from_millis(ms));

    // Counts known at take-off go out at once, before any fleet exists:
    // the take-off forecast of a closed loop is made from them, and there
    // is no fleet before there is a plan (the topic's history keeps them
    // for a forecaster that subscribes later).
    let t0 = sc.params.t0;
    if a.probe_bad_observations
        && let Some(out) = inj.observations_out.as_mut()
    {
        for m in bad_observations(sc) {
            out.send(m)?;
            inj.bad_observations_sent += 1;
        }
    }
    let (early, replay): (Vec<DueObservation>, Vec<DueObservation>) = replay
        .unwrap_or_default()
        .into_iter()
        .partition(|d| d.slot <= t0);
    let early = batches(sc, &[], Some(&early), loaded.hash);
    for b in early.values() {
        inj.send_observations(&b.observations)?;
    }
    let replay = a.observations.then_some(replay);

    // A fleet state means the deployment runs (and tells the open boundary).
    let connect = Instant::now();
    while inj.fleet.is_none() {
        if connect.elapsed().as_secs_f64() > a.connect_s {
            return Err(anyhow::anyhow!(
                "no fleet state on deployment '{}' after {:.0} s: is it running?",
                dep.name(),
                a.connect_s
            ));
        }
        if wait(50)? == Wake::Terminate {
            return Ok(());
        }
        inj.poll()?;
    }
    // The streams that do not follow the boundaries close take-off first
    // (a mission that ends meanwhile ends them at once).
    if (a.probe_bad || a.rate.is_some())
        && let Answer::Terminated =
            close_take_off(&mut inj, t0, Duration::from_millis(a.retry_ms), &ws)?
    {
        return Ok(());
    }
    let started = Instant::now();
    let mut terminated = false;
    if a.probe_bad {
        // A window that is already past needs a boundary behind us.
        while inj
            .fleet
            .is_some_and(|f| f.open < sc.params.t0 + 2 && f.phase != phase::DONE)
        {
            if wait(50)? == Wake::Terminate {
                return Ok(());
            }
            inj.poll()?;
        }
        probe_bad(&mut inj, sc)?;
    } else if let Some(rate) = a.rate {
        terminated = poisson(&mut inj, sc, a, rate, &ws)?;
    } else {
        let alerts = match &a.alerts {
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| bad(format!("{}: cannot read alert file: {e}", path.display())))?;
                let (lines, bad_lines) = fortune_model::alerts::parse_alert_lines(&text);
                for e in &bad_lines {
                    eprintln!(
                        "{}:{}: alert rejected: {}",
                        path.display(),
                        e.line,
                        e.reason
                    );
                }
                fortune_model::alerts::alerts_from_lines(&lines)
            }
            None => sc.alerts.clone(),
        };
        let by_slot = batches(sc, &alerts, replay.as_deref(), loaded.hash);
        terminated = scheduled(&mut inj, by_slot, sc.params.t0, a, &ws)?;
    }
    let sending_s = started.elapsed().as_secs_f64();
    // Outstanding decisions.
    let drain = Instant::now();
    while !terminated && inj.undecided() > 0 && drain.elapsed().as_secs_f64() < a.drain_s {
        if wait(50)? == Wake::Terminate {
            break;
        }
        inj.poll()?;
        if a.rate.is_some() && inj.fleet.is_none_or(|f| f.phase != phase::DONE) {
            inj.resend_stale(Duration::from_millis(a.retry_ms))?;
        }
    }
    inj.poll()?;
    let report = report(&inj, sending_s);
    if let Some(path) = &a.latencies {
        let mut csv = String::from("id,accepted,code,latency_us,compute_us\n");
        for (id, e) in &inj.sent {
            if let Some((d, at)) = &e.decision {
                csv.push_str(&format!(
                    "{id},{},{},{:.3},{:.3}\n",
                    d.accepted(),
                    reason::name(d.code),
                    at.saturating_sub(e.first_ns) as f64 / 1e3,
                    d.compute_ns as f64 / 1e3
                ));
            }
        }
        std::fs::write(path, csv).with_context(|| format!("writing {}", path.display()))?;
    }
    let missing = report["missing"].as_u64().unwrap_or(0);
    fortune_wire::gate::log_summary();
    if a.json {
        println!("{report}");
    } else {
        println!(
            "{} alerts sent, {} decided ({} accepted), {} missing, {} duplicate decisions; latency p50 {} µs, p99 {} µs",
            report["sent"],
            report["decided"],
            report["accepted"],
            missing,
            report["duplicates"],
            report["latency_us"]["all"]["p50"],
            report["latency_us"]["all"]["p99"]
        );
        if inj.observations_out.is_some() {
            println!("{} counts replayed", inj.observations_sent);
        }
    }
    if missing > 0 {
        return Err(anyhow::anyhow!("{missing} alert(s) got no decision"));
    }
    Ok(())
}

/// What is sent at one slot boundary: the counts that became known there,
/// then the alerts due there (a count is news about the past, so a
/// receiver has it before it decides the boundary's alerts).
#[derive(Clone, Debug, Default, PartialEq)]
struct Batch {
    observations: Vec<ObservationMsg>,
    alerts: Vec<AlertMsg>,
}

/// The replay by slot boundary: alerts at [`Alert::due_slot`] in id order,
/// counts at their [`DueObservation::slot`] in the replay's order (step,
/// then PoI).
fn batches(
    sc: &Scenario,
    alerts: &[Alert],
    replay: Option<&[DueObservation]>,
    scenario_hash: u64,
) -> BTreeMap<u32, Batch> {
    let mut by_slot: BTreeMap<u32, Batch> = BTreeMap::new();
    for al in alerts {
        by_slot
            .entry(al.due_slot(sc.params.t0))
            .or_default()
            .alerts
            .push(alert_to_msg(al));
    }
    for b in by_slot.values_mut() {
        b.alerts.sort_by_key(|m| m.id);
    }
    for d in replay.unwrap_or_default() {
        by_slot
            .entry(d.slot)
            .or_default()
            .observations
            .push(ObservationMsg {
                poi: d.poi.0,
                step: d.step,
                slot: d.slot,
                count: d.count,
                scenario_hash,
                ..Default::default()
            });
    }
    by_slot
}

/// One count of each malformed kind (`--probe-bad-observations`): a
/// receiver that takes any of them has a hole in its checks.
fn bad_observations(sc: &Scenario) -> Vec<ObservationMsg> {
    let q = sc
        .pois
        .iter()
        .find(|p| p.kind == fortune_model::PoiKind::TypeII)
        .map_or(0, |p| p.id.0);
    let ok = ObservationMsg {
        poi: q,
        step: 0,
        count: 1.0,
        ..Default::default()
    };
    vec![
        ObservationMsg {
            count: f64::NAN,
            ..ok
        },
        ObservationMsg { count: -3.0, ..ok },
        ObservationMsg {
            poi: sc.pois.len() as u32 + 7,
            ..ok
        },
        // Before step 0 of this PoI: a gap.
        ObservationMsg { step: 5, ..ok },
        ObservationMsg {
            scenario_hash: 0xdead_beef,
            ..ok
        },
    ]
}

/// The mission is over (the fleet's last state is boundary `T`): the counts
/// of the steps that end with it, and any left behind, are still news to
/// a listener; alerts are not, their windows are past.
fn finish(inj: &mut Injector<'_>, by_slot: &mut BTreeMap<u32, Batch>, last: u32) -> Result<()> {
    while let Some(e) = by_slot.first_entry() {
        if *e.key() > last {
            break;
        }
        let batch = e.remove();
        inj.send_observations(&batch.observations)?;
    }
    Ok(())
}

/// Scenario or file alerts (and replayed counts) at their slots, from
/// take-off `t0` on. Returns whether terminated.
fn scheduled(
    inj: &mut Injector<'_>,
    mut by_slot: BTreeMap<u32, Batch>,
    t0: u32,
    a: &Args,
    ws: &fortune_interfaces::Waiter<fortune_interfaces::Ipc>,
) -> Result<bool> {
    let mut next_slot = t0;
    let retry = Duration::from_millis(a.retry_ms);
    // Real time: alerts due at b go out while b is still open (during slot
    // b − 1), but the count of a step ending at b is news only once the
    // fleet has passed b (no look-ahead): counts wait here until then.
    let mut counts: BTreeMap<u32, Vec<ObservationMsg>> = BTreeMap::new();
    if !a.lockstep {
        for (&b, batch) in &mut by_slot {
            counts.insert(b, std::mem::take(&mut batch.observations));
        }
    }
    loop {
        inj.poll()?;
        let Some(f) = inj.fleet else { continue };
        if f.phase == phase::DONE {
            while let Some(e) = counts.first_entry().filter(|e| *e.key() <= f.slot) {
                inj.send_observations(&e.remove())?;
            }
            finish(inj, &mut by_slot, f.slot)?;
            return Ok(false);
        }
        // Lock-step: the fleet waits at boundary f.slot. Real time: the
        // first boundary still open is f.open.
        let target = if a.lockstep { f.slot } else { f.open };
        while let Some(e) = counts.first_entry().filter(|e| *e.key() < target) {
            inj.send_observations(&e.remove())?;
        }
        while next_slot <= target {
            let b = next_slot;
            let batch = by_slot.remove(&b).unwrap_or_default();
            inj.send_observations(&batch.observations)?;
            for m in &batch.alerts {
                inj.send(m, b)?;
            }
            // Lock-step closes every boundary; real time only take-off,
            // which the fleet holds (phase BOUNDARY) until it is answered.
            if (a.lockstep || f.phase == phase::BOUNDARY) && b == f.slot {
                match close_and_wait(inj, b, &batch.alerts, retry, ws)? {
                    Answer::Decided => {}
                    Answer::Terminated => return Ok(true),
                    Answer::Over(last) => {
                        finish(inj, &mut by_slot, last)?;
                        return Ok(false);
                    }
                }
            }
            next_slot += 1;
        }
        if by_slot.is_empty() && counts.is_empty() && !a.lockstep {
            return Ok(false);
        }
        // Block only when the state seen so far leaves nothing to send (a
        // state that arrived during the last poll has consumed its wake-up).
        let seen = inj.fleet.map(|f| if a.lockstep { f.slot } else { f.open });
        if seen.is_none_or(|t| t < next_slot)
            && fortune_interfaces::wait(ws, Duration::from_millis(200))? == Wake::Terminate
        {
            return Ok(true);
        }
    }
}

/// How a boundary the injector closed ended.
enum Answer {
    /// The adjuster answered it.
    Decided,
    Terminated,
    /// The mission ended (the fleet's last boundary) before an answer.
    Over(u32),
}

/// Close boundary `b`, for which `alerts` were sent, and wait for the
/// adjuster's answer; on silence re-send the undecided ones and the close
/// (the adjuster may have restarted, or subscribed after the first send).
fn close_and_wait(
    inj: &mut Injector<'_>,
    b: u32,
    alerts: &[AlertMsg],
    retry: Duration,
    ws: &fortune_interfaces::Waiter<fortune_interfaces::Ipc>,
) -> Result<Answer> {
    close(inj, b, alerts.len() as u32)?;
    let mut last = Instant::now();
    while !inj.done_slots.contains(&b) {
        if fortune_interfaces::wait(ws, Duration::from_millis(50))? == Wake::Terminate {
            return Ok(Answer::Terminated);
        }
        inj.poll()?;
        if let Some(f) = inj.fleet.filter(|f| f.phase == phase::DONE) {
            return Ok(Answer::Over(f.slot));
        }
        if last.elapsed() >= retry {
            // Counts are not re-sent: the topic is lossless, and a
            // receiver refuses a repeated step.
            let undecided: Vec<AlertMsg> = alerts
                .iter()
                .filter(|m| inj.sent.get(&m.id).is_some_and(|e| e.decision.is_none()))
                .copied()
                .collect();
            tracing::warn!(slot = b, resend = undecided.len(), "no answer; re-sending");
            for m in &undecided {
                inj.send(m, b)?;
            }
            close(inj, b, alerts.len() as u32)?;
            last = Instant::now();
        }
    }
    Ok(Answer::Decided)
}

/// Real time, a stream that does not follow the boundaries (Poisson,
/// probes): close take-off if the fleet holds it, so that its clock starts.
fn close_take_off(
    inj: &mut Injector<'_>,
    t0: u32,
    retry: Duration,
    ws: &fortune_interfaces::Waiter<fortune_interfaces::Ipc>,
) -> Result<Answer> {
    if inj
        .fleet
        .is_some_and(|f| f.phase == phase::BOUNDARY && f.slot == t0)
    {
        close_and_wait(inj, t0, &[], retry, ws)
    } else {
        Ok(Answer::Decided)
    }
}

fn close(inj: &mut Injector<'_>, slot: u32, alerts: u32) -> Result<()> {
    inj.clock_out.send(ClockMsg {
        kind: clock::CLOSE,
        slot,
        alerts,
        ..Default::default()
    })?;
    Ok(())
}

/// Open-loop Poisson stream. Returns whether terminated.
fn poisson(
    inj: &mut Injector<'_>,
    sc: &Scenario,
    a: &Args,
    rate: f64,
    ws: &fortune_interfaces::Waiter<fortune_interfaces::Ipc>,
) -> Result<bool> {
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let exp = if rate > 0.0 {
        Some(rand_distr::Exp::new(rate).map_err(|e| bad(format!("--rate {rate}: {e}")))?)
    } else {
        None
    };
    let start = Instant::now();
    let mut next = Duration::ZERO;
    let mut sent = 0u64;
    let retry = Duration::from_millis(a.retry_ms);
    let mut resent_at = Instant::now();
    loop {
        if a.count.is_some_and(|n| sent >= n) {
            return Ok(false);
        }
        // Ids run out at u32::MAX: the stream ends there.
        let Some(id) = u32::try_from(a.first_id as u64 + sent).ok() else {
            return Ok(false);
        };
        if let Some(d) = a.duration_s
            && start.elapsed().as_secs_f64() >= d
        {
            return Ok(false);
        }
        if let Some(e) = &exp {
            let gap: f64 = rand_distr::Distribution::sample(e, &mut rng);
            // The gap of a valid rate fits a Duration; stop rather than
            // panic if it somehow does not.
            let Some(at) = Duration::try_from_secs_f64(gap)
                .ok()
                .and_then(|g| next.checked_add(g))
            else {
                return Ok(false);
            };
            next = at;
            // Sleep (coarsely) then spin to the send time, draining decisions
            // meanwhile so their queue never fills.
            loop {
                inj.poll()?;
                if resent_at.elapsed() >= retry / 4 {
                    resent_at = Instant::now();
                    inj.resend_stale(retry)?;
                }
                let el = start.elapsed();
                if el >= next {
                    break;
                }
                let left = next - el;
                if left > Duration::from_micros(300) {
                    if fortune_interfaces::wait(ws, left - Duration::from_micros(200))?
                        == Wake::Terminate
                    {
                        return Ok(true);
                    }
                } else {
                    // Yield, not spin: the adjuster this just woke may have
                    // been placed on this CPU.
                    std::thread::yield_now();
                }
            }
        } else {
            inj.poll()?;
            if resent_at.elapsed() >= retry / 4 {
                resent_at = Instant::now();
                inj.resend_stale(retry)?;
            }
        }
        // Nothing decides an alert after the mission.
        if inj.fleet.is_some_and(|f| f.phase == phase::DONE) {
            return Ok(false);
        }
        let open = inj.fleet.map(|f| f.open).unwrap_or(sc.params.t0);
        let m = alert_to_msg(&random_alert(
            &mut rng,
            sc,
            AlertId(id),
            open.min(sc.params.slots.saturating_sub(1)),
        ));
        inj.send(&m, open)?;
        sent += 1;
    }
}

/// One alert of each malformed kind, labelled.
fn probe_bad(inj: &mut Injector<'_>, sc: &Scenario) -> Result<()> {
    let open = inj.fleet.map(|f| f.open).unwrap_or(sc.params.t0);
    let good = Alert {
        id: AlertId(0),
        x: sc.map.width_m / 2.0,
        y: sc.map.height_m / 2.0,
        h: 60.0,
        start: open,
        end: (open + 6).min(sc.params.slots - 1),
        data_mbit: 60.0,
        reward: 5.0,
    };
    let mut cases: Vec<(&'static str, AlertMsg, bool)> = Vec::new();
    let mut m = alert_to_msg(&good);
    m.x = f64::NAN;
    cases.push(("nan_coordinate", m, false));
    let mut m = alert_to_msg(&good);
    m.x = sc.map.width_m + 500.0;
    cases.push(("out_of_map", m, false));
    let mut m = alert_to_msg(&good);
    m.end = m.start.saturating_sub(1);
    m.start += 1;
    cases.push(("end_before_start", m, false));
    let mut m = alert_to_msg(&good);
    m.start = 0;
    m.end = open.saturating_sub(1);
    cases.push(("window_past", m, false));
    let m = alert_to_msg(&good);
    cases.push(("schema_version", m, true));
    for (i, (label, mut m, foreign)) in cases.into_iter().enumerate() {
        m.id = 1_000_000 + i as u32;
        if foreign {
            // A peer of another schema version: the header is its own.
            m.header = Header {
                schema: SCHEMA_VERSION + 1,
                sender: role::INJECT,
                instance: std::process::id(),
                port: 0,
                seq: 0,
                sent_ns: now_ns(),
            };
            inj.alerts_out.send_raw(m)?;
            let e = inj.sent.entry(m.id).or_default();
            e.header = m.header;
            e.first_ns = m.header.sent_ns;
            e.boundary = open;
            e.msg = m;
            inj.undecided.insert(m.id);
        } else {
            inj.send(&m, open)?;
        }
        inj.sent.get_mut(&m.id).expect("just sent").label = Some(label);
    }
    Ok(())
}

fn percentiles(mut v: Vec<f64>) -> Value {
    if v.is_empty() {
        return json!(null);
    }
    v.sort_by(f64::total_cmp);
    let q = |pct: f64| {
        fortune_model::stats::nearest_rank(&v, pct).map(|x| (x * 1000.0).round() / 1000.0)
    };
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    json!({"n": v.len(), "mean": (mean * 1000.0).round() / 1000.0, "p50": q(50.0), "p90": q(90.0), "p99": q(99.0), "p999": q(99.9), "max": q(100.0)})
}

fn report(inj: &Injector, sending_s: f64) -> Value {
    let mut lat = (Vec::new(), Vec::new(), Vec::new());
    let mut comp = (Vec::new(), Vec::new());
    // Where the latency went: the two hops on the wire (alert in, decision
    // back), waiting on the adjuster (behind other alerts, or for the
    // boundary's close), deciding, and publishing the decision's paths.
    // All on CLOCK_MONOTONIC, which every process of the host shares.
    let mut transport = Vec::new();
    let mut alert_hop = Vec::new();
    let mut queueing = Vec::new();
    let mut publish = Vec::new();
    let mut inbound = Vec::new();
    let mut back = Vec::new();
    let mut by_reason: BTreeMap<&str, u64> = BTreeMap::new();
    let mut probes = serde_json::Map::new();
    let mut missing_ids = Vec::new();
    let mut duplicates = 0u64;
    let mut repeats = 0u64;
    for (id, e) in &inj.sent {
        duplicates += e.duplicates as u64;
        repeats += e.repeats as u64;
        let Some((d, at)) = &e.decision else {
            missing_ids.push(*id);
            continue;
        };
        let l = at.saturating_sub(e.first_ns) as f64 / 1e3;
        let c = d.compute_ns as f64 / 1e3;
        lat.0.push(l);
        let us = |ns: u64| ns as f64 / 1e3;
        let hop_back = at.saturating_sub(d.header.sent_ns);
        if d.received_ns > 0 {
            let hop_in = d.received_ns.saturating_sub(e.header.sent_ns);
            alert_hop.push(us(hop_in));
            transport.push(us(hop_in + hop_back));
            queueing.push(us(d.queued_ns));
            let decided = d.received_ns + d.queued_ns + d.compute_ns;
            publish.push(us(d.header.sent_ns.saturating_sub(decided)));
        }
        inbound.push(us(d.header.sent_ns.saturating_sub(e.header.sent_ns)));
        back.push(us(hop_back));
        if d.accepted() {
            lat.1.push(l);
            comp.0.push(c);
        } else {
            lat.2.push(l);
            comp.1.push(c);
        }
        *by_reason.entry(reason::name(d.code)).or_default() += 1;
        if let Some(label) = e.label {
            probes.insert(label.into(), json!(reason::name(d.code)));
        }
    }
    let decided = lat.0.len();
    json!({
        "sent": inj.sent.len(),
        "decided": decided,
        "accepted": lat.1.len(),
        "rejected": lat.2.len(),
        "missing": missing_ids.len(),
        "missing_ids": missing_ids.iter().take(20).collect::<Vec<_>>(),
        "duplicates": duplicates,
        "repeated_decisions": repeats,
        "decision_seq_gaps": inj.seq_gaps,
        "unknown_decisions": inj.unknown,
        "sending_s": sending_s,
        "observations_sent": inj.observations_sent,
        "bad_observations_sent": inj.bad_observations_sent,
        "by_reason": by_reason,
        "probes": probes,
        "latency_us": {"all": percentiles(lat.0), "accepted": percentiles(lat.1), "rejected": percentiles(lat.2)},
        "transport_us": percentiles(transport),
        "alert_hop_us": percentiles(alert_hop),
        "queueing_us": percentiles(queueing),
        "publish_us": percentiles(publish),
        "to_decision_sent_us": percentiles(inbound),
        "return_hop_us": percentiles(back),
        "compute_us": {"accepted": percentiles(comp.0), "rejected": percentiles(comp.1)},
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use fortune_model::presets::{Preset, generate};

    /// The replay rides the alerts' schedule: each boundary carries the
    /// counts of the steps that ended there (all steps before take-off at
    /// take-off) and the alerts due there, in the order sent.
    #[test]
    fn counts_join_the_alert_schedule_at_the_end_of_their_step() {
        let sc = generate(Preset::City, 1, None).unwrap();
        let replay = replay_schedule(&sc).unwrap();
        let plain = batches(&sc, &sc.alerts, None, 7);
        let with = batches(&sc, &sc.alerts, Some(&replay), 7);
        // The alerts are unchanged by the replay.
        for (b, batch) in &plain {
            assert!(batch.observations.is_empty());
            assert_eq!(with[b].alerts, batch.alerts, "boundary {b}");
        }
        let mut n = 0;
        for (b, batch) in &with {
            let mut order = Vec::new();
            for o in &batch.observations {
                assert_eq!(o.slot, *b);
                assert_eq!(o.slot, ((o.step + 1) * 5).max(60), "{o:?}");
                assert_eq!(o.scenario_hash, 7);
                let q = &sc.pois[o.poi as usize];
                let counts = q.observations.as_ref().unwrap().horizon_counts.as_ref();
                assert_eq!(o.count, counts.unwrap()[o.step as usize]);
                order.push((o.step, o.poi));
                n += 1;
            }
            assert!(order.is_sorted(), "boundary {b}: {order:?}");
        }
        assert_eq!(n, 10 * 40);
        assert_eq!(with[&60].observations.len(), 10 * 12);
        assert_eq!(with[&65].observations.len(), 10);
        assert_eq!(with.keys().next_back(), Some(&200));
        assert!(with[&200].alerts.is_empty(), "no alert is due at T");
    }
}
