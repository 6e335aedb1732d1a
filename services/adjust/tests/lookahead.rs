//! A backlog on two threads ([`Lookahead`]): the adjuster and a replica
//! take the waiting alerts in turn until one is accepted. The records and
//! the routes must be those of deciding one after the other, for every
//! online method, whatever mix of single decisions and backlogs a driver
//! makes (a single accepted decision puts the replica out of step), and
//! when the driver stops a backlog part way.

mod common;

use common::{planned, random_alerts};
use fortune_adjust::{
    Adjuster, AdjusterConfig, DecisionRecord, Lookahead, LookaheadStats, OnlineMethod,
};
use fortune_model::presets::Preset;
use fortune_model::{Alert, UavId};
use proptest::prelude::*;

/// Random alerts in boundaries of up to `size` (a backlog), each
/// boundary's alerts sharing its first one's start.
fn backlogs(preset: Preset, seed: u64, n: usize, size: usize) -> Vec<Vec<Alert>> {
    let (sc, _, _) = planned(preset);
    random_alerts(sc, seed, n)
        .chunks(size)
        .map(|c| {
            c.iter()
                .map(|a| Alert {
                    start: c[0].start,
                    end: c[0].start + (a.end - a.start),
                    ..a.clone()
                })
                .collect()
        })
        .collect()
}

/// How a driver takes one boundary.
#[derive(Clone, Copy, Debug)]
enum Take {
    /// One `decide` after the other.
    Single,
    /// `decide_backlog`, stopped after this many are handed out (then the
    /// rest in a second call).
    Backlog { stop_after: usize },
    /// `decide_backlog` on the boundary's alerts, then on re-sends of the
    /// alerts accepted so far, one at a time (answered from the records).
    Resent,
}

fn check(
    preset: Preset,
    method: OnlineMethod,
    seed: u64,
    takes: &[Take],
    patient: bool,
    stats: &mut LookaheadStats,
) -> Result<usize, TestCaseError> {
    let (sc, pb, routes) = planned(preset);
    let new = || Adjuster::new(pb, routes.clone(), method, AdjusterConfig::default(), seed);
    let (mut one, mut two) = (new(), new());
    let mut look = if patient {
        Lookahead::new().patient()
    } else {
        Lookahead::new()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a thread");
    let mut accepted = 0;
    let mut take = takes.iter().cycle();
    let mut taken: Vec<Alert> = Vec::new();
    for mut batch in backlogs(preset, seed, 60, 6) {
        let now = batch[0].due_slot(sc.params.t0);
        let mut got: Vec<(usize, DecisionRecord)> = Vec::new();
        match *take.next().unwrap_or(&Take::Single) {
            Take::Single => {
                for (i, a) in batch.iter().enumerate() {
                    got.push((i, two.decide(a, now)));
                }
            }
            Take::Resent => {
                let fresh = batch.len();
                batch.extend(taken.iter().cloned());
                let n =
                    look.decide_backlog(&mut two, &batch[..fresh], now, &pool, &mut |_, i, d| {
                        got.push((i, d));
                        true
                    });
                prop_assert_eq!(n, fresh);
                for i in fresh..batch.len() {
                    let n =
                        look.decide_backlog(&mut two, &batch[i..=i], now, &pool, &mut |_, _, d| {
                            got.push((i, d));
                            true
                        });
                    prop_assert_eq!(n, 1);
                }
            }
            Take::Backlog { stop_after } => {
                let mut done = 0;
                while done < batch.len() {
                    let mut seen = 0;
                    let n = look.decide_backlog(
                        &mut two,
                        &batch[done..],
                        now,
                        &pool,
                        &mut |adj, i, d| {
                            // The adjuster is in the state after the decision.
                            assert_eq!(adj.decided(d.alert), Some(&d));
                            got.push((done + i, d));
                            seen += 1;
                            seen < stop_after
                        },
                    );
                    prop_assert!(n >= stop_after.min(batch.len() - done) && n > 0);
                    prop_assert_eq!(n, seen);
                    done += n;
                }
            }
        }
        prop_assert_eq!(got.len(), batch.len());
        for (k, (i, d)) in got.into_iter().enumerate() {
            prop_assert_eq!(i, k, "handed out in order");
            let a = &batch[i];
            prop_assert_eq!(&d, &one.decide(a, now), "alert {:?}", a);
            prop_assert_eq!(two.decided(a.id), Some(&d));
            if d.accepted() && !taken.iter().any(|t| t.id == a.id) {
                accepted += 1;
                taken.push(a.clone());
            }
        }
    }
    for m in 0..pb.n_uav() {
        let u = UavId(m as u32);
        prop_assert_eq!(one.route(u), two.route(u));
        prop_assert_eq!(one.segments_of(u), two.segments_of(u));
    }
    *stats += look.stats;
    Ok(accepted)
}

fn takes() -> impl Strategy<Value = Vec<Take>> {
    proptest::collection::vec(
        prop_oneof![
            Just(Take::Single),
            (1usize..8).prop_map(|stop_after| Take::Backlog { stop_after }),
            Just(Take::Resent),
        ],
        1..5,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, ..ProptestConfig::default() })]

    #[test]
    fn backlogs_decide_as_one_after_the_other(
        seed in 0u64..1_000,
        takes in takes(),
        patient in any::<bool>(),
    ) {
        let mut stats = LookaheadStats::default();
        for preset in [Preset::S1, Preset::S3] {
            for method in OnlineMethod::ALL {
                check(preset, method, seed, &takes, patient, &mut stats)?;
            }
        }
        if takes.iter().any(|t| matches!(t, Take::Backlog { .. })) {
            prop_assert!(stats.rounds > 0, "{:?}", stats);
        }
    }
}

/// The paths through a round are all taken over these runs (patient: the
/// replica takes an alert in every round): decisions handed out from both
/// threads, decisions after an accepted one dropped, accepted ones the
/// replica took (the adjuster takes its routes), the replica catching up on
/// an accepted alert, and copied anew.
#[test]
fn every_outcome_of_a_round_is_exercised() {
    let mut stats = LookaheadStats::default();
    let mut accepted = 0;
    for seed in 0..4 {
        for method in [OnlineMethod::Greedy, OnlineMethod::Dist] {
            let all = [Take::Backlog { stop_after: 100 }, Take::Resent];
            accepted += check(Preset::S3, method, seed, &all, true, &mut stats).expect("same");
        }
    }
    eprintln!("{accepted} accepted; {stats:?}");
    assert!(
        stats.by_replica > 0 && stats.by_adjuster > 0 && stats.dropped > 0 && stats.taken_over > 0,
        "{stats:?}"
    );
    // Replicas caught up on accepted alerts, and copied when they could
    // not (they accepted one after it, or a last alert decided alone was).
    assert!(stats.catch_ups > 0 && stats.copies > 1, "{stats:?}");
}

/// A decision that panics on the replica's thread reaches the caller as a
/// panic once the round ends: it never leaves the caller waiting for it.
#[test]
fn a_panic_on_the_replica_reaches_the_caller() {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let (sc, pb, routes) = planned(Preset::S1);
        let mut adj = Adjuster::new(
            pb,
            routes.clone(),
            OnlineMethod::Greedy,
            AdjusterConfig::default(),
            1,
        );
        let batch = &backlogs(Preset::S1, 1, 6, 6)[0];
        let now = batch[0].due_slot(sc.params.t0);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .expect("a thread");
        let mut look = Lookahead::new().patient().failing_replica();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            look.decide_backlog(&mut adj, batch, now, &pool, &mut |_, _, _| true)
        }));
        let _ = tx.send(r.is_err());
    });
    let got = rx.recv_timeout(std::time::Duration::from_secs(120));
    assert_eq!(got, Ok(true), "the caller saw the panic (not a hang)");
}
