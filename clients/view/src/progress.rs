//! Running metrics of a live mission, from what the wire carries: the plan
//! revision, the path updates (each a UAV's complete new path) and the
//! alerts heard. The realised trajectories up to a boundary never change
//! afterwards (the fleet refuses updates that rewrite the past), so scoring
//! the current paths and keeping what happened before the boundary is the
//! mission so far; at the end it is the fleet's realised plan, scored as
//! the mission record is (`fortune_fleet::mission::finish_record`).

use crate::page::{FinalView, Running};
use fortune_model::evaluate::{Evaluation, TaskOutcome, evaluate};
use fortune_model::plan::{Plan, Segment, UavPlan};
use fortune_model::scenario::TaskKind;
use fortune_model::{Alert, Params, Scenario, UavId, timeline};
use std::collections::BTreeMap;

/// What the monitor has heard of a mission.
pub struct Progress {
    sc: Scenario,
    method: String,
    seed: Option<u64>,
    segments: Vec<Vec<Segment>>,
    offline: Option<Plan>,
    heard: BTreeMap<u32, Alert>,
}

impl Progress {
    /// `sc`: the static scenario; its own alerts are ignored (the ones that
    /// count are those heard on the wire).
    pub fn new(sc: &Scenario) -> Self {
        let mut sc = sc.clone();
        sc.alerts.clear();
        Self {
            segments: vec![Vec::new(); sc.uavs.len()],
            sc,
            method: String::new(),
            seed: None,
            offline: None,
            heard: BTreeMap::new(),
        }
    }

    /// A plan revision: every UAV flies it from now on. The first one is
    /// the offline plan (OffF2).
    pub fn plan(&mut self, plan: &Plan) {
        for s in &mut self.segments {
            s.clear();
        }
        for up in &plan.uavs {
            if let Some(s) = self.segments.get_mut(up.uav.idx()) {
                *s = up.segments.clone();
            }
        }
        self.method = plan.method.clone();
        self.seed = plan.seed;
        if self.offline.is_none() {
            self.offline = Some(plan.clone());
        }
    }

    pub fn has_plan(&self) -> bool {
        self.offline.is_some()
    }

    /// A path update: `uav`'s complete new path.
    pub fn update(&mut self, uav: UavId, segments: Vec<Segment>) {
        if let Some(s) = self.segments.get_mut(uav.idx()) {
            *s = segments;
        }
    }

    /// An alert heard (the first one per id counts, as for the fleet).
    pub fn alert(&mut self, a: Alert) {
        self.heard.entry(a.id.0).or_insert(a);
    }

    /// The scenario the mission is scored on: malformed alerts are no
    /// emergencies anyone could serve, as in the fleet's scoring.
    fn truth(&self) -> Scenario {
        let mut truth = self.sc.clone();
        truth.alerts = self
            .heard
            .values()
            .filter(|a| fortune_model::alerts::check_alert(&self.sc, a, a.start).is_ok())
            .cloned()
            .collect();
        if truth.validate().is_err() {
            truth.alerts.clear();
        }
        truth
    }

    fn current(&self) -> Plan {
        let mut plan = Plan::new(&self.sc, &self.method, self.seed);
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

    /// The mission flown before boundary `slot`.
    pub fn running(&self, slot: u32) -> Running {
        let truth = self.truth();
        let plan = self.current();
        let ev = evaluate(&truth, &plan);
        so_far(
            &truth.params,
            &ev.tasks,
            &eco_by_slot(&truth.params, &plan),
            slot,
        )
    }

    /// The record's figures of the whole mission (once a plan was heard).
    pub fn final_view(&self, violations: Option<usize>) -> Option<FinalView> {
        let offline = self.offline.as_ref()?;
        let truth = self.truth();
        let off = evaluate(&truth, offline);
        let ev: Evaluation = evaluate(&truth, &self.current());
        Some(FinalView {
            prc_nr: ev.r_net,
            off_f2: off.off_f2,
            f3tsr: ev.f3tsr,
            r_plus: ev.r_plus,
            r_minus: ev.r_minus,
            alerts: self.heard.len(),
            accepted: 0,
            violations,
        })
    }
}

/// Σ over UAVs of the eco penalty of each slot.
pub fn eco_by_slot(p: &Params, plan: &Plan) -> Vec<f64> {
    let mut eco = vec![0.0; p.slots as usize];
    for up in &plan.uavs {
        for (k, st) in timeline::slot_stats(p, &up.segments).iter().enumerate() {
            eco[k] += st.eco_penalty(p);
        }
    }
    eco
}

/// The metrics of the slots before `slot`: tasks completed in them and the
/// eco penalty they cost. Shared by the live view and the replay (which
/// reads the task outcomes from the record).
pub fn so_far(p: &Params, tasks: &[TaskOutcome], eco: &[f64], slot: u32) -> Running {
    let done = |o: &TaskOutcome| o.completed && o.completion_slot.is_some_and(|c| c.0 < slot);
    let reward: f64 = tasks.iter().filter(|o| done(o)).map(|o| o.reward()).sum();
    let penalty: f64 = eco.iter().take(slot as usize).sum();
    let at_t0 = || {
        tasks
            .iter()
            .filter(|o| o.kind == TaskKind::TypeIII && o.start.0 == p.t0)
    };
    let n = at_t0().count();
    Running {
        net_reward: reward - penalty,
        f3tsr: (n > 0).then(|| at_t0().filter(|o| done(o)).count() as f64 / n as f64),
        completed: tasks.iter().filter(|o| done(o)).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fortune_model::AlertId;
    use fortune_model::presets;

    fn scenario() -> Scenario {
        presets::generate(presets::Preset::S1, 1, None).expect("preset s1")
    }

    /// A plan that flies something: every UAV climbs at its depot, hovers
    /// and lands, so the eco penalty grows slot by slot.
    fn hover_plan(sc: &Scenario) -> Plan {
        let mut plan = Plan::new(sc, "test", Some(1));
        let dt = sc.params.dt_s;
        for u in &sc.uavs {
            let [x, y] = u.start;
            let h = sc.params.h_max;
            let climb = h / sc.params.v_vertical;
            let seg = |kind, t0: f64, t1: f64, a: f64, b: f64| Segment {
                kind,
                t0,
                t1,
                from: [x, y, a],
                to: [x, y, b],
                speed: None,
                target: None,
            };
            use fortune_model::plan::SegmentKind::*;
            plan.uavs.push(UavPlan {
                uav: u.id,
                segments: vec![
                    seg(Climb, 0.0, climb, 0.0, h),
                    seg(Hover, climb, 5.0 * dt, h, h),
                    seg(Descend, 5.0 * dt, 5.0 * dt + climb, h, 0.0),
                ],
            });
        }
        plan
    }

    #[test]
    fn the_mission_so_far_ends_at_the_record_figures() {
        let sc = scenario();
        let mut pr = Progress::new(&sc);
        let plan = hover_plan(&sc);
        pr.plan(&plan);
        let start = pr.running(sc.params.t0);
        assert_eq!(start.net_reward, 0.0);
        assert_eq!(start.completed, 0);
        let mid = pr.running(3);
        assert!(mid.net_reward < 0.0, "hovering costs: {mid:?}");
        let end = pr.running(sc.params.slots);
        let f = pr.final_view(None).unwrap();
        let ev = evaluate(&pr.truth(), &plan);
        assert_eq!(f.prc_nr, ev.r_net);
        assert!((end.net_reward - f.prc_nr).abs() < 1e-9 * f.prc_nr.abs().max(1.0));
        assert!(end.net_reward < mid.net_reward);
    }

    #[test]
    fn malformed_alerts_do_not_count_and_the_first_per_id_wins() {
        let sc = scenario();
        let mut pr = Progress::new(&sc);
        let good = Alert {
            id: AlertId(0),
            x: sc.pois[0].x,
            y: sc.pois[0].y,
            h: sc.pois[0].h_poi,
            start: sc.params.t0,
            end: sc.params.t0 + 5,
            data_mbit: 1.0,
            reward: 1.0,
        };
        pr.alert(good.clone());
        pr.alert(Alert {
            reward: 99.0,
            ..good.clone()
        });
        pr.alert(Alert {
            id: AlertId(1),
            x: f64::NAN,
            ..good.clone()
        });
        let t = pr.truth();
        assert_eq!(t.alerts, vec![good]);
        pr.plan(&hover_plan(&sc));
        // One Type-III task at t0, not served by hovering at the depots.
        assert_eq!(pr.running(sc.params.slots).f3tsr, Some(0.0));
    }
}
