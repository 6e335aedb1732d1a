//! `fortune experiment --suite offline`: every offline method on several
//! presets and seeds, scored against the true windows; writes one CSV row per
//! run and a markdown table of mean ± std.

use crate::{bad, evaluation_json, generate, stopping, thread_pool, write_text};
use anyhow::Result;
use clap::{Args, ValueEnum};
use fortune_model::evaluate;
use fortune_model::presets::Preset;
use fortune_model::validate;
use fortune_plan::{Method, Problem};
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Suite {
    /// Offline methods (es2a, ssa, ga, pso, disg, pureon): OffF2, OffTCR, decoder calls.
    Offline,
}

#[derive(Args)]
pub struct ExperimentArgs {
    #[arg(long, value_enum, default_value = "offline")]
    suite: Suite,
    /// Number of seeds (0..K) per preset.
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// Presets to run, comma-separated (basel needs --observations).
    #[arg(long, value_delimiter = ',', default_value = "s1,s2,s3,stress")]
    presets: Vec<Preset>,
    /// Methods to run, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "es2a,ssa,ga,pso,disg,pureon"
    )]
    methods: Vec<Method>,
    /// Folder with the Basel data (series.csv, flows_5min.csv) for the basel preset.
    #[arg(long)]
    observations: Option<PathBuf>,
    /// Decoder-call budget per population run (default 15050).
    #[arg(long)]
    budget: Option<u64>,
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder for results.csv and results.md.
    #[arg(long, default_value = "results")]
    out: PathBuf,
}

struct Row {
    preset: Preset,
    seed: u64,
    method: Method,
    off_f2: f64,
    off_tcr: f64,
    violations: usize,
    calls: u64,
    runtime_s: f64,
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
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

pub fn run(a: ExperimentArgs) -> Result<ExitCode> {
    let Suite::Offline = a.suite;
    if a.seeds == 0 {
        return Err(bad("--seeds must be at least 1"));
    }
    let stop = stopping(a.budget, None)?;
    let pool = thread_pool(a.threads)?;
    let started = Instant::now();
    let mut rows = Vec::new();
    let total = a.presets.len() as u64 * a.seeds * a.methods.len() as u64;
    let mut done = 0u64;
    for &preset in &a.presets {
        for seed in 0..a.seeds {
            let sc = generate(preset, seed, a.observations.as_deref())?;
            let problem = Problem::new(&sc, sc.offline_tasks()).map_err(|e| bad(e.to_string()))?;
            for &method in &a.methods {
                let out =
                    pool.install(|| fortune_plan::run(&problem, method, seed, &stop, &mut |_| {}));
                let ev = evaluate::evaluate(&sc, &out.plan);
                let violations = validate::validate(&sc, &out.plan).len();
                done += 1;
                eprintln!(
                    "[{done}/{total}] {preset} seed {seed} {method}: OffF2 {:.3} OffTCR {:.3} violations {violations} ({:.2} s)",
                    ev.off_f2,
                    ev.off_tcr.unwrap_or(f64::NAN),
                    out.runtime.as_secs_f64()
                );
                rows.push(Row {
                    preset,
                    seed,
                    method,
                    off_f2: ev.off_f2,
                    off_tcr: ev.off_tcr.unwrap_or(f64::NAN),
                    violations,
                    calls: out.decoder_calls,
                    runtime_s: out.runtime.as_secs_f64(),
                });
                let _ = evaluation_json(&ev, violations);
            }
        }
    }
    let mut csv =
        String::from("preset,seed,method,off_f2,off_tcr,violations,decoder_calls,runtime_s\n");
    for r in &rows {
        let _ = writeln!(
            csv,
            "{},{},{},{:.6},{:.6},{},{},{:.4}",
            r.preset, r.seed, r.method, r.off_f2, r.off_tcr, r.violations, r.calls, r.runtime_s
        );
    }
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Offline comparison\n\nSeeds 0..{} per preset; every population method gets the same decoder-call budget \
         ({} calls); all plans scored against the true windows. Mean ± std over seeds.\n",
        a.seeds, stop.max_calls
    );
    let _ = writeln!(
        md,
        "| preset | method | OffF2 | OffTCR | violations | decoder calls | runtime s |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    let mut summary = Vec::new();
    for &preset in &a.presets {
        for &method in &a.methods {
            let sel: Vec<&Row> = rows
                .iter()
                .filter(|r| r.preset == preset && r.method == method)
                .collect();
            let f2: Vec<f64> = sel.iter().map(|r| r.off_f2).collect();
            let tcr: Vec<f64> = sel.iter().map(|r| r.off_tcr).collect();
            let rt: Vec<f64> = sel.iter().map(|r| r.runtime_s).collect();
            let viol: usize = sel.iter().map(|r| r.violations).sum();
            let calls = sel.iter().map(|r| r.calls).sum::<u64>() / sel.len().max(1) as u64;
            let (f2m, f2s) = mean_std(&f2);
            let (tm, ts) = mean_std(&tcr);
            let (rm, _) = mean_std(&rt);
            let _ = writeln!(
                md,
                "| {preset} | {method} | {f2m:.3} ± {f2s:.3} | {tm:.3} ± {ts:.3} | {viol} | {calls} | {rm:.2} |"
            );
            summary.push(json!({
                "preset": preset.to_string(), "method": method.name(),
                "off_f2_mean": f2m, "off_f2_std": f2s, "off_tcr_mean": tm, "off_tcr_std": ts,
                "violations": viol, "decoder_calls": calls, "runtime_s_mean": rm,
            }));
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
    println!(
        "{}",
        json!({"suite": "offline", "out": a.out.display().to_string(), "runs": rows.len(), "summary": summary})
    );
    Ok(ExitCode::SUCCESS)
}
