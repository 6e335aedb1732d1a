//! `fortune`: the FORTUNE command line (SPEC §6). Machine-readable output is
//! one JSON object on stdout (`--json`); progress and logs go to stderr.
//!
//! Exit codes: 0 success; 1 `validate` found violations; 2 bad input (the
//! message says what is wrong and where); 3 an internal failure.
//!
//! The binary parses arguments, calls the libraries (the evaluation lives in
//! `fortune-lab`) and maps their errors to exit codes.

mod bench;
mod experiment;
mod forecast;
mod plot;
mod replay;
mod soak;
mod up;
mod vrp;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use fortune_lab::UserError;
use fortune_lab::inputs;
use fortune_lab::report::{
    EvaluateReport, EvaluationSummary, MissionReport, MissionSummary, PlanReport, ScenarioCheck,
    ValidateReport,
};
use fortune_model::Scenario;
use fortune_model::evaluate;
use fortune_model::plan::Plan;
use fortune_model::presets::Preset;
use fortune_model::validate::{self, Violation};
use fortune_plan::opt::Stopping;
use fortune_plan::{Method, Problem};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fmt;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Shown under every subcommand's help.
const UNITS: &str = "Units: metres (positions, altitudes), seconds (segment times), m/s (speeds), \
joules (energy, battery), megabits (data); rewards are dimensionless; time is counted in slots of \
params.dt_s seconds (60 s by default) and windows are inclusive slot ranges.";

#[derive(Parser)]
#[command(
    name = "fortune",
    version,
    about = "FORTUNE: 3D path planning and task assignment for a fleet of sensing UAVs",
    long_about = "FORTUNE (\"Flying OveR The Uncertain NaturE\") plans 3D paths and task \
assignments for a fleet of sensing UAVs over a city.\n\n\
Units: metres, seconds, joules, megabits; rewards are dimensionless; time is in slots of \
dt seconds (60 s by default), windows are inclusive slot ranges.\n\n\
Exit codes: 0 success, 1 `validate` found violations, 2 bad input, 3 internal failure."
)]
struct Cli {
    /// More log output on stderr (-v info, -vv debug).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Generate a seeded preset scenario (same seed ⇒ identical file), or check a scenario file.
    #[command(after_help = UNITS)]
    Scenario(ScenarioArgs),
    /// Score a plan against the scenario's true windows: per-task data, rewards, eco penalty,
    /// R_net, OffF2 and OffTCR.
    #[command(after_help = UNITS)]
    Evaluate(EvalArgs),
    /// Check a plan against C1–C5 and the rules of SPEC §1. Exit 0: no violation; 1: violations
    /// (listed); 2: bad input.
    #[command(after_help = UNITS)]
    Validate(EvalArgs),
    /// Plan all UAVs offline with the fortune planner, ES²A or a baseline (same decoder, same
    /// decoder-call budget).
    #[command(after_help = UNITS)]
    Plan(PlanArgs),
    /// Run an experiment suite: `offline` (every offline method on several presets and seeds)
    /// or `paper` (the paper's evaluation: offline and online methods, tables and figures);
    /// writes results.md, results.csv (and figures for `paper`).
    #[command(after_help = UNITS)]
    Experiment(experiment::ExperimentArgs),
    /// Run a whole mission in lock-step: offline plan, then Type-III alerts decided slot by
    /// slot by the online method, realised trajectories scored against ground truth (OffF2,
    /// OffTCR, F3TSR, PrcNR).
    #[command(after_help = UNITS)]
    Mission(MissionArgs),
    /// Run the whole system as processes (SPEC §5): fortune-forecast, fortune-plan,
    /// fortune-adjust and fortune-fleet on their own iceoryx2 deployment, alerts fed by
    /// fortune-inject; a service that dies is restarted. Lock-step (default) gives the same
    /// record as `fortune mission`; --realtime runs slots on wall-clock.
    #[command(after_help = UNITS)]
    Up(Box<up::UpArgs>),
    /// Benchmarks: `alerts` (alert → decision end to end through `fortune up --realtime`),
    /// `soak` (missions back to back with processes killed: losses, RSS, p99 over time),
    /// `plan` (ES²A at fleet scale), `forecast` (inference), `ipc` (iceoryx2 vs Unix socket).
    /// Figures come with percentiles and the machine; `--json` for one object on stdout.
    Bench(bench::BenchArgs),
    /// The embedded default end to end, as processes: generate the `city` preset (no data files
    /// needed), then `fortune up` on it: Type-II windows forecast by the embedded Transformer,
    /// ES²A offline plan, the scenario's Type-III alert stream decided by the greedy adjuster
    /// in lock-step; prints the mission metrics.
    #[command(after_help = UNITS)]
    Demo(DemoArgs),
    /// Draw figures (PNG and SVG): `plot mission RECORD --scenario FILE -o DIR` draws the 3D
    /// paths and the altitude over time of the four UAVs with the most collecting time.
    #[command(after_help = UNITS)]
    Plot(plot::PlotArgs),
    /// Play a mission record in the operator's web page (the page of `fortune-monitor --http`):
    /// `replay RECORD --scenario FILE --http 127.0.0.1:PORT`, with a time slider and speed
    /// control; runs until interrupted.
    #[command(after_help = UNITS)]
    Replay(replay::ReplayArgs),
    /// Module A: evaluate the forecasters on the Basel test split (`forecast eval`).
    #[command(after_help = UNITS)]
    Forecast(forecast::ForecastArgs),
    /// Bridge to a VRP solver (tools/pyvrp): `reduce` a scenario to what a prize-collecting
    /// VRP with time windows expresses, `export` that VRP, `import` a solver's routes as a
    /// checked plan, `decode` a task order with the ES²A decoder.
    #[command(after_help = UNITS)]
    Vrp(vrp::VrpArgs),
}

#[derive(Args)]
struct MissionArgs {
    #[arg(long)]
    scenario: PathBuf,
    /// Offline method (Module B): fortune (the product's planner) | es2a (the paper's) | ssa | ga
    /// | pso | disg | pureon.
    #[arg(long, default_value = "fortune")]
    offline: Method,
    /// Online method (Module C): greedy | dist | reward | random | none.
    #[arg(long, default_value = "greedy")]
    online: fortune_adjust::OnlineMethod,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Type-III alerts from a JSONL file (one alert per line: id, x, y, h, start, end, data,
    /// reward) instead of the scenario's own. Bad lines are reported and skipped.
    #[arg(long)]
    alerts: Option<PathBuf>,
    /// Offline decoder-call budget (default 15050).
    #[arg(long)]
    budget: Option<u64>,
    #[arg(long)]
    threads: Option<usize>,
    /// Type-II windows the offline planner sees (default: transformer when the scenario carries
    /// observation histories, else oracle); the mission is always scored on the true windows.
    #[arg(long, value_enum)]
    forecast: Option<fortune_forecast::ForecasterKind>,
    /// Folder with transformer.onnx / lstm.onnx (default: the embedded models).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Plan on the expected reward over K window realisations sampled from the calibrated
    /// forecast (0: on the point forecast's windows).
    #[arg(long, value_name = "K", default_value_t = fortune_lab::closed_loop::DEFAULT_SAMPLES)]
    samples: usize,
    /// Closed loop: re-plan what is not yet flown every SLOTS slots (5 = at each new count)
    /// from the vehicle counts seen so far (the scenario's observations.horizon_counts,
    /// replayed: the count of a 5-minute step is seen at its end); 0: plan once at take-off.
    /// Default: 5 where the scenario has those counts (it measured best: README,
    /// results/uncertainty), else plan once.
    #[arg(long, value_name = "SLOTS")]
    replan_every: Option<u32>,
    /// Decoder-call budget of each re-plan.
    #[arg(long, value_name = "CALLS", default_value_t = fortune_lab::closed_loop::DEFAULT_REPLAN_BUDGET)]
    replan_budget: u64,
    /// Closed loop: a re-plan due at boundary b (made on the counts seen by b) takes effect at
    /// b + LAG, made from the fleet as it is there. 0: the mission waits for it (lock-step);
    /// 1: as `fortune up --realtime` flies, where UAVs fly on while the planner works.
    #[arg(long, value_name = "LAG", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=1))]
    replan_lag: u32,
    /// Write the mission record (JSON) here.
    #[arg(short, long)]
    out: Option<PathBuf>,
    /// Print the metrics as JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct DemoArgs {
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for scenario.json and record.json (the mission record). Default: a fresh folder
    /// under the system temp dir, whose path is printed on stderr.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    #[arg(long)]
    threads: Option<usize>,
    /// Print the metrics as JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true)]
struct ScenarioArgs {
    #[command(subcommand)]
    action: Option<ScenarioAction>,
    /// Preset: s1 (20 UAVs, 3 km), s2 (30, 4 km), s3 (40, 5 km), stress (20 UAVs, 90 PoIs,
    /// 200 kJ), city (generated traffic histories; the embedded default), basel (real Basel flows),
    /// basel-dense (real flows, 10 UAVs, 50 PoIs, 200 kJ: capacity binds).
    #[arg(long)]
    preset: Option<Preset>,
    /// Seed of the generator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Folder with series.csv and flows_5min.csv (needed by `--preset basel` and `basel-dense`).
    #[arg(long)]
    observations: Option<PathBuf>,
    /// Output file (default: stdout).
    #[arg(short, long)]
    out: Option<PathBuf>,
}

#[derive(Subcommand)]
enum ScenarioAction {
    /// Check a scenario file: exit 0 if valid, 2 if not (the message names the first bad field).
    #[command(after_help = UNITS)]
    Check {
        file: PathBuf,
        /// Print the verdict as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args)]
struct EvalArgs {
    /// Scenario file (JSON, see docs/scenario-format.md).
    #[arg(long)]
    scenario: PathBuf,
    /// Plan file (JSON, see docs/plan-format.md).
    #[arg(long)]
    plan: PathBuf,
    /// Print JSON on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct PlanArgs {
    #[arg(long)]
    scenario: PathBuf,
    /// fortune (the product's planner: local search over the decoder's task order) | es2a (the
    /// paper's) | ssa | ga | pso (population search over task priorities) | disg (nearest UAV,
    /// time order) | pureon (Type-I/II unknown until active, nearest UAV).
    #[arg(long, default_value = "fortune")]
    method: Method,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Budget of decoder calls shared by all population methods (default 50 + 300·50 = 15050).
    /// ES²A's and SSA's generation horizon G_max is the generations the run lasts:
    /// (budget − 50)/50, or --generations when that is lower.
    #[arg(long)]
    budget: Option<u64>,
    /// Largest number of generations (default: as many as the budget affords).
    #[arg(long)]
    generations: Option<u32>,
    /// Worker threads for fitness evaluation (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Where to write the plan (JSON).
    #[arg(short, long)]
    out: Option<PathBuf>,
    /// Write the convergence trace (generation, calls, best, mean, diversity) as CSV.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Type-II windows to plan on: transformer | lstm | seasonal_naive | persistence | oracle
    /// (default: transformer when the scenario carries observation histories, else oracle).
    /// Plans are always scored on the true windows.
    #[arg(long, value_enum)]
    forecast: Option<fortune_forecast::ForecasterKind>,
    /// Folder with transformer.onnx / lstm.onnx (default: the models embedded in the binary).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Plan on the expected reward over K window realisations sampled from the calibrated
    /// forecast (0: on the point forecast's windows). Each decoder call is credited on all K
    /// (reported as evaluations); same seed, same samples.
    #[arg(long, value_name = "K", default_value_t = fortune_lab::closed_loop::DEFAULT_SAMPLES)]
    samples: usize,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    json: bool,
}

/// Bad input: reported with exit code 2.
#[derive(Debug)]
pub struct BadInput(pub String);

impl fmt::Display for BadInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

pub fn bad(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg.into()))
}

/// A library error as the binary reports it: the user's mistakes exit 2.
pub fn lab_err<E: UserError + Send + Sync + 'static>(e: E) -> anyhow::Error {
    if e.is_bad_input() {
        bad(e.to_string())
    } else {
        anyhow::Error::new(e)
    }
}

fn main() -> ExitCode {
    // Like other Unix tools, stop quietly when the reader of stdout goes away
    // (`fortune validate ... | head`) instead of panicking on EPIPE.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread
    // starts has no preconditions.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_env("FORTUNE_LOG")
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    // Colour only for a person at a terminal: redirected logs stay plain text.
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_env_filter(filter)
        .init();
    let r = match cli.cmd {
        Cmd::Scenario(a) => cmd_scenario(a),
        Cmd::Evaluate(a) => cmd_evaluate(a),
        Cmd::Validate(a) => cmd_validate(a),
        Cmd::Plan(a) => cmd_plan(a),
        Cmd::Experiment(a) => experiment::run(a),
        Cmd::Demo(a) => cmd_demo(a),
        Cmd::Up(a) => up::run(*a),
        Cmd::Bench(a) => bench::run(a),
        Cmd::Mission(a) => cmd_mission(a),
        Cmd::Forecast(a) => forecast::run(a),
        Cmd::Plot(a) => plot::run(a),
        Cmd::Replay(a) => replay::run(a),
        Cmd::Vrp(a) => vrp::run(a),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            if e.downcast_ref::<BadInput>().is_some() {
                eprintln!("error: {e:#}");
                ExitCode::from(2)
            } else {
                eprintln!("internal error: {e:#}");
                ExitCode::from(3)
            }
        }
    }
}

pub fn read_text(path: &Path, what: &'static str) -> Result<String> {
    inputs::read_text(path, what).map_err(lab_err)
}

pub fn load_scenario(path: &Path) -> Result<Scenario> {
    inputs::load_scenario(path).map_err(lab_err)
}

fn load_plan(path: &Path, sc: &Scenario) -> Result<Plan> {
    inputs::load_plan(path, sc).map_err(lab_err)
}

pub fn write_text(path: &Path, text: &str, what: &'static str) -> Result<()> {
    inputs::write_text(path, text, what).map_err(lab_err)
}

/// A mission record, written atomically (a reader never sees half of one).
pub fn write_record(path: &Path, text: &str) -> Result<()> {
    inputs::write_text_atomic(path, text, "mission record").map_err(lab_err)
}

pub fn generate(preset: Preset, seed: u64, observations: Option<&Path>) -> Result<Scenario> {
    inputs::generate(preset, seed, observations).map_err(lab_err)
}

/// One JSON object on stdout.
fn print_json<T: serde::Serialize>(report: &T) -> Result<()> {
    println!("{}", serde_json::to_string(report)?);
    Ok(())
}

fn cmd_scenario(a: ScenarioArgs) -> Result<ExitCode> {
    if let Some(ScenarioAction::Check { file, json }) = a.action {
        let text = read_text(&file, "scenario")?;
        return match Scenario::from_json(&text) {
            Ok(sc) => {
                if json {
                    print_json(&ScenarioCheck::valid(file.display().to_string(), &sc))?;
                } else {
                    println!(
                        "{}: valid scenario '{}' ({} UAVs, {} PoIs, {} offline tasks, {} alerts, {} buildings)",
                        file.display(),
                        sc.name,
                        sc.uavs.len(),
                        sc.pois.len(),
                        sc.n_offline_tasks(),
                        sc.alerts.len(),
                        sc.buildings.len()
                    );
                }
                Ok(ExitCode::SUCCESS)
            }
            Err(e) => {
                if json {
                    print_json(&ScenarioCheck::invalid(
                        file.display().to_string(),
                        e.to_string(),
                    ))?;
                }
                eprintln!("{}: invalid scenario: {e}", file.display());
                Ok(ExitCode::from(2))
            }
        };
    }
    let Some(preset) = a.preset else {
        return Err(bad(
            "give --preset NAME (s1, s2, s3, stress, city, basel, basel-dense) or `scenario check FILE`",
        ));
    };
    let sc = generate(preset, a.seed, a.observations.as_deref())?;
    let text = sc.to_json();
    match &a.out {
        Some(path) => {
            write_text(path, &text, "scenario")?;
            eprintln!(
                "wrote {} ({} UAVs, {} PoIs, {} offline tasks, {} alerts)",
                path.display(),
                sc.uavs.len(),
                sc.pois.len(),
                sc.n_offline_tasks(),
                sc.alerts.len()
            );
        }
        None => print!("{text}"),
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_evaluate(a: EvalArgs) -> Result<ExitCode> {
    let sc = load_scenario(&a.scenario)?;
    let plan = load_plan(&a.plan, &sc)?;
    let ev = evaluate::evaluate(&sc, &plan);
    let violations = validate::validate(&sc, &plan).len();
    if a.json {
        print_json(&EvaluateReport {
            summary: EvaluationSummary::new(&ev, violations),
            tasks: &ev.tasks,
            uavs: &ev.uavs,
        })?;
    } else {
        println!(
            "OffF2 {:.4}  OffTCR {}  R_net {:.4}  (R+ {:.4}, R− {:.4})",
            ev.off_f2,
            fmt_opt(ev.off_tcr),
            ev.r_net,
            ev.r_plus,
            ev.r_minus
        );
        println!(
            "Type I/II: {}/{} completed; Type III: {}/{} completed; F3TSR {}; energy {:.1} kJ; {violations} violations",
            ev.completed_type_i_ii,
            ev.tasks_type_i_ii,
            ev.completed_type_iii,
            ev.tasks_type_iii,
            fmt_opt(ev.f3tsr),
            ev.energy_j / 1000.0
        );
        for t in &ev.tasks {
            if t.collected_mbit > 0.0 {
                println!(
                    "  task {:>3} {:?} {:?} [{}, {}]: {:.1}/{:.1} Mbit {} reward {:.3}",
                    t.task.0,
                    t.kind,
                    t.target,
                    t.start,
                    t.end,
                    t.collected_mbit,
                    t.required_mbit,
                    if t.completed {
                        "completed"
                    } else {
                        "incomplete"
                    },
                    t.reward()
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.4}")).unwrap_or_else(|| "n/a".into())
}

fn cmd_validate(a: EvalArgs) -> Result<ExitCode> {
    let sc = load_scenario(&a.scenario)?;
    let plan = load_plan(&a.plan, &sc)?;
    let v: Vec<Violation> = validate::validate(&sc, &plan);
    if a.json {
        print_json(&ValidateReport {
            violations: v.len(),
            list: &v,
        })?;
    } else if v.is_empty() {
        println!("{}: no violations", a.plan.display());
    } else {
        for x in &v {
            println!("{x}");
        }
        println!("{} violations", v.len());
    }
    Ok(if v.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

pub fn stopping(budget: Option<u64>, generations: Option<u32>) -> Result<Stopping> {
    Stopping::with_limits(budget, generations).map_err(bad)
}

pub fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        if t == 0 {
            return Err(bad("--threads must be at least 1"));
        }
        b = b.num_threads(t);
    }
    b.build().context("starting the worker threads")
}

pub fn progress_bar(total: u64, label: &str) -> ProgressBar {
    let pb = ProgressBar::new(total);
    if std::io::stderr().is_terminal() {
        pb.set_draw_target(ProgressDrawTarget::stderr());
        pb.set_style(
            ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} calls {msg} ({elapsed})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        pb.set_prefix(label.to_string());
    } else {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    pb
}

fn cmd_plan(a: PlanArgs) -> Result<ExitCode> {
    let sc = load_scenario(&a.scenario)?;
    let stop = stopping(a.budget, a.generations)?;
    let pool = thread_pool(a.threads)?;
    // Planned once: re-planning needs a mission (`fortune mission`).
    let u = fortune_lab::closed_loop::Uncertainty::for_mission(
        &sc,
        a.method,
        a.forecast,
        a.samples,
        Some(0),
        stop.clone(),
    )
    .map_err(lab_err)?;
    let module_a = fortune_lab::closed_loop::ModuleA::load(u.forecast, a.models.as_deref())
        .map_err(|e| lab_err(fortune_lab::closed_loop::LoopError::from(e)))?;
    let (tasks, real) = fortune_lab::closed_loop::take_off(
        &sc,
        a.method,
        a.seed,
        &u,
        &module_a,
        &fortune_forecast::Observed::none(),
    )
    .map_err(lab_err)?;
    let windows_from = u.source(a.method);
    let planning = u.describe(a.method);
    let problem = Problem::new(&sc, tasks).map_err(|e| bad(e.to_string()))?;
    let pb = progress_bar(stop.max_calls, a.method.name());
    let ctx = fortune_plan::Context {
        realisations: real.as_ref(),
        ..Default::default()
    };
    let out = pool.install(|| {
        fortune_plan::run_in(&problem, a.method, a.seed, &stop, ctx, &mut |g| {
            pb.set_position(g.calls);
            pb.set_message(format!("best {:.3}", g.best));
        })
    });
    pb.finish_and_clear();
    let ev = evaluate::evaluate(&sc, &out.plan);
    let violations = validate::validate(&sc, &out.plan);
    if let Some(path) = &a.out {
        write_text(path, &out.plan.to_json(), "plan")?;
    }
    if let Some(path) = &a.trace {
        let mut csv = String::from("generation,calls,best,mean,diversity\n");
        for g in &out.trace {
            csv.push_str(&format!(
                "{},{},{},{},{}\n",
                g.generation, g.calls, g.best, g.mean, g.diversity
            ));
        }
        write_text(path, &csv, "trace")?;
    }
    if a.json {
        print_json(&PlanReport {
            evaluation: EvaluationSummary::new(&ev, violations.len()),
            method: a.method.name(),
            seed: a.seed,
            scenario: sc.name.clone(),
            fitness: out.fitness,
            decoder_calls: out.decoder_calls,
            plans_evaluated: out.plans_evaluated,
            expected_fitness: out.expected,
            evaluations: out.evaluations,
            generations: out.generations,
            runtime_s: out.runtime.as_secs_f64(),
            threads: pool.current_num_threads(),
            forecast: windows_from,
            planning,
            plan: a.out.as_ref().map(|p| p.display().to_string()),
            trace: a.trace.as_ref().map(|p| p.display().to_string()),
        })?;
    } else {
        println!(
            "{} on {}: OffF2 {:.4}, OffTCR {}, {} violations, {} decoder calls in {:.3} s",
            a.method,
            sc.name,
            ev.off_f2,
            fmt_opt(ev.off_tcr),
            violations.len(),
            out.decoder_calls,
            out.runtime.as_secs_f64()
        );
    }
    for x in violations.iter().take(20) {
        eprintln!("violation: {x}");
    }
    Ok(ExitCode::SUCCESS)
}

fn cmd_demo(a: DemoArgs) -> Result<ExitCode> {
    let sc = generate(Preset::City, a.seed, None)?;
    // Not the current directory: a demo run inside a checkout must not
    // leave files behind in it.
    let out = match a.out {
        Some(dir) => dir,
        None => inputs::fresh_temp_dir("fortune-demo").map_err(lab_err)?,
    };
    eprintln!("fortune demo: writing into {}", out.display());
    let scenario_path = out.join("scenario.json");
    write_text(&scenario_path, &sc.to_json(), "scenario")?;
    eprintln!(
        "scenario {}: {} UAVs, {} PoIs ({} offline tasks), {} alerts, {} buildings -> {}",
        sc.name,
        sc.uavs.len(),
        sc.pois.len(),
        sc.n_offline_tasks(),
        sc.alerts.len(),
        sc.buildings.len(),
        scenario_path.display()
    );
    up::run(up::UpArgs {
        scenario: scenario_path,
        offline: Method::DEFAULT,
        online: fortune_adjust::OnlineMethod::Greedy,
        forecast: None,
        models: None,
        samples: fortune_lab::closed_loop::DEFAULT_SAMPLES,
        replan_every: None,
        replan_budget: fortune_lab::closed_loop::DEFAULT_REPLAN_BUDGET,
        replan_wall_ms: None,
        replan_lag: None,
        probe_bad_observations: false,
        seed: a.seed,
        budget: None,
        threads: a.threads,
        lockstep: true,
        realtime: false,
        speedup: 60.0,
        alerts: None,
        rate: None,
        rate_duration_s: None,
        rate_count: None,
        pace_ms: 0,
        spin_us: None,
        backlog: fortune_adjust::Backlog::default(),
        out: Some(out.join("record.json")),
        latencies: None,
        alert_log: None,
        deployment: None,
        max_restarts: 5,
        ready_timeout_s: 900.0,
        json: a.json,
        bridge_listen: None,
        bridge_ca: None,
        bridge_cert: None,
        bridge_key: None,
        no_inject: false,
        linger_s: 3.0,
    })
}

/// Replace the scenario's alerts by those of a JSONL file (ids renumbered in
/// order of the file's ids, as the evaluator indexes alerts by position).
pub fn load_alert_file(sc: &mut Scenario, path: &Path) -> Result<()> {
    let text = read_text(path, "alert file")?;
    let (lines, bad_lines) = fortune_adjust::parse_alert_lines(&text);
    for e in &bad_lines {
        eprintln!(
            "{}:{}: alert rejected: {}",
            path.display(),
            e.line,
            e.reason
        );
    }
    sc.alerts = fortune_adjust::alerts_from_lines(&lines);
    eprintln!(
        "{}: {} alerts read, {} lines rejected",
        path.display(),
        lines.len(),
        bad_lines.len()
    );
    Ok(())
}

fn cmd_mission(a: MissionArgs) -> Result<ExitCode> {
    let mut sc = load_scenario(&a.scenario)?;
    if let Some(path) = &a.alerts {
        load_alert_file(&mut sc, path)?;
    }
    let cfg = fortune_fleet::mission::MissionConfig {
        offline: a.offline,
        online: a.online,
        seed: a.seed,
        stop: stopping(a.budget, None)?,
        adjuster: fortune_adjust::AdjusterConfig::default(),
    };
    let pool = thread_pool(a.threads)?;
    let pb = progress_bar(cfg.stop.max_calls, a.offline.name());
    let u = fortune_lab::closed_loop::Uncertainty::for_mission(
        &sc,
        a.offline,
        a.forecast,
        a.samples,
        a.replan_every,
        stopping(Some(a.replan_budget), None)?,
    )
    .map_err(lab_err)?;
    let u = fortune_lab::closed_loop::Uncertainty {
        replan_lag: a.replan_lag,
        ..u
    };
    if let Some(note) = &u.note {
        eprintln!("note: {note}");
    }
    let module_a = fortune_lab::closed_loop::ModuleA::load(u.forecast, a.models.as_deref())
        .map_err(|e| lab_err(fortune_lab::closed_loop::LoopError::from(e)))?;
    let windows_from = u.source(a.offline);
    let planning = u.describe(a.offline);
    let rec = pool
        .install(|| {
            fortune_lab::closed_loop::run_mission(&sc, &cfg, &u, &module_a, &mut |g| {
                pb.set_position(g.calls);
            })
        })
        .map_err(lab_err)?;
    pb.finish_and_clear();
    if let Some(path) = &a.out {
        write_record(path, &rec.to_json())?;
    }
    if a.json {
        print_json(&MissionReport {
            mission: MissionSummary::new(&rec),
            forecast: windows_from,
            planning,
            replans: rec.replans.len(),
        })?;
    } else {
        let m = &rec.metrics;
        println!(
            "{}+{} on {}: OffF2 {:.3}, OffTCR {}, F3TSR {}, PrcNR {:.3}; {}/{} alerts accepted, {} Type-III completed; {} violations",
            rec.offline_method,
            rec.online_method,
            rec.scenario,
            m.off_f2,
            fmt_opt(m.off_tcr),
            fmt_opt(m.f3tsr),
            m.prc_nr,
            m.accepted,
            m.alerts,
            m.completed_type_iii,
            m.violations
        );
        eprintln!(
            "windows: {planning}; {} re-plans, Type-I/II completed {}/{}",
            rec.replans.len(),
            m.completed_type_i_ii,
            m.tasks_type_i_ii
        );
    }
    Ok(ExitCode::SUCCESS)
}
