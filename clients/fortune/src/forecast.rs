//! Module A on the command line: which windows the planner sees
//! (`--forecast`), and `fortune forecast eval|plot`.

use crate::lab_err;
use anyhow::Result;
use clap::{Args, Subcommand};
use fortune_forecast::ForecasterKind;
use fortune_lab::forecast::Progress;
use fortune_model::{Scenario, Task};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The tasks `method` plans on; see [`fortune_lab::planning::method_tasks`].
pub fn method_tasks(
    sc: &Scenario,
    method: fortune_plan::Method,
    choice: Option<ForecasterKind>,
    models: Option<&Path>,
) -> Result<(Vec<Task>, String)> {
    fortune_lab::planning::method_tasks(sc, method, choice, models).map_err(lab_err)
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
    match a.cmd {
        ForecastCmd::Eval {
            observations,
            models,
            json,
        } => {
            let report =
                fortune_lab::forecast::eval(&observations, models.as_deref(), &mut |p| match p {
                    Progress::Start(kind) => eprintln!("evaluating {kind} ..."),
                    Progress::Done(s) if !json => println!(
                        "{:<15} test MSE {:.5} (last day 06:00 {:.5}; busy {:.5}); windows P {:.3} R {:.3} IoU {:.3}",
                        s.forecaster,
                        s.mse,
                        s.mse_last_day_0600,
                        s.mse_busy,
                        s.windows.precision,
                        s.windows.recall,
                        s.windows.iou
                    ),
                    Progress::Done(_) => {}
                })
                .map_err(lab_err)?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            }
        }
        ForecastCmd::Plot {
            observations,
            series,
            out,
            models,
        } => {
            let files =
                fortune_lab::forecast::plot(&observations, &series, &out, models.as_deref())
                    .map_err(lab_err)?;
            for f in &files {
                eprintln!("wrote {}", f.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
