//! Module A on the Basel data: `fortune forecast eval` (test-split scores of
//! every forecaster) and `fortune forecast plot` (one series-day, Fig. 2).

use crate::UserError;
use crate::figures::{self, FigureError, ForecastFigure};
use crate::inputs::{self, InputError};
use crate::report::{ForecastEvalReport, ForecasterScore, WindowAgreement};
use fortune_forecast::ForecasterKind;
use fortune_forecast::choice::ChoiceError;
use fortune_model::{ObservationDay, Observations};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ForecastEvalError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error("{0}")]
    Forecaster(ChoiceError),
    #[error("{}: {error}", dir.display())]
    Eval {
        dir: PathBuf,
        error: fortune_forecast::ForecastError,
    },
}

impl UserError for ForecastEvalError {
    fn is_bad_input(&self) -> bool {
        match self {
            Self::Input(e) => e.is_bad_input(),
            _ => true,
        }
    }
}

/// Test-split MSE of every forecaster (not the oracle) on the Basel data
/// in `observations`, and the step agreement of their activation windows;
/// `progress` hears of each forecaster as it starts and ends.
pub fn eval(
    observations: &Path,
    models: Option<&Path>,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<ForecastEvalReport, ForecastEvalError> {
    let series = inputs::read_text(&observations.join("series.csv"), "Basel series list")?;
    let flows = inputs::read_text(&observations.join("flows_5min.csv"), "Basel flows")?;
    let mut out = Vec::new();
    for kind in ForecasterKind::FORECASTERS {
        let Some(f) = kind
            .forecaster(models)
            .map_err(ForecastEvalError::Forecaster)?
        else {
            continue;
        };
        progress(Progress::Start(kind));
        let s = fortune_forecast::evaluate_test_split(&series, &flows, f.as_ref()).map_err(
            |error| ForecastEvalError::Eval {
                dir: observations.to_path_buf(),
                error,
            },
        )?;
        let ag = s.active_step_agreement_last_day_busy;
        let iou = if ag.tp + ag.fp + ag.fn_ > 0 {
            ag.tp as f64 / (ag.tp + ag.fp + ag.fn_) as f64
        } else {
            0.0
        };
        let score = ForecasterScore {
            forecaster: kind.name(),
            mse: s.test_all.mse,
            test_windows: s.test_all.windows,
            mse_last_day_0600: s.test_last_0600.mse,
            mse_busy: s.test_all_busy.mse,
            mse_last_day_0600_busy: s.test_last_0600_busy.mse,
            val_mse: s.val.mse,
            windows: WindowAgreement {
                precision: ag.precision,
                recall: ag.recall,
                f1: ag.f1,
                iou,
            },
        };
        progress(Progress::Done(&score));
        out.push(score);
    }
    Ok(ForecastEvalReport {
        split: "7:2:1 by days per series, last day in test",
        models: out,
    })
}

/// Where [`eval`] is.
pub enum Progress<'a> {
    Start(ForecasterKind),
    Done(&'a ForecasterScore),
}

#[derive(Debug, thiserror::Error)]
pub enum ForecastPlotError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error("series '{id}' not found in {} (or its id is ambiguous)", dir.display())]
    UnknownSeries { id: String, dir: PathBuf },
    #[error("series '{0}' has no days")]
    NoDays(String),
    #[error("series '{0}' has no usable history day for o*")]
    NoOStar(String),
    #[error("{id}: {error}")]
    Forecast {
        id: String,
        error: fortune_forecast::ForecastError,
    },
    #[error("{0}")]
    Forecaster(ChoiceError),
    #[error("-o {}: needs a file name", .0.display())]
    NoFileName(PathBuf),
    #[error(transparent)]
    Figure(#[from] FigureError),
}

impl UserError for ForecastPlotError {
    fn is_bad_input(&self) -> bool {
        match self {
            Self::Input(e) => e.is_bad_input(),
            Self::Figure(e) => e.is_bad_input(),
            _ => true,
        }
    }
}

/// One Basel series' last day like the paper's Fig. 2: the day before
/// 06:00, the truth over 06:00–09:20, the Transformer and LSTM forecasts
/// and o*, written to `out` (PNG) and an SVG beside it. Returns the files.
pub fn plot(
    dir: &Path,
    id: &str,
    out: &Path,
    models: Option<&Path>,
) -> Result<Vec<PathBuf>, ForecastPlotError> {
    let data = inputs::load_basel(dir)?;
    let s = data
        .get(id)
        .ok_or_else(|| ForecastPlotError::UnknownSeries {
            id: id.to_string(),
            dir: dir.to_path_buf(),
        })?;
    let last = s
        .last_day()
        .ok_or_else(|| ForecastPlotError::NoDays(id.to_string()))?;
    let o_star = s
        .o_star()
        .ok_or_else(|| ForecastPlotError::NoOStar(id.to_string()))?;
    let origin = fortune_model::flows::HORIZON_START_STEP;
    let horizon = fortune_model::flows::HORIZON_STEPS;
    let obs = Observations {
        series: id.to_string(),
        horizon_start_step: origin as u32,
        slots_per_step: 5,
        o_star,
        days: s.history().to_vec(),
        today: ObservationDay {
            date: last.date.clone(),
            isoweekday: last.isoweekday,
            counts: last.counts[..origin].to_vec(),
        },
        horizon_counts: None,
    };
    let forecast_error = |error| ForecastPlotError::Forecast {
        id: id.to_string(),
        error,
    };
    let pi = fortune_forecast::scenario::poi_input(id, &obs).map_err(forecast_error)?;
    let mut predictions = Vec::new();
    for kind in [ForecasterKind::Transformer, ForecasterKind::Lstm] {
        let Some(f) = kind
            .forecaster(models)
            .map_err(ForecastPlotError::Forecaster)?
        else {
            continue;
        };
        let y = f
            .predict(std::slice::from_ref(&pi.input))
            .map_err(forecast_error)?;
        predictions.push((kind.name().to_string(), pi.stats.denorm_all(&y[0]).to_vec()));
    }
    let fig = ForecastFigure {
        title: format!("{id}, {} — forecast at 06:00 for 06:00–09:20", last.date),
        history: last.counts[..origin].to_vec(),
        origin,
        truth: last.counts[origin..origin + horizon].to_vec(),
        predictions,
        o_star,
    };
    let parent = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let stem = out
        .file_stem()
        .and_then(|s| s.to_str())
        .ok_or_else(|| ForecastPlotError::NoFileName(out.to_path_buf()))?;
    Ok(figures::forecast(parent, stem, &fig)?)
}
