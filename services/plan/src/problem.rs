//! The planning problem, precomputed once per scenario and task set: stops
//! (depots and PoIs at their collection altitudes), the chosen cruise
//! altitude and obstacle-free path of every leg between stops, and every
//! leg's slot layout at each speed level. Nothing here depends on the
//! priority vector, so the decoder only looks numbers up.

use crate::leg::{self, LegEnd, LegGeometry, LegProfile};
use fortune_model::geometry::{
    Obstacle, Path2, PathTree, Rect, Sight, TreeEnd, TreePath, VisibilityGraph, segment_hits_rect,
};
use fortune_model::physics;
use fortune_model::{Params, PoiId, Scenario, Target, Task};
use nalgebra::Point2;
use rustc_hash::{FxHashMap, FxHashSet};
use std::collections::{HashMap, VecDeque};
use std::sync::{Arc, Mutex, RwLock};
use thiserror::Error;

/// Planners inflate buildings this much beyond `delta_safe`, and keep
/// detour corners this far outside, so that their paths pass the validator
/// with room to spare for round-off.
const PLAN_EXTRA_INFLATE: f64 = 0.05;
const CORNER_MARGIN: f64 = 1.0;
/// Clearance above the tallest blocking roof for the `h_limit` candidate.
const OVERFLY_MARGIN: f64 = 0.5;
/// Step to which the current-or-target altitude candidate is rounded up.
const CT_STEP_M: f64 = 10.0;
/// Largest stop-to-stop table (`n_stops²` entries of 4 bytes: 1 GiB).
const MAX_LEG_TABLE: usize = 1 << 28;
/// Most legs one problem lays out (each at every speed level).
const MAX_LEGS: usize = 1 << 22;

#[derive(Debug, Error, PartialEq)]
pub enum ProblemError {
    /// The slot layout of legs (vertical changes at the start and end of a
    /// leg, C5 on slot averages) needs slots long enough to climb from the
    /// ground to `h_max` and to change the vertical slot average from a full
    /// climb to a full descent within `max_dv_h`.
    #[error(
        "the planner needs params.dt_s >= {min_dt_s:.1} s (h_max / v_vertical and 2·h_max / max_dv_h), got {dt_s} s"
    )]
    UnsupportedSlotLength { dt_s: f64, min_dt_s: f64 },
    /// More stops or legs than one problem holds: the stop-to-stop table
    /// is quadratic in the stops (a PoI is one stop per distinct collection
    /// altitude, which depends on the UAV's `rho`), and every leg is laid
    /// out at each speed level.
    #[error(
        "the scenario is too large to plan: {n} {what}, at most {max} (fewer PoIs, fewer UAVs, or UAVs sharing a sensing capability rho)"
    )]
    TooLarge {
        what: &'static str,
        n: usize,
        max: usize,
    },
    #[error("task {task} targets {target:?}, which is not a PoI of the scenario")]
    BadTask { task: usize, target: Target },
    /// [`Problem::with_tasks`] got a task at a PoI the problem computed no
    /// legs for.
    #[error("task {task} targets {target:?}, whose legs this problem did not compute")]
    NoLegs { task: usize, target: Target },
}

/// A place a UAV can be between legs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stop {
    pub pos: Point2<f64>,
    /// Altitude there: 0 at a depot, the collection altitude at a PoI.
    pub h: f64,
    pub poi: Option<PoiId>,
}

/// The best way between two stops: the cruise altitude chosen by Strategy 1
/// and the layout at every speed level (Strategy 3 picks among them).
#[derive(Clone, Debug)]
pub struct Leg {
    pub h_cruise: f64,
    pub path: Path2,
    /// Straight-line horizontal distance between the stops.
    pub straight_m: f64,
    /// Per speed level (same order as `Params::speeds`); `None` if that
    /// level cannot fly it.
    pub profiles: Vec<Option<LegProfile>>,
    /// Index of the least-energy profile.
    pub cheapest: usize,
}

/// A leg flown at one speed level, as the decoder reads it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelCost {
    pub energy_j: f64,
    pub eco: f64,
    /// `u32::MAX` if the leg cannot be flown at this level.
    pub slots: u32,
}

impl LevelCost {
    /// A level the leg cannot be flown at.
    pub const NONE: Self = Self {
        energy_j: f64::INFINITY,
        eco: f64::INFINITY,
        slots: u32::MAX,
    };
}

pub struct Problem {
    pub scenario: Scenario,
    pub tasks: Vec<Task>,
    pub stops: Vec<Stop>,
    /// Per UAV: stop of its start and end depot.
    pub start_stop: Vec<usize>,
    pub end_stop: Vec<usize>,
    /// `poi_stop[uav * n_poi + poi]`.
    pub poi_stop: Vec<usize>,
    /// Collection altitude per (uav, poi) (Strategy 2).
    pub h_collect: Vec<f64>,
    /// Quality per counted collecting slot per (uav, poi).
    pub quality: Vec<f64>,
    /// Eco penalty of one hover/collect slot per (uav, poi).
    pub eco_hover: Vec<f64>,
    /// Eco penalty of one hover slot at each stop.
    pub stop_eco: Vec<f64>,
    /// `leg_of[from * n_stops + to]` → index into `legs`, `u32::MAX` if none.
    leg_of: Vec<u32>,
    pub legs: Vec<Leg>,
    /// Flat per-(leg, speed) table for the decoder's hot loop, indexed
    /// `leg * n_speeds + speed`. One record per level, not one array per
    /// field: the decoder reads a leg's slots and energy together, and at
    /// 200 UAVs its tables are far beyond the caches, so each array read
    /// was a miss of its own.
    pub leg_levels: Vec<LevelCost>,
    pub n_speeds: usize,
    /// `Leg::cheapest` per leg, flat.
    pub leg_cheapest: Vec<u8>,
    /// Energy of one hover slot, J.
    pub hover_slot_j: f64,
    pub max_collectors: u32,
    /// The decoder's candidates on the ground, built on first use.
    pub(crate) ground: crate::decoder::GroundTables,
    n_poi: usize,
    /// PoIs with legs to and from them (those some task needed, or all).
    legs_for: Vec<bool>,
    /// Obstacles and per-band visibility graphs, kept for legs to places
    /// that are not known in advance (Type-III alerts); shared by the
    /// problems [`Problem::with_tasks`] derives.
    geo: Arc<Geometry>,
}

impl Problem {
    /// Precompute for `tasks` (the scenario's offline tasks, or tasks on
    /// forecast windows). Every task must target a PoI.
    pub fn new(sc: &Scenario, tasks: Vec<Task>) -> Result<Self, ProblemError> {
        Self::build(sc, tasks, false)
    }

    /// Like [`Problem::new`], with legs to every PoI whether a task needs it
    /// or not: a mission that re-plans on new windows derives its problems
    /// from this one with [`Problem::with_tasks`] and never recomputes a leg.
    pub fn for_replanning(sc: &Scenario, tasks: Vec<Task>) -> Result<Self, ProblemError> {
        Self::build(sc, tasks, true)
    }

    /// The same stops and legs with another task set (a re-plan's windows).
    /// Cheap next to [`Problem::new`]: the legs are copied, not recomputed.
    pub fn with_tasks(&self, tasks: Vec<Task>) -> Result<Self, ProblemError> {
        for (i, t) in tasks.iter().enumerate() {
            match t.target {
                Target::Poi(p) if p.idx() < self.n_poi => {
                    if !self.legs_for[p.idx()] {
                        return Err(ProblemError::NoLegs {
                            task: i,
                            target: t.target,
                        });
                    }
                }
                target => return Err(ProblemError::BadTask { task: i, target }),
            }
        }
        Ok(Self {
            scenario: self.scenario.clone(),
            tasks,
            stops: self.stops.clone(),
            start_stop: self.start_stop.clone(),
            end_stop: self.end_stop.clone(),
            poi_stop: self.poi_stop.clone(),
            h_collect: self.h_collect.clone(),
            quality: self.quality.clone(),
            eco_hover: self.eco_hover.clone(),
            stop_eco: self.stop_eco.clone(),
            leg_of: self.leg_of.clone(),
            legs: self.legs.clone(),
            leg_levels: self.leg_levels.clone(),
            n_speeds: self.n_speeds,
            leg_cheapest: self.leg_cheapest.clone(),
            hover_slot_j: self.hover_slot_j,
            max_collectors: self.max_collectors,
            ground: Default::default(),
            n_poi: self.n_poi,
            legs_for: self.legs_for.clone(),
            geo: Arc::clone(&self.geo),
        })
    }

    fn build(sc: &Scenario, tasks: Vec<Task>, all_pois: bool) -> Result<Self, ProblemError> {
        let p = &sc.params;
        let min_dt_s = (p.h_max / p.v_vertical).max(2.0 * p.h_max / p.max_dv_h);
        if p.dt_s + 1e-9 < min_dt_s {
            return Err(ProblemError::UnsupportedSlotLength {
                dt_s: p.dt_s,
                min_dt_s,
            });
        }
        for (i, t) in tasks.iter().enumerate() {
            if !matches!(t.target, Target::Poi(p) if p.idx() < sc.pois.len()) {
                return Err(ProblemError::BadTask {
                    task: i,
                    target: t.target,
                });
            }
        }
        let p = &sc.params;
        let n_poi = sc.pois.len();
        let n_uav = sc.uavs.len();
        let mut stops: Vec<Stop> = Vec::new();
        let mut stop_index: HashMap<(u64, u64, u64), usize> = HashMap::new();
        let mut intern =
            |pos: Point2<f64>, h: f64, poi: Option<PoiId>, stops: &mut Vec<Stop>| -> usize {
                let key = (pos.x.to_bits(), pos.y.to_bits(), h.to_bits());
                *stop_index.entry(key).or_insert_with(|| {
                    stops.push(Stop { pos, h, poi });
                    stops.len() - 1
                })
            };
        let mut start_stop = Vec::with_capacity(n_uav);
        let mut end_stop = Vec::with_capacity(n_uav);
        for u in &sc.uavs {
            start_stop.push(intern(
                Point2::new(u.start[0], u.start[1]),
                0.0,
                None,
                &mut stops,
            ));
            end_stop.push(intern(
                Point2::new(u.end[0], u.end[1]),
                0.0,
                None,
                &mut stops,
            ));
        }
        let mut poi_stop = vec![0; n_uav * n_poi];
        let mut h_collect = vec![0.0; n_uav * n_poi];
        let mut quality = vec![0.0; n_uav * n_poi];
        let mut eco_hover = vec![0.0; n_uav * n_poi];
        let h_eco = physics::h_eco(p);
        for (m, u) in sc.uavs.iter().enumerate() {
            for (i, poi) in sc.pois.iter().enumerate() {
                let h = collection_altitude(p, u.rho, p.h_min.max(poi.h_poi), h_eco);
                let k = m * n_poi + i;
                h_collect[k] = h;
                quality[k] = physics::quality(p, u.rho, h);
                eco_hover[k] = physics::eco_penalty(p, h);
                poi_stop[k] = intern(Point2::new(poi.x, poi.y), h, Some(poi.id), &mut stops);
            }
        }
        let n_stops = stops.len();
        if n_stops.saturating_mul(n_stops) > MAX_LEG_TABLE {
            return Err(ProblemError::TooLarge {
                what: "stops (depots and PoIs at their collection altitudes)",
                n: n_stops,
                max: MAX_LEG_TABLE.isqrt(),
            });
        }
        let geometry = Geometry::new(sc, &stops);
        let mut geo = geometry.cache();
        let mut leg_of = vec![u32::MAX; n_stops * n_stops];
        let mut legs = Vec::new();
        let mut want = |from: usize,
                        to: usize,
                        end: LegEnd,
                        legs: &mut Vec<Leg>,
                        geo: &mut GeometryCache<'_>| {
            let slot = &mut leg_of[from * n_stops + to];
            if *slot != u32::MAX {
                return;
            }
            if let Some(l) = best_leg(p, &stops[from], &stops[to], end, geo, Search::AStar) {
                legs.push(l);
                *slot = (legs.len() - 1) as u32;
            } else {
                // Remember "unreachable" too, so it is not recomputed.
                *slot = u32::MAX - 1;
            }
        };
        // Only the PoIs that some task needs.
        let mut needed = vec![all_pois; n_poi];
        for t in &tasks {
            if let Target::Poi(pid) = t.target {
                needed[pid.idx()] = true;
            }
        }
        for m in 0..n_uav {
            for i in (0..n_poi).filter(|&i| needed[i]) {
                let si = poi_stop[m * n_poi + i];
                want(start_stop[m], si, LegEnd::Hover, &mut legs, &mut geo);
                want(si, end_stop[m], LegEnd::Land, &mut legs, &mut geo);
                for j in (0..n_poi).filter(|&j| needed[j]) {
                    want(
                        si,
                        poi_stop[m * n_poi + j],
                        LegEnd::Hover,
                        &mut legs,
                        &mut geo,
                    );
                }
                if legs.len() > MAX_LEGS {
                    return Err(ProblemError::TooLarge {
                        what: "legs between stops",
                        n: legs.len(),
                        max: MAX_LEGS,
                    });
                }
            }
        }
        for v in &mut leg_of {
            if *v == u32::MAX - 1 {
                *v = u32::MAX;
            }
        }
        drop(geo);
        let stop_eco = stops.iter().map(|s| physics::eco_penalty(p, s.h)).collect();
        let n_speeds = p.speeds.len();
        let mut leg_levels = vec![LevelCost::NONE; legs.len() * n_speeds];
        for (li, l) in legs.iter().enumerate() {
            for (j, pr) in l.profiles.iter().enumerate() {
                if let Some(pr) = pr {
                    leg_levels[li * n_speeds + j] = LevelCost {
                        energy_j: pr.energy_j,
                        eco: pr.eco,
                        slots: pr.slots,
                    };
                }
            }
        }
        let leg_cheapest = legs.iter().map(|l| l.cheapest as u8).collect();
        Ok(Self {
            leg_cheapest,
            leg_levels,
            n_speeds,
            stop_eco,
            scenario: sc.clone(),
            tasks,
            stops,
            start_stop,
            end_stop,
            poi_stop,
            h_collect,
            quality,
            eco_hover,
            leg_of,
            legs,
            hover_slot_j: physics::hover_power_w(p) * p.dt_s,
            max_collectors: physics::max_collectors(p),
            ground: Default::default(),
            n_poi,
            legs_for: needed,
            geo: Arc::new(geometry),
        })
    }

    pub fn params(&self) -> &Params {
        &self.scenario.params
    }

    pub fn n_uav(&self) -> usize {
        self.scenario.uavs.len()
    }

    pub fn n_poi(&self) -> usize {
        self.n_poi
    }

    /// Index of the leg between two stops.
    #[inline]
    pub fn leg_index(&self, from: usize, to: usize) -> Option<usize> {
        let i = self.leg_of[from * self.stops.len() + to];
        (i != u32::MAX).then_some(i as usize)
    }

    #[inline]
    pub fn leg(&self, from: usize, to: usize) -> Option<&Leg> {
        let i = self.leg_of[from * self.stops.len() + to];
        (i != u32::MAX).then(|| &self.legs[i as usize])
    }

    #[inline]
    pub fn uav_poi(&self, uav: usize, poi: usize) -> usize {
        uav * self.n_poi + poi
    }

    /// Strategy 2 for a place that is not a precomputed stop (an alert):
    /// the collection altitude of `uav` above the sensing minimum `h_low`.
    pub fn collection_altitude_for(&self, uav: usize, h_low: f64) -> f64 {
        let p = self.params();
        collection_altitude(
            p,
            self.scenario.uavs[uav].rho,
            p.h_min.max(h_low),
            physics::h_eco(p),
        )
    }

    /// Strategy 1 between two arbitrary places (same rules as the
    /// precomputed legs, and the same leg, bit for bit); `None` if no free
    /// path exists. A detour between a new place and a stop of the problem
    /// comes from the stop's shortest-path tree in that altitude band, built
    /// on first use and kept.
    pub fn adhoc_leg(&self, from: &Stop, to: &Stop, end: LegEnd) -> Option<Leg> {
        let mut geo = self.geo.cache();
        best_leg(self.params(), from, to, end, &mut geo, Search::Trees)
    }

    /// Build now what [`Problem::adhoc_leg`] builds on first use: every
    /// altitude band's visibility graph up to `h_max` and every stop's
    /// shortest-path trees in it. A service calls this before its first
    /// decision, so that no decision pays milliseconds for a band or a tree
    /// it is the first to need (the tail of Module C's compute, issue 14).
    /// Only caches of pure functions are filled: every leg is the same.
    /// Returns (graphs, trees) built.
    pub fn warm_adhoc_geometry(&self) -> (usize, usize) {
        let geo = &*self.geo;
        let top_band = geo.band(self.params().h_max);
        let (mut graphs, mut trees) = (0, 0);
        for band in 0..=top_band {
            // Any altitude of the band blocks the same obstacles.
            let h = if band == 0 {
                f64::NEG_INFINITY
            } else {
                geo.tops[band - 1]
            };
            if geo.obstacles.iter().all(|o| o.top <= h) {
                continue; // nothing blocks: every path is straight
            }
            let (g, built) = geo.graph(band, h);
            graphs += usize::from(built);
            for s in &self.stops {
                for end in [TreeEnd::Start, TreeEnd::End] {
                    trees += usize::from(geo.tree(&g, band, s.pos, end).1);
                }
            }
        }
        (graphs, trees)
    }

    /// Visibility graphs and shortest-path trees built so far (tests).
    #[doc(hidden)]
    pub fn adhoc_geometry_built(&self) -> (usize, usize) {
        (read(&self.geo.graphs).len(), read(&self.geo.trees).len())
    }

    /// An upper bound on the fewest slots [`Problem::adhoc_leg`]'s leg
    /// takes (over its speed levels), found from the candidate altitudes'
    /// paths without pricing them; `None` if the leg may not exist, or if
    /// finding out would build an altitude band's visibility graph. With
    /// [`leg::min_slots`] of the straight line below, a screen can tell a
    /// late arrival from an early one before the leg is laid out.
    pub fn adhoc_fastest_slots_bound(&self, from: &Stop, to: &Stop, end: LegEnd) -> Option<u32> {
        let mut geo = self.geo.cache();
        fastest_slots_bound(self.params(), from, to, end, &mut geo, u32::MAX)
    }

    /// `adhoc_fastest_slots_bound(from, to, end).is_some_and(|k| k <=
    /// limit)`, found with less work: it stops at the first candidate
    /// altitude over `limit`, and looks at the cheap ones (no detour) first.
    pub fn adhoc_fastest_slots_within(
        &self,
        from: &Stop,
        to: &Stop,
        end: LegEnd,
        limit: u32,
    ) -> bool {
        let mut geo = self.geo.cache();
        fastest_slots_bound(self.params(), from, to, end, &mut geo, limit)
            .is_some_and(|k| k <= limit)
    }

    /// [`Problem::adhoc_leg`] by A* alone, without the stops' trees: the
    /// reference the trees are tested against.
    #[doc(hidden)]
    pub fn adhoc_leg_a_star(&self, from: &Stop, to: &Stop, end: LegEnd) -> Option<Leg> {
        let mut geo = self.geo.cache();
        best_leg(self.params(), from, to, end, &mut geo, Search::AStar)
    }
}

/// Strategy 2: grid search over `[h_low, h_eco]` in `collect_search_step_m`
/// steps for the altitude maximising quality reward minus eco penalty per
/// collecting slot minus the energy of reaching it from `h_eco` (the
/// typical cruise altitude), all in reward units.
fn collection_altitude(p: &Params, rho: f64, h_low: f64, h_eco: f64) -> f64 {
    let hi = h_eco.max(h_low).min(p.h_max);
    let mut best = h_low;
    let mut best_val = f64::NEG_INFINITY;
    let mut h = h_low;
    // Scenario validation bounds the grid (`limits::MAX_SEARCH_POINTS`);
    // the count also stops a step too small to move `h` (e.g. a scenario
    // built in code) from looping forever.
    let mut left = 2 * fortune_model::limits::MAX_SEARCH_POINTS as u64 + 2;
    while h <= hi + 1e-9 && left > 0 {
        left -= 1;
        let climb_back = physics::climb_energy_j(p, h_eco - h); // leaving upwards
        let val = p.delta_r * physics::quality(p, rho, h)
            - p.gamma1 * physics::eco_penalty(p, h)
            - p.gamma2_per_j() * climb_back;
        if val > best_val + 1e-15 {
            best_val = val;
            best = h;
        }
        h += p.collect_search_step_m;
    }
    best
}

/// How [`GeometryCache::detour`] finds a path.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Search {
    /// A* on the band's visibility graph (the precomputed legs: every
    /// stop-to-stop pair once, where a tree per stop would not pay off).
    AStar,
    /// Through the shortest-path tree of the end that is a stop of the
    /// problem, if one is (legs to online places); A* where the tree
    /// leaves the choice to round-off.
    Trees,
}

/// One candidate's layouts at every speed level, as priced.
#[derive(Default)]
struct Priced {
    costs: Vec<Option<(u32, f64, f64)>>,
    /// Which levels were laid out: a level whose cost bound showed it
    /// cannot be the candidate's least is not, until the leg is chosen.
    laid: Vec<bool>,
    segments: Vec<Vec<fortune_model::plan::Segment>>,
    /// (cost bound, level), least first: the order levels are laid out in.
    order: Vec<(f64, usize)>,
}

impl Priced {
    /// Lay the leg `g` out at speed level `level` (what `layout_cost`
    /// gives, its segments kept).
    fn lay(
        &mut self,
        p: &Params,
        g: &LegGeometry,
        level: usize,
        scratch: &mut leg::Scratch,
    ) -> Option<(u32, f64, f64)> {
        let c = leg::layout_cost(p, g, p.speeds[level], scratch);
        match c {
            // Nothing to fly: `layout_cost` built no segments.
            Some((0, _, _)) => self.segments[level].clear(),
            Some(_) => scratch.swap_segments(&mut self.segments[level]),
            None => {}
        }
        self.costs[level] = c;
        self.laid[level] = true;
        c
    }

    /// Lay out the levels pricing skipped (the leg `g` was chosen).
    fn complete(&mut self, p: &Params, g: &LegGeometry, scratch: &mut leg::Scratch) {
        for level in 0..self.laid.len() {
            if !self.laid[level] {
                self.lay(p, g, level, scratch);
            }
        }
    }

    fn profiles(&self) -> Vec<Option<LegProfile>> {
        self.costs
            .iter()
            .zip(&self.segments)
            .map(|(c, segs)| {
                c.map(|(slots, energy_j, eco)| LegProfile {
                    slots,
                    energy_j,
                    eco,
                    segments: segs.clone(),
                })
            })
            .collect()
    }
}

/// Planner-side obstacles and visibility graphs, per altitude band, shared
/// by every thread that lays out legs (a Module C prefetch runs beside the
/// decisions, issue 14). Graphs and trees are caches of pure functions,
/// built once under a write lock and then only read; what a caller
/// changes while it lays a leg out lives in its [`Workspace`].
struct Geometry {
    obstacles: Vec<Obstacle>,
    /// Distinct obstacle tops, ascending.
    tops: Vec<f64>,
    bounds: Rect,
    graphs: RwLock<FxHashMap<usize, Arc<VisibilityGraph>>>,
    /// Horizontal positions (bit patterns) of the problem's stops: the
    /// places that get shortest-path trees.
    fixed: FxHashSet<(u64, u64)>,
    /// Per (band, stop position, end held fixed).
    trees: RwLock<FxHashMap<TreeKey, Arc<PathTree>>>,
    power: LevelPower,
    /// Workspaces of callers that finished: one per concurrent caller is
    /// ever made.
    spare: Mutex<Vec<Workspace>>,
}

type TreeKey = (usize, (u64, u64), TreeEnd);

/// What one caller changes while it lays legs out: buffers and the last
/// detours it found (values of pure functions, so which workspace a call
/// gets changes no leg).
#[derive(Default)]
struct Workspace {
    scratch: leg::Scratch,
    /// Buffers of `best_leg`'s pricing, kept between legs.
    priced: Vec<Priced>,
    /// The last detours found, by (band, ends, search): a few, so the
    /// cache stays small over a long mission.
    recent: VecDeque<(DetourKey, Option<Path2>)>,
    /// What the last points asked for sees of a band's corners, by (band,
    /// point, end held fixed): the detours of a Module C decision join one
    /// alert to many stops.
    sights: VecDeque<(SightKey, Sight)>,
}

type SightKey = (usize, (u64, u64), TreeEnd);

/// How many points' [`Sight`]s a [`GeometryCache`] keeps (an alert's place
/// at a decision's few collection altitudes, at both ends).
const SIGHTS: usize = 8;

/// The shared geometry and one caller's workspace, given back on drop.
struct GeometryCache<'g> {
    shared: &'g Geometry,
    ws: Workspace,
}

impl std::ops::Deref for GeometryCache<'_> {
    type Target = Geometry;
    fn deref(&self) -> &Geometry {
        self.shared
    }
}

impl Drop for GeometryCache<'_> {
    fn drop(&mut self) {
        let ws = std::mem::take(&mut self.ws);
        lock(&self.shared.spare).push(ws);
    }
}

/// A poisoned lock only means another caller panicked: the caches hold
/// finished values (a graph or tree is inserted whole), so go on.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn read<T>(l: &RwLock<T>) -> std::sync::RwLockReadGuard<'_, T> {
    l.read().unwrap_or_else(|e| e.into_inner())
}

fn write<T>(l: &RwLock<T>) -> std::sync::RwLockWriteGuard<'_, T> {
    l.write().unwrap_or_else(|e| e.into_inner())
}

/// Propulsion power at hover and at each speed level: constants of the
/// scenario that [`cheap_cost_bound`] reads for every candidate.
struct LevelPower {
    hover_w: f64,
    level_w: Vec<f64>,
}

impl LevelPower {
    fn of(p: &Params) -> Self {
        Self {
            hover_w: physics::hover_power_w(p),
            level_w: p.speeds.iter().map(|&v| physics::power_w(p, v)).collect(),
        }
    }
}

type DetourKey = (usize, (u64, u64), (u64, u64), Search);

/// How many detours [`GeometryCache`] remembers.
const RECENT_DETOURS: usize = 8;

/// The value of `key` in a cache of pure functions, built by `build` if it
/// is not there yet (`true`), under the write lock: two callers never build
/// one value twice (a band's graph takes milliseconds).
fn built_once<K: std::hash::Hash + Eq, V>(
    cache: &RwLock<FxHashMap<K, Arc<V>>>,
    key: K,
    build: impl FnOnce() -> V,
) -> (Arc<V>, bool) {
    if let Some(v) = read(cache).get(&key) {
        return (Arc::clone(v), false);
    }
    let mut map = write(cache);
    let mut built = false;
    let v = map.entry(key).or_insert_with(|| {
        built = true;
        Arc::new(build())
    });
    (Arc::clone(v), built)
}

fn pos_key(p: Point2<f64>) -> (u64, u64) {
    (p.x.to_bits(), p.y.to_bits())
}

impl Geometry {
    fn new(sc: &Scenario, stops: &[Stop]) -> Self {
        let d = sc.params.delta_safe + PLAN_EXTRA_INFLATE;
        let obstacles: Vec<Obstacle> = sc
            .buildings
            .iter()
            .map(|b| Obstacle {
                rect: Rect::new(b.x_min, b.y_min, b.x_max, b.y_max).inflate(d),
                top: b.height_m + sc.params.delta_safe + PLAN_EXTRA_INFLATE,
            })
            .collect();
        let mut tops: Vec<f64> = obstacles.iter().map(|o| o.top).collect();
        tops.sort_by(f64::total_cmp);
        tops.dedup();
        Self {
            obstacles,
            tops,
            bounds: Rect::new(0.0, 0.0, sc.map.width_m, sc.map.height_m),
            graphs: RwLock::default(),
            fixed: stops.iter().map(|s| pos_key(s.pos)).collect(),
            trees: RwLock::default(),
            power: LevelPower::of(&sc.params),
            spare: Mutex::default(),
        }
    }

    /// This geometry with a workspace of its own for one caller.
    fn cache(&self) -> GeometryCache<'_> {
        let ws = lock(&self.spare).pop().unwrap_or_default();
        GeometryCache { shared: self, ws }
    }

    fn has_graph(&self, band: usize) -> bool {
        read(&self.graphs).contains_key(&band)
    }

    /// The visibility graph of `band` (the obstacles taller than `h`, an
    /// altitude of that band), built if it is not yet; `true` if built now.
    fn graph(&self, band: usize, h: f64) -> (Arc<VisibilityGraph>, bool) {
        built_once(&self.graphs, band, || {
            let rects = self
                .obstacles
                .iter()
                .filter(|o| o.top > h)
                .map(|o| o.rect)
                .collect();
            VisibilityGraph::new(rects, self.bounds, CORNER_MARGIN)
        })
    }

    /// The shortest-path tree of `root` in `band`'s graph `g`, built if it
    /// is not yet; `true` if built now.
    fn tree(
        &self,
        g: &VisibilityGraph,
        band: usize,
        root: Point2<f64>,
        end: TreeEnd,
    ) -> (Arc<PathTree>, bool) {
        built_once(&self.trees, (band, pos_key(root), end), || {
            g.tree(root, end)
        })
    }

    /// Band index of altitude `h`: obstacles with `top > h` block.
    fn band(&self, h: f64) -> usize {
        self.tops.partition_point(|&t| t <= h)
    }

    /// Tallest obstacle top whose footprint the straight segment crosses.
    fn tallest_on(&self, a: Point2<f64>, b: Point2<f64>) -> Option<f64> {
        self.obstacles
            .iter()
            .filter(|o| segment_hits_rect(a, b, &o.rect, 0.0))
            .map(|o| o.top)
            .reduce(f64::max)
    }
}

impl GeometryCache<'_> {
    /// The shortest path at altitude `h`: straight if nothing blocks it
    /// (the reference `best_leg` of the tests asks this way).
    #[cfg(test)]
    fn path(&mut self, a: Point2<f64>, b: Point2<f64>, h: f64, search: Search) -> Option<Path2> {
        let blocked = self
            .obstacles
            .iter()
            .any(|o| o.top > h && segment_hits_rect(a, b, &o.rect, 0.0));
        if !blocked {
            return Some(Path2::straight(a, b));
        }
        self.detour(a, b, h, search)
    }

    /// The shortest path at altitude `h` where the straight segment is
    /// known to be blocked there.
    fn detour(&mut self, a: Point2<f64>, b: Point2<f64>, h: f64, search: Search) -> Option<Path2> {
        let band = self.shared.band(h);
        // Candidate altitudes often share a band (h_ct next to h_eco), and
        // the screen's bound asks for the paths a leg then lays out.
        let key = (band, pos_key(a), pos_key(b), search);
        if let Some((_, path)) = self.ws.recent.iter().find(|(k, _)| *k == key) {
            return path.clone();
        }
        let path = self.find_detour(a, b, h, band, search);
        if self.ws.recent.len() == RECENT_DETOURS {
            self.ws.recent.pop_front();
        }
        self.ws.recent.push_back((key, path.clone()));
        path
    }

    fn find_detour(
        &mut self,
        a: Point2<f64>,
        b: Point2<f64>,
        h: f64,
        band: usize,
        search: Search,
    ) -> Option<Path2> {
        let (g, _) = self.shared.graph(band, h);
        if search == Search::Trees {
            // Online legs join an alert and a stop (the visit before or
            // after it, the depot); a leg between two stops is rare here.
            let root = if self.fixed.contains(&pos_key(b)) {
                Some((b, a, TreeEnd::End))
            } else if self.fixed.contains(&pos_key(a)) {
                Some((a, b, TreeEnd::Start))
            } else {
                None
            };
            if let Some((root, other, end)) = root {
                let (tree, _) = self.shared.tree(&g, band, root, end);
                let sights = &mut self.ws.sights;
                let key = (band, pos_key(other), end);
                let at = match sights.iter().position(|(k, _)| *k == key) {
                    Some(i) => i,
                    None => {
                        if sights.len() == SIGHTS {
                            sights.pop_front();
                        }
                        sights.push_back((key, g.sight(other, end)));
                        sights.len() - 1
                    }
                };
                if let TreePath::Found(path) = g.path_via_sight(&tree, &mut sights[at].1) {
                    return path;
                }
            }
        }
        g.shortest_path(a, b)
    }
}

/// The geometry of a leg from `from` to `to` cruising at `h` along `path`
/// (`length` metres long).
fn leg_geometry<'a>(
    from: &Stop,
    to: &Stop,
    path: &'a [Point2<f64>],
    length: f64,
    h: f64,
    end: LegEnd,
) -> LegGeometry<'a> {
    LegGeometry {
        path,
        length,
        h_from: from.h,
        h_cruise: h,
        h_to: to.h,
        end,
    }
}

/// Strategy 1's candidate cruise altitudes {h_ct, h_limit, h_eco, h_mid}
/// between two places that are not at the same spot.
/// `tallest` is the tallest obstacle top the straight segment crosses.
fn cruise_candidates(p: &Params, from: &Stop, to: &Stop, tallest: Option<f64>) -> Vec<f64> {
    let clamp = |h: f64| h.clamp(p.h_min, p.h_max);
    // h_ct is rounded up to whole CT_STEP_M metres: at most a few metres of
    // extra climb, but few distinct altitude bands, so the visibility graphs
    // of the bands are built once and shared by every leg (online legs too).
    let h_ct = ((from.h.max(to.h) / CT_STEP_M).ceil() * CT_STEP_M).min(p.h_max);
    let mut cands = vec![clamp(h_ct)];
    if let Some(top) = tallest {
        let h = top + OVERFLY_MARGIN;
        if h <= p.h_max {
            cands.push(clamp(h));
        }
    }
    cands.push(clamp(physics::h_eco(p)));
    cands.push(clamp(physics::h_mid(p)));
    // An altitude met again (h_ct can equal h_mid) prices the same and comes
    // after its first: it never wins, so it is not priced twice.
    let mut seen = Vec::with_capacity(cands.len());
    cands.retain(|h| {
        let first = !seen.contains(&h.to_bits());
        seen.push(h.to_bits());
        first
    });
    cands
}

/// An upper bound on the fewest slots of [`best_leg`]'s leg (its fastest
/// level), without pricing any altitude: the chosen leg flies one of the
/// candidate altitudes on that altitude's path, and the fastest level never
/// takes more slots than a slower one, so the most slots over the
/// candidates' fastest layouts bounds it. `None` if no candidate can be
/// flown (then there may be no leg at all), if a candidate's band has no
/// visibility graph yet, or once the bound is known to exceed `limit` (the
/// maximum does not depend on the order the candidates are looked at in).
fn fastest_slots_bound(
    p: &Params,
    from: &Stop,
    to: &Stop,
    end: LegEnd,
    geo: &mut GeometryCache<'_>,
    limit: u32,
) -> Option<u32> {
    let v = p.v_max();
    let straight_m = (to.pos - from.pos).norm();
    if straight_m <= 1e-9 {
        let path = [from.pos, to.pos];
        let g = leg_geometry(from, to, &path, 0.0, to.h, end);
        return leg::slots_at(p, &g, p.speeds[0], &mut geo.ws.scratch);
    }
    // No candidate's path is shorter than the straight line (round-off
    // allowance: its length is summed in another order).
    if leg::min_slots(p, straight_m * (1.0 - 1e-9)).is_none_or(|k| k > limit) {
        return None;
    }
    // One pass over the obstacles for every candidate: the straight
    // segment is blocked at `h` by those it crosses that reach above `h`.
    let crossed: Vec<f64> = geo
        .obstacles
        .iter()
        .filter(|o| segment_hits_rect(from.pos, to.pos, &o.rect, 0.0))
        .map(|o| o.top)
        .collect();
    let tallest = crossed.iter().copied().reduce(f64::max);
    let (blocked, free): (Vec<f64>, Vec<f64>) = cruise_candidates(p, from, to, tallest)
        .into_iter()
        .partition(|&h| crossed.iter().any(|&top| top > h));
    let mut bound: Option<u32> = None;
    // The straight candidates first: no detour to find.
    for (h, detour) in free
        .into_iter()
        .map(|h| (h, false))
        .chain(blocked.into_iter().map(|h| (h, true)))
    {
        let path = if detour {
            // A band's visibility graph costs milliseconds to build; a
            // screen that may not need it gives up instead (the bound is
            // only used to discard a UAV sooner).
            if !geo.has_graph(geo.band(h)) {
                return None;
            }
            geo.detour(from.pos, to.pos, h, Search::Trees)
        } else {
            Some(Path2::straight(from.pos, to.pos))
        };
        let Some(path) = path else {
            continue;
        };
        let g = leg_geometry(from, to, &path.points, path.length, h, end);
        if let Some(k) = leg::slots_at(p, &g, v, &mut geo.ws.scratch) {
            if k > limit {
                return None;
            }
            bound = Some(bound.map_or(k, |b| b.max(k)));
        }
    }
    bound
}

/// A lower bound, without a layout, on what [`best_leg`]'s pricing gives
/// for cruising at `h` over a path of at least `length` metres. At each
/// level `v` the leg takes at least [`leg::min_slots_at`] slots `k` (its
/// first and last slot also change altitude), is airborne through all of
/// them (a hovering end fills its last slot; a landing one the slots before
/// its last), cruises `length / v` seconds at `P(v)` and spends the rest at
/// hover power (climbs cost extra), and each full airborne slot pays at
/// least the eco penalty of the highest altitude flown (`f_eco` falls with
/// altitude). Shrunk for round-off: the layout sums its pieces in another
/// order.
fn cheap_cost_bound(
    p: &Params,
    power: &LevelPower,
    from: &Stop,
    to: &Stop,
    h: f64,
    length: f64,
    end: LegEnd,
) -> f64 {
    level_cost_bounds(p, power, from, to, h, length, end)
        .flatten()
        .fold(f64::INFINITY, f64::min)
        * (1.0 - 1e-9)
}

/// [`cheap_cost_bound`] level by level (before its shrink for round-off):
/// a bound on what the leg costs at each speed level, `None` where
/// [`leg::min_slots_at`] finds no slot count.
fn level_cost_bounds<'a>(
    p: &'a Params,
    power: &'a LevelPower,
    from: &Stop,
    to: &Stop,
    h: f64,
    length: f64,
    end: LegEnd,
) -> impl Iterator<Item = Option<f64>> + 'a {
    let (h_from, h_to) = (from.h, to.h);
    let vertical_s = ((h - h_from).abs() + (h - h_to).abs()) / p.v_vertical;
    let climb_j = physics::climb_energy_j(p, h - h_from) + physics::climb_energy_j(p, h_to - h);
    let f_low = physics::eco_penalty(p, h_from.max(h).max(h_to));
    p.speeds.iter().zip(&power.level_w).map(move |(&v, &w)| {
        let k = leg::min_slots_at(p, length, v, vertical_s)?;
        let full_slots = match end {
            LegEnd::Hover => k,
            LegEnd::Land => k.saturating_sub(1),
        };
        let cruise_s = length / v;
        let airborne_s = (f64::from(full_slots) * p.dt_s).max(cruise_s + vertical_s);
        let energy_j = w * cruise_s + power.hover_w * (airborne_s - cruise_s) + climb_j;
        let eco = f_low * f64::from(full_slots);
        Some(p.gamma1 * eco + p.gamma2_per_j() * energy_j)
    })
}

/// Strategy 1: among {h_ct, h_limit, h_eco, h_mid}, the cruise altitude
/// minimising `γ1·eco + γ2·energy` (over the speed levels) of the leg, with a
/// real obstacle-free path at that altitude.
fn best_leg(
    p: &Params,
    from: &Stop,
    to: &Stop,
    end: LegEnd,
    geo: &mut GeometryCache<'_>,
    search: Search,
) -> Option<Leg> {
    let straight_m = (to.pos - from.pos).norm();
    if straight_m <= 1e-9 {
        // Same place: at most an altitude change.
        let path = Path2::straight(from.pos, to.pos);
        let g = leg_geometry(from, to, &path.points, 0.0, to.h, end);
        let prof = leg::layout(p, &g, p.speeds[0])?;
        let profiles = p.speeds.iter().map(|_| Some(prof.clone())).collect();
        return Some(Leg {
            h_cruise: to.h,
            path,
            straight_m,
            profiles,
            cheapest: 0,
        });
    }
    let tallest = geo.tallest_on(from.pos, to.pos);
    let cands = cruise_candidates(p, from, to, tallest);
    // Every layout priced is kept (slots, energy, eco, segments) in
    // `priced[i]` for candidate `i` on the straight line, `priced[n]` for
    // the detour being priced, so the chosen leg's profiles are these
    // layouts, not laid out a second time. `leg::layout` is `layout_cost`
    // plus its segments, so the profiles are the same bit for bit.
    let n = cands.len();
    let n_speeds = p.speeds.len();
    let mut priced = std::mem::take(&mut geo.ws.priced);
    priced.resize_with(n + 1, Priced::default);
    let power: &LevelPower = &geo.shared.power;
    // The least `γ1·eco + γ2·energy` over the speed levels, or `None` if
    // it is no less than `cutoff` (such a candidate never wins: the best
    // leg so far costs `cutoff`). Levels are laid out by their cost bound,
    // the least first, until the next bound is no less than the least cost
    // found: the least is then exact, and a losing altitude is not laid
    // out at every level. What is skipped is laid out if the leg is chosen
    // (`Priced::complete`), so its profiles are the same.
    let price = |path: &[Point2<f64>],
                 length: f64,
                 h: f64,
                 cutoff: f64,
                 scratch: &mut leg::Scratch,
                 out: &mut Priced| {
        let g = leg_geometry(from, to, path, length, h, end);
        out.costs.clear();
        out.costs.resize(n_speeds, None);
        out.laid.clear();
        out.laid.resize(n_speeds, false);
        out.segments.resize_with(n_speeds, Vec::new);
        out.order.clear();
        // A level without a bound is laid out whatever the cutoff.
        let bounds = level_cost_bounds(p, power, from, to, h, length, end)
            .map(|b| b.map_or(f64::NEG_INFINITY, |b| b * (1.0 - 1e-9)));
        out.order.extend(bounds.enumerate().map(|(i, b)| (b, i)));
        out.order
            .sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut least = f64::INFINITY;
        for k in 0..out.order.len() {
            let (bound, level) = out.order[k];
            if bound >= least.min(cutoff) {
                break;
            }
            if let Some((_, energy_j, eco)) = out.lay(p, &g, level, scratch) {
                least = least.min(p.gamma1 * eco + p.gamma2_per_j() * energy_j);
            }
        }
        (least < cutoff).then_some(least)
    };
    // The candidates are tried by the cost of their straight line, the
    // least first, and one is skipped if that is no less than the best cost
    // found (a detour is no shorter than the straight line, though its
    // layout can price a hair lower: the order decides such near-ties, so
    // it is kept). `cheap_cost_bound` bounds a straight line's cost from
    // below without a layout: a candidate's straight line is laid out only
    // when the cheap bound leaves it a chance to be tried, or to come first.
    let straight = [from.pos, to.pos];
    // Not yet laid out: (cheap bound, index), greatest first (popped last).
    let mut unpriced: Vec<(f64, usize)> = cands
        .iter()
        .enumerate()
        .map(|(i, &h)| {
            let cheap = cheap_cost_bound(p, &geo.power, from, to, h, straight_m, end);
            (cheap, i)
        })
        .collect();
    unpriced.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)));
    // Laid out on the straight line: (its cost, index).
    let mut priced_at: Vec<(f64, usize)> = Vec::with_capacity(n);
    let mut best: Option<(f64, Leg)> = None;
    loop {
        if let Some((bj, _)) = &best {
            // Skipped whenever they come: their straight line costs no less.
            unpriced.retain(|&(cheap, _)| cheap < *bj);
        }
        // What a layout must beat to matter; `best` changes only at the
        // end of a round.
        let cutoff = best.as_ref().map_or(f64::INFINITY, |(bj, _)| *bj);
        let least = |known: &[(f64, usize)]| {
            known
                .iter()
                .copied()
                .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))
        };
        while let Some(&(cheap, i)) = unpriced.last() {
            if least(&priced_at).is_some_and(|(bound, _)| cheap > bound) {
                break; // every unpriced one comes after the least priced
            }
            unpriced.pop();
            if let Some(j) = price(
                &straight,
                straight_m,
                cands[i],
                cutoff,
                &mut geo.ws.scratch,
                &mut priced[i],
            ) {
                priced_at.push((j, i));
            }
        }
        let Some((bound, i)) = least(&priced_at) else {
            break;
        };
        priced_at.retain(|&(_, k)| k != i);
        if bound >= cutoff {
            continue;
        }
        let h = cands[i];
        let path = if tallest.is_some_and(|t| t > h) {
            geo.detour(from.pos, to.pos, h, search)
        } else {
            Some(Path2::straight(from.pos, to.pos))
        };
        let Some(path) = path else {
            continue;
        };
        // On the straight line the bound is the cost itself.
        let (j, at) = if path.points[..] == straight[..] && path.length == straight_m {
            (bound, i)
        } else {
            match price(
                &path.points,
                path.length,
                h,
                cutoff,
                &mut geo.ws.scratch,
                &mut priced[n],
            ) {
                Some(j) => (j, n),
                None => continue,
            }
        };
        if best.as_ref().is_none_or(|(bj, _)| j < *bj) {
            let g = leg_geometry(from, to, &path.points, path.length, h, end);
            priced[at].complete(p, &g, &mut geo.ws.scratch);
            let profiles: Vec<Option<LegProfile>> = priced[at].profiles();
            // Least energy (not least cost) is what the flight home uses.
            let cheapest = profiles
                .iter()
                .enumerate()
                .filter_map(|(i, pr)| pr.as_ref().map(|pr| (i, pr.energy_j)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|x| x.0)
                .unwrap_or(0);
            best = Some((
                j,
                Leg {
                    h_cruise: h,
                    path,
                    straight_m,
                    profiles,
                    cheapest,
                },
            ));
        }
    }
    geo.ws.priced = priced;
    best.map(|(_, l)| l)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fortune_model::presets::{self, Preset};
    use rand::{Rng, SeedableRng};

    /// `best_leg` as it was before the trees and `layout_cost`: every
    /// candidate laid out in full, A* paths.
    fn best_leg_before(
        p: &Params,
        from: &Stop,
        to: &Stop,
        end: LegEnd,
        geo: &mut GeometryCache<'_>,
    ) -> Option<Leg> {
        let straight_m = (to.pos - from.pos).norm();
        if straight_m <= 1e-9 {
            // Same place: at most an altitude change.
            let path = Path2::straight(from.pos, to.pos);
            let g = leg_geometry(from, to, &path.points, 0.0, to.h, end);
            let prof = leg::layout(p, &g, p.speeds[0])?;
            let profiles = p.speeds.iter().map(|_| Some(prof.clone())).collect();
            return Some(Leg {
                h_cruise: to.h,
                path,
                straight_m,
                profiles,
                cheapest: 0,
            });
        }
        let clamp = |h: f64| h.clamp(p.h_min, p.h_max);
        // h_ct is rounded up to whole CT_STEP_M metres: at most a few metres of
        // extra climb, but few distinct altitude bands, so the visibility graphs
        // of the bands are built once and shared by every leg (online legs too).
        let h_ct = ((from.h.max(to.h) / CT_STEP_M).ceil() * CT_STEP_M).min(p.h_max);
        let mut cands = vec![clamp(h_ct)];
        if let Some(top) = geo.tallest_on(from.pos, to.pos) {
            let h = top + OVERFLY_MARGIN;
            if h <= p.h_max {
                cands.push(clamp(h));
            }
        }
        cands.push(clamp(physics::h_eco(p)));
        cands.push(clamp(physics::h_mid(p)));
        cands.dedup();
        let cost = |pr: &LegProfile| p.gamma1 * pr.eco + p.gamma2_per_j() * pr.energy_j;
        let layouts = |path: &[Point2<f64>], length: f64, h: f64| -> Vec<Option<LegProfile>> {
            let g = leg_geometry(from, to, path, length, h, end);
            p.speeds.iter().map(|&v| leg::layout(p, &g, v)).collect()
        };
        let best_cost = |profiles: &[Option<LegProfile>]| {
            profiles
                .iter()
                .enumerate()
                .filter_map(|(i, pr)| pr.as_ref().map(|pr| (i, cost(pr))))
                .min_by(|a, b| a.1.total_cmp(&b.1))
        };
        // A detour is never shorter than the straight line, so the straight-line
        // cost bounds each candidate from below: try the cheapest bound first
        // and skip candidates that cannot win (saves most detour searches).
        let straight = [from.pos, to.pos];
        let mut bounded: Vec<(f64, usize, f64)> = cands
            .iter()
            .enumerate()
            .filter_map(|(i, &h)| {
                best_cost(&layouts(&straight, straight_m, h)).map(|(_, j)| (j, i, h))
            })
            .collect();
        bounded.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut best: Option<(f64, Leg)> = None;
        for (bound, _, h) in bounded {
            if best.as_ref().is_some_and(|(bj, _)| bound >= *bj) {
                continue;
            }
            let Some(path) = geo.path(from.pos, to.pos, h, Search::AStar) else {
                continue;
            };
            let profiles = layouts(&path.points, path.length, h);
            let Some((_, j)) = best_cost(&profiles) else {
                continue;
            };
            if best.as_ref().is_none_or(|(bj, _)| j < *bj) {
                // Least energy (not least cost) is what the flight home uses.
                let cheapest = profiles
                    .iter()
                    .enumerate()
                    .filter_map(|(i, pr)| pr.as_ref().map(|pr| (i, pr.energy_j)))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|x| x.0)
                    .unwrap_or(0);
                best = Some((
                    j,
                    Leg {
                        h_cruise: h,
                        path,
                        straight_m,
                        profiles,
                        cheapest,
                    },
                ));
            }
        }
        best.map(|(_, l)| l)
    }

    fn same_leg(a: &Option<Leg>, b: &Option<Leg>) -> bool {
        match (a, b) {
            (None, None) => true,
            (Some(a), Some(b)) => {
                a.h_cruise.to_bits() == b.h_cruise.to_bits()
                    && a.path == b.path
                    && a.straight_m.to_bits() == b.straight_m.to_bits()
                    && a.profiles == b.profiles
                    && a.cheapest == b.cheapest
            }
            _ => false,
        }
    }

    /// `n` random points of the map, each with a random stop of `pb`: the
    /// legs stop → point (hovering there) and point → stop (landing at a
    /// depot, else hovering), as an alert's legs are.
    fn random_adhoc_legs(
        sc: &Scenario,
        pb: &Problem,
        rng: &mut rand_chacha::ChaCha8Rng,
        n: usize,
    ) -> Vec<[(Stop, Stop, LegEnd); 2]> {
        let p = &sc.params;
        (0..n)
            .map(|_| {
                let here = Stop {
                    pos: Point2::new(
                        rng.random_range(0.0..sc.map.width_m),
                        rng.random_range(0.0..sc.map.height_m),
                    ),
                    h: rng.random_range(p.h_min..p.h_max),
                    poi: None,
                };
                let stop = pb.stops[rng.random_range(0..pb.stops.len())];
                let end = if stop.poi.is_none() {
                    LegEnd::Land
                } else {
                    LegEnd::Hover
                };
                [(stop, here, LegEnd::Hover), (here, stop, end)]
            })
            .collect()
    }

    /// [`Problem::adhoc_fastest_slots_within`] answers what the full bound
    /// does, for limits on both sides of it, though it stops early.
    #[test]
    fn fastest_slots_within_agrees_with_the_full_bound() {
        for (preset, seed) in [(Preset::S1, 7), (Preset::S3, 3)] {
            let sc = presets::generate(preset, seed, None).expect("preset");
            let pb = Problem::new(&sc, sc.offline_tasks()).expect("problem");
            pb.warm_adhoc_geometry();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (mut yes, mut no) = (0, 0);
            for legs in random_adhoc_legs(&sc, &pb, &mut rng, 150) {
                for (from, to, end) in legs {
                    let bound = pb.adhoc_fastest_slots_bound(&from, &to, end);
                    let around = bound.unwrap_or(8);
                    for limit in around.saturating_sub(2)..=around + 2 {
                        let within = pb.adhoc_fastest_slots_within(&from, &to, end, limit);
                        assert_eq!(
                            within,
                            bound.is_some_and(|k| k <= limit),
                            "{preset}: {:?} → {:?}, bound {bound:?}, limit {limit}",
                            from.pos,
                            to.pos
                        );
                        if within {
                            yes += 1;
                        } else {
                            no += 1;
                        }
                    }
                }
            }
            assert!(yes >= 100 && no >= 100, "{preset}: {yes} within, {no} not");
        }
    }

    /// `cheap_cost_bound` is below the cost `best_leg` prices for every
    /// candidate altitude, on the straight line and on the detour, at both
    /// kinds of end, and close enough to skip layouts (its point).
    #[test]
    fn cheap_cost_bound_is_below_every_priced_layout() {
        for (preset, seed) in [(Preset::S1, 11), (Preset::S3, 4), (Preset::City, 2)] {
            let sc = presets::generate(preset, seed, None).expect("preset");
            let pb = Problem::new(&sc, sc.offline_tasks()).expect("problem");
            let p = pb.params();
            let mut geo = pb.geo.cache();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut ratios = Vec::new();
            for legs in random_adhoc_legs(&sc, &pb, &mut rng, 120) {
                for (from, to, end) in legs {
                    let straight_m = (to.pos - from.pos).norm();
                    if straight_m <= 1e-9 {
                        continue;
                    }
                    let tallest = geo.tallest_on(from.pos, to.pos);
                    for h in cruise_candidates(p, &from, &to, tallest) {
                        let mut paths = vec![Path2::straight(from.pos, to.pos)];
                        if tallest.is_some_and(|t| t > h)
                            && let Some(d) = geo.detour(from.pos, to.pos, h, Search::AStar)
                        {
                            paths.push(d);
                        }
                        for path in paths {
                            let g = leg_geometry(&from, &to, &path.points, path.length, h, end);
                            let costs: Vec<Option<f64>> = p
                                .speeds
                                .iter()
                                .map(|&v| leg::layout_cost(p, &g, v, &mut geo.ws.scratch))
                                .map(|c| c.map(|(_, e, eco)| p.gamma1 * eco + p.gamma2_per_j() * e))
                                .collect();
                            // Level by level too: pricing skips a level on
                            // its own bound. A level without one cannot be
                            // flown.
                            let levels =
                                level_cost_bounds(p, &geo.power, &from, &to, h, path.length, end);
                            for (level, (bound, cost)) in levels.zip(&costs).enumerate() {
                                match (bound, cost) {
                                    (Some(b), Some(c)) => assert!(
                                        b * (1.0 - 1e-9) <= *c,
                                        "{preset}: level {level} at {h} ({end:?}): bound {b} > cost {c}"
                                    ),
                                    (None, Some(c)) => {
                                        panic!("{preset}: level {level} at {h}: no bound, cost {c}")
                                    }
                                    (_, None) => {}
                                }
                            }
                            let Some(cost) = costs.into_iter().flatten().min_by(f64::total_cmp)
                            else {
                                continue;
                            };
                            let cheap =
                                cheap_cost_bound(p, &geo.power, &from, &to, h, path.length, end);
                            assert!(
                                cheap <= cost,
                                "{preset}: {:?} → {:?} at {h} ({end:?}): bound {cheap} > cost {cost}",
                                from.pos,
                                to.pos
                            );
                            ratios.push(cheap / cost);
                        }
                    }
                }
            }
            ratios.sort_by(f64::total_cmp);
            let median = ratios[ratios.len() / 2];
            eprintln!(
                "{preset}: {} layouts, bound / cost median {median:.3}",
                ratios.len()
            );
            assert!(ratios.len() >= 500, "{preset}: {} layouts", ratios.len());
            assert!(median >= 0.9, "{preset}: bound / cost median {median}");
        }
    }

    /// Pricing lays a candidate altitude out only at the levels whose cost
    /// bound leaves them a chance to be its least, or the leg's (the legs
    /// themselves are `adhoc_legs_through_trees_equal_a_star_legs`'s): far
    /// fewer layouts than every straight line at every level.
    #[test]
    fn pricing_skips_levels_that_cannot_win() {
        for (preset, seed) in [(Preset::S3, 7), (Preset::City, 3)] {
            let sc = presets::generate(preset, seed, None).expect("preset");
            let pb = Problem::new(&sc, sc.offline_tasks()).expect("problem");
            let p = pb.params();
            let mut geo = pb.geo.cache();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (mut laid, mut every) = (0, 0);
            for legs in random_adhoc_legs(&sc, &pb, &mut rng, 200) {
                for (from, to, end) in legs {
                    if (to.pos - from.pos).norm() <= 1e-9 {
                        continue;
                    }
                    let tallest = geo.tallest_on(from.pos, to.pos);
                    every += cruise_candidates(p, &from, &to, tallest).len() * p.speeds.len();
                    let before = geo.ws.scratch.layouts;
                    best_leg(p, &from, &to, end, &mut geo, Search::Trees);
                    laid += geo.ws.scratch.layouts - before;
                }
            }
            eprintln!("{preset}: {laid} layouts, {every} straight lines × levels");
            assert!(every >= 1000, "{preset}: {every}");
            assert!(
                (laid as f64) < 0.7 * every as f64,
                "{preset}: {laid} layouts of {every}"
            );
        }
    }

    /// The screen's bounds on a leg's slots hold for the leg it would get:
    /// no profile takes fewer slots than [`leg::min_slots`] of the straight
    /// line, the fastest takes no more than
    /// [`Problem::adhoc_fastest_slots_bound`] (which rarely declines to
    /// say, for want of a band's visibility graph).
    #[test]
    fn slot_bounds_hold_for_adhoc_legs() {
        for (preset, seed) in [(Preset::S1, 5), (Preset::S3, 2), (Preset::Stress, 1)] {
            let sc = presets::generate(preset, seed, None).expect("preset");
            let pb = Problem::new(&sc, sc.offline_tasks()).expect("problem");
            let p = pb.params();
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (mut legs, mut tight, mut unknown) = (0, 0, 0);
            for [(a, b, end_ab), (c, d, end_cd)] in random_adhoc_legs(&sc, &pb, &mut rng, 300) {
                for (from, to, end) in [(&a, &b, end_ab), (&c, &d, end_cd)] {
                    let leg = pb.adhoc_leg(from, to, end);
                    let upper = pb.adhoc_fastest_slots_bound(from, to, end);
                    let lower = leg::min_slots(p, (to.pos - from.pos).norm());
                    let Some(leg) = leg else {
                        continue;
                    };
                    let slots: Vec<u32> =
                        leg.profiles.iter().flatten().map(|pr| pr.slots).collect();
                    let fewest = *slots.iter().min().expect("a leg has a profile");
                    let lower = lower.expect("a leg that exists has a lower bound");
                    assert!(
                        slots.iter().all(|&k| k >= lower),
                        "{preset}: {slots:?} < {lower}"
                    );
                    legs += 1;
                    let Some(upper) = upper else {
                        unknown += 1;
                        continue;
                    };
                    assert!(fewest <= upper, "{preset}: fewest {fewest} > bound {upper}");
                    tight += usize::from(fewest == upper);
                }
            }
            assert!(legs >= 300, "{preset}: {legs} legs");
            assert!(
                tight * 2 >= legs,
                "{preset}: bound tight on {tight} of {legs} legs"
            );
            assert!(
                unknown * 10 <= legs,
                "{preset}: no bound on {unknown} of {legs} legs"
            );
            eprintln!("{preset}: {legs} legs, bound tight on {tight}, none on {unknown}");
        }
    }

    /// Legs between random points and the stops, through the stops' trees,
    /// equal A*'s legs and those of `best_leg` before this change, field for
    /// field; many of them detour, so the trees are what is tested.
    /// Two threads laying legs out at once, building the bands' graphs
    /// and the stops' trees as they go (the adjuster's prefetch beside its
    /// decisions), get the legs one thread gets alone, and the fastest
    /// bounds too; each graph and tree is built once.
    #[test]
    fn adhoc_legs_from_two_threads_equal_one_thread() {
        for (preset, seed) in [(Preset::S3, 5), (Preset::City, 6)] {
            let sc = presets::generate(preset, seed, None).expect("preset");
            let alone = Problem::new(&sc, sc.offline_tasks()).expect("problem");
            let shared = Problem::new(&sc, sc.offline_tasks()).expect("problem");
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let asked: Vec<(Stop, Stop, LegEnd)> = random_adhoc_legs(&sc, &alone, &mut rng, 150)
                .into_iter()
                .flatten()
                .collect();
            type Answer = (Option<Leg>, Option<u32>);
            let ask = |pb: &Problem, (from, to, end): &(Stop, Stop, LegEnd)| -> Answer {
                (
                    pb.adhoc_leg(from, to, *end),
                    pb.adhoc_fastest_slots_bound(from, to, *end),
                )
            };
            // The bound gives up where a band's graph is not built yet:
            // build them all first on both, so the answers compare.
            for pb in [&alone, &shared] {
                for band in 0..=pb.geo.band(pb.params().h_max) {
                    let h = if band == 0 {
                        f64::NEG_INFINITY
                    } else {
                        pb.geo.tops[band - 1]
                    };
                    pb.geo.graph(band, h);
                }
            }
            let want: Vec<Answer> = asked.iter().map(|q| ask(&alone, q)).collect();
            // Both threads ask every leg, in opposite orders, so that they
            // race for the same trees.
            let (forward, backward) = std::thread::scope(|s| {
                let f = s.spawn(|| asked.iter().map(|q| ask(&shared, q)).collect::<Vec<_>>());
                let b = s.spawn(|| {
                    let mut v: Vec<Answer> = asked.iter().rev().map(|q| ask(&shared, q)).collect();
                    v.reverse();
                    v
                });
                (f.join().expect("thread"), b.join().expect("thread"))
            });
            for (i, w) in want.iter().enumerate() {
                for got in [&forward[i], &backward[i]] {
                    assert!(same_leg(&w.0, &got.0), "{preset} leg {i}");
                    assert_eq!(w.1, got.1, "{preset} bound {i}");
                }
            }
            assert!(
                want.iter().filter(|w| w.0.is_some()).count() > 200,
                "{preset}"
            );
            assert_eq!(
                alone.adhoc_geometry_built(),
                shared.adhoc_geometry_built(),
                "{preset}"
            );
            // Every caller gave its workspace back; two at most were made.
            let spare = lock(&shared.geo.spare).len();
            assert!((1..=3).contains(&spare), "{preset}: {spare} workspaces");
        }
    }

    #[test]
    fn adhoc_legs_through_trees_equal_a_star_legs() {
        for (preset, seed) in [(Preset::S1, 3), (Preset::S3, 1)] {
            let sc = presets::generate(preset, seed, None).expect("preset");
            let pb = Problem::new(&sc, sc.offline_tasks()).expect("problem");
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (mut legs, mut detours) = (0, 0);
            for [(a, b, end_ab), (c, d, end_cd)] in random_adhoc_legs(&sc, &pb, &mut rng, 300) {
                for (from, to, end) in [(&a, &b, end_ab), (&c, &d, end_cd)] {
                    let fast = pb.adhoc_leg(from, to, end);
                    let slow = pb.adhoc_leg_a_star(from, to, end);
                    assert!(
                        same_leg(&fast, &slow),
                        "{preset} {:?} → {:?}",
                        from.pos,
                        to.pos
                    );
                    let before = {
                        let mut geo = pb.geo.cache();
                        best_leg_before(pb.params(), from, to, end, &mut geo)
                    };
                    assert!(
                        same_leg(&fast, &before),
                        "{preset} {:?} → {:?}",
                        from.pos,
                        to.pos
                    );
                    legs += 1;
                    detours += usize::from(fast.is_some_and(|l| l.path.points.len() > 2));
                }
            }
            eprintln!("{preset}: {detours} detours in {legs} legs");
            assert!(
                detours * 10 >= legs,
                "{preset}: {detours} detours in {legs} legs"
            );
        }
    }
}
