//! Reassign: a task's group is led by another of its ranked UAVs than now
//! (the cheapest, the second, the third): the exchange of a task between
//! UAVs, which no change of the order alone can make when one UAV is the
//! cheapest for a task at every turn it could get.

use super::edit::Edit;
use super::operator::{Operator, View};
use crate::decoder::HINT_LEVELS;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub struct Reassign;

impl Operator for Reassign {
    fn propose(&self, view: &View, rng: &mut ChaCha8Rng) -> Option<Edit> {
        let n = view.len();
        if n == 0 || view.hints.len() != n {
            return None;
        }
        let pos = rng.random_range(0..n);
        let now = view.hints[view.order[pos]];
        let hint = (now + rng.random_range(1..HINT_LEVELS)) % HINT_LEVELS;
        Some(Edit::Hint { pos, hint })
    }
}
