//! # fortune-plan
//!
//! Module B of FORTUNE: the hierarchical heuristic decoder (priority vector
//! → executable plan), ES²A and the offline baselines on the same decoder
//! and the same budget of decoder calls.
//!
//! ```text
//! Scenario + tasks ──Problem::new──▶ Problem (precomputed legs)
//!        priority ──Decoder::decode──▶ Decoded (fitness = R_net) ──route::build_plan──▶ Plan
//! Optimizer (es2a | ssa | ga | pso) searches priorities; disg and pureon
//! decode once with a fixed task order.
//! ```
//!
//! [`Method`] is the registry of the offline methods: its optimizer, its
//! decoder configuration and which windows it plans on.
//!
//! Modules depend in one direction: `leg` ← `problem` ← `decoder` ← `route`
//! (a route is built from a decoded schedule; the decoder knows nothing of
//! routes), and `opt` knows nothing of planning at all.

pub mod decoder;
pub mod expected;
pub mod leg;
pub mod opt;
pub mod problem;
pub mod replan;
pub mod route;
pub mod search;

use decoder::{
    Choice, Collection, Decoded, Decoder, DecoderConfig, Depart, Order, Rank, Scratch, Start,
};
pub use expected::{ExpectedFitness, Realisations};
use fortune_model::plan::Plan;
use fortune_model::{PoiId, Scenario, Task};
use opt::{Es2a, Fitness, Ga, GenStats, Optimizer, Pso, Ssa, Stopping};
pub use problem::{Problem, ProblemError};
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::fmt;
use std::str::FromStr;
use std::time::{Duration, Instant};

/// The offline methods (SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The product's planner ([`search::Fortune`]).
    Fortune,
    Es2a,
    Ssa,
    Ga,
    Pso,
    Disg,
    Pureon,
}

impl Method {
    pub const ALL: [Method; 7] = [
        Method::Fortune,
        Method::Es2a,
        Method::Ssa,
        Method::Ga,
        Method::Pso,
        Method::Disg,
        Method::Pureon,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Method::Fortune => "fortune",
            Method::Es2a => "es2a",
            Method::Ssa => "ssa",
            Method::Ga => "ga",
            Method::Pso => "pso",
            Method::Disg => "disg",
            Method::Pureon => "pureon",
        }
    }

    /// The default offline method of every command and service.
    pub const DEFAULT: Method = Method::Fortune;

    /// Population methods search priorities under the shared call budget.
    pub fn is_population(self) -> bool {
        matches!(self, Method::Es2a | Method::Ssa | Method::Ga | Method::Pso)
    }

    /// Methods that search (population methods and `fortune`) spend the
    /// call budget; the others decode once.
    pub fn searches(self) -> bool {
        self.is_population() || self == Method::Fortune
    }

    /// The optimizer of a population method with its default parameters
    /// and its generation horizon `G_max` fitted to `stop`; `None` for the
    /// fixed-order methods, which decode once.
    pub fn optimizer(self, stop: &Stopping) -> Option<Box<dyn Optimizer + Send + Sync>> {
        match self {
            Method::Es2a => {
                let mut es2a = Es2a::default();
                es2a.g_max = horizon(stop, es2a.population);
                Some(Box::new(es2a))
            }
            Method::Ssa => {
                let mut ssa = Ssa::default();
                ssa.iter_max = horizon(stop, ssa.population);
                Some(Box::new(ssa))
            }
            Method::Ga => Some(Box::new(Ga::default())),
            Method::Pso => Some(Box::new(Pso::default())),
            Method::Fortune | Method::Disg | Method::Pureon => None,
        }
    }

    /// Does the method plan on forecast windows when a forecast is given?
    /// PureOn-DistG does not: it knows nothing in advance and only reacts to
    /// the real activations, so it plans on the true windows.
    pub fn sees_forecast(self) -> bool {
        !matches!(self, Method::Pureon)
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
                format!(
                    "unknown method '{s}' (expected one of {})",
                    names.join(", ")
                )
            })
    }
}

/// One PoI's windows (inclusive slots).
pub type PoiWindows = (PoiId, Vec<[u32; 2]>);

/// The Type-II windows of a forecast, per PoI (as
/// [`Scenario::tasks_with_windows`] takes them).
pub type Windows = [PoiWindows];

/// What a forecast gives the planner, as the planner takes it: the tasks
/// of the `planning` windows and, when the forecast was sampled, the
/// realisations of the expected reward.
pub fn plan_input(
    sc: &Scenario,
    planning: &Windows,
    realisations: Option<&[Vec<PoiWindows>]>,
) -> (Vec<Task>, Option<Realisations>) {
    (
        sc.tasks_with_windows(planning),
        realisations.map(|r| Realisations::new(sc, r)),
    )
}

/// The tasks `method` plans on: the forecast windows when a forecast is
/// given and the method sees forecasts ([`Method::sees_forecast`]), else the
/// scenario's true windows.
pub fn planning_tasks(sc: &Scenario, method: Method, forecast: Option<&Windows>) -> Vec<Task> {
    match forecast {
        Some(windows) if method.sees_forecast() => sc.tasks_with_windows(windows),
        _ => sc.offline_tasks(),
    }
}

/// `G_max`, over which ES²A's discoverer shrink and SSA's producer step are
/// scheduled, for a run under `stop`: the generations the run will last,
/// `(budget − N)/N` under a call budget, fewer if a generation limit is
/// lower. The default budget of 15 050 calls gives the paper's 300.
fn horizon(stop: &Stopping, population: usize) -> u32 {
    stop.generations_for(population).max(1)
}

/// The decoder as an optimizer's fitness: `R_net` of the decoded plan.
pub struct DecoderFitness<'a> {
    pub decoder: Decoder<'a>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

impl Fitness for DecoderFitness<'_> {
    fn dim(&self) -> usize {
        self.decoder.problem.tasks.len()
    }
    fn fitness(&self, x: &[f64]) -> f64 {
        SCRATCH.with(|s| self.decoder.fitness(x, &mut s.borrow_mut()))
    }
}

/// Result of one planning run.
#[derive(Clone, Debug)]
pub struct PlanOutcome {
    pub method: Method,
    /// The plan decoded (empty for a re-plan from a [`Context::start`]).
    pub plan: Plan,
    pub decoded: Decoded,
    /// Fitness of the returned plan (the decoder's `R_net` on the planning
    /// windows).
    pub fitness: f64,
    /// Decoder work in full decodes ([`opt::RunResult::calls`]).
    pub decoder_calls: u64,
    /// Plans evaluated: the decoder calls of a population method; for
    /// `fortune` also every move evaluated incrementally.
    pub plans_evaluated: u64,
    pub generations: u32,
    pub trace: Vec<GenStats>,
    pub runtime: Duration,
    /// Best priority vector (empty for the fixed-order methods).
    pub priority: Vec<f64>,
    /// Expected `R_net` of the returned plan over the realisations, when
    /// it was planned on them ([`Context::realisations`]).
    pub expected: Option<f64>,
    /// Credit evaluations on realisations, apart from the decoder calls:
    /// K per plan scored on them (a population method's decoder calls; a
    /// `fortune` move whose decode rejoins the current plan needs none).
    pub evaluations: u64,
}

/// What a planning run starts from and what it maximises; the default is
/// a take-off plan on the planning windows as given.
#[derive(Clone, Copy, Debug, Default)]
pub struct Context<'a> {
    /// A re-plan's start ([`replan::start`]); `None`: take-off.
    pub start: Option<&'a Start>,
    /// Maximise the expected `R_net` over these window realisations
    /// instead of `R_net` on the planning windows.
    pub realisations: Option<&'a Realisations>,
    /// Type-II collections a re-plan keeps, credited with the new ones.
    pub fixed: &'a [Collection],
    /// A priority vector to start from (`fortune` only; e.g. a previous
    /// plan's), used if it has at least one weight per task.
    pub warm: Option<&'a [f64]>,
}

/// The decoder configuration of a method.
pub fn decoder_config(method: Method) -> DecoderConfig {
    match method {
        Method::Disg => DecoderConfig {
            order: Order::Activation,
            rank: Rank::Distance,
            depart: Depart::Planned,
            choice: Choice::First,
        },
        Method::Pureon => DecoderConfig {
            order: Order::Activation,
            rank: Rank::Distance,
            depart: Depart::OnActivation,
            choice: Choice::First,
        },
        _ => DecoderConfig::ES2A,
    }
}

/// Plan with `method` from `seed` under `stop` (population methods only).
/// Runs fitness evaluations on the current rayon pool.
pub fn run(
    problem: &Problem,
    method: Method,
    seed: u64,
    stop: &Stopping,
    on_generation: &mut dyn FnMut(&GenStats),
) -> PlanOutcome {
    run_in(
        problem,
        method,
        seed,
        stop,
        Context::default(),
        on_generation,
    )
}

/// [`run`] in a [`Context`]: from a re-plan's start, and/or on the expected
/// reward over window realisations.
pub fn run_in(
    problem: &Problem,
    method: Method,
    seed: u64,
    stop: &Stopping,
    ctx: Context<'_>,
    on_generation: &mut dyn FnMut(&GenStats),
) -> PlanOutcome {
    let start = Instant::now();
    let config = decoder_config(method);
    let decoder = match ctx.start {
        Some(st) => Decoder::from_start(problem, config, st),
        None => Decoder::new(problem, config),
    };
    let mut scratch = Scratch::default();
    let expected = ctx
        .realisations
        .map(|r| ExpectedFitness::new(decoder, r, ctx.fixed));
    let searched = if method == Method::Fortune {
        let obj = match &expected {
            Some(f) => search::Objective::Expected(f),
            None => search::Objective::Plain(decoder),
        };
        (!problem.tasks.is_empty())
            .then(|| search::Fortune::default().run(&obj, stop, seed, ctx.warm, on_generation))
    } else {
        method
            .optimizer(stop)
            .filter(|_| !problem.tasks.is_empty())
            .map(|opt| match &expected {
                Some(f) => opt.run(f, stop, seed, on_generation),
                None => opt.run(&DecoderFitness { decoder }, stop, seed, on_generation),
            })
    };
    let (priority, calls, plans_evaluated, generations, trace) = match searched {
        Some(r) => (r.best, r.calls, r.evaluated, r.generations, r.trace),
        // Fixed order: one decode (the task order does not depend on it).
        None => (Vec::new(), 1, 1, 0, Vec::new()),
    };
    let decoded = decoder.decode(&priority, &mut scratch);
    // A re-plan's decoded visits continue kept routes; only the caller can
    // join them into flyable routes (`replan::merge`).
    let plan = match ctx.start {
        None => route::build_plan(problem, &decoded, method.name(), Some(seed)),
        Some(_) => Plan::new(&problem.scenario, method.name(), Some(seed)),
    };
    let (expected, evaluations) = match &expected {
        Some(f) => {
            let evaluations = f.evaluations();
            let mut slots = Vec::new();
            (
                Some(f.expected(&priority, &mut scratch, &mut slots)),
                evaluations,
            )
        }
        None => (None, 0),
    };
    PlanOutcome {
        method,
        fitness: decoded.fitness,
        plan,
        decoded,
        decoder_calls: calls,
        plans_evaluated,
        generations,
        trace,
        runtime: start.elapsed(),
        priority,
        expected,
        evaluations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opt::testkit;

    /// The registry builds each population method's own algorithm with its
    /// documented defaults: under the default stopping rule its optimizer
    /// runs exactly like the algorithm's `Default` configuration, and only
    /// the population methods have one.
    #[test]
    fn each_method_constructs_its_own_optimizer() {
        let f = testkit::Rastrigin::new(6);
        let stop = Stopping::default();
        for method in Method::ALL {
            let Some(opt) = method.optimizer(&stop) else {
                assert!(!method.is_population(), "{method} has no optimizer");
                continue;
            };
            assert!(method.is_population(), "{method} should decode once");
            let own: Box<dyn Optimizer> = match method {
                Method::Es2a => Box::new(Es2a::default()),
                Method::Ssa => Box::new(Ssa::default()),
                Method::Ga => Box::new(Ga::default()),
                Method::Pso => Box::new(Pso::default()),
                Method::Fortune | Method::Disg | Method::Pureon => unreachable!("no optimizer"),
            };
            let got = testkit::run(opt.as_ref(), &f, &stop, 3);
            let want = testkit::run(own.as_ref(), &f, &stop, 3);
            assert_eq!(got.method, method.name());
            assert_eq!(got.best, want.best, "{method}");
            assert_eq!(got.trace, want.trace, "{method}");
        }
    }

    /// Under a call budget, G_max of ES²A and SSA is the generations the
    /// budget affords, `(budget − N)/N`, whatever the generation limit says
    /// when it does not bind.
    #[test]
    fn g_max_follows_the_budget() {
        let f = testkit::Rastrigin::new(6);
        let stop = Stopping::with_limits(Some(3000), None).unwrap();
        let es2a = Es2a {
            g_max: 59,
            ..Es2a::default()
        };
        let ssa = Ssa {
            iter_max: 59,
            ..Ssa::default()
        };
        for (method, own) in [
            (Method::Es2a, &es2a as &dyn Optimizer),
            (Method::Ssa, &ssa as &dyn Optimizer),
        ] {
            let opt = method.optimizer(&stop).unwrap();
            let got = testkit::run(opt.as_ref(), &f, &stop, 4);
            let want = testkit::run(own, &f, &stop, 4);
            assert_eq!(got.generations, 59, "{method}");
            assert_eq!(got.trace, want.trace, "{method}");
        }
    }
}
