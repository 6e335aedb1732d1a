//! `fortune-bench`: the latency and scale benchmarks of FORTUNE (issue 7).
//!
//! ```text
//! fortune-bench plan     [--sizes 20,40,100,200] [--threads 1,2] [--seed N] [--repeats K] [--no-s3] [--json]
//! fortune-bench forecast [--models transformer,lstm] [--batches 1,10,40] [--runs N] [--json]
//! ```
//!
//! Tables go to stderr; with `--json`, one JSON object goes to stdout.
//! Exit codes: 0 success, 2 bad arguments, 3 a benchmark failed.
//! See `benches/README.md` for what each figure measures.

mod forecast;
mod machine;
mod plan;
mod stats;

use clap::{Args, Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "fortune-bench",
    version,
    about = "Latency and scale benchmarks of FORTUNE: offline planning (`fortune` by default) for growing fleets, forecast inference.",
    long_about = "Latency and scale benchmarks of FORTUNE.\n\n\
        Human-readable tables go to stderr; with --json one JSON object goes to stdout.\n\
        Build in release first: cargo build --release -p fortune-benches.\n\
        Exit codes: 0 success, 2 bad arguments, 3 a benchmark failed."
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Planning wall time (`fortune` by default, see `--method`), decoder calls/s and peak
    /// memory for fleets of growing size (N UAVs and N offline tasks on a map of s3
    /// density), plus the s3 preset.
    Plan(PlanArgs),
    /// tract inference latency (p50/p99/max) of the committed Transformer and LSTM.
    Forecast(ForecastArgs),
    /// Internal: run one plan case in this process and print its JSON (used by `plan`).
    #[command(name = "__plan-case", hide = true)]
    PlanCase(PlanCaseArgs),
}

fn positive(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("{s:?} is not a whole number >= 1")),
    }
}

fn fleet_size(s: &str) -> Result<usize, String> {
    let n = positive(s)?;
    if n > 2000 {
        return Err(format!(
            "{n} UAVs: the precomputed problem grows with UAVs x PoIs², sizes above 2000 are refused"
        ));
    }
    Ok(n)
}

fn thread_count(s: &str) -> Result<usize, String> {
    let n = positive(s)?;
    if n > 256 {
        return Err(format!("{n} threads is more than 256"));
    }
    Ok(n)
}

fn model_name(s: &str) -> Result<String, String> {
    if forecast::known_model(s) {
        Ok(s.to_string())
    } else {
        Err(format!(
            "unknown model {s:?} (expected one of {})",
            forecast::MODELS.join(", ")
        ))
    }
}

fn batch_size(s: &str) -> Result<usize, String> {
    let n = positive(s)?;
    if n > fortune_forecast::onnx::MAX_BATCH {
        return Err(format!(
            "batch {n} is larger than one plan ({}); predict would split it",
            fortune_forecast::onnx::MAX_BATCH
        ));
    }
    Ok(n)
}

#[derive(Args)]
struct PlanArgs {
    /// Fleet sizes N: N UAVs and N offline tasks (1:1), map area ∝ tasks at the s3 density.
    #[arg(long, value_delimiter = ',', default_value = "20,40,100,200", value_parser = fleet_size)]
    sizes: Vec<usize>,
    /// rayon worker-thread counts to run each case with (a pool is built per run).
    #[arg(long, value_delimiter = ',', default_value = "1,2", value_parser = thread_count)]
    threads: Vec<usize>,
    /// Seed of the scenarios and of the planner (same seed ⇒ same scenarios and plans).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Runs per (case, threads), each in its own process; the median is reported.
    /// Default: 3, or 1 for fleets of 200 UAVs and more.
    #[arg(long, value_parser = positive)]
    repeats: Option<usize>,
    /// Leave out the s3 preset row.
    #[arg(long)]
    no_s3: bool,
    /// Offline method timed (a searching one: fortune, es2a, ssa, ga, pso).
    #[arg(long, default_value = "fortune")]
    method: fortune_plan::Method,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct ForecastArgs {
    /// Models to time (embedded from models/*.onnx at build time).
    #[arg(long, value_delimiter = ',', default_value = "transformer,lstm", value_parser = model_name)]
    models: Vec<String>,
    /// Batch sizes (series per predict call).
    #[arg(long, value_delimiter = ',', default_value = "1,10,40", value_parser = batch_size)]
    batches: Vec<usize>,
    /// Timed runs per (model, batch). Default: 200 for batch 1, 100 up to 10, 50 above.
    #[arg(long, value_parser = positive)]
    runs: Option<usize>,
    /// Seed of the city scenario whose histories are the inputs.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct PlanCaseArgs {
    #[arg(long, value_parser = plan::Case::parse)]
    case: plan::Case,
    #[arg(long, value_parser = thread_count)]
    threads: usize,
    #[arg(long)]
    seed: u64,
    #[arg(long)]
    method: fortune_plan::Method,
}

fn dedup(v: &mut Vec<usize>) {
    let mut seen = std::collections::HashSet::new();
    v.retain(|x| seen.insert(*x));
}

fn print_json(v: &serde_json::Value, json: bool) -> anyhow::Result<()> {
    if json {
        println!("{}", serde_json::to_string(v)?);
    }
    Ok(())
}

fn main() -> ExitCode {
    // clap exits with 2 on bad arguments and 0 on --help/--version.
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Plan(mut a) => {
            dedup(&mut a.sizes);
            dedup(&mut a.threads);
            plan::run(&plan::PlanOptions {
                sizes: a.sizes,
                threads: a.threads,
                seed: a.seed,
                repeats: a.repeats,
                s3: !a.no_s3,
                method: a.method,
            })
            .and_then(|v| print_json(&v, a.json))
        }
        Cmd::Forecast(mut a) => {
            dedup(&mut a.batches);
            a.models.dedup();
            forecast::run(&forecast::ForecastOptions {
                models: a.models,
                batches: a.batches,
                runs: a.runs,
                seed: a.seed,
            })
            .and_then(|v| print_json(&v, a.json))
        }
        Cmd::PlanCase(a) => plan::run_case(a.case, a.threads, a.seed, a.method),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fortune-bench: error: {e:#}");
            ExitCode::from(3)
        }
    }
}
