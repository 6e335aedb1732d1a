//! Re-planning a mission in flight (SPEC §7, closed loop): at a slot
//! boundary `b`, plan again what is not yet flown, on new Type-II windows,
//! from the fleet as it is.
//!
//! What is kept: every visit whose leg has started (`depart < b`), so a UAV
//! finishes the visit it is on; and the whole route of a UAV that carries
//! an accepted Type-III visit, or is flying home, or stands at an alert:
//! commitments are never traded for a better forecast. Everything else is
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
}

impl Kept {
    /// The visits of `routes` a re-plan at boundary `b` keeps (module docs).
    pub fn at(routes: &[Route], b: u32) -> Self {
        let keep = routes
            .iter()
            .map(|r| {
                let k = r.visits.iter().take_while(|v| v.depart < b).count();
                let committed = r.visits.iter().any(|v| matches!(v.task, TaskRef::Alert(_)));
                let homebound = k == r.visits.len() && r.home.is_some_and(|(_, d)| d < b);
                let at_alert = k > 0 && !matches!(r.visits[k - 1].place, Place::Stop(_));
                (!(committed || homebound || at_alert)).then_some(k)
            })
            .collect();
        Self { floor: b, keep }
    }

    /// Every kept visit, with its UAV.
    pub fn visits<'r>(
        &'r self,
        routes: &'r [Route],
    ) -> impl Iterator<Item = (usize, &'r RouteVisit)> {
        routes.iter().zip(&self.keep).flat_map(|(r, k)| {
            let n = k.unwrap_or(r.visits.len());
            r.visits[..n].iter().map(move |v| (r.uav, v))
        })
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
        if covering(&tasks, v).is_some() {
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
            start: Slot(v.window.0),
            end: Slot(v.window.1),
            data: Mbit(p.data_mbit),
            reward: p.reward,
            x: p.x,
            y: p.y,
            h_collect_min: sc.params.h_min.max(p.h_poi),
        });
    }
    (tasks, n_planned)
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
    for (r, k) in routes.iter().zip(kept.keep.iter_mut()) {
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
        let v = &r.visits[n - 1];
        let Place::Stop(stop) = v.place else {
            return Err(ReplanError::MissingLeg { uav: r.uav });
        };
        if pb.leg_index(stop, pb.end_stop[r.uav]).is_none() {
            *k = None;
            uavs.push(None);
            continue;
        }
        let cost = r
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
    let new = Route::from_decoded(pb, decoded);
    routes
        .iter()
        .zip(&kept.keep)
        .map(|(r, k)| {
            let n = k.unwrap_or(r.visits.len());
            let mut visits = Vec::with_capacity(n);
            for (i, v) in r.visits[..n].iter().enumerate() {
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
