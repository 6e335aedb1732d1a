//! Integration tests of fortune-plan (Module B). Every decoded plan must
//! pass the independent validator with no violation, and the decoder's
//! fitness must equal the evaluator's `R_net` of the plan it builds — over
//! random scenarios (preset seeds, batteries, take-off slots) and random
//! priority vectors. Same seed ⇒ same plan on 1 and 2 threads. ES²A must
//! beat random search; only PureOn ignores forecast windows.

use fortune_model::Scenario;
use fortune_model::evaluate::evaluate;
use fortune_model::presets::{self, Preset};
use fortune_model::validate::validate;
use fortune_plan::decoder::{Decoder, DecoderConfig, Scratch};
use fortune_plan::opt::Stopping;
use fortune_plan::route::build_plan;
use fortune_plan::{Method, Problem, decoder_config, planning_tasks};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn scenario(preset: Preset, seed: u64) -> Scenario {
    presets::generate(preset, seed, None).expect("preset generates")
}

fn check_decoded(sc: &Scenario, problem: &Problem, config: DecoderConfig, priority: &[f64]) {
    let dec = Decoder::new(problem, config);
    let mut scratch = Scratch::default();
    let d = dec.decode(priority, &mut scratch);
    let plan = build_plan(problem, &d, "test", None);
    plan.check(sc)
        .expect("decoder plans are structurally valid");
    let v = validate(sc, &plan);
    assert!(v.is_empty(), "{} violations, first: {}", v.len(), v[0]);
    let ev = evaluate(sc, &plan);
    assert!(
        (ev.r_net - d.fitness).abs() < 1e-6,
        "decoder fitness {} != evaluator R_net {}",
        d.fitness,
        ev.r_net
    );
    // Planning on the true windows: what the decoder assigns is exactly what
    // the evaluator finds completed.
    for (t, o) in ev.tasks.iter().take(problem.tasks.len()).enumerate() {
        assert_eq!(
            d.assigned[t], o.completed,
            "task {t}: assigned {} completed {}",
            d.assigned[t], o.completed
        );
    }
    // Energy per UAV agrees too.
    for u in &ev.uavs {
        let de = d.energy_j[u.uav.idx()];
        assert!(
            (de - u.energy_j).abs() < 1e-6 * u.energy_j.max(1.0),
            "uav {}: {de} vs {}",
            u.uav,
            u.energy_j
        );
    }
}

fn preset_strategy() -> impl Strategy<Value = Preset> {
    prop_oneof![
        Just(Preset::S1),
        Just(Preset::S2),
        Just(Preset::City),
        Just(Preset::Stress)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn decoded_plans_are_valid_and_scored_exactly(
        preset in preset_strategy(),
        seed in 0u64..10_000,
        battery_kj in 60.0f64..400.0,
        t0 in 0u32..40,
        priorities in prop::collection::vec(prop::collection::vec(0.0f64..1.0, 200), 3),
    ) {
        let mut sc = scenario(preset, seed);
        for u in &mut sc.uavs {
            u.battery_j = battery_kj * 1000.0;
        }
        sc.params.t0 = sc.params.t0.max(t0);
        sc.validate().expect("still a valid scenario");
        let problem = Problem::new(&sc, sc.offline_tasks()).unwrap();
        let n = problem.tasks.len();
        for pr in &priorities {
            check_decoded(&sc, &problem, DecoderConfig::ES2A, &pr[..n.min(pr.len())]);
        }
        check_decoded(&sc, &problem, decoder_config(Method::Disg), &[]);
        check_decoded(&sc, &problem, decoder_config(Method::Pureon), &[]);
    }
}

fn small_budget() -> Stopping {
    Stopping {
        max_calls: 600,
        max_generations: 300,
        max_wall: None,
    }
}

#[test]
fn every_method_on_every_preset_has_no_violation() {
    for preset in [
        Preset::S1,
        Preset::S2,
        Preset::S3,
        Preset::Stress,
        Preset::City,
    ] {
        let sc = scenario(preset, 11);
        let problem = Problem::new(&sc, sc.offline_tasks()).unwrap();
        for method in Method::ALL {
            let out = fortune_plan::run(&problem, method, 5, &small_budget(), &mut |_| {});
            let v = validate(&sc, &out.plan);
            assert!(v.is_empty(), "{preset} {method}: {}", v[0]);
            let ev = evaluate(&sc, &out.plan);
            assert!((ev.r_net - out.fitness).abs() < 1e-6, "{preset} {method}");
            if method.is_population() {
                assert!(
                    out.decoder_calls <= 600 && out.decoder_calls >= 550,
                    "{method}: {} calls",
                    out.decoder_calls
                );
            }
        }
    }
}

#[test]
fn same_seed_same_plan_on_one_and_two_threads() {
    let sc = scenario(Preset::S1, 3);
    let problem = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let stop = Stopping {
        max_calls: 1500,
        ..Stopping::default()
    };
    for method in [Method::Es2a, Method::Ssa, Method::Ga, Method::Pso] {
        let run_with = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| fortune_plan::run(&problem, method, 42, &stop, &mut |_| {}))
        };
        let a = run_with(1);
        let b = run_with(2);
        assert_eq!(a.plan.to_json(), b.plan.to_json(), "{method}");
        assert_eq!(a.trace, b.trace, "{method}");
        let c = run_with(2);
        assert_eq!(b.priority, c.priority, "{method}");
    }
}

/// Best decoder fitness (ES²A's decoder) of `calls` uniform random priority
/// vectors: what a search without any update rule finds.
fn random_search(problem: &Problem, calls: u64, seed: u64) -> f64 {
    let dec = Decoder::new(problem, DecoderConfig::ES2A);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut scratch = Scratch::default();
    let mut x = vec![0.0; problem.tasks.len()];
    (0..calls)
        .map(|_| {
            x.iter_mut().for_each(|v| *v = rng.random());
            dec.fitness(&x, &mut scratch)
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn es2a_beats_its_initial_population_and_random_search() {
    // On the stress preset random priorities leave a wide gap to good plans:
    // ES²A's moves must close part of it, where its initial population and
    // random search at the same number of decoder calls do not.
    let sc = scenario(Preset::Stress, 4);
    let problem = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let stop = Stopping::default();
    for seed in 1..=3 {
        let out = fortune_plan::run(&problem, Method::Es2a, seed, &stop, &mut |_| {});
        let initial = out.trace[0].best;
        let random = random_search(&problem, out.decoder_calls, seed);
        eprintln!(
            "seed {seed}: initial {initial:.4}, random search {random:.4}, ES²A {:.4}",
            out.fitness
        );
        assert!(
            out.fitness > initial,
            "seed {seed}: ES²A {} never improved on its initial population",
            out.fitness
        );
        assert!(
            out.fitness > random,
            "seed {seed}: ES²A {} no better than random search {random} at {} calls",
            out.fitness,
            out.decoder_calls
        );
    }
}

#[test]
fn a_uav_that_cannot_reach_home_is_not_used() {
    // With a tiny battery nobody can fly: the plan is empty and valid.
    let mut sc = scenario(Preset::S1, 2);
    for u in &mut sc.uavs {
        u.battery_j = 1000.0;
    }
    let problem = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let out = fortune_plan::run(&problem, Method::Disg, 1, &small_budget(), &mut |_| {});
    assert!(out.plan.uavs.is_empty());
    assert_eq!(out.fitness, 0.0);
}

#[test]
fn forecast_windows_replace_only_type_ii_tasks() {
    use fortune_model::{PoiKind, TaskKind};
    let sc = scenario(Preset::City, 1);
    let n_type1 = sc.pois.iter().filter(|p| p.kind == PoiKind::TypeI).count();
    // No Type-II windows given: every Type-I task is still there, no Type-II.
    let none = sc.tasks_with_windows(&[]);
    assert_eq!(none.len(), n_type1);
    assert!(none.iter().all(|t| t.kind == TaskKind::TypeI));
    // The true windows reproduce the offline tasks.
    let truth: Vec<_> = sc.pois.iter().map(|p| (p.id, p.windows.clone())).collect();
    assert_eq!(sc.tasks_with_windows(&truth), sc.offline_tasks());
    // Planning on shifted windows is still valid, and scored on the true ones.
    let shifted: Vec<_> = sc
        .pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .map(|p| {
            (
                p.id,
                p.windows
                    .iter()
                    .map(|[s, e]| [s + 10, (e + 10).min(199)])
                    .collect(),
            )
        })
        .collect();
    let problem = Problem::new(&sc, sc.tasks_with_windows(&shifted)).unwrap();
    let out = fortune_plan::run(&problem, Method::Es2a, 1, &small_budget(), &mut |_| {});
    assert!(validate(&sc, &out.plan).is_empty());
    let ev = evaluate(&sc, &out.plan);
    assert!(
        ev.off_f2 <= out.fitness + 1e-9,
        "true-window score cannot beat the planner's own estimate here"
    );
}

#[test]
fn only_pureon_plans_on_the_true_windows_under_a_forecast() {
    use fortune_model::PoiKind;
    let sc = scenario(Preset::City, 1);
    // A forecast that is wrong everywhere: every Type-II window shifted.
    let forecast: Vec<_> = sc
        .pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .map(|p| {
            (
                p.id,
                p.windows.iter().map(|[s, e]| [s + 7, e + 7]).collect(),
            )
        })
        .collect();
    let truth = sc.offline_tasks();
    let forecast_tasks = sc.tasks_with_windows(&forecast);
    assert_ne!(forecast_tasks, truth);
    for method in Method::ALL {
        let want = if method == Method::Pureon {
            &truth
        } else {
            &forecast_tasks
        };
        assert_eq!(
            &planning_tasks(&sc, method, Some(&forecast)),
            want,
            "{method} with a forecast"
        );
        assert_eq!(
            planning_tasks(&sc, method, None),
            truth,
            "{method} without one"
        );
    }
}

/// The plan, fitness and trace of a run: what must not depend on how its
/// stopping rule was spelled.
fn run_result(problem: &Problem, method: Method, stop: &Stopping) -> (String, f64, String) {
    let out = fortune_plan::run(problem, method, 1, stop, &mut |_| {});
    (out.plan.to_json(), out.fitness, format!("{:?}", out.trace))
}

#[test]
fn a_budget_of_15050_calls_is_the_default_run() {
    // `--budget 15050` states the default budget; it must not change the
    // algorithm (ES²A's and SSA's G_max follow from the budget).
    let sc = scenario(Preset::S1, 1);
    let problem = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let default = Stopping::with_limits(None, None).unwrap();
    let budget = Stopping::with_limits(Some(15_050), None).unwrap();
    for method in Method::ALL.into_iter().filter(|m| m.is_population()) {
        assert_eq!(
            run_result(&problem, method, &budget),
            run_result(&problem, method, &default),
            "{method}"
        );
    }
}

#[test]
fn a_budget_stops_every_population_method_at_the_budget() {
    let sc = scenario(Preset::S2, 3);
    let problem = Problem::new(&sc, sc.offline_tasks()).unwrap();
    for method in Method::ALL.into_iter().filter(|m| m.is_population()) {
        // Calls per generation: the GA re-evaluates only its 48 offspring.
        let per_gen: u64 = if method == Method::Ga { 48 } else { 50 };
        // 1250 = 50 + 24·50 = 50 + 25·48: every method can spend it exactly.
        for budget in [1250, 1001, 50] {
            let stop = Stopping::with_limits(Some(budget), None).unwrap();
            let out = fortune_plan::run(&problem, method, 2, &stop, &mut |_| {});
            let generations = (budget - 50) / per_gen;
            assert_eq!(
                out.decoder_calls,
                50 + generations * per_gen,
                "{method} under --budget {budget}"
            );
            assert_eq!(u64::from(out.generations), generations, "{method}");
            assert_eq!(out.trace.last().map(|g| g.calls), Some(out.decoder_calls));
        }
    }
}

#[test]
fn the_ga_runs_the_shared_budget_and_honours_a_generation_limit() {
    let sc = scenario(Preset::S1, 2);
    let problem = Problem::new(&sc, sc.offline_tasks()).unwrap();
    // Default: bound by the 15 050 calls (312 generations of 48), not by
    // 300 generations (14 450 calls).
    let out = fortune_plan::run(&problem, Method::Ga, 1, &Stopping::default(), &mut |_| {});
    assert_eq!((out.decoder_calls, out.generations), (50 + 312 * 48, 312));
    // `--generations 10` stops every population method after 10.
    let stop = Stopping::with_limits(None, Some(10)).unwrap();
    for method in Method::ALL.into_iter().filter(|m| m.is_population()) {
        let out = fortune_plan::run(&problem, method, 1, &stop, &mut |_| {});
        assert_eq!(out.generations, 10, "{method}");
    }
}

/// The ground table stands in only for UAVs that are still as at
/// take-off, so the decoder builds the exhaustive one's plan, bit for bit,
/// for every ranking, departure and choice rule, and ranks far fewer UAVs
/// from their state on fleets as large as the tasks.
#[test]
fn the_ground_table_changes_no_plan() {
    use fortune_model::presets::scaled::generate_scaled;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut scenarios: Vec<Scenario> = [Preset::S1, Preset::Stress, Preset::City]
        .into_iter()
        .map(|p| scenario(p, 3))
        .collect();
    scenarios.push(generate_scaled(60, 60, 5).expect("scaled scenario"));
    scenarios.push(generate_scaled(120, 80, 6).expect("scaled scenario"));
    let (mut tabled, mut all) = (0, 0);
    for sc in &scenarios {
        let problem = Problem::new(sc, sc.offline_tasks()).unwrap();
        let n = problem.tasks.len();
        for config in [
            DecoderConfig::ES2A,
            DecoderConfig::HINTED,
            decoder_config(Method::Disg),
            decoder_config(Method::Pureon),
        ] {
            let fast = Decoder::new(&problem, config);
            let exhaustive = Decoder::new(&problem, config).exhaustive();
            for _ in 0..6 {
                let pr: Vec<f64> = (0..2 * n).map(|_| rng.random()).collect();
                let (mut sa, mut sb) = (Scratch::default(), Scratch::default());
                let a = fast.decode(&pr, &mut sa);
                let b = exhaustive.decode(&pr, &mut sb);
                assert_eq!(a, b, "{config:?}: the plans differ");
                assert_eq!(a.fitness.to_bits(), b.fitness.to_bits());
                tabled += sa.ranked;
                assert_eq!(fast.fitness(&pr, &mut sa).to_bits(), b.fitness.to_bits());
                all += sb.ranked;
            }
        }
    }
    eprintln!("ranked from state: {tabled} with the ground table, {all} without");
    assert!(
        tabled * 2 < all,
        "the ground table saved little: {tabled} of {all} UAVs ranked from state"
    );
}
