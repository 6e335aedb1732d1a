//! The adjuster daemon builds every altitude band's visibility graph and
//! every stop's shortest-path trees before its first decision
//! (`Problem::warm_adhoc_geometry`). That must change no decision, route or
//! segment, and leave a decision nothing to build.

mod common;

use common::{planned, random_alerts};
use fortune_adjust::{Adjuster, AdjusterConfig, OnlineMethod};
use fortune_model::UavId;
use fortune_model::presets::Preset;
use fortune_plan::Problem;

fn check(preset: Preset, method: OnlineMethod, seed: u64, n: usize) {
    let (sc, _, routes) = planned(preset);
    // Fresh problems: the shared one's caches depend on the other tests.
    let cold = Problem::new(sc, sc.offline_tasks()).unwrap();
    let warm = Problem::new(sc, sc.offline_tasks()).unwrap();
    let (graphs, trees) = warm.warm_adhoc_geometry();
    assert!(graphs > 0 && trees > 0, "{graphs} graphs, {trees} trees");
    assert_eq!(
        warm.warm_adhoc_geometry(),
        (0, 0),
        "a second warm-up builds nothing"
    );
    let built = warm.adhoc_geometry_built();
    let new = |pb| Adjuster::new(pb, routes.clone(), method, AdjusterConfig::default(), seed);
    let (mut c, mut w) = (new(&cold), new(&warm));
    for a in random_alerts(sc, seed, n) {
        let now = a.due_slot(sc.params.t0);
        assert_eq!(c.decide(&a, now), w.decide(&a, now), "alert {a:?}");
    }
    for m in 0..routes.len() {
        let u = UavId(m as u32);
        assert_eq!(c.route(u), w.route(u));
        assert_eq!(c.segments_of(u), w.segments_of(u));
    }
    assert_eq!(
        warm.adhoc_geometry_built(),
        built,
        "a decision built geometry"
    );
    // Not vacuous: the cold problem had to build some during the decisions.
    assert!(
        cold.adhoc_geometry_built().1 > 0,
        "the decisions needed no tree"
    );
}

#[test]
fn warming_the_geometry_changes_no_decision_on_s3() {
    check(Preset::S3, OnlineMethod::Greedy, 7, 60);
}

#[test]
fn warming_the_geometry_changes_no_decision_on_city_and_stress() {
    check(Preset::City, OnlineMethod::Greedy, 3, 40);
    check(Preset::Stress, OnlineMethod::Dist, 5, 40);
}
