//! The JSON documents the page reads. Field names are the page's contract
//! (assets/app.js); the tests read the values back from the page's DOM.

use fortune_model::state::{Activity, UavState};
use fortune_model::{PoiKind, Scenario, Target};
use serde::Serialize;

/// What the page draws under everything: the city and the mission's clock.
#[derive(Clone, Debug, Serialize)]
pub struct MapView {
    /// `live` or `replay`.
    pub mode: &'static str,
    pub scenario: String,
    pub width_m: f64,
    pub height_m: f64,
    pub slots: u32,
    pub t0: u32,
    pub dt_s: f64,
    pub h_max: f64,
    /// `[x_min, y_min, x_max, y_max, height_m]`.
    pub buildings: Vec<[f64; 5]>,
    pub pois: Vec<PoiView>,
    /// Take-off depots, one per UAV.
    pub depots: Vec<[f64; 2]>,
    pub n_uavs: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct PoiView {
    pub id: u32,
    /// `I` or `II`.
    pub kind: &'static str,
    pub x: f64,
    pub y: f64,
    /// True activity windows (Type II), inclusive slots.
    pub windows: Vec<[u32; 2]>,
}

impl MapView {
    pub fn new(sc: &Scenario, mode: &'static str) -> Self {
        Self {
            mode,
            scenario: sc.name.clone(),
            width_m: sc.map.width_m,
            height_m: sc.map.height_m,
            slots: sc.params.slots,
            t0: sc.params.t0,
            dt_s: sc.params.dt_s,
            h_max: sc.params.h_max,
            buildings: sc
                .buildings
                .iter()
                .map(|b| [b.x_min, b.y_min, b.x_max, b.y_max, b.height_m])
                .collect(),
            pois: sc
                .pois
                .iter()
                .map(|p| PoiView {
                    id: p.id.0,
                    kind: match p.kind {
                        PoiKind::TypeI => "I",
                        PoiKind::TypeII => "II",
                    },
                    x: p.x,
                    y: p.y,
                    windows: p.windows.clone(),
                })
                .collect(),
            depots: sc.uavs.iter().map(|u| u.start).collect(),
            n_uavs: sc.uavs.len(),
        }
    }
}

/// One UAV at a slot boundary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UavView {
    pub id: u32,
    pub x: f64,
    pub y: f64,
    pub h: f64,
    /// The wire's activity names (`ground`, `climb`, …, `landed`).
    pub activity: &'static str,
    /// `poi N` or `alert N`: what it collects for, or flies to next.
    pub target: Option<String>,
    pub energy_left_j: f64,
}

/// The names `fortune_interfaces::activity::name` gives the same codes, so
/// live and replayed UAVs read alike.
pub fn activity_name(a: Activity) -> &'static str {
    match a {
        Activity::Ground => "ground",
        Activity::Climb => "climb",
        Activity::Descend => "descend",
        Activity::Cruise => "cruise",
        Activity::Hover => "hover",
        Activity::Collect => "collect",
        Activity::Landed => "landed",
    }
}

pub fn target_label(t: Target) -> String {
    match t {
        Target::Poi(p) => format!("poi {}", p.0),
        Target::Alert(a) => format!("alert {}", a.0),
    }
}

impl From<&UavState> for UavView {
    fn from(s: &UavState) -> Self {
        Self {
            id: s.uav.0,
            x: s.pos[0],
            y: s.pos[1],
            h: s.pos[2],
            activity: activity_name(s.activity),
            target: s.target.map(target_label),
            energy_left_j: s.energy_left_j,
        }
    }
}

/// Metrics of the part of the mission flown so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Running {
    /// Rewards of the tasks completed before this boundary minus the eco
    /// penalty of the slots flown.
    pub net_reward: f64,
    /// Completed / announced Type-III tasks appearing at take-off (null
    /// while there are none).
    pub f3tsr: Option<f64>,
    pub completed: usize,
}

/// The fleet at the start of slot `slot`.
#[derive(Clone, Debug, Serialize)]
pub struct FrameView {
    pub slot: u32,
    /// `boundary`, `running` or `done`.
    pub phase: &'static str,
    pub uavs: Vec<UavView>,
    pub metrics: Running,
}

#[derive(Clone, Debug, Serialize)]
pub struct AlertView {
    pub id: u32,
    pub x: f64,
    pub y: f64,
    pub h: f64,
    pub start: u32,
    pub end: u32,
    pub data_mbit: f64,
    pub reward: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct DecisionView {
    pub alert: u32,
    /// The boundary it takes effect at.
    pub slot: u32,
    pub accepted: bool,
    /// Machine-readable reason (`accepted`, `not_worth_it`, …).
    pub reason: String,
    pub group: Vec<u32>,
    pub delta_j: Option<f64>,
    /// Alert sent → decision sent, ms (live only: both stamps are the
    /// station's monotonic clock).
    pub latency_ms: Option<f64>,
    /// Time the adjuster spent deciding, ms.
    pub compute_ms: Option<f64>,
}

/// The mission record's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FinalView {
    pub prc_nr: f64,
    pub off_f2: f64,
    pub f3tsr: Option<f64>,
    pub r_plus: f64,
    pub r_minus: f64,
    pub alerts: usize,
    pub accepted: usize,
    pub violations: Option<usize>,
}

/// One server-sent event of the live view.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Event {
    Frame(FrameView),
    Alert(AlertView),
    Decision(DecisionView),
    /// Type-II windows as the forecaster published them.
    Windows {
        source: String,
        /// `[poi, start, end]`.
        windows: Vec<[u32; 3]>,
        /// P(active) per Type-II PoI and slot ([`p_active`]); empty when
        /// the forecaster published no sampled windows (the oracle).
        p_active: std::collections::BTreeMap<u32, Vec<f64>>,
    },
    Services {
        /// Role name → `starting`, `ready`, `stopping` or `silent`.
        states: std::collections::BTreeMap<String, String>,
    },
    Done(FinalView),
}

/// P(active) of each PoI at each slot `0..slots`: the share of the `sets`
/// sampled window sets that have a window of that PoI covering the slot.
/// `windows` are `(set, poi, start, end)` with inclusive slots; set 0 (the
/// windows planned on) and sets above `sets` are not samples and are
/// skipped. A set counts once per slot even if its windows overlap.
pub fn p_active(
    windows: &[(u32, u32, u32, u32)],
    sets: u32,
    slots: u32,
) -> std::collections::BTreeMap<u32, Vec<f64>> {
    use std::collections::BTreeMap;
    let mut count: BTreeMap<u32, (Vec<u32>, Vec<u32>)> = BTreeMap::new();
    if sets == 0 {
        return BTreeMap::new();
    }
    for &(set, poi, start, end) in windows {
        if set == 0 || set > sets {
            continue;
        }
        let (n, last) = count
            .entry(poi)
            .or_insert_with(|| (vec![0; slots as usize], vec![0; slots as usize]));
        for t in start..=end.min(slots.saturating_sub(1)) {
            let t = t as usize;
            if last[t] != set {
                last[t] = set;
                n[t] += 1;
            }
        }
    }
    count
        .into_iter()
        .map(|(poi, (n, _))| (poi, n.iter().map(|&k| k as f64 / sets as f64).collect()))
        .collect()
}

/// A whole mission for the replay: the page shows frame `k` and everything
/// decided up to its slot.
#[derive(Clone, Debug, Serialize)]
pub struct ReplayView {
    pub frames: Vec<FrameView>,
    pub alerts: Vec<AlertView>,
    pub decisions: Vec<DecisionView>,
    #[serde(rename = "final")]
    pub final_: FinalView,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_carry_their_type_for_the_page() {
        let e = Event::Done(FinalView {
            prc_nr: 1.5,
            off_f2: 1.0,
            f3tsr: None,
            r_plus: 2.0,
            r_minus: 0.5,
            alerts: 3,
            accepted: 1,
            violations: Some(0),
        });
        let v: serde_json::Value = serde_json::to_value(&e).unwrap();
        assert_eq!(v["type"], "done");
        assert_eq!(v["prc_nr"], 1.5);
        assert!(v["f3tsr"].is_null());
        let w = Event::Windows {
            source: "oracle".into(),
            windows: vec![[1, 2, 3]],
            p_active: Default::default(),
        };
        let v = serde_json::to_value(&w).unwrap();
        assert_eq!(v["type"], "windows");
        assert_eq!(v["windows"][0][2], 3);
    }

    #[test]
    fn every_activity_has_the_wire_name() {
        let all = [
            Activity::Ground,
            Activity::Climb,
            Activity::Descend,
            Activity::Cruise,
            Activity::Hover,
            Activity::Collect,
            Activity::Landed,
        ];
        let names: std::collections::HashSet<_> = all.iter().map(|a| activity_name(*a)).collect();
        assert_eq!(names.len(), all.len());
    }

    #[test]
    fn p_active_is_the_share_of_sampled_sets_covering_a_slot() {
        // 4 sets; PoI 7: sets 1 and 2 cover 2..=3, set 3 covers 3..=5 twice
        // (overlapping windows count once), set 4 nothing; set 0 (the
        // planning windows) covers everything and is no sample.
        let w = [
            (1, 7, 2, 3),
            (0, 7, 0, 9),
            (2, 7, 2, 3),
            (3, 7, 3, 5),
            (3, 7, 4, 5),
            (5, 7, 0, 9),
            (1, 8, 8, 20),
        ];
        let p = p_active(&w, 4, 10);
        assert_eq!(p[&7], [0.0, 0.0, 0.5, 0.75, 0.25, 0.25, 0.0, 0.0, 0.0, 0.0]);
        // A window past the horizon is cut at its end.
        assert_eq!(p[&8][8..], [0.25, 0.25]);
        assert!(p_active(&w, 0, 10).is_empty());
    }
}
