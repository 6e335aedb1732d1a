//! Integration tests: Module C (online adjustment), the fleet executor and
//! the lock-step mission driver.

use fortune_adjust::{
    Adjuster, AdjusterConfig, AlertCheck, Decision, DecisionRecord, OnlineMethod, RejectReason,
    check_alert,
};
use fortune_fleet::mission::{MissionConfig, MissionRecord, run_mission};
use fortune_fleet::{Fleet, UpdateError};
use fortune_model::evaluate::evaluate;
use fortune_model::physics;
use fortune_model::presets::{self, Preset};
use fortune_model::validate::validate;
use fortune_model::{Alert, AlertId, Scenario};
use fortune_plan::opt::Stopping;
use fortune_plan::route::Route;
use fortune_plan::{Method, Problem};

fn small() -> Stopping {
    Stopping {
        max_calls: 600,
        max_generations: 300,
        max_wall: None,
    }
}

fn cfg(offline: Method, online: OnlineMethod, seed: u64) -> MissionConfig {
    MissionConfig {
        offline,
        online,
        seed,
        stop: small(),
        adjuster: AdjusterConfig::default(),
    }
}

fn mission(sc: &Scenario, offline: Method, online: OnlineMethod, seed: u64) -> MissionRecord {
    run_mission(
        sc,
        sc.offline_tasks(),
        &cfg(offline, online, seed),
        &mut |_| {},
    )
    .expect("mission runs")
}

/// The real Basel data (see `fortune-testdata`), required under CI.
fn basel_data(test: &str) -> Option<presets::BaselData> {
    let csv = fortune_testdata::basel_csv(test)?;
    Some(presets::BaselData::from_csv(&csv.series, &csv.flows).expect("Basel data parses"))
}

#[test]
fn every_offline_and_online_combination_flies_without_violation() {
    let mut scenarios: Vec<(Preset, Scenario)> = [
        Preset::S1,
        Preset::S2,
        Preset::S3,
        Preset::Stress,
        Preset::City,
    ]
    .into_iter()
    .map(|p| (p, presets::generate(p, 21, None).unwrap()))
    .collect();
    if let Some(data) = basel_data("every_offline_and_online_combination_flies_without_violation") {
        scenarios.push((
            Preset::Basel,
            presets::generate(Preset::Basel, 21, Some(&data)).unwrap(),
        ));
    }
    for (preset, sc) in scenarios {
        for offline in Method::ALL {
            for online in OnlineMethod::ALL {
                let r = mission(&sc, offline, online, 3);
                let v = validate(&sc, &r.realised);
                assert!(v.is_empty(), "{preset} {offline}+{online}: {}", v[0]);
                assert_eq!(r.metrics.violations, 0);
                // Every alert has exactly one decision with a reason.
                assert_eq!(
                    r.alerts.len(),
                    sc.alerts.len(),
                    "{preset} {offline}+{online}"
                );
                let mut ids: Vec<u32> = r.alerts.iter().map(|a| a.decision.alert.0).collect();
                ids.sort();
                ids.dedup();
                assert_eq!(ids.len(), sc.alerts.len());
                for a in &r.alerts {
                    assert_code_fits(&sc, online, &a.decision, &format!("{preset} {offline}"));
                }
                // An accepted alert was completed in the realised mission:
                // the adjuster protects what it inserted.
                for a in &r.alerts {
                    assert!(
                        !a.decision.accepted() || a.completed,
                        "{preset} {offline}+{online}: alert {} accepted but not completed",
                        a.decision.alert
                    );
                }
                if online == OnlineMethod::None {
                    assert_eq!(r.metrics.accepted, 0);
                    assert!((r.metrics.prc_nr - r.metrics.off_f2).abs() < 1e-9);
                }
            }
        }
    }
}

/// The decision on an alert is the one its circumstances call for: the
/// code of a rejection names the rule that rejected it.
#[track_caller]
fn assert_code_fits(sc: &Scenario, online: OnlineMethod, rec: &DecisionRecord, what: &str) {
    let alert = &sc.alerts[rec.alert.idx()];
    let what = format!("{what}+{online}, alert {}: {rec:?}", rec.alert);
    let check = check_alert(sc, alert, rec.slot);
    match &rec.decision {
        Decision::Accepted { group, delta_j } => {
            assert!(check.is_ok() && online != OnlineMethod::None, "{what}");
            let max = physics::max_collectors(&sc.params) as usize;
            let mut uavs = group.clone();
            uavs.sort();
            uavs.dedup();
            assert!(
                !group.is_empty() && uavs.len() == group.len() && group.len() <= max,
                "{what}: group of 1..={max} distinct UAVs"
            );
            // Only greedy weighs the net benefit; the baselines take the
            // first covering group.
            if online == OnlineMethod::Greedy {
                assert!(*delta_j > 0.0, "{what}");
            }
        }
        Decision::Rejected { code, delta_j } => match code {
            RejectReason::Invalid(c) => assert_eq!(check, Err(c.clone()), "{what}"),
            RejectReason::Disabled => {
                assert!(check.is_ok() && online == OnlineMethod::None, "{what}")
            }
            RejectReason::NotWorthIt => assert!(
                check.is_ok()
                    && online == OnlineMethod::Greedy
                    && delta_j.is_some_and(|dj| dj <= 0.0),
                "{what}"
            ),
            RejectReason::NoFeasibleUav | RejectReason::NoCoveringGroup => assert!(
                check.is_ok() && online != OnlineMethod::None && delta_j.is_none(),
                "{what}"
            ),
            RejectReason::SchemaMismatch | RejectReason::IdConflict => {
                panic!("{what}: a services-only code in an in-process mission")
            }
        },
    }
}

#[test]
fn same_seed_same_record_on_one_and_two_threads() {
    let sc = presets::generate(Preset::S1, 4, None).unwrap();
    for online in [OnlineMethod::Greedy, OnlineMethod::Random] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| mission(&sc, Method::Es2a, online, 9))
        };
        let a = run(1).without_timings();
        let b = run(2).without_timings();
        assert_eq!(a.to_json(), b.to_json(), "{online}");
    }
}

/// A scenario with the given alerts only.
fn with_alerts(preset: Preset, seed: u64, alerts: Vec<Alert>) -> Scenario {
    let mut sc = presets::generate(preset, seed, None).unwrap();
    sc.alerts = alerts
        .into_iter()
        .enumerate()
        .map(|(i, a)| Alert {
            id: AlertId(i as u32),
            ..a
        })
        .collect();
    sc
}

/// An alert 300 m from UAV 0's start depot, at slot `start`.
fn alert_near_depot(sc: &Scenario, start: u32, len: u32, data: f64, reward: f64) -> Alert {
    let d = sc.uavs[0].start;
    let cx = sc.map.width_m / 2.0;
    let cy = sc.map.height_m / 2.0;
    // Step from the depot towards the centre, avoiding buildings.
    let mut best = (cx, cy);
    for k in 1..40 {
        let f = k as f64 / 40.0;
        let (x, y) = (d[0] + (cx - d[0]) * f, d[1] + (cy - d[1]) * f);
        if sc.inside_inflated_footprint(x, y).is_none() && ((x - d[0]).hypot(y - d[1])) >= 200.0 {
            best = (x, y);
            break;
        }
    }
    Alert {
        id: AlertId(0),
        x: best.0,
        y: best.1,
        h: 55.0,
        start,
        end: start + len - 1,
        data_mbit: data,
        reward,
    }
}

#[test]
fn a_worthwhile_alert_is_accepted_and_completed() {
    let base = presets::generate(Preset::S1, 5, None).unwrap();
    let a = alert_near_depot(&base, 0, 10, 30.0, 8.0);
    let sc = with_alerts(Preset::S1, 5, vec![a]);
    let r = mission(&sc, Method::Disg, OnlineMethod::Greedy, 1);
    let rec = &r.alerts[0];
    match &rec.decision.decision {
        Decision::Accepted { group, delta_j } => {
            assert!(!group.is_empty());
            assert!(*delta_j > 0.0);
        }
        d => panic!("expected acceptance, got {d:?}"),
    }
    assert!(rec.completed);
    assert_eq!(r.metrics.f3tsr, Some(1.0));
    assert!(
        r.metrics.prc_nr > r.metrics.off_f2,
        "the alert adds net reward"
    );
    assert_eq!(r.metrics.violations, 0);
}

#[test]
fn an_alert_worth_nothing_is_rejected_for_its_net_benefit() {
    let base = presets::generate(Preset::S1, 5, None).unwrap();
    let a = alert_near_depot(&base, 0, 10, 30.0, 0.0);
    let mut sc = with_alerts(Preset::S1, 5, vec![a]);
    // No completion reward and no quality reward: any flight costs more.
    sc.params.delta_r = 0.0;
    let r = mission(&sc, Method::Disg, OnlineMethod::Greedy, 1);
    match &r.alerts[0].decision.decision {
        Decision::Rejected {
            code: RejectReason::NotWorthIt,
            delta_j: Some(dj),
        } => assert!(*dj <= 0.0),
        d => panic!("expected NotWorthIt, got {d:?}"),
    }
    // The plan is untouched.
    assert!((r.metrics.prc_nr - r.metrics.off_f2).abs() < 1e-9);
}

#[test]
fn infeasible_alerts_are_rejected_with_the_reason() {
    let base = presets::generate(Preset::S1, 5, None).unwrap();
    // Far more data than four UAVs can collect in five slots (4·5·10 Mbit).
    let big = alert_near_depot(&base, 0, 5, 1000.0, 8.0);
    // A one-slot window in the far corner at once: nobody gets there in time.
    let corner = Alert {
        id: AlertId(0),
        x: base.map.width_m / 2.0,
        y: base.map.height_m / 2.0,
        h: 55.0,
        start: 0,
        end: 0,
        data_mbit: 40.0,
        reward: 8.0,
    };
    for (a, want) in [
        (big, RejectReason::NoCoveringGroup),
        (corner, RejectReason::NoFeasibleUav),
    ] {
        let mut sc = with_alerts(Preset::S1, 5, vec![a.clone()]);
        if sc.inside_inflated_footprint(a.x, a.y).is_some() {
            sc.alerts[0].x = 1.0; // keep the scenario valid; the test is on the reason
        }
        let r = mission(&sc, Method::Disg, OnlineMethod::Greedy, 1);
        match &r.alerts[0].decision.decision {
            Decision::Rejected { code, .. } => assert_eq!(*code, want),
            d => panic!("expected {want:?}, got {d:?}"),
        }
    }
}

#[test]
fn a_disabled_adjuster_and_a_past_window_reject_with_their_codes() {
    let base = presets::generate(Preset::S1, 5, None).unwrap();
    // The alert greedy accepts (a_worthwhile_alert_is_accepted_and_completed).
    let a = alert_near_depot(&base, 0, 10, 30.0, 8.0);
    let sc = with_alerts(Preset::S1, 5, vec![a.clone()]);
    let r = mission(&sc, Method::Disg, OnlineMethod::None, 1);
    match &r.alerts[0].decision.decision {
        Decision::Rejected {
            code: RejectReason::Disabled,
            delta_j: None,
        } => {}
        d => panic!("expected Disabled, got {d:?}"),
    }
    // Decided after its window closed, the same alert is invalid, whatever
    // the method.
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let out = fortune_plan::run(&pb, Method::Disg, 1, &small(), &mut |_| {});
    for online in [OnlineMethod::Greedy, OnlineMethod::None] {
        let mut adj = Adjuster::new(
            &pb,
            Route::from_decoded(&pb, &out.decoded),
            online,
            AdjusterConfig::default(),
            1,
        );
        let d = adj.decide(&sc.alerts[0], a.end + 1);
        assert!(
            matches!(
                d.decision,
                Decision::Rejected {
                    code: RejectReason::Invalid(AlertCheck::WindowPast),
                    ..
                }
            ),
            "{online}: {d:?}"
        );
    }
}

#[test]
fn a_big_alert_in_a_short_window_gets_a_cooperative_group() {
    let base = presets::generate(Preset::S1, 5, None).unwrap();
    // 100 Mbit in 6 slots: one UAV collects at most 60.
    let a = alert_near_depot(&base, 0, 8, 100.0, 8.0);
    let sc = with_alerts(Preset::S1, 5, vec![a]);
    let r = mission(&sc, Method::Disg, OnlineMethod::Greedy, 1);
    match &r.alerts[0].decision.decision {
        Decision::Accepted { group, .. } => assert!(group.len() >= 2, "group {group:?}"),
        d => panic!("expected a cooperative acceptance, got {d:?}"),
    }
    assert!(r.alerts[0].completed);
    let ev = evaluate(&sc, &r.realised);
    let task = ev
        .tasks
        .iter()
        .find(|t| matches!(t.target, fortune_model::Target::Alert(_)))
        .unwrap();
    assert!(task.contributors.len() >= 2);
}

#[test]
fn insertions_keep_every_uav_within_its_battery_and_home() {
    let sc = presets::generate(Preset::S3, 8, None).unwrap();
    let r = mission(&sc, Method::Es2a, OnlineMethod::Greedy, 2);
    assert!(r.metrics.accepted > 0, "some alerts accepted on s3");
    let ev = evaluate(&sc, &r.realised);
    for u in &ev.uavs {
        assert!(
            u.energy_j <= sc.uavs[u.uav.idx()].battery_j + 1e-6,
            "uav {} uses {} J",
            u.uav,
            u.energy_j
        );
    }
    assert!(validate(&sc, &r.realised).is_empty());
}

#[test]
fn malformed_alerts_are_rejected_and_the_rest_still_run() {
    let sc = presets::generate(Preset::S1, 6, None).unwrap();
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let out = fortune_plan::run(&pb, Method::Disg, 1, &small(), &mut |_| {});
    let mut adj = Adjuster::new(
        &pb,
        Route::from_decoded(&pb, &out.decoded),
        OnlineMethod::Greedy,
        AdjusterConfig::default(),
        1,
    );
    let good = sc.alerts[0].clone();
    let cases = [
        Alert {
            x: f64::NAN,
            id: AlertId(100),
            ..good.clone()
        },
        Alert {
            x: -5.0,
            id: AlertId(101),
            ..good.clone()
        },
        Alert {
            start: 9,
            end: 3,
            id: AlertId(102),
            ..good.clone()
        },
        Alert {
            start: 1,
            end: 2,
            id: AlertId(103),
            ..good.clone()
        },
    ];
    for a in &cases {
        let d = adj.decide(a, 5);
        assert!(
            matches!(
                d.decision,
                Decision::Rejected {
                    code: RejectReason::Invalid(_),
                    ..
                }
            ),
            "{a:?}: {d:?}"
        );
    }
    // Idempotent by id: deciding the same alert again returns the same record.
    let first = adj.decide(&good, good.start);
    let again = adj.decide(&good, good.start);
    assert_eq!(first, again);
}

#[test]
fn the_fleet_refuses_to_rewrite_the_past() {
    let sc = presets::generate(Preset::S1, 7, None).unwrap();
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let out = fortune_plan::run(&pb, Method::Disg, 1, &small(), &mut |_| {});
    let mut fleet = Fleet::new(&sc, &out.plan);
    let up = &out.plan.uavs[0];
    let mut changed = up.segments.clone();
    changed[0].t1 += 1.0;
    let late_slot = (up.segments[1].t1 / sc.params.dt_s).ceil() as u32 + 1;
    assert!(matches!(
        fleet.apply_update(up.uav, late_slot, changed),
        Err(UpdateError::PastChanged { .. })
    ));
    // The unchanged list is accepted at any slot.
    assert!(
        fleet
            .apply_update(up.uav, late_slot, up.segments.clone())
            .is_ok()
    );
    // The state follows the plan: at the end every UAV that flew has landed
    // at its own end depot and used no more than its battery.
    let st = fleet.state(sc.params.slots);
    for u in &st.uavs {
        if out.plan.uavs.iter().any(|p| p.uav == u.uav) {
            let depot = sc.uavs[u.uav.idx()].end;
            assert!(
                (u.pos[0] - depot[0]).abs() < 1e-6
                    && (u.pos[1] - depot[1]).abs() < 1e-6
                    && u.pos[2].abs() < 1e-6
            );
            assert!(u.energy_left_j >= -1e-6);
        }
    }
}

#[test]
fn a_mission_record_reads_back() {
    let sc = presets::generate(Preset::S1, 2, None).unwrap();
    let r = mission(&sc, Method::Disg, OnlineMethod::Greedy, 1);
    let back: MissionRecord = serde_json::from_str(&r.to_json()).expect("record parses");
    assert_eq!(back.without_timings(), r.without_timings());
}
