//! Swap: two tasks trade places in the order (each takes the other's turn
//! at the fleet).

use super::edit::Edit;
use super::operator::{Operator, View, partner};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub struct Swap;

impl Operator for Swap {
    fn propose(&self, view: &View, rng: &mut ChaCha8Rng) -> Option<Edit> {
        let n = view.len();
        if n < 2 {
            return None;
        }
        let a = rng.random_range(0..n);
        let b = partner(view, a, rng);
        let e = Edit::Swap { a, b };
        e.is_valid(n).then_some(e)
    }
}
