//! The `uncertainty` suite (issue 12): does forecasting pay off? Whole
//! missions (Type-III alerts decided by Module C) on `basel`, `basel-dense`
//! and `city`, everything scored on the truth, in six arms:
//!
//! * `oracle`: the true windows known at take-off, planned once;
//! * `point`: planned once on the point forecast's windows (the paper);
//! * `dist`: planned once on the expected reward over sampled windows;
//! * `closed-point`, `closed-dist`: the same, re-planned every few slots
//!   from the counts seen so far;
//! * `pureon`: PureOn-DistG, no forecast; it learns a window (and its end)
//!   when the window opens, which favours it.
//!
//! Every arm uses the same planner and take-off budget; each re-plan has a
//! budget of its own (decoder calls), stated with the results.

use crate::closed_loop::{ModuleA, Uncertainty, run_mission};
use crate::experiment::{ExperimentError, mean_std};
use crate::figures::{self, BarChart};
use crate::inputs::{generate, write_text};
use crate::seed::{Stream, derive_seed};
use fortune_adjust::{AdjusterConfig, OnlineMethod};
use fortune_fleet::mission::{MissionConfig, MissionRecord};
use fortune_forecast::ForecasterKind;
use fortune_model::presets::Preset;
use fortune_plan::Method;
use fortune_plan::opt::Stopping;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

/// The arms of the suite (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Arm {
    Oracle,
    Point,
    Dist,
    ClosedPoint,
    ClosedDist,
    Pureon,
}

impl Arm {
    pub const ALL: [Arm; 6] = [
        Arm::Oracle,
        Arm::Point,
        Arm::Dist,
        Arm::ClosedPoint,
        Arm::ClosedDist,
        Arm::Pureon,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Arm::Oracle => "oracle",
            Arm::Point => "point",
            Arm::Dist => "dist",
            Arm::ClosedPoint => "closed-point",
            Arm::ClosedDist => "closed-dist",
            Arm::Pureon => "pureon",
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Arm::Oracle => "true windows at take-off, planned once",
            Arm::Point => "point forecast, planned once",
            Arm::Dist => "expected reward over sampled windows, planned once",
            Arm::ClosedPoint => "point forecast, re-planned from live counts",
            Arm::ClosedDist => "sampled windows, re-planned from live counts",
            Arm::Pureon => "PureOn-DistG: no forecast, reacts to real activations",
        }
    }
}

/// What the suite runs.
#[derive(Clone, Debug)]
pub struct UncertaintyConfig {
    pub seeds: u64,
    /// Default: basel, basel-dense, city.
    pub presets: Option<Vec<Preset>>,
    /// The planner of every arm but PureOn.
    pub planner: Method,
    /// The forecaster of the forecast arms.
    pub forecast: ForecasterKind,
    pub models: Option<PathBuf>,
    /// Window realisations of the `dist` arms.
    pub samples: usize,
    pub replan_every: u32,
    /// A diagnostic: the closed-loop arms also see this many steps of
    /// true counts ahead ([`crate::closed_loop::Uncertainty::peek_steps`]).
    pub peek_steps: u32,
    /// Take-off budget (all arms) and per-re-plan budget.
    pub stop: Stopping,
    pub replan_stop: Stopping,
    pub observations: Option<PathBuf>,
    pub out: PathBuf,
    pub command_line: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct UncertaintyRow {
    pub preset: String,
    pub seed: u64,
    pub arm: Arm,
    pub prc_nr: f64,
    /// Type-I/II tasks completed by the realised mission / all.
    pub tcr: f64,
    /// OffTCR of the take-off plan.
    pub off_tcr: f64,
    pub violations: usize,
    pub accepted: usize,
    pub alerts: usize,
    pub replans: usize,
    pub replan_calls: u64,
    pub replan_evaluations: u64,
    pub plan_s: f64,
    /// Mean wall-clock seconds per re-plan (forecast and planning).
    pub replan_s: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct UncertaintySummary {
    pub preset: String,
    pub arm: Arm,
    pub prc_nr_mean: f64,
    pub prc_nr_std: f64,
    pub tcr_mean: f64,
    /// Mean PrcNR / mean PrcNR of the oracle and of PureOn, same preset.
    pub of_oracle: f64,
    pub of_pureon: f64,
    pub violations: usize,
    pub plan_s_mean: f64,
    pub replan_s_mean: f64,
    pub replans_mean: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct UncertaintyReport {
    pub suite: &'static str,
    pub out: String,
    pub runs: usize,
    pub wall_s: f64,
    /// Non-zero: a diagnostic run with look-ahead (see `peek_steps`).
    pub peek_steps: u32,
    pub summary: Vec<UncertaintySummary>,
}

fn row(preset: Preset, seed: u64, arm: Arm, rec: &MissionRecord) -> UncertaintyRow {
    let m = &rec.metrics;
    let t = &rec.timings;
    UncertaintyRow {
        preset: preset.to_string(),
        seed,
        arm,
        prc_nr: m.prc_nr,
        tcr: if m.tasks_type_i_ii > 0 {
            m.completed_type_i_ii as f64 / m.tasks_type_i_ii as f64
        } else {
            f64::NAN
        },
        off_tcr: m.off_tcr.unwrap_or(f64::NAN),
        violations: m.violations,
        accepted: m.accepted,
        alerts: m.alerts,
        replans: rec.replans.len(),
        replan_calls: rec.replans.iter().map(|r| r.decoder_calls).sum(),
        replan_evaluations: rec.replans.iter().map(|r| r.evaluations).sum(),
        plan_s: t.offline_plan_s,
        replan_s: if t.replans_s.is_empty() {
            0.0
        } else {
            t.replans_s.iter().sum::<f64>() / t.replans_s.len() as f64
        },
    }
}

/// Run the suite; writes results.csv, results.md and the figure into
/// `a.out`. `progress` hears one line per mission.
pub fn run_uncertainty(
    a: &UncertaintyConfig,
    pool: &rayon::ThreadPool,
    progress: &mut dyn FnMut(&str),
) -> Result<UncertaintyReport, ExperimentError> {
    if a.seeds == 0 {
        return Err(ExperimentError::NoSeeds);
    }
    let presets = a
        .presets
        .clone()
        .unwrap_or_else(|| vec![Preset::Basel, Preset::BaselDense, Preset::City]);
    if presets.is_empty() {
        return Err(ExperimentError::NoPresets);
    }
    let module_a = ModuleA::load(a.forecast, a.models.as_deref())
        .map_err(|e| ExperimentError::Loop(e.into()))?;
    let oracle =
        ModuleA::load(ForecasterKind::Oracle, None).map_err(|e| ExperimentError::Loop(e.into()))?;
    let started = Instant::now();
    let total = presets.len() as u64 * a.seeds * Arm::ALL.len() as u64;
    let mut done = 0;
    let mut rows = Vec::new();
    for &preset in &presets {
        for seed in 0..a.seeds {
            let sc = generate(preset, seed, a.observations.as_deref())?;
            for arm in Arm::ALL {
                let cfg = MissionConfig {
                    offline: if arm == Arm::Pureon {
                        Method::Pureon
                    } else {
                        a.planner
                    },
                    online: OnlineMethod::Greedy,
                    seed: derive_seed(seed, Stream::Optimizer),
                    stop: a.stop.clone(),
                    adjuster: AdjusterConfig::default(),
                };
                let u = Uncertainty {
                    forecast: if arm == Arm::Oracle {
                        ForecasterKind::Oracle
                    } else {
                        a.forecast
                    },
                    samples: match arm {
                        Arm::Dist | Arm::ClosedDist => a.samples,
                        _ => 0,
                    },
                    replan_every: matches!(arm, Arm::ClosedPoint | Arm::ClosedDist)
                        .then_some(a.replan_every),
                    replan_stop: a.replan_stop.clone(),
                    replan_lag: 0,
                    peek_steps: a.peek_steps,
                    note: None,
                };
                let ma = if arm == Arm::Oracle {
                    &oracle
                } else {
                    &module_a
                };
                let rec = pool
                    .install(|| run_mission(&sc, &cfg, &u, ma, &mut |_| {}))
                    .map_err(ExperimentError::Loop)?;
                let r = row(preset, seed, arm, &rec);
                done += 1;
                progress(&format!(
                    "[{done}/{total}] {preset} seed {seed} {}: PrcNR {:.3} TCR {:.3} violations {} re-plans {} ({:.2} s plan, {:.3} s per re-plan)",
                    arm.name(),
                    r.prc_nr,
                    r.tcr,
                    r.violations,
                    r.replans,
                    r.plan_s,
                    r.replan_s
                ));
                rows.push(r);
            }
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let summary = summarise(&presets, &rows);
    write_outputs(a, pool.current_num_threads(), wall_s, &rows, &summary)?;
    Ok(UncertaintyReport {
        suite: "uncertainty",
        out: a.out.display().to_string(),
        peek_steps: a.peek_steps,
        runs: rows.len(),
        wall_s,
        summary,
    })
}

fn summarise(presets: &[Preset], rows: &[UncertaintyRow]) -> Vec<UncertaintySummary> {
    let mut out = Vec::new();
    for p in presets {
        let name = p.to_string();
        let mean_of = |arm: Arm| {
            let xs: Vec<f64> = rows
                .iter()
                .filter(|r| r.preset == name && r.arm == arm)
                .map(|r| r.prc_nr)
                .collect();
            mean_std(&xs).0
        };
        let (o, po) = (mean_of(Arm::Oracle), mean_of(Arm::Pureon));
        for arm in Arm::ALL {
            let sel: Vec<&UncertaintyRow> = rows
                .iter()
                .filter(|r| r.preset == name && r.arm == arm)
                .collect();
            let col =
                |f: fn(&UncertaintyRow) -> f64| -> Vec<f64> { sel.iter().map(|r| f(r)).collect() };
            let (m, s) = mean_std(&col(|r| r.prc_nr));
            out.push(UncertaintySummary {
                preset: name.clone(),
                arm,
                prc_nr_mean: m,
                prc_nr_std: s,
                tcr_mean: mean_std(&col(|r| r.tcr)).0,
                of_oracle: m / o,
                of_pureon: m / po,
                violations: sel.iter().map(|r| r.violations).sum(),
                plan_s_mean: mean_std(&col(|r| r.plan_s)).0,
                replan_s_mean: mean_std(&col(|r| r.replan_s)).0,
                replans_mean: mean_std(&col(|r| r.replans as f64)).0,
            });
        }
    }
    out
}

fn write_outputs(
    a: &UncertaintyConfig,
    threads: usize,
    wall_s: f64,
    rows: &[UncertaintyRow],
    summary: &[UncertaintySummary],
) -> Result<(), ExperimentError> {
    let mut csv = String::from(
        "preset,seed,arm,prc_nr,tcr,off_tcr,violations,accepted,alerts,replans,replan_calls,replan_evaluations,plan_s,replan_s\n",
    );
    for r in rows {
        let _ = writeln!(
            csv,
            "{},{},{},{:.6},{:.6},{:.6},{},{},{},{},{},{},{:.4},{:.5}",
            r.preset,
            r.seed,
            r.arm.name(),
            r.prc_nr,
            r.tcr,
            r.off_tcr,
            r.violations,
            r.accepted,
            r.alerts,
            r.replans,
            r.replan_calls,
            r.replan_evaluations,
            r.plan_s,
            r.replan_s
        );
    }
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Uncertainty suite\n\n`{}`\n\nSeeds 0–{} per preset; planner `{}` with {} decoder calls at take-off; \
         forecaster `{}`; `dist` arms plan on the expected reward over {} sampled window realisations; \
         closed-loop arms re-plan every {} slots from the counts seen so far, {} decoder calls per re-plan; \
         online method greedy (Module C). Every mission scored on the truth. Mean ± std over seeds.{}\n",
        a.command_line,
        a.seeds - 1,
        a.planner,
        a.stop.max_calls,
        a.forecast,
        a.samples,
        a.replan_every,
        a.replan_stop.max_calls,
        if a.peek_steps > 0 {
            format!(
                "\n\n**Diagnostic run, not the product:** the closed-loop arms also see the true counts of the {} steps after each boundary (look-ahead).",
                a.peek_steps
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        md,
        "| preset | arm | PrcNR | of oracle | of PureOn | TCR | violations | plan s | re-plans | s per re-plan |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for s in summary {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} ± {:.2} | {:.1} % | {:.1} % | {:.3} | {} | {:.2} | {:.0} | {:.3} |",
            s.preset,
            s.arm.name(),
            s.prc_nr_mean,
            s.prc_nr_std,
            100.0 * s.of_oracle,
            100.0 * s.of_pureon,
            s.tcr_mean,
            s.violations,
            s.plan_s_mean,
            s.replans_mean,
            s.replan_s_mean
        );
    }
    let _ = writeln!(md, "\nArms:\n");
    for arm in Arm::ALL {
        let _ = writeln!(md, "- `{}`: {}", arm.name(), arm.describe());
    }
    let _ = writeln!(
        md,
        "\nThreads: {threads}; wall time of the whole suite: {wall_s:.1} s."
    );
    write_text(&a.out.join("results.csv"), &csv, "results")?;
    write_text(&a.out.join("results.md"), &md, "results")?;
    let mut groups: Vec<String> = Vec::new();
    for s in summary {
        if !groups.contains(&s.preset) {
            groups.push(s.preset.clone());
        }
    }
    let pick = |arm: Arm, f: fn(&UncertaintySummary) -> f64| -> Vec<f64> {
        groups
            .iter()
            .map(|g| {
                summary
                    .iter()
                    .find(|s| &s.preset == g && s.arm == arm)
                    .map_or(f64::NAN, f)
            })
            .collect()
    };
    let chart = BarChart {
        title: "Does forecasting pay off? PrcNR of whole missions".into(),
        x_desc: "preset".into(),
        y_desc: "PrcNR (realised R_net)".into(),
        groups: groups.clone(),
        series: Arm::ALL.iter().map(|a| a.name().to_string()).collect(),
        mean: Arm::ALL
            .iter()
            .map(|&arm| pick(arm, |s| s.prc_nr_mean))
            .collect(),
        std: Arm::ALL
            .iter()
            .map(|&arm| pick(arm, |s| s.prc_nr_std))
            .collect(),
        rate: false,
        legend_heading: "arm".into(),
        note: format!(
            "mean over seeds 0–{}; error bars ±1 std; planner {}, forecaster {}",
            a.seeds - 1,
            a.planner,
            a.forecast
        ),
    };
    figures::bar_chart(&a.out, "uncertainty", &chart)?;
    Ok(())
}
