//! `fortune-bench plan`: a planner's (default `fortune`) wall time, decoder calls per second and peak
//! memory for growing fleets, and for the `s3` preset.
//!
//! Every (case, threads, repeat) runs in its own child process (this binary
//! re-executed with the hidden `__plan-case` subcommand), so that its peak
//! resident set size (`ru_maxrss` read in the child) belongs to that case
//! alone and no run warms the caches or the allocator of the next.

use crate::machine;
use crate::stats::median;
use anyhow::{Context, Result, bail};
use fortune_model::Scenario;
use fortune_model::presets::{self, Preset, scaled};
use fortune_plan::opt::Stopping;
use fortune_plan::{Method, Problem};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use std::process::{Command, Stdio};
use std::time::Instant;

/// The s3 target: a default planning run with 2 threads, s.
pub const S3_TARGET_S: f64 = 1.5;
/// The fleet-scale target: 200 UAVs × 200 tasks with 2 threads, s.
pub const LARGE_TARGET_S: f64 = 10.0;
/// Growth check: normalised time may exceed the smallest size's by this
/// factor (noise allowance) and still count as "no worse than linear".
pub const GROWTH_TOLERANCE: f64 = 1.2;
/// Default repeats per case, and for cases of at least
/// [`LARGE_UAVS`] UAVs (one such run takes tens of seconds per thread count
/// on the 2-core VM; see benches/README.md).
pub const DEFAULT_REPEATS: usize = 3;
pub const DEFAULT_REPEATS_LARGE: usize = 1;
pub const LARGE_UAVS: usize = 200;

/// One benchmark case: a scaled scenario (`uavsN`: N UAVs, N offline
/// tasks) or the `s3` preset.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Case {
    Scaled(usize),
    S3,
}

impl Case {
    pub fn name(self) -> String {
        match self {
            Case::Scaled(n) => format!("uavs{n}"),
            Case::S3 => "s3".to_string(),
        }
    }

    pub fn parse(s: &str) -> Result<Case, String> {
        if s == "s3" {
            return Ok(Case::S3);
        }
        s.strip_prefix("uavs")
            .and_then(|n| n.parse::<usize>().ok())
            .filter(|&n| n >= 1)
            .map(Case::Scaled)
            .ok_or_else(|| format!("unknown case {s:?} (expected s3 or uavsN with N >= 1)"))
    }

    /// The scenario of this case; the same seed gives the same scenario.
    pub fn scenario(self, seed: u64) -> Result<Scenario> {
        Ok(match self {
            Case::Scaled(n) => scaled::generate_scaled(n, n, seed)
                .with_context(|| format!("generating the scaled scenario uavs{n}"))?,
            Case::S3 => presets::generate(Preset::S3, seed, None).context("generating s3")?,
        })
    }

    fn default_repeats(self) -> usize {
        match self {
            Case::Scaled(n) if n >= LARGE_UAVS => DEFAULT_REPEATS_LARGE,
            _ => DEFAULT_REPEATS,
        }
    }
}

/// What one child process measures.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CaseRun {
    pub case: String,
    pub uavs: usize,
    pub tasks: usize,
    pub pois: usize,
    pub buildings: usize,
    pub side_m: f64,
    pub threads: usize,
    /// Scenario generation, s (not part of the planning time).
    pub generate_s: f64,
    /// `Problem::new`: stops, legs, obstacle-free paths, slot layouts, s.
    pub precompute_s: f64,
    /// `fortune_plan::run` (default stopping, final decode and plan), s.
    pub optimize_s: f64,
    /// `Problem::new` + `fortune_plan::run`, measured around both, s.
    pub wall_s: f64,
    /// CPU time (user + system) of this process during `wall_s`, s.
    pub cpu_s: f64,
    /// CPU time other processes (and steal) took on the machine during
    /// `wall_s`, s: a run with `other_cpu_s` well above 0 was contended.
    pub other_cpu_s: f64,
    pub decoder_calls: u64,
    pub generations: u32,
    pub fitness: f64,
    pub stops: usize,
    pub legs: usize,
    /// Size of the lookup tables the decoder reads for every (task, UAV):
    /// the stop × stop leg index, the per-(leg, speed) slots/energy/eco and
    /// the per-(UAV, PoI) stop/altitude/quality/eco tables, MiB.
    pub decoder_tables_mib: f64,
    /// `ru_maxrss` after generating the scenario, before `Problem::new`.
    pub rss_before_problem_mib: f64,
    /// `ru_maxrss` at the end of the run.
    pub peak_rss_mib: f64,
}

/// The hidden child: run one case once and print a [`CaseRun`] as JSON.
pub fn run_case(case: Case, threads: usize, seed: u64, method: Method) -> Result<()> {
    let t = Instant::now();
    let sc = case.scenario(seed)?;
    let generate_s = t.elapsed().as_secs_f64();
    let tasks = sc.offline_tasks();
    let n_tasks = tasks.len();
    let rss_before_problem_mib = machine::peak_rss_mib();
    // The `fortune plan` defaults: no --budget, no --generations.
    let stop = Stopping::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("starting the worker threads")?;
    let contention = machine::Contention::start();
    let t_wall = Instant::now();
    let problem = Problem::new(&sc, tasks).context("precomputing the problem")?;
    let precompute_s = t_wall.elapsed().as_secs_f64();
    let t_opt = Instant::now();
    let out = pool.install(|| fortune_plan::run(&problem, method, seed, &stop, &mut |_| {}));
    let optimize_s = t_opt.elapsed().as_secs_f64();
    let wall_s = t_wall.elapsed().as_secs_f64();
    let (cpu_s, other_cpu_s) = contention.stop();
    let r = CaseRun {
        case: case.name(),
        uavs: sc.uavs.len(),
        tasks: n_tasks,
        pois: sc.pois.len(),
        buildings: sc.buildings.len(),
        side_m: sc.map.width_m,
        threads: pool.current_num_threads(),
        generate_s,
        precompute_s,
        optimize_s,
        wall_s,
        cpu_s,
        other_cpu_s,
        decoder_calls: out.decoder_calls,
        generations: out.generations,
        fitness: out.fitness,
        stops: problem.stops.len(),
        legs: problem.legs.len(),
        decoder_tables_mib: decoder_tables_mib(&problem),
        rss_before_problem_mib,
        peak_rss_mib: machine::peak_rss_mib(),
    };
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}

fn decoder_tables_mib(pb: &Problem) -> f64 {
    let n_stops = pb.stops.len();
    let per_leg_speed = size_of::<u32>() + 2 * size_of::<f64>();
    let bytes = n_stops * n_stops * size_of::<u32>()
        + pb.legs.len() * (pb.n_speeds * per_leg_speed + size_of::<u8>())
        + pb.poi_stop.len() * size_of::<usize>()
        + (pb.h_collect.len() + pb.quality.len() + pb.eco_hover.len()) * size_of::<f64>();
    bytes as f64 / (1024.0 * 1024.0)
}

/// Run one case once in a child process.
fn spawn_case(case: Case, threads: usize, seed: u64, method: Method) -> Result<CaseRun> {
    let exe = std::env::current_exe().context("locating this executable")?;
    let out = Command::new(&exe)
        .args([
            "__plan-case",
            "--case",
            &case.name(),
            "--threads",
            &threads.to_string(),
            "--seed",
            &seed.to_string(),
            "--method",
            method.name(),
        ])
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
        .output()
        .with_context(|| format!("starting {}", exe.display()))?;
    if !out.status.success() {
        bail!(
            "case {} with {threads} threads failed ({})",
            case.name(),
            out.status
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim())
        .with_context(|| format!("case {} printed no result: {:?}", case.name(), text.trim()))
}

/// The median row of a case over its repeats (peak memory: the largest).
#[derive(Clone, Debug, Serialize)]
pub struct CaseRow {
    pub case: String,
    pub uavs: usize,
    pub tasks: usize,
    pub pois: usize,
    pub buildings: usize,
    pub side_m: f64,
    pub threads: usize,
    pub repeats: usize,
    pub generate_s: f64,
    pub precompute_s: f64,
    pub optimize_s: f64,
    pub wall_s: f64,
    pub wall_s_runs: Vec<f64>,
    pub cpu_s: f64,
    /// Median CPU seconds other processes took during a run; the largest.
    pub other_cpu_s: f64,
    pub other_cpu_s_max: f64,
    pub decoder_calls: u64,
    pub generations: u32,
    pub calls_per_s: f64,
    pub calls_per_s_per_thread: f64,
    pub stops: usize,
    pub legs: usize,
    pub decoder_tables_mib: f64,
    pub rss_before_problem_mib: f64,
    pub peak_rss_mib: f64,
    pub fitness: f64,
    /// Every repeat gave the same decoder calls and fitness.
    pub deterministic: bool,
}

fn aggregate(runs: &[CaseRun]) -> CaseRow {
    let col = |f: fn(&CaseRun) -> f64| median(&runs.iter().map(f).collect::<Vec<_>>());
    let first = &runs[0];
    let optimize_s = col(|r| r.optimize_s);
    let calls_per_s = first.decoder_calls as f64 / optimize_s;
    let deterministic = runs.iter().all(|r| {
        r.decoder_calls == first.decoder_calls && r.fitness.to_bits() == first.fitness.to_bits()
    });
    CaseRow {
        case: first.case.clone(),
        uavs: first.uavs,
        tasks: first.tasks,
        pois: first.pois,
        buildings: first.buildings,
        side_m: first.side_m,
        threads: first.threads,
        repeats: runs.len(),
        generate_s: col(|r| r.generate_s),
        precompute_s: col(|r| r.precompute_s),
        optimize_s,
        wall_s: col(|r| r.wall_s),
        wall_s_runs: runs.iter().map(|r| r.wall_s).collect(),
        cpu_s: col(|r| r.cpu_s),
        other_cpu_s: col(|r| r.other_cpu_s),
        other_cpu_s_max: runs.iter().map(|r| r.other_cpu_s).fold(f64::NAN, f64::max),
        decoder_calls: first.decoder_calls,
        generations: first.generations,
        calls_per_s,
        calls_per_s_per_thread: calls_per_s / first.threads as f64,
        stops: first.stops,
        legs: first.legs,
        decoder_tables_mib: first.decoder_tables_mib,
        rss_before_problem_mib: runs
            .iter()
            .map(|r| r.rss_before_problem_mib)
            .fold(f64::NAN, f64::max),
        peak_rss_mib: runs.iter().map(|r| r.peak_rss_mib).fold(f64::NAN, f64::max),
        fitness: first.fitness,
        deterministic,
    }
}

pub struct PlanOptions {
    pub sizes: Vec<usize>,
    pub threads: Vec<usize>,
    pub seed: u64,
    pub repeats: Option<usize>,
    pub s3: bool,
    pub method: Method,
}

/// Growth check of one scaled case: time per (decoder call × task × UAV).
#[derive(Clone, Debug, Serialize)]
pub struct GrowthRow {
    pub case: String,
    pub uavs: usize,
    pub tasks: usize,
    pub threads: usize,
    /// `decoder_calls × tasks × uavs`.
    pub work_units: f64,
    pub optimize_ns_per_unit: f64,
    pub wall_ns_per_unit: f64,
    /// `optimize_ns_per_unit` / that of the smallest size (same threads).
    pub optimize_ratio_to_smallest: f64,
    pub wall_ratio_to_smallest: f64,
}

fn growth(rows: &[CaseRow], threads: &[usize]) -> Vec<GrowthRow> {
    let mut out = Vec::new();
    for &t in threads {
        let mut scaled: Vec<&CaseRow> = rows
            .iter()
            .filter(|r| r.threads == t && r.case.starts_with("uavs"))
            .collect();
        scaled.sort_by_key(|r| r.uavs);
        let Some(base) = scaled.first() else { continue };
        let unit = |r: &CaseRow| r.decoder_calls as f64 * r.tasks as f64 * r.uavs as f64;
        let (b_opt, b_wall) = (base.optimize_s / unit(base), base.wall_s / unit(base));
        for r in scaled.iter() {
            let u = unit(r);
            out.push(GrowthRow {
                case: r.case.clone(),
                uavs: r.uavs,
                tasks: r.tasks,
                threads: t,
                work_units: u,
                optimize_ns_per_unit: r.optimize_s / u * 1e9,
                wall_ns_per_unit: r.wall_s / u * 1e9,
                optimize_ratio_to_smallest: (r.optimize_s / u) / b_opt,
                wall_ratio_to_smallest: (r.wall_s / u) / b_wall,
            });
        }
    }
    out
}

fn targets(rows: &[CaseRow], growth: &[GrowthRow]) -> Value {
    let s3 = rows.iter().find(|r| r.case == "s3" && r.threads == 2);
    let s3_target = match s3 {
        Some(r) => json!({
            "target_s": S3_TARGET_S,
            "measured": "optimize_s (fortune_plan::run, Problem precomputed), median",
            "optimize_s": r.optimize_s,
            "wall_s": r.wall_s,
            "precompute_s": r.precompute_s,
            "met": r.optimize_s <= S3_TARGET_S,
            "met_including_precompute": r.wall_s <= S3_TARGET_S,
            "missed_by_factor": (r.optimize_s > S3_TARGET_S).then(|| r.optimize_s / S3_TARGET_S),
        }),
        None => json!({
            "target_s": S3_TARGET_S,
            "met": null,
            "message": "not measured: run with the s3 case and --threads including 2",
        }),
    };
    let opt_max = growth
        .iter()
        .map(|g| g.optimize_ratio_to_smallest)
        .fold(f64::NAN, f64::max);
    let wall_max = growth
        .iter()
        .map(|g| g.wall_ratio_to_smallest)
        .fold(f64::NAN, f64::max);
    let mut sizes: Vec<usize> = growth.iter().map(|g| g.uavs).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let growth_target = if sizes.len() < 2 {
        json!({"met": null, "message": "needs at least two sizes"})
    } else {
        json!({
            "rule": format!(
                "optimize_s / (decoder_calls x tasks x uavs) at every size <= {GROWTH_TOLERANCE} x that of the smallest size"
            ),
            "max_optimize_ratio": opt_max,
            "max_wall_ratio": wall_max,
            "met": opt_max <= GROWTH_TOLERANCE,
            "met_including_precompute": wall_max <= GROWTH_TOLERANCE,
        })
    };
    // Same plan whatever the thread count (results must not depend on it).
    let mut same = true;
    for r in rows {
        for o in rows.iter().filter(|o| o.case == r.case) {
            same &=
                o.fitness.to_bits() == r.fitness.to_bits() && o.decoder_calls == r.decoder_calls;
        }
    }
    let large = rows
        .iter()
        .find(|r| r.case == format!("uavs{LARGE_UAVS}") && r.threads == 2);
    let large_target = match large {
        Some(r) => json!({
            "target_s": LARGE_TARGET_S,
            "measured": "wall_s (Problem::new + fortune_plan::run), median",
            "wall_s": r.wall_s,
            "optimize_s": r.optimize_s,
            "met": r.wall_s <= LARGE_TARGET_S,
        }),
        None => json!({
            "target_s": LARGE_TARGET_S,
            "met": null,
            "message": format!("not measured: run with size {LARGE_UAVS} and --threads including 2"),
        }),
    };
    json!({
        "s3_2_threads_le_1_5_s": s3_target,
        "uavs200_2_threads_le_10_s": large_target,
        "growth_no_worse_than_linear": growth_target,
        "same_result_for_every_thread_count_and_repeat": same && rows.iter().all(|r| r.deterministic),
    })
}

fn print_table(rows: &[CaseRow], growth: &[GrowthRow]) {
    eprintln!();
    eprintln!("default stopping (15 050 decoder calls), medians over repeats");
    eprintln!(
        "{:<8} {:>5} {:>5} {:>8} {:>3} {:>4} {:>10} {:>10} {:>9} {:>7} {:>9} {:>10} {:>9} {:>10} {:>8} {:>8}",
        "case",
        "uavs",
        "tasks",
        "map_km",
        "thr",
        "reps",
        "precomp_s",
        "optimize_s",
        "wall_s",
        "calls",
        "calls/s",
        "calls/s/th",
        "rss_MiB",
        "fitness",
        "cpu_s",
        "others_s"
    );
    for r in rows {
        eprintln!(
            "{:<8} {:>5} {:>5} {:>8.2} {:>3} {:>4} {:>10.3} {:>10.3} {:>9.3} {:>7} {:>9.0} {:>10.0} {:>9.1} {:>10.3} {:>8.2} {:>8.2}",
            r.case,
            r.uavs,
            r.tasks,
            r.side_m / 1000.0,
            r.threads,
            r.repeats,
            r.precompute_s,
            r.optimize_s,
            r.wall_s,
            r.decoder_calls,
            r.calls_per_s,
            r.calls_per_s_per_thread,
            r.peak_rss_mib,
            r.fitness,
            r.cpu_s,
            r.other_cpu_s_max
        );
    }
    eprintln!(
        "cpu_s: CPU time of the run (median; ≈ threads x wall when every thread ran); others_s: largest CPU time other processes (and steal) took during one run of the row (> 0.1 s: contended)"
    );
    eprintln!();
    eprintln!("problem sizes (what Problem::new precomputes; memory peaks per process)");
    eprintln!(
        "{:<8} {:>5} {:>5} {:>9} {:>6} {:>7} {:>11} {:>15} {:>13}",
        "case",
        "pois",
        "bldgs",
        "stops",
        "legs",
        "gens",
        "tables_MiB",
        "rss_before_MiB",
        "peak_rss_MiB"
    );
    let mut seen = Vec::new();
    for r in rows.iter().filter(|r| {
        let new = !seen.contains(&r.case);
        seen.push(r.case.clone());
        new
    }) {
        eprintln!(
            "{:<8} {:>5} {:>5} {:>9} {:>6} {:>7} {:>11.2} {:>15.1} {:>13.1}",
            r.case,
            r.pois,
            r.buildings,
            r.stops,
            r.legs,
            r.generations,
            r.decoder_tables_mib,
            r.rss_before_problem_mib,
            r.peak_rss_mib
        );
    }
    if !growth.is_empty() {
        eprintln!();
        eprintln!("growth check: time / (decoder_calls x tasks x uavs)");
        eprintln!(
            "{:<8} {:>3} {:>14} {:>12} {:>8} {:>12} {:>8}",
            "case", "thr", "units", "opt_ns/unit", "ratio", "wall_ns/unit", "ratio"
        );
        for g in growth {
            eprintln!(
                "{:<8} {:>3} {:>14.3e} {:>12.4} {:>8.3} {:>12.4} {:>8.3}",
                g.case,
                g.threads,
                g.work_units,
                g.optimize_ns_per_unit,
                g.optimize_ratio_to_smallest,
                g.wall_ns_per_unit,
                g.wall_ratio_to_smallest
            );
        }
    }
}

/// The `plan` subcommand: every case × thread count, `repeats` times each.
pub fn run(opts: &PlanOptions) -> Result<Value> {
    // Before any work, so that the load average is the one at the start.
    let machine_info = machine::info();
    let mut cases: Vec<Case> = opts.sizes.iter().map(|&n| Case::Scaled(n)).collect();
    if opts.s3 {
        cases.push(Case::S3);
    }
    let mut rows = Vec::new();
    for &case in &cases {
        let repeats = opts.repeats.unwrap_or_else(|| case.default_repeats());
        for &t in &opts.threads {
            let mut runs = Vec::with_capacity(repeats);
            for k in 0..repeats {
                let r = spawn_case(case, t, opts.seed, opts.method)?;
                eprintln!(
                    "plan {:<8} threads {t} run {}/{repeats}: precompute {:.3} s, optimize {:.3} s, {} calls, peak {:.1} MiB, cpu {:.2} s, others {:.2} cpu-s",
                    r.case,
                    k + 1,
                    r.precompute_s,
                    r.optimize_s,
                    r.decoder_calls,
                    r.peak_rss_mib,
                    r.cpu_s,
                    r.other_cpu_s
                );
                runs.push(r);
            }
            rows.push(aggregate(&runs));
        }
    }
    let growth = growth(&rows, &opts.threads);
    print_table(&rows, &growth);
    let targets = targets(&rows, &growth);
    eprintln!();
    eprintln!("targets: {}", serde_json::to_string_pretty(&targets)?);
    Ok(json!({
        "machine": machine_info,
        "seed": opts.seed,
        "method": opts.method.name(),
        "stopping": Stopping::default(),
        "scaling": {
            "tasks_per_uav": 1.0,
            "km2_per_task": scaled::KM2_PER_TASK,
            "type_i_share_of_tasks": "round(tasks / 3)",
            "generator": "fortune_model::presets::scaled::generate_scaled(uavs, tasks, seed)",
        },
        "plan": rows,
        "growth": growth,
        "load_average_at_end": machine::load_average(),
        "targets": targets,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn case_names_round_trip() {
        for c in [Case::S3, Case::Scaled(20), Case::Scaled(200)] {
            assert_eq!(Case::parse(&c.name()), Ok(c));
        }
        assert!(Case::parse("uavs0").is_err());
        assert!(Case::parse("s4").is_err());
    }

    #[test]
    fn scaled_cases_have_as_many_tasks_as_uavs() {
        let sc = Case::Scaled(20).scenario(3).unwrap();
        assert_eq!((sc.uavs.len(), sc.offline_tasks().len()), (20, 20));
        assert_eq!(
            sc.to_json(),
            Case::Scaled(20).scenario(3).unwrap().to_json()
        );
    }
}
