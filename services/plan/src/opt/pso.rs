//! Global-best particle swarm over the priority encoding (baseline `pso`).
//!
//! Textbook inertia-weight PSO (Shi & Eberhart 1998):
//! `v ← w·v + c1·r1 ⊙ (p − x) + c2·r2 ⊙ (g − x)`, `r1, r2 ~ U(0,1)^D`,
//! velocity clamped to `±v_max` per coordinate, `x ← x + v`. Positions are
//! clamped to `[0,1]` and the velocity component that hit the wall is set
//! to zero (the usual "absorbing wall"). The swarm is updated synchronously:
//! all particles move, are evaluated in one parallel batch, then the
//! personal and global bests are updated.

use super::util::{Run, better, uniform_population};
use super::{Fitness, GenStats, Optimizer, RunResult, Stopping};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// PSO parameters; `Default` is the textbook setting.
#[derive(Clone, Debug, PartialEq)]
pub struct Pso {
    /// Swarm size (50).
    pub population: usize,
    /// Inertia weight `w` (0.7).
    pub inertia: f64,
    /// Cognitive coefficient `c1` (1.5).
    pub c1: f64,
    /// Social coefficient `c2` (1.5).
    pub c2: f64,
    /// Velocity limit per coordinate (0.2 = a fifth of the range).
    pub v_max: f64,
    /// Initial velocities are uniform in `±v_init` (0.1).
    pub v_init: f64,
}

impl Default for Pso {
    fn default() -> Self {
        Self {
            population: 50,
            inertia: 0.7,
            c1: 1.5,
            c2: 1.5,
            v_max: 0.2,
            v_init: 0.1,
        }
    }
}

impl Optimizer for Pso {
    fn name(&self) -> &'static str {
        "pso"
    }

    fn run(
        &self,
        f: &dyn Fitness,
        stop: &Stopping,
        seed: u64,
        on_generation: &mut dyn FnMut(&GenStats),
    ) -> RunResult {
        assert!(self.population >= 1, "PSO needs at least one particle");
        let n = self.population;
        let d = f.dim();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);

        let mut x = uniform_population(&mut rng, n, d);
        let mut v: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                (0..d)
                    .map(|_| rng.random_range(-self.v_init..=self.v_init))
                    .collect()
            })
            .collect();
        let mut run = Run::new(on_generation);
        if !run.may_start(stop, n as u64) {
            return run.finish(self.name(), &x[0]);
        }
        let mut fit = run.evaluate(f, &x);
        let mut pbest = x.clone();
        let mut pbest_f = fit.clone();
        run.record(&fit, &x);

        while run.may_continue(stop, n as u64) {
            // The global best is the historical best (= best personal best).
            let g = run.best.clone();
            for i in 0..n {
                for j in 0..d {
                    let (r1, r2): (f64, f64) = (rng.random(), rng.random());
                    let vij = self.inertia * v[i][j]
                        + self.c1 * r1 * (pbest[i][j] - x[i][j])
                        + self.c2 * r2 * (g[j] - x[i][j]);
                    v[i][j] = vij.clamp(-self.v_max, self.v_max);
                    let xij = x[i][j] + v[i][j];
                    if !(0.0..=1.0).contains(&xij) {
                        x[i][j] = xij.clamp(0.0, 1.0);
                        v[i][j] = 0.0;
                    } else {
                        x[i][j] = xij;
                    }
                }
            }
            fit = run.evaluate(f, &x);
            for i in 0..n {
                if better(fit[i], pbest_f[i]) {
                    pbest[i].clone_from(&x[i]);
                    pbest_f[i] = fit[i];
                }
            }
            run.generations += 1;
            run.record(&fit, &x);
        }
        run.finish(self.name(), &x[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::opt::testkit;

    testkit::optimizer_contract_tests!(Pso::default(), 50);
}
