//! ES²A, the paper's enhanced sparrow search (Module B, SubM B.1 and B.3;
//! appendix algorithms `alg:levy_basic_evolution_short` and
//! `alg:danger_awareness_update_short`; defaults from `tab:es2a_params` and
//! SPEC §1 "ES²A details").
//!
//! One generation, from the population of generation `g` with fitness `F`:
//! 1. rank by fitness, descending (ties by index); the top `⌊ρN⌋` are
//!    discoverers, the rest joiners;
//! 2. discoverers: with probability `S_st`, `x ← x·exp(−(g+1)/G_max)`,
//!    otherwise `x ← x + ε·z`, `z ~ N(0, I)`;
//! 3. joiners of rank `o ≤ (1+ρ)N/2`: `x ← x_best + (η − ½) ⊙ |x − x_best|`,
//!    `η ~ U(0,1)^D`; lower ranks: `x ← x_best + ζ·L(D)` (Mantegna Lévy);
//! 4. danger-aware set: `N_d` random individuals get, instead, from their
//!    generation-`g` position: `x_best + ε ⊙ |x − x_best|` if worse than the
//!    best, else the elite perturbation `x + δ·ξ`, `ξ ~ N(0, I)`;
//! 5. clamp to `[0,1]^D`, evaluate all `N` (one call each).
//!
//! `x_best` is the historical best. The population is replaced every
//! generation (no greedy acceptance, as in the paper's algorithms); the
//! historical best is kept separately and returned.

use super::levy::Mantegna;
use super::util::{Run, better, choose_k, normal, rank_desc};
use super::{Fitness, GenStats, Optimizer, RunResult, Stopping, clamp01};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// ES²A parameters; `Default` is the paper's configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Es2a {
    /// Population size `N` (50).
    pub population: usize,
    /// Generation horizon `G_max` of the discoverers' shrink
    /// `exp(−(g+1)/G_max)` (300, the paper's generations). An algorithm
    /// parameter, not a stopping rule: the run stops on its [`Stopping`].
    pub g_max: u32,
    /// Discoverer ratio `ρ` (0.2).
    pub discoverer_ratio: f64,
    /// Alarm (warning) threshold `S_st` (0.7).
    pub alarm: f64,
    /// Discoverer Gaussian perturbation amplitude `ε` (0.1, SPEC §1).
    pub discoverer_eps: f64,
    /// Lévy step scaling `ζ` (0.01).
    pub levy_scale: f64,
    /// Mantegna exponent `β` (1.5, SPEC §1).
    pub levy_beta: f64,
    /// Size `N_d` of the danger-aware set (12).
    pub danger_aware: usize,
    /// Elite perturbation amplitude `δ` (0.05).
    pub elite_delta: f64,
    /// Tent map parameter `μ` (1.99: with μ = 2 every double collapses to 0
    /// within ~55 iterations, because doubling only shifts the mantissa).
    pub tent_mu: f64,
}

impl Default for Es2a {
    fn default() -> Self {
        Self {
            population: 50,
            g_max: 300,
            discoverer_ratio: 0.2,
            alarm: 0.7,
            discoverer_eps: 0.1,
            levy_scale: 0.01,
            levy_beta: 1.5,
            danger_aware: 12,
            elite_delta: 0.05,
            tent_mu: 1.99,
        }
    }
}

/// One step of the Tent map `z ← μz` (z < ½) or `μ(1 − z)`.
pub fn tent(z: f64, mu: f64) -> f64 {
    if z < 0.5 { mu * z } else { mu * (1.0 - z) }
}

/// Tent-chaotic initial population (SubM B.1): one chaotic sequence, from a
/// random seed value, fills the individuals' coordinates in order.
///
/// Degenerate states are avoided: the seed is drawn away from 0 and from the
/// map's fixed point `μ/(1+μ)`, and if the orbit ever comes within 1e-9 of
/// either (where it would stall), it is restarted from a fresh random value.
pub fn tent_population<R: Rng + ?Sized>(rng: &mut R, n: usize, d: usize, mu: f64) -> Vec<Vec<f64>> {
    let fixed = mu / (1.0 + mu);
    let degenerate = |z: f64| z < 1e-9 || (z - fixed).abs() < 1e-9;
    let fresh = |rng: &mut R| loop {
        let z: f64 = rng.random();
        if !degenerate(z) {
            return z;
        }
    };
    let mut z = fresh(rng);
    let mut pop = Vec::with_capacity(n);
    for _ in 0..n {
        let mut x = Vec::with_capacity(d);
        for _ in 0..d {
            z = tent(z, mu);
            if degenerate(z) {
                z = fresh(rng);
            }
            x.push(z.clamp(0.0, 1.0));
        }
        pop.push(x);
    }
    pop
}

impl Optimizer for Es2a {
    fn name(&self) -> &'static str {
        "es2a"
    }

    fn run(
        &self,
        f: &dyn Fitness,
        stop: &Stopping,
        seed: u64,
        on_generation: &mut dyn FnMut(&GenStats),
    ) -> RunResult {
        assert!(
            self.population >= 1,
            "ES²A needs a population of at least 1"
        );
        let n = self.population;
        let d = f.dim();
        // All randomness from one master stream, drawn sequentially here;
        // only the pure fitness calls run in parallel.
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let levy = Mantegna::new(self.levy_beta);

        let mut pop = tent_population(&mut rng, n, d, self.tent_mu);
        let mut run = Run::new(on_generation);
        if !run.may_start(stop, n as u64) {
            return run.finish(self.name(), &pop[0]);
        }
        let mut fit = run.evaluate(f, &pop);
        run.record(&fit, &pop);

        let n_disc = ((self.discoverer_ratio * n as f64).floor() as usize).min(n);
        let tau = (1.0 + self.discoverer_ratio) * n as f64 / 2.0;
        let g_max = f64::from(self.g_max);

        while run.may_continue(stop, n as u64) {
            let g = run.generations; // the paper's g: generations completed
            let best = run.best.clone();
            let best_f = run.best_fitness;
            let order = rank_desc(&fit);
            let mut next = pop.clone();

            // Discoverers (ranks 1..=⌊ρN⌋) and joiners, in rank order.
            let shrink = (-(f64::from(g) + 1.0) / g_max).exp();
            for (k, &i) in order.iter().enumerate() {
                let o = k + 1;
                let (x, y) = (&pop[i], &mut next[i]);
                if o <= n_disc {
                    if rng.random::<f64>() < self.alarm {
                        // Local search with a shrinking range.
                        for (yj, xj) in y.iter_mut().zip(x) {
                            *yj = xj * shrink;
                        }
                    } else {
                        for (yj, xj) in y.iter_mut().zip(x) {
                            *yj = xj + self.discoverer_eps * normal(&mut rng);
                        }
                    }
                } else if o as f64 <= tau {
                    // High-fitness joiners: small moves around the best.
                    for ((yj, xj), bj) in y.iter_mut().zip(x).zip(&best) {
                        let eta: f64 = rng.random();
                        *yj = bj + (eta - 0.5) * (xj - bj).abs();
                    }
                } else {
                    // Low-fitness joiners: Lévy flight from the best.
                    for (yj, bj) in y.iter_mut().zip(&best) {
                        *yj = bj + self.levy_scale * levy.step(&mut rng);
                    }
                }
            }

            // Danger-aware set: overrides the update above, from the
            // generation-g position and fitness.
            for i in choose_k(&mut rng, n, self.danger_aware) {
                let (x, y) = (&pop[i], &mut next[i]);
                // Strictly worse than the best (NaN counts as worse).
                if better(best_f, fit[i]) {
                    for ((yj, xj), bj) in y.iter_mut().zip(x).zip(&best) {
                        let eps: f64 = rng.random();
                        *yj = bj + eps * (xj - bj).abs();
                    }
                } else {
                    // Elite perturbation: individuals at the best level are
                    // pushed apart so the population does not collapse.
                    for (yj, xj) in y.iter_mut().zip(x) {
                        *yj = xj + self.elite_delta * normal(&mut rng);
                    }
                }
            }

            for y in &mut next {
                clamp01(y);
            }
            fit = run.evaluate(f, &next);
            pop = next;
            run.generations += 1;
            run.record(&fit, &pop);
        }
        run.finish(self.name(), &pop[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opt::testkit;

    #[test]
    fn tent_values_in_range_and_not_collapsed() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let pop = tent_population(&mut rng, 50, 200, 1.99);
        let all: Vec<f64> = pop.iter().flatten().copied().collect();
        assert_eq!(all.len(), 10_000);
        assert!(all.iter().all(|v| (0.0..=1.0).contains(v)));
        // No collapse: the tail of the sequence is as spread as the start.
        let tail = &all[all.len() - 1000..];
        assert!(tail.iter().filter(|&&v| v < 1e-6).count() == 0);
        let mean = tail.iter().sum::<f64>() / tail.len() as f64;
        assert!((0.35..0.65).contains(&mean), "tail mean {mean}");
        // Covers the range: every tenth of [0, 0.99] is visited.
        for b in 0..10 {
            let lo = b as f64 * 0.099;
            assert!(
                all.iter().any(|&v| v >= lo && v < lo + 0.099),
                "bin {b} empty"
            );
        }
        // Individuals differ from each other.
        assert_ne!(pop[0], pop[1]);
        // With μ = 2 the same floating-point orbit dies: that is why μ = 1.99.
        let mut z = 0.123_456_789_f64;
        for _ in 0..100 {
            z = tent(z, 2.0);
        }
        assert_eq!(z, 0.0);
    }

    testkit::optimizer_contract_tests!(Es2a::default(), 50);
}
