//! Shared by the adjuster's integration tests: planned fleets and random
//! alerts.

use fortune_model::presets::{self, Preset};
use fortune_model::{Alert, AlertId, Scenario};
use fortune_plan::opt::Stopping;
use fortune_plan::route::Route;
use fortune_plan::{Method, Problem};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;

type Planned = (Scenario, Problem, Vec<Route>);

/// Scenario (seed 1), problem and an ES²A plan, made once per preset.
pub fn planned(preset: Preset) -> &'static Planned {
    static CELLS: [OnceLock<Planned>; 5] = [const { OnceLock::new() }; 5];
    let cell = &CELLS[match preset {
        Preset::S1 => 0,
        Preset::S3 => 1,
        Preset::Stress => 2,
        Preset::City => 3,
        // Presets no test uses share the last cell.
        _ => 4,
    }];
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
pub fn random_alerts(sc: &Scenario, seed: u64, n: usize) -> Vec<Alert> {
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
