//! What every service binary shares: arguments, logging, the scenario,
//! heartbeats and exit codes.

use anyhow::{Context, Result};
use clap::Args;
use fortune_interfaces::{Deployment, HeartbeatMsg, IpcError, Out, Ports, Transport, state};
use fortune_model::Scenario;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Where the FORTUNE binaries are: `FORTUNE_BIN_DIR`, else beside this
/// program (a supervisor or client starts its siblings from there).
pub fn bin_dir() -> PathBuf {
    if let Ok(d) = std::env::var("FORTUNE_BIN_DIR") {
        return PathBuf::from(d);
    }
    std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
        .unwrap_or_default()
}

/// A child started from `cmd` gets SIGTERM when its parent dies (even by
/// SIGKILL), and so shuts down cleanly instead of running on alone.
pub fn die_with_parent(cmd: &mut std::process::Command) -> &mut std::process::Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        })
    }
}

/// Stop a child: SIGTERM, then SIGKILL if it is still there after `grace`.
pub fn terminate(c: &mut std::process::Child, grace: Duration) {
    if c.try_wait().ok().flatten().is_some() {
        return;
    }
    // SAFETY: signalling our own child by pid.
    unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
    let t = Instant::now();
    while t.elapsed() < grace {
        if c.try_wait().ok().flatten().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = c.kill();
    let _ = c.wait();
}

/// Bad input: exit code 2 (as the `fortune` command line).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

pub fn bad(msg: impl Into<String>) -> anyhow::Error {
    BadInput(msg.into()).into()
}

/// Map a service's result to its exit code: 0 done, 2 bad input, 1 else.
pub fn exit(r: Result<()>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<BadInput>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

#[derive(Args, Clone, Debug, PartialEq)]
pub struct CommonArgs {
    /// Scenario file (JSON, `fortune scenario`): the static inputs every
    /// service starts from.
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// Deployment name: its own iceoryx2 root path and shared-memory prefix,
    /// so deployments never see each other.
    #[arg(long, env = fortune_interfaces::DEPLOYMENT_ENV, default_value = "default")]
    pub deployment: String,
}

/// Structured logs on stderr; `RUST_LOG` sets the level (default info).
/// Every line carries the service's name (the returned span; keep it
/// alive for the life of `main`), so the interleaved logs of a deployment
/// stay readable.
pub fn init_logging(service: &'static str) -> tracing::span::EnteredSpan {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        // Colour only for a person at a terminal: the logs of a
        // supervised deployment usually go to a file or a pipe.
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .try_init();
    tracing::info_span!("svc", name = service).entered()
}

/// The scenario, checked once, and the hash of its file.
pub struct Loaded {
    pub scenario: Scenario,
    pub hash: u64,
}

pub fn load_scenario(path: &Path) -> Result<Loaded> {
    let bytes = std::fs::read(path)
        .map_err(|e| bad(format!("{}: cannot read scenario: {e}", path.display())))?;
    let text = String::from_utf8(bytes.clone())
        .map_err(|_| bad(format!("{}: scenario is not UTF-8", path.display())))?;
    let scenario = Scenario::from_json(&text)
        .map_err(|e| bad(format!("{}: invalid scenario: {e}", path.display())))?;
    let groups = fortune_model::physics::max_collectors(&scenario.params);
    if groups as usize > fortune_interfaces::MAX_GROUP {
        return Err(bad(format!(
            "{}: groups of up to {} UAVs (from s_max and theta_max) exceed the wire limit of {} UAVs per group",
            path.display(),
            groups,
            fortune_interfaces::MAX_GROUP
        )));
    }
    Ok(Loaded {
        scenario,
        hash: crate::convert::fnv1a(text.as_bytes()),
    })
}

pub fn deployment(name: &str) -> Result<Deployment> {
    Deployment::new(name).map_err(|e| bad(e.to_string()))
}

/// Why joining `dep` failed, for a person: iceoryx2 creates a deployment's
/// files owner-only (docs/security.md), so a process of another user gets
/// `InsufficientPermissions` (or a failed node creation) from deep inside
/// iceoryx2. When the deployment's root belongs to another user, say so;
/// otherwise keep iceoryx2's error.
pub fn join_error(dep: &Deployment) -> impl Fn(IpcError) -> anyhow::Error + '_ {
    move |e| {
        use std::os::unix::fs::MetadataExt;
        let root = dep.root();
        // SAFETY: geteuid has no preconditions and cannot fail.
        let me = unsafe { libc::geteuid() };
        match std::fs::metadata(&root) {
            Ok(m) if m.uid() != me => bad(format!(
                "refused: deployment '{}' belongs to uid {} ({} is mode {:o}); its shared-memory \
                 files are owner-only, so this process (uid {me}) can neither send to it nor read \
                 from it; run as the deployment's user (see docs/security.md) [{e}]",
                dep.name(),
                m.uid(),
                root.display(),
                m.mode() & 0o7777
            )),
            _ => e.into(),
        }
    }
}

/// Publishes this service's heartbeat on state changes and once a second.
pub struct Heartbeat<S: Transport> {
    out: Out<S, HeartbeatMsg, ()>,
    last: Option<Instant>,
    pub state: u32,
    pub slot: u32,
    pub plan_revision: u64,
}

pub const HEARTBEAT_PERIOD: Duration = Duration::from_secs(1);

impl<S: Transport> Heartbeat<S> {
    pub fn new(ports: &Ports<'_, S>) -> Result<Self> {
        Ok(Self {
            out: ports.heartbeat_out()?,
            last: None,
            state: state::STARTING,
            slot: 0,
            plan_revision: 0,
        })
    }

    pub fn set(&mut self, st: u32) -> Result<()> {
        if self.state != st {
            self.state = st;
            self.last = None;
        }
        self.tick()
    }

    /// Send if due.
    pub fn tick(&mut self) -> Result<()> {
        if self.last.is_some_and(|t| t.elapsed() < HEARTBEAT_PERIOD) {
            return Ok(());
        }
        self.last = Some(Instant::now());
        self.out
            .send(HeartbeatMsg {
                state: self.state,
                slot: self.slot,
                plan_revision: self.plan_revision,
                ..Default::default()
            })
            .context("sending heartbeat")?;
        Ok(())
    }
}

static RECEIVE_REFUSALS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// A receive whose failure is refused instead of aborting the caller: a
/// peer that breaks a topic's connections (iceoryx2 then fails every
/// receive on it) or a sample that cannot be had is logged and counted,
/// and the caller goes on as if the topic had nothing new. Logged at the
/// 1st, 2nd, 4th, 8th … refusal, so a topic that stays broken cannot flood
/// the log.
pub fn received<T>(r: Result<Option<T>, IpcError>) -> Option<T> {
    match r {
        Ok(x) => x,
        Err(e) => {
            let n = RECEIVE_REFUSALS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if n.is_power_of_two() {
                tracing::error!(refusals = n, "{e}: refused; going on without it");
            }
            None
        }
    }
}

/// Receives refused by [`received`] in this process so far.
pub fn receive_refusals() -> u64 {
    RECEIVE_REFUSALS.load(std::sync::atomic::Ordering::Relaxed)
}

/// Longest wall-clock time a flag may ask to wait or run, seconds (ten
/// days): anything past it is a typo, and every sum with the clock stays
/// far from what an `Instant` holds.
pub const MAX_WAIT_S: f64 = 864_000.0;

/// Longest real-time slot, seconds of wall-clock (a day).
pub const MAX_REALTIME_SLOT_S: f64 = 86_400.0;

/// The slowest open-loop alert stream: one alert a day on average. Slower
/// rates would schedule the next alert past any mission (and past what a
/// `Duration` holds).
pub const MIN_RATE: f64 = 1.0 / 86_400.0;

/// A flag in seconds: finite and in `[0, max]`, as a `Duration`.
pub fn seconds(flag: &str, v: f64, max: f64) -> Result<Duration> {
    if v.is_finite() && (0.0..=max).contains(&v) {
        // In range, so the conversion cannot fail.
        Duration::try_from_secs_f64(v).map_err(|e| bad(format!("{flag} {v}: {e}")))
    } else {
        Err(bad(format!(
            "{flag} must be between 0 and {max} seconds, got {v:e}"
        )))
    }
}

/// The wall-clock length of a real-time slot, `dt / speedup`, or why the
/// speed-up gives none (`flag` names it in the message). Every process
/// that runs the real-time clock (the supervisor, the fleet) checks it the
/// same way, before anything starts.
pub fn realtime_slot(flag: &str, dt_s: f64, speedup: f64) -> Result<Duration> {
    if !(speedup.is_finite() && speedup > 0.0) {
        return Err(bad(format!(
            "{flag} must be a positive speed-up, got {speedup:e}"
        )));
    }
    let slot = dt_s / speedup;
    if slot.is_nan() || slot > MAX_REALTIME_SLOT_S {
        return Err(bad(format!(
            "{flag} {speedup:e}: a slot of {dt_s} s would last {slot:e} s of wall-clock, more than a day; use a speed-up of at least {:e}",
            dt_s / MAX_REALTIME_SLOT_S
        )));
    }
    Duration::try_from_secs_f64(slot).map_err(|e| bad(format!("{flag} {speedup:e}: {e}")))
}

/// An open-loop alert rate (alerts per second): 0 (as fast as possible)
/// or at least [`MIN_RATE`], finite.
pub fn check_rate(flag: &str, rate: f64) -> Result<()> {
    if rate.is_finite() && (rate == 0.0 || (MIN_RATE..=1e9).contains(&rate)) {
        Ok(())
    } else {
        Err(bad(format!(
            "{flag} must be 0 (as fast as possible) or between one alert a day ({MIN_RATE:.3e} alerts/s) and 1e9 alerts/s, got {rate:e}"
        )))
    }
}

#[cfg(test)]
mod flag_tests {
    use super::*;

    fn is_bad(r: Result<impl std::fmt::Debug>) -> String {
        let e = r.unwrap_err();
        assert!(e.downcast_ref::<BadInput>().is_some(), "{e}");
        e.to_string()
    }

    #[test]
    fn speed_ups_that_give_no_usable_slot_are_bad_input() {
        assert_eq!(
            realtime_slot("--speedup", 60.0, 60.0).unwrap(),
            Duration::from_secs(1)
        );
        // Huge speed-ups give very short slots: valid, the clock just runs.
        assert!(realtime_slot("--speedup", 60.0, 1e300).is_ok());
        for x in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e-300, 1e-4] {
            let e = is_bad(realtime_slot("--speedup", 60.0, x));
            assert!(e.starts_with("--speedup "), "{e}");
        }
        let e = is_bad(realtime_slot("--speedup", 60.0, 1e-300));
        assert!(e.contains("more than a day"), "{e}");
    }

    #[test]
    fn rates_and_seconds_out_of_range_are_bad_input() {
        for r in [0.0, MIN_RATE, 1.0, 1e6] {
            check_rate("--rate", r).unwrap();
        }
        for r in [1e-300, -1.0, f64::NAN, f64::INFINITY, 1e300] {
            assert!(is_bad(check_rate("--rate", r)).starts_with("--rate must be"));
        }
        assert_eq!(
            seconds("--drain-s", 1.5, MAX_WAIT_S).unwrap(),
            Duration::from_millis(1500)
        );
        for s in [-1.0, f64::NAN, f64::INFINITY, 1e300] {
            assert!(is_bad(seconds("--drain-s", s, MAX_WAIT_S)).starts_with("--drain-s must be"));
        }
    }
}

#[cfg(test)]
mod received_tests {
    use super::*;
    use fortune_interfaces::iceoryx2::prelude::local;
    use fortune_interfaces::{AlertMsg, role};

    /// A receive that fails (here: the subscriber holds more samples than
    /// iceoryx2 lends out) is refused and counted, not an error the caller
    /// aborts on; the topic works again once the cause is gone.
    #[test]
    fn a_failing_receive_is_refused_and_counted() {
        let d = Deployment::new(&format!("wire-recv-{}", std::process::id())).unwrap();
        let node = d.node::<local::Service>("t").unwrap();
        let ports = Ports::new(&node, role::INJECT);
        let mut out = ports.alerts_out().unwrap();
        let input = ports.alerts_in().unwrap();
        for id in 0..64 {
            out.send(AlertMsg {
                id,
                ..Default::default()
            })
            .unwrap();
        }
        let before = receive_refusals();
        let mut held = Vec::new();
        loop {
            let r = input.receive();
            let failed = r.is_err();
            match received(r) {
                Some(s) => held.push(s),
                None => {
                    assert!(failed, "the topic ran dry before a receive failed");
                    break;
                }
            }
            assert!(held.len() < 64, "no receive failed");
        }
        assert_eq!(receive_refusals(), before + 1);
        held.clear();
        assert!(received(input.receive()).is_some());
    }
}
