//! A mission as the product runs it (issue 12): the take-off plan on a
//! forecast — its point windows, or its distribution — and, in closed
//! loop, a re-plan every few slots from the counts seen so far.
//!
//! The count of 5-minute step `k` becomes visible at the end of step `k`
//! (slot boundary `(k + 1)·slots_per_step`), replayed from the scenario's
//! `horizon_counts`; nothing later is ever shown to Module A. Every re-plan
//! runs under a decoder-call budget and draws from its own seed stream, so
//! a closed-loop mission is deterministic.
//!
//! Planning on the distribution: `K` window realisations are sampled from
//! the calibrated forecast; the planning task set is the windows of the
//! steps more likely active than not (`P(active) ≥ 0.5`, under the same
//! gap-merge and minimum-length rule as SPEC §2); the optimizer maximises
//! the expected reward over the realisations.

use crate::UserError;
use fortune_fleet::Replanned;
use fortune_fleet::machine::Mission;
use fortune_fleet::mission::{
    MissionConfig, MissionError, MissionRecord, Replanner, run_closed_loop, run_mission_from,
};
use fortune_fleet::mission::{replan_lands, replan_seed};
pub use fortune_forecast::live::{ModuleA, likely_windows, visible};
use fortune_forecast::live::{
    ModuleAError, replan_draw, replay_counts, samples_rng, slots_per_step,
};
use fortune_forecast::{ForecastError, ForecasterKind, Observed};
use fortune_model::{PoiId, Scenario, Task};
use fortune_plan::opt::{GenStats, Stopping};
use fortune_plan::{Context, Method, PlanOutcome, Problem, ProblemError, Realisations};
use rand_chacha::ChaCha8Rng;

/// Window realisations a mission plans on by default.
pub const DEFAULT_SAMPLES: usize = fortune_forecast::live::DEFAULT_SAMPLES;
/// Missions re-plan at every new count (one 5-minute step) by default,
/// where the scenario carries the mission day's counts: re-planning on the
/// distribution measured best over the uncertainty suite's three presets
/// (README, results/uncertainty); the suite's closed-loop arms use it too.
pub const DEFAULT_REPLAN_EVERY: u32 = 5;

/// The re-plan period of a mission that was not told one: every
/// [`DEFAULT_REPLAN_EVERY`] slots when a planner that sees the forecast
/// (`sees`) can be fed live counts (the scenario has them for replay),
/// else plan once.
pub fn default_replan_every(sc: &Scenario, sees: bool) -> Option<u32> {
    (sees && replay_counts(sc).is_some()).then_some(DEFAULT_REPLAN_EVERY)
}
/// Decoder calls per re-plan: a re-plan runs every 5 minutes of mission
/// time, and lock-step suites run dozens of them per mission.
pub const DEFAULT_REPLAN_BUDGET: u64 = 1500;

/// How a mission uses Module A.
#[derive(Clone, Debug, PartialEq)]
pub struct Uncertainty {
    /// Where Type-II windows come from; `Oracle`: the true windows.
    pub forecast: ForecasterKind,
    /// Window realisations to plan on (`0`: the point forecast's windows).
    pub samples: usize,
    /// Re-plan every this many slots from the counts seen so far (`None`:
    /// plan once at take-off). Ignored for the oracle and for PureOn, which
    /// see the truth as it happens.
    pub replan_every: Option<u32>,
    /// Decoder-call budget of each re-plan.
    pub replan_stop: Stopping,
    /// Slots between a re-plan's due boundary and the one it takes effect
    /// at ([`replan_lands`]): 0 in lock-step (the default), 1 as a
    /// real-time mission flies (`fortune up --realtime`), so that
    /// `fortune mission --replan-lag 1` gives the record a lock-step run of
    /// the services with that lag must reproduce.
    pub replan_lag: u32,
    /// A diagnostic, never the product: the closed loop also sees the
    /// true counts of this many steps after the boundary (look-ahead), to
    /// measure what earlier information would be worth. 0 everywhere but
    /// `fortune experiment --suite uncertainty --peek-steps`.
    pub peek_steps: u32,
    /// What was decided for the user and why (printed by the CLI).
    pub note: Option<String>,
}

impl Uncertainty {
    /// The command line's choice: `forecast` (default: the default model
    /// where the scenario carries histories, else the true windows),
    /// `samples`, and re-planning every `replan_every` slots (default:
    /// [`default_replan_every`], the best configuration the uncertainty
    /// suite measured; `Some(0)`: plan once; asked for on a scenario
    /// without replay counts it is an error).
    pub fn for_mission(
        sc: &Scenario,
        method: Method,
        forecast: Option<ForecasterKind>,
        samples: usize,
        replan_every: Option<u32>,
        replan_stop: Stopping,
    ) -> Result<Self, LoopError> {
        let forecast = forecast.unwrap_or_else(|| ForecasterKind::default_for(sc));
        let sees = method.sees_forecast() && forecast != ForecasterKind::Oracle;
        let mut note = None;
        let replan_every = match replan_every {
            None => default_replan_every(sc, sees),
            Some(0) => None,
            Some(_) if sees && replay_counts(sc).is_none() => {
                return Err(LoopError::NoReplayCounts(sc.name.clone()));
            }
            Some(e) => {
                if !sees {
                    note = Some(format!(
                        "--replan-every {e} has no effect: the planner sees the true windows"
                    ));
                }
                Some(e)
            }
        };
        Ok(Self {
            forecast,
            samples,
            replan_every: replan_every.filter(|_| sees),
            replan_stop,
            replan_lag: 0,
            peek_steps: 0,
            note,
        })
    }

    /// What produced the windows `method` plans on (the reports'
    /// `forecast` field): the forecaster's name, or the truth.
    pub fn source(&self, method: Method) -> String {
        if !method.sees_forecast() {
            "true windows, revealed at activation".into()
        } else {
            self.forecast.name().into()
        }
    }

    /// How `method` uses the forecast, for reports.
    pub fn describe(&self, method: Method) -> String {
        if !method.sees_forecast() {
            return "true windows, revealed at activation".into();
        }
        if self.forecast == ForecasterKind::Oracle {
            return "true windows".into();
        }
        let how = if self.samples > 0 {
            format!("{} sampled windows", self.samples)
        } else {
            "point windows".into()
        };
        match self.replan_every {
            Some(e) => format!("{} ({how}), re-planned every {e} slots", self.forecast),
            None => format!("{} ({how}), planned once", self.forecast),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error(
        "--replan-every needs the mission day's counts for replay (observations.horizon_counts \
         on every Type-II PoI); {0} has none (use --replan-every 0, or a city/basel scenario)"
    )]
    NoReplayCounts(String),
    #[error(
        "--forecast {0} needs observation histories on every Type-II PoI; this scenario has none \
         (use --forecast oracle, or a city/basel scenario)"
    )]
    NoHistories(ForecasterKind),
    #[error("--replan-every must be at least 1 slot (0 turns re-planning off)")]
    ZeroEvery,
    #[error("{0}")]
    ModuleA(ModuleAError),
    #[error("{0}")]
    Problem(ProblemError),
    #[error("mission failed: {0}")]
    Mission(MissionError),
}

// By hand, not `#[from]`: the messages include their causes, which are
// therefore not also sources (see the crate docs).
impl From<ForecastError> for LoopError {
    fn from(e: ForecastError) -> Self {
        Self::ModuleA(ModuleAError::Forecast(e))
    }
}

impl From<ModuleAError> for LoopError {
    fn from(e: ModuleAError) -> Self {
        Self::ModuleA(e)
    }
}

impl From<ProblemError> for LoopError {
    fn from(e: ProblemError) -> Self {
        Self::Problem(e)
    }
}

impl From<MissionError> for LoopError {
    fn from(e: MissionError) -> Self {
        Self::Mission(e)
    }
}

impl UserError for LoopError {
    fn is_bad_input(&self) -> bool {
        !matches!(self, Self::Mission(_))
    }
}

/// What the planner plans on: the tasks, and the realisations to take the
/// expected reward over (none: on the tasks' windows as they are).
pub type PlanInput = (Vec<Task>, Option<Realisations>);

/// The planning tasks and, when `samples > 0`, the realisations to plan
/// on, from the counts in `obs`; `None` for the oracle.
fn plan_input(
    sc: &Scenario,
    module_a: &ModuleA,
    obs: &Observed,
    samples: usize,
    rng: &mut ChaCha8Rng,
) -> Result<Option<PlanInput>, LoopError> {
    Ok(module_a
        .forecast(sc, obs, samples, rng)?
        .map(|f| fortune_plan::plan_input(sc, &f.planning, f.realisations.as_deref())))
}

/// The closed loop's re-planner.
struct Loop<'a> {
    sc: &'a Scenario,
    base: &'a Problem,
    module_a: &'a ModuleA,
    truth: Vec<(PoiId, Vec<f64>)>,
    every: u32,
    lag: u32,
    /// [`Uncertainty::peek_steps`].
    peek: u32,
    samples: usize,
    method: Method,
    seed: u64,
    stop: Stopping,
}

impl Replanner for Loop<'_> {
    fn replan(&mut self, m: &Mission<'_>) -> Result<Option<Replanned>, MissionError> {
        let now = m.slot();
        if !replan_lands(self.sc, self.every, self.lag, now) {
            return Ok(None);
        }
        // What was known at the due boundary: its counts, its draws, its
        // seed; made from the fleet as it is now.
        let b = now - self.lag;
        let sps = slots_per_step(self.sc);
        let obs = visible(
            &self.truth,
            sps,
            b.saturating_add(self.peek.saturating_mul(sps)),
        );
        let mut rng = samples_rng(self.seed, replan_draw(self.sc, b));
        let input =
            plan_input(self.sc, self.module_a, &obs, self.samples, &mut rng).map_err(|e| {
                MissionError::ReplanInput {
                    slot: now,
                    msg: e.to_string(),
                }
            })?;
        let Some((tasks, real)) = input else {
            return Ok(None);
        };
        let seed = replan_seed(self.seed, b);
        let (r, _) = m.replan(
            self.base,
            tasks,
            real.as_ref(),
            self.method,
            seed,
            &self.stop,
        )?;
        Ok(Some(r))
    }
}

/// The take-off planning tasks of `method` and, when it plans on sampled
/// windows, the realisations (drawn from the `Samples` stream of `seed`):
/// the forecast from the counts before the horizon and those in `seen`,
/// or the true windows for the oracle and for PureOn.
pub fn take_off(
    sc: &Scenario,
    method: Method,
    seed: u64,
    u: &Uncertainty,
    module_a: &ModuleA,
    seen: &Observed,
) -> Result<PlanInput, LoopError> {
    let sees = method.sees_forecast() && u.forecast != ForecasterKind::Oracle;
    if !sees {
        return Ok((fortune_plan::planning_tasks(sc, method, None), None));
    }
    if !fortune_forecast::choice::has_histories(sc) {
        return Err(LoopError::NoHistories(u.forecast));
    }
    let mut rng = samples_rng(seed, None);
    Ok(plan_input(sc, module_a, seen, u.samples, &mut rng)?
        .unwrap_or_else(|| (fortune_plan::planning_tasks(sc, method, None), None)))
}

/// A whole mission: the take-off plan as `u` says, then (closed loop)
/// re-plans, Type-III alerts decided slot by slot; scored on the truth.
/// `cfg.seed` seeds the take-off optimizer (as `fortune plan --seed`); the
/// sampler and each re-plan draw from streams derived from it.
pub fn run_mission(
    sc: &Scenario,
    cfg: &MissionConfig,
    u: &Uncertainty,
    module_a: &ModuleA,
    on_generation: &mut dyn FnMut(&GenStats),
) -> Result<MissionRecord, LoopError> {
    let sees = cfg.offline.sees_forecast() && u.forecast != ForecasterKind::Oracle;
    let closed = match u.replan_every {
        Some(0) => return Err(LoopError::ZeroEvery),
        Some(e) if sees => Some(e),
        _ => None,
    };
    let truth = match closed {
        Some(_) => {
            Some(replay_counts(sc).ok_or_else(|| LoopError::NoReplayCounts(sc.name.clone()))?)
        }
        None => None,
    };
    // The closed loop plans at take-off (slot t0) on the counts seen by
    // then; planned once, as the paper does, on those before the horizon.
    let seen = match &truth {
        Some(t) => visible(t, slots_per_step(sc), sc.params.t0),
        None => Observed::none(),
    };
    let (tasks, real) = take_off(sc, cfg.offline, cfg.seed, u, module_a, &seen)?;
    let base = Problem::for_replanning(sc, tasks)?;
    let ctx = Context {
        realisations: real.as_ref(),
        ..Context::default()
    };
    let off: PlanOutcome =
        fortune_plan::run_in(&base, cfg.offline, cfg.seed, &cfg.stop, ctx, on_generation);
    let rec = match (closed, truth) {
        (Some(every), Some(truth)) => {
            let mut lp = Loop {
                sc,
                base: &base,
                module_a,
                truth,
                every,
                lag: u.replan_lag,
                peek: u.peek_steps,
                samples: u.samples,
                method: cfg.offline,
                seed: cfg.seed,
                stop: u.replan_stop.clone(),
            };
            run_closed_loop(sc, &base, &off, cfg, &mut lp)?
        }
        _ => run_mission_from(sc, &base, &off, cfg)?,
    };
    Ok(rec)
}
