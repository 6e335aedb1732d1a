//! Conventional sparrow search (Xue & Shen 2020, "A novel swarm intelligence
//! optimization approach: sparrow search algorithm"), the paper's Pre-CS²A
//! baseline: random initialisation, the standard producer / scrounger /
//! vigilance updates, no Tent map, no Lévy flight, no elite perturbation.
//!
//! Textbook rules, written for maximisation on `[0,1]^D` (`i` is the 1-based
//! rank, best first, of the individual's remembered position):
//! - producers (top `PD·N`), one alarm value `R2 ~ U(0,1)` per generation:
//!   `R2 < ST`: `x ← x·exp(−i / (α·iter_max))`, `α ~ U(0,1]` per producer;
//!   else `x ← x + Q·L`, `Q ~ N(0,1)` scalar, `L` all ones;
//! - scroungers: `i > N/2` (starving): `x ← Q·exp((x_worst − x) / i²)`;
//!   otherwise `x ← x_P + |x − x_P|·A⁺·L`, where `A` is a random ±1 row
//!   vector and `A⁺ = Aᵀ(AAᵀ)⁻¹ = Aᵀ/D`, so the step is the scalar
//!   `Σ_j |x_j − x_Pj|·A_j / D` added to every coordinate; `x_P` is the best
//!   producer position of this generation;
//! - vigilance: a random `SD·N` of the sparrows, from their remembered
//!   position: strictly worse than the global best: `x_best + β ⊙ |x − x_best|`,
//!   `β ~ N(0, I)`; at the best: `x + K·|x − x_worst| / ((f − f_worst) + 1e-50)`,
//!   `K ~ U(−1, 1)`.
//!
//! Sign convention: the paper minimises, and its denominator
//! `(f_i − f_w) + ε` is ≤ 0 there (the worst has the largest cost). Here the
//! fitness is maximised, so `(f_i − f_worst)` ≥ 0: same magnitude, opposite
//! sign. Because `K` is symmetric around 0 the move has the same
//! distribution either way; the exact formula of the brief is used.
//!
//! As in the authors' reference code (and "if the new location is better
//! than before, update it" in the paper's Algorithm 1), every sparrow keeps
//! its best position so far: updates start from the remembered position and
//! a move is accepted only if it is strictly better. The trace's mean and
//! diversity are those of this remembered population.
//!
//! Budget: every sparrow is evaluated exactly once per generation (N calls),
//! like ES²A. The reference code evaluates the vigilance sparrows a second
//! time after their producer/scrounger move; here, as in ES²A's danger-aware
//! set, the vigilance move replaces that move instead. Producers are
//! evaluated first (their own batch) because the scroungers follow the best
//! new producer position `x_P`; if every producer is in the vigilance set
//! the best remembered producer position is used.
//!
//! The starving rule `Q·exp((x_worst − x)/i²)` is textbook but nearly
//! degenerate on `[0,1]^D`: for `i ≳ 25` the exponent is ~0, so the trial is
//! ≈ `Q·(1, …, 1)`, clamped to a constant vector. It is kept unchanged (a
//! faithful baseline); the greedy memory makes such wasted trials harmless.

use super::util::{Run, better, choose_k, normal, open_unit, rank_desc, uniform_population};
use super::{Fitness, GenStats, Optimizer, RunResult, Stopping, clamp01};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Sparrow search parameters; `Default` is the textbook setting.
#[derive(Clone, Debug, PartialEq)]
pub struct Ssa {
    /// Population size `N` (50).
    pub population: usize,
    /// `iter_max` of the producers' step `exp(−i/(α·iter_max))` (300). An
    /// algorithm parameter, not a stopping rule: the run stops on its
    /// [`Stopping`].
    pub iter_max: u32,
    /// Producer fraction `PD` (0.2).
    pub producers: f64,
    /// Safety threshold `ST` (0.8).
    pub st: f64,
    /// Vigilance (danger-aware) fraction `SD` (0.2).
    pub sd: f64,
}

impl Default for Ssa {
    fn default() -> Self {
        Self {
            population: 50,
            iter_max: 300,
            producers: 0.2,
            st: 0.8,
            sd: 0.2,
        }
    }
}

impl Optimizer for Ssa {
    fn name(&self) -> &'static str {
        "ssa"
    }

    fn run(
        &self,
        f: &dyn Fitness,
        stop: &Stopping,
        seed: u64,
        on_generation: &mut dyn FnMut(&GenStats),
    ) -> RunResult {
        assert!(self.population >= 1, "SSA needs a population of at least 1");
        let n = self.population;
        let d = f.dim();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);

        // Remembered (best-so-far) position and fitness of every sparrow.
        let mut pos = uniform_population(&mut rng, n, d);
        let mut run = Run::new(on_generation);
        if !run.may_start(stop, n as u64) {
            return run.finish(self.name(), &pos[0]);
        }
        let mut fit = run.evaluate(f, &pos);
        run.record(&fit, &pos);

        let n_prod = ((self.producers * n as f64).floor() as usize).clamp(1, n);
        let n_vig = ((self.sd * n as f64).floor() as usize).min(n);
        let iter_max = f64::from(self.iter_max);
        let half = n as f64 / 2.0;

        while run.may_continue(stop, n as u64) {
            let order = rank_desc(&fit);
            let worst = order[n - 1];
            let (x_worst, f_worst) = (pos[worst].clone(), fit[worst]);
            let (best, best_f) = (run.best.clone(), run.best_fitness);

            let vigilant = choose_k(&mut rng, n, n_vig);
            let mut is_vig = vec![false; n];
            for &i in &vigilant {
                is_vig[i] = true;
            }
            let mut trial = pos.clone();

            // Producers, in rank order; one alarm value for the generation.
            let r2: f64 = rng.random();
            let producers: Vec<usize> = order[..n_prod]
                .iter()
                .copied()
                .filter(|&i| !is_vig[i])
                .collect();
            for (k, &i) in order[..n_prod].iter().enumerate() {
                if is_vig[i] {
                    continue;
                }
                let rank = (k + 1) as f64;
                if r2 < self.st {
                    let alpha = open_unit(&mut rng);
                    let s = (-rank / (alpha * iter_max)).exp();
                    trial[i].iter_mut().for_each(|v| *v *= s);
                } else {
                    let q = normal(&mut rng);
                    trial[i].iter_mut().for_each(|v| *v += q);
                }
                clamp01(&mut trial[i]);
            }
            let batch: Vec<Vec<f64>> = producers.iter().map(|&i| trial[i].clone()).collect();
            let prod_fit = run.evaluate(f, &batch);
            // x_P: best new producer position (ties: better rank).
            let x_p = match rank_desc(&prod_fit).first() {
                Some(&k) => batch[k].clone(),
                None => pos[order[0]].clone(),
            };

            // Scroungers, in rank order.
            for (k, &i) in order.iter().enumerate().skip(n_prod) {
                if is_vig[i] {
                    continue;
                }
                let rank = (k + 1) as f64;
                if rank > half {
                    // Starving: fly elsewhere for food.
                    let q = normal(&mut rng);
                    for (t, xw) in trial[i].iter_mut().zip(&x_worst) {
                        *t = q * ((xw - *t) / (rank * rank)).exp();
                    }
                } else {
                    // Compete for food around the best producer.
                    let mut s = 0.0;
                    for (t, xp) in trial[i].iter().zip(&x_p) {
                        let a = if rng.random::<bool>() { 1.0 } else { -1.0 };
                        s += (t - xp).abs() * a;
                    }
                    let s = if d > 0 { s / d as f64 } else { 0.0 };
                    for (t, xp) in trial[i].iter_mut().zip(&x_p) {
                        *t = xp + s;
                    }
                }
                clamp01(&mut trial[i]);
            }

            // Vigilance (danger-aware) sparrows, from their remembered state.
            for &i in &vigilant {
                if better(best_f, fit[i]) {
                    // Edge of the group: move towards the best.
                    for (t, b) in trial[i].iter_mut().zip(&best) {
                        *t = b + normal(&mut rng) * (*t - b).abs();
                    }
                } else {
                    // At the best: random step scaled by the distance to the
                    // worst over the fitness gap to the worst.
                    let k = rng.random_range(-1.0..1.0);
                    let gap = (fit[i] - f_worst) + 1e-50;
                    for (t, xw) in trial[i].iter_mut().zip(&x_worst) {
                        *t += k * ((*t - xw).abs() / gap);
                    }
                }
                clamp01(&mut trial[i]);
            }

            // Everyone but the producers already evaluated: one call each.
            let mut done = vec![false; n];
            for &i in &producers {
                done[i] = true;
            }
            let rest: Vec<usize> = (0..n).filter(|&i| !done[i]).collect();
            let batch2: Vec<Vec<f64>> = rest.iter().map(|&i| trial[i].clone()).collect();
            let rest_fit = run.evaluate(f, &batch2);

            // Greedy memory update.
            for (&i, (x, fx)) in producers.iter().zip(batch.into_iter().zip(prod_fit)) {
                if better(fx, fit[i]) {
                    pos[i] = x;
                    fit[i] = fx;
                }
            }
            for (&i, (x, fx)) in rest.iter().zip(batch2.into_iter().zip(rest_fit)) {
                if better(fx, fit[i]) {
                    pos[i] = x;
                    fit[i] = fx;
                }
            }
            run.generations += 1;
            run.record(&fit, &pos);
        }
        run.finish(self.name(), &pos[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opt::testkit;

    testkit::optimizer_contract_tests!(Ssa::default(), 50);
}
