//! A change to a task order (or to one task's hint), as the operators
//! propose it. An edit only
//! says which positions move; applying it and knowing the first position
//! it changes is all the search needs (the decoder resumes from there).

/// One move on a task order (a permutation of the problem's tasks).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Edit {
    /// The task at `from` moves to position `to` (positions after the
    /// removal), the others keep their relative order.
    Relocate { from: usize, to: usize },
    /// The tasks at `a` and `b` trade places.
    Swap { a: usize, b: usize },
    /// The positions `lo..=hi` are reversed.
    Reverse { lo: usize, hi: usize },
    /// The `len` tasks from `from` move, in their order, to start at `to`
    /// (`to + len ≤ n`).
    Block { from: usize, len: usize, to: usize },
    /// The task at `pos` gets the hint `hint` (which ranked UAV leads its
    /// group, [`crate::decoder::Choice::Hinted`]); the order stays.
    Hint { pos: usize, hint: u8 },
}

impl Edit {
    /// The first position whose task the edit changes.
    pub fn first_changed(&self) -> usize {
        match *self {
            Edit::Relocate { from, to } => from.min(to),
            Edit::Swap { a, b } => a.min(b),
            Edit::Reverse { lo, .. } => lo,
            Edit::Block { from, to, .. } => from.min(to),
            Edit::Hint { pos, .. } => pos,
        }
    }

    /// The last position whose task (or hint) the edit changes: the order
    /// after it is the same, so a decode that has rejoined the unchanged
    /// order's past it can stop.
    pub fn last_changed(&self) -> usize {
        match *self {
            Edit::Relocate { from, to } => from.max(to),
            Edit::Swap { a, b } => a.max(b),
            Edit::Reverse { hi, .. } => hi,
            Edit::Block { from, len, to } => from.max(to) + len - 1,
            Edit::Hint { pos, .. } => pos,
        }
    }

    /// Where a decode of the edited order may resume from `base`, the
    /// snapshots of the order before the edit.
    pub fn resume<'a>(&self, base: &'a crate::decoder::Checkpoints) -> crate::decoder::Resume<'a> {
        crate::decoder::Resume {
            base,
            first: self.first_changed(),
            last: self.last_changed(),
        }
    }

    /// Does the edit fit an order of `n` tasks and change it?
    pub fn is_valid(&self, n: usize) -> bool {
        match *self {
            Edit::Relocate { from, to } => from < n && to < n && from != to,
            Edit::Swap { a, b } => a < n && b < n && a != b,
            Edit::Reverse { lo, hi } => lo < hi && hi < n,
            Edit::Block { from, len, to } => {
                len >= 1 && from + len <= n && to + len <= n && from != to
            }
            Edit::Hint { pos, hint } => pos < n && hint < crate::decoder::HINT_LEVELS,
        }
    }

    /// Apply the edit in place to an order and its per-task hints (empty:
    /// not hinted; a hint edit then does nothing). Panics on an invalid
    /// edit (operators only propose valid ones; see [`Edit::is_valid`]).
    pub fn apply(&self, order: &mut [usize], hints: &mut [u8]) {
        match *self {
            Edit::Hint { pos, hint } => {
                if let Some(h) = hints.get_mut(order[pos]) {
                    *h = hint;
                }
            }
            Edit::Relocate { from, to } if from < to => order[from..=to].rotate_left(1),
            Edit::Relocate { from, to } => order[to..=from].rotate_right(1),
            Edit::Swap { a, b } => order.swap(a, b),
            Edit::Reverse { lo, hi } => order[lo..=hi].reverse(),
            Edit::Block { from, len, to } if to < from => order[to..from + len].rotate_right(len),
            Edit::Block { from, len, to } => order[from..to + len].rotate_left(len),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The naive meaning of each edit, to check the in-place rotations.
    fn naive(e: Edit, order: &[usize]) -> Vec<usize> {
        let mut v = order.to_vec();
        match e {
            Edit::Relocate { from, to } => {
                let t = v.remove(from);
                v.insert(to, t);
            }
            Edit::Swap { a, b } => v.swap(a, b),
            Edit::Reverse { lo, hi } => v[lo..=hi].reverse(),
            Edit::Block { from, len, to } => {
                let block: Vec<usize> = v.drain(from..from + len).collect();
                for (i, t) in block.into_iter().enumerate() {
                    v.insert(to + i, t);
                }
            }
            Edit::Hint { .. } => {}
        }
        v
    }

    fn edit(n: usize) -> impl Strategy<Value = Edit> {
        let p = 0..n;
        prop_oneof![
            (p.clone(), p.clone()).prop_map(|(from, to)| Edit::Relocate { from, to }),
            (p.clone(), p.clone()).prop_map(|(a, b)| Edit::Swap { a, b }),
            (p.clone(), p.clone()).prop_map(|(lo, hi)| Edit::Reverse { lo, hi }),
            (p.clone(), 1..5usize, p.clone()).prop_map(|(from, len, to)| Edit::Block {
                from,
                len,
                to
            }),
            (p, 0..crate::decoder::HINT_LEVELS).prop_map(|(pos, hint)| Edit::Hint { pos, hint }),
        ]
    }

    proptest! {
        /// Applying an edit is the naive remove/insert, keeps a permutation,
        /// and leaves every position before `first_changed` and after
        /// `last_changed` alone.
        #[test]
        fn edits_are_permutations_changing_nothing_outside_first_to_last_changed(
            n in 2usize..40,
            e in edit(40),
        ) {
            prop_assume!(e.is_valid(n));
            let order: Vec<usize> = (0..n).rev().collect();
            let hints = vec![0u8; n];
            let mut got = order.clone();
            let mut got_hints = hints.clone();
            e.apply(&mut got, &mut got_hints);
            prop_assert_eq!(&got, &naive(e, &order));
            let f = e.first_changed();
            prop_assert_eq!(&got[..f], &order[..f]);
            let l = e.last_changed();
            prop_assert!(f <= l && l < n);
            prop_assert_eq!(&got[l + 1..], &order[l + 1..]);
            // Only the tasks at `f..=l` may see a new hint.
            for &t in order[..f].iter().chain(&order[l + 1..]) {
                prop_assert_eq!(got_hints[t], 0);
            }
            if !matches!(e, Edit::Hint { .. }) {
                prop_assert_ne!(got[l], order[l]);
            }
            match e {
                Edit::Hint { hint, .. } => prop_assert_eq!(got_hints[order[f]], hint),
                _ => {
                    prop_assert_ne!(got[f], order[f]);
                    prop_assert_eq!(&got_hints, &hints);
                }
            }
            let mut sorted = got.clone();
            sorted.sort();
            prop_assert_eq!(sorted, (0..n).collect::<Vec<_>>());
        }
    }
}
