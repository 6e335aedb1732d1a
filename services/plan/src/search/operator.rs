//! The local search's move operators: one trait, one file per operator,
//! and the registry of them as an enum.

use super::edit::Edit;
use super::{block, promote, reassign, relocate, reverse, swap};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// What an operator may look at to propose a move on the current order.
pub struct View<'a> {
    /// The current task order.
    pub order: &'a [usize],
    /// `pos[task]`: the position of `task` in `order`.
    pub pos: &'a [usize],
    /// Per task: does the current order's decode complete it?
    pub assigned: &'a [bool],
    /// The tasks the current order's decode leaves out.
    pub left_out: &'a [usize],
    /// Per task: its hint (empty: the decoder takes no hints).
    pub hints: &'a [u8],
    /// Per task: its window's first slot (tasks with close starts compete
    /// for the same UAVs, so orders between them matter most).
    pub start: &'a [u32],
}

impl View<'_> {
    pub fn len(&self) -> usize {
        self.order.len()
    }

    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }
}

/// A move operator on task orders. Proposals are random draws from the
/// operator's neighbourhood; `None` when it has no move on this order.
pub trait Operator {
    fn propose(&self, view: &View, rng: &mut ChaCha8Rng) -> Option<Edit>;
}

/// The registry of operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OperatorKind {
    Relocate,
    Swap,
    Reverse,
    Block,
    Promote,
    Reassign,
}

impl OperatorKind {
    pub const ALL: [OperatorKind; 6] = [
        OperatorKind::Relocate,
        OperatorKind::Swap,
        OperatorKind::Reverse,
        OperatorKind::Block,
        OperatorKind::Promote,
        OperatorKind::Reassign,
    ];

    pub fn name(self) -> &'static str {
        match self {
            OperatorKind::Relocate => "relocate",
            OperatorKind::Swap => "swap",
            OperatorKind::Reverse => "reverse",
            OperatorKind::Block => "block",
            OperatorKind::Promote => "promote",
            OperatorKind::Reassign => "reassign",
        }
    }

    pub fn operator(self) -> &'static dyn Operator {
        match self {
            OperatorKind::Relocate => &relocate::Relocate,
            OperatorKind::Swap => &swap::Swap,
            OperatorKind::Reverse => &reverse::Reverse,
            OperatorKind::Block => &block::Block,
            OperatorKind::Promote => &promote::Promote,
            OperatorKind::Reassign => &reassign::Reassign,
        }
    }
}

/// A second position for a move from `i`: half the time anywhere, half the
/// time among the positions of the tasks whose windows start closest to
/// that of the task at `i` (found by sampling a few and keeping the
/// closest), since those are the tasks it competes with for UAVs.
pub(crate) fn partner(view: &View, i: usize, rng: &mut ChaCha8Rng) -> usize {
    let n = view.len();
    if rng.random::<bool>() {
        return rng.random_range(0..n);
    }
    let s = view.start[view.order[i]];
    let mut best = rng.random_range(0..n);
    for _ in 0..3 {
        let j = rng.random_range(0..n);
        if view.start[view.order[j]].abs_diff(s) < view.start[view.order[best]].abs_diff(s) {
            best = j;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Every operator proposes only valid edits, on orders of every size.
    #[test]
    fn operators_propose_valid_edits() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for n in 0..12usize {
            let order: Vec<usize> = (0..n).rev().collect();
            let mut pos = vec![0; n];
            for (p, &t) in order.iter().enumerate() {
                pos[t] = p;
            }
            let assigned: Vec<bool> = (0..n).map(|t| t % 3 != 0).collect();
            let left_out: Vec<usize> = (0..n).filter(|&t| !assigned[t]).collect();
            let hints: Vec<u8> = (0..n).map(|t| (t % 3) as u8).collect();
            let start: Vec<u32> = (0..n as u32).map(|t| (t * 7) % 11).collect();
            let view = View {
                order: &order,
                pos: &pos,
                assigned: &assigned,
                left_out: &left_out,
                hints: &hints,
                start: &start,
            };
            for kind in OperatorKind::ALL {
                for _ in 0..200 {
                    if let Some(e) = kind.operator().propose(&view, &mut rng) {
                        assert!(e.is_valid(n), "{} proposed {e:?} for n = {n}", kind.name());
                    }
                }
            }
        }
    }
}
