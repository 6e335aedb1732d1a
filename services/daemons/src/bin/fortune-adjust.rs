//! Plan + fleet state + alerts → path updates and decisions.

use clap::Parser;
use fortune_interfaces::iceoryx2::prelude::ipc;
use fortune_services::adjust::AdjustConfig;
use fortune_services::common::{self, CommonArgs};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// FORTUNE online adjuster (Module C): decides every Type-III alert
/// (accepted with a cooperative UAV group, or rejected with a reason) and
/// publishes the group's new paths. Journals its decisions so a restart
/// resumes without duplicates. Stops on SIGINT/SIGTERM.
#[derive(Parser)]
#[command(name = "fortune-adjust", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Online method: greedy, dist, reward, random, none.
    #[arg(long, default_value = "greedy")]
    online: fortune_adjust::OnlineMethod,
    /// Seed (the `random` method draws from it).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Decide alerts on arrival (real-time clock) instead of when the
    /// injector closes a boundary (lock-step).
    #[arg(long)]
    realtime: bool,
    /// Latency mode: keep polling this many microseconds after activity
    /// before blocking (0: always block). Only one service should spin on a
    /// 2-core machine.
    #[arg(long, default_value_t = 0, value_name = "US")]
    spin_us: u64,
    /// Decision journal (append-only JSONL) replayed on restart.
    #[arg(long, value_name = "FILE")]
    journal: Option<PathBuf>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let _log = common::init_logging("adjust");
    common::exit((|| {
        let loaded = common::load_scenario(&a.common.scenario)?;
        let dep = common::deployment(&a.common.deployment)?;
        let cfg = AdjustConfig {
            online: a.online,
            seed: a.seed,
            realtime: a.realtime,
            spin: Duration::from_micros(a.spin_us),
            journal: a.journal.clone(),
            adjuster: Default::default(),
        };
        let node = dep.node::<ipc::Service>("adjust")?;
        fortune_services::adjust::serve(&node, &loaded, &cfg)
    })())
}
