//! The messages on the wire. Every type is `#[repr(C)]`, self-contained (no
//! pointers) and `ZeroCopySend`, so a sample in shared memory is read in
//! place by every subscriber. Enumerations travel as `u32` codes with named
//! constants: an unknown code from a newer peer is then a value to report,
//! not undefined behaviour.

use iceoryx2::prelude::ZeroCopySend;

/// Bumped whenever the meaning of a field changes. iceoryx2 already refuses
/// to connect ports whose types differ in name, size or alignment; this
/// catches the same layout with different semantics.
pub const SCHEMA_VERSION: u32 = 5;

/// Largest cooperative group a decision or path update can name. Scenarios
/// with `max_collectors` above it are refused by the services at start.
pub const MAX_GROUP: usize = 16;

/// Who sent a message (`Header::sender`).
pub mod role {
    pub const FORECAST: u32 = 1;
    pub const PLAN: u32 = 2;
    pub const ADJUST: u32 = 3;
    pub const FLEET: u32 = 4;
    pub const INJECT: u32 = 5;
    pub const MONITOR: u32 = 6;
    pub const SUPERVISOR: u32 = 7;

    pub fn name(r: u32) -> &'static str {
        match r {
            FORECAST => "forecast",
            PLAN => "plan",
            ADJUST => "adjust",
            FLEET => "fleet",
            INJECT => "inject",
            MONITOR => "monitor",
            SUPERVISOR => "supervisor",
            _ => "unknown",
        }
    }
}

/// Common to every message.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::Header")]
pub struct Header {
    pub schema: u32,
    /// A [`role`] code.
    pub sender: u32,
    /// The sender's process id: a restarted service is a new instance.
    pub instance: u32,
    /// Which of the process's publishers sent it (one process may publish
    /// on a topic through several): with `sender` and `instance` it names
    /// the sequence `seq` counts in, so a receiver can refuse a replay.
    pub port: u32,
    /// Per publisher, from 1, without gaps.
    pub seq: u64,
    /// CLOCK_MONOTONIC at send, ns.
    pub sent_ns: u64,
}

impl Header {
    pub fn schema_ok(&self) -> bool {
        self.schema == SCHEMA_VERSION
    }
}

/// Optional f64 on the wire: NaN stands for "none" (never a valid value of
/// the fields that use it).
pub fn opt_to_wire(v: Option<f64>) -> f64 {
    v.unwrap_or(f64::NAN)
}

pub fn opt_from_wire(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

/// A Type-III alert (`kind == ALERT`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::AlertMsg")]
pub struct AlertMsg {
    pub header: Header,
    pub id: u32,
    /// First and last slot of its window.
    pub start: u32,
    pub end: u32,
    pub reserved: u32,
    pub x: f64,
    pub y: f64,
    pub h: f64,
    pub data_mbit: f64,
    pub reward: f64,
}

/// One live 5-minute count of a Type-II PoI (closed loop, SPEC §7): the
/// count of forecast step `step` of the horizon (0 = the step that starts at
/// slot 0), published at the end of that step, slot boundary
/// `(step + 1) · slots_per_step` (take-off for the steps that ended before
/// it). Receivers check it with `fortune_model::observations::
/// check_observation` and log what they refuse.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::ObservationMsg")]
pub struct ObservationMsg {
    pub header: Header,
    /// PoI id (its index in the scenario).
    pub poi: u32,
    /// Forecast step of the horizon whose count this is.
    pub step: u32,
    /// The slot boundary it was published for.
    pub slot: u32,
    pub reserved: u32,
    /// Vehicles counted in the step.
    pub count: f64,
    /// FNV-1a of the scenario file the count belongs to (0: not given, e.g.
    /// a user's own counter), so a receiver can refuse another city's.
    pub scenario_hash: u64,
}

/// Rejection reasons of an [`DecisionMsg`]; 0 means accepted.
pub mod reason {
    pub const ACCEPTED: u32 = 0;
    pub const NOT_FINITE: u32 = 1;
    pub const OUT_OF_MAP: u32 = 2;
    pub const END_BEFORE_START: u32 = 3;
    pub const WINDOW_PAST: u32 = 4;
    pub const INSIDE_BUILDING: u32 = 5;
    pub const BAD_VALUE: u32 = 6;
    pub const DISABLED: u32 = 7;
    pub const NO_FEASIBLE_UAV: u32 = 8;
    pub const NO_COVERING_GROUP: u32 = 9;
    pub const NOT_WORTH_IT: u32 = 10;
    /// The alert's header carries another schema version.
    pub const SCHEMA_MISMATCH: u32 = 11;
    /// The same id was decided before for an alert with other contents.
    pub const ID_CONFLICT: u32 = 12;

    pub fn name(code: u32) -> &'static str {
        match code {
            ACCEPTED => "accepted",
            NOT_FINITE => "not_finite",
            OUT_OF_MAP => "out_of_map",
            END_BEFORE_START => "end_before_start",
            WINDOW_PAST => "window_past",
            INSIDE_BUILDING => "inside_building",
            BAD_VALUE => "bad_value",
            DISABLED => "disabled",
            NO_FEASIBLE_UAV => "no_feasible_uav",
            NO_COVERING_GROUP => "no_covering_group",
            NOT_WORTH_IT => "not_worth_it",
            SCHEMA_MISMATCH => "schema_mismatch",
            ID_CONFLICT => "id_conflict",
            _ => "unknown",
        }
    }
}

/// The adjuster's answer to one alert.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::DecisionMsg")]
pub struct DecisionMsg {
    pub header: Header,
    pub alert: u32,
    /// The slot boundary at which it takes effect.
    pub slot: u32,
    /// A [`reason`] code (0: accepted).
    pub code: u32,
    pub n_group: u32,
    pub group: [u32; MAX_GROUP],
    /// Net benefit ΔJ of the chosen group; NaN when none was computed.
    pub delta_j: f64,
    /// Time spent deciding, ns (excludes transport).
    pub compute_ns: u64,
    /// CLOCK_MONOTONIC at which the adjuster took the alert off the wire
    /// (0: not known, e.g. a refusal), ns.
    pub received_ns: u64,
    /// From then until its decision started (waiting behind other alerts
    /// or for its boundary's close), ns.
    pub queued_ns: u64,
    /// The alert's `Header::sent_ns` and `seq`, echoed for latency.
    pub alert_sent_ns: u64,
    pub alert_seq: u64,
    /// 1 when this repeats an earlier decision (a re-sent alert).
    pub repeat: u32,
    /// 1 when the alert was refused on the wire (another schema, an id
    /// already taken, a malformed alert): the sender learns why, but the
    /// alert never reached the mission, and the mission's other
    /// participants ignore this answer.
    pub refused_on_wire: u32,
}

impl DecisionMsg {
    pub fn accepted(&self) -> bool {
        self.code == reason::ACCEPTED
    }
    pub fn group(&self) -> &[u32] {
        &self.group[..(self.n_group as usize).min(MAX_GROUP)]
    }
}

/// What a UAV does (`UavStateMsg::activity`).
pub mod activity {
    pub const GROUND: u32 = 0;
    pub const CLIMB: u32 = 1;
    pub const DESCEND: u32 = 2;
    pub const CRUISE: u32 = 3;
    pub const HOVER: u32 = 4;
    pub const COLLECT: u32 = 5;
    pub const LANDED: u32 = 6;

    pub fn name(a: u32) -> &'static str {
        [
            "ground", "climb", "descend", "cruise", "hover", "collect", "landed",
        ]
        .get(a as usize)
        .copied()
        .unwrap_or("unknown")
    }
}

/// `target_kind` of states and segments.
pub mod target {
    pub const NONE: u32 = 0;
    pub const POI: u32 = 1;
    pub const ALERT: u32 = 2;
}

/// One UAV at a slot boundary.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::UavStateMsg")]
pub struct UavStateMsg {
    pub uav: u32,
    pub activity: u32,
    pub target_kind: u32,
    pub target_id: u32,
    pub pos: [f64; 3],
    /// Slot-average horizontal speed over the previous slot, m/s.
    pub speed: f64,
    pub energy_used_j: f64,
    pub energy_left_j: f64,
}

/// Phase of a fleet-state sample.
pub mod phase {
    /// Waiting at the boundary `slot` for the adjuster (lock-step).
    pub const BOUNDARY: u32 = 1;
    /// Slot `slot` is being flown (real time); the next boundary is open.
    pub const RUNNING: u32 = 2;
    /// The mission is over; the record is written.
    pub const DONE: u32 = 3;
}

/// User header of the fleet state (`[UavStateMsg]`, one per UAV).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::FleetHeader")]
pub struct FleetHeader {
    pub header: Header,
    /// Slot whose start the states describe.
    pub slot: u32,
    /// The first slot boundary at which a path update can still take
    /// effect.
    pub open: u32,
    /// A [`phase`] code.
    pub phase: u32,
    pub n_uavs: u32,
    pub plan_revision: u64,
    /// Path updates applied so far.
    pub updates_applied: u32,
    pub reserved: u32,
}

/// One Type-II activity window of a PoI.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::PoiWindowMsg")]
pub struct PoiWindowMsg {
    pub poi: u32,
    pub start: u32,
    pub end: u32,
    /// Which window set it belongs to: 0 the windows to plan on, `s + 1`
    /// the `s`-th sampled realisation (`WindowsHeader::sets` of them).
    pub set: u32,
}

/// Where windows came from (`WindowsHeader::source`).
pub mod source {
    pub const ORACLE: u32 = 0;
    pub const TRANSFORMER: u32 = 1;
    pub const LSTM: u32 = 2;
    pub const SEASONAL_NAIVE: u32 = 3;
    pub const PERSISTENCE: u32 = 4;

    pub const NAMES: [&str; 5] = [
        "oracle",
        "transformer",
        "lstm",
        "seasonal_naive",
        "persistence",
    ];

    pub fn name(s: u32) -> &'static str {
        NAMES.get(s as usize).copied().unwrap_or("unknown")
    }
    pub fn code(name: &str) -> Option<u32> {
        NAMES.iter().position(|n| *n == name).map(|i| i as u32)
    }
}

/// User header of the Type-II windows (`[PoiWindowMsg]`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::WindowsHeader")]
pub struct WindowsHeader {
    pub header: Header,
    pub revision: u64,
    /// A [`source`] code.
    pub source: u32,
    pub n_windows: u32,
    /// FNV-1a of the scenario file the windows were made for.
    pub scenario_hash: u64,
    /// The slot boundary the forecast is for: made from the counts of the
    /// steps that ended by it.
    pub slot: u32,
    /// Horizon steps of counts it was made from (0: histories only).
    pub steps: u32,
    /// Sampled realisations after the planning windows (0: a point
    /// forecast, or the true windows).
    pub sets: u32,
    pub reserved: u32,
}

/// User header of a closed-loop re-plan (`[u8]`): a
/// `fortune_fleet::Replanned` as JSON — the routes, segments and tasks of
/// what is not yet flown, to adopt at boundary `slot`. JSON rather than
/// postcard: the model types leave absent optional fields out, which a
/// format that does not describe itself cannot read back.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::ReplanHeader")]
pub struct ReplanHeader {
    pub header: Header,
    pub slot: u32,
    pub reserved: u32,
    /// The plan revision it makes (the one before it plus 1).
    pub revision: u64,
    /// The windows revision it was planned on.
    pub windows_revision: u64,
    pub len: u64,
    pub scenario_hash: u64,
}

/// `SegmentMsg::kind`, the plan's segment kinds.
pub mod segment {
    pub const CLIMB: u32 = 0;
    pub const DESCEND: u32 = 1;
    pub const CRUISE: u32 = 2;
    pub const HOVER: u32 = 3;
    pub const COLLECT: u32 = 4;
}

/// One straight, constant-velocity piece of a UAV's path.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::SegmentMsg")]
pub struct SegmentMsg {
    pub uav: u32,
    /// A [`segment`] code.
    pub kind: u32,
    pub target_kind: u32,
    pub target_id: u32,
    /// Seconds since slot 0 began.
    pub t0: f64,
    pub t1: f64,
    pub from: [f64; 3],
    pub to: [f64; 3],
    /// Horizontal speed level of a cruise, m/s; NaN otherwise.
    pub speed: f64,
}

/// User header of an offline plan revision (`[SegmentMsg]`, every UAV's
/// segments in UAV order).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::PlanHeader")]
pub struct PlanHeader {
    pub header: Header,
    pub revision: u64,
    /// The windows revision it was planned on.
    pub windows_revision: u64,
    pub seed: u64,
    /// A [`method`] code.
    pub method: u32,
    pub n_uavs: u32,
    pub n_tasks: u32,
    pub n_segments: u32,
    pub fitness: f64,
    pub decoder_calls: u64,
    pub generations: u32,
    /// Closed loop: the planner re-plans at every boundary that
    /// `fortune_fleet::mission::replan_due` names for this period and
    /// publishes each re-plan on `fortune/plan/replans`, which the adjuster
    /// and the fleet wait for there (0: no re-plans).
    pub replan_every: u32,
    /// Closed loop: a re-plan due at boundary `b` takes effect at
    /// `b + replan_lag` (`fortune_fleet::mission::replan_lands`): 0 in
    /// lock-step, 1 in real time.
    pub replan_lag: u32,
    pub reserved: u32,
    pub runtime_ns: u64,
    pub scenario_hash: u64,
}

/// `PlanHeader::method`: the offline methods. Named here so that every
/// participant maps the same number to the same method; the mapping from
/// the planner's registry is one exhaustive match (fortune-services).
pub mod method {
    pub const ES2A: u32 = 1;
    pub const SSA: u32 = 2;
    pub const GA: u32 = 3;
    pub const PSO: u32 = 4;
    pub const DISG: u32 = 5;
    pub const PUREON: u32 = 6;
    pub const FORTUNE: u32 = 7;
}

/// `RouteStepMsg::kind`.
pub mod step {
    /// A visit: fly to `place`, wait, collect slots `first..=last`.
    pub const VISIT: u32 = 1;
    /// The flight home after the last visit (`speed`, `depart`).
    pub const HOME: u32 = 2;
}

/// `RouteStepMsg::place_kind` and `task_kind`.
pub mod place {
    /// A precomputed stop (depot, or PoI at the UAV's collection altitude)
    /// / an offline task: an index into the planner's problem.
    pub const STOP: u32 = 1;
    /// A Type-III alert (its id).
    pub const ALERT: u32 = 2;
}

/// One step of a UAV's route: the visits a plan revision or a path update
/// is made of, so that a receiver adopts the planner's routes exactly
/// instead of re-deriving them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::RouteStepMsg")]
pub struct RouteStepMsg {
    pub uav: u32,
    /// A [`step`] code.
    pub kind: u32,
    /// A [`place`] code and the stop index or alert id.
    pub place_kind: u32,
    pub place: u32,
    /// A [`place`] code and the task index or alert id.
    pub task_kind: u32,
    pub task: u32,
    /// A [`target`] code and id.
    pub target_kind: u32,
    pub target_id: u32,
    /// Inclusive window of the task.
    pub window_start: u32,
    pub window_end: u32,
    /// Speed level index.
    pub speed: u32,
    pub depart: u32,
    pub arrive: u32,
    pub first: u32,
    pub last: u32,
    pub reserved: u32,
}

/// User header of a plan revision's routes (`[RouteStepMsg]`, every UAV's
/// steps in UAV order).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::RoutesHeader")]
pub struct RoutesHeader {
    pub header: Header,
    pub revision: u64,
    pub n_steps: u32,
    pub n_uavs: u32,
    pub scenario_hash: u64,
}

/// User header of a path update: on the updates topic `[SegmentMsg]`, the
/// new complete paths of the UAVs in `uavs`, which replace theirs from slot
/// `slot` on; on the update-routes topic `[RouteStepMsg]`, their new routes.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::UpdateHeader")]
pub struct UpdateHeader {
    pub header: Header,
    pub slot: u32,
    /// The accepted alert that caused it.
    pub alert: u32,
    pub n_uavs: u32,
    pub reserved: u32,
    pub uavs: [u32; MAX_GROUP],
    pub plan_revision: u64,
}

/// `ClockMsg::kind`.
pub mod clock {
    /// No more alerts for boundary `slot` (lock-step: from the injector;
    /// real time: from the fleet when the boundary is reached).
    pub const CLOSE: u32 = 1;
}

/// Slot clock events.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::ClockMsg")]
pub struct ClockMsg {
    pub header: Header,
    pub kind: u32,
    pub slot: u32,
    /// Alerts sent for this boundary (lock-step), for gap detection.
    pub alerts: u32,
    pub reserved: u32,
}

/// The adjuster has decided everything due at boundary `slot` and
/// published the path updates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::SlotDoneMsg")]
pub struct SlotDoneMsg {
    pub header: Header,
    pub slot: u32,
    /// Decisions taking effect at this boundary.
    pub decided: u32,
    /// Path updates published for this boundary.
    pub updates: u32,
    pub reserved: u32,
}

/// `HeartbeatMsg::state`.
pub mod state {
    pub const STARTING: u32 = 1;
    /// Inputs present, serving.
    pub const READY: u32 = 2;
    pub const STOPPING: u32 = 3;

    pub fn name(s: u32) -> &'static str {
        match s {
            STARTING => "starting",
            READY => "ready",
            STOPPING => "stopping",
            _ => "unknown",
        }
    }
}

/// Liveness and readiness of a service.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::HeartbeatMsg")]
pub struct HeartbeatMsg {
    pub header: Header,
    /// A [`state`] code.
    pub state: u32,
    /// The last slot the service handled (fleet: current slot).
    pub slot: u32,
    /// Plan revision in use, 0 when none.
    pub plan_revision: u64,
}

/// `ControlMsg::command`.
pub mod command {
    /// Plan again from the current windows (the planner publishes a new
    /// revision).
    pub const REPLAN: u32 = 1;
    /// Stop (as SIGTERM does): for services that share a process, e.g.
    /// in-process tests on `local` services.
    pub const SHUTDOWN: u32 = 2;
}

/// Requests to the services.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("fortune::ControlMsg")]
pub struct ControlMsg {
    pub header: Header,
    pub command: u32,
    pub reserved: u32,
    pub arg: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_no_implicit_padding() {
        // Sizes are the sums of the fields: no hidden padding bytes whose
        // contents would differ between senders.
        assert_eq!(size_of::<Header>(), 32);
        assert_eq!(size_of::<AlertMsg>(), 32 + 16 + 40);
        assert_eq!(size_of::<DecisionMsg>(), 32 + 16 + 4 * MAX_GROUP + 48 + 8);
        assert_eq!(size_of::<UavStateMsg>(), 16 + 24 + 24);
        assert_eq!(size_of::<SegmentMsg>(), 16 + 16 + 48 + 8);
        assert_eq!(size_of::<PlanHeader>(), 32 + 24 + 16 + 8 + 8 + 8 + 8 + 16);
        assert_eq!(size_of::<UpdateHeader>(), 32 + 16 + 4 * MAX_GROUP + 8);
        assert_eq!(size_of::<RouteStepMsg>(), 16 * 4);
        assert_eq!(size_of::<RoutesHeader>(), 32 + 8 + 8 + 8);
        assert_eq!(size_of::<ObservationMsg>(), 32 + 16 + 8 + 8);
        assert_eq!(align_of::<ObservationMsg>(), 8);
        assert_eq!(size_of::<PoiWindowMsg>(), 16);
        assert_eq!(size_of::<WindowsHeader>(), 32 + 8 + 8 + 8 + 16);
        assert_eq!(size_of::<ReplanHeader>(), 32 + 8 + 8 * 4);
    }

    #[test]
    fn optional_floats_round_trip() {
        assert_eq!(opt_from_wire(opt_to_wire(None)), None);
        assert_eq!(opt_from_wire(opt_to_wire(Some(-2.5))), Some(-2.5));
    }

    /// Every code up to the first gap has its own name, and nothing past
    /// it has one: a code added without a name (or a name without a code
    /// in sequence) fails here.
    #[test]
    fn code_names_are_total_and_distinct() {
        fn check(what: &str, name: fn(u32) -> &'static str, first: u32, last: u32) {
            let mut names = std::collections::HashSet::new();
            for c in first..=last {
                let n = name(c);
                assert_ne!(n, "unknown", "{what} code {c} has no name");
                assert!(names.insert(n), "{what} name {n} used twice");
            }
            for c in (last + 1..last + 64).chain([u32::MAX]) {
                assert_eq!(name(c), "unknown", "{what} code {c} past the last");
            }
        }
        check(
            "reason",
            reason::name,
            reason::ACCEPTED,
            reason::ID_CONFLICT,
        );
        check(
            "activity",
            activity::name,
            activity::GROUND,
            activity::LANDED,
        );
        check("state", state::name, state::STARTING, state::STOPPING);
        check("role", role::name, role::FORECAST, role::SUPERVISOR);
        check("source", source::name, source::ORACLE, source::PERSISTENCE);
        for (i, n) in source::NAMES.iter().enumerate() {
            assert_eq!(source::code(n), Some(i as u32));
        }
        assert_eq!(source::code("nonsense"), None);
    }
}
