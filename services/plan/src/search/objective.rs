//! What the search maximises, evaluated on task orders: the decoder's
//! `R_net`, or the expected `R_net` over window realisations. Both are
//! evaluated incrementally from [`Checkpoints`] of the current order.

use crate::decoder::{Checkpoints, Decoder};
use crate::expected::{BUFFERS, Buffers, ExpectedFitness};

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

    /// Fitness of `order` and `hints`, which agree with `base`'s before
    /// position `changed`: decoded from `base`'s last snapshot before that.
    pub fn from(&self, order: &[usize], hints: &[u8], base: &Checkpoints, changed: usize) -> f64 {
        BUFFERS.with(|b| {
            let b = &mut *b.borrow_mut();
            let plain = self
                .decoder()
                .fitness_from(order, hints, base, changed, &mut b.scratch);
            self.score(plain, b)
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
