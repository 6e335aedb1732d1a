//! Test functions and contract checks shared by the optimizers' unit tests.

use super::{Fitness, GenStats, Optimizer, RunResult, Stopping};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use std::sync::atomic::{AtomicU64, Ordering};

/// Wraps a fitness and counts every call (atomically: calls run in parallel).
pub struct Counted<F> {
    pub inner: F,
    pub calls: AtomicU64,
}

impl<F: Fitness> Counted<F> {
    pub fn new(inner: F) -> Self {
        Self {
            inner,
            calls: AtomicU64::new(0),
        }
    }

    pub fn count(&self) -> u64 {
        self.calls.load(Ordering::SeqCst)
    }
}

impl<F: Fitness> Fitness for Counted<F> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn fitness(&self, x: &[f64]) -> f64 {
        self.calls.fetch_add(1, Ordering::SeqCst);
        self.inner.fitness(x)
    }
}

/// Random centre in `[lo, hi]^d` (fixed seed: the tests' problems are fixed).
fn centre(d: usize, lo: f64, hi: f64, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..d).map(|_| rng.random_range(lo..hi)).collect()
}

/// Smooth: `−‖x − c‖²` with `c` random in `[0.1, 0.9]^d`; optimum 0.
pub struct Sphere {
    pub c: Vec<f64>,
}

impl Sphere {
    pub fn new(d: usize) -> Self {
        Self {
            c: centre(d, 0.1, 0.9, 11),
        }
    }
}

impl Fitness for Sphere {
    fn dim(&self) -> usize {
        self.c.len()
    }
    fn fitness(&self, x: &[f64]) -> f64 {
        -x.iter()
            .zip(&self.c)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
    }
}

/// Rugged: negative Rastrigin, `y = 10.24·(x − c)` (the classic width of
/// [−5.12, 5.12] mapped onto [0, 1], shifted so the optimum is at a random
/// `c ∈ [0.3, 0.7]^d` and not at the centre or a corner); optimum 0, about
/// 10^d local optima.
pub struct Rastrigin {
    pub c: Vec<f64>,
}

impl Rastrigin {
    pub fn new(d: usize) -> Self {
        Self {
            c: centre(d, 0.3, 0.7, 12),
        }
    }
}

impl Fitness for Rastrigin {
    fn dim(&self) -> usize {
        self.c.len()
    }
    fn fitness(&self, x: &[f64]) -> f64 {
        let s: f64 = x
            .iter()
            .zip(&self.c)
            .map(|(a, b)| {
                let y = 10.24 * (a - b);
                y * y - 10.0 * (2.0 * PI * y).cos()
            })
            .sum();
        -(10.0 * x.len() as f64 + s)
    }
}

pub fn run(opt: &dyn Optimizer, f: &dyn Fitness, stop: &Stopping, seed: u64) -> RunResult {
    opt.run(f, stop, seed, &mut |_| {})
}

/// Over several seeds with the default budget: the final best must close at
/// least `1 − keep` of the gap between the initial population's best and
/// the optimum (0) on the median seed, and improve on every seed.
fn check_gap(opt: &dyn Optimizer, f: &dyn Fitness, keep: f64, what: &str) {
    let mut ratios = Vec::new();
    for seed in 1..=5 {
        let r = run(opt, f, &Stopping::default(), seed);
        let init = r.trace[0].best;
        assert!(init < 0.0);
        assert!(
            r.best_fitness > init,
            "{what} seed {seed}: no improvement over {init}"
        );
        ratios.push(r.best_fitness / init);
        eprintln!(
            "{} {what} seed {seed}: initial best {init:.4}, final {:.4} (ratio {:.4}) after {} calls",
            opt.name(),
            r.best_fitness,
            r.best_fitness / init,
            r.calls
        );
    }
    ratios.sort_by(f64::total_cmp);
    let median = ratios[ratios.len() / 2];
    assert!(
        median <= keep,
        "{} on {what}: median remaining gap {median:.4} > {keep}",
        opt.name()
    );
}

/// Sphere in 20 dimensions.
pub fn check_sphere(opt: &dyn Optimizer, keep: f64) {
    check_gap(opt, &Sphere::new(20), keep, "sphere20");
}

/// Rastrigin in 10 dimensions.
pub fn check_rastrigin(opt: &dyn Optimizer, keep: f64) {
    check_gap(opt, &Rastrigin::new(10), keep, "rastrigin10");
}

/// Budget contract: never more calls than `max_calls`, `RunResult.calls`
/// equals the calls really made, the budget is used up to less than one
/// generation (`batch` calls), the trace and callback are consistent, the
/// returned best is the historical best, and `max_generations` is honoured.
pub fn check_budget(opt: &dyn Optimizer, batch: u64) {
    for max_calls in [0, 49, 50, 51, 1234, 3000] {
        let f = Counted::new(Sphere::new(8));
        let stop = Stopping {
            max_calls,
            max_generations: 100_000,
            max_wall: None,
        };
        let mut seen: Vec<GenStats> = Vec::new();
        let r = opt.run(&f, &stop, 5, &mut |g| seen.push(g.clone()));
        assert_eq!(r.method, opt.name());
        assert!(
            r.calls <= max_calls,
            "{} calls > budget {max_calls}",
            r.calls
        );
        assert_eq!(r.calls, f.count(), "reported calls differ from real calls");
        assert_eq!(seen, r.trace, "on_generation must see every trace line");
        assert_eq!(r.best.len(), 8);
        if max_calls < 50 {
            // Budget below the initial population: nothing evaluated.
            assert_eq!(r.calls, 0);
            assert!(r.trace.is_empty());
            continue;
        }
        assert!(
            max_calls - r.calls < batch,
            "stopped early: {} of {max_calls}",
            r.calls
        );
        assert_eq!(r.trace.len() as u32, r.generations + 1);
        for (k, g) in r.trace.iter().enumerate() {
            assert_eq!(g.generation, k as u32);
        }
        assert!(
            r.trace
                .windows(2)
                .all(|w| w[1].calls > w[0].calls && w[1].best >= w[0].best)
        );
        assert_eq!(r.trace.last().unwrap().calls, r.calls);
        assert_eq!(r.trace.last().unwrap().best, r.best_fitness);
        assert!(r.best.iter().all(|v| (0.0..=1.0).contains(v)));
        assert_eq!(
            f.inner.fitness(&r.best),
            r.best_fitness,
            "best is not the returned vector's fitness"
        );
    }
    // The generation limit binds too.
    let stop = Stopping {
        max_calls: 1_000_000,
        max_generations: 7,
        max_wall: None,
    };
    let f = Counted::new(Sphere::new(8));
    let r = run(opt, &f, &stop, 5);
    assert_eq!(r.generations, 7);
    assert_eq!(r.calls, f.count());
}

/// Same seed ⇒ identical result with 1 and 2 rayon threads.
pub fn check_deterministic(opt: &(dyn Optimizer + Sync)) {
    let f = Rastrigin::new(10);
    let stop = Stopping {
        max_calls: 3_000,
        ..Stopping::default()
    };
    let in_pool = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| run(opt, &f, &stop, 42))
    };
    let (a, b) = (in_pool(1), in_pool(2));
    assert_eq!(a.best, b.best);
    assert_eq!(a.best_fitness, b.best_fitness);
    assert_eq!(a.trace, b.trace);
    assert_eq!((a.calls, a.generations), (b.calls, b.generations));
}

/// Different seeds ⇒ different runs.
pub fn check_seeds_differ(opt: &dyn Optimizer) {
    let f = Rastrigin::new(10);
    let stop = Stopping {
        max_calls: 1_000,
        ..Stopping::default()
    };
    let a = run(opt, &f, &stop, 1);
    let b = run(opt, &f, &stop, 2);
    assert_ne!(a.best, b.best);
    assert_ne!(a.trace, b.trace);
}

/// The contract tests every optimizer must pass: it improves on a smooth and
/// on a rugged function, counts its calls exactly within the budget
/// (`$per_gen` calls per generation), is deterministic across thread counts,
/// and depends on its seed.
macro_rules! optimizer_contract_tests {
    ($opt:expr, $per_gen:expr) => {
        #[test]
        fn improves_on_sphere() {
            testkit::check_sphere(&$opt, 0.01);
        }

        #[test]
        fn improves_on_rastrigin() {
            testkit::check_rastrigin(&$opt, 0.5);
        }

        #[test]
        fn budget_and_call_count() {
            testkit::check_budget(&$opt, $per_gen);
        }

        #[test]
        fn deterministic_across_thread_counts() {
            testkit::check_deterministic(&$opt);
        }

        #[test]
        fn seeds_differ() {
            testkit::check_seeds_differ(&$opt);
        }
    };
}
pub(crate) use optimizer_contract_tests;
