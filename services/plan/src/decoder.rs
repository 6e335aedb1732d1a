//! The hierarchical heuristic decoder (paper SubM B.2): a priority vector
//! over the offline tasks → an executable plan for every UAV, and its
//! fitness `R_net` (`eq:reward_net`).
//!
//! For each task in descending priority the decoder reads the fleet state
//! (stop, time free, energy used), takes for every UAV the precomputed leg
//! (Strategy 1: cruise altitude and free path; Strategy 2: collection
//! altitude), picks the speed level by energy + lateness cost (Strategy 3),
//! checks that the UAV can still collect and fly home (C1, C3), ranks the
//! feasible UAVs by cost and assigns the task to the first one, or to the
//! first few together (cooperation, at most `max_collectors` so that C2
//! holds) until the data requirement is met inside the window. A task the
//! fleet cannot complete is left out: partial collection earns nothing.
//!
//! Only UAVs in the air are ranked from their state at each task: those
//! still on the ground are as at take-off in every decode, so their
//! candidacies are computed once per problem ([`GroundTable`]) and only the
//! first few in rank order are read. On 200 UAVs × 200 tasks this halves a
//! decode; the plans are the exhaustive ranking's, bit for bit.

use crate::problem::Problem;
use fortune_model::{Target, TaskKind};

/// In which order tasks are considered.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Descending priority weight, ties by task index (ES²A and the other
    /// population methods).
    Priority,
    /// By activation slot, ties by task index (greedy baselines).
    Activation,
}

/// How feasible UAVs are ranked for a task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rank {
    /// Marginal cost in reward units: energy·γ2 + eco·γ1 + lateness·ω,
    /// including the change of the flight home.
    Cost,
    /// Straight-line distance from the UAV's current stop (nearest first).
    Distance,
}

/// When a UAV may set off towards a task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Depart {
    /// As planned ahead: a UAV on the ground takes off to arrive when the
    /// window opens; an airborne one leaves when free.
    Planned,
    /// The task is unknown until its window opens: nobody leaves for it
    /// before its start slot (PureOn).
    OnActivation,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DecoderConfig {
    pub order: Order,
    pub rank: Rank,
    pub depart: Depart,
    pub choice: Choice,
}

/// Which feasible UAV leads a task's group.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Choice {
    /// The first in rank order (the paper's decoder).
    First,
    /// The one a per-task hint names: rank 0, 1, … up to
    /// [`HINT_LEVELS`]` − 1` (the last feasible one if fewer), the others
    /// following in rank order. The hints are the second half of a
    /// priority vector of twice the task count (a shorter vector: all 0,
    /// the paper's choice). Lets a search over orders also move a task to
    /// another UAV than the cheapest at its turn, which no order can do.
    Hinted,
}

/// Hint values of [`Choice::Hinted`]: a weight `w ∈ [0, 1]` names rank
/// `⌊w · HINT_LEVELS⌋` (capped).
pub const HINT_LEVELS: u8 = 3;

/// The hint a weight names.
pub fn hint_of(w: f64) -> u8 {
    if w.is_nan() {
        return 0;
    }
    ((w * f64::from(HINT_LEVELS)).floor().max(0.0) as u8).min(HINT_LEVELS - 1)
}

/// The weight in the middle of a hint's range.
pub fn weight_of_hint(h: u8) -> f64 {
    (f64::from(h.min(HINT_LEVELS - 1)) + 0.5) / f64::from(HINT_LEVELS)
}

impl DecoderConfig {
    pub const ES2A: Self = Self {
        order: Order::Priority,
        rank: Rank::Cost,
        depart: Depart::Planned,
        choice: Choice::First,
    };
    /// ES²A's with hinted choices. Not the `fortune` planner's default:
    /// measured, the hints did not pay (docs/model.md).
    pub const HINTED: Self = Self {
        choice: Choice::Hinted,
        ..Self::ES2A
    };
}

/// One UAV's share of one task.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Visit {
    pub task: usize,
    pub from_stop: usize,
    pub to_stop: usize,
    pub speed: usize,
    /// Slots spent hovering at the previous stop before leaving.
    pub pre_wait: u32,
    /// Slot boundary at which the leg starts.
    pub depart: u32,
    /// First slot after the leg.
    pub arrive: u32,
    /// Counted collecting slots `first..=last`.
    pub first: u32,
    pub last: u32,
}

/// A decoded schedule.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Decoded {
    pub fitness: f64,
    pub reward: f64,
    pub eco: f64,
    pub visits: Vec<Vec<Visit>>,
    /// Flight home per UAV: (from stop, speed, departure slot).
    pub home: Vec<Option<(usize, usize, u32)>>,
    pub assigned: Vec<bool>,
    pub energy_j: Vec<f64>,
}

#[derive(Clone, Copy, Debug)]
struct UavState {
    stop: usize,
    airborne: bool,
    /// False for a UAV a re-plan keeps as it is.
    usable: bool,
    free: u32,
    energy: f64,
    eco: f64,
    /// Energy and eco of the flight home from `stop` (0 on the ground).
    home_j: f64,
    home_eco: f64,
}

impl UavState {
    /// UAV `m` on its start depot, free from `floor`.
    fn fresh(pb: &Problem, m: usize, floor: u32) -> Self {
        Self {
            stop: pb.start_stop[m],
            airborne: false,
            usable: true,
            free: floor,
            energy: 0.0,
            eco: 0.0,
            home_j: 0.0,
            home_eco: 0.0,
        }
    }

    /// Equal to the bit (so that a decode continued from either state
    /// computes the same numbers).
    fn same(&self, o: &Self) -> bool {
        self.stop == o.stop
            && self.airborne == o.airborne
            && self.usable == o.usable
            && self.free == o.free
            && self.energy.to_bits() == o.energy.to_bits()
            && self.eco.to_bits() == o.eco.to_bits()
            && self.home_j.to_bits() == o.home_j.to_bits()
            && self.home_eco.to_bits() == o.home_eco.to_bits()
    }
}

/// A task as the candidate computation sees it.
struct At {
    poi: usize,
    s: u32,
    e: u32,
    /// Data to collect, Mbit.
    need: f64,
}

/// Per task of a problem: the feasible UAVs still on the ground (as at
/// take-off) as candidates, sorted by (cost, id). A UAV on the ground has
/// the same state in every decode, so its candidacy is computed once.
#[derive(Debug, Default)]
pub struct GroundTable {
    /// `cands[starts[t]..starts[t + 1]]`: task `t`'s.
    starts: Vec<usize>,
    cands: Vec<Cand>,
}

impl GroundTable {
    fn of(&self, task: usize) -> &[Cand] {
        &self.cands[self.starts[task]..self.starts[task + 1]]
    }
}

/// A problem's ground tables, one per (rank, departure) rule, built on
/// first use.
#[derive(Debug, Default)]
pub struct GroundTables([std::sync::OnceLock<GroundTable>; 4]);

#[derive(Clone, Copy, Debug)]
struct Cand {
    uav: usize,
    speed: usize,
    pre_wait: u32,
    depart: u32,
    arrive: u32,
    first: u32,
    n_max: u32,
    cost: f64,
    rate: f64,
    /// Flight home from the task's stop (least energy).
    home_j: f64,
    home_eco: f64,
    // Filled by the group simulation.
    last: u32,
    counted: u32,
}

/// Where a re-plan starts (SPEC §7, closed loop): the fleet at the slot
/// boundary `floor` after what it keeps of the current plan. Nothing leaves
/// before `floor`, so the past is never rewritten.
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    pub floor: u32,
    /// Per UAV: its state once its kept visits are flown, or `None` for a
    /// UAV that takes no new work (its whole route is kept).
    pub uavs: Vec<Option<UavStart>>,
    /// Per task of the problem: data still to collect, Mbit (≤ 0: the kept
    /// visits complete it, or its window is over).
    pub need: Vec<f64>,
}

/// One UAV's state at a re-plan's start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UavStart {
    pub stop: usize,
    pub airborne: bool,
    /// First slot it is free to leave (≥ the re-plan's floor).
    pub free: u32,
    /// Energy used and eco penalty incurred so far (kept visits and the
    /// hover until `free`).
    pub energy: f64,
    pub eco: f64,
}

/// One decoded collection: `uav` counts `first..first + slots` at `poi`.
/// The expected fitness re-credits them to every window realisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collection {
    pub poi: u32,
    pub uav: u32,
    pub first: u32,
    pub slots: u32,
    pub rate: f64,
    pub q: f64,
}

/// Reusable buffers, so decoding allocates nothing per task.
#[derive(Default)]
pub struct Scratch {
    st: Vec<UavState>,
    order: Vec<usize>,
    cands: Vec<Cand>,
    group: Vec<Cand>,
    by_id: Vec<usize>,
    hints: Vec<u8>,
    /// The UAVs in the air (ranked from their state when the ground
    /// table stands in for those on the ground).
    air: Vec<usize>,
    /// UAVs ranked from their state, summed over the decodes with this
    /// scratch (a measurement: what the ground table saves).
    pub ranked: u64,
    /// The last decode's Type-II collections.
    pub collections: Vec<Collection>,
    /// The last decode's reward from tasks other than Type II.
    pub reward_not_ii: f64,
    /// The last decode's eco penalty.
    pub eco: f64,
    /// Positions of the order the last decode went through (all of them
    /// for a full decode; fewer for one resumed from snapshots).
    pub positions: usize,
    /// Did the last decode stop where it rejoined its base's
    /// ([`Decoder::fitness_from`])? Then its plan is the base's.
    pub rejoined: bool,
}

/// The decoder's state before one position of a task order.
#[derive(Clone, Debug, Default)]
struct Snap {
    st: Vec<UavState>,
    reward: f64,
    reward_not_ii: f64,
    /// Collections decoded before this position.
    n_collections: usize,
}

/// Snapshots of one decode of a task order every `every` positions, so that
/// an order that agrees with it on a prefix is decoded from the last
/// snapshot inside that prefix instead of from the first task (the local
/// search's incremental evaluation: a move changes the order from some
/// position on, and everything before it decodes the same).
#[derive(Clone, Debug, Default)]
pub struct Checkpoints {
    every: usize,
    /// `snaps[i]`: the state before position `i · every`.
    snaps: Vec<Snap>,
    collections: Vec<Collection>,
    /// Per task: did the decode complete it?
    pub assigned: Vec<bool>,
    /// Per task: was it open to the fleet (a PoI with data left to collect
    /// and a window not over before the floor)? A task that is not can
    /// never be completed, whatever the order.
    pub open: Vec<bool>,
    /// The decode's fitness, reward from tasks other than Type II, and eco
    /// penalty, for a resumed decode that rejoins this one.
    fitness: f64,
    reward_not_ii: f64,
    eco: f64,
}

impl Checkpoints {
    /// The same snapshots, assignment and totals, to the bit: what
    /// [`Decoder::refresh`] must leave (tests compare it with a fresh
    /// [`Decoder::checkpoint`]).
    pub fn agrees_with(&self, o: &Self) -> bool {
        self.every == o.every
            && self.snaps.len() == o.snaps.len()
            && self.snaps.iter().zip(&o.snaps).all(|(a, b)| {
                a.reward.to_bits() == b.reward.to_bits()
                    && a.reward_not_ii.to_bits() == b.reward_not_ii.to_bits()
                    && a.n_collections == b.n_collections
                    && a.st.len() == b.st.len()
                    && a.st.iter().zip(&b.st).all(|(x, y)| x.same(y))
            })
            && self.collections == o.collections
            && self.assigned == o.assigned
            && self.open == o.open
            && self.fitness.to_bits() == o.fitness.to_bits()
            && self.reward_not_ii.to_bits() == o.reward_not_ii.to_bits()
            && self.eco.to_bits() == o.eco.to_bits()
    }

    /// The decoder's fitness (`R_net`) of the order these snapshots were
    /// taken of.
    pub fn fitness(&self) -> f64 {
        self.fitness
    }

    /// The first position a decode resumed from these snapshots starts at,
    /// for an order unchanged before `changed`.
    pub fn resume_at(&self, changed: usize) -> usize {
        if self.snaps.is_empty() {
            return 0;
        }
        (changed / self.every).min(self.snaps.len() - 1) * self.every
    }

    /// Has a decode resumed from these snapshots rejoined this one before
    /// position `oi` (a snapshot position): the same fleet state, rewards
    /// and collections to the bit? Then, with the order unchanged from
    /// `oi` on, the rest decodes exactly as here and the decode can stop.
    fn rejoined(
        &self,
        oi: usize,
        st: &[UavState],
        reward: f64,
        reward_not_ii: f64,
        collections: &[Collection],
    ) -> bool {
        let Some(snap) = self.snaps.get(oi / self.every) else {
            return false;
        };
        reward.to_bits() == snap.reward.to_bits()
            && reward_not_ii.to_bits() == snap.reward_not_ii.to_bits()
            && collections.len() == snap.n_collections
            && snap.st.len() == st.len()
            && snap.st.iter().zip(st).all(|(a, b)| a.same(b))
            && collections == &self.collections[..snap.n_collections]
    }
}

/// Where a decode may resume from a base order's snapshots: the order
/// agrees with the base's before position `first` and after `last` (a
/// local-search move changes `first..=last`).
#[derive(Clone, Copy, Debug)]
pub struct Resume<'a> {
    pub base: &'a Checkpoints,
    pub first: usize,
    pub last: usize,
}

/// A fitness a decode must reach to matter, and what each task can add to
/// it at most ([`Decoder::reward_bounds`]): a decode stops as soon as the
/// reward so far, plus the bounds of the tasks still to come, minus the eco
/// penalty so far (it only grows), falls below `at_least`.
#[derive(Clone, Copy, Debug)]
pub struct Floor<'a> {
    pub at_least: f64,
    pub reward_bounds: &'a [f64],
}

/// Where a decode starts, and whose decode it may rejoin.
#[derive(Clone, Copy)]
enum Begin<'a> {
    /// At the first task.
    First,
    /// From another order's snapshots ([`Decoder::fitness_from`]), with a
    /// floor ([`Decoder::fitness_from_above`]).
    Resume(Resume<'a>, Option<Floor<'a>>),
    /// From the snapshots it re-takes ([`Decoder::refresh`]): a base
    /// order's, which agrees with this one outside `first..=last`.
    Refresh { first: usize, last: usize },
}

impl<'a> Begin<'a> {
    /// The snapshots the decode starts from and may rejoin (`ckpt` for a
    /// refresh), with the span `first..=last` the order differs from
    /// theirs in; `None`: from the first task (also when there are no
    /// snapshots).
    fn base<'b>(self, ckpt: Option<&'b Checkpoints>) -> Option<(&'b Checkpoints, usize, usize)>
    where
        'a: 'b,
    {
        let (base, first, last) = match (self, ckpt) {
            (Begin::Resume(r, _), _) => (r.base, r.first, r.last),
            (Begin::Refresh { first, last }, Some(c)) => (c, first, last),
            _ => return None,
        };
        (!base.snaps.is_empty()).then_some((base, first, last))
    }
}

#[derive(Clone, Copy)]
pub struct Decoder<'a> {
    pub problem: &'a Problem,
    pub config: DecoderConfig,
    /// Decode from a re-plan's start instead of take-off.
    pub start: Option<&'a Start>,
    /// Use the problem's [`GroundTable`] (see [`Decoder::exhaustive`]).
    tables: bool,
}

impl<'a> Decoder<'a> {
    pub fn new(problem: &'a Problem, config: DecoderConfig) -> Self {
        Self {
            problem,
            config,
            start: None,
            tables: true,
        }
    }

    /// The same decoder ranking every UAV from its state for every task,
    /// without the ground table: the reference the table is tested and
    /// measured against (same plans, bit for bit).
    pub fn exhaustive(self) -> Self {
        Self {
            tables: false,
            ..self
        }
    }

    /// The ground table of this decoder's rules, if it decodes from
    /// take-off (a re-plan's start puts UAVs on the ground in other states).
    fn ground(&self) -> Option<&'a GroundTable> {
        if self.start.is_some() || !self.tables {
            return None;
        }
        let i = match (self.config.rank, self.config.depart) {
            (Rank::Cost, Depart::Planned) => 0,
            (Rank::Cost, Depart::OnActivation) => 1,
            (Rank::Distance, Depart::Planned) => 2,
            (Rank::Distance, Depart::OnActivation) => 3,
        };
        let problem: &'a Problem = self.problem;
        // Built once per problem and shared by every thread's decoder.
        Some(problem.ground.0[i].get_or_init(|| self.build_ground()))
    }

    fn build_ground(&self) -> GroundTable {
        let pb = self.problem;
        let floor = pb.params().t0;
        let mut table = GroundTable::default();
        table.starts.push(0);
        for task in &pb.tasks {
            if let Target::Poi(poi) = task.target
                && task.data.0 > 0.0
                && task.end.0 >= floor
            {
                let at = At {
                    poi: poi.idx(),
                    s: task.start.0,
                    e: task.end.0,
                    need: task.data.0,
                };
                let from = table.cands.len();
                for m in 0..pb.n_uav() {
                    if let Some(c) = self.candidate(m, &UavState::fresh(pb, m, floor), &at) {
                        table.cands.push(c);
                    }
                }
                table.cands[from..]
                    .sort_by(|a, b| a.cost.total_cmp(&b.cost).then(a.uav.cmp(&b.uav)));
            }
            table.starts.push(table.cands.len());
        }
        table
    }

    /// A decoder that continues from `start` (see [`Start`]).
    pub fn from_start(problem: &'a Problem, config: DecoderConfig, start: &'a Start) -> Self {
        Self {
            problem,
            config,
            start: Some(start),
            tables: true,
        }
    }

    /// Decode `priority` (one weight per task; ignored for `Order::Activation`).
    pub fn decode(&self, priority: &[f64], scratch: &mut Scratch) -> Decoded {
        let n_uav = self.problem.n_uav();
        let mut out = Decoded {
            visits: vec![Vec::new(); n_uav],
            home: vec![None; n_uav],
            assigned: vec![false; self.problem.tasks.len()],
            energy_j: vec![0.0; n_uav],
            ..Default::default()
        };
        self.decode_impl(priority, scratch, Some(&mut out));
        out
    }

    /// Fitness only; allocation-free once `scratch` has grown.
    pub fn fitness(&self, priority: &[f64], scratch: &mut Scratch) -> f64 {
        self.decode_impl(priority, scratch, None)
    }

    pub(crate) fn decode_impl(
        &self,
        priority: &[f64],
        scratch: &mut Scratch,
        rec: Option<&mut Decoded>,
    ) -> f64 {
        let mut order = std::mem::take(&mut scratch.order);
        self.order_into(priority, &mut order);
        let mut hints = std::mem::take(&mut scratch.hints);
        self.hints_into(priority, &mut hints);
        let f = self.run_order(&order, &hints, Begin::First, scratch, rec, None);
        scratch.order = order;
        scratch.hints = hints;
        f
    }

    /// The per-task hints of `priority` under [`Choice::Hinted`] (empty:
    /// every task's first choice).
    pub fn hints_into(&self, priority: &[f64], hints: &mut Vec<u8>) {
        hints.clear();
        let n = self.problem.tasks.len();
        if self.config.choice == Choice::Hinted && priority.len() >= 2 * n {
            hints.extend(priority[n..2 * n].iter().map(|&w| hint_of(w)));
        }
    }

    /// The order in which [`Decoder::decode`] considers the tasks for
    /// `priority`.
    pub fn order_into(&self, priority: &[f64], order: &mut Vec<usize>) {
        let pb = self.problem;
        order.clear();
        order.extend(0..pb.tasks.len());
        match self.config.order {
            Order::Priority => {
                order.sort_by(|&a, &b| {
                    let (pa, pb_) = (
                        priority.get(a).copied().unwrap_or(0.0),
                        priority.get(b).copied().unwrap_or(0.0),
                    );
                    pb_.total_cmp(&pa).then(a.cmp(&b))
                });
            }
            Order::Activation => order.sort_by_key(|&t| (pb.tasks[t].start, t)),
        }
    }

    /// Fitness of the task order `order` (a permutation of the tasks),
    /// decoded in that order whatever the configured [`Order`].
    /// `hints`: per task, as [`Decoder::hints_into`] gives them (read only
    /// under [`Choice::Hinted`]; empty: all 0).
    pub fn fitness_of_order(&self, order: &[usize], hints: &[u8], scratch: &mut Scratch) -> f64 {
        self.run_order(order, hints, Begin::First, scratch, None, None)
    }

    /// Decode `order` and keep snapshots every `every` positions in `out`.
    pub fn checkpoint(
        &self,
        order: &[usize],
        hints: &[u8],
        every: usize,
        scratch: &mut Scratch,
        out: &mut Checkpoints,
    ) -> f64 {
        out.every = every.max(1);
        self.run_order(order, hints, Begin::First, scratch, None, Some(out))
    }

    /// Re-take `ckpt`, the snapshots of a base order that agrees with
    /// `order` and `hints` before position `first` and after `last`, for
    /// `order`: the same snapshots, assignment and fitness as
    /// [`Decoder::checkpoint`] takes (to the bit), at the cost of a move's
    /// evaluation. The decode starts at the snapshot before `first` (the
    /// earlier ones stay) and stops where it rejoins the base's after
    /// `last` (the later ones stay too: the fleet state there is the same
    /// and so is the order after it). The search takes a move and then
    /// needs the new order's snapshots; a full decode for them costs about
    /// two moves' decoding on `stress`, and most moves taken are equal
    /// moves that change a few positions of the plan or none.
    pub fn refresh(
        &self,
        order: &[usize],
        hints: &[u8],
        first: usize,
        last: usize,
        scratch: &mut Scratch,
        ckpt: &mut Checkpoints,
    ) -> f64 {
        // Snapshots never taken: a full decode with one every position.
        ckpt.every = ckpt.every.max(1);
        self.run_order(
            order,
            hints,
            Begin::Refresh { first, last },
            scratch,
            None,
            Some(ckpt),
        )
    }

    /// Fitness of `order` with `hints`, which agree with the ones
    /// `resume.base` was taken of for every position before `resume.first`
    /// and after `resume.last`: decoded from the last snapshot before
    /// `first`, and only until the decode rejoins the base's at a snapshot
    /// after `last` (most moves of a local search change nothing in the
    /// plan, or only a few tasks' UAVs; the rest of their decode is the
    /// base's, and is not repeated). The result and the scratch's last
    /// decode are a full decode's, to the bit.
    pub fn fitness_from(
        &self,
        order: &[usize],
        hints: &[u8],
        resume: Resume,
        scratch: &mut Scratch,
    ) -> f64 {
        self.run_order(
            order,
            hints,
            Begin::Resume(resume, None),
            scratch,
            None,
            None,
        )
    }

    /// [`Decoder::fitness_from`], or `f64::NEG_INFINITY` as soon as the
    /// decode is certain to end below `floor.at_least` (then
    /// `scratch.positions` counts the positions decoded until then). A
    /// local search takes a move only if it is at least as good as the
    /// current order, so the rest of a worse move's decode is of no use;
    /// the decodes that go on are `fitness_from`'s to the bit.
    pub fn fitness_from_above(
        &self,
        order: &[usize],
        hints: &[u8],
        resume: Resume,
        floor: Floor,
        scratch: &mut Scratch,
    ) -> f64 {
        self.run_order(
            order,
            hints,
            Begin::Resume(resume, Some(floor)),
            scratch,
            None,
            None,
        )
    }

    /// Per task, the most its assignment can add to the reward: its reward
    /// and the quality bonus of its most counted slots at the best quality
    /// any UAV has at its PoI. The slots counted stop when the requirement
    /// is met, and each adds at least the slowest rate, so there are at
    /// most `⌈need / rate_min⌉` (and `max_collectors` per slot of the
    /// window). Slightly enlarged: the decode sums in another order.
    pub fn reward_bounds(&self) -> Vec<f64> {
        let pb = self.problem;
        let p = &pb.scenario.params;
        let rate_min = pb
            .scenario
            .uavs
            .iter()
            .map(|u| u.data_rate_mbit)
            .fold(f64::INFINITY, f64::min);
        pb.tasks
            .iter()
            .enumerate()
            .map(|(ti, task)| {
                let Target::Poi(poi) = task.target else {
                    return 0.0;
                };
                let need = self.start.map_or(task.data.0, |st| st.need[ti]);
                let q_max = (0..pb.n_uav())
                    .map(|m| pb.quality[pb.uav_poi(m, poi.idx())])
                    .fold(0.0_f64, f64::max);
                let window = f64::from(task.end.0.saturating_sub(task.start.0) + 1);
                let slots = (need.max(0.0) / rate_min)
                    .ceil()
                    .min(f64::from(pb.max_collectors) * window);
                let bonus = (p.delta_r * q_max * slots).max(0.0);
                (task.reward.max(0.0) + bonus) * (1.0 + 1e-9)
            })
            .collect()
    }

    /// UAV `m` in state `us` as a candidate for a task at `at`, or `None`
    /// if it cannot complete its share and fly home (Strategy 3's speed,
    /// C1, C3); its cost ranks it.
    #[inline(always)]
    fn candidate(&self, m: usize, us: &UavState, at: &At) -> Option<Cand> {
        let pb = self.problem;
        let sc = &pb.scenario;
        let p = &sc.params;
        let last_slot = p.slots - 1;
        let g2 = p.gamma2_per_j();
        let hover_j = pb.hover_slot_j;
        let ns = pb.n_speeds;
        let (s, e, need) = (at.s, at.e, at.need);
        let poi = at.poi;
        let u = &sc.uavs[m];
        // Cheap rejections first: busy past the window, or no energy
        // left for even one slot of hover.
        if !us.usable || (us.airborne && us.free > e) {
            return None;
        }
        if u.battery_j - us.energy < hover_j {
            return None;
        }
        let k = pb.uav_poi(m, poi);
        let to = pb.poi_stop[k];
        let li = pb.leg_index(us.stop, to)?;
        let hi = pb.leg_index(to, pb.end_stop[m])?;
        let hc = hi * ns + pb.leg_cheapest[hi] as usize;
        let home = pb.leg_levels[hc];
        let (home_slots, home_j, home_eco) = (home.slots, home.energy_j, home.eco);
        if home_slots == u32::MAX {
            return None;
        }
        // Strategy 3: speed by energy + lateness cost.
        let pre_base = us.free;
        let mut best: Option<(f64, usize, u32, u32)> = None;
        for j in 0..ns {
            let level = &pb.leg_levels[li * ns + j];
            let slots = level.slots;
            if slots == u32::MAX {
                continue;
            }
            let depart = match (self.config.depart, us.airborne) {
                (Depart::Planned, false) => us.free.max(s.saturating_sub(slots)),
                (Depart::Planned, true) => us.free,
                (Depart::OnActivation, _) => us.free.max(s),
            };
            let arrive = depart + slots;
            if arrive > e {
                continue;
            }
            let pre = if us.airborne { depart - pre_base } else { 0 };
            let wait = s.saturating_sub(arrive) + pre;
            let late = arrive.saturating_sub(s);
            let jv = g2 * (level.energy_j + hover_j * wait as f64) + p.omega * late as f64;
            if best.is_none_or(|b| jv < b.0) {
                best = Some((jv, j, depart, arrive));
            }
        }
        let (_, j, depart, arrive) = best?;
        let level = &pb.leg_levels[li * ns + j];
        let (leg_j, leg_eco) = (level.energy_j, level.eco);
        let first = arrive.max(s);
        let pre_wait = if us.airborne { depart - us.free } else { 0 };
        let wait = first - arrive + pre_wait;
        // Time: the flight home must land by the end of slot T−1.
        let latest = last_slot.checked_sub(home_slots)?;
        let end_c = e.min(latest);
        if end_c < first {
            return None;
        }
        let n_time = end_c - first + 1;
        // Energy: leg, waits, collection and the flight home (C1).
        let spare = u.battery_j - us.energy - leg_j - hover_j * wait as f64 - home_j;
        if spare < hover_j {
            return None;
        }
        // Integer casts instead of `floor`/`ceil`, which compile to
        // library calls on the baseline x86-64 target (5 % of a
        // decode); both quotients are positive here (spare ≥ one
        // hover slot, need > 0), where the casts round the same way.
        let n_energy = (spare / hover_j) as u32;
        let n_need = ceil_u32(need / u.data_rate_mbit);
        let n_max = n_time.min(n_energy).min(n_need.max(1));
        let cost = match self.config.rank {
            Rank::Cost => {
                let (old_home_j, old_home_eco) = if us.airborne {
                    (us.home_j, us.home_eco)
                } else {
                    (0.0, 0.0)
                };
                let pre_eco = pb.stop_eco[us.stop] * pre_wait as f64;
                g2 * (leg_j + hover_j * wait as f64 + home_j - old_home_j)
                    + p.gamma1
                        * (leg_eco + pb.eco_hover[k] * (first - arrive) as f64 + pre_eco + home_eco
                            - old_home_eco)
                    + p.omega * arrive.saturating_sub(s) as f64
            }
            Rank::Distance => (pb.stops[to].pos - pb.stops[us.stop].pos).norm(),
        };
        Some(Cand {
            uav: m,
            speed: j,
            pre_wait,
            depart,
            arrive,
            first,
            n_max,
            cost,
            rate: u.data_rate_mbit,
            last: 0,
            counted: 0,
            home_j,
            home_eco,
        })
    }

    fn run_order(
        &self,
        order: &[usize],
        hints: &[u8],
        begin: Begin,
        scratch: &mut Scratch,
        mut rec: Option<&mut Decoded>,
        mut ckpt: Option<&mut Checkpoints>,
    ) -> f64 {
        let pb = self.problem;
        let sc = &pb.scenario;
        let p = &sc.params;
        let n_uav = pb.n_uav();
        let hover_j = pb.hover_slot_j;

        let floor = self.start.map_or(p.t0, |s| s.floor.max(p.t0));
        let st = &mut scratch.st;
        st.clear();
        st.extend((0..n_uav).map(|m| {
            let fresh = UavState::fresh(pb, m, floor);
            match self.start.map(|s| s.uavs.get(m).copied().flatten()) {
                None => fresh,
                Some(None) => UavState {
                    usable: false,
                    ..fresh
                },
                Some(Some(u)) => {
                    let home = pb
                        .leg_index(u.stop, pb.end_stop[m])
                        .map(|hi| hi * pb.n_speeds + pb.leg_cheapest[hi] as usize);
                    let (home_j, home_eco) = match (u.airborne, home) {
                        (true, Some(hc)) => (pb.leg_levels[hc].energy_j, pb.leg_levels[hc].eco),
                        _ => (0.0, 0.0),
                    };
                    // A start without a way home takes no work (and is not
                    // flown home here: its route is the caller's).
                    let usable = home.is_some() || !u.airborne;
                    UavState {
                        stop: u.stop,
                        airborne: u.airborne && usable,
                        usable,
                        free: u.free.max(floor),
                        energy: u.energy,
                        eco: u.eco,
                        home_j,
                        home_eco,
                    }
                }
            }
        }));
        let mut reward = 0.0;
        let mut reward_not_ii = 0.0;
        scratch.collections.clear();
        let mut from = 0;
        scratch.rejoined = false;
        // Without snapshots to start from, from the first task (decided
        // once: a full decode into `ckpt` takes snapshots as it goes).
        let base = begin.base(ckpt.as_deref());
        let rejoin_after = base.map(|(_, _, last)| last);
        let begin = if base.is_some() { begin } else { Begin::First };
        let refresh = matches!(begin, Begin::Refresh { .. });
        if let Some((base, first, _)) = base {
            from = base.resume_at(first);
            let snap = &base.snaps[from / base.every];
            st.clear();
            st.extend_from_slice(&snap.st);
            reward = snap.reward;
            reward_not_ii = snap.reward_not_ii;
            scratch
                .collections
                .extend_from_slice(&base.collections[..snap.n_collections]);
        }
        let above = match begin {
            Begin::Resume(_, f) => f,
            _ => None,
        };
        // What the tasks from here on can add at most, and the eco penalty
        // so far (the decode only adds to it, and the flights home too).
        let mut still = above.map_or(0.0, |f| {
            order[from..]
                .iter()
                .map(|&t| f.reward_bounds[t])
                .sum::<f64>()
        });
        let mut eco_so_far: f64 = if above.is_some() {
            st.iter().map(|u| u.eco).sum()
        } else {
            0.0
        };
        let ground = self.ground();
        scratch.air.clear();
        scratch
            .air
            .extend((0..n_uav).filter(|&m| st[m].airborne && st[m].usable));
        if let Some(c) = ckpt.as_deref_mut()
            && !refresh
        {
            c.snaps.clear();
            c.assigned.clear();
            c.assigned.resize(pb.tasks.len(), false);
            c.open.clear();
            c.open.resize(pb.tasks.len(), false);
        }

        // Index loops: the per-UAV state, energies and tables are parallel
        // arrays indexed by the same UAV (and task) number.
        #[allow(clippy::needless_range_loop)]
        for oi in from..order.len() {
            if rejoin_after.is_some_and(|last| oi > last)
                && let Some((base, ..)) = begin.base(ckpt.as_deref())
                && oi % base.every == 0
                && base.rejoined(oi, st, reward, reward_not_ii, &scratch.collections)
            {
                // A refresh keeps the base's snapshots from here on, its
                // collections (their prefix is the same to the bit) and
                // its totals.
                scratch.collections.clone_from(&base.collections);
                scratch.reward_not_ii = base.reward_not_ii;
                scratch.eco = base.eco;
                scratch.positions = oi - from;
                scratch.rejoined = true;
                return base.fitness;
            }
            if let Some(c) = ckpt.as_deref_mut()
                && oi % c.every == 0
            {
                let n_collections = scratch.collections.len();
                match c.snaps.get_mut(oi / c.every) {
                    // A refresh overwrites the base's snapshot (read above
                    // for the last time).
                    Some(snap) => {
                        snap.st.clone_from(st);
                        snap.reward = reward;
                        snap.reward_not_ii = reward_not_ii;
                        snap.n_collections = n_collections;
                    }
                    None => c.snaps.push(Snap {
                        st: st.clone(),
                        reward,
                        reward_not_ii,
                        n_collections,
                    }),
                }
            }
            let ti = order[oi];
            if let Some(f) = above {
                let most = reward + still - eco_so_far;
                if most < f.at_least - 1e-9 * (1.0 + f.at_least.abs() + still) {
                    scratch.positions = oi - from;
                    return f64::NEG_INFINITY;
                }
                still -= f.reward_bounds[ti];
            }
            if let Some(c) = ckpt.as_deref_mut() {
                // Decided again below (a refresh starts from the base's).
                c.assigned[ti] = false;
                c.open[ti] = false;
            }
            let task = &pb.tasks[ti];
            let Target::Poi(poi) = task.target else {
                continue;
            };
            let (s, e) = (task.start.0, task.end.0);
            let need = self.start.map_or(task.data.0, |st| st.need[ti]);
            if need <= 0.0 || e < floor {
                continue;
            }
            if let Some(c) = ckpt.as_deref_mut() {
                c.open[ti] = true;
            }
            scratch.cands.clear();
            let at = At {
                poi: poi.idx(),
                s,
                e,
                need,
            };
            let lead_hint = match self.config.choice {
                Choice::First => 0,
                Choice::Hinted => usize::from(hints.get(ti).copied().unwrap_or(0)),
            };
            match ground {
                // Airborne UAVs are ranked from their state; of those still
                // on the ground (all alike: as at take-off) only the first
                // `keep` in rank order can join the group (the hinted
                // lead's rank and up to `max_collectors` members), and the
                // table has them sorted. Same candidates ranked first as
                // a scan of the fleet, so the same plan; `cands.len() ≥
                // keep` whenever one is left out, so the lead's clamp
                // below is unchanged too.
                Some(table) => {
                    scratch.ranked += scratch.air.len() as u64;
                    for &m in &scratch.air {
                        if let Some(c) = self.candidate(m, &st[m], &at) {
                            scratch.cands.push(c);
                        }
                    }
                    let keep = (lead_hint + 1).max(pb.max_collectors as usize);
                    let mut taken = 0;
                    for c in table.of(ti) {
                        if taken == keep {
                            break;
                        }
                        if !st[c.uav].airborne {
                            scratch.cands.push(*c);
                            taken += 1;
                        }
                    }
                }
                None => {
                    scratch.ranked += n_uav as u64;
                    for m in 0..n_uav {
                        if let Some(c) = self.candidate(m, &st[m], &at) {
                            scratch.cands.push(c);
                        }
                    }
                }
            }
            if scratch.cands.is_empty() {
                continue;
            }
            // Sequential selection: add UAVs in rank order (cost, then id)
            // until the group completes the task.
            scratch.group.clear();
            let mut done = false;
            let cands = &mut scratch.cands;
            // A hinted lead: rank the first `lead + 1`, then move the
            // lead's to the front (the others follow in rank order).
            let lead = lead_hint.min(cands.len() - 1);
            for ci in 0..=lead {
                select_min(cands, ci);
            }
            cands[..=lead].rotate_right(1);
            for ci in 0..cands.len() {
                if scratch.group.len() as u32 >= pb.max_collectors {
                    break;
                }
                if ci > lead {
                    select_min(cands, ci);
                }
                scratch.group.push(cands[ci]);
                if simulate(&mut scratch.group, &mut scratch.by_id, s, e, need) {
                    done = true;
                    break;
                }
            }
            if !done {
                continue;
            }
            if let Some(o) = rec.as_deref_mut() {
                o.assigned[ti] = true;
            }
            if let Some(c) = ckpt.as_deref_mut() {
                c.assigned[ti] = true;
            }
            let mut q_sum = 0.0;
            for c in scratch.group.iter().filter(|c| c.counted > 0) {
                let m = c.uav;
                let k = pb.uav_poi(m, poi.idx());
                let to = pb.poi_stop[k];
                let li = pb.leg_index(st[m].stop, to).expect("candidate leg exists") * pb.n_speeds
                    + c.speed;
                let hover_slots = (c.first - c.arrive) + c.counted;
                let level = &pb.leg_levels[li];
                st[m].energy += level.energy_j + hover_j * (hover_slots + c.pre_wait) as f64;
                let d_eco = level.eco
                    + pb.eco_hover[k] * hover_slots as f64
                    + pb.stop_eco[st[m].stop] * c.pre_wait as f64;
                st[m].eco += d_eco;
                eco_so_far += d_eco;
                st[m].home_j = c.home_j;
                st[m].home_eco = c.home_eco;
                q_sum += pb.quality[k] * c.counted as f64;
                if task.kind == TaskKind::TypeII {
                    scratch.collections.push(Collection {
                        poi: poi.0,
                        uav: m as u32,
                        first: c.first,
                        slots: c.counted,
                        rate: c.rate,
                        q: pb.quality[k],
                    });
                }
                if let Some(o) = rec.as_deref_mut() {
                    o.visits[m].push(Visit {
                        task: ti,
                        from_stop: st[m].stop,
                        to_stop: to,
                        speed: c.speed,
                        pre_wait: c.pre_wait,
                        depart: c.depart,
                        arrive: c.arrive,
                        first: c.first,
                        last: c.last,
                    });
                }
                if !st[m].airborne {
                    scratch.air.push(m);
                }
                st[m].stop = to;
                st[m].airborne = true;
                st[m].free = c.last + 1;
            }
            reward += task.reward + p.delta_r * q_sum;
            if task.kind != TaskKind::TypeII {
                reward_not_ii += task.reward + p.delta_r * q_sum;
            }
        }
        scratch.reward_not_ii = reward_not_ii;
        scratch.positions = order.len() - from;
        // Flights home: their cost was recorded at the last assignment.
        let mut eco = 0.0;
        #[allow(clippy::needless_range_loop)]
        for m in 0..n_uav {
            if st[m].airborne {
                st[m].energy += st[m].home_j;
                st[m].eco += st[m].home_eco;
            }
            eco += st[m].eco;
        }
        let fitness = reward - eco;
        scratch.eco = eco;
        if let Some(c) = ckpt {
            c.collections.clone_from(&scratch.collections);
            c.fitness = fitness;
            c.reward_not_ii = reward_not_ii;
            c.eco = eco;
        }
        if let Some(o) = rec {
            for (m, s) in st.iter().enumerate() {
                o.energy_j[m] = s.energy;
                if s.airborne {
                    let li = pb
                        .leg_index(s.stop, pb.end_stop[m])
                        .expect("home leg checked at assignment");
                    o.home[m] = Some((s.stop, pb.legs[li].cheapest, s.free));
                }
            }
            o.reward = reward;
            o.eco = eco;
            o.fitness = fitness;
        }
        fitness
    }
}

/// `x.ceil() as u32` for `x > 0` (saturating like the cast).
fn ceil_u32(x: f64) -> u32 {
    let t = x as u32;
    if f64::from(t) < x {
        t.saturating_add(1)
    } else {
        t
    }
}

/// Put the least of `cands[ci..]` by (cost, UAV id) at `ci`. Ranks are
/// found one at a time rather than by sorting every candidate: a group
/// rarely needs more than the first two or three, and the sort made a
/// decode grow as n log n in the fleet size.
fn select_min(cands: &mut [Cand], ci: usize) {
    let mut bi = ci;
    for cj in ci + 1..cands.len() {
        let (a, b) = (&cands[cj], &cands[bi]);
        if a.cost.total_cmp(&b.cost).then(a.uav.cmp(&b.uav)).is_lt() {
            bi = cj;
        }
    }
    cands.swap(ci, bi);
}

/// Simulate the group collecting slot by slot (UAVs present counted in id
/// order until the requirement is met, as the evaluator counts); fill each
/// member's counted slots. True if the task completes.
fn simulate(group: &mut [Cand], by_id: &mut Vec<usize>, s: u32, e: u32, need: f64) -> bool {
    by_id.clear();
    by_id.extend(0..group.len());
    by_id.sort_by_key(|&i| group[i].uav);
    for c in group.iter_mut() {
        c.counted = 0;
        c.last = 0;
    }
    let mut have = 0.0;
    for t in s..=e {
        for &i in by_id.iter() {
            let c = &mut group[i];
            if t >= c.first && t < c.first + c.n_max {
                if have >= need {
                    return true;
                }
                have += c.rate;
                c.counted += 1;
                c.last = t;
            }
        }
        if have >= need {
            return true;
        }
    }
    have >= need
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The casts round positive quotients as `floor`/`ceil` do, up to
        /// and past `u32::MAX` (where both saturate).
        #[test]
        fn casts_round_like_floor_and_ceil(x in 1e-9f64..1e11) {
            prop_assert_eq!(ceil_u32(x), x.ceil() as u32);
            prop_assert_eq!(x as u32, x.floor() as u32);
        }
    }

    #[test]
    fn casts_round_whole_numbers_and_infinity_like_floor_and_ceil() {
        for x in [1.0, 2.0, 3.0, 4294967295.0, 4294967296.0, f64::INFINITY] {
            assert_eq!(ceil_u32(x), x.ceil() as u32, "{x}");
            assert_eq!(x as u32, x.floor() as u32, "{x}");
        }
    }
}
