//! Block (or-opt): a run of two to four consecutive tasks moved together,
//! keeping their order, so that a chain one UAV flies well stays a chain.

use super::edit::Edit;
use super::operator::{Operator, View, partner};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub struct Block;

impl Operator for Block {
    fn propose(&self, view: &View, rng: &mut ChaCha8Rng) -> Option<Edit> {
        let n = view.len();
        if n < 3 {
            return None;
        }
        let len = rng.random_range(2..=4usize.min(n - 1));
        let from = rng.random_range(0..=n - len);
        let to = partner(view, from, rng).min(n - len);
        let e = Edit::Block { from, len, to };
        e.is_valid(n).then_some(e)
    }
}
