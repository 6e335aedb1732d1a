//! Observation histories → Type-II PoI windows, published on
//! `fortune/forecast/windows`.

use clap::Parser;
use fortune_forecast::ForecasterKind;
use fortune_services::args::ForecastArgs;
use fortune_services::common;
use std::process::ExitCode;

fn main() -> ExitCode {
    let a = ForecastArgs::parse();
    let _log = common::init_logging("forecast");
    common::exit((|| {
        let loaded = common::load_scenario(&a.common.scenario)?;
        let dep = common::deployment(&a.common.deployment)?;
        let node = dep.node::<fortune_interfaces::Ipc>("forecast")?;
        let f = a
            .forecast
            .unwrap_or_else(|| ForecasterKind::default_for(&loaded.scenario));
        let cfg = fortune_services::forecast::ForecastConfig {
            forecast: f,
            models: a.models.clone(),
            samples: a.samples,
            seed: a.seed,
            replan_every: a.closed.replan_every,
        };
        fortune_services::forecast::serve(&node, &loaded, &cfg)
    })())
}
