//! A rejected alert leaves nothing in the adjuster's caches, so its memory
//! grows with the accepted alerts only, not with every alert of a mission
//! (the soak measured ~25 KiB per alert before); and forgetting changes no
//! decision, route or flown segment.

mod common;

use common::{planned, random_alerts};
use fortune_adjust::{Adjuster, AdjusterConfig, OnlineMethod};
use fortune_model::UavId;
use fortune_model::presets::Preset;
use std::collections::BTreeSet;

fn check(preset: Preset, method: OnlineMethod, seed: u64, n: usize) {
    let (sc, pb, routes) = planned(preset);
    let new = || Adjuster::new(pb, routes.clone(), method, AdjusterConfig::default(), seed);
    let mut lean = new();
    let mut kept = new().keeping_rejected_legs();
    let mut accepted = BTreeSet::new();
    let mut rejected = 0;
    for a in random_alerts(sc, seed, n) {
        let now = a.due_slot(sc.params.t0);
        let d = lean.decide(&a, now);
        assert_eq!(d, kept.decide(&a, now), "alert {a:?}");
        if d.accepted() {
            accepted.insert(a.id.0);
        } else {
            rejected += 1;
        }
        let cached = lean.cached_alerts();
        assert!(
            cached.is_subset(&accepted),
            "rejected alerts still cached: {:?}",
            cached.difference(&accepted).collect::<Vec<_>>()
        );
    }
    for m in 0..pb.n_uav() {
        let u = UavId(m as u32);
        assert_eq!(lean.route(u), kept.route(u));
        assert_eq!(lean.segments_of(u), kept.segments_of(u));
    }
    // Not vacuous: alerts were rejected after legs were laid out for them.
    assert!(
        rejected > 0 && !accepted.is_empty(),
        "{rejected} rejected, {accepted:?}"
    );
    let kept_cached = kept.cached_alerts();
    assert!(
        kept_cached.len() > accepted.len(),
        "the reference caches rejected alerts too: {kept_cached:?}"
    );
}

#[test]
fn rejected_alerts_leave_no_legs_behind_on_s3() {
    check(Preset::S3, OnlineMethod::Greedy, 7, 60);
}

#[test]
fn rejected_alerts_leave_no_legs_behind_for_every_screening_method() {
    for method in [
        OnlineMethod::Dist,
        OnlineMethod::Reward,
        OnlineMethod::Random,
    ] {
        check(Preset::S1, method, 3, 40);
    }
}
