//! The evaluator: scores a plan against the scenario's *true* windows and
//! alerts (SPEC §1, §4). Collection is credited by (target, slot) to the true
//! task containing that slot; within a slot, collecting UAVs are counted in
//! UAV-id order until the task has its `d_i` (later ones earn nothing and do
//! not count towards C2).

use crate::ids::{Slot, TaskId, UavId};
use crate::physics;
use crate::plan::{Plan, target_h_min, target_xy};
use crate::scenario::{Scenario, Target, Task, TaskKind};
use crate::timeline::{self, SlotStats};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What happened to one task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TaskOutcome {
    pub task: TaskId,
    pub kind: TaskKind,
    pub target: Target,
    pub start: Slot,
    pub end: Slot,
    pub required_mbit: f64,
    /// Data credited, capped at the requirement.
    pub collected_mbit: f64,
    pub completed: bool,
    /// Slot in which the requirement was reached.
    pub completion_slot: Option<Slot>,
    /// Counted collecting UAV-slots.
    pub uav_slots: u32,
    /// Σ q over counted UAV-slots.
    pub quality_sum: f64,
    /// Completion reward paid (RoTC), 0 if not completed.
    pub rotc: f64,
    /// Quality reward paid (RoDQ), 0 if not completed.
    pub rodq: f64,
    /// UAVs with at least one counted slot.
    pub contributors: Vec<UavId>,
}

impl TaskOutcome {
    pub fn reward(&self) -> f64 {
        self.rotc + self.rodq
    }
}

/// Counted collectors of one task in one slot (for C2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SlotCount {
    pub task: TaskId,
    pub slot: Slot,
    pub uavs: Vec<UavId>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UavSummary {
    pub uav: UavId,
    pub energy_j: f64,
    pub eco_penalty: f64,
    pub airborne_slots: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// OffF2: Type-I/II rewards minus the plan's eco penalty.
    pub off_f2: f64,
    /// OffTCR: completed / all Type-I/II tasks (null when there are none).
    pub off_tcr: Option<f64>,
    /// F3TSR: completed / all Type-III tasks appearing at t0 (null if none).
    pub f3tsr: Option<f64>,
    /// `R+`: all completion and quality rewards.
    pub r_plus: f64,
    /// `R−`: eco penalty over every airborne UAV-slot.
    pub r_minus: f64,
    /// `R_net = R+ − R−`.
    pub r_net: f64,
    pub reward_type_i_ii: f64,
    pub reward_type_iii: f64,
    pub tasks_type_i_ii: usize,
    pub completed_type_i_ii: usize,
    pub tasks_type_iii: usize,
    pub completed_type_iii: usize,
    pub energy_j: f64,
    pub tasks: Vec<TaskOutcome>,
    pub uavs: Vec<UavSummary>,
    #[serde(skip)]
    pub slot_counts: Vec<SlotCount>,
}

/// All tasks of a scenario: offline tasks on the true windows, then one per
/// alert.
pub fn true_tasks(sc: &Scenario) -> Vec<Task> {
    let mut tasks = sc.offline_tasks();
    for a in &sc.alerts {
        let id = TaskId(tasks.len() as u32);
        tasks.push(sc.alert_task(a, id));
    }
    tasks
}

/// One credited collecting UAV-slot.
struct Credit {
    uav: UavId,
    rate: f64,
    q: f64,
}

/// Score `plan` on `sc`. The plan must have passed `Plan::check`.
pub fn evaluate(sc: &Scenario, plan: &Plan) -> Evaluation {
    let p = &sc.params;
    let tasks = true_tasks(sc);
    // Index of the true task for (target, slot).
    let mut by_target: BTreeMap<TargetKey, Vec<usize>> = BTreeMap::new();
    for (i, t) in tasks.iter().enumerate() {
        by_target
            .entry(TargetKey::from(t.target))
            .or_default()
            .push(i);
    }
    let find_task = |target: Target, slot: u32| -> Option<usize> {
        by_target
            .get(&TargetKey::from(target))?
            .iter()
            .copied()
            .find(|&i| tasks[i].contains(slot))
    };

    let mut credits: BTreeMap<(usize, u32), Vec<Credit>> = BTreeMap::new();
    let mut uavs = Vec::new();
    let mut r_minus = 0.0;
    let mut energy_total = 0.0;
    for up in &plan.uavs {
        let u = &sc.uavs[up.uav.idx()];
        let stats: Vec<SlotStats> = timeline::slot_stats(p, &up.segments);
        let mut eco = 0.0;
        let mut airborne = 0.0;
        for (k, st) in stats.iter().enumerate() {
            eco += st.eco_penalty(p);
            airborne += st.airborne_s / p.dt_s;
            if let Some(c) = st.whole_collect(p)
                && let (Some([tx, ty]), Some(h_min)) =
                    (target_xy(sc, c.target), target_h_min(sc, c.target))
            {
                // Collecting for a target the scenario does not have earns
                // nothing (the validator flags it).
                let at_target = (c.x - tx).hypot(c.y - ty) <= p.collect_tolerance_m + 1e-9;
                let legal = c.h_low >= h_min - 1e-6 && c.h_high <= p.h_max + 1e-6;
                if at_target
                    && legal
                    && let Some(ti) = find_task(c.target, k as u32)
                {
                    credits.entry((ti, k as u32)).or_default().push(Credit {
                        uav: up.uav,
                        rate: u.data_rate_mbit,
                        q: physics::quality(p, u.rho, c.h_low),
                    });
                }
            }
        }
        let energy = timeline::total_energy(p, &up.segments);
        energy_total += energy;
        r_minus += eco;
        uavs.push(UavSummary {
            uav: up.uav,
            energy_j: energy,
            eco_penalty: eco,
            airborne_slots: airborne,
        });
    }

    let mut outcomes: Vec<TaskOutcome> = tasks
        .iter()
        .map(|t| TaskOutcome {
            task: t.id,
            kind: t.kind,
            target: t.target,
            start: t.start,
            end: t.end,
            required_mbit: t.data.0,
            collected_mbit: 0.0,
            completed: false,
            completion_slot: None,
            uav_slots: 0,
            quality_sum: 0.0,
            rotc: 0.0,
            rodq: 0.0,
            contributors: Vec::new(),
        })
        .collect();
    let mut raw = vec![0.0f64; tasks.len()];
    let mut slot_counts = Vec::new();
    // BTreeMap order: by task, then slot — so counting follows time.
    for ((ti, slot), mut list) in credits {
        list.sort_by_key(|c| c.uav);
        let o = &mut outcomes[ti];
        let mut counted = Vec::new();
        for c in list {
            if raw[ti] >= o.required_mbit {
                break;
            }
            raw[ti] += c.rate;
            o.uav_slots += 1;
            o.quality_sum += c.q;
            counted.push(c.uav);
            if !o.contributors.contains(&c.uav) {
                o.contributors.push(c.uav);
            }
            if raw[ti] >= o.required_mbit && o.completion_slot.is_none() {
                o.completion_slot = Some(Slot(slot));
            }
        }
        if !counted.is_empty() {
            slot_counts.push(SlotCount {
                task: o.task,
                slot: Slot(slot),
                uavs: counted,
            });
        }
    }
    let mut r_i_ii = 0.0;
    let mut r_iii = 0.0;
    let (mut n12, mut c12, mut n3, mut c3) = (0, 0, 0, 0);
    let (mut n3_t0, mut c3_t0) = (0usize, 0usize);
    for (o, t) in outcomes.iter_mut().zip(&tasks) {
        o.collected_mbit = raw[o.task.idx()].min(o.required_mbit);
        o.completed = raw[o.task.idx()] >= o.required_mbit;
        o.contributors.sort();
        if o.completed {
            o.rotc = t.reward;
            o.rodq = p.delta_r * o.quality_sum;
        }
        match t.kind {
            TaskKind::TypeI | TaskKind::TypeII => {
                n12 += 1;
                c12 += o.completed as usize;
                r_i_ii += o.reward();
            }
            TaskKind::TypeIII => {
                n3 += 1;
                c3 += o.completed as usize;
                r_iii += o.reward();
                if t.start.0 == p.t0 {
                    n3_t0 += 1;
                    c3_t0 += o.completed as usize;
                }
            }
        }
    }
    let r_plus = r_i_ii + r_iii;
    Evaluation {
        off_f2: r_i_ii - r_minus,
        off_tcr: (n12 > 0).then(|| c12 as f64 / n12 as f64),
        f3tsr: (n3_t0 > 0).then(|| c3_t0 as f64 / n3_t0 as f64),
        r_plus,
        r_minus,
        r_net: r_plus - r_minus,
        reward_type_i_ii: r_i_ii,
        reward_type_iii: r_iii,
        tasks_type_i_ii: n12,
        completed_type_i_ii: c12,
        tasks_type_iii: n3,
        completed_type_iii: c3,
        energy_j: energy_total,
        tasks: outcomes,
        uavs,
        slot_counts,
    }
}

/// Orderable key for a target.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum TargetKey {
    Poi(u32),
    Alert(u32),
}

impl From<Target> for TargetKey {
    fn from(t: Target) -> Self {
        match t {
            Target::Poi(p) => TargetKey::Poi(p.0),
            Target::Alert(a) => TargetKey::Alert(a.0),
        }
    }
}
