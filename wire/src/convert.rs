//! Conversions between the model's types and the wire messages. Lossless:
//! every f64 travels as itself, so a plan or decision read back equals the
//! one sent (the end-to-end test compares whole mission records).

use fortune_interfaces::{
    AlertMsg, DecisionMsg, MAX_GROUP, PoiWindowMsg, SegmentMsg, UavStateMsg, activity,
    opt_from_wire, opt_to_wire, reason, segment, target,
};
use fortune_model::alerts::AlertCheck;
use fortune_model::decision::{Decision, DecisionRecord, RejectReason};
use fortune_model::plan::{Plan, Segment, SegmentKind, UavPlan};
use fortune_model::state::{Activity, UavState};
use fortune_model::{Alert, AlertId, PoiId, Scenario, Target, UavId};
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum WireError {
    #[error("segment {index}: unknown kind code {code}")]
    SegmentKind { index: usize, code: u32 },
    #[error("segment {index}: unknown target kind code {code}")]
    TargetKind { index: usize, code: u32 },
    #[error("segment {index}: UAV {uav} is not in the scenario ({n} UAVs)")]
    Uav { index: usize, uav: u32, n: usize },
    #[error("decision for alert {alert}: unknown reason code {code}")]
    Reason { alert: u32, code: u32 },
    #[error("decision for alert {alert}: group of {n} UAVs exceeds {MAX_GROUP}")]
    Group { alert: u32, n: u32 },
}

pub fn segment_to_msg(uav: UavId, s: &Segment) -> SegmentMsg {
    let (target_kind, target_id) = match s.target {
        None => (target::NONE, 0),
        Some(Target::Poi(p)) => (target::POI, p.0),
        Some(Target::Alert(a)) => (target::ALERT, a.0),
    };
    SegmentMsg {
        uav: uav.0,
        kind: match s.kind {
            SegmentKind::Climb => segment::CLIMB,
            SegmentKind::Descend => segment::DESCEND,
            SegmentKind::Cruise => segment::CRUISE,
            SegmentKind::Hover => segment::HOVER,
            SegmentKind::Collect => segment::COLLECT,
        },
        target_kind,
        target_id,
        t0: s.t0,
        t1: s.t1,
        from: s.from,
        to: s.to,
        speed: opt_to_wire(s.speed),
    }
}

pub fn msg_to_segment(index: usize, m: &SegmentMsg) -> Result<Segment, WireError> {
    let kind = match m.kind {
        segment::CLIMB => SegmentKind::Climb,
        segment::DESCEND => SegmentKind::Descend,
        segment::CRUISE => SegmentKind::Cruise,
        segment::HOVER => SegmentKind::Hover,
        segment::COLLECT => SegmentKind::Collect,
        code => return Err(WireError::SegmentKind { index, code }),
    };
    let target = match m.target_kind {
        target::NONE => None,
        target::POI => Some(Target::Poi(PoiId(m.target_id))),
        target::ALERT => Some(Target::Alert(AlertId(m.target_id))),
        code => return Err(WireError::TargetKind { index, code }),
    };
    Ok(Segment {
        kind,
        t0: m.t0,
        t1: m.t1,
        from: m.from,
        to: m.to,
        speed: opt_from_wire(m.speed),
        target,
    })
}

/// Every UAV's segments, in the plan's UAV order.
pub fn plan_to_msgs(plan: &Plan) -> Vec<SegmentMsg> {
    plan.uavs
        .iter()
        .flat_map(|u| u.segments.iter().map(move |s| segment_to_msg(u.uav, s)))
        .collect()
}

/// Segments grouped by UAV, in the order they came (checked against the
/// scenario's fleet).
pub fn msgs_to_paths(
    sc: &Scenario,
    msgs: &[SegmentMsg],
) -> Result<Vec<(UavId, Vec<Segment>)>, WireError> {
    let mut out: Vec<(UavId, Vec<Segment>)> = Vec::new();
    for (i, m) in msgs.iter().enumerate() {
        if m.uav as usize >= sc.uavs.len() {
            return Err(WireError::Uav {
                index: i,
                uav: m.uav,
                n: sc.uavs.len(),
            });
        }
        let s = msg_to_segment(i, m)?;
        match out.last_mut() {
            Some((u, segs)) if u.0 == m.uav => segs.push(s),
            _ => out.push((UavId(m.uav), vec![s])),
        }
    }
    Ok(out)
}

pub fn msgs_to_plan(
    sc: &Scenario,
    method: &str,
    seed: Option<u64>,
    msgs: &[SegmentMsg],
) -> Result<Plan, WireError> {
    let mut plan = Plan::new(sc, method, seed);
    for (uav, segments) in msgs_to_paths(sc, msgs)? {
        plan.uavs.push(UavPlan { uav, segments });
    }
    Ok(plan)
}

pub fn alert_to_msg(a: &Alert) -> AlertMsg {
    AlertMsg {
        id: a.id.0,
        start: a.start,
        end: a.end,
        x: a.x,
        y: a.y,
        h: a.h,
        data_mbit: a.data_mbit,
        reward: a.reward,
        ..Default::default()
    }
}

pub fn msg_to_alert(m: &AlertMsg) -> Alert {
    Alert {
        id: AlertId(m.id),
        x: m.x,
        y: m.y,
        h: m.h,
        start: m.start,
        end: m.end,
        data_mbit: m.data_mbit,
        reward: m.reward,
    }
}

/// Same alert contents (bitwise on the floats, so NaN equals NaN).
pub fn same_alert(a: &AlertMsg, b: &AlertMsg) -> bool {
    a.id == b.id
        && a.start == b.start
        && a.end == b.end
        && [a.x, a.y, a.h, a.data_mbit, a.reward]
            .iter()
            .zip([b.x, b.y, b.h, b.data_mbit, b.reward])
            .all(|(p, q)| p.to_bits() == q.to_bits())
}

pub fn reason_code(r: &RejectReason) -> u32 {
    match r {
        RejectReason::Invalid(c) => match c {
            AlertCheck::NotFinite => reason::NOT_FINITE,
            AlertCheck::OutOfMap => reason::OUT_OF_MAP,
            AlertCheck::EndBeforeStart => reason::END_BEFORE_START,
            AlertCheck::WindowPast => reason::WINDOW_PAST,
            AlertCheck::InsideBuilding => reason::INSIDE_BUILDING,
            AlertCheck::BadValue => reason::BAD_VALUE,
        },
        RejectReason::Disabled => reason::DISABLED,
        RejectReason::NoFeasibleUav => reason::NO_FEASIBLE_UAV,
        RejectReason::NoCoveringGroup => reason::NO_COVERING_GROUP,
        RejectReason::NotWorthIt => reason::NOT_WORTH_IT,
        RejectReason::SchemaMismatch => reason::SCHEMA_MISMATCH,
        RejectReason::IdConflict => reason::ID_CONFLICT,
    }
}

pub fn code_reason(code: u32) -> Option<RejectReason> {
    Some(match code {
        reason::NOT_FINITE => RejectReason::Invalid(AlertCheck::NotFinite),
        reason::OUT_OF_MAP => RejectReason::Invalid(AlertCheck::OutOfMap),
        reason::END_BEFORE_START => RejectReason::Invalid(AlertCheck::EndBeforeStart),
        reason::WINDOW_PAST => RejectReason::Invalid(AlertCheck::WindowPast),
        reason::INSIDE_BUILDING => RejectReason::Invalid(AlertCheck::InsideBuilding),
        reason::BAD_VALUE => RejectReason::Invalid(AlertCheck::BadValue),
        reason::DISABLED => RejectReason::Disabled,
        reason::NO_FEASIBLE_UAV => RejectReason::NoFeasibleUav,
        reason::NO_COVERING_GROUP => RejectReason::NoCoveringGroup,
        reason::NOT_WORTH_IT => RejectReason::NotWorthIt,
        reason::SCHEMA_MISMATCH => RejectReason::SchemaMismatch,
        reason::ID_CONFLICT => RejectReason::IdConflict,
        _ => return None,
    })
}

/// A decision on the wire (header, timing and echo fields are the
/// caller's).
pub fn decision_to_msg(d: &DecisionRecord) -> DecisionMsg {
    let mut m = DecisionMsg {
        alert: d.alert.0,
        slot: d.slot,
        ..Default::default()
    };
    match &d.decision {
        Decision::Accepted { group, delta_j } => {
            m.code = reason::ACCEPTED;
            m.n_group = group.len().min(MAX_GROUP) as u32;
            for (slot, u) in m.group.iter_mut().zip(group) {
                *slot = u.0;
            }
            m.delta_j = *delta_j;
        }
        Decision::Rejected { code, delta_j } => {
            m.code = reason_code(code);
            m.delta_j = opt_to_wire(*delta_j);
        }
    }
    m
}

pub fn msg_to_decision(m: &DecisionMsg) -> Result<DecisionRecord, WireError> {
    let decision = if m.accepted() {
        if m.n_group as usize > MAX_GROUP {
            return Err(WireError::Group {
                alert: m.alert,
                n: m.n_group,
            });
        }
        Decision::Accepted {
            group: m.group().iter().map(|&u| UavId(u)).collect(),
            delta_j: m.delta_j,
        }
    } else {
        Decision::Rejected {
            code: code_reason(m.code).ok_or(WireError::Reason {
                alert: m.alert,
                code: m.code,
            })?,
            delta_j: opt_from_wire(m.delta_j),
        }
    };
    Ok(DecisionRecord::new(AlertId(m.alert), m.slot, decision))
}

pub fn state_to_msg(s: &UavState) -> UavStateMsg {
    let (target_kind, target_id) = match s.target {
        None => (target::NONE, 0),
        Some(Target::Poi(p)) => (target::POI, p.0),
        Some(Target::Alert(a)) => (target::ALERT, a.0),
    };
    UavStateMsg {
        uav: s.uav.0,
        activity: match s.activity {
            Activity::Ground => activity::GROUND,
            Activity::Climb => activity::CLIMB,
            Activity::Descend => activity::DESCEND,
            Activity::Cruise => activity::CRUISE,
            Activity::Hover => activity::HOVER,
            Activity::Collect => activity::COLLECT,
            Activity::Landed => activity::LANDED,
        },
        target_kind,
        target_id,
        pos: s.pos,
        speed: s.speed,
        energy_used_j: s.energy_used_j,
        energy_left_j: s.energy_left_j,
    }
}

pub type Windows = Vec<(PoiId, Vec<[u32; 2]>)>;

pub fn windows_to_msgs(w: &Windows) -> Vec<PoiWindowMsg> {
    set_to_msgs(w, 0).collect()
}

fn set_to_msgs(w: &Windows, set: u32) -> impl Iterator<Item = PoiWindowMsg> + '_ {
    w.iter().flat_map(move |(p, list)| {
        list.iter().map(move |[s, e]| PoiWindowMsg {
            poi: p.0,
            start: *s,
            end: *e,
            set,
        })
    })
}

/// A forecast's window sets on the wire: the planning windows as set 0,
/// realisation `s` as set `s + 1`.
pub fn sets_to_msgs(planning: &Windows, realisations: Option<&[Windows]>) -> Vec<PoiWindowMsg> {
    let mut out: Vec<PoiWindowMsg> = set_to_msgs(planning, 0).collect();
    for (s, w) in realisations.unwrap_or_default().iter().enumerate() {
        out.extend(set_to_msgs(w, s as u32 + 1));
    }
    out
}

/// The planning windows and `sets` realisations of a message (`None` when
/// `sets` is 0); windows of sets past `sets` are ignored.
pub fn msgs_to_sets(
    sc: &Scenario,
    msgs: &[PoiWindowMsg],
    sets: u32,
) -> (Windows, Option<Vec<Windows>>) {
    let planning = msgs_to_windows(sc, msgs);
    let real = (sets > 0).then(|| {
        (1..=sets)
            .map(|s| {
                let of_set: Vec<PoiWindowMsg> =
                    msgs.iter().filter(|m| m.set == s).copied().collect();
                windows_of_set(sc, &of_set)
            })
            .collect()
    });
    (planning, real)
}

/// Windows grouped per PoI in arrival order; PoIs without a window in the
/// message get none (a forecast of "never active").
pub fn msgs_to_windows(sc: &Scenario, msgs: &[PoiWindowMsg]) -> Windows {
    let planning: Vec<PoiWindowMsg> = msgs.iter().filter(|m| m.set == 0).copied().collect();
    windows_of_set(sc, &planning)
}

fn windows_of_set(sc: &Scenario, msgs: &[PoiWindowMsg]) -> Windows {
    let mut out: Windows = sc
        .pois
        .iter()
        .filter(|p| p.kind == fortune_model::PoiKind::TypeII)
        .map(|p| (p.id, Vec::new()))
        .collect();
    for m in msgs {
        if let Some((_, list)) = out.iter_mut().find(|(p, _)| p.0 == m.poi) {
            list.push([m.start, m.end]);
        }
    }
    out
}

/// FNV-1a of a file's bytes: services check they run on the same scenario.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use fortune_model::presets::{Preset, generate};

    #[test]
    fn plans_and_decisions_round_trip_exactly() {
        let sc = generate(Preset::S1, 3, None).unwrap();
        let pb = fortune_plan::Problem::new(&sc, sc.offline_tasks()).unwrap();
        let out = fortune_plan::run(
            &pb,
            fortune_plan::Method::Disg,
            3,
            &Default::default(),
            &mut |_| {},
        );
        let msgs = plan_to_msgs(&out.plan);
        let back = msgs_to_plan(&sc, &out.plan.method, out.plan.seed, &msgs).unwrap();
        assert_eq!(back, out.plan);

        for d in [
            Decision::Accepted {
                group: vec![UavId(2), UavId(0)],
                delta_j: 1.25,
            },
            Decision::Rejected {
                code: RejectReason::NotWorthIt,
                delta_j: Some(-0.5),
            },
            Decision::Rejected {
                code: RejectReason::Invalid(AlertCheck::OutOfMap),
                delta_j: None,
            },
        ] {
            let rec = DecisionRecord::new(AlertId(4), 9, d);
            assert_eq!(msg_to_decision(&decision_to_msg(&rec)).unwrap(), rec);
        }
        let bad = DecisionMsg {
            code: 999,
            ..Default::default()
        };
        assert!(matches!(
            msg_to_decision(&bad),
            Err(WireError::Reason { .. })
        ));
    }

    /// The reason codes of the contract and the model's reasons map onto
    /// each other one to one: a code with a name but no reason, or a reason
    /// sent under the wrong code, fails here.
    #[test]
    fn every_reason_code_maps_both_ways() {
        for code in 0..256 {
            match code_reason(code) {
                Some(r) => {
                    assert_eq!(reason_code(&r), code, "{r:?}");
                    assert_ne!(reason::name(code), "unknown");
                }
                None => assert!(
                    code == reason::ACCEPTED || reason::name(code) == "unknown",
                    "code {code} ({}) has a name but no reason",
                    reason::name(code)
                ),
            }
        }
        for kind in [
            SegmentKind::Climb,
            SegmentKind::Descend,
            SegmentKind::Cruise,
            SegmentKind::Hover,
            SegmentKind::Collect,
        ] {
            let s = Segment {
                kind,
                t0: 0.0,
                t1: 60.0,
                from: [1.0, 2.0, 3.0],
                to: [4.0, 5.0, 6.0],
                speed: Some(8.0),
                target: Some(Target::Poi(PoiId(3))),
            };
            assert_eq!(msg_to_segment(0, &segment_to_msg(UavId(1), &s)), Ok(s));
        }
    }

    #[test]
    fn unknown_codes_are_errors_not_guesses() {
        let m = SegmentMsg {
            kind: 77,
            ..Default::default()
        };
        assert_eq!(
            msg_to_segment(3, &m),
            Err(WireError::SegmentKind { index: 3, code: 77 })
        );
    }
}
