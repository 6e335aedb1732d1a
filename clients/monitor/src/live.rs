//! The monitor's web view: turns what the subscriptions deliver into the
//! page's events (fortune-view) and keeps the running metrics.

use anyhow::{Context, Result};
use fortune_interfaces::{
    AlertMsg, DecisionMsg, FleetHeader, PlanHeader, PoiWindowMsg, ReplanHeader, SegmentMsg,
    UavStateMsg, UpdateHeader, WindowsHeader, activity, phase, reason, role, source, state, target,
};
use fortune_model::{Scenario, UavId};
use fortune_view::page::{AlertView, DecisionView, Event, FinalView, FrameView, MapView, UavView};
use fortune_view::progress::Progress;
use fortune_view::{Hub, Source};
use fortune_wire::convert::{msg_to_alert, msgs_to_paths, msgs_to_plan};
use fortune_wire::service as common;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

pub struct View {
    hub: Arc<Hub>,
    sc: Scenario,
    hash: u64,
    progress: Progress,
    alerts: HashSet<u32>,
    decided: HashSet<u32>,
    accepted: usize,
    services: BTreeMap<String, String>,
    plan_revision: Option<u64>,
}

impl View {
    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    /// FNV-1a of the scenario file.
    pub fn hash(&self) -> u64 {
        self.hash
    }

    pub fn start(addr: &str, allow_remote: bool, scenario: &Path) -> Result<Self> {
        let loaded = common::load_scenario(scenario)?;
        let at =
            fortune_view::parse_addr(addr, allow_remote).map_err(|e| common::bad(e.to_string()))?;
        let hub = Arc::new(Hub::new());
        let map = MapView::new(&loaded.scenario, "live");
        let server = fortune_view::serve(at, &map, Source::Live(hub.clone()))
            .with_context(|| "starting the web view".to_string())?;
        // On stdout, so a script (or a test) that asked for port 0 learns
        // the port.
        println!("fortune-monitor: web view on http://{}/", server.addr);
        Ok(Self {
            hub,
            progress: Progress::new(&loaded.scenario),
            sc: loaded.scenario,
            hash: loaded.hash,
            alerts: HashSet::new(),
            decided: HashSet::new(),
            accepted: 0,
            services: BTreeMap::new(),
            plan_revision: None,
        })
    }

    pub fn services(&mut self, seen: &HashMap<u32, (u32, Instant)>) {
        let now: BTreeMap<String, String> = seen
            .iter()
            .map(|(r, (st, at))| {
                let label = if at.elapsed() > Duration::from_secs(3) {
                    "silent"
                } else {
                    state::name(*st)
                };
                (role::name(*r).to_string(), label.to_string())
            })
            .collect();
        if now != self.services {
            self.services = now.clone();
            self.hub.send(&Event::Services { states: now });
        }
    }

    /// A plan revision for this scenario: the paths flown from now on.
    pub fn plan(&mut self, h: &PlanHeader, segments: &[SegmentMsg]) {
        if !h.header.schema_ok() || self.plan_revision == Some(h.revision) {
            return;
        }
        if h.scenario_hash != self.hash {
            eprintln!(
                "warning: plan revision {} was made for another scenario file than --scenario; not shown",
                h.revision
            );
            return;
        }
        match msgs_to_plan(&self.sc, "plan", Some(h.seed), segments) {
            Ok(plan) => {
                self.progress.plan(&plan);
                self.plan_revision = Some(h.revision);
            }
            Err(e) => eprintln!("warning: plan revision {} not shown: {e}", h.revision),
        }
    }

    pub fn windows(&mut self, h: &WindowsHeader, w: &[PoiWindowMsg]) {
        if !h.header.schema_ok() || h.scenario_hash != self.hash {
            return;
        }
        let sampled: Vec<(u32, u32, u32, u32)> =
            w.iter().map(|w| (w.set, w.poi, w.start, w.end)).collect();
        self.hub.send(&Event::Windows {
            source: source::name(h.source).to_string(),
            // Set 0: the windows planned on (the others are sampled
            // realisations of the same forecast).
            windows: w
                .iter()
                .filter(|w| w.set == 0)
                .map(|w| [w.poi, w.start, w.end])
                .collect(),
            p_active: fortune_view::page::p_active(&sampled, h.sets, self.sc.params.slots),
        });
    }

    pub fn alert(&mut self, a: &AlertMsg) {
        // Alerts of another schema are decided (rejected) but are no part
        // of the mission, as for the fleet.
        if !a.header.schema_ok() || !self.alerts.insert(a.id) {
            return;
        }
        self.progress.alert(msg_to_alert(a));
        self.hub.send(&Event::Alert(AlertView {
            id: a.id,
            x: a.x,
            y: a.y,
            h: a.h,
            start: a.start,
            end: a.end,
            data_mbit: a.data_mbit,
            reward: a.reward,
        }));
    }

    pub fn decision(&mut self, d: &DecisionMsg) {
        let foreign = d.refused_on_wire == 1;
        if !d.header.schema_ok() {
            return;
        }
        // A foreign alert's rejection is shown, but it does not stand for
        // the id's first decision (the fleet ignores it too).
        if !foreign && !self.decided.insert(d.alert) {
            return;
        }
        if d.accepted() {
            self.accepted += 1;
        }
        let ns = |v: u64| v as f64 / 1e6;
        self.hub.send(&Event::Decision(DecisionView {
            alert: d.alert,
            slot: d.slot,
            accepted: d.accepted(),
            reason: reason::name(d.code).to_string(),
            group: d.group().to_vec(),
            delta_j: fortune_interfaces::opt_from_wire(d.delta_j),
            latency_ms: (d.alert_sent_ns > 0 && d.header.sent_ns >= d.alert_sent_ns)
                .then(|| ns(d.header.sent_ns - d.alert_sent_ns)),
            compute_ms: Some(ns(d.compute_ns)),
        }));
    }

    pub fn update(&mut self, h: &UpdateHeader, segments: &[SegmentMsg]) {
        if !h.header.schema_ok() {
            return;
        }
        let paths = match msgs_to_paths(&self.sc, segments) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("warning: path update for alert {} not shown: {e}", h.alert);
                return;
            }
        };
        let n = (h.n_uavs as usize).min(h.uavs.len());
        for &u in &h.uavs[..n] {
            let segs = paths
                .iter()
                .find(|(id, _)| id.0 == u)
                .map(|(_, s)| s.clone())
                .unwrap_or_default();
            self.progress.update(UavId(u), segs);
        }
    }

    /// A closed-loop re-plan: every UAV's complete path from its boundary
    /// on (the fleet adopts it there, before that boundary's updates).
    pub fn replan(&mut self, h: &ReplanHeader, bytes: &[u8]) {
        if !h.header.schema_ok() || h.scenario_hash != self.hash {
            return;
        }
        let paths = serde_json::from_slice::<serde_json::Value>(bytes)
            .ok()
            .and_then(|v| {
                serde_json::from_value::<Vec<Vec<fortune_model::plan::Segment>>>(
                    v.get("segments")?.clone(),
                )
                .ok()
            });
        match paths {
            Some(paths) if paths.len() == self.sc.uavs.len() => {
                for (m, segs) in paths.into_iter().enumerate() {
                    self.progress.update(UavId(m as u32), segs);
                }
            }
            _ => eprintln!(
                "warning: re-plan for boundary {} not shown: malformed",
                h.slot
            ),
        }
    }

    pub fn frame(&mut self, h: &FleetHeader, uavs: &[UavStateMsg]) {
        if !h.header.schema_ok() {
            return;
        }
        let frame = FrameView {
            slot: h.slot,
            phase: match h.phase {
                phase::BOUNDARY => "boundary",
                phase::RUNNING => "running",
                phase::DONE => "done",
                _ => "unknown",
            },
            uavs: uavs.iter().map(uav_view).collect(),
            metrics: self.progress.running(h.slot),
        };
        self.hub.send(&Event::Frame(frame));
        if h.phase == phase::DONE
            && let Some(f) = self.progress.final_view(None)
        {
            self.hub.send(&Event::Done(FinalView {
                alerts: self.decided.len(),
                accepted: self.accepted,
                ..f
            }));
        }
    }
}

fn uav_view(u: &UavStateMsg) -> UavView {
    UavView {
        id: u.uav,
        x: u.pos[0],
        y: u.pos[1],
        h: u.pos[2],
        activity: activity::name(u.activity),
        target: match u.target_kind {
            target::POI => Some(format!("poi {}", u.target_id)),
            target::ALERT => Some(format!("alert {}", u.target_id)),
            _ => None,
        },
        energy_left_j: u.energy_left_j,
    }
}
