//! The closed loop in-process (issue 12): deterministic on 1 and 2 threads,
//! no look-ahead (counts not yet seen change nothing), valid realised
//! trajectories, commitments kept, and clear errors for what cannot run.

use fortune_adjust::{AdjusterConfig, OnlineMethod};
use fortune_fleet::mission::{MissionConfig, MissionRecord};
use fortune_forecast::ForecasterKind;
use fortune_lab::UserError;
use fortune_lab::closed_loop::{LoopError, ModuleA, Uncertainty, run_mission};
use fortune_model::presets::{self, Preset};
use fortune_model::{PoiKind, Scenario};
use fortune_plan::Method;
use fortune_plan::opt::Stopping;

fn cfg(seed: u64) -> MissionConfig {
    MissionConfig {
        offline: Method::Ga,
        online: OnlineMethod::Greedy,
        seed,
        stop: Stopping::with_limits(Some(600), None).unwrap(),
        adjuster: AdjusterConfig::default(),
    }
}

fn closed(forecast: ForecasterKind, samples: usize) -> Uncertainty {
    Uncertainty {
        forecast,
        samples,
        replan_every: Some(5),
        replan_stop: Stopping::with_limits(Some(150), None).unwrap(),
        replan_lag: 0,
        peek_steps: 0,
        note: None,
    }
}

fn mission(sc: &Scenario, samples: usize, threads: usize) -> MissionRecord {
    mission_with(sc, ForecasterKind::SeasonalNaive, samples, threads)
}

fn mission_with(
    sc: &Scenario,
    forecast: ForecasterKind,
    samples: usize,
    threads: usize,
) -> MissionRecord {
    mission_u(sc, &closed(forecast, samples), threads)
}

fn mission_u(sc: &Scenario, u: &Uncertainty, threads: usize) -> MissionRecord {
    let ma = ModuleA::load(u.forecast, None).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| run_mission(sc, &cfg(7), u, &ma, &mut |_| {}))
        .unwrap()
}

#[test]
fn closed_loop_missions_are_deterministic_and_valid() {
    let sc = presets::generate(Preset::City, 2, None).unwrap();
    for samples in [0, 8] {
        let one = mission(&sc, samples, 1);
        let two = mission(&sc, samples, 2);
        assert_eq!(one.without_timings(), two.without_timings(), "K={samples}");
        assert_eq!(one.metrics.violations, 0, "K={samples}");
        // A re-plan at every new count after take-off: boundaries 65, 70, …, 195.
        assert_eq!(one.replans.len(), 27, "K={samples}");
        assert!(one.replans.iter().any(|r| !r.changed.is_empty()));
        if samples > 0 {
            // K evaluations per plan scored on the samples (a `fortune`
            // move whose decode rejoins the current plan needs none).
            assert!(
                one.replans
                    .iter()
                    .all(|r| r.evaluations > 0 && r.evaluations % 8 == 0),
                "{:?}",
                one.replans
                    .iter()
                    .map(|r| r.evaluations)
                    .collect::<Vec<_>>()
            );
        } else {
            assert!(one.replans.iter().all(|r| r.evaluations == 0));
        }
        // Every accepted alert is completed by the realised mission.
        for a in one.alerts.iter().filter(|a| a.decision.accepted()) {
            assert!(
                a.completed,
                "accepted alert {} not completed",
                a.decision.alert
            );
        }
    }
}

/// City seed 3, and the same with every Type-II count from step 13 on
/// changed.
fn city_and_perturbed_from_step_13() -> (Scenario, Scenario) {
    let sc = presets::generate(Preset::City, 3, None).unwrap();
    let mut other = sc.clone();
    for p in other.pois.iter_mut().filter(|p| p.kind == PoiKind::TypeII) {
        let obs = p.observations.as_mut().unwrap();
        for c in obs.horizon_counts.as_mut().unwrap().iter_mut().skip(13) {
            *c = (*c * 3.0 + 7.0).round();
        }
    }
    (sc, other)
}

/// The re-plans of `r` at the boundaries in `slots`.
fn replans(
    r: &MissionRecord,
    slots: impl std::ops::RangeBounds<u32>,
) -> Vec<fortune_fleet::machine::ReplanSummary> {
    r.replans
        .iter()
        .filter(|x| slots.contains(&x.slot))
        .cloned()
        .collect()
}

/// Counts the mission has not seen yet cannot change what it did: perturb
/// every count from step 13 on; everything decided up to boundary 65 (the
/// end of step 12, the first re-plan after take-off at 60) is the same, and the Transformer, whose input
/// window ends with the newest counts, re-plans differently after.
#[test]
fn counts_not_yet_seen_change_nothing_before_they_arrive() {
    let (sc, other) = city_and_perturbed_from_step_13();
    for samples in [0, 4] {
        let a = mission_with(&sc, ForecasterKind::Transformer, samples, 2);
        let b = mission_with(&other, ForecasterKind::Transformer, samples, 2);
        assert_eq!(replans(&a, ..=65), replans(&b, ..=65), "K={samples}");
        assert_ne!(
            replans(&a, 66..),
            replans(&b, 66..),
            "K={samples}: the perturbation is seen later"
        );
    }
}

/// The diagnostic look-ahead (`--peek-steps 1`) shows each re-plan the
/// next step's count too: the same perturbation from step 13 then reaches
/// the re-plan at boundary 65 (and the product's missions never peek).
#[test]
fn peeking_one_step_shows_the_re_plans_one_step_more() {
    let (sc, other) = city_and_perturbed_from_step_13();
    let peek = Uncertainty {
        peek_steps: 1,
        ..closed(ForecasterKind::Transformer, 0)
    };
    let (a, b) = (mission_u(&sc, &peek, 2), mission_u(&other, &peek, 2));
    assert_ne!(
        replans(&a, ..=65),
        replans(&b, ..=65),
        "the peeked count is seen at 65"
    );
    assert_ne!(
        a.without_timings(),
        mission_u(&sc, &closed(ForecasterKind::Transformer, 0), 2).without_timings(),
        "peeking changes the mission"
    );
    let u =
        Uncertainty::for_mission(&sc, Method::Es2a, None, 0, None, Stopping::default()).unwrap();
    assert_eq!(u.peek_steps, 0);
}

#[test]
fn closed_loop_without_replay_counts_is_a_clear_error() {
    let mut sc = presets::generate(Preset::City, 1, None).unwrap();
    for p in sc.pois.iter_mut() {
        if let Some(o) = p.observations.as_mut() {
            o.horizon_counts = None;
        }
    }
    let e = Uncertainty::for_mission(
        &sc,
        Method::Es2a,
        Some(ForecasterKind::SeasonalNaive),
        0,
        Some(5),
        Stopping::default(),
    )
    .unwrap_err();
    assert!(matches!(e, LoopError::NoReplayCounts(_)));
    assert!(e.is_bad_input());
    assert!(e.to_string().contains("horizon_counts"), "{e}");
    // By default it plans once.
    let u =
        Uncertainty::for_mission(&sc, Method::Es2a, None, 0, None, Stopping::default()).unwrap();
    assert_eq!((u.replan_every, u.note), (None, None));
    // With the counts to replay, it re-plans at every new count by default
    // (and `0` plans once).
    let city = presets::generate(Preset::City, 1, None).unwrap();
    let u =
        Uncertainty::for_mission(&city, Method::Es2a, None, 0, None, Stopping::default()).unwrap();
    assert_eq!(u.replan_every, Some(5));
    let u = Uncertainty::for_mission(&city, Method::Es2a, None, 0, Some(0), Stopping::default())
        .unwrap();
    assert_eq!(u.replan_every, None);
    // A planner that sees the truth has nothing to re-plan from.
    let u = Uncertainty::for_mission(&city, Method::Pureon, None, 0, None, Stopping::default())
        .unwrap();
    assert_eq!(u.replan_every, None);
    // Scenarios without histories plan on the truth: no loop, no note.
    let s1 = presets::generate(Preset::S1, 1, None).unwrap();
    let u =
        Uncertainty::for_mission(&s1, Method::Es2a, None, 0, None, Stopping::default()).unwrap();
    assert_eq!(
        (u.forecast, u.replan_every, u.note),
        (ForecasterKind::Oracle, None, None)
    );
}
