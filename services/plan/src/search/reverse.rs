//! Reverse: a short run of consecutive tasks in reverse order (2-opt on the
//! order: the later of competing tasks gets the first pick of UAVs).

use super::edit::Edit;
use super::operator::{Operator, View};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The longest run reversed; longer reversals mostly scramble the order.
const MAX_RUN: usize = 8;

pub struct Reverse;

impl Operator for Reverse {
    fn propose(&self, view: &View, rng: &mut ChaCha8Rng) -> Option<Edit> {
        let n = view.len();
        if n < 2 {
            return None;
        }
        let lo = rng.random_range(0..n - 1);
        let hi = (lo + rng.random_range(1..MAX_RUN)).min(n - 1);
        Some(Edit::Reverse { lo, hi })
    }
}
