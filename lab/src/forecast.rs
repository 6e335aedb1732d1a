//! Module A on the Basel data: `fortune forecast eval` (test-split scores of
//! every forecaster) and `fortune forecast plot` (one series-day, Fig. 2).

use crate::UserError;
use crate::figures::{self, FigureError, ForecastFigure, ProbForecastFigure, ReliabilityFigure};
use crate::inputs::{self, InputError};
use crate::report::{ForecastEvalReport, ForecasterScore, WindowAgreement};
use fortune_forecast::choice::ChoiceError;
use fortune_forecast::prob::{self, CalibrationEntry, CalibrationFile};
use fortune_forecast::score::{
    ProbEval, WindowResult, evaluate_prob, mask, recalibrate, validation_p_active,
};
use fortune_forecast::{ForecasterKind, Ridge};
use fortune_model::flows::{HORIZON_START_STEP, active_windows};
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

/// Errors of `fortune forecast train-ridge | calibrate | eval-prob`.
#[derive(Debug, thiserror::Error)]
pub enum ProbError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error("{0}")]
    Forecaster(ChoiceError),
    #[error("{}: {error}", dir.display())]
    Forecast {
        dir: PathBuf,
        error: fortune_forecast::ForecastError,
    },
    #[error("{}: {error}", dir.display())]
    Ridge {
        dir: PathBuf,
        error: fortune_forecast::ridge::RidgeError,
    },
    #[error("--samples must be at least 1")]
    NoSamples,
    #[error(transparent)]
    Figure(#[from] FigureError),
}

impl UserError for ProbError {
    fn is_bad_input(&self) -> bool {
        match self {
            Self::Input(e) => e.is_bad_input(),
            Self::Figure(e) => e.is_bad_input(),
            _ => true,
        }
    }
}

fn load_data(observations: &Path) -> Result<fortune_model::presets::BaselData, ProbError> {
    Ok(inputs::load_basel(observations)?)
}

/// `fortune forecast train-ridge`: fit the ridge forecaster on the train
/// split, λ chosen on validation, and write its JSON to `out`.
pub fn train_ridge(observations: &Path, out: &Path) -> Result<Ridge, ProbError> {
    let data = load_data(observations)?;
    let r = fortune_forecast::ridge::train_ridge(&data).map_err(|error| ProbError::Ridge {
        dir: observations.to_path_buf(),
        error,
    })?;
    inputs::write_text(out, &(r.to_json() + "\n"), "ridge model")?;
    Ok(r)
}

/// `fortune forecast calibrate`: residual pools of every calibrated
/// forecaster on the validation split, written to `out`.
pub fn calibrate(
    observations: &Path,
    models: Option<&Path>,
    out: &Path,
    progress: &mut dyn FnMut(&str, &CalibrationEntry),
) -> Result<CalibrationFile, ProbError> {
    let data = load_data(observations)?;
    let mut file = CalibrationFile {
        about: format!(
            "joint residual vectors (true - predicted, normalised counts, rounded to 1e-{}) of \
             every validation-split window at origins {}..={} (model card rules), subsampled \
             by even strides to at most {} per model; written by `fortune forecast calibrate`",
            prob::CALIBRATION_DECIMALS,
            prob::CALIBRATION_ORIGINS.start(),
            prob::CALIBRATION_ORIGINS.end(),
            prob::CALIBRATION_MAX
        ),
        models: Default::default(),
    };
    for kind in ForecasterKind::CALIBRATED {
        let Some(f) = kind.forecaster(models).map_err(ProbError::Forecaster)? else {
            continue;
        };
        let e = prob::calibrate(&data, f.as_ref(), prob::CALIBRATION_MAX).map_err(|error| {
            ProbError::Forecast {
                dir: observations.to_path_buf(),
                error,
            }
        })?;
        progress(kind.name(), &e);
        file.models.insert(kind.name().to_string(), e);
    }
    inputs::write_text(out, &(file.to_json() + "\n"), "calibration")?;
    Ok(file)
}

/// `metrics.json` of `fortune forecast eval-prob`.
#[derive(Debug, serde::Serialize)]
pub struct ProbReport {
    pub split: &'static str,
    pub quantile_levels: [f64; prob::N_Q],
    pub samples: usize,
    pub seed: u64,
    /// The lowest test Brier score over all series.
    pub default: String,
    pub models: Vec<ProbEval>,
}

/// `fortune forecast eval-prob`: every calibrated forecaster with its own
/// calibration on the test split; `done` hears of each model's scores.
/// Writes metrics.json, README.md, the reliability diagram and Fig. 2
/// with the distribution for three busy series; returns the files.
pub fn eval_prob(
    observations: &Path,
    models: Option<&Path>,
    out: &Path,
    samples: usize,
    seed: u64,
    done: &mut dyn FnMut(&ProbEval),
) -> Result<Vec<PathBuf>, ProbError> {
    if samples == 0 {
        return Err(ProbError::NoSamples);
    }
    let data = load_data(observations)?;
    let forecast_err = |error| ProbError::Forecast {
        dir: observations.to_path_buf(),
        error,
    };
    let mut evals = Vec::new();
    for kind in ForecasterKind::CALIBRATED {
        let (Some(f), Some(cal)) = (
            kind.forecaster(models).map_err(ProbError::Forecaster)?,
            kind.calibration(models).map_err(ProbError::Forecaster)?,
        ) else {
            continue;
        };
        let mut e = evaluate_prob(&data, f.as_ref(), &cal, samples, seed).map_err(forecast_err)?;
        let val =
            validation_p_active(&data, f.as_ref(), &cal, samples, seed).map_err(forecast_err)?;
        e.isotonic = Some(recalibrate(&val, &e));
        done(&e);
        evals.push(e);
    }
    let best = evals
        .iter()
        .min_by(|a, b| a.all.brier.total_cmp(&b.all.brier))
        .map(|e| e.forecaster.clone())
        .unwrap_or_default();
    let report = ProbReport {
        split: "test (b): 06:00 on every series' last day that is not an outage (7:2:1 by days per series)",
        quantile_levels: prob::QUANTILE_LEVELS,
        samples,
        seed,
        default: best.clone(),
        models: evals,
    };
    let mut files = Vec::new();
    let json = out.join("metrics.json");
    let text = serde_json::to_string_pretty(&report).unwrap_or_default();
    inputs::write_text(&json, &(text + "\n"), "metrics")?;
    files.push(json);
    let readme = out.join("README.md");
    inputs::write_text(&readme, &prob_readme(&report), "README")?;
    files.push(readme);
    files.extend(figures::reliability(
        out,
        "reliability",
        &ReliabilityFigure {
            title: format!("Reliability of P(active), test split, {} samples", samples),
            curves: report
                .models
                .iter()
                .map(|e| {
                    let bins = e
                        .all
                        .reliability
                        .iter()
                        .map(|b| (b.mean_p, b.freq, b.n))
                        .collect();
                    (e.forecaster.clone(), bins)
                })
                .collect(),
        },
    )?);
    if let Some(e) = report.models.iter().find(|e| e.forecaster == best) {
        let busy: Vec<&WindowResult> = e.windows.iter().filter(|w| w.busy).collect();
        let picks = [0, busy.len() / 2, busy.len().saturating_sub(1)];
        for (i, &j) in picks.iter().enumerate() {
            let Some(w) = busy.get(j) else { continue };
            if picks[..i].contains(&j) {
                continue;
            }
            let history = data
                .get(&w.series)
                .and_then(|s| s.last_day())
                .map(|d| d.counts[..HORIZON_START_STEP].to_vec())
                .unwrap_or_default();
            let q = |qi: usize| -> Vec<f64> { w.dist.quantiles.iter().map(|q| q[qi]).collect() };
            let (q05, q25, q75, q95) = (q(0), q(2), q(4), q(6));
            let fig = ProbForecastFigure {
                title: format!("{} (last day), {} at 06:00", w.series, e.forecaster),
                model: e.forecaster.clone(),
                history,
                origin: HORIZON_START_STEP,
                truth: w.truth.to_vec(),
                point: w.dist.point_flow.to_vec(),
                band: (0..w.truth.len())
                    .map(|h| [q05[h], q25[h], q75[h], q95[h]])
                    .collect(),
                p_active: w.dist.p_active.to_vec(),
                true_active: mask(&active_windows(&w.truth, w.o_star)).to_vec(),
                o_star: w.o_star,
            };
            files.extend(figures::prob_forecast(
                out,
                &format!("fig2-{}", w.series),
                &fig,
            )?);
        }
    }
    Ok(files)
}

fn prob_readme(r: &ProbReport) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    let _ = writeln!(t, "# Probabilistic Module A on the Basel test split\n");
    let _ = writeln!(
        t,
        "Written by `fortune forecast eval-prob --observations ../shared/data/basel-radar --out \
         results/forecast-prob --samples {} --seed {}` (the embedded models and \
         `models/calibration.json`).\n",
        r.samples, r.seed
    );
    let _ = writeln!(
        t,
        "Windows: {}. Each model's P(active) and count quantiles come from {} sampled \
         trajectories per window: its point forecast plus one of its own validation residual \
         vectors (joint over the 40 steps), de-normalised, clamped at 0, then the SPEC §2 \
         window rule. A step's label is whether it lies in the final true windows (SPEC §7). \
         Pinball loss: mean over the levels {:?}, normalised counts. Point / P≥0.5 windows: \
         step-mask F1 and IoU against the true windows. MSE: point forecast, normalised, as in \
         models/metrics.json (b). \"busy\" = the `basel` pool (the planner's series).\n",
        r.split, r.samples, r.quantile_levels
    );
    let _ = writeln!(
        t,
        "| model | Brier | Brier busy | pinball | pinball busy | point F1 / IoU | P≥0.5 F1 / IoU | busy point F1 / IoU | busy P≥0.5 F1 / IoU | MSE | MSE busy |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|---|---|");
    for e in &r.models {
        let (a, b) = (&e.all, &e.busy);
        let _ = writeln!(
            t,
            "| {} | {:.4} | {:.4} | {:.5} | {:.5} | {:.3} / {:.3} | {:.3} / {:.3} | {:.3} / {:.3} | {:.3} / {:.3} | {:.5} | {:.5} |",
            e.forecaster,
            a.brier,
            b.brier,
            a.pinball,
            b.pinball,
            a.point_windows.f1,
            a.point_windows.iou,
            a.p50_windows.f1,
            a.p50_windows.iou,
            b.point_windows.f1,
            b.point_windows.iou,
            b.p50_windows.f1,
            b.p50_windows.iou,
            a.mse,
            b.mse
        );
    }
    if let Some(e) = r.models.first() {
        let _ = writeln!(
            t,
            "\n{} windows ({} busy), {} left out without o*. Climatology (a constant P at the \
             base rate {:.3}) scores Brier {:.4}; busy: base rate {:.3}, Brier {:.4}.\n",
            e.all.windows,
            e.busy.windows,
            e.no_o_star,
            e.all.base_rate,
            e.all.brier_climatology,
            e.busy.base_rate,
            e.busy.brier_climatology
        );
    }
    let _ = writeln!(t, "## Isotonic recalibration of P(active)\n");
    let _ = writeln!(
        t,
        "A monotone map of P(active) to the observed frequency, fitted (pool adjacent \
         violators) on the validation windows at 06:00 with the same samples. Validation \
         Brier is cross-fitted over two halves of the series (out of sample); the test columns \
         use the map fitted on all validation windows. The planner's samples are not changed \
         by it: it only maps the P(active) numbers.\n"
    );
    let _ = writeln!(
        t,
        "| model | val windows | val Brier | val Brier isotonic (cross-fit) | test Brier | test Brier isotonic | busy Brier | busy Brier isotonic |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|");
    for e in &r.models {
        if let Some(i) = &e.isotonic {
            let _ = writeln!(
                t,
                "| {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
                e.forecaster,
                i.val_windows,
                i.val_brier,
                i.val_brier_isotonic_crossfit,
                i.test_brier,
                i.test_brier_isotonic,
                i.test_busy_brier,
                i.test_busy_brier_isotonic
            );
        }
    }
    let _ = writeln!(t, "\n## Reliability of P(active), all test windows\n");
    let mut head = String::from("| bin |");
    let mut rule = String::from("|---|");
    for e in &r.models {
        let _ = write!(head, " {} mean p / freq (n) |", e.forecaster);
        rule.push_str("---|");
    }
    let _ = writeln!(t, "{head}\n{rule}");
    for b in 0..crate_bins(r) {
        let Some(first) = r.models.first() else { break };
        let bin = &first.all.reliability[b];
        let _ = write!(t, "| [{:.1}, {:.1}) |", bin.lo, bin.hi);
        for e in &r.models {
            let x = &e.all.reliability[b];
            if x.n == 0 {
                let _ = write!(t, " – (0) |");
            } else {
                let _ = write!(t, " {:.3} / {:.3} ({}) |", x.mean_p, x.freq, x.n);
            }
        }
        t.push('\n');
    }
    let _ = writeln!(t, "\n## Reading\n");
    let by = |f: &dyn Fn(&ProbEval) -> f64| -> Option<&ProbEval> {
        r.models.iter().min_by(|a, b| f(a).total_cmp(&f(b)))
    };
    let sn = r.models.iter().find(|e| e.forecaster == "seasonal_naive");
    if let (Some(best), Some(best_busy), Some(sn)) =
        (by(&|e| e.all.brier), by(&|e| e.busy.brier), sn)
    {
        let rel = |a: f64, b: f64| 100.0 * (a - b) / b;
        let _ = writeln!(
            t,
            "- Lowest Brier over all series: **{}** ({:.4}), {:+.1} % against seasonal naive \
             ({:.4}). On the busy series: **{}** ({:.4}), {:+.1} % against seasonal naive ({:.4}).",
            best.forecaster,
            best.all.brier,
            rel(best.all.brier, sn.all.brier),
            sn.all.brier,
            best_busy.forecaster,
            best_busy.busy.brier,
            rel(best_busy.busy.brier, sn.busy.brier),
            sn.busy.brier
        );
        for e in r.models.iter().filter(|e| e.forecaster != sn.forecaster) {
            let _ = writeln!(
                t,
                "- {}: Brier {} seasonal naive's (all {:.4} vs {:.4}, busy {:.4} vs {:.4}); \
                 P≥0.5 mask F1 {:.3} vs point windows {:.3}.",
                e.forecaster,
                if e.all.brier < sn.all.brier && e.busy.brier < sn.busy.brier {
                    "below"
                } else if e.all.brier < sn.all.brier || e.busy.brier < sn.busy.brier {
                    "below on one subset only of"
                } else {
                    "not below"
                },
                e.all.brier,
                sn.all.brier,
                e.busy.brier,
                sn.busy.brier,
                e.all.p50_windows.f1,
                e.all.point_windows.f1
            );
        }
        for e in &r.models {
            if let Some(i) = &e.isotonic {
                let _ = writeln!(
                    t,
                    "- {} isotonic: validation Brier {:.4} → {:.4} (cross-fit), test {:.4} → {:.4}, \
                     busy {:.4} → {:.4}.",
                    e.forecaster,
                    i.val_brier,
                    i.val_brier_isotonic_crossfit,
                    i.test_brier,
                    i.test_brier_isotonic,
                    i.test_busy_brier,
                    i.test_busy_brier_isotonic
                );
            }
        }
        let _ = writeln!(
            t,
            "- Default: **{}**, the lowest test Brier score over all series (`default` in \
             metrics.json).",
            r.default
        );
    }
    let _ = writeln!(
        t,
        "\nNotes:\n\n\
         - The test split has one window per series (441, 77 busy): Brier differences below \
         about 0.005 (transformer vs lstm) are likely noise.\n\
         - The residual pool mixes quiet and busy series in normalised units, so bands are \
         calibrated on average, not per series; the reliability table shows the learned \
         models slightly under-confident below P = 0.5 and over-confident above 0.8.\n\
         - The P ≥ 0.5 mask does not find windows better than the point forecast (lower F1): \
         the distribution is for planning on expected reward over the sampled realisations, \
         not for a sharper single window estimate.\n\
         - ridge is fitted at the mission origins (06:00–09:20) only."
    );
    let iso: Vec<&fortune_forecast::score::Recalibration> = r
        .models
        .iter()
        .filter_map(|e| e.isotonic.as_ref())
        .collect();
    let helps_val = iso
        .iter()
        .all(|i| i.val_brier_isotonic_crossfit < i.val_brier);
    let hurts_busy = iso
        .iter()
        .any(|i| i.test_busy_brier_isotonic > i.test_busy_brier);
    let _ = writeln!(
        t,
        "- The isotonic map {} the validation Brier out of sample for every model{}. \
         `forecast_distribution` reports the raw sample frequencies all the same: a mapped \
         P(active) would disagree with the samples the planner plans on.\n",
        if helps_val {
            "lowers"
        } else {
            "does not lower"
        },
        if hurts_busy {
            ", but raises the test Brier on the busy series (the planner's) for at least one"
        } else {
            ""
        }
    );
    let _ = writeln!(
        t,
        "Figures: `reliability.png` (all test windows), `fig2-*.png` (the default model on three \
         busy series: counts with the 5–95 % and 25–75 % bands, o*, and P(active) against the true \
         windows)."
    );
    t
}

fn crate_bins(r: &ProbReport) -> usize {
    r.models.first().map_or(0, |e| e.all.reliability.len())
}
