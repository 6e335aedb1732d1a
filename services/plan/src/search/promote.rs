//! Promote: a task the current order leaves out is moved earlier, ahead of
//! tasks that took the UAVs it needed. The only operator that looks at the
//! decode rather than the order alone: random moves rarely pick one of the
//! few left-out tasks, which are where reward is missing.

use super::edit::Edit;
use super::operator::{Operator, View};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub struct Promote;

impl Operator for Promote {
    fn propose(&self, view: &View, rng: &mut ChaCha8Rng) -> Option<Edit> {
        if view.left_out.is_empty() {
            return None;
        }
        let t = view.left_out[rng.random_range(0..view.left_out.len())];
        let from = view.pos[t];
        if from == 0 {
            return None;
        }
        let to = rng.random_range(0..from);
        Some(Edit::Relocate { from, to })
    }
}
