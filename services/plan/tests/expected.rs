//! The expected fitness (planning on the window distribution) is the mean
//! of the evaluator's `R_net` over the same realisations: the decoder's plan
//! scored by the independent evaluator on scenarios whose true windows are
//! each realisation in turn.

use fortune_model::evaluate::evaluate;
use fortune_model::presets::{self, Preset};
use fortune_model::{PoiId, PoiKind, Scenario};
use fortune_plan::decoder::{Decoder, DecoderConfig, Scratch};
use fortune_plan::opt::Stopping;
use fortune_plan::route::build_plan;
use fortune_plan::{Context, ExpectedFitness, Method, Problem, Realisations};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

type Sample = Vec<(PoiId, Vec<[u32; 2]>)>;

/// `k` random window realisations: per Type-II PoI up to three disjoint
/// windows anywhere in the mission (some before take-off, some past the
/// end), so crediting meets every case of the evaluator's.
fn samples(sc: &Scenario, k: usize, seed: u64) -> Vec<Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let slots = sc.params.slots;
    (0..k)
        .map(|_| {
            sc.pois
                .iter()
                .filter(|p| p.kind == PoiKind::TypeII)
                .map(|p| {
                    let mut ws = Vec::new();
                    let mut at = rng.random_range(0..slots / 2);
                    for _ in 0..rng.random_range(0..=3) {
                        let len = rng.random_range(1..40);
                        let end = at + len;
                        ws.push([at, end.min(slots + 5)]);
                        at = end + rng.random_range(2..30);
                        if at >= slots {
                            break;
                        }
                    }
                    (p.id, ws)
                })
                .collect()
        })
        .collect()
}

fn with_windows(sc: &Scenario, sample: &Sample) -> Scenario {
    let mut s = sc.clone();
    for (id, ws) in sample {
        s.pois[id.idx()].windows = ws.clone();
    }
    s
}

/// Mean evaluator `R_net` of `plan` over the realisations.
fn mean_r_net(sc: &Scenario, plan: &fortune_model::plan::Plan, samples: &[Sample]) -> f64 {
    let total: f64 = samples
        .iter()
        .map(|s| evaluate(&with_windows(sc, s), plan).r_net)
        .sum();
    total / samples.len() as f64
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    #[test]
    fn expected_fitness_is_the_mean_evaluator_r_net(
        preset in prop_oneof![Just(Preset::S1), Just(Preset::City), Just(Preset::Stress)],
        seed in 0u64..10_000,
        k in 1usize..12,
        priorities in prop::collection::vec(prop::collection::vec(0.0f64..1.0, 200), 2),
    ) {
        let sc = presets::generate(preset, seed, None).unwrap();
        let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
        let draws = samples(&sc, k, seed ^ 0x5a);
        let real = Realisations::new(&sc, &draws);
        let dec = Decoder::new(&pb, DecoderConfig::ES2A);
        let f = ExpectedFitness::new(dec, &real, &[]);
        let n = pb.tasks.len();
        for pr in &priorities {
            let pr = &pr[..n.min(pr.len())];
            let (mut scratch, mut slots) = (Scratch::default(), Vec::new());
            let e = f.expected(pr, &mut scratch, &mut slots);
            let plan = build_plan(&pb, &dec.decode(pr, &mut Scratch::default()), "t", None);
            let want = mean_r_net(&sc, &plan, &draws);
            prop_assert!(
                (e - want).abs() <= 1e-9 * want.abs().max(1.0),
                "expected {e} vs mean evaluator R_net {want}"
            );
        }
    }
}

/// Planning on the realisations maximises the expected reward: the plan
/// it returns scores at least as well on them (mean evaluator `R_net`) as
/// the plan made on the planning windows alone, with the same budget and
/// seed; the run reports K evaluations per decoder call apart.
#[test]
fn planning_on_realisations_does_not_lose_on_them() {
    let sc = presets::generate(Preset::City, 3, None).unwrap();
    let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
    let draws = samples(&sc, 16, 11);
    let real = Realisations::new(&sc, &draws);
    let stop = Stopping::with_limits(Some(1500), None).unwrap();
    let ctx = Context {
        realisations: Some(&real),
        ..Context::default()
    };
    let on = fortune_plan::run_in(&pb, Method::Ga, 5, &stop, ctx, &mut |_| {});
    let point = fortune_plan::run(&pb, Method::Ga, 5, &stop, &mut |_| {});
    assert_eq!(on.evaluations, on.decoder_calls * 16);
    assert_eq!(point.evaluations, 0);
    let e_on = mean_r_net(&sc, &on.plan, &draws);
    let e_point = mean_r_net(&sc, &point.plan, &draws);
    assert!((on.expected.unwrap() - e_on).abs() < 1e-9 * e_on.abs().max(1.0));
    assert!(
        e_on >= e_point,
        "planned on realisations {e_on} < planned on windows {e_point}"
    );
}
