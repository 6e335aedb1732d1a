//! The screen by bounds discards UAVs before their legs are laid out. It
//! must never discard one the exact search would keep: every discarded UAV
//! is checked exactly (its one-slot trial is infeasible), and decisions,
//! routes and flown segments equal those without the screen, over random
//! alerts, on several presets, for every online method that screens.

mod common;

use common::{planned, random_alerts};
use fortune_adjust::{Adjuster, AdjusterConfig, OnlineMethod};
use fortune_model::UavId;
use fortune_model::presets::Preset;
use proptest::prelude::*;

/// Decide `n` random alerts with the screen, without it, and with every
/// discarded UAV checked exactly; returns (discarded, accepted).
fn check(
    preset: Preset,
    method: OnlineMethod,
    seed: u64,
    n: usize,
) -> Result<(usize, usize), TestCaseError> {
    let (sc, pb, routes) = planned(preset);
    let new = |routes: &Vec<_>| {
        Adjuster::new(pb, routes.clone(), method, AdjusterConfig::default(), seed)
    };
    let mut screened = new(routes);
    let mut exact = new(routes).without_pruning();
    let mut audited = new(routes).with_prune_audit();
    let mut accepted = 0;
    for a in random_alerts(sc, seed, n) {
        let now = a.due_slot(sc.params.t0);
        let d = screened.decide(&a, now);
        prop_assert_eq!(&d, &exact.decide(&a, now), "alert {:?}", a);
        prop_assert_eq!(&d, &audited.decide(&a, now), "alert {:?}", a);
        accepted += usize::from(d.accepted());
    }
    for m in 0..pb.n_uav() {
        let u = UavId(m as u32);
        prop_assert_eq!(screened.route(u), exact.route(u));
        prop_assert_eq!(screened.segments_of(u), exact.segments_of(u));
    }
    let audit = audited.prune_audit().expect("audit on");
    prop_assert_eq!(audit.checked, audit.pruned);
    prop_assert_eq!(
        audit.wrongly_pruned,
        0,
        "{} of {} discarded UAVs could take the alert",
        audit.wrongly_pruned,
        audit.pruned
    );
    Ok((audit.pruned, accepted))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn the_screen_never_discards_a_uav_the_exact_search_keeps(
        preset in prop::sample::select(vec![Preset::S1, Preset::S3, Preset::Stress, Preset::City]),
        method in prop::sample::select(vec![
            OnlineMethod::Greedy,
            OnlineMethod::Dist,
            OnlineMethod::Reward,
            OnlineMethod::Random,
        ]),
        seed in any::<u64>(),
    ) {
        check(preset, method, seed, 30)?;
    }
}

/// The screen does discard UAVs (the property above is not vacuous), and
/// alerts still get accepted with it.
#[test]
fn the_screen_discards_many_uavs_on_s3() {
    let (pruned, accepted) =
        check(Preset::S3, OnlineMethod::Greedy, 7, 60).expect("same decisions");
    eprintln!("s3 greedy: {pruned} UAVs discarded, {accepted} alerts accepted");
    assert!(pruned >= 60, "{pruned} discarded");
    assert!(accepted >= 3, "{accepted} accepted");
}

/// A UAV whose next visit would be dropped after the alert: the screen may
/// not count on that visit (found by the property above when the screen
/// took every next visit as kept).
#[test]
fn a_uav_that_would_drop_its_next_visit_is_not_discarded() {
    check(
        Preset::S1,
        OnlineMethod::Greedy,
        11_204_376_910_458_157_900,
        30,
    )
    .expect("sound screen");
}
