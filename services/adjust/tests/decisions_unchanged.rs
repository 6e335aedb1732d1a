//! Module C's decisions and the routes they fly, pinned: a change that
//! makes Module C faster must decide the same (issue 14). The reference
//! file was written by the code before that work (commit 8e62a51) with
//! `FORTUNE_BLESS_DECISIONS=1 cargo test --release -p fortune-adjust --test
//! decisions_unchanged`; a change that means to decide differently
//! rewrites it the same way and says why in its commit.
//!
//! Per preset (s1, s3, city), ES²A's plan, greedy and random online, the
//! preset's alerts plus 60 drawn as the injector draws them: every decision
//! record, and a digest of every UAV's flown segments. The same with a
//! prefetch ([`Adjuster::prefetch`]) laying out each boundary's legs
//! first, and beside the decisions on another thread; and with each
//! boundary decided on two threads ([`Lookahead`]).

use fortune_adjust::{
    Adjuster, AdjusterConfig, Lookahead, LookaheadStats, OnlineMethod, PrefetchStats,
};
use fortune_model::alerts::random_alert;
use fortune_model::presets::{self, Preset};
use fortune_model::{AlertId, UavId};
use fortune_plan::opt::Stopping;
use fortune_plan::route::Route;
use fortune_plan::{Method, Problem};
use rand::SeedableRng;
use std::path::Path;

/// FNV-1a: a digest stable across platforms and runs.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// How the alerts of one boundary are decided.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Prefetching {
    Off,
    /// The batch's prefetch runs to its end, then the batch is decided.
    First,
    /// The prefetch runs on another thread while the batch is decided.
    Beside,
    /// On two threads, the adjuster and a replica ([`Lookahead`]).
    TwoThreads,
}

fn record(prefetching: Prefetching, stats: &mut PrefetchStats) -> Vec<String> {
    record_with(prefetching, stats, &mut LookaheadStats::default())
}

fn record_with(
    prefetching: Prefetching,
    stats: &mut PrefetchStats,
    ahead: &mut LookaheadStats,
) -> Vec<String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a thread");
    let mut out = Vec::new();
    for preset in [Preset::S1, Preset::S3, Preset::City] {
        let sc = presets::generate(preset, 2, None).expect("preset");
        let pb = Problem::new(&sc, sc.offline_tasks()).expect("problem");
        let off = fortune_plan::run(&pb, Method::Es2a, 1, &Stopping::default(), &mut |_| {});
        out.push(format!("{preset} offline fitness {}", off.fitness));
        for method in [OnlineMethod::Greedy, OnlineMethod::Random] {
            let routes = Route::from_decoded(&pb, &off.decoded);
            let mut adj = Adjuster::new(&pb, routes, method, AdjusterConfig::default(), 1);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
            let mut alerts = sc.alerts.clone();
            for i in 0..60 {
                let at = (i * 3) % sc.params.slots;
                alerts.push(random_alert(&mut rng, &sc, AlertId(500_000 + i), at));
            }
            alerts.sort_by_key(|a| (a.start, a.id.0));
            // Patient: every second decision is the replica's, however busy
            // the machine running the tests is.
            let mut look = Lookahead::new().patient();
            for batch in alerts.chunk_by(|a, b| a.start == b.start) {
                let now = batch[0].start;
                let mut decide = |adj: &mut Adjuster| {
                    for a in batch {
                        let d = adj.decide(a, now);
                        out.push(format!(
                            "{preset} {method} {}",
                            serde_json::to_string(&d).expect("json")
                        ));
                    }
                };
                match prefetching {
                    Prefetching::Off => decide(&mut adj),
                    Prefetching::TwoThreads => {
                        let mut rec =
                            |_: &Adjuster, _: usize, d: fortune_adjust::DecisionRecord| {
                                out.push(format!(
                                    "{preset} {method} {}",
                                    serde_json::to_string(&d).expect("json")
                                ));
                                true
                            };
                        let n = look.decide_backlog(&mut adj, batch, now, &pool, &mut rec);
                        assert_eq!(n, batch.len());
                    }
                    Prefetching::First => {
                        adj.prefetch(batch, now).run(&pb);
                        decide(&mut adj);
                    }
                    Prefetching::Beside => {
                        let job = adj.prefetch(batch, now);
                        std::thread::scope(|s| {
                            s.spawn(|| job.run(&pb));
                            decide(&mut adj);
                            // Ends the prefetch; the scope waits for it.
                            *stats += adj.end_prefetch().expect("a prefetch ran");
                        });
                    }
                }
                if let Some(st) = adj.end_prefetch() {
                    *stats += st;
                }
            }
            *ahead += look.stats;
            for m in 0..pb.n_uav() {
                let segs = serde_json::to_string(&adj.segments_of(UavId(m as u32))).expect("json");
                out.push(format!(
                    "{preset} {method} uav {m} {:016x}",
                    fnv1a(segs.as_bytes())
                ));
            }
        }
    }
    out
}

fn reference() -> Vec<String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/decisions.txt");
    if std::env::var_os("FORTUNE_BLESS_DECISIONS").is_some() {
        let got = record(Prefetching::Off, &mut PrefetchStats::default());
        std::fs::write(&path, got.join("\n") + "\n").expect("write the reference");
    }
    let want = std::fs::read_to_string(&path).expect("tests/data/decisions.txt");
    want.lines().map(str::to_owned).collect()
}

fn assert_same(want: &[String], got: &[String]) {
    let differ: Vec<usize> = (0..got.len().max(want.len()))
        .filter(|&i| want.get(i) != got.get(i))
        .collect();
    assert!(
        differ.is_empty(),
        "{} of {} lines differ; first, line {}:\n want {:?}\n got  {:?}",
        differ.len(),
        want.len(),
        differ[0] + 1,
        want.get(differ[0]),
        got.get(differ[0])
    );
    assert!(got.len() > 700, "{} lines", got.len());
}

#[test]
fn decisions_and_flown_routes_equal_the_reference() {
    let want = reference();
    assert_same(
        &want,
        &record(Prefetching::Off, &mut PrefetchStats::default()),
    );
}

/// Legs and bounds taken from a prefetch are the ones the adjuster would
/// have computed: the same decisions and routes. Laid out first, the
/// decisions take most of their legs from it (else the test would not
/// test it).
#[test]
fn decisions_with_a_prefetch_equal_the_reference() {
    let want = reference();
    let mut first = PrefetchStats::default();
    assert_same(&want, &record(Prefetching::First, &mut first));
    assert!(
        first.leg_hits > first.leg_misses && first.bound_hits > 0,
        "{first:?}"
    );
    let mut beside = PrefetchStats::default();
    assert_same(&want, &record(Prefetching::Beside, &mut beside));
    eprintln!("prefetch laid out first: {first:?}\nbeside: {beside:?}");
}

/// Decided on two threads, the adjuster and a replica taking the alerts of
/// a boundary in turn: the same decisions and routes, and the replica
/// takes many of them (else the test would not test it; patient: it takes
/// one in every round, however busy the machine is). `random` is decided
/// one at a time (its screen draws from the RNG).
#[test]
fn decisions_on_two_threads_equal_the_reference() {
    let want = reference();
    let mut ahead = LookaheadStats::default();
    assert_same(
        &want,
        &record_with(
            Prefetching::TwoThreads,
            &mut PrefetchStats::default(),
            &mut ahead,
        ),
    );
    eprintln!("on two threads: {ahead:?}");
    assert!(ahead.by_replica > 10 && ahead.rounds > 10, "{ahead:?}");
}
