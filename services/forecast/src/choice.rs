//! The forecasters by kind, as the command line and the services select them.

use crate::prob::{Calibration, CalibrationFile};
use crate::ridge::{Ridge, RidgeError};
use crate::{ForecastError, Forecaster, OnnxForecaster, Persistence, SeasonalNaive, embedded};
use fortune_model::{PoiKind, Scenario};
use std::fmt;
use std::path::Path;
use std::str::FromStr;

/// Where the Type-II windows a planner sees come from: one of the
/// forecasters, or the scenario's true windows (`oracle`). The single
/// registry of forecaster names: `--forecast` of every binary parses into
/// it, and the name is what plans, records and reports carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum ForecasterKind {
    /// The Transformer (Module A).
    Transformer,
    /// The LSTM baseline.
    Lstm,
    /// Same step on the previous comparable day.
    #[value(name = "seasonal_naive")]
    SeasonalNaive,
    /// Last observed value repeated.
    Persistence,
    /// Ridge regression on lagged and previous-day counts (`models/ridge.json`).
    Ridge,
    /// The scenario's true windows (no forecast error).
    Oracle,
}

/// A forecaster that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum ChoiceError {
    #[error(
        "unknown forecaster '{0}' (expected one of transformer, lstm, seasonal_naive, persistence, ridge, oracle)"
    )]
    Unknown(String),
    #[error("cannot load the {file} model: {source}")]
    Model {
        file: &'static str,
        #[source]
        source: ForecastError,
    },
    #[error("cannot load the ridge model {file}: {source}")]
    Ridge {
        file: String,
        #[source]
        source: Box<RidgeError>,
    },
    #[error("cannot load the calibration {file}: {source}")]
    Calibration {
        file: String,
        #[source]
        source: Box<ForecastError>,
    },
}

impl ForecasterKind {
    pub const ALL: [ForecasterKind; 6] = [
        Self::Transformer,
        Self::Lstm,
        Self::SeasonalNaive,
        Self::Persistence,
        Self::Ridge,
        Self::Oracle,
    ];

    /// The forecasters proper (every kind but the oracle), in the order
    /// of the model card.
    pub const FORECASTERS: [ForecasterKind; 5] = [
        Self::Transformer,
        Self::Lstm,
        Self::SeasonalNaive,
        Self::Persistence,
        Self::Ridge,
    ];

    /// The forecasters with a residual calibration (`models/calibration.json`).
    pub const CALIBRATED: [ForecasterKind; 4] = [
        Self::Transformer,
        Self::Lstm,
        Self::SeasonalNaive,
        Self::Ridge,
    ];

    /// The stable name (`--forecast` value, `Forecaster::name`, the
    /// `forecast` field of reports).
    pub fn name(self) -> &'static str {
        match self {
            Self::Transformer => "transformer",
            Self::Lstm => "lstm",
            Self::SeasonalNaive => "seasonal_naive",
            Self::Persistence => "persistence",
            Self::Ridge => "ridge",
            Self::Oracle => "oracle",
        }
    }

    /// The product's forecaster: the lowest Brier score of P(active) on the
    /// Basel test split (results/forecast-prob).
    pub const DEFAULT: Self = Self::Transformer;

    /// The default of a scenario: [`Self::DEFAULT`] when it can run (every
    /// Type-II PoI carries an observation history), else the true windows.
    pub fn default_for(sc: &Scenario) -> Self {
        if has_histories(sc) {
            Self::DEFAULT
        } else {
            Self::Oracle
        }
    }

    /// The forecaster (`None` for the oracle); models from `models` (a
    /// folder with transformer.onnx / lstm.onnx / ridge.json) or the
    /// embedded copies.
    pub fn forecaster(
        self,
        models: Option<&Path>,
    ) -> Result<Option<Box<dyn Forecaster>>, ChoiceError> {
        let onnx = |file: &'static str, embedded: &'static [u8]| {
            let f = match models {
                Some(dir) => OnnxForecaster::from_path(dir.join(file)),
                None => OnnxForecaster::from_bytes(file.trim_end_matches(".onnx"), embedded),
            };
            f.map(|f| Some(Box::new(f) as Box<dyn Forecaster>))
                .map_err(|source| ChoiceError::Model { file, source })
        };
        match self {
            Self::Transformer => onnx("transformer.onnx", embedded::TRANSFORMER_ONNX),
            Self::Lstm => onnx("lstm.onnx", embedded::LSTM_ONNX),
            Self::SeasonalNaive => Ok(Some(Box::new(SeasonalNaive))),
            Self::Persistence => Ok(Some(Box::new(Persistence))),
            Self::Ridge => {
                let (file, text) = read_or_embedded(models, "ridge.json", embedded::RIDGE_JSON)
                    .map_err(|(file, source)| ChoiceError::Ridge {
                        file,
                        source: Box::new(RidgeError::Data(source)),
                    })?;
                let r = Ridge::from_json(&text).map_err(|source| ChoiceError::Ridge {
                    file,
                    source: Box::new(source),
                })?;
                Ok(Some(Box::new(r)))
            }
            Self::Oracle => Ok(None),
        }
    }

    /// The residual calibration of this forecaster, from `models`
    /// (calibration.json) or the embedded copy; `None` for a kind without
    /// one (persistence, oracle).
    pub fn calibration(self, models: Option<&Path>) -> Result<Option<Calibration>, ChoiceError> {
        if !Self::CALIBRATED.contains(&self) {
            return Ok(None);
        }
        let (file, text) = read_or_embedded(models, "calibration.json", embedded::CALIBRATION_JSON)
            .map_err(|(file, source)| ChoiceError::Calibration {
                file,
                source: Box::new(source),
            })?;
        CalibrationFile::parse(&text)
            .and_then(|c| c.get(self.name()))
            .map(Some)
            .map_err(|source| ChoiceError::Calibration {
                file,
                source: Box::new(source),
            })
    }
}

/// `dir/file` when a folder is given, else the embedded text; the name for
/// messages comes along.
fn read_or_embedded(
    dir: Option<&Path>,
    file: &str,
    embedded: &'static str,
) -> Result<(String, String), (String, ForecastError)> {
    match dir {
        None => Ok((format!("{file} (embedded)"), embedded.to_string())),
        Some(d) => {
            let path = d.join(file);
            let name = path.display().to_string();
            std::fs::read_to_string(&path)
                .map(|t| (name.clone(), t))
                .map_err(|source| (name.clone(), ForecastError::ModelIo { path: name, source }))
        }
    }
}

impl fmt::Display for ForecasterKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ForecasterKind {
    type Err = ChoiceError;
    fn from_str(s: &str) -> Result<Self, ChoiceError> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| ChoiceError::Unknown(s.to_string()))
    }
}

/// The forecaster called `name` (`None` for `oracle`); see
/// [`ForecasterKind::forecaster`].
pub fn by_name(name: &str, models: Option<&Path>) -> Result<Option<Box<dyn Forecaster>>, String> {
    name.parse::<ForecasterKind>()
        .and_then(|k| k.forecaster(models))
        .map_err(|e| e.to_string())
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn the_command_line_spelling_is_the_name() {
        for k in ForecasterKind::ALL {
            let v = k.to_possible_value().map(|v| v.get_name().to_string());
            assert_eq!(v.as_deref(), Some(k.name()), "{k:?}");
            assert_eq!(k.name().parse::<ForecasterKind>().ok(), Some(k));
            assert_eq!(
                <ForecasterKind as ValueEnum>::from_str(k.name(), false).ok(),
                Some(k)
            );
        }
        assert_eq!(ForecasterKind::value_variants(), &ForecasterKind::ALL);
        assert!("seasonal-naive".parse::<ForecasterKind>().is_err());
    }

    #[test]
    fn every_forecaster_reports_its_kind_name() {
        for k in ForecasterKind::FORECASTERS {
            let f = k.forecaster(None).ok().flatten();
            assert_eq!(
                f.as_ref().map(|f| f.name().to_string()).as_deref(),
                Some(k.name())
            );
        }
        assert!(
            ForecasterKind::Oracle
                .forecaster(None)
                .ok()
                .is_some_and(|f| f.is_none())
        );
    }
}
