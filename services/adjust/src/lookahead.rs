//! A backlog decided on two threads: the adjuster and a replica of it take
//! the waiting alerts in turn (issue 14: ≥ 5 000 alerts/s on 2 cores).
//!
//! The decisions of one boundary are sequential: each sees the routes the
//! one before it left. But a decision that rejects leaves the adjuster as it
//! found it (what it laid out for the alert is forgotten, and nothing else
//! changes), and almost every decision of a backlog rejects: in the suite's
//! 5 000/s run on s3, 49 of 75 121 alerts were accepted. So as long as no
//! alert is accepted, the adjuster and a replica of it (the same routes
//! and caches) are in the same state, and either can decide any waiting
//! alert: both take the next alert not yet taken, on two threads. The
//! decisions are handed out in order; at the first accepted one, the
//! decisions taken after it (on the state before it) are dropped, the
//! adjuster takes the state of whichever decided it, and the other is
//! left in the state before it. That one becomes the replica and catches
//! up by deciding the accepted alert itself (the decision is
//! deterministic), on the replica's thread at the start of the next round
//! while the adjuster's thread goes on: a fraction of a copy of the routes
//! and caches (0.6–1 ms on s3), and off the adjuster's path. It is copied
//! anew only when that cannot be (it accepted an alert after the accepted
//! one, or the adjuster's routes changed meanwhile by another call).
//! `random` is never decided ahead: its screen draws from the RNG whatever
//! it decides.

use crate::adjuster::Adjuster;
use fortune_model::Alert;
use fortune_model::decision::DecisionRecord;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// How a real-time adjuster decides a backlog of alerts (more than one
/// waiting at a boundary). The same decisions in every mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Backlog {
    /// One after the other on one thread.
    Sequential,
    /// One after the other, with the legs the waiting ones will ask for
    /// laid out on a second thread ([`Adjuster::prefetch`]).
    Prefetch,
    /// On two threads, the adjuster and a replica of it taking the
    /// waiting alerts in turn until one is accepted ([`Lookahead`]).
    #[default]
    Lookahead,
}

impl Backlog {
    pub const ALL: [Backlog; 3] = [Self::Sequential, Self::Prefetch, Self::Lookahead];

    pub fn name(self) -> &'static str {
        match self {
            Self::Sequential => "sequential",
            Self::Prefetch => "prefetch",
            Self::Lookahead => "lookahead",
        }
    }
}

impl fmt::Display for Backlog {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Backlog {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                format!("unknown backlog mode '{s}' (expected sequential, prefetch or lookahead)")
            })
    }
}

/// What the decisions ahead came to.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LookaheadStats {
    /// Rounds: runs of the backlog decided on both threads, each ended by
    /// an accepted alert or the end of the backlog.
    pub rounds: usize,
    /// Decisions handed out, taken on the caller's thread and on the
    /// replica's.
    pub by_adjuster: usize,
    pub by_replica: usize,
    /// Decisions taken after an accepted one, on the state before it:
    /// dropped, and taken again in the next round.
    pub dropped: usize,
    /// Accepted decisions the replica took: the adjuster took its routes.
    pub taken_over: usize,
    /// Replicas copied (at the first round, and after the adjuster's routes
    /// changed other than by a round's accepted alert), and the time the
    /// copies took, ns.
    pub copies: usize,
    pub copy_ns: u64,
    /// Replicas brought in step by deciding the accepted alert of the round
    /// before, and the time that took (on the replica's thread, or on the
    /// caller's while idle), ns.
    pub catch_ups: usize,
    pub catch_up_ns: u64,
}

impl std::ops::AddAssign for LookaheadStats {
    fn add_assign(&mut self, o: Self) {
        self.rounds += o.rounds;
        self.by_adjuster += o.by_adjuster;
        self.by_replica += o.by_replica;
        self.dropped += o.dropped;
        self.taken_over += o.taken_over;
        self.copies += o.copies;
        self.copy_ns += o.copy_ns;
        self.catch_ups += o.catch_ups;
        self.catch_up_ns += o.catch_up_ns;
    }
}

/// The replica a backlog is decided on beside the adjuster (see the module
/// docs). One per adjuster: it is kept in step with the adjuster it was
/// copied from, catches up on the accepted alert that ended a round, and
/// is copied anew when it cannot (the adjuster's routes changed in
/// between, by whatever other call).
#[derive(Default)]
pub struct Lookahead<'a> {
    /// `None`: never copied, or out of step and dropped.
    replica: Option<Adjuster<'a>>,
    /// The accepted alert that ended the last round, which the replica (in
    /// the state before it) has still to decide to be in step again.
    behind: Option<Behind>,
    /// Test hook: in every round the adjuster's thread waits until the
    /// replica has taken an alert, however busy the machine is.
    patient: bool,
    /// Test hook: the replica's decisions panic.
    failing: bool,
    pub stats: LookaheadStats,
}

/// An accepted alert a replica missed, and the adjuster's generation once
/// it was accepted: the replica is in step after deciding it only if the
/// adjuster has not moved on since and the decision comes out the same.
struct Behind {
    alert: Alert,
    now: u32,
    record: DecisionRecord,
    generation: u64,
}

impl Behind {
    /// `adj` has just accepted `alert` at `now`, deciding `record`.
    fn after(adj: &Adjuster<'_>, alert: &Alert, now: u32, record: &DecisionRecord) -> Self {
        Self {
            alert: alert.clone(),
            now,
            record: record.clone(),
            generation: adj.generation(),
        }
    }

    /// Decide the missed alert on `replica`: whether it is in step now (if
    /// not, it is to be dropped).
    fn catch_up(&self, replica: &mut Adjuster<'_>, stats: &mut LookaheadStats) -> bool {
        let clock = Instant::now();
        let d = replica.decide(&self.alert, self.now);
        replica.clear_records();
        stats.catch_ups += 1;
        stats.catch_up_ns += clock.elapsed().as_nanos() as u64;
        // The same decision on the same routes makes the same routes: the
        // replica follows the adjuster again.
        let same = d == self.record;
        if same {
            replica.follow(self.generation);
        }
        same
    }
}

/// Who decided an alert of a round.
#[derive(Clone, Copy, PartialEq, Eq)]
enum By {
    Adjuster,
    Replica,
}

impl<'a> Lookahead<'a> {
    pub fn new() -> Self {
        Self::default()
    }

    #[doc(hidden)]
    pub fn patient(mut self) -> Self {
        self.patient = true;
        self
    }

    #[doc(hidden)]
    pub fn failing_replica(mut self) -> Self {
        self.failing = true;
        self
    }

    /// Bring the replica in step with `adj` now, by catching up or by a
    /// copy (a driver calls this while idle, so that the next backlog does
    /// not start behind).
    pub fn prepare(&mut self, adj: &mut Adjuster<'a>) {
        if !adj.can_look_ahead() {
            return;
        }
        if let Some(b) = self.behind(adj)
            && let Some(r) = self.replica.as_mut()
            && !b.catch_up(r, &mut self.stats)
        {
            self.replica = None;
        }
        self.copy_if_out_of_step(adj);
    }

    /// The accepted alert the replica is to catch up on, if it still can:
    /// the adjuster's routes have not changed since (otherwise the replica
    /// is dropped).
    fn behind(&mut self, adj: &Adjuster<'a>) -> Option<Behind> {
        let b = self.behind.take()?;
        if b.generation == adj.generation() && self.replica.is_some() {
            Some(b)
        } else {
            self.replica = None;
            None
        }
    }

    fn copy_if_out_of_step(&mut self, adj: &mut Adjuster<'a>) {
        if self
            .replica
            .as_ref()
            .is_none_or(|r| r.generation() != adj.generation())
        {
            let clock = Instant::now();
            self.replica = Some(adj.replica());
            self.stats.copies += 1;
            self.stats.copy_ns += clock.elapsed().as_nanos() as u64;
        }
    }

    /// Decide `alerts` at slot `now` in their order, on this thread and on
    /// `pool`'s (see the module docs), handing each decision to `emit` on
    /// this thread, in order, with the adjuster in the state after it (an
    /// accepted one's routes are there). The decisions, and `adj` after
    /// them, are those of `adj.decide` on each in turn, and their records
    /// are kept in `adj`. When `emit` returns `false` no further alert is
    /// taken, but the ones being decided are still handed out; the number
    /// handed out is returned (the rest are for a later call).
    pub fn decide_backlog(
        &mut self,
        adj: &mut Adjuster<'a>,
        alerts: &[Alert],
        now: u32,
        pool: &rayon::ThreadPool,
        emit: &mut dyn FnMut(&Adjuster<'a>, usize, DecisionRecord) -> bool,
    ) -> usize {
        let mut done = 0;
        // Repeats are answered from the records, which a replica does not
        // hold: such a backlog is decided one after the other.
        let mut ids: Vec<_> = alerts.iter().map(|a| a.id).collect();
        ids.sort();
        let repeats =
            ids.windows(2).any(|w| w[0] == w[1]) || ids.iter().any(|&id| adj.decided(id).is_some());
        while done < alerts.len() {
            if repeats || !adj.can_look_ahead() || done + 1 == alerts.len() {
                let before = adj.generation();
                let in_step = self
                    .replica
                    .as_ref()
                    .is_some_and(|r| r.generation() == before);
                let d = adj.decide(&alerts[done], now);
                // Accepted here (not answered from the records): a replica
                // in step before it can catch up on it too.
                if in_step && adj.can_look_ahead() && adj.generation() != before {
                    self.behind = Some(Behind::after(adj, &alerts[done], now, &d));
                }
                done += 1;
                self.stats.by_adjuster += 1;
                if !emit(adj, done - 1, d) {
                    break;
                }
                continue;
            }
            let (handed, go_on) = self.round(adj, &alerts[done..], now, pool, &mut |adj, i, d| {
                emit(adj, done + i, d)
            });
            done += handed;
            if !go_on {
                break;
            }
        }
        done
    }

    /// One round over `alerts` (see the module docs): how many were handed
    /// out, and whether `emit` wants more.
    fn round(
        &mut self,
        adj: &mut Adjuster<'a>,
        alerts: &[Alert],
        now: u32,
        pool: &rayon::ThreadPool,
        emit: &mut dyn FnMut(&Adjuster<'a>, usize, DecisionRecord) -> bool,
    ) -> (usize, bool) {
        // A replica behind by the last round's accepted alert catches up
        // on its own thread, first thing; otherwise it is copied here.
        let behind = self.behind(adj);
        if behind.is_none() {
            self.copy_if_out_of_step(adj);
        }
        let Some(replica) = self.replica.as_mut() else {
            unreachable!("in step, behind or copied")
        };
        self.stats.rounds += 1;
        let n = alerts.len();
        // The next alert not taken (those before it are taken, in order);
        // the first accepted one (none after it is taken, and decisions
        // after it are dropped); no more takers.
        let next = AtomicUsize::new(0);
        let accepted = AtomicUsize::new(usize::MAX);
        let halt = AtomicBool::new(false);
        let replica_done = AtomicBool::new(false);
        // The replica's state holds an accepted alert of this round, or
        // its catch-up failed: it cannot stay the replica.
        let replica_spoilt = AtomicBool::new(false);
        let mut catching_up = LookaheadStats::default();
        let results: Mutex<Vec<Option<(DecisionRecord, By)>>> = Mutex::new(vec![None; n]);
        // The caller's thread sleeps while it waits for the replica's next
        // decision (a spin would take the CPU the injector and the fleet
        // need on 2 cores): the replica wakes it after each.
        let caller = std::thread::current();
        let store = |i: usize, d: DecisionRecord, by: By| {
            if d.accepted() {
                accepted.fetch_min(i, Ordering::AcqRel);
            }
            lock(&results)[i] = Some((d, by));
            if by == By::Replica {
                caller.unpark();
            }
        };
        let take = || {
            if halt.load(Ordering::Acquire) {
                return None;
            }
            let i = next.fetch_add(1, Ordering::AcqRel);
            (i < n && i < accepted.load(Ordering::Acquire)).then_some(i)
        };
        let (patient, failing) = (self.patient, self.failing);
        let mut handed = 0;
        let mut go_on = true;
        let mut by = (0, 0);
        // Whether this thread accepted an alert (it takes none after).
        let mut mine_accepted = false;
        let replica_panicked = AtomicBool::new(false);
        pool.in_place_scope(|s| {
            s.spawn(|_| {
                // Done however the task ends: a decision that panics on the
                // replica's thread must not leave this one waiting for it
                // (the scope hands the panic on once the loop below ends).
                let _done = Done {
                    done: &replica_done,
                    panicked: &replica_panicked,
                    caller: &caller,
                };
                if let Some(b) = &behind
                    && !b.catch_up(replica, &mut catching_up)
                {
                    replica_spoilt.store(true, Ordering::Release);
                } else {
                    while let Some(i) = take() {
                        assert!(!failing, "the replica's decision failed (test hook)");
                        let d = replica.decide(&alerts[i], now);
                        let acc = d.accepted();
                        store(i, d, By::Replica);
                        if acc {
                            replica_spoilt.store(true, Ordering::Release);
                            break;
                        }
                    }
                }
            });
            while patient
                && next.load(Ordering::Acquire) == 0
                && !replica_done.load(Ordering::Acquire)
            {
                std::thread::yield_now();
            }
            loop {
                // Hand out, in order, the rejections decided so far (an
                // accepted one waits for the end of the round: its routes
                // may be the replica's).
                loop {
                    let ready = lock(&results)
                        .get_mut(handed)
                        .and_then(|r| r.take_if(|(d, _)| !d.accepted()));
                    let Some((d, who)) = ready else { break };
                    if who == By::Replica {
                        adj.record(d.clone());
                        by.1 += 1;
                    } else {
                        by.0 += 1;
                    }
                    handed += 1;
                    // Handed out even after `emit` said stop: it is
                    // decided, and in `adj`'s records.
                    if !emit(adj, handed - 1, d) && go_on {
                        go_on = false;
                        halt.store(true, Ordering::Release);
                    }
                }
                // Every alert before this is taken, and none after the
                // accepted one is: all of them are to be handed out.
                let limit = next
                    .load(Ordering::Acquire)
                    .min(n)
                    .min(accepted.load(Ordering::Acquire));
                if replica_done.load(Ordering::Acquire)
                    && (handed >= limit || replica_panicked.load(Ordering::Acquire))
                {
                    break;
                }
                match if mine_accepted { None } else { take() } {
                    Some(i) => {
                        let d = adj.decide(&alerts[i], now);
                        mine_accepted = d.accepted();
                        store(i, d, By::Adjuster);
                    }
                    // The replica is deciding one this thread waits for
                    // (a bounded sleep: a wake-up before the park is kept,
                    // but a bound costs nothing if one is ever lost).
                    None => std::thread::park_timeout(std::time::Duration::from_millis(1)),
                }
            }
        });
        let mut results = results.into_inner().unwrap_or_else(|e| e.into_inner());
        let cut = accepted.into_inner();
        // Decisions taken after the accepted one, on the state before it,
        // are dropped: their alerts are taken again.
        for (i, r) in results.iter_mut().enumerate().skip(handed) {
            if let Some((d, who)) = r.take_if(|_| i != cut) {
                self.stats.dropped += 1;
                if who == By::Adjuster {
                    adj.unrecord(d.alert);
                }
            }
        }
        replica.clear_records();
        self.stats.by_adjuster += by.0;
        self.stats.by_replica += by.1;
        self.stats += catching_up;
        let spoilt = replica_spoilt.into_inner();
        if cut < n {
            debug_assert_eq!(
                cut, handed,
                "every alert before the accepted one is handed out"
            );
            let Some((d, who)) = results[cut].take() else {
                unreachable!("an accepted alert's decision is stored")
            };
            // The one that did not decide it is the replica now: in the
            // state before it, unless it accepted an alert after it.
            let in_step_before = if who == By::Replica {
                // The adjuster may have accepted one after it meanwhile:
                // the replica's state is the one to go on from.
                adj.take_state_of(replica);
                adj.record(d.clone());
                self.stats.taken_over += 1;
                self.stats.by_replica += 1;
                !mine_accepted
            } else {
                self.stats.by_adjuster += 1;
                !spoilt
            };
            handed += 1;
            if in_step_before {
                self.behind = Some(Behind::after(adj, &alerts[cut], now, &d));
            } else {
                self.replica = None;
            }
            go_on = emit(adj, cut, d) && go_on;
        } else if spoilt {
            // Its catch-up came out another way (never seen): a copy next.
            self.replica = None;
        }
        (handed, go_on)
    }
}

/// Marks the replica's task of a round done when it ends, by returning or
/// by a panic, and wakes the caller's thread.
struct Done<'r> {
    done: &'r AtomicBool,
    panicked: &'r AtomicBool,
    caller: &'r std::thread::Thread,
}

impl Drop for Done<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.panicked.store(true, Ordering::Release);
        }
        self.done.store(true, Ordering::Release);
        self.caller.unpark();
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}
