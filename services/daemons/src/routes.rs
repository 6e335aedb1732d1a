//! Routes and offline methods on the wire. Here rather than in the wire
//! crate because they are the planner's types: only the services that plan,
//! decide or fly link them, the clients never do.

use fortune_interfaces::{RouteStepMsg, method, place, step, target};
use fortune_model::{AlertId, PoiId, Scenario, Target};
use fortune_plan::Method;
use fortune_plan::problem::Problem;
use fortune_plan::route::{Place, Route, RouteVisit, TaskRef};
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum RouteWireError {
    #[error("route step {index}: UAV {uav} is not in the scenario ({n} UAVs)")]
    Uav { index: usize, uav: u32, n: usize },
    #[error("route step {index}: steps of UAV {uav} are not contiguous or follow its flight home")]
    Order { index: usize, uav: u32 },
    #[error("route step {index}: unknown {what} code {code}")]
    Code {
        index: usize,
        what: &'static str,
        code: u32,
    },
    #[error("route step {index}: {what} {value} out of range (< {n})")]
    Range {
        index: usize,
        what: &'static str,
        value: u32,
        n: usize,
    },
    #[error("route step {index}: times out of order or past the horizon")]
    Times { index: usize },
    #[error("route step {index}: target does not match its task")]
    Target { index: usize },
    #[error("UAV {uav}: visits but no flight home")]
    NoHome { uav: usize },
}

/// A closed-loop re-plan from the wire ([`fortune_interfaces::ReplanHeader`]
/// and its JSON), checked: this schema and scenario, a well-formed
/// payload that says what its header says, one route and one path per
/// UAV, and routes that re-encode into valid route steps — against the
/// re-plan's own task set over `base`'s legs when the receiver has the
/// problem. Anything else is refused with the reason, never trusted.
pub fn replan_from_msg(
    sc: &Scenario,
    scenario_hash: u64,
    base: Option<&Problem>,
    h: &fortune_interfaces::ReplanHeader,
    bytes: &[u8],
) -> Result<fortune_fleet::Replanned, String> {
    if !h.header.schema_ok() {
        return Err(format!(
            "schema {} (expected {})",
            h.header.schema,
            fortune_interfaces::SCHEMA_VERSION
        ));
    }
    if h.scenario_hash != scenario_hash {
        return Err("made for another scenario file".into());
    }
    if h.len != bytes.len() as u64 {
        return Err(format!("header says {} bytes, {} came", h.len, bytes.len()));
    }
    let r: fortune_fleet::Replanned =
        serde_json::from_slice(bytes).map_err(|e| format!("malformed re-plan: {e}"))?;
    if (r.slot, r.revision) != (h.slot, h.revision) {
        return Err(format!(
            "payload is revision {} for boundary {}, header says {} for {}",
            r.revision, r.slot, h.revision, h.slot
        ));
    }
    let n = sc.uavs.len();
    if r.routes.len() != n || r.segments.len() != n {
        return Err(format!(
            "{} routes and {} paths for {n} UAVs",
            r.routes.len(),
            r.segments.len()
        ));
    }
    if let Some(b) = base {
        b.with_tasks(r.tasks.clone())
            .map_err(|e| format!("its tasks do not fit the problem: {e}"))?;
    }
    // Not the route-step check of a plan: a re-plan keeps the visit under
    // way at its boundary cut there, which may have no collecting slot yet.
    let slots = sc.params.slots;
    for (m, route) in r.routes.iter().enumerate() {
        if route.uav != m {
            return Err(format!("route {m} is UAV {}'s", route.uav));
        }
        for (i, v) in route.visits.iter().enumerate() {
            // What a receiver indexes with: task, stop and speed level in
            // range, and slots inside the horizon. The segments are checked
            // against what was flown when the re-plan is adopted.
            let fits = match v.task {
                TaskRef::Offline(t) => t < r.tasks.len(),
                TaskRef::Alert(_) => true,
            } && match v.place {
                Place::Stop(st) => base.is_none_or(|b| st < b.stops.len()),
                Place::Alert { .. } => true,
            } && v.speed < sc.params.speeds.len()
                && v.last < slots
                && v.arrive < slots;
            if !fits {
                return Err(format!(
                    "UAV {m} visit {i} does not fit its tasks or the horizon"
                ));
            }
        }
        if route
            .home
            .is_some_and(|(speed, depart)| speed >= sc.params.speeds.len() || depart >= slots)
        {
            return Err(format!(
                "UAV {m}: flight home past the horizon or at an unknown speed"
            ));
        }
    }
    Ok(r)
}

/// The wire code of an offline method.
pub fn method_code(m: Method) -> u32 {
    match m {
        Method::Fortune => method::FORTUNE,
        Method::Es2a => method::ES2A,
        Method::Ssa => method::SSA,
        Method::Ga => method::GA,
        Method::Pso => method::PSO,
        Method::Disg => method::DISG,
        Method::Pureon => method::PUREON,
    }
}

/// The offline method of a wire code, if it names one.
pub fn code_method(code: u32) -> Option<Method> {
    Method::ALL.into_iter().find(|&m| method_code(m) == code)
}

fn target_to_wire(t: Target) -> (u32, u32) {
    match t {
        Target::Poi(p) => (target::POI, p.0),
        Target::Alert(a) => (target::ALERT, a.0),
    }
}

/// Every UAV's route as steps, in UAV order.
pub fn routes_to_msgs(routes: &[Route]) -> Vec<RouteStepMsg> {
    let mut out = Vec::new();
    for r in routes {
        let uav = r.uav as u32;
        for v in &r.visits {
            let (place_kind, place) = match v.place {
                Place::Stop(s) => (place::STOP, s as u32),
                Place::Alert { alert, .. } => (place::ALERT, alert),
            };
            let (task_kind, task) = match v.task {
                TaskRef::Offline(t) => (place::STOP, t as u32),
                TaskRef::Alert(a) => (place::ALERT, a.0),
            };
            let (target_kind, target_id) = target_to_wire(v.target);
            out.push(RouteStepMsg {
                uav,
                kind: step::VISIT,
                place_kind,
                place,
                task_kind,
                task,
                target_kind,
                target_id,
                window_start: v.window.0,
                window_end: v.window.1,
                speed: v.speed as u32,
                depart: v.depart,
                arrive: v.arrive,
                first: v.first,
                last: v.last,
                reserved: 0,
            });
        }
        if let Some((speed, depart)) = r.home {
            out.push(RouteStepMsg {
                uav,
                kind: step::HOME,
                speed: speed as u32,
                depart,
                ..Default::default()
            });
        }
    }
    out
}

/// Routes from steps, checked against the scenario (UAVs, speed levels,
/// horizon, times in order) and, where the receiver has it, the problem
/// they were planned on (stop and task indices, targets matching their
/// tasks). UAVs without steps get an empty route.
pub fn msgs_to_routes(
    sc: &Scenario,
    pb: Option<&Problem>,
    msgs: &[RouteStepMsg],
) -> Result<Vec<Route>, RouteWireError> {
    let n = sc.uavs.len();
    let mut routes: Vec<Route> = (0..n)
        .map(|uav| Route {
            uav,
            visits: Vec::new(),
            home: None,
        })
        .collect();
    let mut seen = vec![false; n];
    let mut last_uav: Option<u32> = None;
    let range = |index, what, value: u32, n: usize| {
        if (value as usize) < n {
            Ok(value as usize)
        } else {
            Err(RouteWireError::Range {
                index,
                what,
                value,
                n,
            })
        }
    };
    let slots = sc.params.slots;
    for (i, m) in msgs.iter().enumerate() {
        let uav = range(i, "UAV", m.uav, n).map_err(|_| RouteWireError::Uav {
            index: i,
            uav: m.uav,
            n,
        })?;
        if last_uav != Some(m.uav) {
            if seen[uav] {
                return Err(RouteWireError::Order {
                    index: i,
                    uav: m.uav,
                });
            }
            seen[uav] = true;
            last_uav = Some(m.uav);
        }
        let r = &mut routes[uav];
        if r.home.is_some() {
            return Err(RouteWireError::Order {
                index: i,
                uav: m.uav,
            });
        }
        let speed = range(i, "speed level", m.speed, sc.params.speeds.len())?;
        match m.kind {
            step::HOME => {
                if m.depart >= slots {
                    return Err(RouteWireError::Times { index: i });
                }
                r.home = Some((speed, m.depart));
            }
            step::VISIT => {
                let place = match m.place_kind {
                    place::STOP => Place::Stop(match pb {
                        Some(pb) => range(i, "stop", m.place, pb.stops.len())?,
                        None => m.place as usize,
                    }),
                    place::ALERT => Place::Alert {
                        alert: m.place,
                        uav: m.uav,
                    },
                    code => {
                        return Err(RouteWireError::Code {
                            index: i,
                            what: "place kind",
                            code,
                        });
                    }
                };
                let task = match m.task_kind {
                    place::STOP => TaskRef::Offline(match pb {
                        Some(pb) => range(i, "task", m.task, pb.tasks.len())?,
                        None => m.task as usize,
                    }),
                    place::ALERT => TaskRef::Alert(AlertId(m.task)),
                    code => {
                        return Err(RouteWireError::Code {
                            index: i,
                            what: "task kind",
                            code,
                        });
                    }
                };
                let target = match m.target_kind {
                    target::POI => Target::Poi(PoiId(m.target_id)),
                    target::ALERT => Target::Alert(AlertId(m.target_id)),
                    code => {
                        return Err(RouteWireError::Code {
                            index: i,
                            what: "target kind",
                            code,
                        });
                    }
                };
                let matches = match (task, target) {
                    (TaskRef::Offline(t), tg) => pb.is_none_or(|pb| pb.tasks[t].target == tg),
                    (TaskRef::Alert(a), Target::Alert(b)) => a == b,
                    _ => false,
                };
                if !matches {
                    return Err(RouteWireError::Target { index: i });
                }
                // `first == last + 1`: a visit cut at a re-plan's boundary
                // before it collected anything (an empty collection).
                let ordered = m.depart <= m.arrive
                    && m.arrive <= m.first
                    && m.first <= m.last.saturating_add(1)
                    && m.last < slots
                    && m.window_start <= m.window_end;
                if !ordered {
                    return Err(RouteWireError::Times { index: i });
                }
                r.visits.push(RouteVisit {
                    place,
                    target,
                    task,
                    window: (m.window_start, m.window_end),
                    speed,
                    depart: m.depart,
                    arrive: m.arrive,
                    first: m.first,
                    last: m.last,
                });
            }
            code => {
                return Err(RouteWireError::Code {
                    index: i,
                    what: "step kind",
                    code,
                });
            }
        }
    }
    if let Some(r) = routes
        .iter()
        .find(|r| !r.visits.is_empty() && r.home.is_none())
    {
        return Err(RouteWireError::NoHome { uav: r.uav });
    }
    Ok(routes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use fortune_model::presets::{Preset, generate};

    #[test]
    fn every_method_has_its_own_code() {
        for m in Method::ALL {
            assert_eq!(code_method(method_code(m)), Some(m));
        }
        let mut codes: Vec<u32> = Method::ALL.into_iter().map(method_code).collect();
        codes.sort();
        codes.dedup();
        assert_eq!(codes.len(), Method::ALL.len());
        assert_eq!(code_method(0), None);
    }

    #[test]
    fn routes_round_trip_exactly_and_bad_steps_are_refused() {
        let sc = generate(Preset::S1, 3, None).unwrap();
        let pb = Problem::new(&sc, sc.offline_tasks()).unwrap();
        let out = fortune_plan::run(&pb, Method::Disg, 3, &Default::default(), &mut |_| {});
        let routes = Route::from_decoded(&pb, &out.decoded);
        assert!(routes.iter().any(|r| !r.visits.is_empty()));
        let msgs = routes_to_msgs(&routes);
        assert_eq!(msgs_to_routes(&sc, Some(&pb), &msgs).unwrap(), routes);
        assert_eq!(msgs_to_routes(&sc, None, &msgs).unwrap(), routes);

        let visit = msgs.iter().position(|m| m.kind == step::VISIT).unwrap();
        let mut bad = msgs.clone();
        bad[visit].task = pb.tasks.len() as u32;
        assert!(matches!(
            msgs_to_routes(&sc, Some(&pb), &bad),
            Err(RouteWireError::Range { what: "task", .. })
        ));
        let mut bad = msgs.clone();
        bad[visit].first = bad[visit].last + 2;
        assert_eq!(
            msgs_to_routes(&sc, Some(&pb), &bad),
            Err(RouteWireError::Times { index: visit })
        );
        // An empty collection (`first == last + 1`) is a visit a re-plan
        // cut at its boundary before it collected: accepted.
        let mut cut = msgs.clone();
        cut[visit].last = cut[visit].first - 1;
        assert!(msgs_to_routes(&sc, Some(&pb), &cut).is_ok());
        let mut bad = msgs.clone();
        bad[visit].target_id += 1;
        assert_eq!(
            msgs_to_routes(&sc, Some(&pb), &bad),
            Err(RouteWireError::Target { index: visit })
        );
        let mut bad = msgs.clone();
        bad[visit].uav = 999;
        assert!(matches!(
            msgs_to_routes(&sc, Some(&pb), &bad),
            Err(RouteWireError::Uav { uav: 999, .. })
        ));
        let home = msgs.iter().position(|m| m.kind == step::HOME).unwrap();
        let mut bad = msgs.clone();
        bad.remove(home);
        assert!(msgs_to_routes(&sc, Some(&pb), &bad).is_err());
    }
}
