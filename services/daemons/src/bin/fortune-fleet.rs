//! Plan + path updates → fleet state every slot; the mission record.

use clap::Parser;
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
            Some(x) => {
                common::realtime_slot("--realtime", loaded.scenario.params.dt_s, x)?;
                Clock::Realtime { speedup: x }
            }
        };
        // A day at most: the linger is added to the clock, which must not
        // overflow.
        let linger = common::seconds("--linger-s", a.linger_s, 86_400.0)?;
        for (flag, ms) in [
            ("--boundary-timeout-ms", a.boundary_timeout_ms),
            ("--take-off-wait-ms", a.take_off_wait_ms),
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
            online: a.online,
            record: a.record.clone(),
            boundary_timeout: Duration::from_millis(a.boundary_timeout_ms),
            take_off_wait: Duration::from_millis(a.take_off_wait_ms),
            linger,
            min_slot: Duration::from_millis(a.min_slot_ms),
            journal: a.journal.clone(),
            resume: a.resume,
        };
        let node = dep.node::<fortune_interfaces::Ipc>("fleet")?;
        match fortune_services::fleet::serve(&node, &loaded, &cfg)? {
            Some(_) => Ok(()),
            None => Err(anyhow::anyhow!("stopped before the mission ended")),
        }
    })())
}
