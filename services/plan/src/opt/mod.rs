//! Population optimizers over priority vectors in `[0, 1]^D`, one per file
//! behind [`Optimizer`]. They know nothing about UAVs: they maximise a
//! [`Fitness`] (for planning, the decoder's `R_net`), under an explicit
//! [`Stopping`] rule, and return a [`RunResult`] with the best vector, the
//! per-generation trace, the number of fitness calls and the runtime.
//!
//! Algorithm parameters (population size, step sizes, the generation
//! horizon ES²A and SSA schedule their steps over) live in each optimizer's
//! struct; [`Stopping`] only says when to stop. Changing when a run stops
//! does not change the algorithm it runs.
//!
//! Determinism: every random draw comes from RNGs derived from the run's
//! seed; fitness is evaluated in parallel with rayon but is a pure function,
//! so results are identical for any thread count.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

pub mod es2a;
pub mod ga;
pub mod levy;
pub mod pso;
pub mod ssa;
#[cfg(test)]
pub(crate) mod testkit;
mod util;

pub use es2a::Es2a;
pub use ga::Ga;
pub use pso::Pso;
pub use ssa::Ssa;

/// What is being maximised. Must be pure (same input ⇒ same output) and
/// thread-safe.
pub trait Fitness: Sync {
    /// Dimension `D` of the search space.
    fn dim(&self) -> usize;
    /// Fitness of a point in `[0, 1]^D`; higher is better.
    fn fitness(&self, x: &[f64]) -> f64;
}

/// When to stop; whichever limit is reached first. Only stopping criteria:
/// what the algorithm does on the way is up to its own parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stopping {
    /// Largest number of fitness calls (the shared budget of all methods).
    pub max_calls: u64,
    /// Largest number of generations after the initial population
    /// (`u32::MAX`: no limit).
    pub max_generations: u32,
    /// Wall-clock limit. Breaks determinism when it triggers, so off by default.
    pub max_wall: Option<Duration>,
}

impl Stopping {
    /// The default rule with an optional call budget and generation limit,
    /// as the command line and the planning service take them.
    pub fn with_limits(budget: Option<u64>, generations: Option<u32>) -> Result<Self, String> {
        let mut s = Self::default();
        if let Some(b) = budget {
            if b == 0 {
                return Err("--budget must be at least 1 decoder call".into());
            }
            s.max_calls = b;
        }
        if let Some(g) = generations {
            s.max_generations = g;
        }
        Ok(s)
    }

    /// Generations a population of `n` evaluated once per generation (`n`
    /// calls each, after `n` for the initial population) completes before
    /// the call budget or the generation limit stops it.
    pub fn generations_for(&self, n: usize) -> u32 {
        let n = n.max(1) as u64;
        let by_calls = self.max_calls.saturating_sub(n) / n;
        u32::try_from(by_calls)
            .unwrap_or(u32::MAX)
            .min(self.max_generations)
    }
}

impl Default for Stopping {
    fn default() -> Self {
        // SPEC §1: population 50, 300 generations, one decoder call per
        // individual per generation: 50 + 300·50 = 15 050 calls. The calls
        // bind, not a generation count, so that the GA (which re-evaluates
        // only its offspring) gets the same calls as the others.
        Self {
            max_calls: 15_050,
            max_generations: u32::MAX,
            max_wall: None,
        }
    }
}

/// One line of the convergence trace.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GenStats {
    /// 0 = the initial population.
    pub generation: u32,
    /// Fitness calls so far.
    pub calls: u64,
    /// Best fitness found so far (historical best).
    pub best: f64,
    /// Mean fitness of the current population.
    pub mean: f64,
    /// Population diversity: mean Euclidean distance to the centroid.
    pub diversity: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    pub method: String,
    pub best: Vec<f64>,
    pub best_fitness: f64,
    pub trace: Vec<GenStats>,
    /// Decoder calls: full decodes, and for `fortune` the work of its
    /// incremental move evaluations in full decodes.
    pub calls: u64,
    /// Points (orders) evaluated: `calls` for the population methods.
    #[serde(default)]
    pub evaluated: u64,
    pub generations: u32,
    pub runtime: Duration,
}

/// A population optimizer.
pub trait Optimizer {
    fn name(&self) -> &'static str;
    /// Maximise `f` from `seed`; `on_generation` is called after the initial
    /// population and after every generation (for progress bars).
    fn run(
        &self,
        f: &dyn Fitness,
        stop: &Stopping,
        seed: u64,
        on_generation: &mut dyn FnMut(&GenStats),
    ) -> RunResult;
}

/// Evaluate a population in parallel; order of results = order of `pop`.
pub fn evaluate_all(f: &dyn Fitness, pop: &[Vec<f64>]) -> Vec<f64> {
    pop.par_iter().map(|x| f.fitness(x)).collect()
}

/// Mean distance of the individuals to their centroid.
pub fn diversity(pop: &[Vec<f64>]) -> f64 {
    if pop.is_empty() {
        return 0.0;
    }
    let d = pop[0].len();
    let mut c = vec![0.0; d];
    for x in pop {
        for (ci, xi) in c.iter_mut().zip(x) {
            *ci += xi;
        }
    }
    for ci in &mut c {
        *ci /= pop.len() as f64;
    }
    pop.iter()
        .map(|x| {
            x.iter()
                .zip(&c)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt()
        })
        .sum::<f64>()
        / pop.len() as f64
}

/// Clamp every coordinate into `[0, 1]`.
pub fn clamp01(x: &mut [f64]) {
    for v in x {
        *v = if v.is_nan() { 0.5 } else { v.clamp(0.0, 1.0) };
    }
}

/// Bookkeeping shared by the optimizers: wall clock, calls, trace.
pub struct Tracker {
    start: Instant,
    pub calls: u64,
    pub trace: Vec<GenStats>,
}

impl Tracker {
    pub fn new() -> Self {
        Self {
            start: Instant::now(),
            calls: 0,
            trace: Vec::new(),
        }
    }

    pub fn elapsed(&self) -> Duration {
        self.start.elapsed()
    }

    /// May another batch of `batch` calls start?
    pub fn may_continue(&self, stop: &Stopping, generation: u32, batch: u64) -> bool {
        generation < stop.max_generations
            && self.calls + batch <= stop.max_calls
            && stop.max_wall.is_none_or(|w| self.start.elapsed() < w)
    }

    pub fn record(
        &mut self,
        generation: u32,
        best: f64,
        fit: &[f64],
        pop: &[Vec<f64>],
    ) -> GenStats {
        let g = GenStats {
            generation,
            calls: self.calls,
            best,
            mean: if fit.is_empty() {
                f64::NAN
            } else {
                fit.iter().sum::<f64>() / fit.len() as f64
            },
            diversity: diversity(pop),
        };
        self.trace.push(g.clone());
        g
    }
}

impl Default for Tracker {
    fn default() -> Self {
        Self::new()
    }
}
