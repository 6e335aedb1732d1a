//! The online adjuster: keeps every UAV's route and inserts Type-III visits.

use crate::prefetch::{Memo, Prefetch, PrefetchStats, UavAt, arrival_estimate};
use fortune_model::alerts::check_alert;
use fortune_model::decision::{Decision, DecisionRecord, RejectReason};
use fortune_model::{Alert, AlertId, Target, UavId, physics};
use fortune_plan::leg::{self, LegEnd};
use fortune_plan::problem::{Leg, Problem, Stop};
use fortune_plan::route::{LegSource, Place, Route, RouteVisit, TaskRef};
use nalgebra::Point2;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rustc_hash::{FxHashMap, FxHashSet};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

/// The online methods (SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnlineMethod {
    /// Module C: feasible set, cooperative groups under C2, net benefit,
    /// insert if ΔJ > 0.
    Greedy,
    /// On-DistG: the nearest feasible UAVs, no net-benefit test.
    Dist,
    /// On-RewdG: alerts of a slot by descending reward, nearest feasible
    /// UAVs, the rest reassigned when an alert's group is full (C2).
    Reward,
    /// On-RandA: feasible UAVs in random (seeded) order.
    Random,
    /// Reject every alert.
    None,
}

impl OnlineMethod {
    pub const ALL: [OnlineMethod; 5] = [
        Self::Greedy,
        Self::Dist,
        Self::Reward,
        Self::Random,
        Self::None,
    ];
    /// The order in which this method decides the alerts due at one slot
    /// boundary: by descending reward for `reward`, by id otherwise.
    pub fn decision_order(self, alerts: &mut [Alert]) {
        match self {
            OnlineMethod::Reward => {
                alerts.sort_by(|a, b| b.reward.total_cmp(&a.reward).then(a.id.cmp(&b.id)))
            }
            _ => alerts.sort_by_key(|a| a.id),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Greedy => "greedy",
            Self::Dist => "dist",
            Self::Reward => "reward",
            Self::Random => "random",
            Self::None => "none",
        }
    }
}

impl fmt::Display for OnlineMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for OnlineMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown online method '{s}' (expected greedy, dist, reward, random or none)"
                )
            })
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdjusterConfig {
    /// UAVs kept after the cheap screening (nearest by estimated arrival)
    /// for exact legs and group enumeration; bounds the work per alert so it
    /// stays fast for large fleets.
    pub candidates: usize,
}

impl Default for AdjusterConfig {
    fn default() -> Self {
        Self { candidates: 8 }
    }
}

/// A UAV that could take the alert after its current visit.
#[derive(Clone, Debug)]
struct Cand {
    /// The alert as a place for this UAV.
    place: Place,
    /// Cost of its current route (before the insertion).
    old_cost: Option<fortune_plan::route::RouteCost>,
    uav: usize,
    /// Insertion index in its route.
    k: usize,
    speed: usize,
    depart: u32,
    arrive: u32,
    /// First possible collecting slot.
    c0: u32,
    rate: f64,
    q: f64,
    /// Trial results per number of collecting slots (index n − 1).
    trials: Vec<Option<Option<Trial>>>,
}

#[derive(Clone, Debug)]
struct Trial {
    route: Route,
    d_energy: f64,
    d_eco: f64,
    /// Pre-planned data lost (Mbit), per task already in the plan.
    lost: Vec<(TaskRef, f64)>,
}

/// Legs known to the adjuster: the precomputed ones plus legs to alerts.
pub struct View<'a> {
    pb: &'a Problem,
    legs: &'a FxHashMap<(Place, Place), Leg>,
    stops: &'a FxHashMap<Place, Stop>,
}

impl LegSource for View<'_> {
    fn problem(&self) -> &Problem {
        self.pb
    }
    fn leg(&self, from: Place, to: Place) -> Option<&Leg> {
        match (from, to) {
            (Place::Stop(a), Place::Stop(b)) => self.pb.leg(a, b),
            _ => self.legs.get(&(from, to)),
        }
    }
    fn stop(&self, place: Place) -> Stop {
        match place {
            Place::Stop(s) => self.pb.stops[s],
            Place::Alert { .. } => self.stops[&place],
        }
    }
}

#[derive(Clone)]
pub struct Adjuster<'a> {
    pb: &'a Problem,
    method: OnlineMethod,
    config: AdjusterConfig,
    routes: Vec<Route>,
    /// The offline tasks the routes' visits refer to: the problem's, or a
    /// re-plan's ([`Adjuster::adopt`]); the problem's stops and legs stay.
    tasks: Vec<fortune_model::Task>,
    /// Planned data supply per offline task (Σ rate × collecting slots).
    supply: Vec<f64>,
    /// Planned value per offline task (completion + quality reward).
    value: Vec<f64>,
    /// Accepted alerts: (data supply, requirement, value).
    alert_supply: HashMap<AlertId, (f64, f64, f64)>,
    /// Least propulsion energy per metre over the speed levels, J/m.
    j_per_m_min: f64,
    /// Least power of any piece of flight, hovering or at a speed level, W:
    /// every airborne second costs at least this much.
    p_min_w: f64,

    legs: FxHashMap<(Place, Place), Leg>,
    /// Legs the exact check would have laid out and did not: from an alert
    /// to a screened-out UAV's next visit, and from an alert to a UAV's
    /// depot. The exact check lays out those legs for every UAV it looks
    /// at, and a trial whose route drops a visit flies on to the next one
    /// (or home) if that leg is known; so a trial lays out the deferred legs
    /// it could look up, and sees the same legs as without the deferral.
    deferred: FxHashSet<(Place, Place)>,
    stops: FxHashMap<Place, Stop>,
    /// [`Problem::adhoc_fastest_slots_within`] from an alert's place to a
    /// visit's, as the screen asked it last (UAVs share places and next
    /// visits): the limit asked and the answer.
    fastest_bounds: FxHashMap<(Place, Place), (u32, bool)>,
    /// Collection altitude per (alert, UAV's `rho` bits).
    alert_altitudes: FxHashMap<(u32, u64), f64>,
    /// The place of each (alert, collection altitude bits).
    alert_places: FxHashMap<(u32, u64), Place>,
    /// Keys put into `legs`, `deferred` and `fastest_bounds` while the
    /// current alert is decided: what [`Adjuster::forget`] looks at.
    made: Vec<(Place, Place)>,
    /// Forget rejected alerts' legs (off only to test that this changes
    /// nothing).
    forget: bool,
    rng: ChaCha8Rng,
    decided: HashMap<AlertId, DecisionRecord>,
    /// Legs to alerts by A* alone (the reference the stops' trees are
    /// tested against).
    a_star_legs: bool,
    /// Discard UAVs by [`Adjuster::cannot_take`] before their legs are
    /// laid out, and defer legs a trial may never look up (off only to test
    /// that this changes nothing).
    prune: bool,
    /// Test hook: check every discarded UAV exactly and count those the
    /// exact trial would have kept (must stay 0).
    audit: Option<PruneAudit>,
    /// What the running batch's [`Prefetch`] found ([`Adjuster::prefetch`]).
    memo: Option<Arc<Memo>>,
    /// Drawn anew whenever the routes change (an accepted alert, an adopted
    /// re-plan), from a counter of the process: a replica copied at another
    /// generation is out of step ([`crate::Lookahead`]), also when it is
    /// asked to follow a clone that went its own way.
    generation: u64,
}

fn next_generation() -> u64 {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// What the screen discarded, checked exactly ([`Adjuster::with_prune_audit`]).
#[doc(hidden)]
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PruneAudit {
    /// UAVs discarded before their legs were laid out.
    pub pruned: usize,
    /// UAVs that went through the exact check.
    pub checked: usize,
    /// Discarded UAVs whose exact one-slot trial is feasible (unsound).
    pub wrongly_pruned: usize,
}

impl<'a> Adjuster<'a> {
    pub fn new(
        pb: &'a Problem,
        routes: Vec<Route>,
        method: OnlineMethod,
        config: AdjusterConfig,
        seed: u64,
    ) -> Self {
        let mut a = Self {
            pb,
            method,
            config,
            routes,
            tasks: pb.tasks.clone(),
            supply: vec![0.0; pb.tasks.len()],
            value: vec![0.0; pb.tasks.len()],
            alert_supply: HashMap::new(),
            j_per_m_min: pb
                .params()
                .speeds
                .iter()
                .map(|&v| physics::power_w(pb.params(), v) / v)
                .fold(f64::INFINITY, f64::min),
            p_min_w: pb
                .params()
                .speeds
                .iter()
                .map(|&v| physics::power_w(pb.params(), v))
                .fold(physics::hover_power_w(pb.params()), f64::min),
            legs: FxHashMap::default(),
            deferred: FxHashSet::default(),
            stops: FxHashMap::default(),
            alert_places: FxHashMap::default(),
            alert_altitudes: FxHashMap::default(),
            fastest_bounds: FxHashMap::default(),
            made: Vec::new(),
            forget: true,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6f6e_6c69_6e65),
            decided: HashMap::new(),
            a_star_legs: false,
            prune: true,
            audit: None,
            memo: None,
            generation: next_generation(),
        };
        a.refresh_supply();
        a
    }

    /// Compute legs to alerts by A* alone ([`Problem::adhoc_leg_a_star`]):
    /// the reference the fast legs are tested against; same decisions.
    #[doc(hidden)]
    pub fn with_a_star_legs(mut self) -> Self {
        self.a_star_legs = true;
        self
    }

    /// Lay out every prescreened UAV's legs when it is looked at, as before
    /// the screen by bounds and the deferred legs: the reference they are
    /// tested against.
    #[doc(hidden)]
    pub fn without_pruning(mut self) -> Self {
        self.prune = false;
        self
    }

    /// Check every UAV the screen discards exactly (legs, one-slot trial)
    /// and count the ones it should not have discarded; see
    /// [`Adjuster::prune_audit`].
    #[doc(hidden)]
    pub fn with_prune_audit(mut self) -> Self {
        self.audit = Some(PruneAudit::default());
        self
    }

    #[doc(hidden)]
    pub fn prune_audit(&self) -> Option<&PruneAudit> {
        self.audit.as_ref()
    }

    pub fn method(&self) -> OnlineMethod {
        self.method
    }

    /// Every leg the routes fly: the problem's and those to accepted
    /// alerts (a re-plan prices and flies kept visits with them).
    pub fn legs(&self) -> View<'_> {
        self.view()
    }

    fn view(&self) -> View<'_> {
        View {
            pb: self.pb,
            legs: &self.legs,
            stops: &self.stops,
        }
    }

    fn refresh_supply(&mut self) {
        let p = self.pb.params();

        self.supply.clear();
        self.supply.resize(self.tasks.len(), 0.0);
        self.value.resize(self.tasks.len(), 0.0);
        let mut qsum = vec![0.0; self.tasks.len()];
        for v in self.alert_supply.values_mut() {
            v.0 = 0.0;
        }
        for r in &self.routes {
            let u = &self.pb.scenario.uavs[r.uav];
            for v in &r.visits {
                if let TaskRef::Alert(id) = v.task
                    && let Some(e) = self.alert_supply.get_mut(&id)
                {
                    e.0 += u.data_rate_mbit * v.slots() as f64;
                }
                if let TaskRef::Offline(t) = v.task
                    && t < self.supply.len()
                {
                    self.supply[t] += u.data_rate_mbit * v.slots() as f64;
                    if let Target::Poi(poi) = v.target {
                        qsum[t] +=
                            self.pb.quality[self.pb.uav_poi(r.uav, poi.idx())] * v.slots() as f64;
                    }
                }
            }
        }
        for (t, task) in self.tasks.iter().enumerate() {
            self.value[t] = task.reward + p.delta_r * qsum[t];
        }
    }

    /// Adopt a re-plan's routes, whose offline visits refer to `tasks`
    /// (same stops and legs as the problem). Decisions taken, accepted
    /// alerts and the legs to them are kept: a re-plan keeps every
    /// accepted visit.
    pub fn adopt(&mut self, routes: Vec<Route>, tasks: Vec<fortune_model::Task>) {
        self.routes = routes;
        self.tasks = tasks;
        self.refresh_supply();
        self.generation = next_generation();
    }

    /// One UAV's current route.
    pub fn route(&self, uav: UavId) -> Option<&Route> {
        self.routes.get(uav.idx())
    }

    /// Segments of one UAV's current route.
    pub fn segments_of(&self, uav: UavId) -> Vec<fortune_model::plan::Segment> {
        self.routes
            .get(uav.idx())
            .map(|r| r.segments(&self.view()))
            .unwrap_or_default()
    }

    /// The decision taken on `alert`, if any.
    pub fn decided(&self, alert: AlertId) -> Option<&DecisionRecord> {
        self.decided.get(&alert)
    }

    /// Decide one alert at slot `now`.
    pub fn decide(&mut self, alert: &Alert, now: u32) -> DecisionRecord {
        if let Some(d) = self.decided.get(&alert.id) {
            return d.clone();
        }
        if let Some(m) = &self.memo {
            m.begin(alert.id);
        }
        let decision = self.decide_inner(alert, now);
        if matches!(decision, Decision::Accepted { .. }) {
            self.generation = next_generation();
        } else if self.forget {
            self.forget(alert.id.0);
        }
        self.made.clear();
        let rec = DecisionRecord::new(alert.id, now, decision);
        self.decided.insert(alert.id, rec.clone());
        rec
    }

    /// Whether a rejected decision leaves this adjuster as it found it, so
    /// that the next alert can be decided on a replica meanwhile
    /// ([`crate::Lookahead`]): not for `random`, whose screen draws from
    /// the RNG whatever it decides, nor while a prefetch or an audit counts.
    pub(crate) fn can_look_ahead(&self) -> bool {
        self.method != OnlineMethod::Random && self.memo.is_none() && self.audit.is_none()
    }

    /// A copy to decide on speculatively: the routes, supplies and every
    /// cache, without the records of the decisions taken (they grow with
    /// the mission, and the caller answers repeats from them first).
    pub(crate) fn replica(&mut self) -> Self {
        let decided = std::mem::take(&mut self.decided);
        let copy = self.clone();
        self.decided = decided;
        copy
    }

    /// Take the decision state of `other`, a replica that decided an alert
    /// this adjuster did not (see [`crate::Lookahead`]), and leave it this
    /// one's: the records of the decisions stay where they were.
    pub(crate) fn take_state_of(&mut self, other: &mut Self) {
        std::mem::swap(self, other);
        std::mem::swap(&mut self.decided, &mut other.decided);
    }

    pub(crate) fn generation(&self) -> u64 {
        self.generation
    }

    /// Take `generation`, an adjuster's whose routes this one has just
    /// made again by the same decision ([`crate::Lookahead`]'s catch-up).
    pub(crate) fn follow(&mut self, generation: u64) {
        self.generation = generation;
    }

    /// Record a decision a replica took (see [`Adjuster::take_state_of`]).
    pub(crate) fn record(&mut self, rec: DecisionRecord) {
        self.decided.insert(rec.alert, rec);
    }

    /// Forget the record of a decision that was taken ahead on a state
    /// that did not hold (see [`crate::Lookahead`]).
    pub(crate) fn unrecord(&mut self, alert: fortune_model::AlertId) {
        self.decided.remove(&alert);
    }

    /// Forget the records of the decisions taken (a replica's).
    pub(crate) fn clear_records(&mut self) {
        self.decided.clear();
    }

    /// Drop what was laid out for an alert that no route visits: no later
    /// decision can look a leg to or from its places up (a repeated alert
    /// is answered from the record), and without this the caches grew by
    /// ~25 KiB per alert for the whole mission (the soak, issue 15).
    fn forget(&mut self, alert: u32) {
        let ours = |p: &Place| matches!(p, Place::Alert { alert: a, .. } if *a == alert);
        for key in self.made.drain(..) {
            if ours(&key.0) || ours(&key.1) {
                self.legs.remove(&key);
                self.deferred.remove(&key);
                self.fastest_bounds.remove(&key);
            }
        }
        for u in &self.pb.scenario.uavs {
            if let Some(h) = self.alert_altitudes.remove(&(alert, u.rho.to_bits()))
                && let Some(place) = self.alert_places.remove(&(alert, h.to_bits()))
            {
                self.stops.remove(&place);
            }
        }
    }

    /// Keep every leg laid out, also those of rejected alerts: the
    /// reference forgetting them is tested against.
    #[doc(hidden)]
    pub fn keeping_rejected_legs(mut self) -> Self {
        self.forget = false;
        self
    }

    /// Alerts with something cached (legs, stops, bounds, places), for
    /// the test that rejected alerts leave nothing behind.
    #[doc(hidden)]
    pub fn cached_alerts(&self) -> std::collections::BTreeSet<u32> {
        let mut ids = std::collections::BTreeSet::new();
        let mut add = |p: &Place| {
            if let Place::Alert { alert, .. } = p {
                ids.insert(*alert);
            }
        };
        for (a, b) in self
            .legs
            .keys()
            .chain(self.deferred.iter())
            .chain(self.fastest_bounds.keys())
        {
            add(a);
            add(b);
        }
        self.stops.keys().for_each(&mut add);
        self.alert_places.values().for_each(&mut add);
        ids.extend(self.alert_altitudes.keys().map(|k| k.0));
        ids
    }

    fn decide_inner(&mut self, a: &Alert, now: u32) -> Decision {
        let reject = |code| Decision::Rejected {
            code,
            delta_j: None,
        };
        if let Err(c) = check_alert(&self.pb.scenario, a, now) {
            return reject(RejectReason::Invalid(c));
        }
        if self.method == OnlineMethod::None {
            return reject(RejectReason::Disabled);
        }
        let (best, mut cands) = match self.method {
            OnlineMethod::Greedy => {
                let mut cands = self.greedy_candidates(a, now);
                if cands.is_empty() {
                    return reject(RejectReason::NoFeasibleUav);
                }
                (self.best_group(a, &mut cands), cands)
            }
            _ => {
                let mut cands = Vec::new();
                let best = self.sequential_group(a, now, &mut cands);
                if cands.is_empty() {
                    return reject(RejectReason::NoFeasibleUav);
                }
                (best, cands)
            }
        };
        let cands = &mut cands;
        match best {
            None => reject(RejectReason::NoCoveringGroup),
            Some((group, dj)) => {
                if self.method == OnlineMethod::Greedy && dj <= 0.0 {
                    return Decision::Rejected {
                        code: RejectReason::NotWorthIt,
                        delta_j: Some(dj),
                    };
                }
                let mut ids = Vec::new();
                let group_quality: f64 = group.iter().map(|&(ci, n)| cands[ci].q * n as f64).sum();
                for (ci, n) in group {
                    let c = &cands[ci];
                    let trial = c.trials[n as usize - 1]
                        .clone()
                        .flatten()
                        .expect("chosen trials are feasible");
                    ids.push(UavId(c.uav as u32));
                    self.routes[c.uav] = trial.route;
                }
                ids.sort();
                let q: f64 = self.pb.params().delta_r * group_quality;
                self.alert_supply
                    .insert(a.id, (0.0, a.data_mbit, a.reward + q));
                self.refresh_supply();
                Decision::Accepted {
                    group: ids,
                    delta_j: dj,
                }
            }
        }
    }

    /// SubM C.1, cheap part: the UAVs that could reach the alert after their
    /// current visit, by straight-line arrival estimate, nearest first (random
    /// order for `random`).
    fn prescreen(&mut self, a: &Alert, now: u32) -> Vec<Pre> {
        let pb = self.pb;
        let p = pb.params();
        let dt = p.dt_s;
        let apos = Point2::new(a.x, a.y);
        let mut pre: Vec<Pre> = Vec::new();
        for (m, r) in self.routes.iter().enumerate() {
            let Some((k, prev, free)) = self.departure(m, now) else {
                continue;
            };
            let from = self.view().stop(prev).pos;
            let dist = (apos - from).norm();
            let est = arrival_estimate(free.unwrap_or(now).max(now), dist, p.v_max() * dt);
            if est > a.end {
                continue;
            }
            // Sound energy bound: what it has used by then, one collecting
            // slot, and the straight line to the alert and home at the most
            // economical speed (dropping later visits can only save energy).
            let home = self.view().stop(Place::Stop(pb.end_stop[m])).pos;
            let used = r.prefix_energy(&self.view(), k).unwrap_or(f64::INFINITY);
            let lb = used + pb.hover_slot_j + self.j_per_m_min * (dist + (home - apos).norm());
            if lb > pb.scenario.uavs[m].battery_j {
                continue;
            }
            pre.push(Pre {
                est,
                dist,
                used,
                uav: m,
                k,
                prev,
                free,
            });
        }
        match self.method {
            OnlineMethod::Random => pre.shuffle(&mut self.rng),
            _ => pre.sort_by(|x, y| {
                x.est
                    .cmp(&y.est)
                    .then(x.dist.total_cmp(&y.dist))
                    .then(x.uav.cmp(&y.uav))
            }),
        }
        pre
    }

    /// Where UAV `m` could leave for an alert at `now`: after its visit
    /// `k − 1` (the index the alert would take in its route), from `prev`,
    /// free from slot `free` (`None`: from the depot, any time); `None` if
    /// it is on its way home or landed.
    fn departure(&self, m: usize, now: u32) -> Option<(usize, Place, Option<u32>)> {
        let r = &self.routes[m];
        let k = r.visits.iter().take_while(|v| v.depart < now).count();
        if k == 0 {
            if r.home.is_some_and(|(_, d)| d < now) && r.visits.is_empty() {
                return None;
            }
            return Some((0, Place::Stop(self.pb.start_stop[m]), None));
        }
        let v = &r.visits[k - 1];
        if k == r.visits.len() && r.home.is_some_and(|(_, d)| d < now) {
            return None; // on its way home or landed
        }
        Some((k, v.place, Some(v.last + 1)))
    }

    /// The legs and bounds the decisions of `alerts` at `now` (in the order
    /// they will be decided) will most likely ask for, to compute on
    /// another thread with [`Prefetch::run`] while this adjuster decides
    /// them; until [`Adjuster::end_prefetch`] it looks into what the
    /// prefetch found before computing a leg or a bound itself. The same
    /// decisions either way: only values of pure functions are shared.
    pub fn prefetch(&mut self, alerts: &[Alert], now: u32) -> Prefetch {
        let pb = self.pb;
        let p = pb.params();
        let uavs = (0..self.routes.len())
            .filter_map(|m| {
                let (k, prev, free) = self.departure(m, now)?;
                let view = self.view();
                Some(UavAt {
                    uav: m,
                    rho: pb.scenario.uavs[m].rho,
                    from: view.stop(prev),
                    // As the screen counts it: from the depot, now.
                    leave: free.unwrap_or(now).max(now),
                    next: self.routes[m].visits.get(k).map(|v| view.stop(v.place)),
                })
            })
            .collect();
        // As many UAVs as the screen keeps: with twice as many the prefetch
        // fell further behind the decisions (criterion
        // `module_c_backlog_s3`, 2026-12-22).
        let per_alert = self.config.candidates.max(1);
        let (job, memo) = Prefetch::new(alerts, uavs, per_alert, p.v_max() * p.dt_s);
        if let Some(old) = self.memo.replace(memo) {
            old.finish();
        }
        job
    }

    /// Stop the batch's prefetch and stop looking into its memo; what it
    /// did, if one was running.
    pub fn end_prefetch(&mut self) -> Option<PrefetchStats> {
        self.memo.take().map(|m| m.finish())
    }

    /// SubM C.1, exact part: legs to the alert and on to the next visit and
    /// home, Strategy 3 timing, first collecting slot.
    fn exact(&mut self, a: &Alert, now: u32, pr: &Pre) -> Option<Cand> {
        let pb = self.pb;
        let p = pb.params();
        let m = pr.uav;
        let place = self.alert_place(a, m);
        self.ensure_leg(pr.prev, place, LegEnd::Hover);
        if let Some(n) = self.routes[m].visits.get(pr.k).map(|v| v.place) {
            self.ensure_leg(place, n, LegEnd::Hover);
        }
        // Needed only if the trial drops every later visit.
        let home = Place::Stop(pb.end_stop[m]);
        if self.prune {
            self.defer(place, home);
        } else {
            self.ensure_leg(place, home, LegEnd::Land);
        }
        let view = self.view();
        let (speed, depart, arrive) =
            Route::leg_timing(&view, pr.prev, place, pr.free, now, (a.start, a.end))?;
        let c0 = arrive.max(a.start);
        if c0 > a.end {
            return None;
        }
        let h = self.stops[&place].h;
        let u = &pb.scenario.uavs[m];
        let old_cost = self.routes[m].cost(&view);
        Some(Cand {
            place,
            old_cost,
            uav: m,
            k: pr.k,
            speed,
            depart,
            arrive,
            c0,
            rate: u.data_rate_mbit,
            q: physics::quality(p, u.rho, h),
            trials: vec![None; (a.end - c0 + 1) as usize],
        })
    }

    /// Greedy's candidate set: the first `config.candidates` UAVs (nearest
    /// first) that can take at least one collecting slot and still finish.
    fn greedy_candidates(&mut self, a: &Alert, now: u32) -> Vec<Cand> {
        let pres = self.prescreen(a, now);
        let mut cands: Vec<Cand> = Vec::new();
        for pr in &pres {
            if cands.len() >= self.config.candidates.max(1) {
                break;
            }
            if self.screened_out(a, now, pr) {
                continue;
            }
            if let Some(c) = self.exact(a, now, pr) {
                cands.push(c);
                let i = cands.len() - 1;
                // One slot is the least it can give; if even that does not
                // fit its energy and time, no more will.
                if self.trial(a, i, &mut cands, 1).is_none() {
                    cands.pop();
                }
            }
        }
        cands
    }

    /// The alert as a place for UAV `m`: at `m`'s collection altitude, shared
    /// by every UAV with the same altitude so that legs to and from it are
    /// computed once (UAVs often start from the same depot or PoI).
    fn alert_place(&mut self, a: &Alert, m: usize) -> Place {
        // Strategy 2 is a grid search, the same for every UAV of one
        // sensing capability: once per alert and capability.
        let rho = self.pb.scenario.uavs[m].rho;
        let pb = self.pb;
        let h = *self
            .alert_altitudes
            .entry((a.id.0, rho.to_bits()))
            .or_insert_with(|| pb.collection_altitude_for(m, a.h));
        // One place per alert and altitude: the first UAV names it.
        let place = *self
            .alert_places
            .entry((a.id.0, h.to_bits()))
            .or_insert(Place::Alert {
                alert: a.id.0,
                uav: m as u32,
            });
        if self.stops.contains_key(&place) {
            return place;
        }
        self.stops.insert(
            place,
            Stop {
                pos: Point2::new(a.x, a.y),
                h,
                poi: None,
            },
        );
        place
    }

    fn ensure_leg(&mut self, from: Place, to: Place, end: LegEnd) {
        if matches!((from, to), (Place::Stop(_), Place::Stop(_)))
            || self.legs.contains_key(&(from, to))
        {
            return;
        }
        let (fs, ts) = {
            let v = self.view();
            (v.stop(from), v.stop(to))
        };
        let leg = if self.a_star_legs {
            self.pb.adhoc_leg_a_star(&fs, &ts, end)
        } else if let Some(ahead) = self.memo.as_ref().and_then(|m| m.take_leg(&fs, &ts, end)) {
            ahead
        } else {
            self.pb.adhoc_leg(&fs, &ts, end)
        };
        if let Some(l) = leg {
            self.legs.insert((from, to), l);
            self.made.push((from, to));
        }
    }

    /// The route of candidate `c` with the alert inserted for `n` collecting
    /// slots from `c.c0`, the rest re-timed; `None` if infeasible.
    fn trial<'c>(
        &mut self,
        a: &Alert,
        ci: usize,
        cands: &'c mut [Cand],
        n: u32,
    ) -> Option<&'c Trial> {
        // Looked up once per group a candidate is in: borrowed, not cloned.
        if cands[ci].trials[n as usize - 1].is_none() {
            let t = self.new_trial(a, &cands[ci], n);
            cands[ci].trials[n as usize - 1] = Some(t);
        }
        cands[ci].trials[n as usize - 1]
            .as_ref()
            .and_then(Option::as_ref)
    }

    fn new_trial(&mut self, a: &Alert, c: &Cand, n: u32) -> Option<Trial> {
        self.lay_out_deferred(c.uav, c.k, c.place);
        let pb = self.pb;
        let old_cost = c.old_cost;
        let mut r = self.routes[c.uav].clone();
        let tail = r.visits.split_off(c.k);
        let wanted: Vec<u32> = tail.iter().map(|v| v.slots()).collect();
        r.visits.push(RouteVisit {
            place: c.place,
            target: Target::Alert(a.id),
            task: TaskRef::Alert(a.id),
            window: (a.start, a.end),
            speed: c.speed,
            depart: c.depart,
            arrive: c.arrive,
            first: c.c0,
            last: c.c0 + n - 1,
        });
        r.visits.extend(tail.iter().copied());
        let mut ok = r.retime_tail(&self.view(), c.k + 1, &wanted, 0);
        // The flight home is planned last, from the last visit kept; if its
        // leg was deferred, lay it out and plan it again (nothing before it
        // depends on it).
        let end = Place::Stop(pb.end_stop[c.uav]);
        let last = r.visits.last().map_or(c.place, |v| v.place);
        if self.deferred.remove(&(last, end)) {
            self.ensure_leg(last, end, LegEnd::Land);
            ok = r.plan_home(&self.view(), 0);
        }
        if !ok {
            return None;
        }
        let view = self.view();
        let new_cost = r.cost(&view)?;
        if new_cost.energy_j > pb.scenario.uavs[c.uav].battery_j + 1e-6 {
            return None;
        }
        let old_cost = old_cost?;
        // Slots lost per pre-planned task.
        let rate = pb.scenario.uavs[c.uav].data_rate_mbit;
        let mut lost: Vec<(TaskRef, f64)> = Vec::new();
        for ov in &tail {
            let kept: u32 = r.visits[c.k + 1..]
                .iter()
                .filter(|v| v.task == ov.task && v.place == ov.place)
                .map(|v| v.slots())
                .sum();
            if kept < ov.slots() {
                lost.push((ov.task, rate * (ov.slots() - kept) as f64));
            }
        }
        Some(Trial {
            d_energy: new_cost.energy_j - old_cost.energy_j,
            d_eco: new_cost.eco - old_cost.eco,
            lost,
            route: r,
        })
    }

    /// Remember a leg the exact check lays out, to lay it out only when a
    /// trial could look it up.
    fn defer(&mut self, from: Place, to: Place) {
        if !self.legs.contains_key(&(from, to)) && self.deferred.insert((from, to)) {
            self.made.push((from, to));
        }
    }

    /// Lay out the deferred legs a trial of inserting `place` before visit
    /// `k` of `uav`'s route could look up: from the alert or a later visit
    /// to a visit after it (re-timing flies on past a dropped visit).
    fn lay_out_deferred(&mut self, uav: usize, k: usize, place: Place) {
        if self.deferred.is_empty() {
            return;
        }
        let tail: Vec<Place> = self.routes[uav].visits[k..]
            .iter()
            .map(|v| v.place)
            .collect();
        for (i, &to) in tail.iter().enumerate() {
            for from in std::iter::once(place).chain(tail[..i].iter().copied()) {
                if self.deferred.remove(&(from, to)) {
                    self.ensure_leg(from, to, LegEnd::Hover);
                }
            }
        }
    }

    /// Screen by sound bounds, before any leg of UAV `pr` is laid out: true
    /// if it certainly cannot reach the alert in time or cannot take even
    /// one collecting slot within its battery (what [`Adjuster::exact`] and
    /// the one-slot trial would find). Nothing here decides between UAVs
    /// that pass, so the decisions are those without the screen.
    fn screened_out(&mut self, a: &Alert, now: u32, pr: &Pre) -> bool {
        if !self.prune {
            return false;
        }
        // The alert's place is made in the order the exact check makes it
        // (places are shared by UAVs at one altitude, named by the first).
        let place = self.alert_place(a, pr.uav);
        if !self.cannot_take(a, now, pr, place) {
            return false;
        }
        if let Some(next) = self.routes[pr.uav].visits.get(pr.k).map(|v| v.place) {
            self.defer(place, next);
        }
        self.defer(place, Place::Stop(self.pb.end_stop[pr.uav]));
        if self.audit.is_some() {
            let wrong = match self.exact(a, now, pr) {
                Some(c) => {
                    let mut one = vec![c];
                    self.trial(a, 0, &mut one, 1).is_some()
                }
                None => false,
            };
            let audit = self.audit.as_mut().expect("audit on");
            audit.checked += 1;
            audit.wrongly_pruned += usize::from(wrong);
        }
        if let Some(audit) = self.audit.as_mut() {
            audit.pruned += 1;
        }
        true
    }

    /// The bounds of [`Adjuster::screened_out`]. Time: the leg to the alert
    /// takes at least [`leg::min_slots`] of the straight line. Energy: from
    /// when it is free (or takes off) until it leaves for home the UAV is
    /// airborne, and every airborne second costs at least `p_min_w` (a leg
    /// that ends hovering fills its last slot); it climbs to the alert's
    /// altitude; and if its next visit is certainly kept (even leaving the
    /// alert at its window's end, the fastest leg there arrives in that
    /// visit's window: [`Problem::adhoc_fastest_slots_within`]), it stays up
    /// until that visit's slots are collected, then flies home from some
    /// visit of its route.
    fn cannot_take(&mut self, a: &Alert, now: u32, pr: &Pre, place: Place) -> bool {
        // Round-off allowance: the bounds are sums in another order.
        const SLACK: f64 = 1.0 - 1e-9;
        let pb = self.pb;
        let p = pb.params();
        let m = pr.uav;
        let (here, from) = {
            let v = self.view();
            (v.stop(place), v.stop(pr.prev))
        };
        let Some(s1) = leg::min_slots(p, pr.dist * SLACK) else {
            return true; // no leg to the alert
        };
        let (depart_lb, airborne_from) = match pr.free {
            Some(f) => (f.max(now), f),
            None => {
                let d = now.max(p.t0);
                (d, d.max(a.start.saturating_sub(s1)))
            }
        };
        let arrive_lb = depart_lb + s1;
        if arrive_lb > a.end {
            return true;
        }
        let c0_lb = arrive_lb.max(a.start);
        let battery = pb.scenario.uavs[m].battery_j;
        let exceeds = |until: u32, home_j: f64| {
            let airborne_s = until.saturating_sub(airborne_from) as f64 * p.dt_s;
            let lb = pr.used
                + self.p_min_w * airborne_s
                + physics::climb_energy_j(p, here.h - from.h)
                + home_j;
            lb * SLACK > battery + 1e-6
        };
        // Whatever happens to its later visits.
        if exceeds(c0_lb + 1, 0.0) {
            return true;
        }
        let r = &self.routes[m];
        let Some(v0) = r.visits.get(pr.k) else {
            return false;
        };
        let view = self.view();
        let next = view.stop(v0.place);
        let s_next = leg::min_slots(p, (next.pos - here.pos).norm() * SLACK).unwrap_or(0);
        let first = (c0_lb + 1 + s_next).max(v0.window.0);
        let until = (first + v0.slots().max(1) - 1).min(v0.window.1) + 1;
        let end = Place::Stop(pb.end_stop[m]);
        let home_j = r.visits[pr.k..]
            .iter()
            .filter_map(|v| {
                let l = view.leg(v.place, end)?;
                Some(l.profiles[l.cheapest].as_ref()?.energy_j)
            })
            .fold(f64::INFINITY, f64::min);
        // If it keeps its next visit; whether it certainly does is the
        // dearer question, asked only when the answer would discard it.
        if !exceeds(until, home_j) {
            return false;
        }
        // Leaving at the end of the alert's window, the fastest leg arrives
        // by the end of the next visit's.
        let Some(limit) = v0.window.1.checked_sub(a.end + 1) else {
            return false;
        };
        let key = (place, v0.place);
        if let Some(&(asked, within)) = self.fastest_bounds.get(&key)
            && asked == limit
        {
            return within;
        }
        // `adhoc_fastest_slots_within` is the full bound compared with the
        // limit, found with less work.
        let within = match self
            .memo
            .as_ref()
            .and_then(|m| m.fastest(&here, &next, LegEnd::Hover))
        {
            Some(k) => k <= limit,
            None => pb.adhoc_fastest_slots_within(&here, &next, LegEnd::Hover, limit),
        };
        if self.fastest_bounds.insert(key, (limit, within)).is_none() {
            self.made.push(key);
        }
        within
    }

    /// Collecting slots per member when `members` collect together (counted
    /// in UAV-id order until the requirement is met, as the evaluator counts);
    /// `None` if they cannot complete it or a member would collect nothing.
    fn simulate(a: &Alert, cands: &[Cand], members: &[usize]) -> Option<Vec<u32>> {
        let mut order: Vec<usize> = (0..members.len()).collect();
        order.sort_by_key(|&i| cands[members[i]].uav);
        let mut n = vec![0u32; members.len()];
        let mut have = 0.0;
        'slots: for t in a.start..=a.end {
            for &i in &order {
                let c = &cands[members[i]];
                if t >= c.c0 {
                    if have >= a.data_mbit {
                        break 'slots;
                    }
                    have += c.rate;
                    n[i] += 1;
                }
            }
            if have >= a.data_mbit {
                break;
            }
        }
        (have >= a.data_mbit && n.iter().all(|&x| x > 0)).then_some(n)
    }

    /// Net benefit of a group with the given slot counts, or `None` if a
    /// member's trial is infeasible.
    fn group_value(
        &mut self,
        a: &Alert,
        cands: &mut [Cand],
        members: &[usize],
        n: &[u32],
    ) -> Option<f64> {
        let p = self.pb.params();
        let (g1, g2) = (p.gamma1, p.gamma2_per_j());
        let mut reward = a.reward;
        let mut cost = 0.0;
        let mut lost: Vec<(TaskRef, f64)> = Vec::new();
        for (&ci, &ni) in members.iter().zip(n) {
            let q = cands[ci].q;
            let t = self.trial(a, ci, cands, ni)?;
            reward += p.delta_r * q * ni as f64;
            // C_fly + C_hov + energy part of C_dist, and C_eco.
            cost += g2 * t.d_energy + g1 * t.d_eco;
            for &(task, mbit) in &t.lost {
                match lost.iter_mut().find(|x| x.0 == task) {
                    Some(x) => x.1 += mbit,
                    None => lost.push((task, mbit)),
                }
            }
        }
        // Plan disturbance: value of pre-planned tasks that drop below
        // their requirement (accepted alerts may not drop at all).
        lost.sort_by_key(|x| match x.0 {
            TaskRef::Offline(t) => (0, t as u32),
            TaskRef::Alert(a) => (1, a.0),
        });
        for (task, mbit) in lost {
            let (supply, need, value) = match task {
                TaskRef::Offline(t) => match (self.supply.get(t), self.tasks.get(t)) {
                    (Some(&s), Some(task)) => (s, task.data.0, self.value[t]),
                    _ => (0.0, 0.0, 0.0),
                },
                TaskRef::Alert(id) => self
                    .alert_supply
                    .get(&id)
                    .copied()
                    .unwrap_or((0.0, 0.0, 0.0)),
            };
            if supply >= need && supply - mbit < need {
                // An accepted alert is a commitment: never traded away.
                if matches!(task, TaskRef::Alert(_)) {
                    return None;
                }
                cost += value;
            }
        }
        Some(reward - cost)
    }

    /// Greedy (Module C): enumerate groups of the screened candidates up to
    /// the collision limit, keep those whose available data covers the
    /// requirement, and return the one with the largest net benefit.
    fn best_group(&mut self, a: &Alert, cands: &mut [Cand]) -> Option<(Vec<(usize, u32)>, f64)> {
        let kmax = self.pb.max_collectors as usize;
        let nc = cands.len();
        let mut best: Option<(Vec<(usize, u32)>, f64)> = None;
        let mut members = Vec::with_capacity(kmax);
        // Subsets in increasing size, lexicographic: deterministic ties.
        for size in 1..=kmax.min(nc) {
            let mut idx: Vec<usize> = (0..size).collect();
            loop {
                members.clear();
                members.extend(idx.iter().copied());
                let avail: f64 = members
                    .iter()
                    .map(|&i| cands[i].rate * (a.end - cands[i].c0 + 1) as f64)
                    .sum();
                if avail >= a.data_mbit
                    && let Some(n) = Self::simulate(a, cands, &members)
                    && let Some(v) = self.group_value(a, cands, &members, &n)
                    && best.as_ref().is_none_or(|b| v > b.1 + 1e-12)
                {
                    best = Some((members.iter().copied().zip(n).collect(), v));
                }
                // Next combination.
                let mut i = size;
                while i > 0 && idx[i - 1] == nc - size + i - 1 {
                    i -= 1;
                }
                if i == 0 {
                    break;
                }
                idx[i - 1] += 1;
                for j in i..size {
                    idx[j] = idx[j - 1] + 1;
                }
            }
        }
        best
    }

    /// Baselines: go through the UAVs in their order (nearest, or random),
    /// take each that can join while still finishing all of its own
    /// pre-planned visits, until the group covers the requirement; no
    /// net-benefit test.
    fn sequential_group(
        &mut self,
        a: &Alert,
        now: u32,
        cands: &mut Vec<Cand>,
    ) -> Option<(Vec<(usize, u32)>, f64)> {
        let kmax = self.pb.max_collectors as usize;
        let pres = self.prescreen(a, now);
        let mut members: Vec<usize> = Vec::new();
        let mut screened: Vec<&Pre> = Vec::new();
        let found = 'found: {
            for pr in &pres {
                if members.len() >= kmax {
                    break;
                }
                if self.screened_out(a, now, pr) {
                    screened.push(pr);
                    continue;
                }
                let Some(c) = self.exact(a, now, pr) else {
                    continue;
                };
                cands.push(c);
                let ci = cands.len() - 1;
                let keeps_plan = self
                    .trial(a, ci, cands, 1)
                    .is_some_and(|t| t.lost.is_empty());
                if !keeps_plan {
                    continue;
                }
                members.push(ci);
                if let Some(n) = Self::simulate(a, cands, &members) {
                    let ok = members.iter().zip(&n).all(|(&c, &k)| {
                        self.trial(a, c, cands, k)
                            .is_some_and(|t| t.lost.is_empty())
                    });
                    if ok {
                        break 'found self
                            .group_value(a, cands, &members, &n)
                            .map(|v| (members.iter().copied().zip(n).collect(), v));
                    }
                }
            }
            None
        };
        // Without a group, the reason depends on whether any UAV could reach
        // the alert at all (an empty `cands` is "no feasible UAV"): the
        // screen skipped the discarded UAVs' legs, so look at them now.
        if found.is_none() && cands.is_empty() {
            for pr in screened {
                if let Some(c) = self.exact(a, now, pr) {
                    cands.push(c);
                    break;
                }
            }
        }
        found
    }
}

/// A UAV that passed the cheap screening.
#[derive(Clone, Debug)]
struct Pre {
    est: u32,
    dist: f64,
    /// Energy used when free after visit `k − 1`, J.
    used: f64,
    uav: usize,
    k: usize,
    prev: Place,
    free: Option<u32>,
}
