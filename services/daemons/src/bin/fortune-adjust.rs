//! Plan + fleet state + alerts → path updates and decisions.

use clap::Parser;
use fortune_services::adjust::AdjustConfig;
use fortune_services::args::AdjustArgs;
use fortune_services::common;
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    let a = AdjustArgs::parse();
    let _log = common::init_logging("adjust");
    common::exit((|| {
        let loaded = common::load_scenario(&a.common.scenario)?;
        let dep = common::deployment(&a.common.deployment)?;
        // A spin budget is a latency knob of microseconds to milliseconds;
        // past a second it only burns the core (and a huge one would
        // overflow the clock).
        if a.spin_us > 1_000_000 {
            return Err(common::bad(format!(
                "--spin-us must be at most 1000000 (a second), got {}",
                a.spin_us
            )));
        }
        let cfg = AdjustConfig {
            online: a.online,
            seed: a.seed,
            realtime: a.realtime,
            spin: Duration::from_micros(a.spin_us),
            journal: a.journal.clone(),
            adjuster: Default::default(),
            backlog: a.backlog,
        };
        let node = dep.node::<fortune_interfaces::Ipc>("adjust")?;
        fortune_services::adjust::serve(&node, &loaded, &cfg)
    })())
}
