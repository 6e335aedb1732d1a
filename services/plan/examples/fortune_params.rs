//! Mean `R_net` of the `fortune` search with given parameters on scenario
//! files, planning on their true windows (as the offline suite does where
//! there are no histories) — the tool the default `kick_share` of
//! [`fortune_plan::search::Fortune`] was chosen with (the other defaults
//! predate it; its probes of them are in the README).
//!
//!     cargo run --release -p fortune-plan --example fortune_params -- \
//!         seeds=3 kick_share=0.04 a.json b.json
//!
//! Parameters: `batch`, `patience`, `elites`, `kick_min`, `kick_share`,
//! `every` (checkpoint spacing), `seeds` (search seeds 0.., default 3),
//! `calls` (budget, default 15 050), `trace=1` (each run's best at every
//! tenth of the budget). Scenario files: `fortune scenario` or
//! `fortune vrp reduce`.

use fortune_model::Scenario;
use fortune_plan::decoder::Decoder;
use fortune_plan::opt::Stopping;
use fortune_plan::search::{Fortune, Objective};
use fortune_plan::{Method, Problem, decoder_config};
use std::process::ExitCode;

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run() -> Result<(), String> {
    let mut f = Fortune::default();
    let (mut seeds, mut calls) = (3u64, Stopping::default().max_calls);
    let mut trace = false;
    let mut files = Vec::new();
    for a in std::env::args().skip(1) {
        let Some((k, v)) = a.split_once('=') else {
            files.push(a);
            continue;
        };
        let bad = |e: &dyn std::fmt::Display| format!("{k}={v}: {e}");
        match k {
            "batch" => f.batch = v.parse().map_err(|e| bad(&e))?,
            "patience" => f.patience = v.parse().map_err(|e| bad(&e))?,
            "elites" => f.elites = v.parse().map_err(|e| bad(&e))?,
            "kick_min" => f.kick_min = v.parse().map_err(|e| bad(&e))?,
            "kick_share" => f.kick_share = v.parse().map_err(|e| bad(&e))?,
            "every" => f.checkpoint_every = v.parse().map_err(|e| bad(&e))?,
            "seeds" => seeds = v.parse().map_err(|e| bad(&e))?,
            "calls" => calls = v.parse().map_err(|e| bad(&e))?,
            "trace" => {
                trace = match v {
                    "1" => true,
                    "0" => false,
                    _ => return Err(bad(&"expected 0 or 1")),
                }
            }
            _ => return Err(format!("unknown parameter '{k}'")),
        }
    }
    if files.is_empty() || seeds == 0 {
        return Err("give scenario files and seeds ≥ 1 (see the example's doc)".into());
    }
    let stop = Stopping {
        max_calls: calls,
        ..Stopping::default()
    };
    let mut total = 0.0;
    for file in &files {
        let text = std::fs::read_to_string(file).map_err(|e| format!("{file}: {e}"))?;
        let sc = Scenario::from_json(&text).map_err(|e| format!("{file}: {e}"))?;
        let pb = Problem::new(&sc, sc.offline_tasks()).map_err(|e| format!("{file}: {e}"))?;
        let obj = Objective::Plain(Decoder::new(&pb, decoder_config(Method::Fortune)));
        let t = std::time::Instant::now();
        let (mut sum, mut evaluated) = (0.0, 0);
        for s in 0..seeds {
            let r = f.run(&obj, &stop, s, None, &mut |_| {});
            if trace {
                let at: Vec<String> = (1..=10)
                    .map(|d| {
                        let c = calls * d / 10;
                        let best = r.trace.iter().take_while(|g| g.calls <= c).last();
                        best.map_or("-".into(), |g| format!("{:.2}", g.best))
                    })
                    .collect();
                println!("  seed {s}: {}", at.join(" "));
            }
            sum += r.best_fitness;
            evaluated += r.evaluated;
        }
        let mean = sum / seeds as f64;
        total += mean;
        println!(
            "{file}: mean R_net {mean:.2} ({:.2} s, {} plans evaluated per run)",
            t.elapsed().as_secs_f64(),
            evaluated / seeds
        );
    }
    println!("sum of means {total:.2}");
    Ok(())
}
