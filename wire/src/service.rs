//! What every service binary shares: arguments, logging, the scenario,
//! heartbeats and exit codes.

use anyhow::{Context, Result};
use clap::Args;
use fortune_interfaces::{Deployment, HeartbeatMsg, Out, Ports, Transport, state};
use fortune_model::Scenario;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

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
