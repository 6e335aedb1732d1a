//! Relocate: one task to another place in the order (an insertion move:
//! it is considered before or after the tasks it competes with).

use super::edit::Edit;
use super::operator::{Operator, View, partner};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

pub struct Relocate;

impl Operator for Relocate {
    fn propose(&self, view: &View, rng: &mut ChaCha8Rng) -> Option<Edit> {
        let n = view.len();
        if n < 2 {
            return None;
        }
        let from = rng.random_range(0..n);
        let to = partner(view, from, rng);
        let e = Edit::Relocate { from, to };
        e.is_valid(n).then_some(e)
    }
}
