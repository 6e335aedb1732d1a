//! `fortune-bench forecast`: tract inference latency of the committed ONNX
//! forecasters (embedded in this binary at build time from `models/`), one
//! batched `predict` call per run, on the histories of a generated `city`
//! scenario (10 Type-II PoIs, cycled to fill larger batches).

use crate::machine;
use crate::stats::{median, percentile};
use anyhow::{Context, Result};
use fortune_forecast::{ForecastInput, Forecaster, OnnxForecaster};
use fortune_model::presets::{self, Preset};
use fortune_model::scenario::PoiKind;
use serde::Serialize;
use serde_json::{Value, json};
use std::hint::black_box;
use std::time::Instant;

const TRANSFORMER_ONNX: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../models/transformer.onnx"
));
const LSTM_ONNX: &[u8] =
    include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/../models/lstm.onnx"));

/// Targets (issue 7): one series ≤ 300 µs, 40 series ≤ 2 ms (p50).
pub const TARGET_BATCH1_US: f64 = 300.0;
pub const TARGET_BATCH40_US: f64 = 2000.0;
/// Untimed runs before the timed ones (the first builds the plan).
const WARMUP_RUNS: usize = 5;

pub const MODELS: [&str; 2] = ["transformer", "lstm"];

/// Default number of timed runs for a batch size.
pub fn default_runs(batch: usize) -> usize {
    match batch {
        0..=1 => 200,
        2..=10 => 100,
        _ => 50,
    }
}

pub struct ForecastOptions {
    pub models: Vec<String>,
    pub batches: Vec<usize>,
    pub runs: Option<usize>,
    pub seed: u64,
}

#[derive(Clone, Debug, Serialize)]
pub struct LatencyRow {
    pub model: String,
    pub batch: usize,
    pub runs: usize,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    pub min_us: f64,
    pub mean_us: f64,
    /// `p50_us / batch`.
    pub per_series_p50_us: f64,
    /// Loading the model and building its batch-1 plan (once per model).
    pub load_ms: f64,
    /// The first call at this batch size (builds its optimised plan).
    pub first_call_ms: f64,
    /// CPU time other processes (and steal) took during the timed runs, s.
    pub other_cpu_s: f64,
    /// Wall time of all the timed runs, s.
    pub timed_s: f64,
}

fn model_bytes(name: &str) -> Option<&'static [u8]> {
    match name {
        "transformer" => Some(TRANSFORMER_ONNX),
        "lstm" => Some(LSTM_ONNX),
        _ => None,
    }
}

/// Is `name` one of the embedded models?
pub fn known_model(name: &str) -> bool {
    model_bytes(name).is_some()
}

fn inputs(seed: u64) -> Result<Vec<ForecastInput>> {
    let sc = presets::generate(Preset::City, seed, None).context("generating the city preset")?;
    sc.pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .map(|p| {
            let obs = p
                .observations
                .as_ref()
                .context("a city Type-II PoI without histories")?;
            Ok(fortune_forecast::scenario::poi_input(&format!("pois[{}]", p.id), obs)?.input)
        })
        .collect()
}

pub fn run(opts: &ForecastOptions) -> Result<Value> {
    // Before any work, so that the load average is the one at the start.
    let machine_info = machine::info();
    let base = inputs(opts.seed)?;
    let mut rows = Vec::new();
    for name in &opts.models {
        let bytes = model_bytes(name).with_context(|| format!("unknown model {name}"))?;
        let t = Instant::now();
        let f = OnnxForecaster::from_bytes(name.clone(), bytes)
            .with_context(|| format!("loading the embedded {name} model"))?;
        let load_ms = t.elapsed().as_secs_f64() * 1e3;
        for &batch in &opts.batches {
            let b: Vec<ForecastInput> = base.iter().cycle().take(batch).cloned().collect();
            let t = Instant::now();
            f.predict(&b)
                .with_context(|| format!("{name}: first call at batch {batch}"))?;
            let first_call_ms = t.elapsed().as_secs_f64() * 1e3;
            for _ in 0..WARMUP_RUNS {
                black_box(f.predict(black_box(&b))?);
            }
            let runs = opts.runs.unwrap_or_else(|| default_runs(batch));
            let mut us = Vec::with_capacity(runs);
            let contention = machine::Contention::start();
            let t_all = Instant::now();
            for _ in 0..runs {
                let t = Instant::now();
                black_box(f.predict(black_box(&b))?);
                us.push(t.elapsed().as_secs_f64() * 1e6);
            }
            let timed_s = t_all.elapsed().as_secs_f64();
            let (_, other_cpu_s) = contention.stop();
            let p50 = median(&us);
            let row = LatencyRow {
                model: name.clone(),
                batch,
                runs,
                p50_us: p50,
                p99_us: percentile(&us, 99.0),
                max_us: us.iter().copied().fold(f64::NAN, f64::max),
                min_us: us.iter().copied().fold(f64::NAN, f64::min),
                mean_us: us.iter().sum::<f64>() / us.len() as f64,
                per_series_p50_us: p50 / batch as f64,
                load_ms,
                first_call_ms,
                other_cpu_s,
                timed_s,
            };
            eprintln!(
                "forecast {:<11} batch {:>3}: p50 {:>9.1} µs, p99 {:>9.1} µs, max {:>9.1} µs ({} runs)",
                row.model, row.batch, row.p50_us, row.p99_us, row.max_us, row.runs
            );
            rows.push(row);
        }
    }
    print_table(&rows);
    let targets = targets(&rows);
    eprintln!();
    eprintln!("targets: {}", serde_json::to_string_pretty(&targets)?);
    Ok(json!({
        "machine": machine_info,
        "runtime": "tract-onnx 0.23, one thread, one optimised plan per batch size",
        "inputs": format!("city preset seed {} Type-II histories (72 x 5 features), cycled", opts.seed),
        "forecast": rows,
        "load_average_at_end": machine::load_average(),
        "targets": targets,
    }))
}

fn target(rows: &[LatencyRow], model: &str, batch: usize, limit_us: f64) -> Value {
    match rows.iter().find(|r| r.model == model && r.batch == batch) {
        Some(r) => json!({
            "target_us": limit_us,
            "measured": "p50_us",
            "p50_us": r.p50_us,
            "p99_us": r.p99_us,
            "met": r.p50_us <= limit_us,
            "missed_by_factor": (r.p50_us > limit_us).then(|| r.p50_us / limit_us),
        }),
        None => json!({"target_us": limit_us, "met": null, "message": "not measured"}),
    }
}

fn targets(rows: &[LatencyRow]) -> Value {
    let mut t = serde_json::Map::new();
    for m in MODELS {
        t.insert(
            format!("{m}_batch1_le_300_us"),
            target(rows, m, 1, TARGET_BATCH1_US),
        );
        t.insert(
            format!("{m}_batch40_le_2_ms"),
            target(rows, m, 40, TARGET_BATCH40_US),
        );
    }
    Value::Object(t)
}

fn print_table(rows: &[LatencyRow]) {
    eprintln!();
    eprintln!("forecast inference (tract, 1 thread), one predict call per run");
    eprintln!(
        "{:<11} {:>5} {:>5} {:>10} {:>10} {:>10} {:>13} {:>9} {:>9}",
        "model",
        "batch",
        "runs",
        "p50_us",
        "p99_us",
        "max_us",
        "per_series_us",
        "timed_s",
        "others_s"
    );
    for r in rows {
        eprintln!(
            "{:<11} {:>5} {:>5} {:>10.1} {:>10.1} {:>10.1} {:>13.1} {:>9.2} {:>9.2}",
            r.model,
            r.batch,
            r.runs,
            r.p50_us,
            r.p99_us,
            r.max_us,
            r.per_series_p50_us,
            r.timed_s,
            r.other_cpu_s
        );
    }
}
