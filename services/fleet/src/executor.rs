//! Slot-by-slot execution of a plan.

use fortune_model::plan::{Plan, Segment, SegmentKind, UavPlan};
use fortune_model::state::{Activity, FleetState, UavState};
use fortune_model::{Scenario, UavId, timeline};
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum UpdateError {
    #[error("uav {uav}: unknown UAV")]
    UnknownUav { uav: UavId },
    #[error(
        "uav {uav}: the update changes the trajectory before slot {slot} (segment {segment}), which has already been flown"
    )]
    PastChanged {
        uav: UavId,
        slot: u32,
        segment: usize,
    },
}

/// Executes per-UAV segment lists.
pub struct Fleet<'a> {
    sc: &'a Scenario,
    segments: Vec<Vec<Segment>>,
    slot: u32,
}

impl<'a> Fleet<'a> {
    pub fn new(sc: &'a Scenario, plan: &Plan) -> Self {
        let mut segments = vec![Vec::new(); sc.uavs.len()];
        for up in &plan.uavs {
            if let Some(s) = segments.get_mut(up.uav.idx()) {
                *s = up.segments.clone();
            }
        }
        Self {
            sc,
            segments,
            slot: sc.params.t0,
        }
    }

    /// A fleet resumed at boundary `slot` with every UAV's segments.
    pub fn from_segments(sc: &'a Scenario, mut segments: Vec<Vec<Segment>>, slot: u32) -> Self {
        segments.resize(sc.uavs.len(), Vec::new());
        Self { sc, segments, slot }
    }

    /// Every UAV's segments (flown and to fly), indexed by UAV.
    pub fn segments(&self) -> &[Vec<Segment>] {
        &self.segments
    }

    /// The slot about to run.
    pub fn slot(&self) -> u32 {
        self.slot
    }

    /// Replace a UAV's segments from the boundary of slot `at` on. What was
    /// flown before that boundary must stay as it was: segments that ended by
    /// then are kept verbatim, and one that spans the boundary may only be a
    /// stationary segment whose end moves.
    pub fn apply_update(
        &mut self,
        uav: UavId,
        at: u32,
        new: Vec<Segment>,
    ) -> Result<(), UpdateError> {
        self.check_update(uav, at, &new)?;
        self.segments[uav.idx()] = new;
        Ok(())
    }

    /// Whether [`Fleet::apply_update`] would accept `new` (it changes
    /// nothing).
    pub fn check_update(&self, uav: UavId, at: u32, new: &[Segment]) -> Result<(), UpdateError> {
        let cur = self
            .segments
            .get(uav.idx())
            .ok_or(UpdateError::UnknownUav { uav })?;
        let t = at as f64 * self.sc.params.dt_s;
        let eps = timeline::TIME_EPS;
        for (k, s) in cur.iter().enumerate().take_while(|(_, s)| s.t0 < t - eps) {
            let same = match new.get(k) {
                None => false,
                Some(n) if s.t1 <= t + eps => n == s,
                Some(n) => {
                    let stationary = s.from == s.to && n.from == n.to;
                    n.kind == s.kind
                        && n.from == s.from
                        && n.t0 == s.t0
                        && n.t1 >= t - eps
                        && (stationary || n == s)
                }
            };
            if !same {
                return Err(UpdateError::PastChanged {
                    uav,
                    slot: at,
                    segment: k,
                });
            }
        }
        Ok(())
    }

    /// Fleet state at the start of slot `slot`.
    pub fn state(&self, slot: u32) -> FleetState {
        let p = &self.sc.params;
        let t = slot as f64 * p.dt_s;
        let t_prev = t - p.dt_s;
        let uavs = self
            .segments
            .iter()
            .enumerate()
            .map(|(m, segs)| {
                let u = &self.sc.uavs[m];
                let mut used = 0.0;
                let mut pos = [u.start[0], u.start[1], 0.0];
                let mut current = None;
                let mut next_target = None;
                let mut dist_prev = 0.0;
                for s in segs {
                    let dur = s.duration();
                    if dur <= 0.0 {
                        continue;
                    }
                    let (a, b) = (s.t0.max(t_prev), s.t1.min(t));
                    if b > a {
                        dist_prev += s.horizontal_len() * (b - a) / dur;
                    }
                    if s.t1 <= t {
                        used += timeline::segment_energy(p, s);
                        pos = s.to;
                    } else if s.t0 <= t {
                        let f = ((t - s.t0) / dur).clamp(0.0, 1.0);
                        used += timeline::segment_energy(p, s) * f;
                        for (i, x) in pos.iter_mut().enumerate() {
                            *x = s.from[i] + (s.to[i] - s.from[i]) * f;
                        }
                        current = Some((Activity::of(s.kind), s.target));
                    } else if next_target.is_none() && s.kind == SegmentKind::Collect {
                        next_target = s.target;
                    }
                }
                let (activity, target) = match (segs.first(), segs.last(), current) {
                    (None, _, _) => (Activity::Ground, None),
                    (Some(f), _, _) if f.t0 > t => (Activity::Ground, next_target),
                    (_, Some(l), _) if l.t1 <= t => (Activity::Landed, None),
                    (_, _, Some((a, tg))) => (a, tg.or(next_target)),
                    _ => (Activity::Hover, next_target),
                };
                UavState {
                    uav: UavId(m as u32),
                    slot,
                    pos,
                    speed: dist_prev / p.dt_s,
                    energy_used_j: used,
                    energy_left_j: u.battery_j - used,
                    activity,
                    target,
                }
            })
            .collect();
        FleetState { slot, uavs }
    }

    /// Run the current slot; returns the state at the start of the next one.
    pub fn advance(&mut self) -> FleetState {
        self.slot += 1;
        self.state(self.slot)
    }

    /// The trajectories as flown (with every update applied).
    pub fn realised(&self, method: &str, seed: Option<u64>) -> Plan {
        let mut plan = Plan::new(self.sc, method, seed);
        for (m, segs) in self.segments.iter().enumerate() {
            if !segs.is_empty() {
                plan.uavs.push(UavPlan {
                    uav: UavId(m as u32),
                    segments: segs.clone(),
                });
            }
        }
        plan
    }
}
