//! Re-planning a mission in flight (SPEC §7, closed loop): at a slot
//! boundary `b`, plan again what is not yet flown, on new Type-II windows,
//! from the fleet as it is.
//!
//! What is kept: every visit whose leg has started (`depart < b`), with the
//! visit a UAV is on cut at `b` (it flies on to its place, and what it
//! collects from `b` on is for the re-plan to decide, so a collection a new
//! forecast no longer supports stops); and the whole route of a UAV that
//! carries an accepted Type-III visit still to fly, or is flying home, or
//! stands at an alert: commitments are never traded for a better forecast. Everything else is
//! decoded anew from the state the kept visits leave (place, free slot,
//! energy used), with the data the kept visits collect subtracted from the
//! tasks they serve. The merged routes fly exactly the current segments up
//! to `b`, so adopting them rewrites nothing in the past.

use crate::decoder::{Collection, Decoded, Start, UavStart};
use crate::problem::{Problem, ProblemError};
use crate::route::{LegSource, Place, Route, RouteVisit, TaskRef};
use fortune_model::ids::{Mbit, Slot, TaskId};
use fortune_model::{PoiKind, Scenario, Target, Task, TaskKind};

/// What a re-plan at one boundary keeps of the current routes.
#[derive(Clone, Debug, PartialEq)]
pub struct Kept {
    pub floor: u32,
    /// Per UAV: the number of leading visits kept, or `None` when the whole
    /// route is kept.
    pub keep: Vec<Option<usize>>,
    /// Per UAV: the last kept visit cut at the floor, when it collects (or
    /// would) at or after it: no collecting slot from the floor on.
    cut: Vec<Option<RouteVisit>>,
}

impl Kept {
    /// The visits of `routes` a re-plan at boundary `b` keeps (module docs).
    pub fn at(routes: &[Route], b: u32) -> Self {
        let keep = routes
            .iter()
            .map(|r| {
                let k = r.visits.iter().take_while(|v| v.depart < b).count();
                // Alert visits already flown are part of the kept prefix.
                let committed = r.visits[k..]
                    .iter()
                    .any(|v| matches!(v.task, TaskRef::Alert(_)));
                let homebound = k == r.visits.len() && r.home.is_some_and(|(_, d)| d < b);
                let at_alert = k > 0 && !matches!(r.visits[k - 1].place, Place::Stop(_));
                (!(committed || homebound || at_alert)).then_some(k)
            })
            .collect::<Vec<_>>();
        let cut = routes
            .iter()
            .zip(&keep)
            .map(|(r, k)| {
                let v = r.visits[..(*k)?].last()?;
                (v.last >= b).then(|| {
                    // Collecting slots first..=last become first..b−1; a
                    // visit not collecting yet keeps none (last = first − 1),
                    // its UAV free where it arrives.
                    let first = v.first.min(v.arrive.max(b));
                    RouteVisit {
                        first,
                        last: b.max(first) - 1,
                        ..*v
                    }
                })
            })
            .collect();
        Self {
            floor: b,
            keep,
            cut,
        }
    }

    /// Keep every route whole (a re-plan that changes nothing).
    pub fn whole(routes: &[Route], b: u32) -> Self {
        Self {
            floor: b,
            keep: vec![None; routes.len()],
            cut: vec![None; routes.len()],
        }
    }

    /// The kept visits of `r` (its UAV's), cut as [`Kept::at`] says.
    pub fn prefix(&self, r: &Route) -> Vec<RouteVisit> {
        let Some(n) = self.keep[r.uav] else {
            return r.visits.clone();
        };
        let mut v = r.visits[..n].to_vec();
        if let (Some(c), Some(last)) = (self.cut[r.uav], v.last_mut()) {
            *last = c;
        }
        v
    }

    /// Every kept visit, with its UAV.
    pub fn visits(&self, routes: &[Route]) -> Vec<(usize, RouteVisit)> {
        routes
            .iter()
            .flat_map(|r| self.prefix(r).into_iter().map(move |v| (r.uav, v)))
            .collect()
    }
}

/// The tasks of a re-plan: `planned` (the offline tasks on the new windows)
/// and, after them, one task per kept offline visit that no planned task
/// covers (its window as planned), so that every kept visit still names a
/// task of the new problem. Kept tasks are never offered to the decoder
/// again: [`start`] gives them no data left to collect. Returns the tasks
/// and how many of them are planned ones.
pub fn tasks_for(
    sc: &Scenario,
    planned: Vec<Task>,
    routes: &[Route],
    kept: &Kept,
) -> (Vec<Task>, usize) {
    let n_planned = planned.len();
    let mut tasks = planned;
    for (_, v) in kept.visits(routes) {
        let TaskRef::Offline(_) = v.task else {
            continue;
        };
        if covering(&tasks, &v).is_some() {
            continue;
        }
        let Target::Poi(poi) = v.target else { continue };
        let Some(p) = sc.pois.get(poi.idx()) else {
            continue;
        };
        tasks.push(Task {
            id: TaskId(tasks.len() as u32),
            kind: match p.kind {
                PoiKind::TypeI => TaskKind::TypeI,
                PoiKind::TypeII => TaskKind::TypeII,
            },
            target: v.target,
            // A visit cut before collecting may sit past its window.
            start: Slot(v.window.0.min(v.first)),
            end: Slot(v.window.1.max(v.first)),
            data: Mbit(p.data_mbit),
            reward: p.reward,
            x: p.x,
            y: p.y,
            h_collect_min: sc.params.h_min.max(p.h_poi),
        });
    }
    (tasks, n_planned)
}

/// A warm start for a re-plan on `tasks` (the first `n_planned` of them the
/// planned ones, as [`tasks_for`] returns them): the priority vector of the
/// order in which the current routes would fly the planned tasks after
/// what `kept` keeps (by first collecting slot, then UAV), the other tasks
/// after them by window start. The decoder then starts from about the
/// current plan instead of from nothing.
pub fn warm_priority(tasks: &[Task], n_planned: usize, routes: &[Route], kept: &Kept) -> Vec<f64> {
    let planned = &tasks[..n_planned.min(tasks.len())];
    let mut flown: Vec<(u32, usize, usize)> = Vec::new();
    for r in routes {
        let Some(k) = kept.keep.get(r.uav).copied().flatten() else {
            continue;
        };
        for v in &r.visits[k.min(r.visits.len())..] {
            if let (TaskRef::Offline(_), Some(t)) = (v.task, covering(planned, v)) {
                flown.push((v.first, r.uav, t));
            }
        }
    }
    flown.sort_unstable();
    let mut seen = vec![false; tasks.len()];
    let mut order = Vec::with_capacity(tasks.len());
    for (_, _, t) in flown {
        if !std::mem::replace(&mut seen[t], true) {
            order.push(t);
        }
    }
    let mut rest: Vec<usize> = (0..tasks.len()).filter(|&t| !seen[t]).collect();
    rest.sort_by_key(|&t| (tasks[t].start.0, t));
    order.extend(rest);
    crate::search::priority_of(&order, &[])
}

/// The task a kept visit collects for: same target, window containing its
/// first collecting slot.
fn covering(tasks: &[Task], v: &RouteVisit) -> Option<usize> {
    tasks
        .iter()
        .position(|t| t.target == v.target && t.contains(v.first))
}

/// Why a re-plan could not start.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ReplanError {
    #[error(transparent)]
    Problem(#[from] ProblemError),
    #[error("UAV {uav}: a kept visit has no leg in the problem (was it built for re-planning?)")]
    MissingLeg { uav: usize },
    #[error("UAV {uav}: kept visit {visit} collects for no task of the re-plan")]
    Uncovered { uav: usize, visit: usize },
}

/// The decoder's start at `kept.floor` on `pb` (whose first `planned`
/// tasks are the planned ones of [`tasks_for`]), and the Type-II
/// collections of the kept visits (which the expected fitness credits
/// along with the new ones). A UAV that could not fly home from where its
/// kept visits leave it keeps its whole route (`kept` is updated).
pub fn start(
    pb: &Problem,
    legs: &dyn LegSource,
    routes: &[Route],
    kept: &mut Kept,
    planned: usize,
) -> Result<(Start, Vec<Collection>), ReplanError> {
    let b = kept.floor;
    let hover = pb.hover_slot_j;
    let mut uavs = Vec::with_capacity(routes.len());
    let prefixes: Vec<Vec<RouteVisit>> = routes.iter().map(|r| kept.prefix(r)).collect();
    for ((r, k), prefix) in routes.iter().zip(kept.keep.iter_mut()).zip(prefixes) {
        let Some(n) = *k else {
            uavs.push(None);
            continue;
        };
        if n == 0 {
            uavs.push(Some(UavStart {
                stop: pb.start_stop[r.uav],
                airborne: false,
                free: b,
                energy: 0.0,
                eco: 0.0,
            }));
            continue;
        }
        let v = prefix[n - 1];
        let Place::Stop(stop) = v.place else {
            return Err(ReplanError::MissingLeg { uav: r.uav });
        };
        if pb.leg_index(stop, pb.end_stop[r.uav]).is_none() {
            *k = None;
            kept.cut[r.uav] = None;
            uavs.push(None);
            continue;
        }
        let cost = Route {
            uav: r.uav,
            visits: prefix,
            home: None,
        }
        .prefix_cost(legs, n)
        .ok_or(ReplanError::MissingLeg { uav: r.uav })?;
        let free = (v.last + 1).max(b);
        let wait = (free - (v.last + 1)) as f64;
        uavs.push(Some(UavStart {
            stop,
            airborne: true,
            free,
            energy: cost.energy_j + hover * wait,
            eco: cost.eco + pb.stop_eco[stop] * wait,
        }));
    }
    // Tasks over before `b`, and those added for kept visits, are not
    // offered again.
    let mut need: Vec<f64> = (pb.tasks.iter().enumerate())
        .map(|(i, t)| {
            if t.end.0 < b || i >= planned {
                0.0
            } else {
                t.data.0
            }
        })
        .collect();
    let mut fixed = Vec::new();
    for (m, v) in kept.visits(routes) {
        let TaskRef::Offline(_) = v.task else {
            continue;
        };
        let Target::Poi(poi) = v.target else { continue };
        let rate = pb.scenario.uavs[m].data_rate_mbit;
        for t in v.first..=v.last {
            if let Some(i) = pb
                .tasks
                .iter()
                .position(|task| task.target == v.target && task.contains(t))
            {
                need[i] -= rate;
            }
        }
        if pb.scenario.pois[poi.idx()].kind == PoiKind::TypeII {
            fixed.push(Collection {
                poi: poi.0,
                uav: m as u32,
                first: v.first,
                slots: v.slots(),
                rate,
                q: pb.quality[pb.uav_poi(m, poi.idx())],
            });
        }
    }
    Ok((
        Start {
            floor: b,
            uavs,
            need,
        },
        fixed,
    ))
}

/// The merged routes: each kept prefix (its visits re-pointed at the new
/// problem's tasks), then what `decoded` adds from the start on. Whole
/// kept routes are returned with their task references re-pointed only.
pub fn merge(
    pb: &Problem,
    routes: &[Route],
    kept: &Kept,
    decoded: &Decoded,
) -> Result<Vec<Route>, ReplanError> {
    let new = if kept.keep.iter().any(Option::is_some) {
        Route::from_decoded(pb, decoded)
    } else {
        Vec::new()
    };
    routes
        .iter()
        .zip(&kept.keep)
        .map(|(r, k)| {
            let prefix = kept.prefix(r);
            let mut visits = Vec::with_capacity(prefix.len());
            for (i, v) in prefix.iter().enumerate() {
                let task = match v.task {
                    TaskRef::Offline(_) => {
                        TaskRef::Offline(covering(&pb.tasks, v).ok_or(ReplanError::Uncovered {
                            uav: r.uav,
                            visit: i,
                        })?)
                    }
                    other => other,
                };
                visits.push(RouteVisit { task, ..*v });
            }
            let home = match k {
                None => r.home,
                Some(_) => {
                    visits.extend(new[r.uav].visits.iter().copied());
                    new[r.uav].home
                }
            };
            Ok(Route {
                uav: r.uav,
                visits,
                home,
            })
        })
        .collect()
}

/// The current routes, their visits re-pointed at `pb`'s tasks (whose set
/// came from [`tasks_for`] with [`Kept::whole`]).
pub fn merge_whole(pb: &Problem, routes: &[Route]) -> Result<Vec<Route>, ReplanError> {
    merge(pb, routes, &Kept::whole(routes, 0), &Decoded::default())
}

/// The value of `routes` on the windows of `planned` (or, given, the
/// expected value over `realisations`), as the decoder scores a plan:
/// completion and quality rewards of the Type-I and Type-II tasks the
/// routes' collections complete (UAVs in id order within a slot, as the
/// evaluator counts) minus the eco penalty of the routes `kept` re-plans.
/// Routes kept whole are the same in any plan a re-plan compares, so only
/// their collections count. A re-plan is adopted only if its merged routes
/// are worth more than the current ones: a short re-plan budget must not
/// throw away a better plan found with a long one.
pub fn value(
    pb: &Problem,
    legs: &dyn LegSource,
    routes: &[Route],
    kept: &Kept,
    realisations: &crate::Realisations,
) -> Option<f64> {
    let p = pb.params();
    let mut collections = Vec::new();
    let mut type_i: Vec<Vec<(u32, u32, f64, f64)>> = vec![Vec::new(); pb.scenario.pois.len()];
    let mut eco = 0.0;
    for (r, k) in routes.iter().zip(&kept.keep) {
        if k.is_some() {
            eco += r.cost(legs)?.eco;
        }
        for v in &r.visits {
            let (TaskRef::Offline(_), Target::Poi(poi)) = (v.task, v.target) else {
                continue;
            };
            let rate = pb.scenario.uavs[r.uav].data_rate_mbit;
            let q = pb.quality[pb.uav_poi(r.uav, poi.idx())];
            match pb.scenario.pois[poi.idx()].kind {
                PoiKind::TypeII => collections.push(Collection {
                    poi: poi.0,
                    uav: r.uav as u32,
                    first: v.first,
                    slots: v.slots(),
                    rate,
                    q,
                }),
                PoiKind::TypeI => {
                    type_i[poi.idx()].extend((v.first..=v.last).map(|t| (t, r.uav as u32, rate, q)))
                }
            }
        }
    }
    let mut reward = 0.0;
    for (i, slots) in type_i.iter_mut().enumerate() {
        if slots.is_empty() {
            continue;
        }
        slots.sort_by_key(|&(t, u, _, _)| (t, u));
        let need = pb.scenario.pois[i].data_mbit;
        let (mut have, mut q) = (0.0, 0.0);
        for &(_, _, rate, qq) in slots.iter() {
            if have >= need {
                break;
            }
            have += rate;
            q += qq;
        }
        if have >= need {
            reward += pb.scenario.pois[i].reward + p.delta_r * q;
        }
    }
    let mut buf = Vec::new();
    reward += realisations.mean_credit(&collections, &[], &mut buf);
    Some(reward - eco)
}

/// The Type-II windows of a task set, per PoI (for scoring on them).
pub fn windows_of(tasks: &[Task]) -> Vec<crate::PoiWindows> {
    let mut out: Vec<crate::PoiWindows> = Vec::new();
    for t in tasks.iter().filter(|t| t.kind == TaskKind::TypeII) {
        let Target::Poi(poi) = t.target else { continue };
        match out.iter_mut().find(|(id, _)| *id == poi) {
            Some((_, ws)) => ws.push([t.start.0, t.end.0]),
            None => out.push((poi, vec![[t.start.0, t.end.0]])),
        }
    }
    out
}
