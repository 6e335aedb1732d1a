//! Scenario + windows → offline plan, published on `fortune/plan/*`.

use clap::Parser;
use fortune_interfaces::iceoryx2::prelude::ipc;
use fortune_services::common::{self, CommonArgs};
use fortune_services::plan::{PlanConfig, stopping};
use std::process::ExitCode;

/// FORTUNE planning service (Module B): plans all UAVs offline when the
/// Type-II windows arrive, publishes the plan (segments and priority
/// vector), and plans again on new windows or a re-plan request. Stops on
/// SIGINT/SIGTERM.
#[derive(Parser)]
#[command(name = "fortune-plan", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Offline method: es2a, ssa, ga, pso, disg, pureon.
    #[arg(long, default_value = "es2a")]
    method: fortune_plan::Method,
    /// Seed of the optimizer (same seed ⇒ same plan, on any thread count).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Budget in decoder calls (default: the SPEC's).
    #[arg(long, value_name = "CALLS")]
    budget: Option<u64>,
    /// Worker threads for fitness evaluation (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let _log = common::init_logging("plan");
    common::exit((|| {
        let loaded = common::load_scenario(&a.common.scenario)?;
        let dep = common::deployment(&a.common.deployment)?;
        if a.threads == Some(0) {
            return Err(common::bad("--threads must be at least 1"));
        }
        let cfg = PlanConfig {
            method: a.method,
            seed: a.seed,
            stop: stopping(a.budget)?,
            threads: a.threads,
        };
        let node = dep.node::<ipc::Service>("plan")?;
        fortune_services::plan::serve(&node, &loaded, &cfg)
    })())
}
