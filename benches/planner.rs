//! Planner benchmarks (issue: Module B targets on the 2-core CI machine):
//! one decoder call on s1, s3 and 200 UAVs × 200 tasks, with the ground
//! table and exhaustive (target ≥ 20 000 calls/s per core on s1),
//! one incremental `fortune` move evaluation (from the current order's
//! decoder snapshots) on s1 and s3, and a full default run (15 050 decoder
//! calls) of ES²A and of `fortune` on s1 and s3 with 1 and 2 threads
//! (target ≤ 1.5 s wall on s3 with 2 threads).
//!
//! Run: `cargo bench -p fortune-benches --bench planner`.

use criterion::{Criterion, criterion_group, criterion_main};
use fortune_model::presets::{self, Preset};
use fortune_plan::decoder::{Checkpoints, Decoder, DecoderConfig, Resume, Scratch};
use fortune_plan::opt::Stopping;
use fortune_plan::search::Objective;
use fortune_plan::{Method, Problem};
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use std::time::Duration;

fn problem(preset: Preset) -> Problem {
    let sc = presets::generate(preset, 1, None).expect("preset");
    Problem::new(&sc, sc.offline_tasks()).expect("problem")
}

/// One decode of random priority vectors: s1, s3, and the 200-UAV ×
/// 200-task scaled scenario of `fortune bench plan`, as planners decode
/// (with the ground table) and exhaustive (every UAV ranked from its state
/// for every task; the same plans).
fn decoder_call(c: &mut Criterion) {
    let mut g = c.benchmark_group("decoder_call");
    let scaled = fortune_model::presets::scaled::generate_scaled(200, 200, 1).expect("scaled");
    let cases = [
        ("s1".to_string(), problem(Preset::S1)),
        ("s3".to_string(), problem(Preset::S3)),
        (
            "uavs200".to_string(),
            Problem::new(&scaled, scaled.offline_tasks()).expect("problem"),
        ),
    ];
    for (name, pb) in &cases {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let xs: Vec<Vec<f64>> = (0..64)
            .map(|_| (0..pb.tasks.len()).map(|_| rng.random::<f64>()).collect())
            .collect();
        let dec = Decoder::new(pb, DecoderConfig::ES2A);
        for (label, dec) in [
            (name.clone(), dec),
            (format!("{name}_exhaustive"), dec.exhaustive()),
        ] {
            let mut scratch = Scratch::default();
            let mut i = 0;
            g.bench_function(label, |b| {
                b.iter(|| {
                    i = (i + 1) % xs.len();
                    black_box(dec.fitness(black_box(&xs[i]), &mut scratch))
                })
            });
        }
    }
    g.finish();
}

/// A relocation evaluated from snapshots, as the `fortune` search does it:
/// random moves on a random order.
fn incremental_move(c: &mut Criterion) {
    let mut g = c.benchmark_group("fortune_move");
    for preset in [Preset::S1, Preset::S3] {
        let pb = problem(preset);
        let n = pb.tasks.len();
        let obj = Objective::Plain(Decoder::new(
            &pb,
            fortune_plan::decoder_config(Method::Fortune),
        ));
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut order: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        let hints: Vec<u8> = Vec::new();
        let mut ck = Checkpoints::default();
        let base = obj.checkpoint(&order, &hints, 8, &mut ck);
        let moves: Vec<(Vec<usize>, usize, usize)> = (0..64)
            .map(|_| {
                let (from, to) = (rng.random_range(0..n), rng.random_range(0..n));
                let mut o = order.clone();
                let t = o.remove(from);
                o.insert(to, t);
                (o, from.min(to), from.max(to))
            })
            .collect();
        let mut i = 0;
        g.bench_function(preset.to_string(), |b| {
            b.iter(|| {
                i = (i + 1) % moves.len();
                let &(ref o, first, last) = &moves[i];
                let resume = Resume {
                    base: &ck,
                    first,
                    last,
                };
                black_box(obj.from(black_box(o), &hints, resume, base))
            })
        });
    }
    g.finish();
}

fn default_run(c: &mut Criterion) {
    for method in [Method::Es2a, Method::Fortune] {
        let mut g = c.benchmark_group(format!("{method}_default_run"));
        g.sample_size(10).measurement_time(Duration::from_secs(20));
        for preset in [Preset::S1, Preset::S3] {
            let pb = problem(preset);
            for threads in [1usize, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("pool");
                g.bench_function(format!("{preset}/{threads}t"), |b| {
                    b.iter(|| {
                        pool.install(|| {
                            black_box(
                                fortune_plan::run(
                                    &pb,
                                    method,
                                    1,
                                    &Stopping::default(),
                                    &mut |_| {},
                                )
                                .fitness,
                            )
                        })
                    })
                });
            }
        }
        g.finish();
    }
}

criterion_group!(benches, decoder_call, incremental_move, default_run);
criterion_main!(benches);
