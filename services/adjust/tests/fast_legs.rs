//! The adjuster's legs to alerts come from the stops' shortest-path trees
//! and are priced without building profiles; its decisions, routes and
//! flown segments must be exactly those of legs found by A* and laid out in
//! full, for every online method, over random alerts.

use fortune_adjust::{Adjuster, AdjusterConfig, OnlineMethod};
use fortune_model::presets::{self, Preset};
use fortune_model::{Alert, AlertId, Scenario, UavId};
use fortune_plan::opt::Stopping;
use fortune_plan::route::Route;
use fortune_plan::{Method, Problem};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;

/// Scenario, problem and an ES²A plan, made once per preset.
fn planned(preset: Preset) -> &'static (Scenario, Problem, Vec<Route>) {
    static S1: OnceLock<(Scenario, Problem, Vec<Route>)> = OnceLock::new();
    static S3: OnceLock<(Scenario, Problem, Vec<Route>)> = OnceLock::new();
    let cell = if preset == Preset::S3 { &S3 } else { &S1 };
    cell.get_or_init(|| {
        let sc = presets::generate(preset, 1, None).expect("preset");
        let pb = Problem::new(&sc, sc.offline_tasks()).expect("problem");
        let stop = Stopping {
            max_calls: 2_000,
            ..Stopping::default()
        };
        let off = fortune_plan::run(&pb, Method::Es2a, 1, &stop, &mut |_| {});
        let routes = Route::from_decoded(&pb, &off.decoded);
        (sc, pb, routes)
    })
}

/// Alerts anywhere on the map (some inside buildings), over the mission,
/// the scenario's own mixed in; by start slot, as a mission decides them.
fn random_alerts(sc: &Scenario, seed: u64, n: usize) -> Vec<Alert> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p = &sc.params;
    let mut alerts: Vec<Alert> = (0..n)
        .map(|i| {
            let start = rng.random_range(p.t0..p.slots - 10);
            Alert {
                id: AlertId(i as u32),
                x: rng.random_range(0.0..sc.map.width_m),
                y: rng.random_range(0.0..sc.map.height_m),
                h: rng.random_range(p.h_min..p.h_min + 40.0),
                start,
                end: start + rng.random_range(2..12),
                data_mbit: rng.random_range(5.0..200.0),
                reward: rng.random_range(1.0..30.0),
            }
        })
        .collect();
    alerts.extend(sc.alerts.iter().map(|a| Alert {
        id: AlertId(a.id.0 + n as u32),
        ..a.clone()
    }));
    alerts.sort_by_key(|a| (a.start, a.id));
    alerts
}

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
