//! Plan + path updates → fleet state every slot; the mission record.

use clap::Parser;
use fortune_interfaces::iceoryx2::prelude::ipc;
use fortune_services::common::{self, CommonArgs};
use fortune_services::fleet::{Clock, FleetConfig};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// FORTUNE fleet executor: flies the plan slot by slot, applies path updates
/// at slot boundaries, publishes the fleet state at every boundary, and
/// writes the mission record (same format as `fortune mission -o`) when the
/// horizon ends. Exit 0 when the mission completed.
#[derive(Parser)]
#[command(name = "fortune-fleet", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// Online method name, for the record's labels.
    #[arg(long, default_value = "greedy")]
    online: fortune_adjust::OnlineMethod,
    /// Real-time clock: a slot lasts dt / SPEEDUP seconds of wall-clock
    /// (default: lock-step, each boundary waits for the adjuster).
    #[arg(long, value_name = "X")]
    realtime: Option<f64>,
    /// Mission record (JSON) written at the end.
    #[arg(long, short = 'o', value_name = "FILE")]
    record: Option<PathBuf>,
    /// Real time: how long a boundary waits for the adjuster, ms.
    #[arg(long, default_value_t = 2000, value_name = "MS")]
    boundary_timeout_ms: u64,
    /// Lock-step pacing: each boundary lasts at least this many ms.
    #[arg(long, default_value_t = 0, value_name = "MS")]
    min_slot_ms: u64,
    /// Stay up this long after the mission, seconds (SIGTERM ends it
    /// earlier).
    #[arg(long, default_value_t = 2.0, value_name = "S")]
    linger_s: f64,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let _log = common::init_logging("fleet");
    common::exit((|| {
        let loaded = common::load_scenario(&a.common.scenario)?;
        let dep = common::deployment(&a.common.deployment)?;
        let clock = match a.realtime {
            None => Clock::Lockstep,
            Some(x) if x.is_finite() && x > 0.0 => Clock::Realtime { speedup: x },
            Some(x) => {
                return Err(common::bad(format!(
                    "--realtime must be a positive speed-up, got {x}"
                )));
            }
        };
        if !(a.linger_s.is_finite() && a.linger_s >= 0.0) {
            return Err(common::bad("--linger-s must be a non-negative number"));
        }
        let cfg = FleetConfig {
            clock,
            online: a.online.to_string(),
            record: a.record.clone(),
            boundary_timeout: Duration::from_millis(a.boundary_timeout_ms),
            linger: Duration::from_secs_f64(a.linger_s),
            min_slot: Duration::from_millis(a.min_slot_ms),
        };
        let node = dep.node::<ipc::Service>("fleet")?;
        match fortune_services::fleet::serve(&node, &loaded, &cfg)? {
            Some(_) => Ok(()),
            None => Err(anyhow::anyhow!("stopped before the mission ended")),
        }
    })())
}
