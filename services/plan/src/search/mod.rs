//! The `fortune` planner: an iterated local search over the decoder's task
//! order, with an elite pool, kicks and adaptive operator selection.
//!
//! The paper's ES²A searches priority vectors with moves that rarely change
//! the order the decoder reads them in (scaling a vector keeps its order;
//! small Lévy steps seldom swap two weights), and the order is all that
//! matters: two vectors with the same order decode to the same plan. This
//! search works on the order itself:
//!
//! 1. **Seeds**: the tasks by window start, by window end, by reward per
//!    collecting slot, a warm start if given, and a few random orders.
//! 2. **Local search** from the best seed: each step draws `batch` moves
//!    from the operators ([`OperatorKind`], weighted by their recent
//!    success), evaluates them in parallel and takes the best if it is at
//!    least as good as the current order (equal moves let the search cross
//!    plateaus, which are common: most moves change nothing in the plan).
//!    A move is evaluated incrementally: the decoder resumes from a
//!    snapshot of the current order's decode before the first position the
//!    move changes ([`Checkpoints`]).
//! 3. **Kicks**: after `patience` steps without improvement the current
//!    order joins the elite pool, and the search restarts from a
//!    perturbation of an elite (several random relocations) or from an
//!    order crossover of two elites.
//!
//! The budget counts decoder work: a full decode (a seed, a kick) is one
//! call, and a move's evaluation the share of the order it decodes — from
//! the snapshot before the move until its decode rejoins the current
//! order's (most moves change nothing in the plan, or a few tasks' UAVs,
//! and their decode stops a few positions after the move), or sooner, once
//! the reward so far plus what the tasks still to come can add at most
//! falls below the current order's fitness: such a move is never taken,
//! so the search is the same, at less work
//! ([`crate::decoder::Decoder::fitness_from_above`]; on the plain objective
//! only). Taking a move re-takes the snapshots the same way, over the same
//! share ([`crate::decoder::Decoder::refresh`]). The run reports the
//! orders it evaluated apart from the calls, and stops at the call budget
//! (never past it: a batch starts only if all its moves fit as full
//! decodes; earlier only on a wall-clock limit, or when no operator has a
//! move: fewer than two tasks). All random draws happen on the
//! calling thread and moves are chosen by index on ties, so the result does
//! not depend on the thread count.

pub mod edit;
pub mod objective;
pub mod operator;

mod block;
mod promote;
mod reassign;
mod relocate;
mod reverse;
mod swap;

use crate::decoder::{Checkpoints, Choice, Floor, weight_of_hint};
use crate::opt::{GenStats, RunResult, Stopping};
use edit::Edit;
pub use objective::{Eval, Objective};
use operator::{OperatorKind, View};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::time::Instant;

/// Parameters of the `fortune` search (stopping criteria are apart, in
/// [`Stopping`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Fortune {
    /// Moves evaluated per step.
    pub batch: usize,
    /// Steps without improvement before a kick.
    pub patience: u32,
    /// Elite orders kept for kicks and crossover.
    pub elites: usize,
    /// Random orders among the seeds.
    pub random_seeds: usize,
    /// Relocations of a kick: at least this many ...
    pub kick_min: usize,
    /// ... and up to this share of the tasks. Small kicks pay: the search
    /// is short of budget, not of diversity (10× the calls gets 3 % more
    /// on 150 tasks), and a kick of 8 % of the order loses most of what
    /// the local search built. Measured with the default budget, mean of 3
    /// seeds: on the 10 `stress` seeds 0.04 gets 1.3 % more `R_net` than
    /// 0.08 (2392.3 vs 2361.6 summed), on 5 reduced instances of 80–150
    /// tasks outside the PyVRP set 0.2 % more; 0.02 and 0.03 are no better.
    pub kick_share: f64,
    /// Positions between two decoder snapshots.
    pub checkpoint_every: usize,
    /// Calls per trace line and per generation of a generation limit (a
    /// population's worth: the other methods trace one line per generation
    /// of 50).
    pub trace_every: u64,
    /// What a move's evaluation costs of the call budget.
    pub move_cost: MoveCost,
}

/// What a move's evaluation costs of the call budget.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MoveCost {
    /// One call, like a full decode: the search then spends less decoder
    /// work than a population method of as many calls. Measured on the
    /// offline suite's stress seeds it loses 1.8 % of OffF2 to `Work`
    /// (232.2 vs 236.3) and takes about 35 % less time.
    Call,
    /// The share of the order its decode went through (the default: a
    /// call is the same unit of decoder work for every method).
    Work,
}

impl Default for Fortune {
    fn default() -> Self {
        Self {
            batch: 16,
            patience: 12,
            elites: 6,
            random_seeds: 4,
            kick_min: 2,
            kick_share: 0.04,
            checkpoint_every: 8,
            trace_every: 50,
            move_cost: MoveCost::Work,
        }
    }
}

/// A task order and its hints with their fitness.
#[derive(Clone, Debug)]
struct Scored {
    order: Vec<usize>,
    hints: Vec<u8>,
    fitness: f64,
}

/// The priority vector whose decoding order is `order`: descending weights
/// `(n − r)/n` by rank `r`, all distinct, in `(0, 1]`; followed, when
/// `hints` has one per task, by the weights of the hints
/// ([`crate::decoder::Choice::Hinted`]).
pub fn priority_of(order: &[usize], hints: &[u8]) -> Vec<f64> {
    let n = order.len();
    let mut p = vec![0.0; n];
    for (r, &t) in order.iter().enumerate() {
        p[t] = (n - r) as f64 / n as f64;
    }
    if hints.len() == n {
        p.extend(hints.iter().map(|&h| weight_of_hint(h)));
    }
    p
}

/// The heuristic seed orders: by window start, by window end, by reward
/// per collecting slot of the fastest collector (ties by task index).
fn heuristic_orders(obj: &Objective) -> Vec<Vec<usize>> {
    let pb = obj.decoder().problem;
    let tasks = &pb.tasks;
    let rate = pb
        .scenario
        .uavs
        .iter()
        .map(|u| u.data_rate_mbit)
        .fold(0.0_f64, f64::max)
        .max(f64::MIN_POSITIVE);
    let n = tasks.len();
    let mut by_start: Vec<usize> = (0..n).collect();
    by_start.sort_by_key(|&t| (tasks[t].start.0, t));
    let mut by_end: Vec<usize> = (0..n).collect();
    by_end.sort_by_key(|&t| (tasks[t].end.0, tasks[t].start.0, t));
    let density = |t: usize| tasks[t].reward / (tasks[t].data.0 / rate).ceil().max(1.0);
    let mut by_density: Vec<usize> = (0..n).collect();
    by_density.sort_by(|&a, &b| density(b).total_cmp(&density(a)).then(a.cmp(&b)));
    vec![by_start, by_end, by_density]
}

fn random_order(n: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut o: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        o.swap(i, rng.random_range(0..=i));
    }
    o
}

/// Order crossover (OX1): a slice of `a` kept in place, the other tasks
/// in `b`'s order around it.
fn order_crossover(a: &[usize], b: &[usize], rng: &mut ChaCha8Rng) -> Vec<usize> {
    let n = a.len();
    let (mut lo, mut hi) = (rng.random_range(0..n), rng.random_range(0..n));
    if lo > hi {
        std::mem::swap(&mut lo, &mut hi);
    }
    let mut taken = vec![false; n];
    for &t in &a[lo..=hi] {
        taken[t] = true;
    }
    let mut rest = b.iter().copied().filter(|&t| !taken[t]);
    (0..n)
        .map(|i| {
            if (lo..=hi).contains(&i) {
                a[i]
            } else {
                rest.next().expect("b is a permutation of a")
            }
        })
        .collect()
}

/// The state of the local search around one current order.
struct Current {
    order: Vec<usize>,
    hints: Vec<u8>,
    pos: Vec<usize>,
    left_out: Vec<usize>,
    fitness: f64,
    ckpt: Checkpoints,
}

impl Current {
    fn new(obj: &Objective, order: Vec<usize>, hints: Vec<u8>, every: usize) -> Self {
        let mut ckpt = Checkpoints::default();
        let fitness = obj.checkpoint(&order, &hints, every, &mut ckpt);
        let mut c = Self {
            pos: vec![0; order.len()],
            left_out: Vec::new(),
            order,
            hints,
            fitness,
            ckpt,
        };
        c.index();
        c
    }

    fn index(&mut self) {
        for (p, &t) in self.order.iter().enumerate() {
            self.pos[t] = p;
        }
        self.left_out.clear();
        // Only tasks the decoder could still complete are worth promoting.
        self.left_out
            .extend((0..self.order.len()).filter(|&t| self.ckpt.open[t] && !self.ckpt.assigned[t]));
    }
}

/// Run bookkeeping: decoder work, best, trace.
struct Book<'a> {
    start: Instant,
    /// Positions decoded so far; `n` of them make one decoder call.
    work: u64,
    n: u64,
    /// Orders evaluated (full decodes and moves).
    evaluated: u64,
    best: Scored,
    trace: Vec<GenStats>,
    next_trace: u64,
    trace_every: u64,
    on_generation: &'a mut dyn FnMut(&GenStats),
}

impl Book<'_> {
    /// Decoder calls so far: the work in full decodes, rounded up.
    fn calls(&self) -> u64 {
        self.work.div_ceil(self.n)
    }

    /// Full decodes that still fit under `stop` (as many moves at least).
    /// A generation limit counts `trace_every` calls as a generation,
    /// after a first one for the seeds (as a population method's initial
    /// population).
    fn remaining(&self, stop: &Stopping) -> u64 {
        if stop.max_wall.is_some_and(|w| self.start.elapsed() >= w) {
            return 0;
        }
        let by_gens = (u64::from(stop.max_generations) + 1).saturating_mul(self.trace_every);
        let budget = stop.max_calls.min(by_gens).saturating_mul(self.n);
        budget.saturating_sub(self.work) / self.n
    }

    /// Count `k` full decodes.
    fn full(&mut self, k: u64) {
        self.work += k * self.n;
        self.evaluated += k;
    }

    /// Count a batch of move evaluations at `cost`.
    fn moves(&mut self, evals: &[Eval], cost: MoveCost) {
        self.work += match cost {
            MoveCost::Call => evals.len() as u64 * self.n,
            MoveCost::Work => evals.iter().map(|v| v.positions as u64).sum::<u64>(),
        };
        self.evaluated += evals.len() as u64;
    }

    /// Count the refresh of the current order's snapshots after a move
    /// was taken: decoder work, but no new order evaluated.
    fn refresh(&mut self, positions: usize, cost: MoveCost) {
        self.work += match cost {
            MoveCost::Call => self.n,
            MoveCost::Work => positions as u64,
        };
    }

    fn offer(&mut self, order: &[usize], hints: &[u8], fitness: f64) {
        if fitness > self.best.fitness {
            self.best.order.clear();
            self.best.order.extend_from_slice(order);
            self.best.hints.clear();
            self.best.hints.extend_from_slice(hints);
            self.best.fitness = fitness;
        }
    }

    fn trace(&mut self, current: f64, elites: &[Scored]) {
        let calls = self.calls();
        while calls >= self.next_trace {
            let pool: Vec<Vec<f64>> = elites
                .iter()
                .map(|e| priority_of(&e.order, &e.hints))
                .collect();
            let g = GenStats {
                generation: self.trace.len() as u32,
                calls,
                best: self.best.fitness,
                mean: current,
                diversity: crate::opt::diversity(&pool),
            };
            (self.on_generation)(&g);
            self.trace.push(g);
            self.next_trace += self.trace_every.max(1);
        }
    }
}

impl Fortune {
    /// Maximise `obj` over task orders from `seed` under `stop`, starting
    /// from the heuristic and random seeds and `warm` (a priority vector,
    /// e.g. a previous plan's) if given. Returns the best order as a
    /// priority vector ([`priority_of`]).
    pub fn run(
        &self,
        obj: &Objective,
        stop: &Stopping,
        seed: u64,
        warm: Option<&[f64]>,
        on_generation: &mut dyn FnMut(&GenStats),
    ) -> RunResult {
        let dec = obj.decoder();
        let n = dec.problem.tasks.len();
        // Hints only where the decoder reads them.
        let n_hints = if dec.config.choice == Choice::Hinted {
            n
        } else {
            0
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let every = self.checkpoint_every.max(1);
        let mut book = Book {
            start: Instant::now(),
            work: 0,
            n: n.max(1) as u64,
            evaluated: 0,
            best: Scored {
                order: (0..n).collect(),
                hints: vec![0; n_hints],
                fitness: f64::NEG_INFINITY,
            },
            trace: Vec::new(),
            next_trace: 0,
            trace_every: self.trace_every.max(1),
            on_generation,
        };

        // 1. Seeds, evaluated in parallel; as many as the budget allows.
        let mut seeds: Vec<(Vec<usize>, Vec<u8>)> = heuristic_orders(obj)
            .into_iter()
            .map(|o| (o, vec![0; n_hints]))
            .collect();
        if let Some(w) = warm.filter(|w| w.len() >= n) {
            let (mut o, mut h) = (Vec::new(), Vec::new());
            dec.order_into(w, &mut o);
            dec.hints_into(w, &mut h);
            h.resize(n_hints, 0);
            seeds.insert(0, (o, h));
        }
        for _ in 0..self.random_seeds {
            seeds.push((random_order(n, &mut rng), vec![0; n_hints]));
        }
        seeds.truncate(usize::try_from(book.remaining(stop)).unwrap_or(usize::MAX));
        if n == 0 || seeds.is_empty() {
            return self.finish(book);
        }
        let fits: Vec<f64> = seeds.par_iter().map(|(o, h)| obj.full(o, h)).collect();
        book.full(seeds.len() as u64);
        let mut elites: Vec<Scored> = seeds
            .into_iter()
            .zip(fits)
            .map(|((order, hints), fitness)| Scored {
                order,
                hints,
                fitness,
            })
            .collect();
        for e in &elites {
            book.offer(&e.order, &e.hints, e.fitness);
        }
        Self::keep_best(&mut elites, self.elites.max(1));
        book.trace(book.best.fitness, &elites);
        if book.remaining(stop) == 0 {
            return self.finish(book);
        }
        let mut cur = Current::new(obj, book.best.order.clone(), book.best.hints.clone(), every);
        book.full(1);

        // 2–3. Local search with kicks.
        // `reassign` only where the decoder reads hints.
        let kinds: Vec<OperatorKind> = OperatorKind::ALL
            .into_iter()
            .filter(|&k| n_hints > 0 || k != OperatorKind::Reassign)
            .collect();
        let mut weight = vec![1.0_f64; kinds.len()];
        let mut stale = 0u32;
        let mut starts: Vec<u32> = obj
            .decoder()
            .problem
            .tasks
            .iter()
            .map(|t| t.start.0)
            .collect();
        starts.shrink_to_fit();
        // A move below the current order is never taken: its decode stops
        // once it is certain to end there.
        let bounds = obj.decoder().reward_bounds();
        let mut moves: Vec<(usize, Edit)> = Vec::with_capacity(self.batch);
        loop {
            let left = book.remaining(stop);
            if left == 0 {
                break;
            }
            let b = (self.batch.max(1) as u64).min(left) as usize;
            moves.clear();
            let view = View {
                order: &cur.order,
                pos: &cur.pos,
                assigned: &cur.ckpt.assigned,
                left_out: &cur.left_out,
                hints: &cur.hints,
                start: &starts,
            };
            let mut misses = 0;
            while moves.len() < b && misses < 8 * b {
                let k = roulette(&weight, &mut rng);
                match kinds[k].operator().propose(&view, &mut rng) {
                    Some(e) => moves.push((k, e)),
                    None => misses += 1,
                }
            }
            if moves.is_empty() {
                break; // one task, or no move changes anything
            }
            let floor = Floor {
                at_least: cur.fitness,
                reward_bounds: &bounds,
            };
            let evals: Vec<Eval> = moves
                .par_iter()
                .map(|(_, e)| {
                    let (mut o, mut h) = (cur.order.clone(), cur.hints.clone());
                    e.apply(&mut o, &mut h);
                    obj.from_above(&o, &h, e.resume(&cur.ckpt), cur.fitness, floor)
                })
                .collect();
            book.moves(&evals, self.move_cost);
            let fits: Vec<f64> = evals.iter().map(|v| v.fitness).collect();
            for w in &mut weight {
                *w *= 0.98;
            }
            let mut bi = 0;
            for (i, f) in fits.iter().enumerate() {
                if *f > fits[bi] {
                    bi = i;
                }
            }
            let (k, e) = moves[bi];
            let f = fits[bi];
            let improved = f > cur.fitness;
            if improved {
                weight[k] += 1.0;
                stale = 0;
            } else {
                stale += 1;
            }
            if f >= cur.fitness {
                e.apply(&mut cur.order, &mut cur.hints);
                book.offer(&cur.order, &cur.hints, f);
                // The snapshots of the new order, unless the budget is
                // spent (the order is kept as the best either way), taken
                // again only where the move changed the decode.
                if book.remaining(stop) > 0 {
                    let span = (e.first_changed(), e.last_changed());
                    let positions = obj.refresh(&cur.order, &cur.hints, span, &mut cur.ckpt);
                    book.refresh(positions, self.move_cost);
                    debug_assert!(
                        !matches!(obj, Objective::Plain(_))
                            || cur.ckpt.fitness().to_bits() == f.to_bits(),
                        "incremental ≠ full"
                    );
                    cur.fitness = f;
                    cur.index();
                } else {
                    cur.fitness = f;
                }
            }
            book.trace(cur.fitness, &elites);
            if stale >= self.patience && book.remaining(stop) > 0 {
                elites.push(Scored {
                    order: cur.order.clone(),
                    hints: cur.hints.clone(),
                    fitness: cur.fitness,
                });
                Self::keep_best(&mut elites, self.elites.max(1));
                let (order, hints) = self.kick(&elites, &mut rng);
                cur = Current::new(obj, order, hints, every);
                book.full(1);
                book.offer(&cur.order, &cur.hints, cur.fitness);
                stale = 0;
                book.trace(cur.fitness, &elites);
            }
        }
        self.finish(book)
    }

    /// The next start: a perturbed elite (the best half the time), or,
    /// one time in three when there are two, a crossover of two elites.
    fn kick(&self, elites: &[Scored], rng: &mut ChaCha8Rng) -> (Vec<usize>, Vec<u8>) {
        let a = if rng.random::<bool>() {
            0
        } else {
            rng.random_range(0..elites.len())
        };
        let mut order = if elites.len() >= 2 && rng.random_range(0..3) == 0 {
            let b = rng.random_range(0..elites.len());
            order_crossover(&elites[a].order, &elites[b].order, rng)
        } else {
            elites[a].order.clone()
        };
        let n = order.len();
        if n >= 2 {
            let most = (self.kick_min as f64).max(self.kick_share * n as f64) as usize;
            let k = rng.random_range(self.kick_min.min(most)..=most);
            for _ in 0..k {
                let from = rng.random_range(0..n);
                let to = rng.random_range(0..n);
                let e = Edit::Relocate { from, to };
                if e.is_valid(n) {
                    e.apply(&mut order, &mut []);
                }
            }
        }
        // Hints stay with their tasks (a crossover child takes `a`'s).
        (order, elites[a].hints.clone())
    }

    /// Keep the `k` best distinct-fitness orders, best first (ties: the
    /// earlier one).
    fn keep_best(elites: &mut Vec<Scored>, k: usize) {
        elites.sort_by(|a, b| b.fitness.total_cmp(&a.fitness));
        elites.dedup_by(|a, b| a.fitness.to_bits() == b.fitness.to_bits());
        elites.truncate(k);
    }

    fn finish(&self, mut book: Book) -> RunResult {
        let calls = book.calls();
        if book.trace.last().is_none_or(|g| g.calls != calls) {
            book.next_trace = calls;
            let f = book.best.fitness;
            book.trace(f, &[]);
        }
        let generations = calls.div_ceil(book.trace_every).saturating_sub(1);
        let generations = u32::try_from(generations).unwrap_or(u32::MAX);
        RunResult {
            method: "fortune".into(),
            best: priority_of(&book.best.order, &book.best.hints),
            best_fitness: book.best.fitness,
            trace: book.trace,
            calls,
            evaluated: book.evaluated,
            generations,
            runtime: book.start.elapsed(),
        }
    }
}

/// An index drawn with probability ∝ `w + 0.25` (the floor keeps every
/// operator in use, so one that stops paying off can recover).
fn roulette(w: &[f64], rng: &mut ChaCha8Rng) -> usize {
    let total: f64 = w.iter().map(|x| x + 0.25).sum();
    let mut r = rng.random::<f64>() * total;
    for (i, x) in w.iter().enumerate() {
        r -= x + 0.25;
        if r < 0.0 {
            return i;
        }
    }
    w.len() - 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_crossover_keeps_a_slice_and_is_a_permutation() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let a: Vec<usize> = (0..20).collect();
        let b: Vec<usize> = (0..20).rev().collect();
        for _ in 0..50 {
            let c = order_crossover(&a, &b, &mut rng);
            let mut s = c.clone();
            s.sort();
            assert_eq!(s, a);
            // Outside the kept slice of `a` (identity), `b`'s order
            // (descending) holds.
            let kept: Vec<usize> = (0..20).filter(|&i| c[i] == a[i]).collect();
            let rest: Vec<usize> = (0..20)
                .filter(|i| !kept.contains(i))
                .map(|i| c[i])
                .collect();
            assert!(rest.windows(2).all(|w| w[0] > w[1]), "{c:?}");
        }
    }

    #[test]
    fn roulette_follows_the_weights() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let w = [0.0, 3.75, 0.0];
        let mut hits = [0; 3];
        for _ in 0..10_000 {
            hits[roulette(&w, &mut rng)] += 1;
        }
        // Probabilities 0.25/4.5, 4/4.5, 0.25/4.5.
        assert!((8_500..9_300).contains(&hits[1]), "{hits:?}");
        assert!(hits[0] > 300 && hits[2] > 300, "{hits:?}");
    }
}
