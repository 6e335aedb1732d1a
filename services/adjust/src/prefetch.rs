//! Geometry for alerts still waiting, laid out on another thread while the
//! adjuster decides the ones before them (issue 14: a backlog at 5 000
//! alerts/s).
//!
//! Decisions of one boundary are sequential: each sees the routes the one
//! before it left. But most of a decision's time goes into legs and the
//! screen's fastest-slot bounds, and those are pure functions of two places
//! ([`Problem::adhoc_leg`], [`Problem::adhoc_fastest_slots_bound`]): a
//! [`Prefetch`] computes the ones the waiting alerts will most likely ask
//! for, from the routes as they were when the batch began, into a memo the
//! adjuster looks into before computing one itself. A guess that the
//! decisions before made stale is never asked for; an answer taken from the
//! memo is the one the adjuster would have computed, so every decision is
//! the same with or without a prefetch running.

use fortune_model::{Alert, AlertId};
use fortune_plan::leg::LegEnd;
use fortune_plan::problem::{Leg, Problem, Stop};
use nalgebra::Point2;
use rustc_hash::FxHashMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

/// A place as the memo knows it: position and altitude, bit for bit (the
/// legs depend on nothing else of a stop).
type PlaceKey = (u64, u64, u64);
type LegKey = (PlaceKey, PlaceKey, LegEnd);

fn place_key(s: &Stop) -> PlaceKey {
    (s.pos.x.to_bits(), s.pos.y.to_bits(), s.h.to_bits())
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A poisoned memo only means a prefetch panicked: what it holds was
    // inserted whole.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The screen's arrival estimate at a place `dist` metres away for a UAV
/// that can leave in slot `leave`: the straight line at the fastest level,
/// plus a slot (the prefetch orders UAVs by it as the screen does).
pub(crate) fn arrival_estimate(leave: u32, dist: f64, v_max_m_per_slot: f64) -> u32 {
    leave + (dist / v_max_m_per_slot).ceil() as u32 + 1
}

/// `got`, counted as a hit or a miss.
fn counted<T>(got: Option<T>, hits: &AtomicUsize, misses: &AtomicUsize) -> Option<T> {
    let counter = if got.is_some() { hits } else { misses };
    counter.fetch_add(1, Ordering::Relaxed);
    got
}

/// The memo one batch's prefetch fills and its decisions read.
#[derive(Default)]
pub(crate) struct Memo {
    legs: Mutex<FxHashMap<LegKey, Option<Leg>>>,
    /// Only bounds that were found (`Some`): a `None` may mean that a band
    /// had no graph yet when the prefetch asked.
    fastest: Mutex<FxHashMap<LegKey, u32>>,
    /// The batch's alerts, in the order they are decided.
    ids: Vec<AlertId>,
    /// How many of them the adjuster has begun to decide: the prefetch
    /// skips those.
    begun: AtomicUsize,
    /// The batch is decided: the prefetch stops.
    over: AtomicBool,
    laid_out: AtomicUsize,
    bounds_found: AtomicUsize,
    leg_hits: AtomicUsize,
    leg_misses: AtomicUsize,
    bound_hits: AtomicUsize,
    bound_misses: AtomicUsize,
}

impl Memo {
    /// The adjuster begins to decide `alert`.
    pub(crate) fn begin(&self, alert: AlertId) {
        if let Some(i) = self.ids.iter().position(|&a| a == alert) {
            self.begun.fetch_max(i + 1, Ordering::AcqRel);
        }
    }

    /// The leg from `from` to `to`, if the prefetch laid it out (taken:
    /// the adjuster keeps it from then on).
    pub(crate) fn take_leg(&self, from: &Stop, to: &Stop, end: LegEnd) -> Option<Option<Leg>> {
        let got = lock(&self.legs).remove(&(place_key(from), place_key(to), end));
        counted(got, &self.leg_hits, &self.leg_misses)
    }

    /// [`Problem::adhoc_fastest_slots_bound`] from `from` to `to`, if the
    /// prefetch found it.
    pub(crate) fn fastest(&self, from: &Stop, to: &Stop, end: LegEnd) -> Option<u32> {
        let got = lock(&self.fastest)
            .get(&(place_key(from), place_key(to), end))
            .copied();
        counted(got, &self.bound_hits, &self.bound_misses)
    }

    pub(crate) fn finish(&self) -> PrefetchStats {
        self.over.store(true, Ordering::Release);
        let n = |c: &AtomicUsize| c.load(Ordering::Relaxed);
        PrefetchStats {
            laid_out: n(&self.laid_out),
            bounds_found: n(&self.bounds_found),
            leg_hits: n(&self.leg_hits),
            leg_misses: n(&self.leg_misses),
            bound_hits: n(&self.bound_hits),
            bound_misses: n(&self.bound_misses),
        }
    }
}

/// What a batch's prefetch did, as its decisions saw it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct PrefetchStats {
    /// Legs the prefetch laid out.
    pub laid_out: usize,
    /// Fastest-slot bounds it found.
    pub bounds_found: usize,
    /// Legs the decisions took from it, and legs they laid out themselves.
    pub leg_hits: usize,
    pub leg_misses: usize,
    /// Bounds the decisions took from it, and bounds they found themselves.
    pub bound_hits: usize,
    pub bound_misses: usize,
}

impl std::ops::AddAssign for PrefetchStats {
    fn add_assign(&mut self, o: Self) {
        self.laid_out += o.laid_out;
        self.bounds_found += o.bounds_found;
        self.leg_hits += o.leg_hits;
        self.leg_misses += o.leg_misses;
        self.bound_hits += o.bound_hits;
        self.bound_misses += o.bound_misses;
    }
}

/// Where a UAV flies to an alert from, as the batch began.
#[derive(Clone, Debug)]
pub(crate) struct UavAt {
    pub uav: usize,
    pub rho: f64,
    /// The stop it leaves from, and the first slot it can leave in.
    pub from: Stop,
    pub leave: u32,
    /// Its next visit's stop, if any.
    pub next: Option<Stop>,
}

/// The legs and bounds a batch of alerts will likely ask for; [`Prefetch::run`]
/// computes them (on any thread) until the batch is decided. Made by
/// [`crate::Adjuster::prefetch`].
pub struct Prefetch {
    alerts: Vec<Alert>,
    uavs: Vec<UavAt>,
    /// UAVs looked at per alert, nearest first.
    per_alert: usize,
    v_max_m_per_slot: f64,
    memo: Arc<Memo>,
}

impl Prefetch {
    pub(crate) fn new(
        alerts: &[Alert],
        uavs: Vec<UavAt>,
        per_alert: usize,
        v_max_m_per_slot: f64,
    ) -> (Self, Arc<Memo>) {
        let memo = Arc::new(Memo {
            ids: alerts.iter().map(|a| a.id).collect(),
            ..Memo::default()
        });
        let p = Self {
            alerts: alerts.to_vec(),
            uavs,
            per_alert,
            v_max_m_per_slot,
            memo: Arc::clone(&memo),
        };
        (p, memo)
    }

    /// Lay out, alert by alert in the batch's order, for the UAVs nearest
    /// to each by arrival estimate (the screen's order): the fastest-slot
    /// bound from the alert to the UAV's next visit, the leg to the alert
    /// and the leg on to that visit (whether the screen will discard the
    /// UAV first depends on its energy; about half the legs laid out here
    /// are asked for). Skips alerts the adjuster has begun and stops when
    /// the batch is decided.
    pub fn run(&self, pb: &Problem) {
        let memo = &*self.memo;
        let mut altitudes: FxHashMap<(u64, u64), f64> = FxHashMap::default();
        let mut near: Vec<(u32, f64, usize)> = Vec::with_capacity(self.uavs.len());
        let mut i = 0;
        while i < self.alerts.len() {
            if memo.over.load(Ordering::Acquire) {
                return;
            }
            i = i.max(memo.begun.load(Ordering::Acquire));
            let Some(a) = self.alerts.get(i) else {
                return;
            };
            let apos = Point2::new(a.x, a.y);
            near.clear();
            for (j, u) in self.uavs.iter().enumerate() {
                let dist = (apos - u.from.pos).norm();
                let est = arrival_estimate(u.leave, dist, self.v_max_m_per_slot);
                if est <= a.end {
                    near.push((est, dist, j));
                }
            }
            near.sort_by(|x, y| {
                x.0.cmp(&y.0)
                    .then(x.1.total_cmp(&y.1))
                    .then(self.uavs[x.2].uav.cmp(&self.uavs[y.2].uav))
            });
            for &(_, _, j) in near.iter().take(self.per_alert) {
                // The adjuster got here first: on to an alert ahead of it.
                if memo.over.load(Ordering::Acquire) || memo.begun.load(Ordering::Acquire) > i {
                    break;
                }
                let u = &self.uavs[j];
                let h = *altitudes
                    .entry((a.id.0 as u64, u.rho.to_bits()))
                    .or_insert_with(|| pb.collection_altitude_for(u.uav, a.h));
                let here = Stop {
                    pos: apos,
                    h,
                    poi: None,
                };
                if let Some(next) = &u.next {
                    self.bound(pb, &here, next);
                }
                self.leg(pb, &u.from, &here);
                if let Some(next) = &u.next {
                    self.leg(pb, &here, next);
                }
            }
            i += 1;
        }
    }

    fn leg(&self, pb: &Problem, from: &Stop, to: &Stop) {
        let key = (place_key(from), place_key(to), LegEnd::Hover);
        if lock(&self.memo.legs).contains_key(&key) {
            return;
        }
        let leg = pb.adhoc_leg(from, to, LegEnd::Hover);
        lock(&self.memo.legs).insert(key, leg);
        self.memo.laid_out.fetch_add(1, Ordering::Relaxed);
    }

    fn bound(&self, pb: &Problem, from: &Stop, to: &Stop) {
        let key = (place_key(from), place_key(to), LegEnd::Hover);
        if lock(&self.memo.fastest).contains_key(&key) {
            return;
        }
        if let Some(k) = pb.adhoc_fastest_slots_bound(from, to, LegEnd::Hover) {
            lock(&self.memo.fastest).insert(key, k);
            self.memo.bounds_found.fetch_add(1, Ordering::Relaxed);
        }
    }
}
