//! `fortune`: the FORTUNE command line (SPEC §6). Machine-readable output is
//! one JSON object on stdout (`--json`); progress and logs go to stderr.
//!
//! Exit codes: 0 success; 1 `validate` found violations; 2 bad input (the
//! message says what is wrong and where); 3 an internal failure.

mod bench;
mod experiment;
mod figures;
mod forecast;
mod up;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use fortune_model::Scenario;
use fortune_model::evaluate::{self, Evaluation};
use fortune_model::plan::Plan;
use fortune_model::presets::{self, BaselData, Preset};
use fortune_model::validate::{self, Violation};
use fortune_plan::opt::Stopping;
use fortune_plan::{Method, Problem};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::json;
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
    /// Plan all UAVs offline with ES²A or a baseline (same decoder, same decoder-call budget).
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
    Up(up::UpArgs),
    /// Benchmarks: `alerts` (alert → decision end to end through `fortune up --realtime`),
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
    Plot(figures::PlotArgs),
    /// Module A: evaluate the forecasters on the Basel test split (`forecast eval`).
    #[command(after_help = UNITS)]
    Forecast(forecast::ForecastArgs),
}

#[derive(Args)]
struct MissionArgs {
    #[arg(long)]
    scenario: PathBuf,
    /// Offline method (Module B): es2a | ssa | ga | pso | disg | pureon.
    #[arg(long, default_value = "es2a")]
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
    forecast: Option<forecast::ForecastChoice>,
    /// Folder with transformer.onnx / lstm.onnx (default: the embedded models).
    #[arg(long)]
    models: Option<PathBuf>,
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
    /// Folder for scenario.json and record.json (the mission record).
    #[arg(long, default_value = "fortune-demo")]
    out: PathBuf,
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
    /// 200 kJ), city (generated traffic histories; the embedded default), basel (real Basel flows).
    #[arg(long)]
    preset: Option<Preset>,
    /// Seed of the generator.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Folder with series.csv and flows_5min.csv (needed by `--preset basel`).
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
    /// es2a | ssa | ga | pso (population search over task priorities) | disg (nearest UAV, time
    /// order) | pureon (Type-I/II unknown until active, nearest UAV).
    #[arg(long, default_value = "es2a")]
    method: Method,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Budget of decoder calls shared by all population methods (default 50 + 300·50 = 15050).
    #[arg(long)]
    budget: Option<u64>,
    /// Largest number of generations (default 300).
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
    forecast: Option<forecast::ForecastChoice>,
    /// Folder with transformer.onnx / lstm.onnx (default: the models embedded in the binary).
    #[arg(long)]
    models: Option<PathBuf>,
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
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .init();
    let r = match cli.cmd {
        Cmd::Scenario(a) => cmd_scenario(a),
        Cmd::Evaluate(a) => cmd_evaluate(a),
        Cmd::Validate(a) => cmd_validate(a),
        Cmd::Plan(a) => cmd_plan(a),
        Cmd::Experiment(a) => experiment::run(a),
        Cmd::Demo(a) => cmd_demo(a),
        Cmd::Up(a) => up::run(a),
        Cmd::Bench(a) => bench::run(a),
        Cmd::Mission(a) => cmd_mission(a),
        Cmd::Forecast(a) => forecast::run(a),
        Cmd::Plot(a) => figures::run_plot(a),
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

pub fn read_text(path: &Path, what: &str) -> Result<String> {
    std::fs::read_to_string(path)
        .map_err(|e| bad(format!("cannot read {what} {}: {e}", path.display())))
}

pub fn load_scenario(path: &Path) -> Result<Scenario> {
    let text = read_text(path, "scenario")?;
    Scenario::from_json(&text)
        .map_err(|e| bad(format!("{}: invalid scenario: {e}", path.display())))
}

fn load_plan(path: &Path, sc: &Scenario) -> Result<Plan> {
    let text = read_text(path, "plan")?;
    let plan = Plan::from_json(&text)
        .map_err(|e| bad(format!("{}: invalid plan: {e}", path.display())))?;
    plan.check(sc).map_err(|e| {
        bad(format!(
            "{}: plan does not fit the scenario: {e}",
            path.display()
        ))
    })?;
    Ok(plan)
}

pub fn write_text(path: &Path, text: &str, what: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::write(path, text)
        .map_err(|e| bad(format!("cannot write {what} {}: {e}", path.display())))
}

pub fn load_basel(dir: &Path) -> Result<BaselData> {
    let series = read_text(&dir.join("series.csv"), "Basel series list")?;
    let flows = read_text(&dir.join("flows_5min.csv"), "Basel flows")?;
    BaselData::from_csv(&series, &flows).map_err(|e| bad(format!("{}: {e}", dir.display())))
}

pub fn generate(preset: Preset, seed: u64, observations: Option<&Path>) -> Result<Scenario> {
    let data = match (preset, observations) {
        (Preset::Basel, Some(dir)) => Some(load_basel(dir)?),
        (Preset::Basel, None) => {
            return Err(bad(
                "--preset basel needs --observations DIR (a folder with series.csv and flows_5min.csv, \
                 e.g. ../shared/data/basel-radar)",
            ));
        }
        _ => None,
    };
    presets::generate(preset, seed, data.as_ref())
        .map_err(|e| bad(format!("cannot generate {preset}: {e}")))
}

fn cmd_scenario(a: ScenarioArgs) -> Result<ExitCode> {
    if let Some(ScenarioAction::Check { file, json }) = a.action {
        let text = read_text(&file, "scenario")?;
        return match Scenario::from_json(&text) {
            Ok(sc) => {
                let summary = json!({
                    "valid": true,
                    "file": file.display().to_string(),
                    "name": sc.name,
                    "uavs": sc.uavs.len(),
                    "pois": sc.pois.len(),
                    "buildings": sc.buildings.len(),
                    "offline_tasks": sc.n_offline_tasks(),
                    "alerts": sc.alerts.len(),
                });
                if json {
                    println!("{summary}");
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
                    println!(
                        "{}",
                        json!({"valid": false, "file": file.display().to_string(), "error": e.to_string()})
                    );
                }
                eprintln!("{}: invalid scenario: {e}", file.display());
                Ok(ExitCode::from(2))
            }
        };
    }
    let Some(preset) = a.preset else {
        return Err(bad(
            "give --preset NAME (s1, s2, s3, stress, city, basel) or `scenario check FILE`",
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

pub fn evaluation_json(ev: &Evaluation, violations: usize) -> serde_json::Value {
    json!({
        "off_f2": ev.off_f2,
        "off_tcr": ev.off_tcr,
        "f3tsr": ev.f3tsr,
        "r_net": ev.r_net,
        "r_plus": ev.r_plus,
        "r_minus": ev.r_minus,
        "violations": violations,
        "tasks_type_i_ii": ev.tasks_type_i_ii,
        "completed_type_i_ii": ev.completed_type_i_ii,
        "tasks_type_iii": ev.tasks_type_iii,
        "completed_type_iii": ev.completed_type_iii,
        "energy_j": ev.energy_j,
    })
}

fn cmd_evaluate(a: EvalArgs) -> Result<ExitCode> {
    let sc = load_scenario(&a.scenario)?;
    let plan = load_plan(&a.plan, &sc)?;
    let ev = evaluate::evaluate(&sc, &plan);
    let violations = validate::validate(&sc, &plan).len();
    if a.json {
        let mut v = evaluation_json(&ev, violations);
        v["tasks"] = serde_json::to_value(&ev.tasks)?;
        v["uavs"] = serde_json::to_value(&ev.uavs)?;
        println!("{v}");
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
        println!("{}", json!({"violations": v.len(), "list": v}));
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
    // PureOn knows nothing in advance: it reacts to the real activations.
    let (tasks, windows_from) = if a.method == Method::Pureon {
        (
            sc.offline_tasks(),
            "true windows, revealed at activation".to_string(),
        )
    } else {
        forecast::planning_tasks(&sc, a.forecast, a.models.as_deref())?
    };
    let problem = Problem::new(&sc, tasks).map_err(|e| bad(e.to_string()))?;
    let pb = progress_bar(stop.max_calls, a.method.name());
    let out = pool.install(|| {
        fortune_plan::run(&problem, a.method, a.seed, &stop, &mut |g| {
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
    let mut v = evaluation_json(&ev, violations.len());
    v["method"] = json!(a.method.name());
    v["seed"] = json!(a.seed);
    v["scenario"] = json!(sc.name);
    v["fitness"] = json!(out.fitness);
    v["decoder_calls"] = json!(out.decoder_calls);
    v["generations"] = json!(out.generations);
    v["runtime_s"] = json!(out.runtime.as_secs_f64());
    v["threads"] = json!(pool.current_num_threads());
    v["forecast"] = json!(windows_from);
    v["plan"] = json!(a.out.as_ref().map(|p| p.display().to_string()));
    v["trace"] = json!(a.trace.as_ref().map(|p| p.display().to_string()));
    if a.json {
        println!("{v}");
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
    let scenario_path = a.out.join("scenario.json");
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
        offline: Method::Es2a,
        online: fortune_adjust::OnlineMethod::Greedy,
        forecast: None,
        models: None,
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
        out: Some(a.out.join("record.json")),
        latencies: None,
        deployment: None,
        max_restarts: 5,
        ready_timeout_s: 900.0,
        json: a.json,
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

pub fn mission_json(r: &fortune_fleet::mission::MissionRecord) -> serde_json::Value {
    let m = &r.metrics;
    let dec: Vec<f64> = r.timings.decisions.iter().map(|d| d.compute_us).collect();
    json!({
        "scenario": r.scenario, "offline": r.offline_method, "online": r.online_method, "seed": r.seed,
        "off_f2": m.off_f2, "off_tcr": m.off_tcr, "f3tsr": m.f3tsr, "prc_nr": m.prc_nr,
        "violations": m.violations, "alerts": m.alerts, "accepted": m.accepted,
        "completed_type_iii": m.completed_type_iii, "decoder_calls": r.offline.decoder_calls,
        "runtime_s": r.timings.offline_plan_s + r.timings.mission_s,
        "decision_us_median": fortune_model::stats::median(&fortune_model::stats::sorted(&dec)),
    })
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
    let (tasks, windows_from) = forecast::planning_tasks(&sc, a.forecast, a.models.as_deref())?;
    let rec = pool
        .install(|| {
            fortune_fleet::mission::run_mission(&sc, tasks, &cfg, &mut |g| {
                pb.set_position(g.calls);
            })
        })
        .map_err(|e| bad(e.to_string()))?;
    pb.finish_and_clear();
    if let Some(path) = &a.out {
        write_text(path, &rec.to_json(), "mission record")?;
    }
    let mut v = mission_json(&rec);
    v["forecast"] = json!(windows_from);
    if a.json {
        println!("{v}");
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
    }
    Ok(ExitCode::SUCCESS)
}
