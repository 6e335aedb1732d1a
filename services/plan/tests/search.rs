//! The `fortune` planner's search (fortune_plan::search): incremental
//! evaluation equals a full decode for every operator's moves, on the
//! plain and the expected objective; its plans pass the validator; same
//! seed ⇒ same plan on 1 and 2 threads; a budget stops it exactly.

use fortune_model::evaluate::evaluate;
use fortune_model::presets::{self, Preset};
use fortune_model::validate::validate;
use fortune_model::{PoiKind, Scenario};
use fortune_plan::decoder::{
    Checkpoints, Decoder, DecoderConfig, Floor, HINT_LEVELS, Resume, Scratch,
};
use fortune_plan::opt::Stopping;
use fortune_plan::search::operator::{OperatorKind, View};
use fortune_plan::search::{Objective, priority_of};
use fortune_plan::{ExpectedFitness, Method, PoiWindows, Problem, Realisations};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn scenario(preset: Preset, seed: u64) -> Scenario {
    presets::generate(preset, seed, None).expect("preset generates")
}

fn preset_strategy() -> impl Strategy<Value = Preset> {
    prop_oneof![Just(Preset::S1), Just(Preset::City), Just(Preset::Stress)]
}

/// Random window realisations of every Type-II PoI.
fn realisations(sc: &Scenario, k: usize, rng: &mut ChaCha8Rng) -> Realisations {
    let t = sc.params.slots;
    let samples: Vec<Vec<PoiWindows>> = (0..k)
        .map(|_| {
            sc.pois
                .iter()
                .filter(|p| p.kind == PoiKind::TypeII)
                .map(|p| {
                    let s = rng.random_range(0..t);
                    let e = (s + rng.random_range(0..30)).min(t - 1);
                    (p.id, vec![[s, e]])
                })
                .collect()
        })
        .collect();
    Realisations::new(sc, &samples)
}

fn shuffled(n: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut o: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        o.swap(i, rng.random_range(0..=i));
    }
    o
}

/// `order` with the task at `from` moved to `to`, and where a decode of it
/// may resume from `base`'s snapshots.
fn relocated<'a>(
    order: &[usize],
    from: usize,
    to: usize,
    base: &'a Checkpoints,
) -> (Vec<usize>, Resume<'a>) {
    let mut moved = order.to_vec();
    let t = moved.remove(from);
    moved.insert(to, t);
    let resume = Resume {
        base,
        first: from.min(to),
        last: from.max(to),
    };
    (moved, resume)
}

/// The evaluation of `moved` from `resume` with a floor at `at_least`: if
/// it stopped, `full` (the full decode's fitness) is below the floor;
/// otherwise it is the full decode's, to the bit. Returns whether it
/// stopped.
fn stops_only_below(
    obj: &Objective,
    moved: &[usize],
    resume: Resume,
    base: f64,
    full: f64,
    at_least: f64,
    reward_bounds: &[f64],
) -> bool {
    let floor = Floor {
        at_least,
        reward_bounds,
    };
    let above = obj.from_above(moved, &[], resume, base, floor);
    if above.fitness == f64::NEG_INFINITY {
        assert!(full < at_least, "{full} stopped below {at_least}");
        true
    } else {
        assert_eq!(above.fitness.to_bits(), full.to_bits());
        false
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// For every operator, the fitness of a move evaluated from the
    /// current order's snapshots is the full decode's, to the bit, on the
    /// plain and the expected objective; the snapshots' decode is the
    /// decoder's on the order's priority vector (fitness and assignment).
    #[test]
    fn incremental_evaluation_equals_the_full_decode(
        preset in preset_strategy(),
        seed in 0u64..10_000,
        every in 1usize..12,
        reduced in any::<bool>(),
    ) {
        let mut sc = scenario(preset, seed);
        if reduced {
            // As `fortune vrp reduce` makes them: each task's reward bound
            // is its reward, so floors stop decodes often.
            sc.params.delta_r = 0.0;
            sc.params.eco_eps = 0.0;
        }
        let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
        let n = pb.tasks.len();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dec = Decoder::new(&pb, DecoderConfig::HINTED);
        let real = realisations(&sc, 4, &mut rng);
        let expected = ExpectedFitness::new(dec, &real, &[]);
        let starts: Vec<u32> = pb.tasks.iter().map(|t| t.start.0).collect();
        let bounds = dec.reward_bounds();
        for obj in [Objective::Plain(dec), Objective::Expected(&expected)] {
            let order = shuffled(n, &mut rng);
            let hints: Vec<u8> = (0..n).map(|_| rng.random_range(0..HINT_LEVELS)).collect();
            let mut ck = Checkpoints::default();
            let base = obj.checkpoint(&order, &hints, every, &mut ck);
            prop_assert_eq!(base.to_bits(), obj.full(&order, &hints).to_bits());
            let decoded = dec.decode(&priority_of(&order, &hints), &mut Scratch::default());
            prop_assert_eq!(&ck.assigned, &decoded.assigned);
            if matches!(obj, Objective::Plain(_)) {
                prop_assert_eq!(base.to_bits(), decoded.fitness.to_bits());
            }
            let mut pos = vec![0; n];
            for (p, &t) in order.iter().enumerate() {
                pos[t] = p;
            }
            let left_out: Vec<usize> = (0..n).filter(|&t| !ck.assigned[t]).collect();
            let view = View {
                order: &order,
                pos: &pos,
                assigned: &ck.assigned,
                left_out: &left_out,
                hints: &hints,
                start: &starts,
            };
            for kind in OperatorKind::ALL {
                for _ in 0..6 {
                    let Some(e) = kind.operator().propose(&view, &mut rng) else {
                        continue;
                    };
                    let (mut moved, mut moved_hints) = (order.clone(), hints.clone());
                    e.apply(&mut moved, &mut moved_hints);
                    let (first, last) = (e.first_changed(), e.last_changed());
                    let inc = obj.from(&moved, &moved_hints, e.resume(&ck), base);
                    let full = obj.full(&moved, &moved_hints);
                    prop_assert_eq!(inc.fitness.to_bits(), full.to_bits(), "{} {:?}", kind.name(), e);
                    // With a floor (the search's: the current order's
                    // fitness; and around the move's own), a decode that
                    // stops early is certainly below it, and one that goes
                    // on is the full decode.
                    for floor in [base, full, full - 1.0, full + 0.5, full + 5.0] {
                        let floor = Floor { at_least: floor, reward_bounds: &bounds };
                        let above = obj.from_above(&moved, &moved_hints, e.resume(&ck), base, floor);
                        if above.fitness == f64::NEG_INFINITY {
                            prop_assert!(matches!(obj, Objective::Plain(_)));
                            prop_assert!(full < floor.at_least, "{} {:?}: {full} stopped below {}", kind.name(), e, floor.at_least);
                            prop_assert!(above.positions <= inc.positions);
                        } else {
                            prop_assert_eq!(above.fitness.to_bits(), full.to_bits(), "{} {:?}", kind.name(), e);
                            prop_assert_eq!(above.positions, inc.positions);
                        }
                    }
                    // The decode starts at the snapshot before the move and
                    // goes at least past it.
                    let resumed = ck.resume_at(first);
                    prop_assert!(inc.positions <= n - resumed);
                    prop_assert!(resumed + inc.positions > last.min(n - 1));
                    // Taking the move: the refreshed snapshots are the
                    // moved order's own, at the move's cost.
                    let mut refreshed = ck.clone();
                    let positions = obj.refresh(&moved, &moved_hints, (first, last), &mut refreshed);
                    let mut fresh = Checkpoints::default();
                    obj.checkpoint(&moved, &moved_hints, every, &mut fresh);
                    prop_assert!(refreshed.agrees_with(&fresh), "{} {:?}", kind.name(), e);
                    prop_assert_eq!(positions, inc.positions);
                }
            }
        }
    }

    /// `fortune`'s plans pass the validator and its fitness is the
    /// evaluator's `R_net`, over random scenarios (batteries and take-off
    /// slots varied) at a small budget.
    #[test]
    fn fortune_plans_are_valid_and_scored_exactly(
        preset in preset_strategy(),
        seed in 0u64..10_000,
        battery_kj in 60.0f64..400.0,
        t0 in 0u32..40,
    ) {
        let mut sc = scenario(preset, seed);
        for u in &mut sc.uavs {
            u.battery_j = battery_kj * 1000.0;
        }
        sc.params.t0 = sc.params.t0.max(t0);
        sc.validate().expect("still a valid scenario");
        let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
        let stop = Stopping::with_limits(Some(400), None).unwrap();
        let out = fortune_plan::run(&pb, Method::Fortune, seed, &stop, &mut |_| {});
        let v = validate(&sc, &out.plan);
        prop_assert!(v.is_empty(), "{}", v[0]);
        let ev = evaluate(&sc, &out.plan);
        prop_assert!((ev.r_net - out.fitness).abs() < 1e-6, "{} vs {}", ev.r_net, out.fitness);
        prop_assert!(out.decoder_calls <= 400);
    }
}

#[test]
fn same_seed_same_plan_on_one_and_two_threads() {
    let sc = scenario(Preset::Stress, 3);
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let stop = Stopping::with_limits(Some(2000), None).unwrap();
    let run_with = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| fortune_plan::run(&pb, Method::Fortune, 42, &stop, &mut |_| {}))
    };
    let a = run_with(1);
    let b = run_with(2);
    assert_eq!(a.plan.to_json(), b.plan.to_json());
    assert_eq!(a.trace, b.trace);
    assert_eq!(a.priority, b.priority);
    let c = fortune_plan::run(&pb, Method::Fortune, 43, &stop, &mut |_| {});
    assert_ne!(a.trace, c.trace, "another seed searches differently");
}

#[test]
fn a_budget_stops_fortune_exactly_and_generations_follow_it() {
    let sc = scenario(Preset::S2, 3);
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    for budget in [15_050, 1250, 1001, 50, 7, 1] {
        let stop = Stopping::with_limits(Some(budget), None).unwrap();
        let out = fortune_plan::run(&pb, Method::Fortune, 2, &stop, &mut |_| {});
        assert_eq!(out.decoder_calls, budget, "--budget {budget}");
        assert_eq!(u64::from(out.generations), budget.div_ceil(50) - 1);
        assert_eq!(out.trace.last().map(|g| g.calls), Some(budget));
        assert!(out.trace.windows(2).all(|w| w[0].best <= w[1].best));
    }
    // `--generations 10`: 11 generations' worth of 50 calls.
    let stop = Stopping::with_limits(None, Some(10)).unwrap();
    let out = fortune_plan::run(&pb, Method::Fortune, 2, &stop, &mut |_| {});
    assert_eq!((out.decoder_calls, out.generations), (550, 10));
}

/// The search improves on its seeds (the orders by window start, window
/// end and reward density, and random orders): it finds more than the best
/// of them and more than a random search over priorities with the same
/// calls.
#[test]
fn fortune_improves_on_its_seeds_and_on_random_search() {
    let sc = scenario(Preset::Stress, 5);
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let stop = Stopping::with_limits(Some(3000), None).unwrap();
    let out = fortune_plan::run(&pb, Method::Fortune, 1, &stop, &mut |_| {});
    let seeds = out.trace[0].best;
    assert!(
        out.fitness > seeds + 1.0,
        "{} vs seeds {}",
        out.fitness,
        seeds
    );
    let dec = Decoder::new(&pb, DecoderConfig::ES2A);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut scratch = Scratch::default();
    let random = (0..3000)
        .map(|_| {
            let p: Vec<f64> = (0..pb.tasks.len()).map(|_| rng.random()).collect();
            dec.fitness(&p, &mut scratch)
        })
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(out.fitness > random, "{} vs random {}", out.fitness, random);
}

/// Under hints of 0 the hinted decoder is the paper's; other hints give
/// other plans, every one of them valid and scored exactly.
#[test]
fn hinted_decodes_are_the_papers_at_zero_and_valid_otherwise() {
    let sc = scenario(Preset::Stress, 2);
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let n = pb.tasks.len();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let paper = Decoder::new(&pb, DecoderConfig::ES2A);
    let hinted = Decoder::new(&pb, DecoderConfig::HINTED);
    let mut scratch = Scratch::default();
    let mut differ = 0;
    for _ in 0..20 {
        let order = shuffled(n, &mut rng);
        let zero = priority_of(&order, &vec![0; n]);
        let a = paper.decode(&zero[..n], &mut scratch);
        let b = hinted.decode(&zero, &mut scratch);
        assert_eq!(a, b);
        let hints: Vec<u8> = (0..n).map(|_| rng.random_range(0..HINT_LEVELS)).collect();
        let d = hinted.decode(&priority_of(&order, &hints), &mut scratch);
        differ += usize::from(d.visits != a.visits);
        let plan = fortune_plan::route::build_plan(&pb, &d, "test", None);
        let v = validate(&sc, &plan);
        assert!(v.is_empty(), "{}", v[0]);
        assert!((evaluate(&sc, &plan).r_net - d.fitness).abs() < 1e-6);
    }
    assert!(differ >= 15, "hints changed only {differ} of 20 plans");
}

/// A re-plan's warm start lists the planned tasks the current routes fly
/// after what the re-plan keeps, by first collecting slot, then every
/// other task by window start: a permutation the decoder reads back.
#[test]
fn the_warm_start_of_a_replan_is_the_current_routes_order() {
    use fortune_plan::replan::{Kept, warm_priority};
    use fortune_plan::route::{Route, TaskRef};
    let sc = scenario(Preset::S2, 4);
    let pb = Problem::for_replanning(&sc, sc.offline_tasks()).unwrap();
    let stop = Stopping::with_limits(Some(300), None).unwrap();
    let out = fortune_plan::run(&pb, Method::Ga, 1, &stop, &mut |_| {});
    let routes = Route::from_decoded(&pb, &out.decoded);
    let n = pb.tasks.len();
    for b in [0, 40, 90] {
        let kept = Kept::at(&routes, b);
        let warm = warm_priority(&pb.tasks, n, &routes, &kept);
        assert_eq!(warm.len(), n);
        let mut order = Vec::new();
        Decoder::new(&pb, DecoderConfig::ES2A).order_into(&warm, &mut order);
        let mut sorted = order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>());
        let mut ahead: Vec<(u32, usize, usize)> = Vec::new();
        for r in &routes {
            let Some(k) = kept.keep[r.uav] else { continue };
            for v in &r.visits[k..] {
                if let TaskRef::Offline(t) = v.task {
                    ahead.push((v.first, r.uav, t));
                }
            }
        }
        ahead.sort_unstable();
        let mut want: Vec<usize> = Vec::new();
        for (_, _, t) in ahead {
            if !want.contains(&t) {
                want.push(t);
            }
        }
        assert!(b > 0 || !want.is_empty(), "a take-off plan flies something");
        assert_eq!(&order[..want.len()], &want[..], "boundary {b}");
        let rest = &order[want.len()..];
        assert!(
            rest.windows(2)
                .all(|w| (pb.tasks[w[0]].start, w[0]) < (pb.tasks[w[1]].start, w[1])),
            "boundary {b}: the rest by window start"
        );
    }
}

/// With no task there is nothing to search: no call, no trace line with an
/// infinite best; with one task no move exists and the run ends after its
/// seeds, with a valid plan.
#[test]
fn fortune_with_zero_or_one_task() {
    let sc = scenario(Preset::S1, 1);
    let stop = Stopping::default();
    let none = Problem::new(&sc, Vec::new()).unwrap();
    let out = fortune_plan::run(&none, Method::Fortune, 1, &stop, &mut |_| {});
    assert_eq!(out.decoder_calls, 1);
    assert!(out.trace.iter().all(|g| g.best.is_finite()));
    assert_eq!(out.fitness, 0.0);
    let one = Problem::new(&sc, sc.offline_tasks()[..1].to_vec()).unwrap();
    let out = fortune_plan::run(&one, Method::Fortune, 1, &stop, &mut |_| {});
    assert!(out.decoder_calls < 20, "{} calls", out.decoder_calls);
    assert!(validate(&sc, &out.plan).is_empty());
    assert!(out.trace.iter().all(|g| g.best.is_finite()));
}

/// A warm start reaches the search: with a budget of one call only the
/// first seed, the warm start, is decoded, and the result is its order.
#[test]
fn a_warm_start_is_the_first_seed() {
    use fortune_plan::{Context, run_in};
    let sc = scenario(Preset::S2, 2);
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let n = pb.tasks.len();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let warm = priority_of(&shuffled(n, &mut rng), &[]);
    let stop = Stopping::with_limits(Some(1), None).unwrap();
    let ctx = Context {
        warm: Some(&warm),
        ..Context::default()
    };
    let out = run_in(&pb, Method::Fortune, 3, &stop, ctx, &mut |_| {});
    let dec = Decoder::new(&pb, DecoderConfig::ES2A);
    let (mut got, mut want) = (Vec::new(), Vec::new());
    dec.order_into(&out.priority, &mut got);
    dec.order_into(&warm, &mut want);
    assert_eq!(got, want);
    assert_eq!(out.decoder_calls, 1);
}

/// Incremental evaluation from a re-plan's start (kept visits, data left,
/// the floor) and with kept collections credited on the expected objective
/// equals a full decode to the bit.
#[test]
fn incremental_evaluation_from_a_replan_start_equals_the_full_decode() {
    use fortune_plan::replan::{self, Kept};
    use fortune_plan::route::Route;
    let sc = scenario(Preset::Stress, 6);
    let pb = Problem::for_replanning(&sc, sc.offline_tasks()).unwrap();
    let stop = Stopping::with_limits(Some(300), None).unwrap();
    let out = fortune_plan::run(&pb, Method::Ga, 1, &stop, &mut |_| {});
    let routes = Route::from_decoded(&pb, &out.decoded);
    let mut kept = Kept::at(&routes, 60);
    let (start, fixed) = replan::start(&pb, &pb, &routes, &mut kept, pb.tasks.len()).unwrap();
    assert!(!fixed.is_empty(), "the re-plan keeps collections");
    let dec = Decoder::from_start(&pb, DecoderConfig::ES2A, &start);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let real = realisations(&sc, 4, &mut rng);
    let expected = ExpectedFitness::new(dec, &real, &fixed);
    let n = pb.tasks.len();
    let bounds = dec.reward_bounds();
    for obj in [Objective::Plain(dec), Objective::Expected(&expected)] {
        for _ in 0..4 {
            let order = shuffled(n, &mut rng);
            let mut ck = Checkpoints::default();
            let base = obj.checkpoint(&order, &[], 5, &mut ck);
            assert_eq!(base.to_bits(), obj.full(&order, &[]).to_bits());
            for _ in 0..20 {
                let (from, to) = (rng.random_range(0..n), rng.random_range(0..n));
                let (moved, resume) = relocated(&order, from, to, &ck);
                let inc = obj.from(&moved, &[], resume, base);
                let full = obj.full(&moved, &[]);
                assert_eq!(inc.fitness.to_bits(), full.to_bits());
                for floor in [base, full, full + 0.5] {
                    stops_only_below(&obj, &moved, resume, base, full, floor, &bounds);
                }
                let mut refreshed = ck.clone();
                let span = (from.min(to), from.max(to));
                obj.refresh(&moved, &[], span, &mut refreshed);
                let mut fresh = Checkpoints::default();
                obj.checkpoint(&moved, &[], 5, &mut fresh);
                assert!(refreshed.agrees_with(&fresh));
            }
        }
    }
}

/// A move's decode stops where it rejoins the current order's: on
/// `stress` (most tasks left out, so most local moves change nothing in
/// the plan) moves of a task by one or two places decode a small share of
/// the order, and still score as the full decode.
#[test]
fn local_moves_decode_only_until_they_rejoin_the_current_order() {
    let sc = scenario(Preset::Stress, 1);
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let n = pb.tasks.len();
    let obj = Objective::Plain(Decoder::new(&pb, DecoderConfig::ES2A));
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let order = shuffled(n, &mut rng);
    let mut ck = Checkpoints::default();
    let base = obj.checkpoint(&order, &[], 8, &mut ck);
    let (mut positions, mut moves) = (0, 0);
    for _ in 0..200 {
        let from = rng.random_range(0..n - 2);
        let to = from + rng.random_range(1..=2);
        let mut moved = order.clone();
        let t = moved.remove(from);
        moved.insert(to, t);
        let inc = obj.from(
            &moved,
            &[],
            Resume {
                base: &ck,
                first: from,
                last: to,
            },
            base,
        );
        assert_eq!(inc.fitness.to_bits(), obj.full(&moved, &[]).to_bits());
        positions += inc.positions;
        moves += 1;
    }
    // Without the rejoin, a move decodes from its snapshot to the end: on
    // average half the order.
    let mean = positions as f64 / moves as f64;
    assert!(mean < n as f64 / 3.0, "{mean:.1} positions per move of {n}");
}

/// A decode with a floor stops as soon as it cannot reach it: above every
/// task's reward bound summed, at the first position it decodes; and the
/// search's floor (the current order's fitness) stops some moves on a
/// reduction without quality and eco terms, where the bounds are the
/// rewards themselves.
#[test]
fn a_decode_stops_once_it_cannot_reach_its_floor() {
    let mut sc = scenario(Preset::Stress, 3);
    // As `fortune vrp reduce` makes them: no quality bonus, no eco penalty.
    sc.params.delta_r = 0.0;
    sc.params.eco_eps = 0.0;
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let n = pb.tasks.len();
    let dec = Decoder::new(&pb, DecoderConfig::ES2A);
    let obj = Objective::Plain(dec);
    let bounds = dec.reward_bounds();
    assert_eq!(bounds.len(), n);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let order = shuffled(n, &mut rng);
    let mut ck = Checkpoints::default();
    let base = obj.checkpoint(&order, &[], 8, &mut ck);
    let total: f64 = bounds.iter().sum();
    assert!(
        total >= base,
        "the bounds sum to {total}, below a decode's {base}"
    );
    let (mut stopped, mut moves) = (0, 0);
    for _ in 0..100 {
        let (from, to) = (rng.random_range(0..n), rng.random_range(0..n));
        if from == to {
            continue;
        }
        let (moved, resume) = relocated(&order, from, to, &ck);
        let floor = Floor {
            at_least: total + 1.0,
            reward_bounds: &bounds,
        };
        let high = obj.from_above(&moved, &[], resume, base, floor);
        assert_eq!(high.fitness, f64::NEG_INFINITY);
        assert_eq!(high.positions, 0);
        let full = obj.full(&moved, &[]);
        stopped += usize::from(stops_only_below(
            &obj, &moved, resume, base, full, base, &bounds,
        ));
        moves += 1;
    }
    eprintln!("{stopped} of {moves} moves stopped below the base order's fitness");
    assert!(
        stopped > 0,
        "no move stopped below the base order's fitness"
    );
}

/// No decode stops below a floor it reaches: with the floor at the move's
/// own fitness, on scenarios without quality and eco terms (where the
/// bounds are tight enough to stop decodes), with many UAVs still on the
/// ground late in a decode (s3), and with a fleet of 4 (all in the air
/// early).
#[test]
fn a_decode_never_stops_below_a_floor_it_reaches() {
    let mut stops = 0;
    for (preset, seed, uavs) in [
        (Preset::S1, 5, 20),
        (Preset::S3, 2, 40),
        (Preset::Stress, 7, 20),
        (Preset::Stress, 8, 4),
    ] {
        let mut sc = scenario(preset, seed);
        sc.params.delta_r = 0.0;
        sc.params.eco_eps = 0.0;
        sc.uavs.truncate(uavs);
        let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
        let n = pb.tasks.len();
        let dec = Decoder::new(&pb, DecoderConfig::ES2A);
        let obj = Objective::Plain(dec);
        let bounds = dec.reward_bounds();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..20 {
            // Orders by window start, a little shuffled: plans that
            // complete most tasks, as the search's current orders do.
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by_key(|&t| (pb.tasks[t].start.0, t));
            for _ in 0..n / 4 {
                let (a, b) = (rng.random_range(0..n), rng.random_range(0..n));
                order.swap(a, b);
            }
            let mut ck = Checkpoints::default();
            let base = obj.checkpoint(&order, &[], 4, &mut ck);
            for _ in 0..20 {
                let (from, to) = (rng.random_range(0..n), rng.random_range(0..n));
                let (moved, resume) = relocated(&order, from, to, &ck);
                let full = obj.full(&moved, &[]);
                for at_least in [full, full - 1e-6, base] {
                    stops += usize::from(stops_only_below(
                        &obj, &moved, resume, base, full, at_least, &bounds,
                    ));
                }
            }
        }
    }
    eprintln!("{stops} decodes stopped below the base order's fitness");
}

/// Both budget rules stop at the budget; a move costs one call under
/// `MoveCost::Call` (at most as many plans evaluated as calls: taking a
/// move re-takes its snapshots, a call that evaluates no new plan) and a
/// share of one under `MoveCost::Work` (more plans than calls).
#[test]
fn the_budget_counts_moves_as_calls_or_as_decoder_work() {
    use fortune_plan::search::{Fortune, MoveCost};
    let sc = scenario(Preset::Stress, 2);
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let obj = Objective::Plain(Decoder::new(&pb, DecoderConfig::ES2A));
    let stop = Stopping::with_limits(Some(2000), None).unwrap();
    for (cost, more) in [(MoveCost::Call, false), (MoveCost::Work, true)] {
        let f = Fortune {
            move_cost: cost,
            ..Fortune::default()
        };
        let out = f.run(&obj, &stop, 4, None, &mut |_| {});
        assert_eq!(out.calls, 2000, "{cost:?}");
        assert_eq!(
            out.evaluated > out.calls,
            more,
            "{cost:?}: {} plans",
            out.evaluated
        );
    }
}
