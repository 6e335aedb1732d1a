//! Random-key genetic algorithm over the priority encoding (baseline `ga`).
//!
//! Textbook real-coded GA: binary tournament selection, simulated binary
//! crossover (SBX, Deb & Agrawal 1995, in the bounded form of the NSGA-II
//! reference code) with `η_c = 15`, `p_c = 0.9` and per-gene probability ½,
//! Gaussian mutation (`σ = 0.1`, per-gene probability `1/D`), generational
//! replacement with the 2 best individuals carried over.
//!
//! Elites are copied with their known fitness and not re-evaluated, so a
//! generation costs `N − elites` calls. Under a shared call budget the GA
//! therefore gets slightly more generations for the same number of calls.

use super::util::{Run, better, normal, rank_desc, uniform_population};
use super::{Fitness, GenStats, Optimizer, RunResult, Stopping, clamp01};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// GA parameters; `Default` is the textbook setting.
#[derive(Clone, Debug, PartialEq)]
pub struct Ga {
    /// Population size `N` (50).
    pub population: usize,
    /// Tournament size (2: binary tournament).
    pub tournament: usize,
    /// Crossover probability per pair `p_c` (0.9).
    pub crossover: f64,
    /// SBX distribution index `η_c` (15).
    pub eta_c: f64,
    /// Gaussian mutation standard deviation (0.1).
    pub mutation_sigma: f64,
    /// Per-gene mutation probability; `None` = `1/D`.
    pub mutation_rate: Option<f64>,
    /// Individuals carried over unchanged (2).
    pub elitism: usize,
}

impl Default for Ga {
    fn default() -> Self {
        Self {
            population: 50,
            tournament: 2,
            crossover: 0.9,
            eta_c: 15.0,
            mutation_sigma: 0.1,
            mutation_rate: None,
            elitism: 2,
        }
    }
}

/// Tournament selection: the fittest of `size` uniform draws (with
/// replacement); on a tie the earlier draw wins.
fn tournament<R: Rng + ?Sized>(rng: &mut R, fit: &[f64], size: usize) -> usize {
    let mut winner = rng.random_range(0..fit.len());
    for _ in 1..size {
        let c = rng.random_range(0..fit.len());
        if better(fit[c], fit[winner]) {
            winner = c;
        }
    }
    winner
}

/// SBX on `[0, 1]` for one pair (NSGA-II `realcross`): each gene crosses
/// with probability ½, the spread factor's distribution is truncated so the
/// children stay inside the bounds, and the children are swapped at random.
pub(crate) fn sbx<R: Rng + ?Sized>(
    rng: &mut R,
    p1: &[f64],
    p2: &[f64],
    eta: f64,
) -> (Vec<f64>, Vec<f64>) {
    const EPS: f64 = 1e-14;
    let (lo, hi) = (0.0, 1.0);
    let mut c1 = p1.to_vec();
    let mut c2 = p2.to_vec();
    for j in 0..p1.len() {
        if rng.random::<f64>() > 0.5 || (p1[j] - p2[j]).abs() <= EPS {
            continue;
        }
        let (y1, y2) = if p1[j] < p2[j] {
            (p1[j], p2[j])
        } else {
            (p2[j], p1[j])
        };
        let u: f64 = rng.random();
        let betaq = |beta: f64| {
            let alpha = 2.0 - beta.powf(-(eta + 1.0));
            if u <= 1.0 / alpha {
                (u * alpha).powf(1.0 / (eta + 1.0))
            } else {
                (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
            }
        };
        let b1 = betaq(1.0 + 2.0 * (y1 - lo) / (y2 - y1));
        let b2 = betaq(1.0 + 2.0 * (hi - y2) / (y2 - y1));
        let a = (0.5 * ((y1 + y2) - b1 * (y2 - y1))).clamp(lo, hi);
        let b = (0.5 * ((y1 + y2) + b2 * (y2 - y1))).clamp(lo, hi);
        if rng.random::<f64>() <= 0.5 {
            (c1[j], c2[j]) = (b, a);
        } else {
            (c1[j], c2[j]) = (a, b);
        }
    }
    (c1, c2)
}

impl Optimizer for Ga {
    fn name(&self) -> &'static str {
        "ga"
    }

    fn run(
        &self,
        f: &dyn Fitness,
        stop: &Stopping,
        seed: u64,
        on_generation: &mut dyn FnMut(&GenStats),
    ) -> RunResult {
        assert!(self.population >= 1, "GA needs a population of at least 1");
        assert!(self.tournament >= 1, "tournament size must be at least 1");
        let n = self.population;
        let d = f.dim();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // At least one offspring per generation, or no progress is possible.
        let elites = self.elitism.min(n - 1);
        let p_mut = self
            .mutation_rate
            .unwrap_or(if d > 0 { 1.0 / d as f64 } else { 0.0 });

        let mut pop = uniform_population(&mut rng, n, d);
        let mut run = Run::new(on_generation);
        if !run.may_start(stop, n as u64) {
            return run.finish(self.name(), &pop[0]);
        }
        let mut fit = run.evaluate(f, &pop);
        run.record(&fit, &pop);

        let n_off = n - elites;
        while run.may_continue(stop, n_off as u64) {
            let mut offspring: Vec<Vec<f64>> = Vec::with_capacity(n_off + 1);
            while offspring.len() < n_off {
                let a = tournament(&mut rng, &fit, self.tournament);
                let b = tournament(&mut rng, &fit, self.tournament);
                let (mut c1, mut c2) = if rng.random::<f64>() < self.crossover {
                    sbx(&mut rng, &pop[a], &pop[b], self.eta_c)
                } else {
                    (pop[a].clone(), pop[b].clone())
                };
                for c in [&mut c1, &mut c2] {
                    for v in c.iter_mut() {
                        if rng.random::<f64>() < p_mut {
                            *v += self.mutation_sigma * normal(&mut rng);
                        }
                    }
                    clamp01(c);
                }
                offspring.push(c1);
                offspring.push(c2);
            }
            // An odd number of offspring drops the last child.
            offspring.truncate(n_off);

            let off_fit = run.evaluate(f, &offspring);
            let order = rank_desc(&fit);
            let mut next: Vec<Vec<f64>> = order[..elites].iter().map(|&i| pop[i].clone()).collect();
            let mut next_fit: Vec<f64> = order[..elites].iter().map(|&i| fit[i]).collect();
            next.extend(offspring);
            next_fit.extend(off_fit);
            pop = next;
            fit = next_fit;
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
    fn sbx_children_in_bounds_and_centred_on_parents() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let p1 = vec![0.2; 1000];
        let p2 = vec![0.6; 1000];
        let (c1, c2) = sbx(&mut rng, &p1, &p2, 15.0);
        assert!(c1.iter().chain(&c2).all(|v| (0.0..=1.0).contains(v)));
        // SBX preserves the parents' mean gene by gene.
        for j in 0..1000 {
            assert!(
                (c1[j] + c2[j] - 0.8).abs() < 1e-2,
                "gene {j}: {} + {}",
                c1[j],
                c2[j]
            );
        }
        // About half of the genes are crossed.
        let crossed = (0..1000).filter(|&j| c1[j] != 0.2 && c1[j] != 0.6).count();
        assert!((400..600).contains(&crossed), "{crossed} crossed genes");
    }

    testkit::optimizer_contract_tests!(Ga::default(), 48);
}
