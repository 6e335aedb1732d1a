//! `fortune up`: the supervisor. Starts the four services as child
//! processes on a deployment of their own, waits until they are ready,
//! feeds the alert stream through the injector, restarts a service that
//! dies, and at the end prints the metrics of the mission record the fleet
//! wrote (the same JSON as `fortune mission`).
//!
//! A restarted fleet resumes from its journal (`--resume`). In lock-step
//! the injector is restarted with it: what the fleet had heard for the
//! boundary it was at died with it, and a new injector re-sends the alerts
//! up to the fleet's boundary, which the adjuster answers again.

use crate::bad;
use anyhow::{Context, Result};
use clap::Args;
use fortune_adjust::Backlog;
use fortune_fleet::mission::MissionRecord;
use fortune_forecast::ForecasterKind;
use fortune_interfaces::iceoryx2::prelude::*;
use fortune_interfaces::{Deployment, Ports, phase, role, state};
use fortune_lab::report::{MissionSummary, UpReport};
use fortune_services::args::{AdjustArgs, FleetArgs, ForecastArgs, LoopArgs, PlanArgs};
use fortune_services::common::CommonArgs;
use fortune_wire::gate::{Gate, check};
use std::collections::{BTreeMap, HashMap};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

#[derive(Args, Clone)]
pub struct UpArgs {
    /// Scenario file (JSON).
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// Offline method: fortune, es2a, ssa, ga, pso, disg, pureon.
    #[arg(long, default_value = "fortune")]
    pub offline: fortune_plan::Method,
    /// Online method: greedy, dist, reward, random, none.
    #[arg(long, default_value = "greedy")]
    pub online: fortune_adjust::OnlineMethod,
    /// Type-II windows from: transformer, lstm, seasonal_naive, persistence,
    /// oracle. Default: transformer when every Type-II PoI has
    /// observations, else oracle.
    #[arg(long, value_enum)]
    pub forecast: Option<ForecasterKind>,
    /// Folder with transformer.onnx / lstm.onnx (default: embedded models).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// Plan on the expected reward over K window realisations sampled from
    /// the calibrated forecast (0: on the point forecast's windows).
    #[arg(long, value_name = "K", default_value_t = fortune_forecast::live::DEFAULT_SAMPLES)]
    pub samples: usize,
    /// Closed loop: re-plan what is not yet flown every SLOTS slots (5 = at
    /// each new count) from the counts the injector replays (the scenario's
    /// observations.horizon_counts, a step seen at its end); 0: plan once.
    /// Default: 5 where the scenario has those counts (as `fortune
    /// mission`), else plan once. Lock-step waits for each re-plan; in real
    /// time the fleet flies on and a re-plan made on the counts seen at
    /// boundary b takes effect at b + 1 (`fortune mission --replan-lag 1`).
    #[arg(long, value_name = "SLOTS")]
    pub replan_every: Option<u32>,
    /// Decoder-call budget of each re-plan.
    #[arg(long, value_name = "CALLS", default_value_t = PlanArgs::REPLAN_BUDGET)]
    pub replan_budget: u64,
    /// Real time, closed loop: stop each re-plan after this many ms, so that
    /// it lands before its boundary (default: a third of a slot's
    /// wall-clock, which also leaves room for the forecast).
    #[arg(long, value_name = "MS", requires = "realtime")]
    pub replan_wall_ms: Option<u64>,
    /// Closed loop: a re-plan due at boundary b takes effect at b + LAG
    /// (default: 0 in lock-step, 1 in real time, which needs 1: the count
    /// of the step ending at b is only sent once the fleet has passed b).
    /// `--lockstep --replan-lag 1` replays a real-time loop's rule
    /// deterministically (= `fortune mission --replan-lag 1`).
    #[arg(long, value_name = "LAG", value_parser = clap::value_parser!(u32).range(0..=1))]
    pub replan_lag: Option<u32>,
    /// Closed loop: the injector first sends one malformed count of each
    /// kind, which the forecaster must refuse and log (a check of the
    /// deployment's input checks).
    #[arg(long, requires = "replan_every")]
    pub probe_bad_observations: bool,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Planner budget in decoder calls (default: the SPEC's).
    #[arg(long, value_name = "CALLS")]
    pub budget: Option<u64>,
    /// Planner threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Lock-step clock (the default): deterministic, same record as
    /// `fortune mission`.
    #[arg(long, conflicts_with = "realtime")]
    pub lockstep: bool,
    /// Real-time clock: a slot lasts dt / --speedup seconds of wall-clock.
    #[arg(long)]
    pub realtime: bool,
    /// Real time: speed-up over wall-clock (60 ⇒ a 60 s slot lasts 1 s).
    #[arg(long, default_value_t = 60.0, value_name = "X")]
    pub speedup: f64,
    /// Type-III alerts from this JSONL file instead of the scenario's.
    #[arg(long, value_name = "FILE")]
    pub alerts: Option<PathBuf>,
    /// Real time: a seeded Poisson alert stream at this rate (alerts/s)
    /// instead of the scheduled alerts; needs --rate-duration-s.
    #[arg(long, value_name = "PER_S", requires = "realtime")]
    pub rate: Option<f64>,
    /// Real time: how long the Poisson stream runs, seconds.
    #[arg(long, value_name = "S", requires = "rate")]
    pub rate_duration_s: Option<f64>,
    /// Real time: stop the Poisson stream after this many alerts.
    #[arg(long, value_name = "N", requires = "rate")]
    pub rate_count: Option<u64>,
    /// Lock-step pacing: each slot lasts at least this many ms (to watch a
    /// mission; 0: as fast as the services answer).
    #[arg(long, default_value_t = 0, value_name = "MS")]
    pub pace_ms: u64,
    /// Adjuster latency mode: poll at most this many µs before blocking, in
    /// a window that adapts to the gaps between alerts (default: 0 in
    /// lock-step, 500 in real time).
    #[arg(long, value_name = "US")]
    pub spin_us: Option<u64>,
    /// Real time: how the adjuster decides alerts waiting behind the one
    /// it decides: lookahead, prefetch or sequential (the same decisions;
    /// see `fortune-adjust --help`).
    #[arg(long, default_value_t = Backlog::default(), value_name = "MODE")]
    pub backlog: Backlog,
    /// Write the mission record here.
    #[arg(short, long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Write the injector's per-alert latencies (CSV) here.
    #[arg(long, value_name = "FILE")]
    pub latencies: Option<PathBuf>,
    /// The injector appends a JSON line per alert sent and per decision
    /// heard to FILE as they happen; a restarted injector appends to it too,
    /// so the file accounts for every alert of the mission (see
    /// fortune-inject --log).
    #[arg(long, value_name = "FILE")]
    pub alert_log: Option<PathBuf>,
    /// Deployment name (default: up-<pid>): its own iceoryx2 root and
    /// shared-memory prefix.
    #[arg(long)]
    pub deployment: Option<String>,
    /// Restarts allowed per service before the supervisor gives up.
    #[arg(long, default_value_t = 5)]
    pub max_restarts: u32,
    /// Seconds to wait for the services to become ready (planning included).
    #[arg(long, default_value_t = 900.0, value_name = "S")]
    pub ready_timeout_s: f64,
    /// Print the metrics as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Also run fortune-bridge for field hosts on quic/ADDR:PORT (an IP
    /// address this host has; loopback unless you mean it): field
    /// injectors and monitors reach the deployment with --bridge-connect.
    /// Needs --bridge-ca, --bridge-cert and --bridge-key (docs/security.md).
    #[arg(long, value_name = "quic/ADDR:PORT", requires_all = ["bridge_ca", "bridge_cert", "bridge_key"])]
    pub bridge_listen: Option<String>,
    /// The operator's CA certificate (PEM): field hosts must show a
    /// certificate it signed.
    #[arg(long, value_name = "FILE", requires = "bridge_listen")]
    pub bridge_ca: Option<PathBuf>,
    /// The station's certificate (PEM), signed by the CA; it must name the
    /// address of --bridge-listen.
    #[arg(long, value_name = "FILE", requires = "bridge_listen")]
    pub bridge_cert: Option<PathBuf>,
    /// The station's private key (PEM).
    #[arg(long, value_name = "FILE", requires = "bridge_listen")]
    pub bridge_key: Option<PathBuf>,
    /// Start no injector: the alerts and the boundary closes (in real
    /// time take-off's only) come from a client of yours, e.g.
    /// fortune-inject on a field host through the bridge. The mission waits
    /// for it (in real time 5 s at most, then the clock starts anyway).
    #[arg(long, conflicts_with_all = ["alerts", "rate", "latencies", "alert_log", "probe_bad_observations"])]
    pub no_inject: bool,
    /// With --no-inject: seconds the services stay up after the mission
    /// ends, so that field clients hear its end through the bridge.
    #[arg(long, default_value_t = 3.0, value_name = "S", requires = "no_inject")]
    pub linger_s: f64,
}

/// The role of a child that sends no heartbeat (the bridge): it is
/// supervised and restarted, but readiness does not wait for it.
const NO_ROLE: u32 = 0;

/// One supervised child.
struct Proc {
    name: &'static str,
    role: u32,
    args: Vec<OsString>,
    child: Option<Child>,
    restarts: u32,
}

impl Proc {
    fn spawn(&mut self, dir: &Path, dep: &str) -> Result<()> {
        let exe = dir.join(self.name);
        if !exe.exists() {
            return Err(bad(format!(
                "{} not found next to fortune (in {}); build the workspace: cargo build --release --workspace",
                self.name,
                dir.display()
            )));
        }
        let mut cmd = Command::new(&exe);
        let child = fortune_wire::service::die_with_parent(&mut cmd)
            .args(&self.args)
            .env(fortune_interfaces::DEPLOYMENT_ENV, dep)
            .stdin(Stdio::null())
            .stdout(if self.name == "fortune-inject" {
                Stdio::piped()
            } else {
                Stdio::null()
            })
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("starting {}", exe.display()))?;
        self.child = Some(child);
        Ok(())
    }

    fn terminate(&mut self, grace: Duration) {
        if let Some(c) = &mut self.child {
            fortune_wire::service::terminate(c, grace);
        }
    }
}

/// The flags the children would refuse, refused here before anything
/// starts (same checks, same messages): a value no clock can hold is bad
/// input, exit 2, not a child's crash after the offline plan. Returns the
/// station's bridge end, checked once, when --bridge-listen is given.
fn check_flags(
    a: &UpArgs,
    sc: &fortune_model::Scenario,
) -> Result<Option<fortune_wire::bridge::BridgeEnd>> {
    use fortune_services::common as svc;
    let user = |e: anyhow::Error| bad(e.to_string());
    if a.realtime {
        svc::realtime_slot("--speedup", sc.params.dt_s, a.speedup).map_err(user)?;
    }
    if let Some(r) = a.rate {
        svc::check_rate("--rate", r).map_err(user)?;
        if a.rate_duration_s.is_none() && a.rate_count.is_none() {
            return Err(bad("--rate needs --rate-duration-s or --rate-count"));
        }
    }
    if let Some(d) = a.rate_duration_s {
        svc::seconds("--rate-duration-s", d, svc::MAX_WAIT_S).map_err(user)?;
    }
    svc::seconds("--ready-timeout-s", a.ready_timeout_s, svc::MAX_WAIT_S).map_err(user)?;
    svc::seconds("--linger-s", a.linger_s, svc::MAX_WAIT_S).map_err(user)?;
    fortune_wire::bridge::BridgeEnd::from_flags(
        "--bridge-listen",
        a.bridge_listen.as_deref(),
        [&a.bridge_ca, &a.bridge_cert, &a.bridge_key],
    )
    .map_err(|e| bad(e.to_string()))
}

/// Alert ids each restart of a Poisson injector moves on by, so that its
/// stream never reuses an id an earlier instance sent.
const FIRST_ID_STRIDE: u64 = 1 << 26;

/// The injector's argv with `--first-id` for its `restarts`-th restart.
fn set_first_id(args: &mut Vec<OsString>, restarts: u32) {
    let id = (restarts as u64 * FIRST_ID_STRIDE).min(u32::MAX as u64);
    set_flag(args, "--first-id", &id.to_string());
}

/// Replace (or add) `flag VALUE` in a child's command line.
fn set_flag(args: &mut Vec<OsString>, flag: &str, value: &str) {
    if let Some(i) = args.iter().position(|x| x == flag) {
        args.drain(i..(i + 2).min(args.len()));
    }
    args.extend([flag.into(), value.into()]);
}

fn describe(st: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (_, Some(s)) => format!("signal {s}"),
        _ => "unknown status".into(),
    }
}

pub fn run(a: UpArgs) -> Result<ExitCode> {
    let sc = crate::load_scenario(&a.scenario)?;
    let scenario = a.scenario.display().to_string();
    let forecast = a
        .forecast
        .unwrap_or_else(|| ForecasterKind::default_for(&sc));
    if forecast != ForecasterKind::Oracle && !fortune_forecast::choice::has_histories(&sc) {
        return Err(bad(format!(
            "--forecast {forecast} needs observation histories on every Type-II PoI; this scenario has none (use --forecast oracle)"
        )));
    }
    let bridge_end = check_flags(&a, &sc)?;
    // The closed loop as `fortune mission` decides it: only a planner that
    // sees a forecast re-plans, and only from counts to replay.
    let sees = a.offline.sees_forecast() && forecast != ForecasterKind::Oracle;
    let replan_every = match a.replan_every {
        None => fortune_lab::closed_loop::default_replan_every(&sc, sees).unwrap_or(0),
        Some(0) => 0,
        Some(_) if sees && fortune_forecast::live::replay_counts(&sc).is_none() => {
            return Err(bad(format!(
                "--replan-every needs the mission day's counts for replay \
                 (observations.horizon_counts on every Type-II PoI); {} has none",
                a.scenario.display()
            )));
        }
        Some(e) if !sees => {
            eprintln!("note: --replan-every {e} has no effect: the planner sees the true windows");
            0
        }
        Some(e) => e,
    };
    if a.replan_budget == 0 {
        return Err(bad("--replan-budget must be at least 1 decoder call"));
    }
    if a.replan_wall_ms == Some(0) {
        return Err(bad("--replan-wall-ms must be at least 1"));
    }
    // Real time: a re-plan lands one slot after it is due, within a third
    // of that slot (the forecast and the hops take the rest).
    let (replan_lag, replan_wall_ms) = if a.realtime {
        if a.replan_lag == Some(0) {
            return Err(bad(
                "--replan-lag 0 cannot run in real time: the fleet would wait at each re-plan \
                 boundary for counts that are sent once it has passed it; use 1 (the default)",
            ));
        }
        let slot = fortune_services::common::realtime_slot("--speedup", sc.params.dt_s, a.speedup)
            .map_err(|e| bad(e.to_string()))?;
        let wall = a
            .replan_wall_ms
            .unwrap_or_else(|| (slot.as_millis() as u64 / 3).max(1));
        (1, Some(wall))
    } else {
        (a.replan_lag.unwrap_or(0), None)
    };
    if let Some(path) = &a.alerts {
        // Read it here too: a bad file is the user's error, before anything starts.
        crate::read_text(path, "alert file")?;
    }
    let dep_name = a
        .deployment
        .clone()
        .unwrap_or_else(|| format!("up-{}", std::process::id()));
    let dep = Deployment::new(&dep_name).map_err(|e| bad(e.to_string()))?;
    let state_dir = std::env::temp_dir().join(format!("fortune-up-{dep_name}"));
    let _ = std::fs::remove_dir_all(&state_dir);
    std::fs::create_dir_all(&state_dir)
        .with_context(|| format!("creating {}", state_dir.display()))?;
    let record_path = state_dir.join("record.json");
    let journal = state_dir.join("adjust.journal");
    let fleet_journal = state_dir.join("fleet.journal");
    let plan_journal = state_dir.join("plan.journal");
    let dir = fortune_wire::service::bin_dir();

    // The services' command lines, from the structs they parse them into.
    let common = CommonArgs {
        scenario: a.scenario.clone(),
        deployment: dep_name.clone(),
    };
    let forecast_args = ForecastArgs {
        common: common.clone(),
        forecast: Some(forecast),
        models: a.models.clone(),
        samples: a.samples,
        seed: a.seed,
        closed: LoopArgs { replan_every },
    };
    let plan_args = PlanArgs {
        common: common.clone(),
        method: a.offline,
        seed: a.seed,
        budget: a.budget,
        threads: a.threads,
        closed: LoopArgs { replan_every },
        replan_budget: a.replan_budget,
        replan_lag,
        replan_wall_ms,
        online: a.online,
        journal: Some(plan_journal),
    };
    let adjust_args = AdjustArgs {
        common: common.clone(),
        online: a.online,
        seed: a.seed,
        realtime: a.realtime,
        spin_us: a.spin_us.unwrap_or(if a.realtime { 500 } else { 0 }),
        journal: Some(journal),
        backlog: a.backlog,
    };
    let fleet_args = FleetArgs {
        common,
        online: a.online,
        realtime: a.realtime.then_some(a.speedup),
        record: Some(record_path.clone()),
        boundary_timeout_ms: FleetArgs::BOUNDARY_TIMEOUT_MS,
        take_off_wait_ms: FleetArgs::TAKE_OFF_WAIT_MS,
        min_slot_ms: if a.realtime { 0 } else { a.pace_ms },
        // The supervisor stops it once the injector is done.
        linger_s: 600.0,
        journal: Some(fleet_journal),
        resume: false,
    };
    // fortune-inject is a client with a command line of its own.
    let s = |x: &str| x.to_string();
    let mut inj = vec![
        s("--scenario"),
        scenario.clone(),
        s("--json"),
        s("--connect-s"),
        a.ready_timeout_s.to_string(),
    ];
    if a.realtime {
        if let Some(r) = a.rate {
            inj.extend([s("--rate"), r.to_string()]);
            if let Some(d) = a.rate_duration_s {
                inj.extend([s("--duration-s"), d.to_string()]);
            }
            if let Some(n) = a.rate_count {
                inj.extend([s("--count"), n.to_string()]);
            }
        }
    } else {
        inj.push(s("--lockstep"));
    }
    if replan_every > 0 {
        inj.push(s("--observations"));
        if a.probe_bad_observations {
            inj.push(s("--probe-bad-observations"));
        }
    }
    if let Some(p) = &a.alerts {
        inj.extend([s("--alerts"), p.display().to_string()]);
    }
    if let Some(p) = &a.latencies {
        inj.extend([s("--latencies"), p.display().to_string()]);
    }
    if let Some(p) = &a.alert_log {
        inj.extend([s("--log"), p.display().to_string()]);
    }
    let proc = |name, role, args| Proc {
        name,
        role,
        args,
        child: None,
        restarts: 0,
    };
    let mut procs = vec![
        proc("fortune-forecast", role::FORECAST, forecast_args.to_args()),
        proc("fortune-plan", role::PLAN, plan_args.to_args()),
        proc("fortune-adjust", role::ADJUST, adjust_args.to_args()),
        proc("fortune-fleet", role::FLEET, fleet_args.to_args()),
    ];
    if let Some(end) = bridge_end {
        // First, so that field hosts can connect while the plan is made.
        procs.insert(
            0,
            proc("fortune-bridge", NO_ROLE, end.bridge_args("listen")),
        );
    }
    let mut injector = proc(
        "fortune-inject",
        role::INJECT,
        inj.into_iter().map(OsString::from).collect(),
    );

    let node = dep.node::<fortune_interfaces::Ipc>("supervisor")?;
    let ports = Ports::new(&node, role::SUPERVISOR);
    let hb_in = ports.heartbeat_in()?;
    let fleet_in = ports.fleet_in()?;
    eprintln!(
        "fortune up: deployment {dep_name}, {} on {} ({} UAVs), offline {}, online {}, forecast {forecast}, {}",
        scenario,
        sc.name,
        sc.uavs.len(),
        a.offline,
        a.online,
        if a.realtime {
            format!("real time ×{}", a.speedup)
        } else {
            "lock-step".into()
        }
    );
    for p in &mut procs {
        p.spawn(&dir, &dep_name)?;
    }
    let result = supervise(
        &a,
        &dir,
        &dep_name,
        &node,
        &hb_in,
        &fleet_in,
        &mut procs,
        &mut injector,
        replan_every > 0,
        &sc,
    );
    // The supervisor's log is its own stderr lines, not tracing's.
    eprintln!(
        "fortune up: wire refusals {}",
        fortune_wire::gate::summary_json()
    );
    // Shut down in order: the injector, then the services downstream first.
    injector.terminate(Duration::from_secs(3));
    for name in [
        "fortune-adjust",
        "fortune-fleet",
        "fortune-plan",
        "fortune-forecast",
        "fortune-bridge",
    ] {
        if let Some(p) = procs.iter_mut().find(|p| p.name == name) {
            p.terminate(Duration::from_secs(5));
        }
    }
    drop(hb_in);
    drop(fleet_in);
    drop(node);
    let _ = dep.remove_files();
    let outcome = result?;
    let restarts: BTreeMap<&'static str, u32> = procs
        .iter()
        .chain(std::iter::once(&injector))
        .map(|p| (p.name, p.restarts))
        .collect();
    let Outcome {
        inject_report,
        interrupted,
    } = outcome;
    if interrupted {
        eprintln!("fortune up: interrupted; services stopped");
        let _ = std::fs::remove_dir_all(&state_dir);
        return Ok(ExitCode::from(130));
    }
    let text = std::fs::read_to_string(&record_path).with_context(|| {
        format!(
            "the fleet wrote no mission record ({})",
            record_path.display()
        )
    })?;
    let rec: MissionRecord = serde_json::from_str(&text).context("reading the mission record")?;
    if let Some(o) = &a.out {
        crate::write_record(o, &text)?;
    }
    let _ = std::fs::remove_dir_all(&state_dir);
    let missing = inject_report["missing"].as_u64().unwrap_or(0);
    if a.json {
        let report = UpReport {
            mission: MissionSummary::new(&rec),
            forecast: forecast.name().to_string(),
            clock: if a.realtime { "realtime" } else { "lockstep" },
            deployment: dep_name,
            restarts,
            inject: inject_report,
        };
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let m = &rec.metrics;
        println!(
            "{}+{} on {} (processes, {}): OffF2 {:.3}, OffTCR {}, F3TSR {}, PrcNR {:.3}; {}/{} alerts accepted, {} Type-III completed; {} violations; decision latency p50 {} µs, p99 {} µs",
            rec.offline_method,
            rec.online_method,
            rec.scenario,
            if a.realtime { "real time" } else { "lock-step" },
            m.off_f2,
            crate::fmt_opt(m.off_tcr),
            crate::fmt_opt(m.f3tsr),
            m.prc_nr,
            m.accepted,
            m.alerts,
            m.completed_type_iii,
            m.violations,
            inject_report["latency_us"]["all"]["p50"],
            inject_report["latency_us"]["all"]["p99"],
        );
    }
    Ok(if missing > 0 {
        eprintln!("fortune up: {missing} alert(s) got no decision");
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

struct Outcome {
    inject_report: serde_json::Value,
    interrupted: bool,
}

#[allow(clippy::too_many_arguments)]
fn supervise(
    a: &UpArgs,
    dir: &Path,
    dep: &str,
    node: &Node<fortune_interfaces::Ipc>,
    hb_in: &fortune_interfaces::In<fortune_interfaces::Ipc, fortune_interfaces::HeartbeatMsg, ()>,
    fleet_in: &fortune_interfaces::In<
        fortune_interfaces::Ipc,
        [fortune_interfaces::UavStateMsg],
        fortune_interfaces::FleetHeader,
    >,
    procs: &mut [Proc],
    injector: &mut Proc,
    closed: bool,
    sc: &fortune_model::Scenario,
) -> Result<Outcome> {
    let mut ready: HashMap<u32, u32> = HashMap::new();
    let started = Instant::now();
    let mut g_hb = Gate::new(hb_in.topic);
    let mut g_fleet = Gate::new(fleet_in.topic);
    let mut announced = false;
    let mut fleet_done = false;
    let mut inject_out: Option<String> = None;
    let mut reattach = false;
    // When the injector's Poisson stream (its --duration-s) began.
    let mut stream_started: Option<Instant> = None;
    let mut announced_ready = false;
    let mut done_at: Option<Instant> = None;
    let tick = Duration::from_millis(50);
    loop {
        if node.wait(tick).is_err() {
            return Ok(Outcome {
                inject_report: serde_json::Value::Null,
                interrupted: true,
            });
        }
        while let Some(h) = hb_in.receive()? {
            if g_hb.admit(&h.header, || check::heartbeat(&h)) {
                ready.insert(h.header.sender, h.state);
            }
        }
        while let Some(s) = fleet_in.receive()? {
            let h = s.user_header();
            if g_fleet.admit(&h.header, || check::fleet(sc, h, s.payload()))
                && h.phase == phase::DONE
            {
                fleet_done = true;
            }
        }
        // Children.
        for p in procs.iter_mut() {
            let Some(c) = &mut p.child else { continue };
            let Some(st) = c.try_wait()? else { continue };
            if p.role == role::FLEET && st.success() {
                fleet_done = true;
                p.child = None;
                continue;
            }
            if st.code() == Some(2) {
                return Err(bad(format!(
                    "{} refused its input ({}); see its message above",
                    p.name,
                    describe(st)
                )));
            }
            if p.role == role::FLEET && fleet_done {
                // It died after the mission: the record is written.
                p.child = None;
                continue;
            }
            if p.restarts >= a.max_restarts {
                return Err(anyhow::anyhow!(
                    "{} died ({}) {} times; giving up",
                    p.name,
                    describe(st),
                    p.restarts + 1
                ));
            }
            p.restarts += 1;
            ready.remove(&p.role);
            eprintln!(
                "fortune up: {} died ({}); restarting ({}/{})",
                p.name,
                describe(st),
                p.restarts,
                a.max_restarts
            );
            // The new node of the restarted service removes the dead one's
            // resources; do it here too so ports are free before it starts.
            let _ = node.try_cleanup_dead_nodes();
            if p.role == role::FLEET {
                // Its journal holds the mission.
                if !p.args.iter().any(|x| x == "--resume") {
                    p.args.push("--resume".into());
                }
                reattach = !a.realtime && injector.child.is_some();
            }
            p.spawn(dir, dep)?;
        }
        if std::mem::take(&mut reattach) {
            // Not a failure of the injector: not counted as its restart.
            eprintln!(
                "fortune up: restarting fortune-inject so that it re-sends the alerts up to the fleet's boundary"
            );
            injector.terminate(Duration::from_secs(3));
            injector.child = None;
            injector.spawn(dir, dep)?;
        }
        let all_ready = procs.iter().all(|p| {
            // A fleet that already finished counts as ready.
            let finished = p.role == role::FLEET && p.child.is_none();
            p.role == NO_ROLE || finished || ready.get(&p.role) == Some(&state::READY)
        });
        if a.no_inject {
            if all_ready && !announced_ready {
                announced_ready = true;
                eprintln!(
                    "fortune up: services ready after {:.1} s; waiting for your injector (--no-inject)",
                    started.elapsed().as_secs_f64()
                );
            }
            if !all_ready && started.elapsed().as_secs_f64() > a.ready_timeout_s {
                return Err(anyhow::anyhow!(
                    "services not ready after {:.0} s",
                    a.ready_timeout_s
                ));
            }
            if fleet_done {
                let end = *done_at.get_or_insert_with(Instant::now);
                if end.elapsed().as_secs_f64() >= a.linger_s {
                    return Ok(Outcome {
                        inject_report: serde_json::Value::Null,
                        interrupted: false,
                    });
                }
            }
            continue;
        }
        if injector.child.is_none() && inject_out.is_none() {
            // A closed loop's take-off forecast is made from counts the
            // injector replays: it starts as soon as the forecaster runs.
            if closed && !all_ready && ready.contains_key(&role::FORECAST) {
                eprintln!("fortune up: forecaster running; replaying the counts known at take-off");
                injector.spawn(dir, dep)?;
                stream_started = Some(Instant::now());
            } else if all_ready {
                eprintln!(
                    "fortune up: services ready after {:.1} s; injecting alerts",
                    started.elapsed().as_secs_f64()
                );
                injector.spawn(dir, dep)?;
                stream_started = Some(Instant::now());
            } else if started.elapsed().as_secs_f64() > a.ready_timeout_s {
                let missing: Vec<&str> = procs
                    .iter()
                    .filter(|p| p.role != NO_ROLE && ready.get(&p.role) != Some(&state::READY))
                    .map(|p| p.name)
                    .collect();
                return Err(anyhow::anyhow!(
                    "services not ready after {:.0} s: {}",
                    a.ready_timeout_s,
                    missing.join(", ")
                ));
            } else if !announced && started.elapsed() > Duration::from_secs(2) {
                announced = true;
                eprintln!("fortune up: waiting for the forecast and the offline plan ...");
            }
        }
        if let Some(c) = &mut injector.child
            && let Some(st) = c.try_wait()?
        {
            let mut out = String::new();
            if let Some(mut so) = c.stdout.take() {
                use std::io::Read;
                let _ = so.read_to_string(&mut out);
            }
            // The injector is the mission's alert stream: if it failed, the
            // mission did not run as asked, whatever the fleet recorded.
            if st.code() == Some(2) {
                return Err(bad(format!(
                    "fortune-inject refused its input ({}); see its message above",
                    describe(st)
                )));
            }
            // Killed (not failed): restarted like a service. It replays its
            // stream: scheduled alerts again with their ids (the adjuster
            // answers a re-send with its first decision, so nothing is
            // decided twice), a Poisson stream with fresh ids.
            use std::os::unix::process::ExitStatusExt;
            if st.signal().is_some() && injector.restarts < a.max_restarts {
                injector.restarts += 1;
                eprintln!(
                    "fortune up: fortune-inject died ({}); restarting ({}/{})",
                    describe(st),
                    injector.restarts,
                    a.max_restarts
                );
                injector.child = None;
                if a.rate.is_some() {
                    set_first_id(&mut injector.args, injector.restarts);
                    // The stream goes on for what was left of it, not
                    // from the start (the mission would end first).
                    if let (Some(d), Some(t)) = (a.rate_duration_s, stream_started) {
                        let left = (d - t.elapsed().as_secs_f64()).max(0.001);
                        set_flag(&mut injector.args, "--duration-s", &left.to_string());
                    }
                }
                let _ = node.try_cleanup_dead_nodes();
                injector.spawn(dir, dep)?;
                continue;
            }
            if st.signal().is_some() {
                return Err(anyhow::anyhow!(
                    "fortune-inject died ({}) {} times; giving up",
                    describe(st),
                    injector.restarts + 1
                ));
            }
            if !st.success() {
                return Err(anyhow::anyhow!(
                    "fortune-inject failed ({}); the alert stream is incomplete",
                    describe(st)
                ));
            }
            inject_out = Some(out);
            injector.child = None;
        }
        if fleet_done && inject_out.is_some() {
            let report = serde_json::from_str(inject_out.as_deref().unwrap_or("").trim())
                .unwrap_or(serde_json::Value::Null);
            return Ok(Outcome {
                inject_report: report,
                interrupted: false,
            });
        }
    }
}
