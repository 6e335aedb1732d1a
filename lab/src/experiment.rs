//! The experiment suites.
//!
//! `offline` ([`run_offline`]): every offline method on several presets and
//! seeds, scored against the true windows; writes one CSV row per run and a
//! markdown table of mean ± std.
//!
//! `paper` ([`run_paper`]): the paper's evaluation (§IV) — offline methods
//! by OffF2/OffTCR and online methods (missions on the ES²A plan) by
//! PrcNR/F3TSR on basel, s1, s2, s3 — with results.csv, results.md and the
//! figures (grouped bars as in Figs. 3–4, 3D paths as in Fig. 5).
//!
//! A run's seed `k` generates the scenario; the optimizer and the online
//! method draw from their own streams derived from it ([`crate::seed`]).

use crate::UserError;
use crate::figures::{self, BarChart, FigureError};
use crate::inputs::{InputError, generate, load_basel, write_text};
use crate::planning::{PlanningError, Problems};
use crate::report::{
    OfflineSuiteReport, OfflineSummary, PaperOfflineSummary, PaperOnlineSummary, PaperSuiteReport,
};
use crate::seed::{Stream, derive_seed};
use fortune_adjust::{AdjusterConfig, OnlineMethod};
use fortune_fleet::mission::{MissionConfig, MissionError, MissionRecord, run_mission_from};
use fortune_forecast::ForecasterKind;
use fortune_model::Scenario;
use fortune_model::evaluate;
use fortune_model::presets::{self, Preset};
use fortune_model::validate;
use fortune_plan::opt::Stopping;
use fortune_plan::{Method, Problem};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a suite runs and where it writes.
#[derive(Clone, Debug)]
pub struct SuiteConfig {
    /// Seeds 0..seeds per preset (for basel each seed is one day of real
    /// series).
    pub seeds: u64,
    /// Presets to run; `None`: the suite's default (s1, s2, s3, stress for
    /// `offline`; basel, s1, s2, s3 for `paper`).
    pub presets: Option<Vec<Preset>>,
    /// Offline methods.
    pub methods: Vec<Method>,
    /// Online methods of the paper suite (missions on the ES²A plan).
    pub online: Vec<OnlineMethod>,
    /// Type-II windows the offline planners see on presets that carry
    /// observation histories; `None`: the true windows.
    pub forecast: Option<ForecasterKind>,
    /// Folder with the Basel data (series.csv, flows_5min.csv).
    pub observations: Option<PathBuf>,
    pub stop: Stopping,
    /// Offline suite: also run every searching method at the wall time the
    /// `fortune` planner took on the same scenario (see [`equal_time_budget`]).
    pub equal_time: bool,
    /// Output folder for results.csv, results.md and the figures.
    pub out: PathBuf,
    /// The command that ran the suite, quoted in the paper suite's
    /// results.md.
    pub command_line: String,
}

#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error("--seeds must be at least 1")]
    NoSeeds,
    #[error("--equal-time gives every method the wall time of `fortune`: add fortune to --methods")]
    EqualTimeWithoutFortune,
    #[error("--presets must name at least one preset")]
    NoPresets,
    #[error(
        "--suite paper runs the basel preset and needs --observations DIR (a folder with \
         series.csv and flows_5min.csv, e.g. ../shared/data/basel-radar), or give \
         --presets without basel"
    )]
    BaselWithoutObservations,
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(transparent)]
    Planning(#[from] PlanningError),
    #[error("cannot generate {preset} seed {seed}: {msg}")]
    Generate {
        preset: Preset,
        seed: u64,
        msg: String,
    },
    /// A mission failed to run: an internal failure.
    #[error("mission es2a+{online} on {scenario} seed {seed}: {error}")]
    Mission {
        online: OnlineMethod,
        scenario: String,
        seed: u64,
        error: MissionError,
    },
    #[error(transparent)]
    Figure(#[from] FigureError),
    #[error(transparent)]
    Loop(crate::closed_loop::LoopError),
}

impl UserError for ExperimentError {
    fn is_bad_input(&self) -> bool {
        match self {
            Self::Input(e) => e.is_bad_input(),
            Self::Planning(e) => e.is_bad_input(),
            Self::Figure(e) => e.is_bad_input(),
            Self::Mission { .. } => false,
            Self::Loop(e) => e.is_bad_input(),
            _ => true,
        }
    }
}

#[derive(Clone)]
struct Row {
    preset: Preset,
    seed: u64,
    method: Method,
    budget: Budget,
    off_f2: f64,
    off_tcr: f64,
    violations: usize,
    calls: u64,
    /// Plans evaluated (`fortune`: also its incremental moves).
    evaluated: u64,
    runtime_s: f64,
}

impl Row {
    fn clone_at_time(&self) -> Row {
        Row {
            budget: Budget::Time,
            ..self.clone()
        }
    }
}

/// How the offline suite shares out search effort.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Budget {
    /// The same decoder-call budget for every searching method.
    Calls,
    /// The wall time `fortune` took on the scenario at that budget.
    Time,
}

impl Budget {
    fn name(self) -> &'static str {
        match self {
            Budget::Calls => "equal calls",
            Budget::Time => "equal time",
        }
    }
}

/// The call budget that gives a method the wall time `wall_s`, from its
/// run of `calls` calls in `runtime_s`: its own calls per second on that
/// scenario times `wall_s` (at least one call). Each method is timed on the
/// scenario it is compared on, and a run with that budget is deterministic,
/// unlike a wall-clock stop; the budget itself comes from measured times,
/// so equal-time rows differ from one suite run to the next.
pub fn equal_time_budget(calls: u64, runtime_s: f64, wall_s: f64) -> u64 {
    if calls == 0 || runtime_s.is_nan() || runtime_s <= 0.0 || !wall_s.is_finite() {
        return calls.max(1);
    }
    ((calls as f64 * wall_s / runtime_s).round() as u64).max(1)
}

/// One suite run's offline plan: `method` on the problem it sees, its
/// optimizer seeded from the run's own stream, scored on the true windows
/// (evaluation and validator violations).
fn plan_scored(
    pool: &rayon::ThreadPool,
    sc: &Scenario,
    problems: &Problems,
    method: Method,
    seed: u64,
    stop: &Stopping,
) -> (fortune_plan::PlanOutcome, evaluate::Evaluation, usize) {
    let pb = problems.for_method(method);
    let out = pool.install(|| {
        fortune_plan::run(
            pb,
            method,
            derive_seed(seed, Stream::Optimizer),
            stop,
            &mut |_| {},
        )
    });
    let ev = evaluate::evaluate(sc, &out.plan);
    let violations = validate::validate(sc, &out.plan).len();
    (out, ev, violations)
}

/// Mean and sample standard deviation (NaN for no values, std 0 for one).
pub(crate) fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    if xs.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = xs.iter().sum::<f64>() / n;
    let var = if xs.len() > 1 {
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

/// The offline suite: every offline method on each preset and seed, on the
/// threads of `pool`; writes results.csv and results.md into `a.out`.
/// `progress` hears one line per run.
pub fn run_offline(
    a: &SuiteConfig,
    pool: &rayon::ThreadPool,
    progress: &mut dyn FnMut(&str),
) -> Result<OfflineSuiteReport, ExperimentError> {
    if a.seeds == 0 {
        return Err(ExperimentError::NoSeeds);
    }
    if a.equal_time && !a.methods.contains(&Method::Fortune) {
        return Err(ExperimentError::EqualTimeWithoutFortune);
    }
    let presets = a
        .presets
        .clone()
        .unwrap_or_else(|| vec![Preset::S1, Preset::S2, Preset::S3, Preset::Stress]);
    let stop = &a.stop;
    let started = Instant::now();
    let mut rows = Vec::new();
    let total = presets.len() as u64 * a.seeds * a.methods.len() as u64;
    let mut done = 0u64;
    for &preset in &presets {
        for seed in 0..a.seeds {
            let sc = generate(preset, seed, a.observations.as_deref())?;
            let problems = Problems::new(&sc, a.forecast)?;
            let first = rows.len();
            for &method in &a.methods {
                let (out, ev, violations) = plan_scored(pool, &sc, &problems, method, seed, stop);
                done += 1;
                progress(&format!(
                    "[{done}/{total}] {preset} seed {seed} {method}: OffF2 {:.3} OffTCR {:.3} violations {violations} ({:.2} s)",
                    ev.off_f2,
                    ev.off_tcr.unwrap_or(f64::NAN),
                    out.runtime.as_secs_f64()
                ));
                rows.push(Row {
                    preset,
                    seed,
                    method,
                    budget: Budget::Calls,
                    off_f2: ev.off_f2,
                    off_tcr: ev.off_tcr.unwrap_or(f64::NAN),
                    violations,
                    calls: out.decoder_calls,
                    evaluated: out.plans_evaluated,
                    runtime_s: out.runtime.as_secs_f64(),
                });
            }
            let wall = rows[first..]
                .iter()
                .find(|r| r.method == Method::Fortune)
                .map(|r| r.runtime_s);
            let Some(wall) = wall.filter(|_| a.equal_time) else {
                continue;
            };
            let timed: Vec<Row> = rows[first..].iter().map(Row::clone_at_time).collect();
            for mut r in timed {
                if r.method.searches() && r.method != Method::Fortune {
                    let budget = equal_time_budget(r.calls, r.runtime_s, wall);
                    let stop_t = Stopping {
                        max_calls: budget,
                        ..stop.clone()
                    };
                    let (out, ev, violations) =
                        plan_scored(pool, &sc, &problems, r.method, seed, &stop_t);
                    progress(&format!(
                        "{preset} seed {seed} {} at fortune's {wall:.2} s: {budget} calls, OffF2 {:.3} ({:.2} s)",
                        r.method,
                        ev.off_f2,
                        out.runtime.as_secs_f64()
                    ));
                    r.off_f2 = ev.off_f2;
                    r.off_tcr = ev.off_tcr.unwrap_or(f64::NAN);
                    r.violations = violations;
                    r.calls = out.decoder_calls;
                    r.evaluated = out.plans_evaluated;
                    r.runtime_s = out.runtime.as_secs_f64();
                }
                rows.push(r);
            }
        }
    }
    let mut csv = String::from(
        "preset,seed,method,budget,off_f2,off_tcr,violations,decoder_calls,runtime_s,plans_evaluated\n",
    );
    for r in &rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.6},{:.6},{},{},{:.4},{}",
            r.preset,
            r.seed,
            r.method,
            r.budget.name(),
            r.off_f2,
            r.off_tcr,
            r.violations,
            r.calls,
            r.runtime_s,
            r.evaluated
        );
    }
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Offline comparison\n\nSeeds 0..{} per preset; all plans scored against the true windows. \
         Mean ± std over seeds.\n\n\
         - **equal calls**: every searching method (the population methods and `fortune`) gets the same \
         budget of {} decoder calls. A full decode is one call; a `fortune` move evaluated from a \
         snapshot counts the share of the order it decodes until its decode rejoins the current \
         order's or is certain to end below its fitness, so `fortune` evaluates more plans than it \
         has calls: both counts are in the table. \
         A position a move decodes is not cheaper than one of a full decode (it is later in the order, \
         where more UAVs are in the air to rank): compare the runtimes, and the equal-time rows.\n\
         - **equal time** (if run): on each scenario every searching method gets the wall time \
         `fortune` took there, as a call budget of its own calls per second on that scenario times that \
         time (`equal_time_budget`): each such run is deterministic, but its budget comes from measured \
         times, so these rows differ from one suite run to the next.\n",
        a.seeds, stop.max_calls
    );
    let _ = writeln!(
        md,
        "| preset | budget | method | OffF2 | OffTCR | violations | decoder calls | plans evaluated | runtime s |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    let mut summary = Vec::new();
    let budgets: &[Budget] = if a.equal_time {
        &[Budget::Calls, Budget::Time]
    } else {
        &[Budget::Calls]
    };
    for &preset in &presets {
        for &budget in budgets {
            for &method in &a.methods {
                let sel: Vec<&Row> = rows
                    .iter()
                    .filter(|r| r.preset == preset && r.method == method && r.budget == budget)
                    .collect();
                if sel.is_empty() {
                    continue;
                }
                let f2: Vec<f64> = sel.iter().map(|r| r.off_f2).collect();
                let tcr: Vec<f64> = sel.iter().map(|r| r.off_tcr).collect();
                let rt: Vec<f64> = sel.iter().map(|r| r.runtime_s).collect();
                let viol: usize = sel.iter().map(|r| r.violations).sum();
                let calls = sel.iter().map(|r| r.calls).sum::<u64>() / sel.len().max(1) as u64;
                let evaluated =
                    sel.iter().map(|r| r.evaluated).sum::<u64>() / sel.len().max(1) as u64;
                let (f2m, f2s) = mean_std(&f2);
                let (tm, ts) = mean_std(&tcr);
                let (rm, _) = mean_std(&rt);
                let _ = writeln!(
                    md,
                    "| {preset} | {} | {method} | {f2m:.3} ± {f2s:.3} | {tm:.3} ± {ts:.3} | {viol} | {calls} | {evaluated} | {rm:.2} |",
                    budget.name()
                );
                summary.push(OfflineSummary {
                    preset: preset.to_string(),
                    budget: budget.name(),
                    method: method.name(),
                    off_f2_mean: f2m,
                    off_f2_std: f2s,
                    off_tcr_mean: tm,
                    off_tcr_std: ts,
                    violations: viol,
                    decoder_calls: calls,
                    plans_evaluated: evaluated,
                    runtime_s_mean: rm,
                });
            }
        }
    }
    let _ = writeln!(
        md,
        "\nThreads: {}; wall time of the whole suite: {:.1} s.",
        pool.current_num_threads(),
        started.elapsed().as_secs_f64()
    );
    write_text(&a.out.join("results.csv"), &csv, "results")?;
    write_text(&a.out.join("results.md"), &md, "results")?;
    Ok(OfflineSuiteReport {
        suite: "offline",
        out: a.out.display().to_string(),
        runs: rows.len(),
        summary,
    })
}

// ------------------------------------------------------------------ paper suite

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Stage {
    Offline,
    Online,
}

impl Stage {
    fn name(self) -> &'static str {
        match self {
            Stage::Offline => "offline",
            Stage::Online => "online",
        }
    }
}

struct PaperRow {
    preset: Preset,
    seed: u64,
    stage: Stage,
    method: &'static str,
    off_f2: f64,
    off_tcr: Option<f64>,
    f3tsr: Option<f64>,
    prc_nr: Option<f64>,
    violations: usize,
    calls: u64,
    runtime_s: f64,
    alerts: usize,
    accepted: usize,
}

/// The paper's name of an offline method (legend of Figs. 3–4).
fn paper_offline_name(m: Method) -> &'static str {
    match m {
        Method::Fortune => "FORTUNE planner",
        Method::Es2a => "ES²A",
        Method::Ssa => "Pre-CS²A",
        Method::Ga => "Pre-GA",
        Method::Pso => "Pre-PSO",
        Method::Disg => "Pre-DisG",
        Method::Pureon => "PureOn-DistG",
    }
}

fn paper_online_name(m: OnlineMethod) -> &'static str {
    match m {
        OnlineMethod::Greedy => "FORTUNE",
        OnlineMethod::Dist => "On-DistG",
        OnlineMethod::Reward => "On-RewdG",
        OnlineMethod::Random => "On-RandA",
        OnlineMethod::None => "no adjustment",
    }
}

/// Mean ± std of the defined, finite values, and how many there were.
fn mean_std_opt(xs: impl Iterator<Item = Option<f64>>) -> (f64, f64, usize) {
    let v: Vec<f64> = xs.flatten().filter(|x| x.is_finite()).collect();
    let (m, s) = mean_std(&v);
    (m, s, v.len())
}

fn opt_csv(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6}")).unwrap_or_default()
}

struct Cell {
    mean: f64,
    std: f64,
    n: usize,
}

fn cells(
    rows: &[PaperRow],
    stage: Stage,
    preset: Preset,
    method: &str,
    f: impl Fn(&PaperRow) -> Option<f64>,
) -> Cell {
    let (mean, std, n) = mean_std_opt(
        rows.iter()
            .filter(|r| r.stage == stage && r.preset == preset && r.method == method)
            .map(f),
    );
    Cell { mean, std, n }
}

/// A table column pair: name, decimals, and the cell of (method, preset).
type Metric<'a> = (&'a str, usize, &'a dyn Fn(&str, Preset) -> Cell);

/// One markdown table: methods × presets, two metrics per preset; the best
/// mean of every column in bold.
fn md_table(
    md: &mut String,
    presets: &[Preset],
    methods: &[(&'static str, &'static str)],
    metrics: &[Metric<'_>],
    seeds: u64,
) {
    let _ = write!(md, "| method |");
    for p in presets {
        for (name, _, _) in metrics {
            let _ = write!(md, " {p} {name} |");
        }
    }
    let _ = write!(md, "\n|---|");
    for _ in presets {
        for _ in metrics {
            let _ = write!(md, "---|");
        }
    }
    md.push('\n');
    let table: Vec<Vec<Cell>> = methods
        .iter()
        .map(|(m, _)| {
            presets
                .iter()
                .flat_map(|&p| metrics.iter().map(move |(_, _, f)| f(m, p)))
                .collect()
        })
        .collect();
    let ncol = presets.len() * metrics.len();
    let best: Vec<f64> = (0..ncol)
        .map(|c| {
            table
                .iter()
                .map(|r| r[c].mean)
                .filter(|x| x.is_finite())
                .fold(f64::NEG_INFINITY, f64::max)
        })
        .collect();
    for ((m, paper), row) in methods.iter().zip(&table) {
        let _ = write!(md, "| {m} ({paper}) |");
        for (c, cell) in row.iter().enumerate() {
            let digits = metrics[c % metrics.len()].1;
            if !cell.mean.is_finite() {
                let _ = write!(md, " n/a |");
                continue;
            }
            let mut s = format!("{:.d$} ± {:.d$}", cell.mean, cell.std, d = digits);
            if (cell.mean - best[c]).abs() <= 0.5 * 10f64.powi(-(digits as i32)) {
                s = format!("**{s}**");
            }
            if (cell.n as u64) < seeds {
                s.push_str(&format!(" (n={})", cell.n));
            }
            let _ = write!(md, " {s} |");
        }
        md.push('\n');
    }
}

/// What the paper suite made: its report, and why the figures are missing
/// when they are (the results files are written all the same).
pub struct PaperOutcome {
    pub report: PaperSuiteReport,
    pub figure_error: Option<ExperimentError>,
}

/// The paper suite on the threads of `pool`: offline methods, then missions
/// of every online method on the ES²A plan, per preset and seed; writes
/// results.csv, results.md and the figures into `a.out`. `progress` hears
/// one line per run.
pub fn run_paper(
    a: &SuiteConfig,
    pool: &rayon::ThreadPool,
    progress: &mut dyn FnMut(&str),
) -> Result<PaperOutcome, ExperimentError> {
    if a.seeds == 0 {
        return Err(ExperimentError::NoSeeds);
    }
    let presets = a
        .presets
        .clone()
        .unwrap_or_else(|| vec![Preset::Basel, Preset::S1, Preset::S2, Preset::S3]);
    if presets.is_empty() {
        return Err(ExperimentError::NoPresets);
    }
    let basel = if presets.contains(&Preset::Basel) {
        match &a.observations {
            Some(dir) => Some(load_basel(dir)?),
            None => return Err(ExperimentError::BaselWithoutObservations),
        }
    } else {
        None
    };
    let stop = &a.stop;
    let threads = pool.current_num_threads();
    let started = Instant::now();
    let per_seed = (a.methods.len() + a.online.len()) as u64;
    let total = presets.len() as u64 * a.seeds * per_seed;
    let mut done = 0u64;
    let mut rows: Vec<PaperRow> = Vec::new();
    let mut fig_mission: Option<(Scenario, MissionRecord)> = None;
    let mission = |sc: &Scenario,
                   pb: &Problem,
                   es2a: &fortune_plan::PlanOutcome,
                   online: OnlineMethod,
                   seed: u64|
     -> Result<MissionRecord, ExperimentError> {
        let cfg = MissionConfig {
            offline: Method::Es2a,
            online,
            seed: derive_seed(seed, Stream::Online),
            stop: stop.clone(),
            adjuster: AdjusterConfig::default(),
        };
        run_mission_from(sc, pb, es2a, &cfg).map_err(|error| ExperimentError::Mission {
            online,
            scenario: sc.name.clone(),
            seed,
            error,
        })
    };
    for &preset in &presets {
        for seed in 0..a.seeds {
            let sc = presets::generate(preset, seed, basel.as_ref()).map_err(|e| {
                ExperimentError::Generate {
                    preset,
                    seed,
                    msg: e.to_string(),
                }
            })?;
            let problems = Problems::new(&sc, a.forecast)?;
            // The ES²A plan the online methods start from, made once.
            let mut es2a = None;
            for &method in &a.methods {
                let (out, ev, violations) = plan_scored(pool, &sc, &problems, method, seed, stop);
                done += 1;
                progress(&format!(
                    "[{done}/{total}] {preset} seed {seed} offline {method}: OffF2 {:.3} OffTCR {:.3} \
                     violations {violations} ({:.2} s)",
                    ev.off_f2,
                    ev.off_tcr.unwrap_or(f64::NAN),
                    out.runtime.as_secs_f64()
                ));
                rows.push(PaperRow {
                    preset,
                    seed,
                    stage: Stage::Offline,
                    method: method.name(),
                    off_f2: ev.off_f2,
                    off_tcr: ev.off_tcr,
                    f3tsr: None,
                    prc_nr: None,
                    violations,
                    calls: out.decoder_calls,
                    runtime_s: out.runtime.as_secs_f64(),
                    alerts: 0,
                    accepted: 0,
                });
                if method == Method::Es2a {
                    es2a = Some(out);
                }
            }
            let es2a = match es2a {
                Some(o) => o,
                None => plan_scored(pool, &sc, &problems, Method::Es2a, seed, stop).0,
            };
            for &online in &a.online {
                let rec = pool.install(|| mission(&sc, &problems.planners, &es2a, online, seed))?;
                let m = &rec.metrics;
                let runtime_s = rec.timings.offline_plan_s + rec.timings.mission_s;
                done += 1;
                progress(&format!(
                    "[{done}/{total}] {preset} seed {seed} online es2a+{online}: PrcNR {:.3} F3TSR {:.3} \
                     accepted {}/{} alerts, violations {} ({:.2} s)",
                    m.prc_nr,
                    m.f3tsr.unwrap_or(f64::NAN),
                    m.accepted,
                    m.alerts,
                    m.violations,
                    runtime_s
                ));
                rows.push(PaperRow {
                    preset,
                    seed,
                    stage: Stage::Online,
                    method: online.name(),
                    off_f2: m.off_f2,
                    off_tcr: m.off_tcr,
                    f3tsr: m.f3tsr,
                    prc_nr: Some(m.prc_nr),
                    violations: m.violations,
                    calls: rec.offline.decoder_calls,
                    runtime_s,
                    alerts: m.alerts,
                    accepted: m.accepted,
                });
                if preset == Preset::S1 && seed == 0 && online == OnlineMethod::Greedy {
                    fig_mission = Some((sc.clone(), rec));
                }
            }
        }
    }
    let suite_s = started.elapsed().as_secs_f64();

    // results.csv
    let mut csv = String::from(
        "preset,seed,stage,method,off_f2,off_tcr,f3tsr,prc_nr,violations,decoder_calls,runtime_s\n",
    );
    for r in &rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.6},{},{},{},{},{},{:.4}",
            r.preset,
            r.seed,
            r.stage.name(),
            r.method,
            r.off_f2,
            opt_csv(r.off_tcr),
            opt_csv(r.f3tsr),
            opt_csv(r.prc_nr),
            r.violations,
            r.calls,
            r.runtime_s
        );
    }
    write_text(&a.out.join("results.csv"), &csv, "results")?;

    // Figures: four bar charts and the 3D paths of ES²A + greedy on s1 seed 0.
    let offline_methods: Vec<(&'static str, &'static str)> = a
        .methods
        .iter()
        .map(|&m| (m.name(), paper_offline_name(m)))
        .collect();
    let online_methods: Vec<(&'static str, &'static str)> = a
        .online
        .iter()
        .map(|&m| (m.name(), paper_online_name(m)))
        .collect();
    let groups: Vec<String> = presets.iter().map(|p| p.to_string()).collect();
    let bar = |stage: Stage,
               methods: &[(&'static str, &'static str)],
               f: &dyn Fn(&PaperRow) -> Option<f64>,
               title: &str,
               y_desc: &str,
               rate: bool| {
        let mut mean = Vec::new();
        let mut std = Vec::new();
        for (m, _) in methods {
            let cs: Vec<Cell> = presets
                .iter()
                .map(|&p| cells(&rows, stage, p, m, f))
                .collect();
            mean.push(cs.iter().map(|c| c.mean).collect());
            std.push(cs.iter().map(|c| c.std).collect());
        }
        BarChart {
            title: title.to_string(),
            x_desc: "preset (basel: real Basel flows; s1–s3: numerical scenarios #1–#3)".into(),
            y_desc: y_desc.to_string(),
            groups: groups.clone(),
            series: methods.iter().map(|(m, p)| format!("{p} ({m})")).collect(),
            mean,
            std,
            rate,
            legend_heading: match stage {
                Stage::Offline => "offline method".into(),
                Stage::Online => "online method (on ES²A plan)".into(),
            },
            note: format!(
                "mean over seeds 0..{} per preset; error bars: ±1 std{}; budget {} decoder calls",
                a.seeds - 1,
                if rate { " (clipped to [0, 1])" } else { "" },
                stop.max_calls
            ),
        }
    };
    let mut figure_jobs: Vec<(&str, BarChart)> = Vec::new();
    if !offline_methods.is_empty() {
        figure_jobs.push((
            "offline_off_f2",
            bar(
                Stage::Offline,
                &offline_methods,
                &|r| Some(r.off_f2),
                "OffF2: offline net reward of Type-I/II tasks",
                "OffF2 (net reward, dimensionless)",
                false,
            ),
        ));
        figure_jobs.push((
            "offline_off_tcr",
            bar(
                Stage::Offline,
                &offline_methods,
                &|r| r.off_tcr,
                "OffTCR: offline task completion rate (Type I/II)",
                "OffTCR (completed / all tasks, 0–1)",
                true,
            ),
        ));
    }
    if !online_methods.is_empty() {
        figure_jobs.push((
            "online_prc_nr",
            bar(
                Stage::Online,
                &online_methods,
                &|r| r.prc_nr,
                "PrcNR: practical net reward of the whole mission",
                "PrcNR (net reward, dimensionless)",
                false,
            ),
        ));
        figure_jobs.push((
            "online_f3tsr",
            bar(
                Stage::Online,
                &online_methods,
                &|r| r.f3tsr,
                "F3TSR: first-timeslot Type-III task completion ratio",
                "F3TSR (completed / generated, 0–1)",
                true,
            ),
        ));
    }
    let mut figures_written: Vec<String> = Vec::new();
    let mut figure_error: Option<ExperimentError> = None;
    for (stem, chart) in &figure_jobs {
        match figures::bar_chart(&a.out, stem, chart) {
            Ok(files) => figures_written.extend(files.iter().map(|p| p.display().to_string())),
            Err(e) => {
                figure_error = Some(e.into());
                break;
            }
        }
    }
    if figure_error.is_none() {
        let fig = match fig_mission.take() {
            Some(x) => Ok(x),
            None => {
                progress("running es2a+greedy on s1 seed 0 for the 3D paths figure");
                presets::generate(Preset::S1, 0, None)
                    .map_err(|e| ExperimentError::Generate {
                        preset: Preset::S1,
                        seed: 0,
                        msg: e.to_string(),
                    })
                    .and_then(|sc| {
                        let problems = Problems::new(&sc, a.forecast)?;
                        let es2a = pool.install(|| {
                            fortune_plan::run(
                                &problems.planners,
                                Method::Es2a,
                                derive_seed(0, Stream::Optimizer),
                                stop,
                                &mut |_| {},
                            )
                        });
                        let rec = pool.install(|| {
                            mission(&sc, &problems.planners, &es2a, OnlineMethod::Greedy, 0)
                        })?;
                        Ok((sc, rec))
                    })
            }
        };
        match fig.and_then(|(sc, rec)| {
            write_text(
                &a.out.join("scenario_s1_seed0.json"),
                &sc.to_json(),
                "scenario",
            )?;
            write_text(
                &a.out.join("mission_s1_seed0_es2a_greedy.json"),
                &rec.to_json(),
                "mission record",
            )?;
            Ok(figures::mission_figures(
                &sc,
                &(&rec).into(),
                4,
                &a.out,
                "s1_seed0_es2a_greedy_",
            )?)
        }) {
            Ok(files) => figures_written.extend(files.iter().map(|p| p.display().to_string())),
            Err(e) => figure_error = Some(e),
        }
    }
    let wall_s = started.elapsed().as_secs_f64();

    // results.md
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# FORTUNE evaluation (paper §IV)\n\n\
         Command: `{}`\n\n\
         Presets: {}; seeds 0..{} ({} per preset; for basel every seed is one set of real Basel \
         series, one \"day\" of the paper). Population methods get the same budget of {} decoder \
         calls. Offline plans are scored against the true windows; online methods run as lock-step \
         missions on top of the ES²A offline plan of the same seed, scored on the realised \
         trajectories. Threads: {threads}. Wall time: {:.1} s for the runs, {:.1} s in total \
         (with figures).\n\n\
         Mean ± std over seeds (sample std); the best mean of every column in bold; `(n=…)` when \
         a metric was undefined for some seeds (F3TSR without Type-III tasks at t0).\n",
        a.command_line,
        groups.join(", "),
        a.seeds - 1,
        a.seeds,
        stop.max_calls,
        suite_s,
        wall_s
    );
    let off_f2 = |m: &str, p: Preset| cells(&rows, Stage::Offline, p, m, |r| Some(r.off_f2));
    let off_tcr = |m: &str, p: Preset| cells(&rows, Stage::Offline, p, m, |r| r.off_tcr);
    let prc = |m: &str, p: Preset| cells(&rows, Stage::Online, p, m, |r| r.prc_nr);
    let f3 = |m: &str, p: Preset| cells(&rows, Stage::Online, p, m, |r| r.f3tsr);
    if !offline_methods.is_empty() {
        let _ = writeln!(
            md,
            "## Offline pre-planning (Figs. 3(a)–(b), 4(a)–(b)): OffF2 and OffTCR\n"
        );
        md_table(
            &mut md,
            &presets,
            &offline_methods,
            &[("OffF2", 2, &off_f2), ("OffTCR", 3, &off_tcr)],
            a.seeds,
        );
        md.push('\n');
    }
    if !online_methods.is_empty() {
        let _ = writeln!(
            md,
            "## Online adjustment on the ES²A plan (Figs. 3(c)–(d), 4(c)–(d)): PrcNR and F3TSR\n"
        );
        md_table(
            &mut md,
            &presets,
            &online_methods,
            &[("PrcNR", 2, &prc), ("F3TSR", 3, &f3)],
            a.seeds,
        );
        md.push('\n');
    }
    let _ = writeln!(
        md,
        "## Details\n\n| stage | method | violations (all runs) | decoder calls (mean) | runtime s (mean) | alerts accepted / generated (mean) |\n|---|---|---|---|---|---|"
    );
    let mut summary_off = Vec::new();
    let mut summary_on = Vec::new();
    for (stage, methods) in [
        (Stage::Offline, &offline_methods),
        (Stage::Online, &online_methods),
    ] {
        for (m, _) in methods.iter() {
            let sel: Vec<&PaperRow> = rows
                .iter()
                .filter(|r| r.stage == stage && r.method == *m)
                .collect();
            let n = sel.len().max(1) as f64;
            let viol: usize = sel.iter().map(|r| r.violations).sum();
            let calls = sel.iter().map(|r| r.calls as f64).sum::<f64>() / n;
            let rt = sel.iter().map(|r| r.runtime_s).sum::<f64>() / n;
            let acc = sel.iter().map(|r| r.accepted as f64).sum::<f64>() / n;
            let generated = sel.iter().map(|r| r.alerts as f64).sum::<f64>() / n;
            let alerts = match stage {
                Stage::Offline => "–".to_string(),
                Stage::Online => format!("{acc:.1} / {generated:.1}"),
            };
            let _ = writeln!(
                md,
                "| {} | {m} | {viol} | {calls:.0} | {rt:.2} | {alerts} |",
                stage.name()
            );
        }
        for &p in &presets {
            for (m, _) in methods.iter() {
                match stage {
                    Stage::Offline => {
                        let (f, t) = (off_f2(m, p), off_tcr(m, p));
                        summary_off.push(PaperOfflineSummary {
                            preset: p.to_string(),
                            method: m,
                            off_f2_mean: f.mean,
                            off_f2_std: f.std,
                            off_tcr_mean: t.mean,
                            off_tcr_std: t.std,
                            n: f.n,
                        });
                    }
                    Stage::Online => {
                        let (r, f) = (prc(m, p), f3(m, p));
                        summary_on.push(PaperOnlineSummary {
                            preset: p.to_string(),
                            method: m,
                            prc_nr_mean: r.mean,
                            prc_nr_std: r.std,
                            f3tsr_mean: f.mean,
                            f3tsr_std: f.std,
                            f3tsr_n: f.n,
                            n: r.n,
                        });
                    }
                }
            }
        }
    }
    let _ = writeln!(md, "\n## Figures\n");
    if figures_written.is_empty() {
        let _ = writeln!(md, "None written.");
    }
    for f in &figures_written {
        let name = Path::new(f)
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| f.clone());
        let _ = writeln!(md, "- `{name}`");
    }
    if let Some(e) = &figure_error {
        let _ = writeln!(md, "\nFigures failed: {e}");
    }
    write_text(&a.out.join("results.md"), &md, "results")?;
    let violations: usize = rows.iter().map(|r| r.violations).sum();
    Ok(PaperOutcome {
        report: PaperSuiteReport {
            suite: "paper",
            out: a.out.display().to_string(),
            runs: rows.len(),
            presets: groups,
            seeds: a.seeds,
            budget: stop.max_calls,
            threads,
            wall_s,
            violations,
            offline: summary_off,
            online: summary_on,
            figures: figures_written,
            figures_error: figure_error.as_ref().map(|e| e.to_string()),
        },
        figure_error,
    })
}
