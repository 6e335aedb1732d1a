//! Module A on the command line: which windows the planner sees
//! (`--forecast`), and `fortune forecast eval`.

use crate::{bad, read_text};
use anyhow::Result;
use clap::{Args, Subcommand, ValueEnum};
use fortune_forecast::Forecaster;
use fortune_forecast::scenario::PoiWindows;
use fortune_model::{Scenario, Task};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ForecastChoice {
    /// The Transformer (Module A).
    Transformer,
    /// The LSTM baseline.
    Lstm,
    /// Same step on the previous comparable day.
    #[value(name = "seasonal_naive")]
    SeasonalNaive,
    /// Last observed value repeated.
    Persistence,
    /// The scenario's true windows (no forecast error).
    Oracle,
}

impl ForecastChoice {
    pub fn name(self) -> &'static str {
        match self {
            Self::Transformer => "transformer",
            Self::Lstm => "lstm",
            Self::SeasonalNaive => "seasonal_naive",
            Self::Persistence => "persistence",
            Self::Oracle => "oracle",
        }
    }
}

/// A forecaster by choice; ONNX models from `models` (a folder holding
/// transformer.onnx / lstm.onnx) or the embedded copies.
pub fn forecaster(
    choice: ForecastChoice,
    models: Option<&Path>,
) -> Result<Option<Box<dyn Forecaster>>> {
    fortune_forecast::choice::by_name(choice.name(), models).map_err(bad)
}

pub use fortune_forecast::choice::has_histories;

/// The planning tasks: Type-II windows from the forecaster (default: the
/// Transformer when every Type-II PoI carries observations, else the true
/// windows). Returns the tasks and the name of what produced the windows.
pub fn planning_tasks(
    sc: &Scenario,
    choice: Option<ForecastChoice>,
    models: Option<&Path>,
) -> Result<(Vec<Task>, String)> {
    let (windows, from) = planning_windows(sc, choice, models)?;
    let tasks = match windows {
        Some(w) => sc.tasks_with_windows(&w),
        None => sc.offline_tasks(),
    };
    Ok((tasks, from))
}

/// The forecast Type-II windows to plan on (`None`: the true windows) as
/// [`planning_tasks`] chooses them, and the name of what produced them.
pub fn planning_windows(
    sc: &Scenario,
    choice: Option<ForecastChoice>,
    models: Option<&Path>,
) -> Result<(Option<Vec<PoiWindows>>, String)> {
    let has_history = has_histories(sc);
    let choice = match choice {
        Some(c) => c,
        None if has_history => ForecastChoice::Transformer,
        None => ForecastChoice::Oracle,
    };
    if choice != ForecastChoice::Oracle && !has_history {
        return Err(bad(format!(
            "--forecast {} needs observation histories on every Type-II PoI; this scenario has none \
             (use --forecast oracle, or a city/basel scenario)",
            choice.name()
        )));
    }
    let Some(f) = forecaster(choice, models)? else {
        return Ok((None, "oracle".into()));
    };
    let windows = fortune_forecast::forecast_windows(sc, f.as_ref())
        .map_err(|e| bad(format!("forecast failed: {e}")))?;
    Ok((Some(windows), choice.name().into()))
}

#[derive(Args)]
pub struct ForecastArgs {
    #[command(subcommand)]
    cmd: ForecastCmd,
}

#[derive(Subcommand)]
enum ForecastCmd {
    /// Test-split MSE (min-max normalised per series) of transformer, lstm, seasonal_naive and
    /// persistence on the Basel data, and step agreement of the predicted activation windows
    /// with the true ones (precision, recall, F1, IoU) on the busy series' last days.
    Eval {
        /// Folder with series.csv and flows_5min.csv.
        #[arg(long)]
        observations: PathBuf,
        /// Folder with transformer.onnx and lstm.onnx (default: the embedded models).
        #[arg(long)]
        models: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
    /// Draw one Basel series' last day like the paper's Fig. 2: the day before 06:00, the truth
    /// over 06:00–09:20, the Transformer and LSTM forecasts and o* (PNG and SVG).
    Plot {
        /// Folder with series.csv and flows_5min.csv.
        #[arg(long)]
        observations: PathBuf,
        /// Series id (a row of series.csv), e.g. 1-horburgstrasse-1.
        #[arg(long)]
        series: String,
        /// Output PNG path (an SVG is written beside it).
        #[arg(short, long)]
        out: PathBuf,
        /// Folder with transformer.onnx and lstm.onnx (default: the embedded models).
        #[arg(long)]
        models: Option<PathBuf>,
    },
}

pub fn run(a: ForecastArgs) -> Result<ExitCode> {
    let (observations, models, json) = match a.cmd {
        ForecastCmd::Eval {
            observations,
            models,
            json,
        } => (observations, models, json),
        ForecastCmd::Plot {
            observations,
            series,
            out,
            models,
        } => return plot(&observations, &series, &out, models.as_deref()),
    };
    let series = read_text(&observations.join("series.csv"), "Basel series list")?;
    let flows = read_text(&observations.join("flows_5min.csv"), "Basel flows")?;
    let mut out = Vec::new();
    for choice in [
        ForecastChoice::Transformer,
        ForecastChoice::Lstm,
        ForecastChoice::SeasonalNaive,
        ForecastChoice::Persistence,
    ] {
        let f = forecaster(choice, models.as_deref())?.expect("not the oracle");
        eprintln!("evaluating {} ...", choice.name());
        let s = fortune_forecast::evaluate_test_split(&series, &flows, f.as_ref())
            .map_err(|e| bad(format!("{}: {e}", observations.display())))?;
        let ag = s.active_step_agreement_last_day_busy;
        let iou = if ag.tp + ag.fp + ag.fn_ > 0 {
            ag.tp as f64 / (ag.tp + ag.fp + ag.fn_) as f64
        } else {
            0.0
        };
        out.push(json!({
            "forecaster": choice.name(),
            "mse": s.test_all.mse,
            "test_windows": s.test_all.windows,
            "mse_last_day_0600": s.test_last_0600.mse,
            "mse_busy": s.test_all_busy.mse,
            "mse_last_day_0600_busy": s.test_last_0600_busy.mse,
            "val_mse": s.val.mse,
            "windows": {"precision": ag.precision, "recall": ag.recall, "f1": ag.f1, "iou": iou},
        }));
        if !json {
            println!(
                "{:<15} test MSE {:.5} (last day 06:00 {:.5}; busy {:.5}); windows P {:.3} R {:.3} IoU {:.3}",
                choice.name(),
                s.test_all.mse,
                s.test_last_0600.mse,
                s.test_all_busy.mse,
                ag.precision,
                ag.recall,
                iou
            );
        }
    }
    if json {
        println!(
            "{}",
            json!({"split": "7:2:1 by days per series, last day in test", "models": out})
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn plot(dir: &Path, id: &str, out: &Path, models: Option<&Path>) -> Result<ExitCode> {
    use fortune_model::{ObservationDay, Observations};
    let data = crate::load_basel(dir)?;
    let s = data.get(id).ok_or_else(|| {
        bad(format!(
            "series '{id}' not found in {} (or its id is ambiguous)",
            dir.display()
        ))
    })?;
    let last = s
        .last_day()
        .ok_or_else(|| bad(format!("series '{id}' has no days")))?;
    let o_star = s
        .o_star()
        .ok_or_else(|| bad(format!("series '{id}' has no usable history day for o*")))?;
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
    };
    let pi =
        fortune_forecast::scenario::poi_input(id, &obs).map_err(|e| bad(format!("{id}: {e}")))?;
    let mut predictions = Vec::new();
    for choice in [ForecastChoice::Transformer, ForecastChoice::Lstm] {
        let f = forecaster(choice, models)?.expect("not the oracle");
        let y = f
            .predict(std::slice::from_ref(&pi.input))
            .map_err(|e| bad(format!("{id}: {e}")))?;
        predictions.push((
            choice.name().to_string(),
            pi.stats.denorm_all(&y[0]).to_vec(),
        ));
    }
    let fig = crate::figures::ForecastFigure {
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
        .ok_or_else(|| bad(format!("-o {}: needs a file name", out.display())))?;
    let files = crate::figures::forecast(parent, stem, &fig)?;
    for f in &files {
        eprintln!("wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
