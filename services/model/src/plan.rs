//! A plan: for every UAV that flies, the timed segments from take-off at its
//! start depot to landing at its end depot (see `docs/plan-format.md`).
//! Segments are contiguous in time and space; a UAV with no segments stays
//! on the ground.

use crate::ids::{PoiId, UavId};
use crate::scenario::{Scenario, Target};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub const PLAN_SCHEMA: &str = "fortune-plan";
pub const PLAN_VERSION: u32 = 1;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SegmentKind {
    /// Vertical ascent at one (x, y).
    Climb,
    /// Vertical descent at one (x, y).
    Descend,
    /// Level horizontal flight at a speed level.
    Cruise,
    /// Stationary, not sensing.
    Hover,
    /// Stationary at a PoI or alert, sensing for it.
    Collect,
}

/// One piece of flight with constant velocity between two timed points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    pub kind: SegmentKind,
    /// Start time, seconds since slot 0 began.
    pub t0: f64,
    /// End time, seconds.
    pub t1: f64,
    /// Start position (x, y, h) in metres.
    pub from: [f64; 3],
    /// End position (x, y, h) in metres.
    pub to: [f64; 3],
    /// Horizontal speed level of a cruise, m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<f64>,
    /// What a collect segment senses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<Target>,
}

impl Segment {
    pub fn duration(&self) -> f64 {
        self.t1 - self.t0
    }
    pub fn from_p(&self) -> Point3<f64> {
        Point3::new(self.from[0], self.from[1], self.from[2])
    }
    pub fn to_p(&self) -> Point3<f64> {
        Point3::new(self.to[0], self.to[1], self.to[2])
    }
    pub fn horizontal_len(&self) -> f64 {
        // Coordinates are metres within a city map: no overflow to guard
        // against, and `hypot` is several times slower.
        let (dx, dy) = (self.to[0] - self.from[0], self.to[1] - self.from[1]);
        (dx * dx + dy * dy).sqrt()
    }
    pub fn dh(&self) -> f64 {
        self.to[2] - self.from[2]
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UavPlan {
    pub uav: UavId,
    pub segments: Vec<Segment>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    pub schema: String,
    pub version: u32,
    /// Name of the scenario the plan was made for.
    pub scenario: String,
    /// Method that produced it (e.g. `es2a`).
    pub method: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    pub uavs: Vec<UavPlan>,
}

/// Why a plan file cannot be read against a scenario (bad input, exit 2),
/// as opposed to a constraint violation (see `validate`).
#[derive(Debug, Error, PartialEq)]
pub enum PlanError {
    #[error("not valid JSON for a plan at {path} (line {line}, column {column}): {msg}")]
    Parse {
        path: String,
        line: usize,
        column: usize,
        msg: String,
    },
    #[error("{path}: {msg}")]
    Invalid { path: String, msg: String },
}

fn invalid(path: impl Into<String>, msg: impl Into<String>) -> PlanError {
    PlanError::Invalid {
        path: path.into(),
        msg: msg.into(),
    }
}

impl Plan {
    pub fn new(scenario: &Scenario, method: &str, seed: Option<u64>) -> Self {
        Self {
            schema: PLAN_SCHEMA.into(),
            version: PLAN_VERSION,
            scenario: scenario.name.clone(),
            method: method.into(),
            seed,
            uavs: Vec::new(),
        }
    }

    pub fn from_json(text: &str) -> Result<Self, PlanError> {
        crate::json::from_str(text).map_err(|e| PlanError::Parse {
            path: e.path,
            line: e.line,
            column: e.column,
            msg: e.msg,
        })
    }

    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).expect("a plan always serializes");
        s.push('\n');
        s
    }

    /// Segments of one UAV (empty if it does not fly).
    pub fn segments_of(&self, uav: UavId) -> &[Segment] {
        self.uavs
            .iter()
            .find(|u| u.uav == uav)
            .map(|u| u.segments.as_slice())
            .unwrap_or(&[])
    }

    /// Structural checks against the scenario: known and unique UAV ids,
    /// finite numbers, collect segments with a known target. Physical rules
    /// are the validator's job.
    pub fn check(&self, sc: &Scenario) -> Result<(), PlanError> {
        if self.schema != PLAN_SCHEMA {
            return Err(invalid(
                "schema",
                format!("must be \"{PLAN_SCHEMA}\", got \"{}\"", self.schema),
            ));
        }
        if self.version != PLAN_VERSION {
            return Err(invalid(
                "version",
                format!(
                    "unsupported version {} (this build reads {PLAN_VERSION})",
                    self.version
                ),
            ));
        }
        let mut seen = vec![false; sc.uavs.len()];
        for (i, up) in self.uavs.iter().enumerate() {
            let u = up.uav.idx();
            if u >= sc.uavs.len() {
                return Err(invalid(
                    format!("uavs[{i}].uav"),
                    format!("unknown UAV {} (scenario has {})", up.uav, sc.uavs.len()),
                ));
            }
            if seen[u] {
                return Err(invalid(
                    format!("uavs[{i}].uav"),
                    format!("UAV {} listed twice", up.uav),
                ));
            }
            seen[u] = true;
            for (k, s) in up.segments.iter().enumerate() {
                let at = |f: &str| format!("uavs[{i}].segments[{k}].{f}");
                if !s.t0.is_finite() || !s.t1.is_finite() {
                    return Err(invalid(at("t0"), "times must be finite"));
                }
                if s.from.iter().chain(s.to.iter()).any(|v| !v.is_finite()) {
                    return Err(invalid(at("from"), "positions must be finite"));
                }
                if let Some(v) = s.speed
                    && !v.is_finite()
                {
                    return Err(invalid(at("speed"), "must be finite"));
                }
                match (s.kind, s.target) {
                    (SegmentKind::Collect, None) => {
                        return Err(invalid(at("target"), "a collect segment needs a target"));
                    }
                    (SegmentKind::Collect, Some(t)) => {
                        check_target(sc, t).map_err(|m| invalid(at("target"), m))?
                    }
                    (_, Some(_)) => {
                        return Err(invalid(at("target"), "only collect segments have a target"));
                    }
                    (_, None) => {}
                }
            }
        }
        Ok(())
    }
}

fn check_target(sc: &Scenario, t: Target) -> Result<(), String> {
    match t {
        Target::Poi(PoiId(p)) if (p as usize) < sc.pois.len() => Ok(()),
        Target::Poi(p) => Err(format!("unknown PoI {p}")),
        Target::Alert(a) if sc.alert(a).is_some() => Ok(()),
        Target::Alert(a) => Err(format!("unknown alert {a}")),
    }
}

/// Position of a target (`None`: the scenario has no such target).
pub fn target_xy(sc: &Scenario, t: Target) -> Option<[f64; 2]> {
    match t {
        Target::Poi(p) => sc.pois.get(p.idx()).map(|p| [p.x, p.y]),
        Target::Alert(a) => sc.alert(a).map(|a| [a.x, a.y]),
    }
}

/// Lowest legal sensing altitude of a target: `max(h_min, h_poi)`.
pub fn target_h_min(sc: &Scenario, t: Target) -> Option<f64> {
    let h = match t {
        Target::Poi(p) => sc.pois.get(p.idx())?.h_poi,
        Target::Alert(a) => sc.alert(a)?.h,
    };
    Some(sc.params.h_min.max(h))
}
