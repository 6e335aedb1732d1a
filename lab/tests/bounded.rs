//! Bounded work on every input (issue 15): scenarios made by mutating valid
//! preset files at random, extreme values included. Every file that
//! `fortune scenario check` accepts (`Scenario::from_json`) is planned by
//! `disg` and by `es2a` at a small budget and flown by the in-process
//! mission (`fortune mission`) without a panic and within a watchdog's
//! generous limit; every file it refuses is refused with the path of the
//! field. The watchdog asserts termination, not a speed.

use fortune_adjust::{AdjusterConfig, OnlineMethod};
use fortune_fleet::mission::MissionConfig;
use fortune_forecast::ForecasterKind;
use fortune_lab::closed_loop::{ModuleA, Uncertainty, run_mission};
use fortune_model::limits as lim;
use fortune_model::presets::{self, Preset};
use fortune_model::{PoiKind, Scenario};
use fortune_plan::opt::Stopping;
use fortune_plan::{Context, Method, Problem};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// Far above what any accepted case takes on a loaded 2-core CI machine
/// (milliseconds): a case past it is a hang, not a slow run.
/// `FORTUNE_BOUNDED_WATCHDOG_S` changes it.
fn watchdog() -> Duration {
    let s = std::env::var("FORTUNE_BOUNDED_WATCHDOG_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(180);
    Duration::from_secs(s)
}

/// The valid files the mutations start from, made small (a few UAVs, PoIs
/// and alerts) so that each case plans and flies in well under a second.
fn bases() -> &'static [Scenario] {
    static BASES: OnceLock<Vec<Scenario>> = OnceLock::new();
    BASES.get_or_init(|| {
        let mut out = Vec::new();
        for (preset, seed) in [(Preset::S1, 3), (Preset::City, 4)] {
            let mut sc = presets::generate(preset, seed, None).expect("preset");
            sc.uavs.truncate(4);
            sc.pois.truncate(6);
            sc.alerts.truncate(6);
            sc.validate().expect("shrunk preset stays valid");
            out.push(sc);
        }
        out
    })
}

/// Values a mutation writes: the bounds themselves and just inside them
/// (extreme but valid), and far outside (subnormal, huge, negative, zero).
fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => prop::sample::select(vec![
            0.0,
            -0.0,
            -1.0,
            5e-324,
            1e-320,
            1e-300,
            1e-12,
            1e-9,
            1e-6,
            1e-3,
            1e-2,
            0.1,
            0.5,
            1.0,
            2.0,
            5.0,
            60.0,
            149.0,
            1e3,
            1e4,
            1e6,
            1e7,
            1e9,
            1e12,
            1e15,
            1e300,
            f64::MAX,
        ]),
        2 => prop::sample::select(vec![
            lim::DT_S.0,
            lim::DT_S.1,
            lim::MAX_ALTITUDE_M,
            lim::SPEED_M_S.0,
            lim::SPEED_M_S.1,
            lim::V_VERTICAL_M_S.0,
            lim::MAX_DV_M_S.0,
            lim::MAX_DV_M_S.1,
            lim::MIN_SEARCH_STEP_M,
            lim::POWER_COEF.0,
            lim::POWER_COEF.1,
            lim::MAX_WEIGHT,
            lim::MAX_SHAPE,
            1.0 / lim::MAX_SHAPE,
            lim::MAX_DATA_MBIT,
            lim::MIN_DATA_RATE_MBIT,
            lim::MAX_BATTERY_J,
            lim::MAX_COUNT,
            lim::MAX_MAP_M,
        ]),
        1 => -1e6..1e6f64,
    ]
}

fn count() -> impl Strategy<Value = u32> {
    prop::sample::select(vec![
        0,
        1,
        2,
        3,
        5,
        10,
        59,
        199,
        200,
        1000,
        1001,
        100_000,
        100_001,
        u32::MAX,
    ])
}

/// One edit of a scenario: which field (`field`), of which entry (`at`),
/// to what (`x`, or `n` for integers).
#[derive(Clone, Debug)]
struct Mutation {
    field: usize,
    at: usize,
    x: f64,
    n: u32,
}

const FIELDS: usize = 52;

fn mutation() -> impl Strategy<Value = Mutation> {
    (0..FIELDS, 0..64usize, value(), count()).prop_map(|(field, at, x, n)| Mutation {
        field,
        at,
        x,
        n,
    })
}

fn pick<T>(v: &mut [T], at: usize) -> Option<&mut T> {
    let n = v.len();
    if n == 0 { None } else { v.get_mut(at % n) }
}

fn apply(sc: &mut Scenario, m: &Mutation) {
    let (x, n, at) = (m.x, m.n, m.at);
    let p = &mut sc.params;
    match m.field {
        0 => p.slots = n,
        1 => p.dt_s = x,
        2 => p.t0 = n,
        3 => p.h_min = x,
        4 => p.h_max = x,
        5 => p.delta_safe = x,
        6 => {
            if let Some(v) = pick(&mut p.speeds, at) {
                *v = x;
            }
        }
        7 => p.speeds = vec![x],
        // Many levels: up to past the limit.
        8 => p.speeds = (0..(n % 40).max(1)).map(|k| 0.5 + k as f64).collect(),
        9 => p.v_vertical = x,
        10 => p.max_dv_xy = x,
        11 => p.max_dv_h = x,
        12 => p.power.p0_w = x,
        13 => p.power.pi_w = x,
        14 => p.power.u_tip = x,
        15 => p.power.v0 = x,
        16 => p.power.d0 = x,
        17 => p.power.rho_air = x,
        18 => p.power.mass_kg = x,
        19 => p.power.eta = x,
        20 => p.kappa_q = x,
        21 => p.delta_r = x,
        22 => p.eco_eps = x,
        23 => p.eco_lambda = x,
        24 => p.eco_h0 = x,
        25 => p.s_max = n,
        26 => p.risk_lambda = x,
        27 => p.theta_max = x,
        28 => p.gamma1 = x,
        29 => p.gamma2_per_kj = x,
        30 => p.omega = x,
        31 => p.collect_tolerance_m = x,
        32 => p.collect_search_step_m = x,
        33 => sc.map.width_m = x,
        34 => sc.buildings.clear(),
        35 => {
            if let Some(b) = pick(&mut sc.buildings, at) {
                b.height_m = x;
            }
        }
        36 => {
            if let Some(q) = pick(&mut sc.pois, at) {
                q.h_poi = x;
            }
        }
        37 => {
            if let Some(q) = pick(&mut sc.pois, at) {
                q.data_mbit = x;
            }
        }
        38 => {
            if let Some(q) = pick(&mut sc.pois, at) {
                q.reward = x;
            }
        }
        39 => {
            if let Some(u) = pick(&mut sc.uavs, at) {
                u.battery_j = x;
            }
        }
        40 => {
            if let Some(u) = pick(&mut sc.uavs, at) {
                u.data_rate_mbit = x;
            }
        }
        41 => {
            if let Some(u) = pick(&mut sc.uavs, at) {
                u.rho = x;
            }
        }
        42 => {
            if let Some(a) = pick(&mut sc.alerts, at) {
                a.data_mbit = x;
            }
        }
        43 => {
            if let Some(a) = pick(&mut sc.alerts, at) {
                a.end = n;
            }
        }
        44 => {
            if let Some(a) = pick(&mut sc.alerts, at) {
                a.h = x;
            }
        }
        45 => sc.alerts.clear(),
        46 => sc.pois.retain(|q| q.kind == PoiKind::TypeI),
        47 => {
            // Every history count of one Type-II PoI.
            if let Some(o) = sc
                .pois
                .iter_mut()
                .filter_map(|q| q.observations.as_mut())
                .nth(at % 4)
            {
                for d in &mut o.days {
                    d.counts.iter_mut().for_each(|c| *c = x.abs());
                }
            }
        }
        48 => {
            if let Some(o) = sc
                .pois
                .iter_mut()
                .filter_map(|q| q.observations.as_mut())
                .nth(at % 4)
            {
                o.o_star = x;
            }
        }
        49 => {
            if let Some(o) = sc
                .pois
                .iter_mut()
                .filter_map(|q| q.observations.as_mut())
                .nth(at % 4)
            {
                o.days.truncate(n as usize);
            }
        }
        50 => {
            // One collector at a time, the VRP's setting.
            p.s_max = 1;
            p.theta_max = 0.0;
        }
        _ => {
            // Eco and quality terms off.
            p.eco_eps = 0.0;
            p.kappa_q = 0.0;
            p.delta_r = 0.0;
        }
    }
}

/// Plan with disg and es2a, fly the mission; errors the libraries return
/// are fine (they are typed, and the binaries map them to exit codes),
/// panics and hangs are not.
fn plan_and_fly(sc: &Scenario) -> Result<String, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| e.to_string())?;
    pool.install(|| {
        let mut outcome = String::new();
        let stop = Stopping::with_limits(Some(120), None)?;
        match Problem::new(sc, sc.offline_tasks()) {
            Ok(pb) => {
                for method in [Method::Disg, Method::Es2a] {
                    let out = fortune_plan::run_in(
                        &pb,
                        method,
                        1,
                        &stop,
                        Context::default(),
                        &mut |_| {},
                    );
                    outcome.push_str(&format!("{method} {} calls; ", out.decoder_calls));
                }
            }
            Err(e) => outcome.push_str(&format!("planner refused: {e}; ")),
        }
        let forecast = ForecasterKind::default_for(sc);
        // Refusals are typed errors (the binaries exit 2 on them): an
        // outcome, like a plan, not a failure of the property.
        let u =
            match Uncertainty::for_mission(sc, Method::Es2a, Some(forecast), 0, None, stop.clone())
            {
                Ok(u) => u,
                Err(e) => return Ok(format!("{outcome}mission refused: {e}")),
            };
        let ma = match ModuleA::load(u.forecast, None) {
            Ok(m) => m,
            Err(e) => return Ok(format!("{outcome}forecaster refused: {e}")),
        };
        let cfg = MissionConfig {
            offline: Method::Es2a,
            online: OnlineMethod::Greedy,
            seed: 1,
            stop,
            adjuster: AdjusterConfig::default(),
        };
        match run_mission(sc, &cfg, &u, &ma, &mut |_| {}) {
            Ok(rec) => outcome.push_str(&format!(
                "mission: {} alerts, {} violations",
                rec.metrics.alerts, rec.metrics.violations
            )),
            Err(e) => outcome.push_str(&format!("mission refused: {e}")),
        }
        Ok(outcome)
    })
}

/// Run `f` on its own thread; fail on a panic or past the watchdog.
fn within_watchdog(
    what: String,
    f: impl FnOnce() -> Result<String, String> + Send + 'static,
) -> Result<String, TestCaseError> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
        let _ = tx.send(r);
    });
    let limit = watchdog();
    match rx.recv_timeout(limit) {
        Ok(Ok(r)) => r.map_err(|e| TestCaseError::fail(format!("{what}: {e}"))),
        Ok(Err(panic)) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            Err(TestCaseError::fail(format!("{what}: panicked: {msg}")))
        }
        Err(_) => Err(TestCaseError::fail(format!(
            "{what}: no answer after {limit:?} (a hang)"
        ))),
    }
}

#[test]
fn every_scenario_the_check_accepts_is_planned_and_flown_in_bounded_time() {
    let accepted = Arc::new(AtomicUsize::new(0));
    let refused = Arc::new(AtomicUsize::new(0));
    let flown = Arc::new(AtomicUsize::new(0));
    let cases = std::env::var("FORTUNE_BOUNDED_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(512);
    let mut runner = TestRunner::new(Config {
        cases,
        // Shrinking re-runs failing cases; a hang would make it take
        // cases × watchdog.
        max_shrink_iters: 4,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = (0..bases().len(), prop::collection::vec(mutation(), 1..4));
    let (acc, refu, fl) = (
        Arc::clone(&accepted),
        Arc::clone(&refused),
        Arc::clone(&flown),
    );
    let result = runner.run(&strategy, move |(base, muts)| {
        let mut sc = bases()[base].clone();
        for m in &muts {
            apply(&mut sc, m);
        }
        // Through the file, as `fortune scenario check` reads it (a value
        // JSON cannot hold, such as NaN, is a parse error there).
        let text = serde_json::to_string(&sc).unwrap();
        let sc = match Scenario::from_json(&text) {
            Ok(sc) => sc,
            Err(e) => {
                let msg = e.to_string();
                // `path: what`, the path naming the field.
                let path = msg.split(':').next().unwrap_or("");
                prop_assert!(
                    !path.is_empty() && !path.contains(' ') || msg.starts_with("not valid JSON"),
                    "refusal without a field path: {msg}"
                );
                refu.fetch_add(1, Ordering::Relaxed);
                return Ok(());
            }
        };
        acc.fetch_add(1, Ordering::Relaxed);
        let outcome = within_watchdog(format!("{muts:?}"), move || plan_and_fly(&sc))?;
        if std::env::var_os("FORTUNE_BOUNDED_VERBOSE").is_some() {
            eprintln!("{muts:?}\n  -> {outcome}");
        }
        if outcome.contains("mission: ") {
            fl.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (a, r, f) = (
        accepted.load(Ordering::Relaxed),
        refused.load(Ordering::Relaxed),
        flown.load(Ordering::Relaxed),
    );
    eprintln!("{a} mutated scenarios accepted ({f} flown to the end), {r} refused");
    // Both sides must be exercised, or the property says nothing.
    assert!(a >= cases as usize / 4, "only {a} of {cases} accepted");
    assert!(r >= cases as usize / 8, "only {r} of {cases} refused");
    assert!(
        f >= a / 2,
        "only {f} of {a} accepted scenarios flown to the end"
    );
}

/// The values the issue found hanging `fortune plan --method disg` are
/// refused by the check, naming the field.
#[test]
fn the_former_hangs_are_refused_with_their_path() {
    let base = &bases()[0];
    type Edit = Box<dyn Fn(&mut Scenario)>;
    let cases: Vec<(&str, Edit)> = vec![
        (
            "params.speeds[1]",
            Box::new(|s| s.params.speeds[1] = 1e-300),
        ),
        (
            "params.max_dv_xy",
            Box::new(|s| s.params.max_dv_xy = 1e-300),
        ),
        (
            "params.collect_search_step_m",
            Box::new(|s| s.params.collect_search_step_m = 1e-300),
        ),
        (
            "params.collect_search_step_m",
            Box::new(|s| s.params.collect_search_step_m = 1e-320),
        ),
        (
            "params.speeds",
            Box::new(|s| s.params.speeds = vec![1.0; 17]),
        ),
        ("params.s_max", Box::new(|s| s.params.s_max = u32::MAX)),
        ("params.dt_s", Box::new(|s| s.params.dt_s = 1e300)),
    ];
    for (path, edit) in cases {
        let mut sc = base.clone();
        edit(&mut sc);
        let text = serde_json::to_string(&sc).unwrap();
        let e = Scenario::from_json(&text).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{path}: ")), "{path}: {e}");
    }
}
