//! `fortune bench`: the latency and scale benchmarks. `alerts` and `soak`
//! run here (they drive `fortune up`); `plan`, `forecast` and `ipc` are forwarded to
//! the benchmark binaries built beside `fortune`.

use crate::bad;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use fortune_lab::report::{AlertsRun, BenchAlertsReport, LatencyTarget, Machine};
use serde_json::Value;
use std::path::PathBuf;
use std::process::{Command, ExitCode, Stdio};

#[derive(Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchCmd,
}

#[derive(Subcommand)]
enum BenchCmd {
    /// Type-III alert → decision, end to end: `fortune up --realtime` on each preset, the
    /// injector open-loop at each rate; latency from the alert's send timestamp to the
    /// decision's arrival, split into transport and decision compute, accepted and rejected
    /// separately.
    Alerts(AlertsArgs),
    /// Missions back to back in real time (default: s3 at 100 alerts/s for 30 min) with a
    /// kill -9 of a random process every 5 minutes: alerts lost and duplicated, every
    /// process's peak RSS per mission, the p99 per window, and a figure of both.
    Soak(crate::soak::SoakArgs),
    /// ES²A at fleet scale (forwarded to fortune-bench plan).
    Plan(Forward),
    /// Forecast inference latency (forwarded to fortune-bench forecast).
    Forecast(Forward),
    /// IPC hop, iceoryx2 vs a Unix socket (forwarded to fortune-bench-ipc).
    Ipc(Forward),
}

#[derive(Args)]
struct Forward {
    /// Arguments for the benchmark binary (see its --help).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    args: Vec<String>,
}

#[derive(Args)]
struct AlertsArgs {
    /// Presets to run (scenarios generated with --seed).
    #[arg(long, value_delimiter = ',', default_value = "s1,s3")]
    presets: Vec<fortune_model::presets::Preset>,
    /// Offered alert rates, alerts per second.
    #[arg(long, value_delimiter = ',', default_value = "10,100,1000")]
    rates: Vec<f64>,
    /// Seconds each rate runs.
    #[arg(long, default_value_t = 30.0, value_name = "S")]
    duration_s: f64,
    /// Adjuster latency mode: at most this many µs of polling before
    /// blocking, in a window that adapts to the gaps between alerts.
    #[arg(long, default_value_t = 500, value_name = "US")]
    spin_us: u64,
    /// How the adjuster decides a backlog (`fortune up --backlog`:
    /// lookahead, prefetch, sequential): every rate runs once per mode
    /// given, in this order; the first is the one the 100/s target is read
    /// from.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "lookahead",
        value_name = "MODES"
    )]
    backlogs: Vec<fortune_adjust::Backlog>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Offline method of the plan the adjuster works on.
    #[arg(long, default_value = "es2a")]
    offline: fortune_plan::Method,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
    /// Also run every rate with the injector on the far side of a zenoh
    /// bridge (QUIC with TLS 1.3 on loopback, `fortune up --bridge-listen` and
    /// `fortune-inject --bridge-connect`), next to the single-host run.
    /// DIR holds ca.pem, station.pem/.key and field.pem/.key for
    /// 127.0.0.1, as `tools/bridge-certs.sh DIR 127.0.0.1` makes them.
    #[arg(long, value_name = "DIR")]
    bridge: Option<PathBuf>,
}

pub fn run(a: BenchArgs) -> Result<ExitCode> {
    match a.what {
        BenchCmd::Alerts(x) => alerts(x),
        BenchCmd::Soak(x) => crate::soak::soak(x),
        BenchCmd::Plan(f) => forward("fortune-bench", "plan", f),
        BenchCmd::Forecast(f) => forward("fortune-bench", "forecast", f),
        BenchCmd::Ipc(f) => forward("fortune-bench-ipc", "", f),
    }
}

fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating fortune")?;
    let p = exe.with_file_name(name);
    if !p.exists() {
        return Err(bad(format!(
            "{name} not found next to fortune; build the workspace: cargo build --release --workspace"
        )));
    }
    Ok(p)
}

fn forward(bin: &str, sub: &str, f: Forward) -> Result<ExitCode> {
    let mut c = Command::new(sibling(bin)?);
    if !sub.is_empty() {
        c.arg(sub);
    }
    let st = c
        .args(&f.args)
        .status()
        .with_context(|| format!("running {bin}"))?;
    Ok(ExitCode::from(st.code().unwrap_or(1).clamp(0, 255) as u8))
}

pub(crate) fn machine() -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_default();
    Machine {
        cpus: std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        cpu,
        kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
            .unwrap_or_default()
            .trim()
            .to_string(),
    }
}

fn alerts(a: AlertsArgs) -> Result<ExitCode> {
    // The same bounds `fortune up` applies to what it is passed below.
    use fortune_services::common as svc;
    if a.duration_s.is_nan() || a.duration_s <= 0.0 {
        return Err(bad("--duration-s must be positive"));
    }
    svc::seconds("--duration-s", a.duration_s, svc::MAX_WAIT_S).map_err(|e| bad(e.to_string()))?;
    if let Some(r) = a.rates.iter().find(|r| r.is_nan() || **r <= 0.0) {
        return Err(bad(format!("rates must be positive, got {r}")));
    }
    for &r in &a.rates {
        svc::check_rate("--rates", r).map_err(|e| bad(e.to_string()))?;
    }
    if let Some(d) = &a.bridge {
        for f in [
            "ca.pem",
            "station.pem",
            "station.key",
            "field.pem",
            "field.key",
        ] {
            if !d.join(f).is_file() {
                return Err(bad(format!(
                    "--bridge {}: no {f} there; make the certificates with tools/bridge-certs.sh {} 127.0.0.1",
                    d.display(),
                    d.display()
                )));
            }
        }
    }
    let carriers: &[Carrier] = if a.bridge.is_some() {
        &[Carrier::Local, Carrier::Bridge]
    } else {
        &[Carrier::Local]
    };
    let me = std::env::current_exe().context("locating fortune")?;
    let dir = std::env::temp_dir().join(format!("fortune-bench-alerts-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let mut rows = Vec::new();
    for preset in &a.presets {
        let sc = crate::generate(*preset, a.seed, None)?;
        let path = dir.join(format!("{}.json", preset.name()));
        crate::write_text(&path, &sc.to_json(), "scenario")?;
        // The mission outlasts the stream by 10 s, so every alert arrives
        // while slots still run, spread over most of the horizon.
        let horizon_s = (sc.params.slots - sc.params.t0) as f64 * sc.params.dt_s;
        let speedup = horizon_s / (a.duration_s + 10.0);
        for &rate in &a.rates {
            for &backlog in &a.backlogs {
                for carrier in carriers {
                    rows.push(one_run(
                        &me, &path, &sc, *preset, rate, speedup, &a, *carrier, backlog,
                    )?);
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    print_table(&rows);
    let target = rows
        .iter()
        .find(|r| {
            r.preset == "s3"
                && r.rate_per_s == 100.0
                && r.carrier == Carrier::Local.name()
                && Some(r.backlog) == a.backlogs.first().map(|b| b.name())
        })
        .map(|r| {
            let p99 = r.latency_us["all"]["p99"].as_f64().unwrap_or(f64::NAN);
            LatencyTarget {
                what: "p99 <= 1000 us at 100 alerts/s on s3",
                p99_us: p99,
                met: p99 <= 1000.0,
            }
        });
    let lost: u64 = rows.iter().map(|r| r.missing.as_u64().unwrap_or(0)).sum();
    if a.json {
        let report = BenchAlertsReport {
            machine: machine(),
            alerts: rows,
            target,
            lost_alerts: lost,
        };
        println!("{}", serde_json::to_string(&report)?);
    }
    Ok(if lost == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// How the injector reaches the adjuster in one run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Carrier {
    /// Same host: iceoryx2 shared memory.
    Local,
    /// Through `fortune-bridge` on loopback TLS (zenoh), the injector on a
    /// deployment of its own.
    Bridge,
}

impl Carrier {
    fn name(self) -> &'static str {
        match self {
            Carrier::Local => "iceoryx2",
            Carrier::Bridge => "zenoh bridge",
        }
    }
}

/// One rate on one preset over one carrier: `fortune up` in real time, its
/// injector's report.
#[allow(clippy::too_many_arguments)]
fn one_run(
    me: &std::path::Path,
    path: &std::path::Path,
    sc: &fortune_model::Scenario,
    preset: fortune_model::presets::Preset,
    rate: f64,
    speedup: f64,
    a: &AlertsArgs,
    carrier: Carrier,
    backlog: fortune_adjust::Backlog,
) -> Result<AlertsRun> {
    eprintln!(
        "bench alerts: {} ({} UAVs), {rate} alerts/s for {} s over {}, speed-up {speedup:.1} ({:.2} s per slot), backlog {backlog} ...",
        preset.name(),
        sc.uavs.len(),
        a.duration_s,
        carrier.name(),
        sc.params.dt_s / speedup,
    );
    let mut up = Command::new(me);
    up.args(["up", "--scenario"])
        .arg(path)
        .args(["--offline", a.offline.name(), "--online", "greedy"])
        .args(["--forecast", "oracle", "--seed", &a.seed.to_string()])
        .args(["--realtime", "--speedup", &speedup.to_string()])
        .args(["--spin-us", &a.spin_us.to_string(), "--json"])
        .stderr(Stdio::inherit());
    up.args(["--backlog", backlog.name()]);
    let inj: Value = match (carrier, &a.bridge) {
        (Carrier::Local, _) | (Carrier::Bridge, None) => {
            let out = up
                .args(["--rate", &rate.to_string()])
                .args(["--rate-duration-s", &a.duration_s.to_string()])
                .output()
                .context("running fortune up")?;
            if !out.status.success() {
                return Err(anyhow::anyhow!(
                    "fortune up failed for {} at {rate}/s",
                    preset.name()
                ));
            }
            let v: Value =
                serde_json::from_slice(&out.stdout).context("reading fortune up's JSON")?;
            v["inject"].clone()
        }
        (Carrier::Bridge, Some(certs)) => {
            let port = std::net::UdpSocket::bind("127.0.0.1:0")?
                .local_addr()?
                .port();
            let ep = format!("quic/127.0.0.1:{port}");
            let file = |f: &str| certs.join(f).display().to_string();
            let station = up
                .args(["--no-inject", "--bridge-listen", &ep])
                .args(["--bridge-ca", &file("ca.pem")])
                .args(["--bridge-cert", &file("station.pem")])
                .args(["--bridge-key", &file("station.key")])
                .stdout(Stdio::piped())
                .spawn()
                .context("running fortune up")?;
            let inject = me.with_file_name("fortune-inject");
            let out = Command::new(&inject)
                .arg("--scenario")
                .arg(path)
                .args(["--rate", &rate.to_string()])
                .args(["--duration-s", &a.duration_s.to_string()])
                .args([
                    "--json",
                    "--connect-s",
                    "900",
                    "--deployment",
                    "bench-field",
                ])
                .args(["--bridge-connect", &ep])
                .args(["--bridge-ca", &file("ca.pem")])
                .args(["--bridge-cert", &file("field.pem")])
                .args(["--bridge-key", &file("field.key")])
                .stderr(Stdio::inherit())
                .output()
                .with_context(|| format!("running {}", inject.display()))?;
            let st = station
                .wait_with_output()
                .context("waiting for fortune up")?;
            if !out.status.success() || !st.status.success() {
                return Err(anyhow::anyhow!(
                    "the bridged run failed for {} at {rate}/s (injector {}, fortune up {})",
                    preset.name(),
                    out.status,
                    st.status
                ));
            }
            serde_json::from_slice(&out.stdout).context("reading fortune-inject's JSON")?
        }
    };
    let inj = &inj;
    let sent = inj["sent"].as_f64().unwrap_or(0.0);
    let achieved = sent / inj["sending_s"].as_f64().unwrap_or(f64::NAN);
    // Decision capacity of one adjuster: 1 / mean compute time.
    let mean_compute_us = mean_compute(inj);
    let utilisation = rate * mean_compute_us * 1e-6;
    Ok(AlertsRun {
        preset: preset.name(),
        uavs: sc.uavs.len(),
        rate_per_s: rate,
        achieved_rate_per_s: achieved,
        duration_s: a.duration_s,
        speedup,
        spin_us: a.spin_us,
        carrier: carrier.name(),
        backlog: backlog.name(),
        sent: inj["sent"].clone(),
        decided: inj["decided"].clone(),
        missing: inj["missing"].clone(),
        duplicates: inj["duplicates"].clone(),
        accepted: inj["accepted"].clone(),
        rejected: inj["rejected"].clone(),
        latency_us: inj["latency_us"].clone(),
        transport_us: inj["transport_us"].clone(),
        queueing_us: inj["queueing_us"].clone(),
        compute_us: inj["compute_us"].clone(),
        publish_us: inj["publish_us"].clone(),
        mean_compute_us,
        adjuster_utilisation: utilisation,
        saturated: utilisation >= 0.8,
    })
}

fn mean_compute(inj: &Value) -> f64 {
    // Per class: the mean (an injector before it reported only
    // percentiles: then the median, which is near the mean only when the
    // decisions are one after the other; on two threads half of them are
    // answered at once after the one before).
    let mut num = 0.0;
    let mut den = 0.0;
    for class in ["accepted", "rejected"] {
        let c = &inj["compute_us"][class];
        let mean = c["mean"].as_f64().or(c["p50"].as_f64());
        if let (Some(n), Some(mean)) = (c["n"].as_f64(), mean) {
            num += n * mean;
            den += n;
        }
    }
    if den > 0.0 { num / den } else { 0.0 }
}

fn print_table(rows: &[AlertsRun]) {
    eprintln!(
        "\n{:<6} {:<12} {:>8} {:>9} {:>7} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>9} {:>8}",
        "preset",
        "via",
        "rate/s",
        "achieved",
        "lost",
        "p50 µs",
        "p99 µs",
        "p99.9 µs",
        "max µs",
        "acc p99",
        "rej p99",
        "comp p50",
        "util"
    );
    eprintln!(
        "  p50 / p99 µs of each part: transport (both hops), queueing, compute (rejected), publish"
    );
    for r in rows {
        let l = &r.latency_us["all"];
        let f = |v: &Value| {
            v.as_f64()
                .map(|x| format!("{x:.0}"))
                .unwrap_or_else(|| "-".into())
        };
        eprintln!(
            "{:<6} {:<12} {:>8} {:>9.1} {:>7} {:>9} {:>9} {:>9} {:>10} {:>10} {:>10} {:>9} {:>8.2}",
            r.preset,
            r.carrier,
            // As JSON printed it: an integral rate without a fraction.
            Value::from(r.rate_per_s),
            r.achieved_rate_per_s,
            r.missing,
            f(&l["p50"]),
            f(&l["p99"]),
            f(&l["p999"]),
            f(&l["max"]),
            f(&r.latency_us["accepted"]["p99"]),
            f(&r.latency_us["rejected"]["p99"]),
            format!("{:.0}", r.mean_compute_us),
            r.adjuster_utilisation,
        );
        let part = |v: &Value| format!("{} / {}", f(&v["p50"]), f(&v["p99"]));
        eprintln!(
            "  transport {}, queueing {}, compute {}, publish {}",
            part(&r.transport_us),
            part(&r.queueing_us),
            part(&r.compute_us["rejected"]),
            part(&r.publish_us)
        );
    }
}
