//! `fortune experiment`: the command line of the suites in
//! [`fortune_lab::experiment`].

use crate::{bad, lab_err, stopping, thread_pool};
use anyhow::Result;
use clap::{Args, ValueEnum};
use fortune_forecast::ForecasterKind;
use fortune_lab::UserError;
use fortune_lab::experiment::SuiteConfig;
use fortune_model::presets::Preset;
use fortune_plan::Method;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Suite {
    /// Offline methods (es2a, ssa, ga, pso, disg, pureon): OffF2, OffTCR, decoder calls.
    Offline,
    /// The paper's evaluation (§IV): offline methods by OffF2/OffTCR and online methods (on
    /// the ES²A plan) by PrcNR/F3TSR on basel, s1, s2, s3; tables and figures.
    Paper,
    /// Does forecasting pay off? Whole missions on basel, basel-dense and city: oracle, point
    /// and sampled forecasts planned once, both re-planned from live counts (closed loop), and
    /// PureOn-DistG; PrcNR and TCR on the truth, planning and re-planning time.
    Uncertainty,
}

#[derive(Args)]
pub struct ExperimentArgs {
    #[arg(long, value_enum, default_value = "offline")]
    suite: Suite,
    /// Number of seeds (0..K) per preset (for basel each seed is one day of real series).
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Presets to run, comma-separated (basel needs --observations). Default: s1,s2,s3,stress
    /// for the offline suite, basel,s1,s2,s3 for the paper suite.
    #[arg(long, value_delimiter = ',')]
    presets: Option<Vec<Preset>>,
    /// Offline methods to run, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "fortune,es2a,ssa,ga,pso,disg,pureon"
    )]
    methods: Vec<Method>,
    /// Offline suite: also give every searching method the wall time `fortune` took on each
    /// scenario (as a call budget from its own calls per second there) and report both tables.
    #[arg(long)]
    equal_time: bool,
    /// Online methods of the paper suite (missions on the ES²A plan), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "greedy,dist,reward,random"
    )]
    online: Vec<fortune_adjust::OnlineMethod>,
    /// Type-II windows the offline planners see on presets that carry observation histories
    /// (basel): transformer | lstm | seasonal_naive | persistence | oracle (default: oracle, the
    /// true windows). Presets without histories always use their true windows. Scores are
    /// always on the true windows.
    #[arg(long, value_enum)]
    forecast: Option<ForecasterKind>,
    /// Folder with the Basel data (series.csv, flows_5min.csv) for the basel preset.
    #[arg(long)]
    observations: Option<PathBuf>,
    /// Uncertainty suite: the planner of every arm but PureOn.
    #[arg(long, default_value = "fortune")]
    planner: Method,
    /// Uncertainty suite: window realisations of the sampled arms.
    #[arg(long, value_name = "K", default_value_t = fortune_lab::closed_loop::DEFAULT_SAMPLES)]
    samples: usize,
    /// Uncertainty suite: closed-loop arms re-plan every SLOTS slots.
    #[arg(long, value_name = "SLOTS", default_value_t = fortune_lab::closed_loop::DEFAULT_REPLAN_EVERY)]
    replan_every: u32,
    /// Uncertainty suite: decoder calls per re-plan.
    #[arg(long, value_name = "CALLS", default_value_t = fortune_lab::closed_loop::DEFAULT_REPLAN_BUDGET)]
    replan_budget: u64,
    /// Uncertainty suite, a diagnostic: the closed-loop arms also see the
    /// true counts of the N steps after each boundary (look-ahead), to
    /// measure what earlier information would be worth. 0: as the product
    /// runs. The report says when it is not 0.
    #[arg(long, value_name = "N", default_value_t = 0)]
    peek_steps: u32,
    /// Folder with transformer.onnx / lstm.onnx (default: the embedded models).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Decoder-call budget per searching run (population methods and fortune; default 15050).
    #[arg(long)]
    budget: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder for results.csv and results.md (rewards are dimensionless, rates in [0, 1],
    /// runtime_s in seconds); the paper suite also writes its figures (PNG and SVG) there.
    #[arg(long, default_value = "results")]
    out: PathBuf,
}

pub fn run(a: ExperimentArgs) -> Result<ExitCode> {
    let cfg = SuiteConfig {
        seeds: a.seeds,
        presets: a.presets,
        methods: a.methods,
        online: a.online,
        forecast: a.forecast,
        observations: a.observations,
        stop: stopping(a.budget, None)?,
        equal_time: a.equal_time,
        out: a.out,
        command_line: std::env::args().collect::<Vec<_>>().join(" "),
    };
    let pool = thread_pool(a.threads)?;
    let mut progress = |line: &str| eprintln!("{line}");
    match a.suite {
        Suite::Offline => {
            let report = fortune_lab::experiment::run_offline(&cfg, &pool, &mut progress)
                .map_err(lab_err)?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Suite::Uncertainty => {
            if a.replan_every == 0 {
                return Err(bad("--replan-every must be at least 1 slot"));
            }
            let ucfg = fortune_lab::uncertainty::UncertaintyConfig {
                seeds: cfg.seeds,
                presets: cfg.presets.clone(),
                planner: a.planner,
                forecast: a.forecast.unwrap_or(ForecasterKind::DEFAULT),
                models: a.models.clone(),
                samples: a.samples,
                replan_every: a.replan_every,
                peek_steps: a.peek_steps,
                stop: cfg.stop.clone(),
                replan_stop: stopping(Some(a.replan_budget), None)?,
                observations: cfg.observations.clone(),
                out: cfg.out.clone(),
                command_line: cfg.command_line.clone(),
            };
            let report = fortune_lab::uncertainty::run_uncertainty(&ucfg, &pool, &mut progress)
                .map_err(lab_err)?;
            println!("{}", serde_json::to_string(&report)?);
            eprintln!(
                "wrote {} and {} ({} runs, {:.1} s)",
                ucfg.out.join("results.csv").display(),
                ucfg.out.join("results.md").display(),
                report.runs,
                report.wall_s
            );
        }
        Suite::Paper => {
            let outcome =
                fortune_lab::experiment::run_paper(&cfg, &pool, &mut progress).map_err(lab_err)?;
            let r = &outcome.report;
            println!("{}", serde_json::to_string(r)?);
            eprintln!(
                "wrote {} and {} ({} runs, {:.1} s)",
                cfg.out.join("results.csv").display(),
                cfg.out.join("results.md").display(),
                r.runs,
                r.wall_s
            );
            if let Some(e) = outcome.figure_error {
                let msg =
                    format!("the results are written, but the figures could not be drawn: {e}");
                return Err(if e.is_bad_input() {
                    bad(msg)
                } else {
                    anyhow::anyhow!(msg)
                });
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
