//! Scenario + windows → offline plan, published on `fortune/plan/*`.

use clap::Parser;
use fortune_services::args::PlanArgs;
use fortune_services::common;
use fortune_services::plan::{PlanConfig, stopping};
use std::process::ExitCode;

fn main() -> ExitCode {
    let a = PlanArgs::parse();
    let _log = common::init_logging("plan");
    common::exit((|| {
        let loaded = common::load_scenario(&a.common.scenario)?;
        let dep = common::deployment(&a.common.deployment)?;
        if a.threads == Some(0) {
            return Err(common::bad("--threads must be at least 1"));
        }
        if a.replan_wall_ms == Some(0) {
            return Err(common::bad("--replan-wall-ms must be at least 1"));
        }
        if a.replan_budget == 0 {
            return Err(common::bad(
                "--replan-budget must be at least 1 decoder call",
            ));
        }
        let cfg = PlanConfig {
            method: a.method,
            seed: a.seed,
            stop: stopping(a.budget)?,
            threads: a.threads,
            replan_every: a.closed.replan_every,
            replan_stop: fortune_plan::opt::Stopping {
                max_wall: a.replan_wall_ms.map(std::time::Duration::from_millis),
                ..stopping(Some(a.replan_budget))?
            },
            replan_lag: a.replan_lag,
            online: a.online,
            adjuster: Default::default(),
            journal: a.journal.clone(),
        };
        let node = dep.node::<fortune_interfaces::Ipc>("plan")?;
        fortune_services::plan::serve(&node, &loaded, &cfg)
    })())
}
