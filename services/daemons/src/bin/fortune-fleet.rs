//! Plan + path updates → fleet state every slot; the mission record.

use clap::Parser;
use fortune_interfaces::iceoryx2::prelude::ipc;
use fortune_services::args::FleetArgs;
use fortune_services::common;
use fortune_services::fleet::{Clock, FleetConfig};
use std::process::ExitCode;
use std::time::Duration;

fn main() -> ExitCode {
    let a = FleetArgs::parse();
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
