//! The problem instance: map, buildings, PoIs, UAVs, Type-III alerts for
//! replay and Type-II observation histories. Versioned JSON (see
//! `docs/scenario-format.md`). A scenario is checked once, at construction
//! ([`Scenario::from_json`] or [`Scenario::validate`]); everything downstream
//! may assume the invariants documented on the fields.

use crate::ids::{AlertId, Mbit, PoiId, Slot, TaskId, UavId};
use crate::limits as lim;
use crate::params::Params;
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub const SCENARIO_SCHEMA: &str = "fortune-scenario";
pub const SCENARIO_VERSION: u32 = 1;

/// Why a scenario was rejected: the JSON path of the first bad field and
/// what is wrong with it, e.g. `uavs[3].battery_j: must be > 0`.
#[derive(Debug, Error, PartialEq)]
pub enum ScenarioError {
    #[error("{path}: {msg}")]
    Invalid { path: String, msg: String },
    #[error("not valid JSON for a scenario at {path} (line {line}, column {column}): {msg}")]
    Parse {
        path: String,
        line: usize,
        column: usize,
        msg: String,
    },
}

impl ScenarioError {
    pub fn invalid(path: impl Into<String>, msg: impl Into<String>) -> Self {
        Self::Invalid {
            path: path.into(),
            msg: msg.into(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSpec {
    /// Extent along x, metres; the map is `[0, width_m] × [0, height_m]`.
    pub width_m: f64,
    pub height_m: f64,
}

/// An axis-aligned box standing on the ground.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Building {
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
    /// Roof height above ground, metres.
    pub height_m: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PoiKind {
    /// Active over the whole mission `[t0, T−1]`.
    #[serde(rename = "I")]
    TypeI,
    /// Active inside its windows only.
    #[serde(rename = "II")]
    TypeII,
}

/// One day of 5-minute counts (288 values, or fewer for the current day).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationDay {
    /// ISO date `YYYY-MM-DD`.
    pub date: String,
    /// 1 = Monday … 7 = Sunday.
    pub isoweekday: u8,
    /// Vehicles counted per 5-minute step since local midnight.
    pub counts: Vec<f64>,
}

/// The observation history of a Type-II PoI (SPEC §2): the full days before
/// the mission day, and the mission day up to the start of the horizon.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Observations {
    /// Where the counts come from (a Basel series id, or `synthetic:…`).
    pub series: String,
    /// 5-minute step of the mission day at which slot 0 starts (72 = 06:00).
    pub horizon_start_step: u32,
    /// Slots per 5-minute forecast step (5 with one-minute slots).
    pub slots_per_step: u32,
    /// Activation threshold `o*` in vehicles per 5 minutes.
    pub o_star: f64,
    /// Full history days, oldest first.
    pub days: Vec<ObservationDay>,
    /// The mission day: counts before `horizon_start_step` only.
    pub today: ObservationDay,
    /// The mission day's true counts from `horizon_start_step` on, one per
    /// forecast step of the horizon (`params.slots / slots_per_step`), for
    /// closed-loop replay. They are the ground truth the PoI's `windows`
    /// come from, so a forecaster must never read them at take-off: the
    /// count of step `k` becomes known at the end of step `k` (slot
    /// boundary `(k + 1) · slots_per_step`, see [`crate::observations`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon_counts: Option<Vec<f64>>,
}

impl Observations {
    /// Forecast steps in a horizon of `slots` slots.
    pub fn horizon_steps(&self, slots: u32) -> u32 {
        slots.div_ceil(self.slots_per_step.max(1))
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Poi {
    /// Must equal the PoI's index in `pois`.
    pub id: PoiId,
    pub kind: PoiKind,
    pub x: f64,
    pub y: f64,
    /// Lowest altitude at which this PoI may be sensed (privacy), metres.
    pub h_poi: f64,
    /// Data requirement `d_i` per task (per window for Type II), Mbit.
    pub data_mbit: f64,
    /// Base completion reward `r̃_i` per task.
    pub reward: f64,
    /// True activation windows `[start, end]` (inclusive slots), Type II only,
    /// sorted and disjoint.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub windows: Vec<[u32; 2]>,
    /// Observation history, Type II only (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observations: Option<Observations>,
}

/// A Type-III emergency, known only from slot `start` on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Alert {
    pub id: AlertId,
    pub x: f64,
    pub y: f64,
    /// Lowest sensing altitude, metres.
    pub h: f64,
    /// First active slot (the slot the alert appears in).
    pub start: u32,
    /// Last active slot (inclusive).
    pub end: u32,
    pub data_mbit: f64,
    pub reward: f64,
}

impl Scenario {
    /// The alert with id `id` (ids are usually positions; any increasing
    /// ids work).
    pub fn alert(&self, id: AlertId) -> Option<&Alert> {
        match self.alerts.get(id.idx()) {
            Some(a) if a.id == id => Some(a),
            _ => self.alerts.iter().find(|a| a.id == id),
        }
    }
}

impl Alert {
    /// The slot boundary at which the ground station decides this alert: the
    /// slot it appears in, or take-off for alerts announced before it. Every
    /// driver, service and client uses this one rule.
    pub fn due_slot(&self, t0: u32) -> u32 {
        self.start.max(t0)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Uav {
    /// Must equal the UAV's index in `uavs`.
    pub id: UavId,
    /// Take-off depot (x, y) on the ground.
    pub start: [f64; 2],
    /// Landing depot (x, y) on the ground.
    pub end: [f64; 2],
    /// Battery at take-off `e+`, joules.
    pub battery_j: f64,
    /// Data collected per whole collecting slot `d_m`, Mbit.
    pub data_rate_mbit: f64,
    /// Sensing capability `ρ_m`.
    pub rho: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub schema: String,
    pub version: u32,
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    #[serde(default)]
    pub params: Params,
    pub map: MapSpec,
    pub buildings: Vec<Building>,
    pub pois: Vec<Poi>,
    pub uavs: Vec<Uav>,
    #[serde(default)]
    pub alerts: Vec<Alert>,
}

/// What a task is attached to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Target {
    Poi(PoiId),
    Alert(AlertId),
}

/// The type of a task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum TaskKind {
    #[serde(rename = "I")]
    TypeI,
    #[serde(rename = "II")]
    TypeII,
    #[serde(rename = "III")]
    TypeIII,
}

/// A task: one PoI window (Type II), one Type-I PoI, or one alert.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Task {
    pub id: TaskId,
    pub kind: TaskKind,
    pub target: Target,
    /// Inclusive slot window.
    pub start: Slot,
    pub end: Slot,
    pub data: Mbit,
    pub reward: f64,
    pub x: f64,
    pub y: f64,
    /// Lowest legal collection altitude `max(h_min, h_poi)`.
    pub h_collect_min: f64,
}

impl Task {
    pub fn contains(&self, slot: u32) -> bool {
        self.start.0 <= slot && slot <= self.end.0
    }
}

impl Scenario {
    /// Parse and check a scenario file. Errors name the JSON path.
    pub fn from_json(text: &str) -> Result<Self, ScenarioError> {
        let sc: Scenario = crate::json::from_str(text).map_err(|e| ScenarioError::Parse {
            path: e.path,
            line: e.line,
            column: e.column,
            msg: e.msg,
        })?;
        sc.validate()?;
        Ok(sc)
    }

    /// Pretty JSON; generation is deterministic, so the same scenario gives
    /// the same bytes.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a scenario always serializes");
        s.push('\n');
        s
    }

    /// The offline tasks on the scenario's *true* windows: one per Type-I PoI
    /// (over `[t0, T−1]`) and one per Type-II window, in PoI order.
    pub fn offline_tasks(&self) -> Vec<Task> {
        let mut windows = Vec::with_capacity(self.pois.len());
        for poi in &self.pois {
            match poi.kind {
                PoiKind::TypeI => {
                    windows.push((poi.id, vec![[self.params.t0, self.params.slots - 1]]))
                }
                PoiKind::TypeII => windows.push((poi.id, poi.windows.clone())),
            }
        }
        self.tasks_with_windows(&windows)
    }

    /// Offline tasks with the Type-II windows replaced (e.g. by forecast
    /// windows): every Type-I PoI over `[t0, T−1]`, and for every Type-II PoI
    /// the windows `windows` gives it (none if it is not listed), in PoI
    /// order. Windows are clipped to `[t0, T−1]` and dropped when nothing is
    /// left.
    pub fn tasks_with_windows(&self, windows: &[(PoiId, Vec<[u32; 2]>)]) -> Vec<Task> {
        let p = &self.params;
        let last = p.slots - 1;
        let mut tasks = Vec::new();
        for poi in &self.pois {
            let hc = p.h_min.max(poi.h_poi);
            let list: Vec<[u32; 2]> = match poi.kind {
                PoiKind::TypeI => vec![[p.t0, last]],
                PoiKind::TypeII => windows
                    .iter()
                    .filter(|(id, _)| *id == poi.id)
                    .flat_map(|(_, w)| w.iter().copied())
                    .collect(),
            };
            for [s, e] in list {
                let s = s.max(p.t0);
                let e = e.min(last);
                if s > e {
                    continue;
                }
                tasks.push(Task {
                    id: TaskId(tasks.len() as u32),
                    kind: match poi.kind {
                        PoiKind::TypeI => TaskKind::TypeI,
                        PoiKind::TypeII => TaskKind::TypeII,
                    },
                    target: Target::Poi(poi.id),
                    start: Slot(s),
                    end: Slot(e),
                    data: Mbit(poi.data_mbit),
                    reward: poi.reward,
                    x: poi.x,
                    y: poi.y,
                    h_collect_min: hc,
                });
            }
        }
        tasks
    }

    /// The Type-III tasks, one per alert, numbered after `first_id`.
    pub fn alert_task(&self, alert: &Alert, id: TaskId) -> Task {
        Task {
            id,
            kind: TaskKind::TypeIII,
            target: Target::Alert(alert.id),
            start: Slot(alert.start),
            end: Slot(alert.end),
            data: Mbit(alert.data_mbit),
            reward: alert.reward,
            x: alert.x,
            y: alert.y,
            h_collect_min: self.params.h_min.max(alert.h),
        }
    }

    /// Whether (x, y) lies strictly inside a building footprint inflated by
    /// `delta_safe` (then no UAV may be there below that building's top).
    pub fn inside_inflated_footprint(&self, x: f64, y: f64) -> Option<usize> {
        let d = self.params.delta_safe;
        self.buildings
            .iter()
            .position(|b| x > b.x_min - d && x < b.x_max + d && y > b.y_min - d && y < b.y_max + d)
    }

    /// Check every invariant; the first violation is returned with its path.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.schema != SCENARIO_SCHEMA {
            return Err(bad(
                "schema",
                format!("must be \"{SCENARIO_SCHEMA}\", got \"{}\"", self.schema),
            ));
        }
        if self.version != SCENARIO_VERSION {
            return Err(bad(
                "version",
                format!(
                    "unsupported version {} (this build reads {SCENARIO_VERSION})",
                    self.version
                ),
            ));
        }
        self.validate_params()?;
        let p = &self.params;
        short("name", &self.name)?;
        if let Some(preset) = &self.preset {
            short("preset", preset)?;
        }
        let (w, h) = (self.map.width_m, self.map.height_m);
        positive("map.width_m", w)?;
        positive("map.height_m", h)?;
        if w > lim::MAX_MAP_M || h > lim::MAX_MAP_M {
            return Err(bad("map", "larger than 1000 km"));
        }
        at_most("buildings", self.buildings.len(), lim::MAX_BUILDINGS)?;
        at_most("pois", self.pois.len(), lim::MAX_POIS)?;
        at_most("uavs", self.uavs.len(), lim::MAX_UAVS)?;
        at_most("alerts", self.alerts.len(), lim::MAX_ALERTS)?;
        for (i, b) in self.buildings.iter().enumerate() {
            let at = |f: &str| format!("buildings[{i}].{f}");
            for (f, v) in [
                ("x_min", b.x_min),
                ("y_min", b.y_min),
                ("x_max", b.x_max),
                ("y_max", b.y_max),
            ] {
                finite(&at(f), v)?;
            }
            in_range(
                &at("height_m"),
                b.height_m,
                f64::MIN_POSITIVE,
                lim::MAX_MAP_M,
            )?;
            if b.x_max <= b.x_min {
                return Err(bad(
                    at("x_max"),
                    format!("must be > x_min ({} <= {})", b.x_max, b.x_min),
                ));
            }
            if b.y_max <= b.y_min {
                return Err(bad(
                    at("y_max"),
                    format!("must be > y_min ({} <= {})", b.y_max, b.y_min),
                ));
            }
            if b.x_min < 0.0 || b.y_min < 0.0 || b.x_max > w || b.y_max > h {
                return Err(bad(at("x_min"), "building outside the map"));
            }
        }
        let horizon = p.slots;
        for (i, poi) in self.pois.iter().enumerate() {
            let at = |f: &str| format!("pois[{i}].{f}");
            if poi.id.idx() != i {
                return Err(bad(
                    at("id"),
                    format!("must equal its index {i}, got {}", poi.id),
                ));
            }
            in_map(&at("x"), poi.x, w)?;
            in_map(&at("y"), poi.y, h)?;
            finite(&at("h_poi"), poi.h_poi)?;
            if poi.h_poi < 0.0 || poi.h_poi > p.h_max {
                return Err(bad(
                    at("h_poi"),
                    format!("must be in [0, h_max = {}], got {}", p.h_max, poi.h_poi),
                ));
            }
            data(&at("data_mbit"), poi.data_mbit)?;
            weight(&at("reward"), poi.reward)?;
            if let Some(b) = self.inside_inflated_footprint(poi.x, poi.y) {
                return Err(bad(
                    at("x"),
                    format!(
                        "PoI ({}, {}) is inside building {b} (inflated by delta_safe)",
                        poi.x, poi.y
                    ),
                ));
            }
            match poi.kind {
                PoiKind::TypeI => {
                    if !poi.windows.is_empty() {
                        return Err(bad(
                            at("windows"),
                            "a Type-I PoI has no windows (active all mission)",
                        ));
                    }
                    if poi.observations.is_some() {
                        return Err(bad(
                            at("observations"),
                            "only Type-II PoIs carry observations",
                        ));
                    }
                }
                PoiKind::TypeII => {
                    at_most(&at("windows"), poi.windows.len(), lim::MAX_WINDOWS)?;
                    let mut prev_end: Option<u32> = None;
                    for (k, [s, e]) in poi.windows.iter().copied().enumerate() {
                        let wat = format!("pois[{i}].windows[{k}]");
                        if s > e {
                            return Err(bad(wat, format!("start {s} after end {e}")));
                        }
                        if e >= horizon {
                            return Err(bad(
                                wat,
                                format!("end {e} outside the horizon 0..{}", horizon - 1),
                            ));
                        }
                        if let Some(pe) = prev_end
                            && s <= pe
                        {
                            return Err(bad(wat, "windows must be sorted and disjoint"));
                        }
                        prev_end = Some(e);
                    }
                    if let Some(obs) = &poi.observations {
                        validate_observations(&at("observations"), obs)?;
                        if let Some(counts) = &obs.horizon_counts {
                            validate_replay(i, poi, obs, counts, horizon)?;
                        }
                    }
                }
            }
        }
        if self.uavs.is_empty() {
            return Err(bad("uavs", "at least one UAV is needed"));
        }
        for (i, u) in self.uavs.iter().enumerate() {
            let at = |f: &str| format!("uavs[{i}].{f}");
            if u.id.idx() != i {
                return Err(bad(
                    at("id"),
                    format!("must equal its index {i}, got {}", u.id),
                ));
            }
            for (f, pt) in [("start", u.start), ("end", u.end)] {
                in_map(&format!("uavs[{i}].{f}[0]"), pt[0], w)?;
                in_map(&format!("uavs[{i}].{f}[1]"), pt[1], h)?;
                if let Some(b) = self.inside_inflated_footprint(pt[0], pt[1]) {
                    return Err(bad(
                        at(f),
                        format!("depot is inside building {b} (inflated by delta_safe)"),
                    ));
                }
            }
            in_range(
                &at("battery_j"),
                u.battery_j,
                f64::MIN_POSITIVE,
                lim::MAX_BATTERY_J,
            )?;
            in_range(
                &at("data_rate_mbit"),
                u.data_rate_mbit,
                lim::MIN_DATA_RATE_MBIT,
                lim::MAX_DATA_MBIT,
            )?;
            in_range(&at("rho"), u.rho, f64::MIN_POSITIVE, lim::MAX_WEIGHT)?;
        }
        for (i, a) in self.alerts.iter().enumerate() {
            let at = |f: &str| format!("alerts[{i}].{f}");
            // Alerts are referred to by id (a live stream need not number
            // them from 0 without gaps); increasing ids keep them unique.
            if let Some(prev) = i.checked_sub(1).map(|j| self.alerts[j].id)
                && a.id <= prev
            {
                return Err(bad(
                    at("id"),
                    format!(
                        "must be greater than the previous alert's id {prev}, got {}",
                        a.id
                    ),
                ));
            }
            in_map(&at("x"), a.x, w)?;
            in_map(&at("y"), a.y, h)?;
            finite(&at("h"), a.h)?;
            if a.h < 0.0 || a.h > p.h_max {
                return Err(bad(
                    at("h"),
                    format!("must be in [0, h_max = {}], got {}", p.h_max, a.h),
                ));
            }
            if a.start > a.end {
                return Err(bad(
                    at("end"),
                    format!("end {} before start {}", a.end, a.start),
                ));
            }
            if a.end >= horizon {
                return Err(bad(
                    at("end"),
                    format!("end {} outside the horizon 0..{}", a.end, horizon - 1),
                ));
            }
            data(&at("data_mbit"), a.data_mbit)?;
            weight(&at("reward"), a.reward)?;
            if let Some(b) = self.inside_inflated_footprint(a.x, a.y) {
                return Err(bad(
                    at("x"),
                    format!("alert is inside building {b} (inflated by delta_safe)"),
                ));
            }
        }
        Ok(())
    }

    fn validate_params(&self) -> Result<(), ScenarioError> {
        let p = &self.params;
        if p.slots == 0 || p.slots > lim::MAX_SLOTS {
            return Err(bad(
                "params.slots",
                format!("must be in 1..={}, got {}", lim::MAX_SLOTS, p.slots),
            ));
        }
        in_range("params.dt_s", p.dt_s, lim::DT_S.0, lim::DT_S.1)?;
        if p.t0 >= p.slots {
            return Err(bad(
                "params.t0",
                format!("must be < slots ({}), got {}", p.slots, p.t0),
            ));
        }
        in_range(
            "params.h_min",
            p.h_min,
            f64::MIN_POSITIVE,
            lim::MAX_ALTITUDE_M,
        )?;
        in_range(
            "params.h_max",
            p.h_max,
            f64::MIN_POSITIVE,
            lim::MAX_ALTITUDE_M,
        )?;
        if p.h_max <= p.h_min {
            return Err(bad("params.h_max", "must be > h_min"));
        }
        in_range("params.delta_safe", p.delta_safe, 0.0, lim::MAX_MAP_M)?;
        if p.speeds.is_empty() {
            return Err(bad("params.speeds", "needs at least one speed level"));
        }
        at_most("params.speeds", p.speeds.len(), lim::MAX_SPEED_LEVELS)?;
        for (k, v) in p.speeds.iter().enumerate() {
            let (lo, hi) = lim::SPEED_M_S;
            in_range(&format!("params.speeds[{k}]"), *v, lo, hi)?;
        }
        let (lo, hi) = lim::V_VERTICAL_M_S;
        in_range("params.v_vertical", p.v_vertical, lo, hi)?;
        let (lo, hi) = lim::MAX_DV_M_S;
        in_range("params.max_dv_xy", p.max_dv_xy, lo, hi)?;
        in_range("params.max_dv_h", p.max_dv_h, lo, hi)?;
        let m = &p.power;
        let (lo, hi) = lim::POWER_COEF;
        for (f, v) in [
            ("p0_w", m.p0_w),
            ("pi_w", m.pi_w),
            ("u_tip", m.u_tip),
            ("v0", m.v0),
            ("mass_kg", m.mass_kg),
            ("g", m.g),
            ("eta", m.eta),
        ] {
            in_range(&format!("params.power.{f}"), v, lo, hi)?;
        }
        for (f, v) in [
            ("d0", m.d0),
            ("rho_air", m.rho_air),
            ("solidity", m.solidity),
            ("disc_area", m.disc_area),
        ] {
            in_range(&format!("params.power.{f}"), v, 0.0, hi)?;
        }
        in_range("params.kappa_q", p.kappa_q, 0.0, lim::MAX_SHAPE)?;
        weight("params.delta_r", p.delta_r)?;
        weight("params.eco_eps", p.eco_eps)?;
        in_range(
            "params.eco_lambda",
            p.eco_lambda,
            1.0 / lim::MAX_SHAPE,
            lim::MAX_SHAPE,
        )?;
        in_range("params.eco_h0", p.eco_h0, -lim::MAX_SHAPE, lim::MAX_SHAPE)?;
        if !(p.eco_escape_frac > 0.0 && p.eco_escape_frac < 0.5) {
            return Err(bad("params.eco_escape_frac", "must be in (0, 0.5)"));
        }
        if p.s_max > lim::MAX_S_MAX {
            return Err(bad(
                "params.s_max",
                format!("must be at most {}, got {}", lim::MAX_S_MAX, p.s_max),
            ));
        }
        in_range(
            "params.risk_lambda",
            p.risk_lambda,
            f64::MIN_POSITIVE,
            lim::MAX_SHAPE,
        )?;
        if !(p.theta_max >= 0.0 && p.theta_max < 1.0) {
            return Err(bad("params.theta_max", "must be in [0, 1)"));
        }
        weight("params.gamma1", p.gamma1)?;
        weight("params.gamma2_per_kj", p.gamma2_per_kj)?;
        weight("params.omega", p.omega)?;
        in_range(
            "params.collect_tolerance_m",
            p.collect_tolerance_m,
            f64::MIN_POSITIVE,
            lim::MAX_MAP_M,
        )?;
        in_range(
            "params.collect_search_step_m",
            p.collect_search_step_m,
            lim::MIN_SEARCH_STEP_M,
            lim::MAX_ALTITUDE_M,
        )?;
        let points = (p.h_max - p.h_min) / p.collect_search_step_m;
        if points > lim::MAX_SEARCH_POINTS {
            return Err(bad(
                "params.collect_search_step_m",
                format!(
                    "the collection-altitude search would try (h_max − h_min) / step = {points:.0} altitudes, more than {:.0}",
                    lim::MAX_SEARCH_POINTS
                ),
            ));
        }
        Ok(())
    }

    /// Number of offline (Type I + II) tasks on the true windows.
    pub fn n_offline_tasks(&self) -> usize {
        self.offline_tasks().len()
    }
}

fn validate_observations(at: &str, obs: &Observations) -> Result<(), ScenarioError> {
    short(&format!("{at}.series"), &obs.series)?;
    in_range(&format!("{at}.o_star"), obs.o_star, 0.0, lim::MAX_COUNT)?;
    if obs.slots_per_step == 0 || obs.slots_per_step > lim::MAX_SLOTS {
        return Err(bad(
            format!("{at}.slots_per_step"),
            format!("must be in 1..={}", lim::MAX_SLOTS),
        ));
    }
    at_most(&format!("{at}.days"), obs.days.len(), lim::MAX_HISTORY_DAYS)?;
    if obs.horizon_start_step >= 288 {
        return Err(bad(format!("{at}.horizon_start_step"), "must be < 288"));
    }
    for (d, day) in obs.days.iter().enumerate() {
        let dat = format!("{at}.days[{d}]");
        if day.counts.len() != 288 {
            return Err(bad(
                format!("{dat}.counts"),
                format!("must hold 288 values, got {}", day.counts.len()),
            ));
        }
        check_day(&dat, day)?;
    }
    let tat = format!("{at}.today");
    if day_len_ok(&obs.today, obs.horizon_start_step as usize) {
        check_day(&tat, &obs.today)?;
    } else {
        return Err(bad(
            format!("{tat}.counts"),
            format!(
                "must hold the {} values before the horizon start, got {}",
                obs.horizon_start_step,
                obs.today.counts.len()
            ),
        ));
    }
    Ok(())
}

/// The replayed counts of PoI `i` must cover the horizon and be the truth
/// its windows were made from: a closed-loop run that replays counts which
/// contradict the windows it is scored on would measure nothing.
fn validate_replay(
    i: usize,
    poi: &Poi,
    obs: &Observations,
    counts: &[f64],
    slots: u32,
) -> Result<(), ScenarioError> {
    let at = format!("pois[{i}].observations.horizon_counts");
    let k = obs.slots_per_step;
    if !slots.is_multiple_of(k) {
        return Err(bad(
            at,
            format!("replay needs params.slots ({slots}) to be a multiple of slots_per_step ({k})"),
        ));
    }
    let steps = (slots / k) as usize;
    if counts.len() != steps {
        return Err(bad(
            at,
            format!(
                "must hold one count per forecast step of the horizon ({slots} slots / {k} = {steps}), got {}",
                counts.len()
            ),
        ));
    }
    let day_end = obs.horizon_start_step as usize + steps;
    if day_end > crate::flows::STEPS_PER_DAY {
        return Err(bad(
            at,
            format!(
                "steps {}..{day_end} run past the end of the mission day ({} steps)",
                obs.horizon_start_step,
                crate::flows::STEPS_PER_DAY
            ),
        ));
    }
    for (s, c) in counts.iter().enumerate() {
        if !c.is_finite() || *c < 0.0 {
            return Err(bad(
                format!("{at}[{s}]"),
                format!("must be a finite count >= 0, got {c}"),
            ));
        }
        if *c > lim::MAX_COUNT {
            return Err(bad(
                format!("{at}[{s}]"),
                format!("must be at most {:e}, got {c:e}", lim::MAX_COUNT),
            ));
        }
    }
    let replayed =
        crate::flows::steps_to_slots(&crate::flows::active_windows(counts, obs.o_star), k);
    if replayed != poi.windows {
        return Err(bad(
            at,
            format!(
                "PoI {}: the replayed counts give the windows {replayed:?} (o* = {}), but its windows are {:?}",
                poi.id, obs.o_star, poi.windows
            ),
        ));
    }
    Ok(())
}

fn day_len_ok(day: &ObservationDay, n: usize) -> bool {
    day.counts.len() == n
}

fn check_day(at: &str, day: &ObservationDay) -> Result<(), ScenarioError> {
    short(&format!("{at}.date"), &day.date)?;
    if !(1..=7).contains(&day.isoweekday) {
        return Err(ScenarioError::invalid(
            format!("{at}.isoweekday"),
            "must be 1..=7",
        ));
    }
    for (k, c) in day.counts.iter().enumerate() {
        if !c.is_finite() || *c < 0.0 {
            return Err(ScenarioError::invalid(
                format!("{at}.counts[{k}]"),
                format!("must be a finite count >= 0, got {c}"),
            ));
        }
        if *c > lim::MAX_COUNT {
            return Err(ScenarioError::invalid(
                format!("{at}.counts[{k}]"),
                format!("must be at most {:e}, got {c:e}", lim::MAX_COUNT),
            ));
        }
    }
    Ok(())
}

fn finite(path: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            path,
            format!("must be finite, got {v}"),
        ))
    }
}

fn positive(path: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            path,
            format!("must be > 0, got {v}"),
        ))
    }
}

/// `lo <= v <= hi` (and finite). The message gives the range so that a
/// refused extreme value says what would be accepted.
fn in_range(path: &str, v: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= lo && v <= hi {
        return Ok(());
    }
    let msg = if lo == f64::MIN_POSITIVE {
        format!("must be > 0 and at most {hi:e}, got {v:e}")
    } else {
        format!("must be in [{lo:e}, {hi:e}], got {v:e}")
    };
    Err(ScenarioError::invalid(path, msg))
}

/// A reward, weight or cost coefficient: `0 <= v <= MAX_WEIGHT`.
fn weight(path: &str, v: f64) -> Result<(), ScenarioError> {
    in_range(path, v, 0.0, lim::MAX_WEIGHT)
}

/// A data requirement: `0 < v <= MAX_DATA_MBIT`.
fn data(path: &str, v: f64) -> Result<(), ScenarioError> {
    in_range(path, v, f64::MIN_POSITIVE, lim::MAX_DATA_MBIT)
}

fn at_most(path: &str, n: usize, max: usize) -> Result<(), ScenarioError> {
    if n <= max {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            path,
            format!("at most {max} entries, got {n}"),
        ))
    }
}

fn short(path: &str, s: &str) -> Result<(), ScenarioError> {
    if s.len() <= lim::MAX_NAME_LEN {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            path,
            format!("at most {} bytes, got {}", lim::MAX_NAME_LEN, s.len()),
        ))
    }
}

fn in_map(path: &str, v: f64, extent: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && (0.0..=extent).contains(&v) {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            path,
            format!("must be inside the map [0, {extent}], got {v}"),
        ))
    }
}

fn bad(path: impl Into<String>, msg: impl Into<String>) -> ScenarioError {
    ScenarioError::invalid(path, msg)
}

#[cfg(test)]
mod alert_id_tests {
    use super::*;
    use crate::plan::{Plan, Segment, SegmentKind, UavPlan};
    use crate::presets::{Preset, generate};

    /// Alerts are looked up by id: a stream with gaps is a valid scenario,
    /// and ids must increase.
    #[test]
    fn alert_ids_may_have_gaps_but_must_increase() {
        let mut sc = generate(Preset::S1, 1, None).unwrap();
        assert!(sc.alerts.len() > 3);
        for (i, a) in sc.alerts.iter_mut().enumerate() {
            a.id = AlertId(2 * i as u32);
        }
        sc.validate().unwrap();
        assert_eq!(sc.alert(AlertId(4)).map(|a| a.id), Some(AlertId(4)));
        assert_eq!(sc.alert(AlertId(4)), Some(&sc.alerts[2]));
        assert!(sc.alert(AlertId(3)).is_none());
        sc.alerts.swap(1, 2);
        let e = sc.validate().unwrap_err().to_string();
        assert!(e.contains("alerts[2].id"), "{e}");
    }

    /// A plan that collects for an alert the scenario does not have (a
    /// mission scored without a malformed alert) is a violation and earns
    /// nothing; it never panics the evaluator or the validator.
    #[test]
    fn collecting_for_an_unknown_alert_is_a_violation_not_a_panic() {
        let sc = generate(Preset::S1, 1, None).unwrap();
        let dt = sc.params.dt_s;
        let at = [100.0, 100.0, 80.0];
        let mut plan = Plan::new(&sc, "test", None);
        plan.uavs.push(UavPlan {
            uav: UavId(0),
            segments: vec![Segment {
                kind: SegmentKind::Collect,
                t0: 10.0 * dt,
                t1: 11.0 * dt,
                from: at,
                to: at,
                speed: None,
                target: Some(crate::Target::Alert(AlertId(9_999))),
            }],
        });
        let v = crate::validate::validate(&sc, &plan);
        assert!(
            v.iter().any(|v| v.to_string().contains("does not have")),
            "{v:?}"
        );
        let ev = crate::evaluate::evaluate(&sc, &plan);
        assert_eq!(ev.completed_type_iii, 0);
    }
}

#[cfg(test)]
mod replay_tests {
    use super::*;
    use crate::presets::{Preset, generate};

    fn city() -> Scenario {
        generate(Preset::City, 1, None).unwrap()
    }

    /// The first Type-II PoI that has a window (so a change of its counts
    /// can contradict it) and its index.
    fn poi_with_window(sc: &mut Scenario) -> (usize, &mut Poi) {
        sc.pois
            .iter_mut()
            .enumerate()
            .find(|(_, q)| q.kind == PoiKind::TypeII && !q.windows.is_empty())
            .unwrap()
    }

    fn replay(q: &mut Poi) -> &mut Vec<f64> {
        q.observations
            .as_mut()
            .unwrap()
            .horizon_counts
            .as_mut()
            .unwrap()
    }

    fn err(sc: &Scenario) -> String {
        sc.validate().unwrap_err().to_string()
    }

    #[test]
    fn a_file_without_replay_counts_stays_valid_and_round_trips() {
        let mut sc = city();
        sc.validate().unwrap();
        let text = sc.to_json();
        assert_eq!(Scenario::from_json(&text).unwrap(), sc);
        for q in &mut sc.pois {
            if let Some(o) = q.observations.as_mut() {
                o.horizon_counts = None;
            }
        }
        let text = sc.to_json();
        assert!(!text.contains("horizon_counts"), "skipped when absent");
        assert_eq!(Scenario::from_json(&text).unwrap(), sc);
    }

    #[test]
    fn replay_counts_must_cover_the_horizon() {
        let mut sc = city();
        let (i, q) = poi_with_window(&mut sc);
        replay(q).pop();
        let e = err(&sc);
        assert!(
            e.starts_with(&format!("pois[{i}].observations.horizon_counts:"))
                && e.contains("(200 slots / 5 = 40), got 39"),
            "{e}"
        );
        let mut sc = city();
        let (_, q) = poi_with_window(&mut sc);
        replay(q).push(0.0);
        assert!(err(&sc).contains("got 41"));
    }

    #[test]
    fn replay_counts_must_be_finite_and_non_negative() {
        for (v, shown) in [(f64::NAN, "NaN"), (f64::INFINITY, "inf"), (-1.0, "-1")] {
            let mut sc = city();
            let (i, q) = poi_with_window(&mut sc);
            replay(q)[7] = v;
            let e = err(&sc);
            assert_eq!(
                e,
                format!(
                    "pois[{i}].observations.horizon_counts[7]: must be a finite count >= 0, got {shown}"
                )
            );
        }
    }

    #[test]
    fn replay_counts_that_contradict_the_windows_are_rejected_naming_the_poi() {
        let mut sc = city();
        let (i, q) = poi_with_window(&mut sc);
        let id = q.id;
        // Silence the first window's steps: the truth no longer has it.
        let [s, e] = q.windows[0];
        let k = q.observations.as_ref().unwrap().slots_per_step;
        for step in s / k..=e / k {
            replay(q)[step as usize] = 0.0;
        }
        let msg = err(&sc);
        assert!(
            msg.starts_with(&format!(
                "pois[{i}].observations.horizon_counts: PoI {id}: the replayed counts give the windows"
            )),
            "{msg}"
        );
        // The windows alone changed: equally a contradiction.
        let mut sc = city();
        let (_, q) = poi_with_window(&mut sc);
        q.windows.remove(0);
        assert!(err(&sc).contains("but its windows are"));
    }

    #[test]
    fn replay_needs_whole_steps_inside_the_mission_day() {
        let mut sc = city();
        sc.params.slots = 199;
        assert!(
            err(&sc).contains("to be a multiple of slots_per_step (5)"),
            "{}",
            err(&sc)
        );
        let mut sc = city();
        let (_, q) = poi_with_window(&mut sc);
        let o = q.observations.as_mut().unwrap();
        o.horizon_start_step = 260;
        o.today.counts = vec![0.0; 260];
        let e = err(&sc);
        assert!(e.contains("run past the end of the mission day"), "{e}");
    }
}
