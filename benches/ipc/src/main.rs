//! `fortune-bench-ipc`: the IPC hop benchmark of FORTUNE (issue 7).
//!
//! ```text
//! fortune-bench-ipc [--payloads alert,plan40,plan200] [--modes busy_poll,spin_block,waitset]
//!                   [--transports iceoryx2,uds] [--rounds N] [--warmup N] [--spin-us N]
//!                   [--seed N] [--pin A,B] [--runs N] [--json]
//! ```
//!
//! Ping-pong between two processes — this one and itself re-executed as
//! the echo peer (hidden `__echo` subcommand, see `peer.rs`) — over
//! iceoryx2 (zero-copy shared memory, the project's message types) and
//! over a Unix-domain stream socket carrying the same messages
//! postcard-encoded. Every round the pinger produces the payload (writes
//! the whole slice into a fresh loan / encodes the frame), the echo
//! consumes it and produces the same payload back, and the pinger consumes
//! the answer; the round trip is timed with CLOCK_MONOTONIC, the one-way
//! hop is reported as RTT/2.
//!
//! Transports run back to back for the same payload and mode (the
//! machine is noisy, so the pair of figures shares its conditions).
//! Table on stderr; with `--json` one JSON object on stdout.
//! Exit codes: 0 success, 2 bad arguments, 3 a run failed.

mod codec;
mod iox;
mod mode;
mod payload;
mod peer;
mod stats;
mod uds;

use anyhow::{Context, Result};
use clap::Parser;
use fortune_interfaces::{Deployment, SegmentMsg};
use iox::{RunCfg, Svc};
use mode::{Mode, TransportKind};
use payload::{Payload, PlanSource};
use peer::Peer;
use serde_json::{Value, json};
use stats::Summary;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "fortune-bench-ipc",
    version,
    about = "IPC hop benchmark: iceoryx2 zero-copy ping-pong between two processes vs a Unix-domain-socket + postcard baseline.",
    long_about = "IPC hop benchmark of FORTUNE: iceoryx2 vs a Unix-domain-socket baseline.\n\n\
        Two processes (this one and itself re-executed as the echo peer) play ping-pong with the\n\
        project's own messages. Every round the pinger writes the payload (iceoryx2: into a fresh\n\
        loan; UDS: postcard-encodes a length-prefixed frame), the echo reads it and sends the\n\
        same payload back, and the round trip is timed with CLOCK_MONOTONIC. The one-way hop is\n\
        reported as RTT/2, with p50/p99/p99.9/max; iceoryx2 and UDS run back to back for each\n\
        payload and mode, and the table shows their ratio iceoryx2/UDS.\n\n\
        On a 2-core machine busy_poll keeps BOTH cores busy (each peer spins while it waits):\n\
        anything else running, e.g. a build, preempts a spinner and shows up in p99 and max.\n\n\
        Table on stderr; with --json one JSON object on stdout.\n\
        Build in release first: cargo build --release -p fortune-bench-ipc.\n\
        Exit codes: 0 success, 2 bad arguments, 3 a run failed."
)]
struct Cli {
    /// Payloads, comma-separated: alert = one AlertMsg (88 bytes); plan40 / plan200 = a full plan
    /// revision ([SegmentMsg] under a PlanHeader) for 40 / 200 UAVs, built from a real s3 plan
    /// (disg) and replicated to 200 UAVs.
    #[arg(long, value_delimiter = ',', default_value = "alert,plan40,plan200")]
    payloads: Vec<Payload>,

    /// Wait modes, comma-separated: busy_poll = spin on receive (no notification sent);
    /// spin_block = spin up to --spin-us, then block (iceoryx2 WaitSet on the event listener,
    /// UDS poll(2)); waitset = always block (iceoryx2 WaitSet, UDS blocking read).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "busy_poll,spin_block,waitset"
    )]
    modes: Vec<Mode>,

    /// Transports, comma-separated: iceoryx2 (shared memory publish-subscribe + event) and uds
    /// (Unix-domain stream socket, postcard frames). The ratio columns need both.
    #[arg(long, value_delimiter = ',', default_value = "iceoryx2,uds")]
    transports: Vec<TransportKind>,

    /// Measured round trips per run [default: 20000 for alert, 2000 for plan40 and plan200].
    #[arg(long, value_parser = rounds)]
    rounds: Option<usize>,

    /// Unmeasured round trips before each run [default: 10% of the rounds].
    #[arg(long, value_parser = warmup)]
    warmup: Option<usize>,

    /// spin_block: how long a receiver spins before it blocks, µs.
    #[arg(long, default_value_t = 50, value_parser = spin_us)]
    spin_us: u64,

    /// Seed of the s3 scenario the plan payloads are planned from.
    #[arg(long, default_value_t = 1)]
    seed: u64,

    /// Pin the pinger and the echo peer to CPUs A and B (e.g. 0,1: they never share a core,
    /// every blocking wake-up crosses CPUs; 0,0: both on one core). Default: not pinned, the
    /// scheduler places them (Unix-socket wake-ups then tend to pull the reader onto the
    /// writer's CPU).
    #[arg(long, value_parser = cpu_pair, value_name = "A,B")]
    pin: Option<(usize, usize)>,

    /// Runs of every (payload, mode, transport), transports alternating within each run; with
    /// more than one, the table and the JSON's "medians" give the median over the runs of each
    /// run's p50 and p99 (blocking hops are bimodal, one run is not a figure).
    #[arg(long, default_value_t = 1, value_parser = runs)]
    runs: usize,

    /// Print one JSON object with every result on stdout.
    #[arg(long)]
    json: bool,
}

fn runs(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=1000).contains(&n) => Ok(n),
        _ => Err(format!("{s:?} is not a whole number from 1 to 1000")),
    }
}

fn rounds(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=10_000_000).contains(&n) => Ok(n),
        _ => Err(format!("{s:?} is not a whole number from 1 to 10000000")),
    }
}

fn warmup(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n <= 10_000_000 => Ok(n),
        _ => Err(format!("{s:?} is not a whole number from 0 to 10000000")),
    }
}

fn spin_us(s: &str) -> Result<u64, String> {
    match s.trim().parse::<u64>() {
        Ok(n) if n <= 1_000_000 => Ok(n),
        _ => Err(format!(
            "{s:?} is not a whole number of µs from 0 to 1000000"
        )),
    }
}

/// CPUs online (not the affinity mask: `--pin` narrows that to one).
fn online_cpus() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    if n >= 1 { n as usize } else { 1 }
}

fn cpu_pair(s: &str) -> Result<(usize, usize), String> {
    let n = online_cpus();
    let cpu = |x: &str| match x.trim().parse::<usize>() {
        Ok(c) if c < n => Ok(c),
        _ => Err(format!("{x:?} is not a CPU number from 0 to {}", n - 1)),
    };
    match s.split_once(',') {
        Some((a, b)) => Ok((cpu(a)?, cpu(b)?)),
        None => Err(format!("{s:?}: expected two CPU numbers A,B")),
    }
}

fn dedup<T: PartialEq + Copy>(v: &[T]) -> Vec<T> {
    let mut out = Vec::new();
    for &x in v {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}

/// One measured (transport, mode, payload) in one run.
struct Row {
    run: usize,
    transport: TransportKind,
    mode: Mode,
    payload: Payload,
    bytes: usize,
    rounds: usize,
    warmup: usize,
    s: Summary,
}

impl Row {
    fn json(&self) -> Value {
        let s = &self.s;
        json!({
            "run": self.run,
            "transport": self.transport.name(),
            "mode": self.mode.name(),
            "payload": self.payload.name(),
            "bytes": self.bytes,
            "rounds": self.rounds,
            "warmup": self.warmup,
            "p50_us": s.rtt_p50_us / 2.0,
            "p99_us": s.rtt_p99_us / 2.0,
            "p999_us": s.rtt_p999_us / 2.0,
            "max_us": s.rtt_max_us / 2.0,
            "mean_us": s.rtt_mean_us / 2.0,
            "min_us": s.rtt_min_us / 2.0,
            "rtt_p50_us": s.rtt_p50_us,
            "rtt_p99_us": s.rtt_p99_us,
            "rtt_p999_us": s.rtt_p999_us,
            "rtt_max_us": s.rtt_max_us,
            "rtt_mean_us": s.rtt_mean_us,
            "rtt_min_us": s.rtt_min_us,
        })
    }
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

fn load_average() -> Option<[f64; 3]> {
    let s = read("/proc/loadavg")?;
    let mut it = s.split_whitespace().map(|x| x.parse::<f64>().ok());
    Some([it.next()??, it.next()??, it.next()??])
}

fn machine(load_start: Option<[f64; 3]>) -> Value {
    let nproc = online_cpus();
    let cpu = read("/proc/cpuinfo").and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    });
    let mem = read("/proc/meminfo").and_then(|s| {
        let kib: f64 = s
            .lines()
            .find(|l| l.starts_with("MemTotal:"))?
            .split_whitespace()
            .nth(1)?
            .parse()
            .ok()?;
        Some((kib / 1024.0 / 1024.0 * 10.0).round() / 10.0)
    });
    json!({
        "nproc": nproc,
        "cpu_model": cpu,
        "kernel": read("/proc/sys/kernel/osrelease").map(|s| s.trim().to_string()),
        "mem_total_gib": mem,
        "load_average_at_start": load_start,
        "load_average_at_end": load_average(),
        "busy_poll_saturates_all_cores": nproc <= 2,
    })
}

/// The plan payloads' segments.
struct Plans {
    source: PlanSource,
    plan40: Vec<SegmentMsg>,
    plan200: Vec<SegmentMsg>,
}

impl Plans {
    fn segments(&self, p: Payload) -> &[SegmentMsg] {
        match p {
            Payload::Alert => &[],
            Payload::Plan40 => &self.plan40,
            Payload::Plan200 => &self.plan200,
        }
    }
}

struct Bench {
    cli: Cli,
    payloads: Vec<Payload>,
    modes: Vec<Mode>,
    transports: Vec<TransportKind>,
}

impl Bench {
    fn cfg(&self, p: Payload, mode: Mode) -> RunCfg {
        let rounds = self.cli.rounds.unwrap_or(p.default_rounds());
        RunCfg {
            mode,
            spin_ns: self.cli.spin_us * 1000,
            rounds,
            warmup: self.cli.warmup.unwrap_or(rounds.div_ceil(10)),
        }
    }
}

fn run_one(
    node: &fortune_interfaces::iceoryx2::prelude::Node<Svc>,
    peer: &mut Peer,
    plans: Option<&Plans>,
    t: TransportKind,
    p: Payload,
    cfg: RunCfg,
) -> Result<Row> {
    let mut template: Vec<SegmentMsg> = plans.map(|pl| pl.segments(p).to_vec()).unwrap_or_default();
    let n = template.len();
    let line = peer::run_line(t, cfg.mode, p, n, &cfg);
    let mut conn = peer.data.take().expect("data socket");
    let ctl = peer.ctl();
    let start = || -> Result<()> {
        ctl.send(&line)?;
        ctl.expect("ready")
    };
    let finish = || -> Result<()> {
        ctl.send("end")?;
        ctl.expect("done")
    };
    let r = match (t, p) {
        (TransportKind::Iceoryx2, Payload::Alert) => iox::ping_alert(node, cfg, start, finish),
        (TransportKind::Iceoryx2, _) => {
            iox::ping_plan(node, cfg, &mut template, p.uavs(), start, finish)
        }
        (TransportKind::Uds, Payload::Alert) => {
            uds::ping_alert(node, &mut conn, cfg, start, finish)
        }
        (TransportKind::Uds, _) => {
            uds::ping_plan(node, &mut conn, cfg, &template, p.uavs(), start, finish)
        }
    };
    peer.data = Some(conn);
    let m = match r {
        Ok(m) => m,
        Err(e) => {
            return Err(match peer.ctl().peer_error(Duration::from_secs(1)) {
                Some(msg) => e.context(format!("the echo peer reported: {msg}")),
                None => e,
            });
        }
    };
    Ok(Row {
        run: 0,
        transport: t,
        mode: cfg.mode,
        payload: p,
        bytes: m.bytes,
        rounds: cfg.rounds,
        warmup: cfg.warmup,
        s: Summary::of(&m.rtt_ns),
    })
}

fn fmt_ratio(a: f64, b: f64) -> String {
    if b > 0.0 {
        format!("{:.2}", a / b)
    } else {
        "-".into()
    }
}

fn print_table(rows: &[Row], bench: &Bench, plans: Option<&Plans>) {
    let both = bench.transports.len() == 2;
    eprintln!();
    eprintln!(
        "IPC hop = RTT/2, µs ({} per cell{})",
        bench
            .transports
            .iter()
            .map(|t| t.name())
            .collect::<Vec<_>>()
            .join(" | "),
        if both { " | ratio iceoryx2/uds" } else { "" }
    );
    if let Some(pl) = plans {
        eprintln!(
            "plan payloads: {} seed {} planned with {}: {} segments for {} UAVs ({} fly) = {:.2} segments/UAV; plan40 = {} segments, plan200 = {} segments",
            pl.source.preset,
            pl.source.seed,
            pl.source.method,
            pl.source.segments.len(),
            pl.source.uavs,
            pl.source.flying_uavs,
            pl.source.segments_per_uav(),
            pl.plan40.len(),
            pl.plan200.len()
        );
    }
    match bench.cli.pin {
        Some((a, b)) => eprintln!("pinned: pinger on CPU {a}, echo peer on CPU {b}"),
        None => eprintln!("not pinned: the scheduler places both processes"),
    }
    let cell_w = if both { 26 } else { 10 };
    eprintln!(
        "{:<8} {:<10} {:>15} {:>6}  {:^cw$}  {:^cw$}  {:^cw$}  {:^cw$}",
        "payload",
        "mode",
        "bytes",
        "rounds",
        "p50",
        "p99",
        "p99.9",
        "max",
        cw = cell_w
    );
    let sub = bench
        .transports
        .iter()
        .map(|t| format!("{:>8}", t.name()))
        .collect::<Vec<_>>()
        .join(" ")
        + if both { "    ratio" } else { "" };
    eprintln!(
        "{:<8} {:<10} {:>15} {:>6}  {sub:>cw$}  {sub:>cw$}  {sub:>cw$}  {sub:>cw$}",
        "",
        "",
        "",
        "",
        cw = cell_w
    );
    for &p in &bench.payloads {
        for &m in &bench.modes {
            let sel: Vec<&Row> = bench
                .transports
                .iter()
                .filter_map(|&t| {
                    rows.iter()
                        .find(|r| r.payload == p && r.mode == m && r.transport == t)
                })
                .collect();
            if sel.is_empty() {
                continue;
            }
            let bytes = sel
                .iter()
                .map(|r| r.bytes.to_string())
                .collect::<Vec<_>>()
                .join("/");
            let cell = |f: fn(&Summary) -> f64| -> String {
                let v: Vec<f64> = sel.iter().map(|r| f(&r.s) / 2.0).collect();
                let mut s = v
                    .iter()
                    .map(|x| format!("{x:>8.2}"))
                    .collect::<Vec<_>>()
                    .join(" ");
                if both && v.len() == 2 {
                    s.push_str(&format!(" {:>8}", fmt_ratio(v[0], v[1])));
                }
                s
            };
            eprintln!(
                "{:<8} {:<10} {:>15} {:>6}  {:>cw$}  {:>cw$}  {:>cw$}  {:>cw$}",
                p.name(),
                m.name(),
                bytes,
                sel[0].rounds,
                cell(|s| s.rtt_p50_us),
                cell(|s| s.rtt_p99_us),
                cell(|s| s.rtt_p999_us),
                cell(|s| s.rtt_max_us),
                cw = cell_w
            );
        }
    }
    let nproc = online_cpus();
    if nproc <= 2 && bench.modes.contains(&Mode::BusyPoll) {
        eprintln!(
            "note: {nproc} cores: in busy_poll both peers spin, which saturates every core; other load preempts a spinner (p99/max)."
        );
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Per (payload, mode, transport): the median over the runs of each run's
/// hop p50 and p99, and iceoryx2/uds of those medians.
fn medians(rows: &[Row], bench: &Bench) -> Vec<Value> {
    let mut out = Vec::new();
    for &p in &bench.payloads {
        for &m in &bench.modes {
            let of = |t: TransportKind, f: fn(&Summary) -> f64| {
                median(
                    rows.iter()
                        .filter(|r| r.payload == p && r.mode == m && r.transport == t)
                        .map(|r| f(&r.s) / 2.0)
                        .collect(),
                )
            };
            let mut row = json!({"payload": p.name(), "mode": m.name(), "runs": bench.cli.runs});
            for &t in &bench.transports {
                row[t.name()] = json!({
                    "p50_us": of(t, |s| s.rtt_p50_us),
                    "p99_us": of(t, |s| s.rtt_p99_us),
                });
            }
            if bench.transports.len() == 2 {
                let (i, u) = (TransportKind::Iceoryx2, TransportKind::Uds);
                row["ratio_p50"] = json!(of(i, |s| s.rtt_p50_us) / of(u, |s| s.rtt_p50_us));
                row["ratio_p99"] = json!(of(i, |s| s.rtt_p99_us) / of(u, |s| s.rtt_p99_us));
            }
            eprintln!(
                "median of {} runs: {:<8} {:<10} {}",
                bench.cli.runs,
                p.name(),
                m.name(),
                bench
                    .transports
                    .iter()
                    .map(|&t| format!(
                        "{} p50 {:.2} µs p99 {:.2} µs",
                        t.name(),
                        of(t, |s| s.rtt_p50_us),
                        of(t, |s| s.rtt_p99_us)
                    ))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
            out.push(row);
        }
    }
    out
}

fn ratios(rows: &[Row], bench: &Bench) -> Vec<Value> {
    let mut out = Vec::new();
    for &p in &bench.payloads {
        for &m in &bench.modes {
            let find = |t| {
                rows.iter()
                    .find(|r| r.payload == p && r.mode == m && r.transport == t)
            };
            if let (Some(i), Some(u)) = (find(TransportKind::Iceoryx2), find(TransportKind::Uds)) {
                let r = |a: f64, b: f64| if b > 0.0 { json!(a / b) } else { Value::Null };
                out.push(json!({
                    "payload": p.name(),
                    "mode": m.name(),
                    "p50": r(i.s.rtt_p50_us, u.s.rtt_p50_us),
                    "p99": r(i.s.rtt_p99_us, u.s.rtt_p99_us),
                    "p999": r(i.s.rtt_p999_us, u.s.rtt_p999_us),
                    "max": r(i.s.rtt_max_us, u.s.rtt_max_us),
                    "mean": r(i.s.rtt_mean_us, u.s.rtt_mean_us),
                }));
            }
        }
    }
    out
}

fn run(bench: Bench) -> Result<()> {
    let load_start = load_average();
    let deployment = Deployment::new(&format!("bench-ipc-{}", std::process::id()))?;
    let root = deployment.root();
    let result = (|| -> Result<(Vec<Row>, Option<Plans>, Vec<codec::Codec>)> {
        let plans = if bench.payloads.iter().any(|p| *p != Payload::Alert) {
            let source = payload::real_plan(bench.cli.seed)?;
            if source.segments.is_empty() {
                anyhow::bail!("the s3 plan (seed {}) has no segments", bench.cli.seed);
            }
            let plan40 = payload::replicate(&source, 40);
            let plan200 = payload::replicate(&source, 200);
            eprintln!(
                "plan payloads from {} seed {} ({}): {:.2} segments/UAV; plan40 {} segments, plan200 {} segments",
                source.preset,
                source.seed,
                source.method,
                source.segments_per_uav(),
                plan40.len(),
                plan200.len()
            );
            Some(Plans {
                source,
                plan40,
                plan200,
            })
        } else {
            None
        };
        let codecs: Vec<codec::Codec> = bench
            .payloads
            .iter()
            .map(|&p| {
                let segs = plans.as_ref().map(|pl| pl.segments(p)).unwrap_or(&[]);
                let iters = if p == Payload::Alert { 20_000 } else { 200 };
                codec::measure(p, segs, iters)
            })
            .collect();
        if let Some((a, _)) = bench.cli.pin {
            peer::pin_to_cpu(a)?;
        }
        let node = deployment.node::<Svc>("bench-ping")?;
        let mut peer = Peer::spawn(&deployment, bench.cli.pin.map(|(_, b)| b))?;
        let mut rows = Vec::new();
        for run in 0..bench.cli.runs {
            for &p in &bench.payloads {
                for &m in &bench.modes {
                    let cfg = bench.cfg(p, m);
                    for &t in &bench.transports {
                        let mut row = run_one(&node, &mut peer, plans.as_ref(), t, p, cfg)
                            .with_context(|| format!("{} {} {}", t.name(), m.name(), p.name()))?;
                        row.run = run;
                        eprintln!(
                            "  run {run:<3} {:<8} {:<10} {:<8} {:>8} B  hop p50 {:>8.2} µs  p99 {:>8.2} µs  max {:>9.2} µs",
                            p.name(),
                            m.name(),
                            t.name(),
                            row.bytes,
                            row.s.rtt_p50_us / 2.0,
                            row.s.rtt_p99_us / 2.0,
                            row.s.rtt_max_us / 2.0
                        );
                        rows.push(row);
                    }
                }
            }
        }
        peer.quit()?;
        Ok((rows, plans, codecs))
    })();
    // Every node of the deployment is gone now: drop its directory and
    // what iceoryx2 leaves in /dev/shm under the deployment's own prefix
    // (a small global-management segment survives even a clean shutdown).
    let _ = std::fs::remove_dir_all(&root);
    let prefix = format!("ft_{}_", deployment.name());
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for e in dir.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    let (rows, plans, codecs) = result?;
    // The table shows the last run; the medians below it cover them all.
    let last: Vec<Row> = rows
        .iter()
        .filter(|r| r.run + 1 == bench.cli.runs)
        .map(|r| Row {
            run: r.run,
            transport: r.transport,
            mode: r.mode,
            payload: r.payload,
            bytes: r.bytes,
            rounds: r.rounds,
            warmup: r.warmup,
            s: r.s.clone(),
        })
        .collect();
    print_table(&last, &bench, plans.as_ref());
    let meds = medians(&rows, &bench);
    eprintln!(
        "in-process cost of the bytes, p50 µs (no IPC): copy = write the payload once, encode/decode = postcard"
    );
    for c in &codecs {
        eprintln!(
            "  {:<8} copy {:>8.2}  encode {:>8.2}  decode {:>8.2}",
            c.payload.name(),
            c.copy_us,
            c.encode_us,
            c.decode_us
        );
    }
    if bench.cli.json {
        let plan = plans.as_ref().map(|pl| {
            json!({
                "preset": pl.source.preset,
                "seed": pl.source.seed,
                "method": pl.source.method,
                "uavs": pl.source.uavs,
                "flying_uavs": pl.source.flying_uavs,
                "segments": pl.source.segments.len(),
                "segments_per_uav": pl.source.segments_per_uav(),
                "plan40_segments": pl.plan40.len(),
                "plan200_segments": pl.plan200.len(),
            })
        });
        let out = json!({
            "machine": machine(load_start),
            "config": {
                "payloads": bench.payloads.iter().map(|p| p.name()).collect::<Vec<_>>(),
                "modes": bench.modes.iter().map(|m| m.name()).collect::<Vec<_>>(),
                "transports": bench.transports.iter().map(|t| t.name()).collect::<Vec<_>>(),
                "rounds": bench.cli.rounds,
                "warmup": bench.cli.warmup,
                "spin_us": bench.cli.spin_us,
                "pin": bench.cli.pin.map(|(a, b)| [a, b]),
                "runs": bench.cli.runs,
                "hop": "one-way hop = RTT/2; *_us fields are hops, rtt_*_us round trips",
                "bytes": "iceoryx2: sample payload + user header; uds: postcard frame incl. 4-byte length prefix (largest seen)",
            },
            "plan": plan,
            "results": rows.iter().map(Row::json).collect::<Vec<_>>(),
            "ratios": ratios(&last, &bench),
            "medians": meds,
            "codec": codecs.iter().map(codec::Codec::json).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some(peer::ECHO_CMD) {
        return match peer::echo_main(&args[2..]) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("fortune-bench-ipc echo peer: error: {e:#}");
                ExitCode::from(3)
            }
        };
    }
    // clap exits with 2 on bad arguments, 0 on --help / --version.
    let cli = Cli::parse();
    let bench = Bench {
        payloads: dedup(&cli.payloads),
        modes: dedup(&cli.modes),
        transports: dedup(&cli.transports),
        cli,
    };
    match run(bench) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fortune-bench-ipc: error: {e:#}");
            ExitCode::from(3)
        }
    }
}
