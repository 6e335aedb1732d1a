//! Observation histories → Type-II PoI windows, published on
//! `fortune/forecast/windows`.

use clap::Parser;
use fortune_interfaces::iceoryx2::prelude::ipc;
use fortune_services::common::{self, CommonArgs};
use std::path::PathBuf;
use std::process::ExitCode;

/// FORTUNE forecast service (Module A): forecasts when each Type-II PoI is
/// active and publishes the windows (kept in the topic's history for late
/// joiners). Stops on SIGINT/SIGTERM.
#[derive(Parser)]
#[command(name = "fortune-forecast", version)]
struct Args {
    #[command(flatten)]
    common: CommonArgs,
    /// transformer, lstm, seasonal_naive, persistence, or oracle (the
    /// scenario's true windows). Default: transformer when every Type-II PoI
    /// carries observations, else oracle.
    #[arg(long)]
    forecast: Option<String>,
    /// Folder with transformer.onnx / lstm.onnx (default: the embedded
    /// models).
    #[arg(long, value_name = "DIR")]
    models: Option<PathBuf>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let _log = common::init_logging("forecast");
    common::exit((|| {
        let loaded = common::load_scenario(&a.common.scenario)?;
        let dep = common::deployment(&a.common.deployment)?;
        let node = dep.node::<ipc::Service>("forecast")?;
        let f = a
            .forecast
            .clone()
            .unwrap_or_else(|| fortune_forecast::choice::default_for(&loaded.scenario).into());
        fortune_services::forecast::serve(&node, &loaded, &f, a.models.as_deref())
    })())
}
