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
        // A day at most: the linger is added to the clock, which must not
        // overflow.
        if !(a.linger_s.is_finite() && (0.0..=86_400.0).contains(&a.linger_s)) {
            return Err(common::bad(format!(
                "--linger-s must be between 0 and 86400 seconds, got {}",
                a.linger_s
            )));
        }
        for (flag, ms) in [
            ("--boundary-timeout-ms", a.boundary_timeout_ms),
            ("--min-slot-ms", a.min_slot_ms),
        ] {
            if ms > 86_400_000 {
                return Err(common::bad(format!(
                    "{flag} must be at most 86400000 (a day), got {ms}"
                )));
            }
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
