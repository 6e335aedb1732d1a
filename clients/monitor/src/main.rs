//! fortune-monitor: subscribes to every topic of a deployment and shows one
//! line per slot (what the UAVs do, alerts and decisions since the last
//! slot, which services are alive), or writes it as JSON lines. With
//! `--http` it also serves the operator's web page (fortune-view), fed
//! from the same subscriptions.

mod live;

use anyhow::{Context, Result};
use clap::Parser;
use fortune_interfaces::{Ports, Transport, Wake, activity, phase, reason, role, state};
use fortune_wire::gate::{Gate, check};
use fortune_wire::service as common;
use serde_json::json;
use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// FORTUNE monitor. Attach to a running deployment (`fortune up` prints its
/// name) and follow it slot by slot until the mission ends or Ctrl-C.
#[derive(Parser)]
#[command(name = "fortune-monitor", version)]
struct Args {
    /// Deployment to watch.
    #[arg(long, env = fortune_interfaces::DEPLOYMENT_ENV, default_value = "default")]
    deployment: String,
    /// Write one JSON object per slot to this file instead of text lines on
    /// stdout.
    #[arg(long, short = 'o', value_name = "FILE")]
    out: Option<PathBuf>,
    /// Stop after this many seconds (default: when the mission ends; with
    /// --http: when terminated, so the final page stays up).
    #[arg(long, value_name = "S")]
    max_s: Option<f64>,
    /// Serve the live web view on PORT or ADDR:PORT (loopback only unless
    /// --http-allow-remote; port 0: any free port, printed on stdout).
    /// Needs --scenario.
    #[arg(long, value_name = "ADDR:PORT", requires = "scenario")]
    http: Option<String>,
    /// Serve the web view on a non-loopback address (it has no
    /// authentication: anyone who reaches the port sees the mission).
    #[arg(long, requires = "http")]
    http_allow_remote: bool,
    /// The deployment's scenario file (the map of the web view).
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Seconds to wait for the station's bridge (with --bridge-connect).
    #[arg(
        long,
        default_value_t = 30.0,
        value_name = "S",
        requires = "bridge_connect"
    )]
    connect_s: f64,
    #[command(flatten)]
    bridge: fortune_wire::bridge::BridgeArgs,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let r = run(&a);
    // The last participant out removes the deployment's files (a no-op
    // while any node of it is still registered).
    if let Ok(d) = fortune_interfaces::Deployment::new(&a.deployment) {
        let _ = d.remove_files();
    }
    common::exit(r)
}

#[derive(Default)]
struct Since {
    alerts: u64,
    accepted: u64,
    rejected: BTreeMap<&'static str, u64>,
    updates: u64,
}

fn run(a: &Args) -> Result<()> {
    let dep = common::deployment(&a.deployment)?;
    let connect = common::seconds("--connect-s", a.connect_s, common::MAX_WAIT_S)?;
    // A station on another host: through a bridge of this monitor's own
    // (dropped last: after the node).
    let field = a.bridge.start(dep.name(), connect)?;
    let dep = match &field {
        Some(b) => common::deployment(&b.deployment)?,
        None => dep,
    };
    let mut view = match (&a.http, &a.scenario) {
        (Some(addr), Some(sc)) => Some(live::View::start(addr, a.http_allow_remote, sc)?),
        _ => None,
    };
    let refused = common::join_error(&dep);
    let node = dep
        .node::<fortune_interfaces::Ipc>("monitor")
        .map_err(&refused)?;
    let ports = Ports::new(&node, role::MONITOR);
    let fleet_in = ports.fleet_in().map_err(&refused)?;
    let alerts_in = ports.alerts_in().map_err(&refused)?;
    let decisions_in = ports.decisions_in().map_err(&refused)?;
    let updates_in = ports.updates_in().map_err(&refused)?;
    let hb_in = ports.heartbeat_in().map_err(&refused)?;
    let plan_in = ports.plan_in().map_err(&refused)?;
    let windows_in = ports.windows_in().map_err(&refused)?;
    let replans_in = ports.replans_in().map_err(&refused)?;
    let ws = fortune_interfaces::waitset::<fortune_interfaces::Ipc>()?;
    let _g = [
        fortune_interfaces::Ipc::attach(&ws, fleet_in.listener())?,
        fortune_interfaces::Ipc::attach(&ws, alerts_in.listener())?,
        fortune_interfaces::Ipc::attach(&ws, decisions_in.listener())?,
        fortune_interfaces::Ipc::attach(&ws, updates_in.listener())?,
        fortune_interfaces::Ipc::attach(&ws, plan_in.listener())?,
        fortune_interfaces::Ipc::attach(&ws, windows_in.listener())?,
        fortune_interfaces::Ipc::attach(&ws, replans_in.listener())?,
    ];
    let mut mission_over = false;
    let mut file = match &a.out {
        Some(p) => {
            Some(std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?)
        }
        None => None,
    };
    let mut since = Since::default();
    let mut services: HashMap<u32, (u32, Instant)> = HashMap::new();
    let start = Instant::now();
    // Checks without the scenario (it is optional here); the web view
    // checks plans, windows and paths against it again.
    let mut g = [
        &hb_in.topic,
        &plan_in.topic,
        &windows_in.topic,
        &alerts_in.topic,
        &decisions_in.topic,
        &replans_in.topic,
        &updates_in.topic,
        &fleet_in.topic,
    ]
    .map(|t| Gate::new(t));
    let stop = || {
        fortune_wire::gate::log_summary();
        Ok(())
    };
    loop {
        if a.max_s.is_some_and(|m| start.elapsed().as_secs_f64() >= m) {
            return stop();
        }
        if fortune_interfaces::wait(&ws, Duration::from_millis(200))? == Wake::Terminate {
            return stop();
        }
        while let Some(h) = hb_in.receive()? {
            if g[0].admit(&h.header, || check::heartbeat(&h)) {
                services.insert(h.header.sender, (h.state, Instant::now()));
            }
        }
        if let Some(v) = &mut view {
            v.services(&services);
            // Plans and windows first: the updates and states below are
            // read against them.
            plan_in.clear_events();
            while let Some(s) = plan_in.receive()? {
                if g[1].admit(&s.user_header().header, || Ok(())) {
                    v.plan(s.user_header(), s.payload());
                }
            }
            windows_in.clear_events();
            while let Some(s) = windows_in.receive()? {
                let h = s.user_header();
                if g[2].admit(&h.header, || {
                    check::windows(v.scenario(), v.hash(), h, s.payload())
                }) {
                    v.windows(h, s.payload());
                }
            }
        }
        alerts_in.clear_events();
        while let Some(s) = alerts_in.receive()? {
            if !g[3].admit(&s.header, || check::alert_shape(&s)) {
                continue;
            }
            since.alerts += 1;
            if let Some(v) = &mut view {
                v.alert(&s);
            }
        }
        decisions_in.clear_events();
        while let Some(d) = decisions_in.receive()? {
            if !g[4].admit(&d.header, || check::decision_shape(&d)) || d.repeat == 1 {
                continue;
            }
            if let Some(v) = &mut view {
                v.decision(&d);
            }
            if d.accepted() {
                since.accepted += 1;
            } else {
                *since.rejected.entry(reason::name(d.code)).or_default() += 1;
            }
        }
        // Paths change in boundary order, and at a boundary the re-plan
        // comes before the updates decided on it: a pass may read both.
        let mut replans = Vec::new();
        replans_in.clear_events();
        while let Some(s) = replans_in.receive()? {
            if g[5].admit(&s.user_header().header, || Ok(())) {
                replans.push((*s.user_header(), s.payload().to_vec()));
            }
        }
        let mut updates = Vec::new();
        updates_in.clear_events();
        while let Some(s) = updates_in.receive()? {
            if !g[6].admit(&s.user_header().header, || Ok(())) {
                continue;
            }
            since.updates += 1;
            updates.push((*s.user_header(), s.payload().to_vec()));
        }
        if let Some(v) = &mut view {
            let mut replans = replans.into_iter().peekable();
            for (h, segs) in &updates {
                while let Some((r, bytes)) = replans.next_if(|(r, _)| r.slot <= h.slot) {
                    v.replan(&r, &bytes);
                }
                v.update(h, segs);
            }
            for (r, bytes) in replans {
                v.replan(&r, &bytes);
            }
        }
        fleet_in.clear_events();
        while let Some(s) = fleet_in.receive()? {
            let h = *s.user_header();
            if !g[7].admit(&h.header, || check::fleet_shape(&h, s.payload())) || mission_over {
                continue;
            }
            if let Some(v) = &mut view {
                v.frame(&h, s.payload());
            }
            let mut doing: BTreeMap<&str, usize> = BTreeMap::new();
            let mut energy_left = 0.0;
            for u in s.payload() {
                *doing.entry(activity::name(u.activity)).or_default() += 1;
                energy_left += u.energy_left_j;
            }
            let alive: BTreeMap<&str, &str> = services
                .iter()
                .map(|(r, (st, at))| {
                    let label = if at.elapsed() > Duration::from_secs(3) {
                        "silent"
                    } else {
                        state::name(*st)
                    };
                    (role::name(*r), label)
                })
                .collect();
            let line = json!({
                "slot": h.slot,
                "phase": match h.phase { phase::BOUNDARY => "boundary", phase::RUNNING => "running", phase::DONE => "done", _ => "unknown" },
                "plan_revision": h.plan_revision,
                "uavs": doing,
                "energy_left_mj": (energy_left / 1e6 * 1000.0).round() / 1000.0,
                "alerts": since.alerts,
                "accepted": since.accepted,
                "rejected": since.rejected,
                "path_updates": since.updates,
                "updates_applied_total": h.updates_applied,
                "services": alive,
            });
            match &mut file {
                Some(f) => writeln!(f, "{line}")?,
                None => {
                    let uavs: Vec<String> = doing.iter().map(|(k, v)| format!("{v} {k}")).collect();
                    let rej: u64 = since.rejected.values().sum();
                    println!(
                        "slot {:>4} [{}] uavs: {} | alerts +{} decided {} acc / {} rej, updates {} | {}",
                        h.slot,
                        line["phase"].as_str().unwrap_or(""),
                        uavs.join(", "),
                        since.alerts,
                        since.accepted,
                        rej,
                        since.updates,
                        alive
                            .iter()
                            .map(|(k, v)| format!("{k} {v}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                }
            }
            since = Since::default();
            if h.phase == phase::DONE {
                if view.is_none() {
                    return stop();
                }
                // The page stays up with the final figures until the
                // operator stops the monitor (or --max-s).
                mission_over = true;
            }
        }
    }
}
