//! fortune-forecast: observation histories → Type-II PoI windows.
//!
//! Publishes one windows revision at start (history 1, so planners that
//! start later still get it) and then idles on its WaitSet.

use crate::common::{Heartbeat, Loaded};
use crate::wire::{Windows, windows_to_msgs};
use anyhow::{Context, Result};
use fortune_interfaces::{Ports, Transport, Wake, WindowsHeader, role, source, state};
use fortune_model::{PoiKind, Scenario};
use std::path::Path;
use std::time::Duration;

/// Windows of every Type-II PoI: forecast by `forecaster`, or the
/// scenario's true windows for `oracle`.
pub fn windows(sc: &Scenario, forecaster: &str, models: Option<&Path>) -> Result<Windows> {
    let f = fortune_forecast::choice::by_name(forecaster, models).map_err(crate::common::bad)?;
    match f {
        None => Ok(sc
            .pois
            .iter()
            .filter(|p| p.kind == PoiKind::TypeII)
            .map(|p| (p.id, p.windows.clone()))
            .collect()),
        Some(f) => {
            if !fortune_forecast::choice::has_histories(sc) {
                return Err(crate::common::bad(format!(
                    "--forecast {forecaster} needs observation histories on every Type-II PoI; this scenario has none"
                )));
            }
            fortune_forecast::forecast_windows(sc, f.as_ref())
                .map_err(|e| crate::common::bad(format!("forecast failed: {e}")))
        }
    }
}

pub fn serve<S: Transport>(
    node: &fortune_interfaces::iceoryx2::prelude::Node<S>,
    loaded: &Loaded,
    forecaster: &str,
    models: Option<&Path>,
) -> Result<()> {
    let ports = Ports::new(node, role::FORECAST);
    let mut hb = Heartbeat::new(&ports)?;
    hb.tick()?;
    let control = ports.control_in()?;
    let w = windows(&loaded.scenario, forecaster, models)?;
    let msgs = windows_to_msgs(&w);
    let mut out = ports.windows_out()?;
    out.send_slice(
        WindowsHeader {
            revision: 1,
            source: source::code(forecaster).unwrap_or(u32::MAX),
            n_windows: msgs.len() as u32,
            scenario_hash: loaded.hash,
            ..Default::default()
        },
        &msgs,
    )
    .context("publishing windows")?;
    tracing::info!(
        forecaster,
        pois = w.len(),
        windows = msgs.len(),
        "windows published"
    );
    hb.set(state::READY)?;
    let ws = fortune_interfaces::waitset::<S>()?;
    let _g = S::attach(&ws, control.listener())?;
    loop {
        match fortune_interfaces::wait(&ws, Duration::from_millis(200))? {
            Wake::Terminate => break,
            Wake::Activity => {
                control.clear_events();
                let mut stop = false;
                while let Some(c) = control.receive()? {
                    stop |=
                        c.header.schema_ok() && c.command == fortune_interfaces::command::SHUTDOWN;
                }
                if stop {
                    break;
                }
            }
            Wake::Timeout => {}
        }
        out.update_connections();
        hb.tick()?;
    }
    hb.set(state::STOPPING)?;
    tracing::info!("stopped");
    Ok(())
}
