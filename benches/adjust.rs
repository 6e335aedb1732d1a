//! Module C benchmark: one online decision on s3 (40 UAVs) from a fixed
//! mid-mission fleet state (ES²A plan, every alert before slot 60 already
//! decided), for the next 10 pending alerts; accepted and rejected alerts
//! reported separately (a rejection can be cheap). Target: ≤ 200 µs median
//! for an accepted one. Only the decision is timed: cloning the state
//! before it and freeing it after are not.
//!
//! `injected_*`: the same state and 40 alerts drawn as `fortune-inject
//! --rate` draws them (uniform over the map, SPEC §1 ranges) at slot 60,
//! the alerts `fortune bench alerts` measures end to end.
//!
//! `module_c_backlog_s3`: 8 of those injected alerts waiting at once,
//! decided (per batch) one after the other alone, with the backlog
//! prefetch ([`Adjuster::prefetch`]) laying out the legs of the waiting
//! ones on a second thread, or on two threads ([`Lookahead`], the adjuster
//! and a replica taking the alerts in turn), as `fortune-adjust --realtime
//! --backlog MODE` does: what each gains when a second core is free.
//!
//! Run: `cargo bench -p fortune-benches --bench adjust`.

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use fortune_adjust::{Adjuster, AdjusterConfig, Backlog, Lookahead, OnlineMethod};
use fortune_model::alerts::random_alert;
use fortune_model::presets::{self, Preset};
use fortune_model::{Alert, AlertId};
use fortune_plan::opt::Stopping;
use fortune_plan::route::Route;
use fortune_plan::{Method, Problem};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

fn decision(c: &mut Criterion) {
    let sc = presets::generate(Preset::S3, 1, None).expect("preset");
    // 'static: the prefetch runs on a pool thread, as in the service.
    let pb: &'static Problem = Box::leak(Box::new(
        Problem::new(&sc, sc.offline_tasks()).expect("problem"),
    ));
    let off = fortune_plan::run(pb, Method::Es2a, 1, &Stopping::default(), &mut |_| {});
    let mut adj = Adjuster::new(
        pb,
        Route::from_decoded(pb, &off.decoded),
        OnlineMethod::Greedy,
        AdjusterConfig::default(),
        1,
    );
    let mid = 60;
    for a in sc.alerts.iter().filter(|a| a.start < mid) {
        adj.decide(a, a.due_slot(sc.params.t0));
    }
    let pending: Vec<_> = sc
        .alerts
        .iter()
        .filter(|a| a.start >= mid)
        .take(10)
        .cloned()
        .collect();
    // Accepted and rejected apart, each decided alone from this state.
    let split = |alerts: &[Alert]| -> (Vec<Alert>, Vec<Alert>) {
        alerts
            .iter()
            .cloned()
            .partition(|a| adj.clone().decide(a, a.start).accepted())
    };
    let (accepted, rejected) = split(&pending);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let injected: Vec<_> = (0..40)
        .map(|i| random_alert(&mut rng, &sc, AlertId(1_000_000 + i), mid))
        .collect();
    let (inj_accepted, inj_rejected) = split(&injected);
    eprintln!(
        "s3 at slot {mid}: {} pending alerts, {} accepted, {} rejected; {} injected alerts, {} accepted, {} rejected",
        pending.len(),
        accepted.len(),
        rejected.len(),
        injected.len(),
        inj_accepted.len(),
        inj_rejected.len()
    );
    let mut g = c.benchmark_group("module_c_decision_s3");
    for (name, list) in [
        ("accepted", &accepted),
        ("rejected", &rejected),
        ("injected_accepted", &inj_accepted),
        ("injected_rejected", &inj_rejected),
    ] {
        if list.is_empty() {
            continue;
        }
        let mut i = 0;
        g.bench_function(name, |b| {
            // By reference: criterion frees the cloned state (its legs and
            // their segments) outside the timing, as it is no part of a
            // decision.
            b.iter_batched_ref(
                || {
                    i = (i + 1) % list.len();
                    (adj.clone(), list[i].clone())
                },
                |(adj, a)| black_box(adj.decide(a, a.start)),
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();

    let mut g = c.benchmark_group("module_c_backlog_s3");
    g.warm_up_time(std::time::Duration::from_secs(1));
    g.measurement_time(std::time::Duration::from_secs(3));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("prefetch thread");
    let batches: Vec<&[Alert]> = injected.chunks(8).collect();
    // Kept from batch to batch, as the service keeps it: its replica is
    // copied anew only after a batch changed the routes.
    let mut look = Lookahead::new();
    for mode in Backlog::ALL {
        let mut i = 0;
        let name = match mode {
            Backlog::Sequential => "batch8_alone",
            Backlog::Prefetch => "batch8_prefetch",
            Backlog::Lookahead => "batch8_lookahead",
        };
        g.bench_function(name, |b| {
            b.iter_batched_ref(
                || {
                    i = (i + 1) % batches.len();
                    (adj.clone(), batches[i])
                },
                |(adj, batch)| {
                    if mode == Backlog::Prefetch {
                        let job = adj.prefetch(batch, mid);
                        pool.spawn(move || job.run(pb));
                    }
                    if mode == Backlog::Lookahead {
                        look.decide_backlog(adj, batch, mid, &pool, &mut |_, _, d| {
                            black_box(d);
                            true
                        });
                    } else {
                        for a in batch.iter() {
                            black_box(adj.decide(a, mid));
                        }
                    }
                    adj.end_prefetch()
                },
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, decision);
criterion_main!(benches);
