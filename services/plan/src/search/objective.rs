//! What the search maximises, evaluated on task orders: the decoder's
//! `R_net`, or the expected `R_net` over window realisations. Both are
//! evaluated incrementally from [`Checkpoints`] of the current order.

use crate::decoder::{Checkpoints, Decoder, Resume, Scratch};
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
        self.resumed(base_fitness, |dec, scratch| {
            dec.fitness_from(order, hints, resume, scratch)
        })
    }

    /// Re-take `ckpt`, the snapshots of a base order whose fitness is
    /// `base_fitness` and which agrees with `order` and `hints` outside
    /// `first..=last`, for `order` ([`Decoder::refresh`]): the fitness and
    /// snapshots of [`Objective::checkpoint`], at the cost of a move's
    /// evaluation.
    pub fn refresh(
        &self,
        order: &[usize],
        hints: &[u8],
        (first, last): (usize, usize),
        base_fitness: f64,
        ckpt: &mut Checkpoints,
    ) -> Eval {
        self.resumed(base_fitness, |dec, scratch| {
            dec.refresh(order, hints, first, last, scratch, ckpt)
        })
    }

    /// A decode resumed from a base order's snapshots (`decode` runs it):
    /// one that rejoins the base's has its plan, so its fitness is
    /// `base_fitness` (the expected objective then skips the realisations).
    fn resumed(
        &self,
        base_fitness: f64,
        decode: impl FnOnce(&Decoder<'a>, &mut Scratch) -> f64,
    ) -> Eval {
        BUFFERS.with(|b| {
            let b = &mut *b.borrow_mut();
            let plain = decode(&self.decoder(), &mut b.scratch);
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
