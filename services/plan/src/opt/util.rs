//! Bookkeeping and random helpers shared by the optimizers in this module.
//!
//! Everything here is deterministic given the caller's RNG: the optimizers
//! draw all random numbers sequentially on the calling thread and only the
//! (pure) fitness evaluations run in parallel.

use super::{Fitness, GenStats, RunResult, Stopping, Tracker, evaluate_all};
use rand::Rng;
use rand_distr::StandardNormal;

/// A standard normal draw.
pub(crate) fn normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    rng.sample(StandardNormal)
}

/// A uniform draw in `(0, 1]` (never 0, for divisors such as SSA's α).
pub(crate) fn open_unit<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    1.0 - rng.random::<f64>()
}

/// Sort key that ranks NaN fitness below every number, so a broken
/// evaluation can never become "best".
fn key(f: f64) -> f64 {
    if f.is_nan() { f64::NEG_INFINITY } else { f }
}

/// `a` strictly better than `b` (maximisation, NaN worst).
pub(crate) fn better(a: f64, b: f64) -> bool {
    key(a) > key(b)
}

/// Indices of `fit` from best to worst. The sort is stable, so equal
/// fitness keeps index order (ties broken by index, as the SPEC asks).
pub(crate) fn rank_desc(fit: &[f64]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..fit.len()).collect();
    idx.sort_by(|&a, &b| key(fit[b]).total_cmp(&key(fit[a])));
    idx
}

/// `k` distinct indices out of `0..n`, uniformly, in draw order (partial
/// Fisher–Yates; written out so the draw sequence is fixed by this code and
/// not by a library's choice of sampling algorithm).
pub(crate) fn choose_k<R: Rng + ?Sized>(rng: &mut R, n: usize, k: usize) -> Vec<usize> {
    let k = k.min(n);
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..k {
        let j = rng.random_range(i..n);
        idx.swap(i, j);
    }
    idx.truncate(k);
    idx
}

/// `n` points drawn uniformly from `[0, 1]^d`, row by row.
pub(crate) fn uniform_population<R: Rng + ?Sized>(
    rng: &mut R,
    n: usize,
    d: usize,
) -> Vec<Vec<f64>> {
    (0..n)
        .map(|_| (0..d).map(|_| rng.random::<f64>()).collect())
        .collect()
}

/// One optimizer run: call counting, historical best, trace and the
/// progress callback, so each algorithm file only contains its update rules.
pub(crate) struct Run<'a> {
    tracker: Tracker,
    /// Historical best position (the first evaluated point until something
    /// strictly better is found).
    pub best: Vec<f64>,
    /// Fitness of `best`; `-inf` before the first evaluation.
    pub best_fitness: f64,
    /// Generations completed after the initial population.
    pub generations: u32,
    have_best: bool,
    on_generation: &'a mut dyn FnMut(&GenStats),
}

impl<'a> Run<'a> {
    pub fn new(on_generation: &'a mut dyn FnMut(&GenStats)) -> Self {
        Self {
            tracker: Tracker::new(),
            best: Vec::new(),
            best_fitness: f64::NEG_INFINITY,
            generations: 0,
            have_best: false,
            on_generation,
        }
    }

    /// Can the initial population (`batch` calls) be afforded? Only the call
    /// budget applies: the initial population is not a generation.
    pub fn may_start(&self, stop: &Stopping, batch: u64) -> bool {
        batch <= stop.max_calls
    }

    /// May the next generation, costing `batch` calls, start?
    pub fn may_continue(&self, stop: &Stopping, batch: u64) -> bool {
        self.tracker.may_continue(stop, self.generations, batch)
    }

    /// Evaluate `pop` in parallel (one call per individual), count the calls
    /// and update the historical best in index order (strict improvement,
    /// so the result does not depend on evaluation timing).
    pub fn evaluate(&mut self, f: &dyn Fitness, pop: &[Vec<f64>]) -> Vec<f64> {
        let fit = evaluate_all(f, pop);
        self.tracker.calls += pop.len() as u64;
        for (x, &fx) in pop.iter().zip(&fit) {
            if !self.have_best || better(fx, self.best_fitness) {
                self.best.clone_from(x);
                self.best_fitness = fx;
                self.have_best = true;
            }
        }
        fit
    }

    /// Append a trace line for the current generation and report it.
    pub fn record(&mut self, fit: &[f64], pop: &[Vec<f64>]) {
        let stats = self
            .tracker
            .record(self.generations, self.best_fitness, fit, pop);
        (self.on_generation)(&stats);
    }

    /// The run's result. If nothing was ever evaluated (a budget smaller
    /// than the population), `fallback` is returned with fitness `-inf`.
    pub fn finish(mut self, method: &str, fallback: &[f64]) -> RunResult {
        if !self.have_best {
            self.best = fallback.to_vec();
        }
        RunResult {
            method: method.to_string(),
            best: self.best,
            best_fitness: self.best_fitness,
            runtime: self.tracker.elapsed(),
            calls: self.tracker.calls,
            evaluated: self.tracker.calls,
            trace: self.tracker.trace,
            generations: self.generations,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn rank_is_stable_and_nan_last() {
        let fit = [1.0, f64::NAN, 3.0, 1.0, 3.0];
        assert_eq!(rank_desc(&fit), vec![2, 4, 0, 3, 1]);
    }

    #[test]
    fn choose_k_distinct() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for k in 0..=10 {
            let mut s = choose_k(&mut rng, 10, k);
            assert_eq!(s.len(), k);
            s.sort();
            s.dedup();
            assert_eq!(s.len(), k);
            assert!(s.iter().all(|&i| i < 10));
        }
        assert_eq!(choose_k(&mut rng, 3, 12).len(), 3);
    }
}
