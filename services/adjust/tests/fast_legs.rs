//! The adjuster's legs to alerts come from the stops' shortest-path trees
//! and are priced without building profiles; its decisions, routes and
//! flown segments must be exactly those of legs found by A* and laid out in
//! full, for every online method, over random alerts.

mod common;

use common::{planned, random_alerts};
use fortune_adjust::{Adjuster, AdjusterConfig, OnlineMethod};
use fortune_model::UavId;
use fortune_model::presets::Preset;
use proptest::prelude::*;

fn check(
    preset: Preset,
    method: OnlineMethod,
    seed: u64,
    n: usize,
) -> Result<usize, TestCaseError> {
    let (sc, pb, routes) = planned(preset);
    let mut fast = Adjuster::new(pb, routes.clone(), method, AdjusterConfig::default(), seed);
    let mut slow = Adjuster::new(pb, routes.clone(), method, AdjusterConfig::default(), seed)
        .with_a_star_legs();
    let mut accepted = 0;
    for a in random_alerts(sc, seed, n) {
        let now = a.due_slot(sc.params.t0);
        let d = fast.decide(&a, now);
        prop_assert_eq!(&d, &slow.decide(&a, now), "alert {:?}", a);
        accepted += usize::from(d.accepted());
    }
    for m in 0..pb.n_uav() {
        let u = UavId(m as u32);
        prop_assert_eq!(fast.route(u), slow.route(u));
        prop_assert_eq!(fast.segments_of(u), slow.segments_of(u));
    }
    Ok(accepted)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn decisions_equal_those_on_a_star_legs(
        s3 in any::<bool>(),
        method in prop::sample::select(vec![
            OnlineMethod::Greedy,
            OnlineMethod::Dist,
            OnlineMethod::Reward,
            OnlineMethod::Random,
        ]),
        seed in any::<u64>(),
    ) {
        let preset = if s3 { Preset::S3 } else { Preset::S1 };
        check(preset, method, seed, 30)?;
    }
}

/// Some alerts are accepted (groups formed, routes changed), so the
/// comparison above covers inserted visits and the legs they fly.
#[test]
fn greedy_accepts_some_random_alerts() {
    let accepted = check(Preset::S3, OnlineMethod::Greedy, 7, 60).expect("same decisions");
    assert!(accepted >= 3, "{accepted} accepted");
}
