//! Forecasters by name, as the command line and the services select them.

use crate::{Forecaster, OnnxForecaster, Persistence, SeasonalNaive, embedded};
use fortune_model::{PoiKind, Scenario};
use std::path::Path;

/// The names accepted by `--forecast`; `oracle` means the scenario's true
/// windows.
pub const NAMES: [&str; 5] = [
    "transformer",
    "lstm",
    "seasonal_naive",
    "persistence",
    "oracle",
];

/// The forecaster called `name` (`None` for `oracle`), ONNX models from
/// `models` (a folder with transformer.onnx / lstm.onnx) or the embedded
/// copies.
pub fn by_name(name: &str, models: Option<&Path>) -> Result<Option<Box<dyn Forecaster>>, String> {
    let onnx =
        |file: &str, embedded: &'static [u8]| -> Result<Option<Box<dyn Forecaster>>, String> {
            let f = match models {
                Some(dir) => OnnxForecaster::from_path(dir.join(file)),
                None => OnnxForecaster::from_bytes(file.trim_end_matches(".onnx"), embedded),
            };
            f.map(|f| Some(Box::new(f) as Box<dyn Forecaster>))
                .map_err(|e| format!("cannot load the {file} model: {e}"))
        };
    match name {
        "transformer" => onnx("transformer.onnx", embedded::TRANSFORMER_ONNX),
        "lstm" => onnx("lstm.onnx", embedded::LSTM_ONNX),
        "seasonal_naive" => Ok(Some(Box::new(SeasonalNaive))),
        "persistence" => Ok(Some(Box::new(Persistence))),
        "oracle" => Ok(None),
        other => Err(format!(
            "unknown forecaster '{other}' (expected one of {})",
            NAMES.join(", ")
        )),
    }
}

/// Whether there are Type-II PoIs and every one carries an observation
/// history (so their windows can be forecast).
pub fn has_histories(sc: &Scenario) -> bool {
    let mut type2 = sc
        .pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .peekable();
    type2.peek().is_some() && type2.all(|p| p.observations.is_some())
}

/// The default forecaster of a scenario: the Transformer when it can run,
/// else the true windows.
pub fn default_for(sc: &Scenario) -> &'static str {
    if has_histories(sc) {
        "transformer"
    } else {
        "oracle"
    }
}
