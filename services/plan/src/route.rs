//! Routes: a UAV's sortie as an ordered list of visits (go to a place,
//! wait, collect whole slots), the flight home, and the segments they fly.
//! The offline decoder produces routes; the online adjuster (Module C)
//! inserts Type-III visits into them and re-times what follows. Legs come
//! from a [`LegSource`]: the precomputed stop-to-stop legs, plus legs to
//! places discovered online.

use crate::decoder::Decoded;
use crate::leg::LegEnd;
use crate::problem::{Leg, Problem, Stop};
use fortune_model::plan::{Plan, Segment, SegmentKind, UavPlan};
use fortune_model::{AlertId, Target, UavId};
use serde::{Deserialize, Serialize};

/// Where a UAV can be between legs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Place {
    /// A precomputed stop (depot, or PoI at a UAV's collection altitude).
    Stop(usize),
    /// A Type-III alert at this UAV's collection altitude.
    Alert { alert: u32, uav: u32 },
}

/// What a visit collects for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TaskRef {
    /// Index into `Problem::tasks`.
    Offline(usize),
    Alert(AlertId),
}

/// Legs between places.
pub trait LegSource {
    fn problem(&self) -> &Problem;
    fn leg(&self, from: Place, to: Place) -> Option<&Leg>;
    fn stop(&self, place: Place) -> Stop;
}

impl LegSource for Problem {
    fn problem(&self) -> &Problem {
        self
    }
    fn leg(&self, from: Place, to: Place) -> Option<&Leg> {
        match (from, to) {
            (Place::Stop(a), Place::Stop(b)) => Problem::leg(self, a, b),
            _ => None,
        }
    }
    fn stop(&self, place: Place) -> Stop {
        match place {
            Place::Stop(s) => self.stops[s],
            Place::Alert { .. } => panic!("the precomputed problem knows no alert places"),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RouteVisit {
    pub place: Place,
    pub target: Target,
    pub task: TaskRef,
    /// Inclusive window of the task.
    pub window: (u32, u32),
    pub speed: usize,
    /// Slot boundary at which the leg to `place` starts.
    pub depart: u32,
    /// First slot after the leg.
    pub arrive: u32,
    /// Collecting slots `first..=last`.
    pub first: u32,
    pub last: u32,
}

impl RouteVisit {
    pub fn slots(&self) -> u32 {
        self.last + 1 - self.first
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Route {
    pub uav: usize,
    pub visits: Vec<RouteVisit>,
    /// Flight home: (speed, departure slot); `None` if the UAV never flies.
    pub home: Option<(usize, u32)>,
}

/// Energy, eco penalty and feasibility of a route.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RouteCost {
    pub energy_j: f64,
    pub eco: f64,
}

impl Route {
    /// The routes of a decoded offline schedule.
    pub fn from_decoded(pb: &Problem, d: &Decoded) -> Vec<Route> {
        (0..pb.n_uav())
            .map(|m| Route {
                uav: m,
                visits: d.visits[m]
                    .iter()
                    .map(|v| {
                        let t = &pb.tasks[v.task];
                        RouteVisit {
                            place: Place::Stop(v.to_stop),
                            target: t.target,
                            task: TaskRef::Offline(v.task),
                            window: (t.start.0, t.end.0),
                            speed: v.speed,
                            depart: v.depart,
                            arrive: v.arrive,
                            first: v.first,
                            last: v.last,
                        }
                    })
                    .collect(),
                home: d.home[m].map(|(_, speed, depart)| (speed, depart)),
            })
            .collect()
    }

    fn start_place(&self, pb: &Problem) -> Place {
        Place::Stop(pb.start_stop[self.uav])
    }

    fn end_place(&self, pb: &Problem) -> Place {
        Place::Stop(pb.end_stop[self.uav])
    }

    /// Place before visit `i` and the slot the UAV is free there.
    fn before(&self, pb: &Problem, i: usize) -> (Place, Option<u32>) {
        if i == 0 {
            (self.start_place(pb), None)
        } else {
            let v = &self.visits[i - 1];
            (v.place, Some(v.last + 1))
        }
    }

    /// Energy of the first `k` visits (their legs, waits and collection), J:
    /// what the UAV has used when it is free after visit `k − 1`.
    pub fn prefix_energy(&self, legs: &dyn LegSource, k: usize) -> Option<f64> {
        self.prefix_cost(legs, k).map(|c| c.energy_j)
    }

    /// Energy and eco penalty of the first `k` visits (legs, waits and
    /// collection), as [`Route::cost`] counts them.
    pub fn prefix_cost(&self, legs: &dyn LegSource, k: usize) -> Option<RouteCost> {
        let pb = legs.problem();
        let p = pb.params();
        let hover = pb.hover_slot_j;
        let (mut energy, mut eco) = (0.0, 0.0);
        for (i, v) in self.visits.iter().take(k).enumerate() {
            let (prev, free) = self.before(pb, i);
            if let Some(free) = free {
                let pre = v.depart.saturating_sub(free) as f64;
                energy += hover * pre;
                eco += pre * fortune_model::physics::eco_penalty(p, legs.stop(prev).h);
            }
            let prof = legs.leg(prev, v.place)?.profiles[v.speed].as_ref()?;
            let hov = (v.first - v.arrive + v.slots()) as f64;
            energy += prof.energy_j + hover * hov;
            eco += prof.eco + hov * fortune_model::physics::eco_penalty(p, legs.stop(v.place).h);
        }
        Some(RouteCost {
            energy_j: energy,
            eco,
        })
    }

    /// Energy and eco penalty of the whole route, or `None` if a leg is
    /// missing.
    pub fn cost(&self, legs: &dyn LegSource) -> Option<RouteCost> {
        let pb = legs.problem();
        let p = pb.params();
        let hover = pb.hover_slot_j;
        let mut energy = 0.0;
        let mut eco = 0.0;
        let Some((home_speed, home_depart)) = self.home else {
            return Some(RouteCost {
                energy_j: 0.0,
                eco: 0.0,
            });
        };
        let add_leg =
            |from: Place, to: Place, speed: usize, energy: &mut f64, eco: &mut f64| -> Option<()> {
                let leg = legs.leg(from, to)?;
                let prof = leg.profiles[speed].as_ref()?;
                *energy += prof.energy_j;
                *eco += prof.eco;
                Some(())
            };
        for (i, v) in self.visits.iter().enumerate() {
            let (prev, free) = self.before(pb, i);
            if let Some(free) = free {
                let pre = v.depart.saturating_sub(free) as f64;
                energy += hover * pre;
                eco += pre * fortune_model::physics::eco_penalty(p, legs.stop(prev).h);
            }
            add_leg(prev, v.place, v.speed, &mut energy, &mut eco)?;
            let hov = (v.first - v.arrive + v.slots()) as f64;
            energy += hover * hov;
            eco += hov * fortune_model::physics::eco_penalty(p, legs.stop(v.place).h);
        }
        let (prev, free) = self.before(pb, self.visits.len());
        if let Some(free) = free {
            let pre = home_depart.saturating_sub(free) as f64;
            energy += hover * pre;
            eco += pre * fortune_model::physics::eco_penalty(p, legs.stop(prev).h);
        }
        add_leg(prev, self.end_place(pb), home_speed, &mut energy, &mut eco)?;
        Some(RouteCost {
            energy_j: energy,
            eco,
        })
    }

    /// Strategy 3 for the leg `from → to` towards a window `(s, e)`: the
    /// speed with the least `γ2·(energy + early hover) + ω·lateness`, the
    /// departure and the arrival slot. A UAV still on the ground (`free` is
    /// `None`) takes off so as to arrive when the window opens, not before
    /// `not_before`; an airborne one leaves when free (not before
    /// `not_before`).
    pub fn leg_timing(
        legs: &dyn LegSource,
        from: Place,
        to: Place,
        free: Option<u32>,
        not_before: u32,
        window: (u32, u32),
    ) -> Option<(usize, u32, u32)> {
        let pb = legs.problem();
        let p = pb.params();
        let leg = legs.leg(from, to)?;
        let (s, e) = window;
        let g2 = p.gamma2_per_j();
        let mut best: Option<(f64, usize, u32, u32)> = None;
        for (j, prof) in leg.profiles.iter().enumerate() {
            let Some(prof) = prof else { continue };
            let depart = match free {
                None => not_before.max(p.t0).max(s.saturating_sub(prof.slots)),
                Some(f) => f.max(not_before),
            };
            let arrive = depart + prof.slots;
            if arrive > e {
                continue;
            }
            let pre = free.map_or(0, |f| depart - f);
            let wait = s.saturating_sub(arrive) + pre;
            let late = arrive.saturating_sub(s);
            let jv = g2 * (prof.energy_j + pb.hover_slot_j * wait as f64) + p.omega * late as f64;
            if best.is_none_or(|b| jv < b.0) {
                best = Some((jv, j, depart, arrive));
            }
        }
        best.map(|(_, j, d, a)| (j, d, a))
    }

    /// Re-time visits `from..` (keeping up to `wanted[i - from]` collecting
    /// slots each, inside its window), drop those that no longer fit, and
    /// re-plan the flight home. Returns false if the route cannot end by
    /// slot T−1 or a leg is missing; energy is checked by the caller.
    pub fn retime_tail(
        &mut self,
        legs: &dyn LegSource,
        from: usize,
        wanted: &[u32],
        not_before: u32,
    ) -> bool {
        let pb = legs.problem();
        let tail: Vec<(RouteVisit, u32)> = self
            .visits
            .drain(from..)
            .zip(wanted.iter().copied())
            .collect();
        for (v, want) in tail {
            let i = self.visits.len();
            let (prev, free) = self.before(pb, i);
            let nb = if i == from { not_before } else { 0 };
            let Some((speed, depart, arrive)) =
                Self::leg_timing(legs, prev, v.place, free, nb, v.window)
            else {
                continue;
            };
            let first = arrive.max(v.window.0);
            let last = (first + want.max(1) - 1).min(v.window.1);
            if last < first || want == 0 {
                continue;
            }
            self.visits.push(RouteVisit {
                speed,
                depart,
                arrive,
                first,
                last,
                ..v
            });
        }
        self.plan_home(
            legs,
            if self.visits.len() == from {
                not_before
            } else {
                0
            },
        )
    }

    /// Re-plan the flight home after the last visit (least-energy speed).
    pub fn plan_home(&mut self, legs: &dyn LegSource, not_before: u32) -> bool {
        let pb = legs.problem();
        let p = pb.params();
        let (prev, free) = self.before(pb, self.visits.len());
        let Some(free) = free else {
            self.home = None;
            return true;
        };
        let Some(leg) = legs.leg(prev, self.end_place(pb)) else {
            return false;
        };
        let Some(prof) = leg.profiles[leg.cheapest].as_ref() else {
            return false;
        };
        let depart = free.max(not_before);
        if depart + prof.slots > p.slots {
            return false;
        }
        self.home = Some((leg.cheapest, depart));
        true
    }

    /// The segments this route flies.
    pub fn segments(&self, legs: &dyn LegSource) -> Vec<Segment> {
        let pb = legs.problem();
        let dt = pb.params().dt_s;
        let mut segs = Vec::new();
        let Some((home_speed, home_depart)) = self.home else {
            return segs;
        };
        let hover_at =
            |segs: &mut Vec<Segment>, place: Place, t0: u32, t1: u32, target: Option<Target>| {
                if t1 <= t0 {
                    return;
                }
                let s = legs.stop(place);
                let at = [s.pos.x, s.pos.y, s.h];
                segs.push(Segment {
                    kind: if target.is_some() {
                        SegmentKind::Collect
                    } else {
                        SegmentKind::Hover
                    },
                    t0: t0 as f64 * dt,
                    t1: t1 as f64 * dt,
                    from: at,
                    to: at,
                    speed: None,
                    target,
                });
            };
        let push_leg =
            |segs: &mut Vec<Segment>, from: Place, to: Place, speed: usize, depart: u32| {
                let leg = legs.leg(from, to).expect("route legs exist");
                let prof = leg.profiles[speed].as_ref().expect("route profile exists");
                let t0 = depart as f64 * dt;
                segs.extend(prof.segments.iter().map(|s| Segment {
                    t0: s.t0 + t0,
                    t1: s.t1 + t0,
                    ..s.clone()
                }));
            };
        for (i, v) in self.visits.iter().enumerate() {
            let (prev, free) = self.before(pb, i);
            if let Some(free) = free {
                hover_at(&mut segs, prev, free, v.depart, None);
            }
            push_leg(&mut segs, prev, v.place, v.speed, v.depart);
            hover_at(&mut segs, v.place, v.arrive, v.first, None);
            hover_at(&mut segs, v.place, v.first, v.last + 1, Some(v.target));
        }
        let (prev, free) = self.before(pb, self.visits.len());
        if let Some(free) = free {
            hover_at(&mut segs, prev, free, home_depart, None);
        }
        push_leg(&mut segs, prev, self.end_place(pb), home_speed, home_depart);
        segs
    }
}

/// The executable plan of a decoded offline schedule, labelled with the
/// method and seed that produced it. UAVs that never fly are left out.
pub fn build_plan(pb: &Problem, d: &Decoded, method: &str, seed: Option<u64>) -> Plan {
    let mut plan = Plan::new(&pb.scenario, method, seed);
    for r in Route::from_decoded(pb, d) {
        let segments = r.segments(pb);
        if !segments.is_empty() {
            plan.uavs.push(UavPlan {
                uav: UavId(r.uav as u32),
                segments,
            });
        }
    }
    plan
}

/// Where a leg ends at a place: hovering, or on the ground at a depot.
pub fn leg_end(pb: &Problem, to: Place) -> LegEnd {
    match to {
        Place::Stop(s) if pb.stops[s].poi.is_none() => LegEnd::Land,
        _ => LegEnd::Hover,
    }
}
