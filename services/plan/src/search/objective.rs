//! What the search maximises, evaluated on task orders: the decoder's
//! `R_net`, or the expected `R_net` over window realisations. Both are
//! evaluated incrementally from [`Checkpoints`] of the current order.

use crate::decoder::{Checkpoints, Decoder, Floor, Resume};
use crate::expected::{BUFFERS, Buffers, ExpectedFitness};

/// A move's evaluation: its fitness and the decoder's work for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eval {
    pub fitness: f64,
    /// Positions of the order decoded (a full decode: every task).
    pub positions: usize,
}

/// The search's fitness.
#[derive(Clone, Copy)]
pub enum Objective<'a> {
    /// `R_net` on the planning windows.
    Plain(Decoder<'a>),
    /// Expected `R_net` over realisations (planning on a distribution).
    Expected(&'a ExpectedFitness<'a>),
}

impl<'a> Objective<'a> {
    pub fn decoder(&self) -> Decoder<'a> {
        match self {
            Objective::Plain(d) => *d,
            Objective::Expected(e) => e.decoder,
        }
    }

    fn score(&self, plain: f64, b: &mut Buffers) -> f64 {
        match self {
            Objective::Plain(_) => plain,
            Objective::Expected(e) => e.score_last(&b.scratch, &mut b.slots),
        }
    }

    /// Fitness of `order` with per-task `hints`, decoded from the first
    /// task.
    pub fn full(&self, order: &[usize], hints: &[u8]) -> f64 {
        BUFFERS.with(|b| {
            let b = &mut *b.borrow_mut();
            let plain = self
                .decoder()
                .fitness_of_order(order, hints, &mut b.scratch);
            self.score(plain, b)
        })
    }

    /// Fitness of `order` and `hints`, decoded from `resume`'s snapshots
    /// until it rejoins the base's decode ([`Decoder::fitness_from`]).
    /// `base_fitness` is this objective's fitness of the base order: a
    /// decode that rejoins it has the base's plan, so it is the move's too
    /// (the expected objective then skips its evaluations on the
    /// realisations).
    pub fn from(&self, order: &[usize], hints: &[u8], resume: Resume, base_fitness: f64) -> Eval {
        self.resumed(order, hints, resume, base_fitness, None)
    }

    /// [`Objective::from`] for a search that only takes a move at least as
    /// good as `floor.at_least` (its base's fitness): on the plain
    /// objective a decode stops as soon as it is certain to end below it
    /// ([`Decoder::fitness_from_above`]) and the move's fitness is then
    /// `f64::NEG_INFINITY`. The expected objective is not the decode's
    /// fitness, so its decodes go on as `from`'s.
    pub fn from_above(
        &self,
        order: &[usize],
        hints: &[u8],
        resume: Resume,
        base_fitness: f64,
        floor: Floor,
    ) -> Eval {
        let floor = matches!(self, Objective::Plain(_)).then_some(floor);
        self.resumed(order, hints, resume, base_fitness, floor)
    }

    fn resumed(
        &self,
        order: &[usize],
        hints: &[u8],
        resume: Resume,
        base_fitness: f64,
        floor: Option<Floor>,
    ) -> Eval {
        BUFFERS.with(|b| {
            let b = &mut *b.borrow_mut();
            let d = self.decoder();
            let plain = match floor {
                Some(f) => d.fitness_from_above(order, hints, resume, f, &mut b.scratch),
                None => d.fitness_from(order, hints, resume, &mut b.scratch),
            };
            // A decode stopped below its floor (plain objective only) is
            // its own score: −∞.
            let fitness = if b.scratch.rejoined {
                base_fitness
            } else {
                self.score(plain, b)
            };
            Eval {
                fitness,
                positions: b.scratch.positions,
            }
        })
    }

    /// Re-take `ckpt`, the snapshots of a base order which agrees with
    /// `order` and `hints` outside `first..=last`, for `order`
    /// ([`Decoder::refresh`]); returns the positions decoded. The order's
    /// fitness is not scored again: it is the move's, evaluated before it
    /// was taken (the expected objective would score it on every
    /// realisation once more).
    pub fn refresh(
        &self,
        order: &[usize],
        hints: &[u8],
        (first, last): (usize, usize),
        ckpt: &mut Checkpoints,
    ) -> usize {
        BUFFERS.with(|b| {
            let b = &mut *b.borrow_mut();
            self.decoder()
                .refresh(order, hints, first, last, &mut b.scratch, ckpt);
            b.scratch.positions
        })
    }

    /// Fitness of `order` and `hints` with snapshots every `every`
    /// positions in `out`.
    pub fn checkpoint(
        &self,
        order: &[usize],
        hints: &[u8],
        every: usize,
        out: &mut Checkpoints,
    ) -> f64 {
        BUFFERS.with(|b| {
            let b = &mut *b.borrow_mut();
            let plain = self
                .decoder()
                .checkpoint(order, hints, every, &mut b.scratch, out);
            self.score(plain, b)
        })
    }
}
