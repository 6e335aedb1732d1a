//! Module A on the command line: which windows the planner sees
//! (`--forecast`), and `fortune forecast eval|plot`.

use crate::lab_err;
use anyhow::Result;
use clap::{Args, Subcommand};
use fortune_lab::forecast::Progress;
use std::path::PathBuf;
use std::process::ExitCode;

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
    /// Fit the ridge forecaster (direct 40-step ridge regression on lagged, previous-day and
    /// time-of-day features) on the train split of the Basel data, λ chosen on validation.
    TrainRidge {
        /// Folder with series.csv and flows_5min.csv.
        #[arg(long)]
        observations: PathBuf,
        /// Where to write the model JSON.
        #[arg(long, default_value = "models/ridge.json")]
        out: PathBuf,
    },
    /// Residual calibration of transformer, lstm, seasonal_naive and ridge: joint 40-step
    /// residual vectors on the validation split at origins 06:00..09:20.
    Calibrate {
        /// Folder with series.csv and flows_5min.csv.
        #[arg(long)]
        observations: PathBuf,
        /// Folder with transformer.onnx, lstm.onnx and ridge.json (default: the embedded models).
        #[arg(long)]
        models: Option<PathBuf>,
        /// Where to write the calibration JSON.
        #[arg(long, default_value = "models/calibration.json")]
        out: PathBuf,
    },
    /// Probabilistic scores on the test split (06:00 on every series' last day): Brier score and
    /// reliability of P(active), pinball loss of the count quantiles, window F1/IoU, MSE; writes
    /// metrics.json, README.md and figures to --out.
    EvalProb {
        /// Folder with series.csv and flows_5min.csv.
        #[arg(long)]
        observations: PathBuf,
        /// Folder with the models and calibration.json (default: the embedded ones).
        #[arg(long)]
        models: Option<PathBuf>,
        #[arg(long, default_value = "results/forecast-prob")]
        out: PathBuf,
        /// Sampled trajectories per test window.
        #[arg(long, default_value_t = 256)]
        samples: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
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
        ForecastCmd::TrainRidge { observations, out } => {
            let r = fortune_lab::forecast::train_ridge(&observations, &out).map_err(lab_err)?;
            for (l, m) in &r.val_mse {
                eprintln!("lambda {l:>8}: validation MSE {m:.6}");
            }
            eprintln!(
                "chose lambda {} ({} train, {} validation windows); wrote {}",
                r.lambda,
                r.train_windows,
                r.val_windows,
                out.display()
            );
        }
        ForecastCmd::Calibrate {
            observations,
            models,
            out,
        } => {
            fortune_lab::forecast::calibrate(
                &observations,
                models.as_deref(),
                &out,
                &mut |m, e| {
                    eprintln!(
                        "{m}: {} validation windows, kept {} residual vectors",
                        e.windows,
                        e.residuals.len()
                    )
                },
            )
            .map_err(lab_err)?;
            eprintln!("wrote {}", out.display());
        }
        ForecastCmd::EvalProb {
            observations,
            models,
            out,
            samples,
            seed,
        } => {
            let files = fortune_lab::forecast::eval_prob(
                &observations,
                models.as_deref(),
                &out,
                samples,
                seed,
                &mut |e| {
                    if let Some(i) = &e.isotonic {
                        eprintln!(
                            "{}: isotonic recalibration: val Brier {:.4} -> {:.4} (cross-fit), test {:.4} -> {:.4}, busy {:.4} -> {:.4}",
                            e.forecaster,
                            i.val_brier,
                            i.val_brier_isotonic_crossfit,
                            i.test_brier,
                            i.test_brier_isotonic,
                            i.test_busy_brier,
                            i.test_busy_brier_isotonic
                        );
                    }
                    println!(
                        "{:<15} Brier {:.4} (busy {:.4})  pinball {:.5}  point F1 {:.3} IoU {:.3}  P>=0.5 F1 {:.3} IoU {:.3}  MSE {:.5}",
                        e.forecaster,
                        e.all.brier,
                        e.busy.brier,
                        e.all.pinball,
                        e.all.point_windows.f1,
                        e.all.point_windows.iou,
                        e.all.p50_windows.f1,
                        e.all.p50_windows.iou,
                        e.all.mse
                    )
                },
            )
            .map_err(lab_err)?;
            for f in &files {
                eprintln!("wrote {}", f.display());
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
