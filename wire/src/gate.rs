//! The gate between a subscriber and the code that acts on a message: any
//! process on the machine with the user's rights can publish on a topic
//! (docs/security.md), so every message is checked before it is trusted —
//! its schema, its place in its sender's sequence (a replay of an old
//! sequence number is refused), and its content against the scenario.
//! Refusals are counted per topic and kind, logged with their reason
//! (the first few of each kind, then at powers of two, so a flood cannot
//! fill a disk), and summed for the whole process in [`summary`].
//!
//! The content checks ([`check`]) are pure functions of the message and the
//! scenario, shared by every receiver of a topic.

use fortune_interfaces::{Header, SCHEMA_VERSION, role};
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::sync::Mutex;

/// Why a message is refused.
#[derive(Clone, Debug, PartialEq)]
pub enum Refusal {
    /// Another schema version: a peer of another build.
    Schema { got: u32 },
    /// A sequence number its sender has already passed: a replay.
    Replay { seq: u64, last: u64 },
    /// Made for another scenario file.
    Scenario,
    /// The content is malformed or out of range for this scenario.
    Invalid(String),
}

impl Refusal {
    pub fn invalid(why: impl Into<String>) -> Self {
        Self::Invalid(why.into())
    }

    /// The counter it goes into.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Schema { .. } => "schema",
            Self::Replay { .. } => "replay",
            Self::Scenario => "scenario",
            Self::Invalid(_) => "invalid",
        }
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Schema { got } => write!(
                f,
                "schema version {got}, this build speaks {SCHEMA_VERSION}"
            ),
            Self::Replay { seq, last } => {
                write!(
                    f,
                    "sequence number {seq} replayed (its sender is at {last})"
                )
            }
            Self::Scenario => write!(f, "made for another scenario file"),
            Self::Invalid(why) => f.write_str(why),
        }
    }
}

/// Refusals of this process: topic → kind → count.
static REFUSED: Mutex<BTreeMap<&'static str, BTreeMap<&'static str, u64>>> =
    Mutex::new(BTreeMap::new());

/// How many refusals of one kind on one topic are logged one by one.
const LOG_FIRST: u64 = 8;

/// The checks of one subscriber.
#[derive(Debug)]
pub struct Gate {
    topic: &'static str,
    /// Last accepted sequence number per sender (role, instance, port).
    last: HashMap<(u32, u32, u32), u64>,
    accepted: u64,
    refused: BTreeMap<&'static str, u64>,
}

impl Gate {
    pub fn new(topic: &'static str) -> Self {
        Self {
            topic,
            last: HashMap::new(),
            accepted: 0,
            refused: BTreeMap::new(),
        }
    }

    /// Check `h` (schema, sequence) and then the content with `check`; on
    /// `Err` the refusal is counted and logged. The sender's sequence
    /// advances only on an accepted message, so a forged header that fails
    /// its check cannot make its sender's next real message look like a
    /// replay.
    pub fn judge(
        &mut self,
        h: &Header,
        check: impl FnOnce() -> Result<(), Refusal>,
    ) -> Result<(), Refusal> {
        let key = (h.sender, h.instance, h.port);
        let verdict = if h.schema != SCHEMA_VERSION {
            Err(Refusal::Schema { got: h.schema })
        } else if let Some(&last) = self.last.get(&key)
            && h.seq <= last
        {
            Err(Refusal::Replay { seq: h.seq, last })
        } else {
            check()
        };
        match &verdict {
            Ok(()) => {
                self.last.insert(key, h.seq);
                self.accepted += 1;
            }
            Err(r) => self.refuse(h, r),
        }
        verdict
    }

    /// [`Gate::judge`] as a yes or no.
    pub fn admit(&mut self, h: &Header, check: impl FnOnce() -> Result<(), Refusal>) -> bool {
        self.judge(h, check).is_ok()
    }

    fn refuse(&mut self, h: &Header, r: &Refusal) {
        let kind = r.kind();
        let n = self.refused.entry(kind).or_default();
        *n += 1;
        let n = *n;
        if let Ok(mut all) = REFUSED.lock() {
            *all.entry(self.topic).or_default().entry(kind).or_default() += 1;
        }
        if n <= LOG_FIRST || n.is_power_of_two() {
            tracing::warn!(
                kind,
                refused = n,
                sender = role::name(h.sender),
                instance = h.instance,
                seq = h.seq,
                "{}: refused: {r}",
                self.topic
            );
        }
    }

    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Refusals of this gate so far, all kinds.
    pub fn refused(&self) -> u64 {
        self.refused.values().sum()
    }
}

/// This process's refusals so far: topic → kind → count.
pub fn summary() -> BTreeMap<&'static str, BTreeMap<&'static str, u64>> {
    REFUSED.lock().map(|m| m.clone()).unwrap_or_default()
}

/// The summary as one line of JSON (`{"fortune/alerts":{"invalid":3}}`),
/// for the log line a service writes when it stops.
pub fn summary_json() -> String {
    let mut out = String::from("{");
    for (i, (topic, kinds)) in summary().iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        out.push_str(&format!("\"{topic}\":{{"));
        for (j, (kind, n)) in kinds.iter().enumerate() {
            if j > 0 {
                out.push(',');
            }
            out.push_str(&format!("\"{kind}\":{n}"));
        }
        out.push('}');
    }
    out.push('}');
    out
}

/// Log the summary (at stop): the fuzz test and an operator read it.
pub fn log_summary() {
    tracing::info!(refused = %summary_json(), "wire refusals");
}

/// What the control topic asked since the last look.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Requests {
    pub replan: bool,
    pub shutdown: bool,
}

/// Drain the control topic through `gate`: every service polls it the same
/// way.
pub fn control_requests<S: fortune_interfaces::iceoryx2::prelude::Service>(
    control: &fortune_interfaces::In<S, fortune_interfaces::ControlMsg, ()>,
    gate: &mut Gate,
) -> Result<Requests, fortune_interfaces::IpcError> {
    use fortune_interfaces::command;
    control.clear_events();
    let mut r = Requests::default();
    while let Some(c) = control.receive()? {
        if gate.admit(&c.header, || check::control(&c)) {
            r.replan |= c.command == command::REPLAN;
            r.shutdown |= c.command == command::SHUTDOWN;
        }
    }
    Ok(r)
}

/// Content checks per message type. Each returns why a message cannot be
/// acted on; none looks at the header (the gate did).
pub mod check {
    use super::Refusal;
    use fortune_interfaces::{
        AlertMsg, ClockMsg, ControlMsg, DecisionMsg, FleetHeader, HeartbeatMsg, MAX_GROUP,
        PlanHeader, PoiWindowMsg, RouteStepMsg, RoutesHeader, SegmentMsg, SlotDoneMsg, UavStateMsg,
        UpdateHeader, WindowsHeader, activity, clock, command, phase, reason, role, source, state,
    };
    use fortune_model::{PoiKind, Scenario};

    fn bad(why: String) -> Result<(), Refusal> {
        Err(Refusal::Invalid(why))
    }

    /// A slot boundary of the mission: `0..=slots` (the last one ends it).
    fn boundary(sc: &Scenario, what: &str, b: u32) -> Result<(), Refusal> {
        if b > sc.params.slots {
            return bad(format!(
                "{what} {b} is past the horizon ({} slots)",
                sc.params.slots
            ));
        }
        Ok(())
    }

    fn uav(sc: &Scenario, what: &str, u: u32) -> Result<(), Refusal> {
        if u as usize >= sc.uavs.len() {
            return bad(format!(
                "{what}: UAV {u} is not in the scenario ({} UAVs)",
                sc.uavs.len()
            ));
        }
        Ok(())
    }

    fn len(what: &str, said: u32, got: usize) -> Result<(), Refusal> {
        if said as usize != got {
            return bad(format!(
                "{what}: the header says {said}, the slice holds {got}"
            ));
        }
        Ok(())
    }

    /// An alert's static checks (`fortune_model::alerts::check_alert`
    /// without the clock): the adjuster answers such an alert with the
    /// reason's code and keeps it out of the mission. Whether its window
    /// is already past depends on when it arrives: that is the mission's
    /// decision.
    pub fn alert(sc: &Scenario, m: &AlertMsg) -> Result<(), (u32, Refusal)> {
        let a = crate::convert::msg_to_alert(m);
        match fortune_model::alerts::check_alert(sc, &a, 0) {
            Ok(()) => Ok(()),
            Err(c) => {
                let code = crate::convert::reason_code(
                    &fortune_model::decision::RejectReason::Invalid(c.clone()),
                );
                Err((
                    code,
                    Refusal::Invalid(format!("alert {}: {}", m.id, reason::name(code))),
                ))
            }
        }
    }

    pub fn decision(sc: &Scenario, d: &DecisionMsg) -> Result<(), Refusal> {
        decision_shape(d)?;
        let what = format!("decision for alert {}", d.alert);
        for &u in d.group() {
            uav(sc, &what, u)?;
        }
        boundary(sc, &format!("{what}: slot"), d.slot)
    }

    /// What a decision must be whatever the scenario.
    pub fn decision_shape(d: &DecisionMsg) -> Result<(), Refusal> {
        let what = format!("decision for alert {}", d.alert);
        if reason::name(d.code) == "unknown" {
            return bad(format!("{what}: unknown reason code {}", d.code));
        }
        if d.n_group as usize > MAX_GROUP {
            return bad(format!("{what}: a group of {} UAVs", d.n_group));
        }
        if d.accepted() != (d.n_group > 0) {
            return bad(format!(
                "{what}: code {} with a group of {}",
                reason::name(d.code),
                d.n_group
            ));
        }
        for (i, &u) in d.group().iter().enumerate() {
            if d.group()[..i].contains(&u) {
                return bad(format!("{what}: UAV {u} twice in the group"));
            }
        }
        if d.accepted() && !d.delta_j.is_finite() || d.delta_j.is_infinite() {
            return bad(format!("{what}: benefit {}", d.delta_j));
        }
        if d.repeat > 1 || d.refused_on_wire > 1 {
            return bad(format!(
                "{what}: flags repeat {} refused_on_wire {}",
                d.repeat, d.refused_on_wire
            ));
        }
        Ok(())
    }

    /// What an alert must be whatever the scenario (finite, a window).
    pub fn alert_shape(m: &AlertMsg) -> Result<(), Refusal> {
        let vals = [m.x, m.y, m.h, m.data_mbit, m.reward];
        if vals.iter().any(|v| !v.is_finite()) || m.end < m.start {
            return bad(format!("alert {}: malformed", m.id));
        }
        Ok(())
    }

    pub fn clock(sc: &Scenario, c: &ClockMsg) -> Result<(), Refusal> {
        if c.kind != clock::CLOSE {
            return bad(format!("clock: unknown kind {}", c.kind));
        }
        boundary(sc, "clock: close of boundary", c.slot)?;
        if c.alerts as usize > fortune_model::limits::MAX_ALERTS {
            return bad(format!("clock: {} alerts announced", c.alerts));
        }
        Ok(())
    }

    pub fn slot_done(sc: &Scenario, d: &SlotDoneMsg) -> Result<(), Refusal> {
        boundary(sc, "slot done: boundary", d.slot)?;
        if d.updates > d.decided {
            return bad(format!(
                "slot done {}: {} updates of {} decisions",
                d.slot, d.updates, d.decided
            ));
        }
        Ok(())
    }

    pub fn control(c: &ControlMsg) -> Result<(), Refusal> {
        match c.command {
            command::REPLAN | command::SHUTDOWN => Ok(()),
            other => bad(format!("control: unknown command {other}")),
        }
    }

    pub fn heartbeat(h: &HeartbeatMsg) -> Result<(), Refusal> {
        if role::name(h.header.sender) == "unknown" {
            return bad(format!("heartbeat: unknown role {}", h.header.sender));
        }
        if state::name(h.state) == "unknown" {
            return bad(format!("heartbeat: unknown state {}", h.state));
        }
        Ok(())
    }

    pub fn fleet(sc: &Scenario, h: &FleetHeader, uavs: &[UavStateMsg]) -> Result<(), Refusal> {
        boundary(sc, "fleet state: slot", h.slot)?;
        boundary(sc, "fleet state: open boundary", h.open)?;
        if uavs.len() != sc.uavs.len() {
            return bad(format!(
                "fleet state of {} UAVs, the scenario has {}",
                uavs.len(),
                sc.uavs.len()
            ));
        }
        fleet_shape(h, uavs)
    }

    /// What a fleet state must be whatever the scenario (for a receiver
    /// that has none, such as a monitor without `--scenario`).
    pub fn fleet_shape(h: &FleetHeader, uavs: &[UavStateMsg]) -> Result<(), Refusal> {
        if !matches!(h.phase, phase::BOUNDARY | phase::RUNNING | phase::DONE) {
            return bad(format!("fleet state: unknown phase {}", h.phase));
        }
        len("fleet state", h.n_uavs, uavs.len())?;
        for (i, s) in uavs.iter().enumerate() {
            if s.uav as usize != i {
                return bad(format!("fleet state: entry {i} is UAV {}", s.uav));
            }
            if activity::name(s.activity) == "unknown" {
                return bad(format!("fleet state: UAV {i}: activity {}", s.activity));
            }
            let vals = [
                s.pos[0],
                s.pos[1],
                s.pos[2],
                s.speed,
                s.energy_used_j,
                s.energy_left_j,
            ];
            if vals.iter().any(|v| !v.is_finite()) {
                return bad(format!("fleet state: UAV {i}: a value is not finite"));
            }
        }
        Ok(())
    }

    pub fn windows(
        sc: &Scenario,
        hash: u64,
        h: &WindowsHeader,
        ws: &[PoiWindowMsg],
    ) -> Result<(), Refusal> {
        if h.scenario_hash != hash {
            return Err(Refusal::Scenario);
        }
        if source::name(h.source) == "unknown" {
            return bad(format!("windows: unknown source {}", h.source));
        }
        len("windows", h.n_windows, ws.len())?;
        if h.sets as usize > fortune_model::limits::MAX_SAMPLES {
            return bad(format!("windows: {} sampled sets", h.sets));
        }
        boundary(sc, "windows: slot", h.slot)?;
        for w in ws {
            let type_ii = sc
                .pois
                .get(w.poi as usize)
                .is_some_and(|p| p.kind == PoiKind::TypeII);
            if !type_ii {
                return bad(format!("windows: PoI {} is not a Type-II PoI", w.poi));
            }
            if w.start > w.end || w.end >= sc.params.slots {
                return bad(format!(
                    "windows: PoI {} window [{}, {}] outside the horizon or reversed",
                    w.poi, w.start, w.end
                ));
            }
            if w.set > h.sets {
                return bad(format!("windows: set {} of {}", w.set, h.sets));
            }
        }
        Ok(())
    }

    /// A plan revision's segments; its routes and their consistency are
    /// checked when the revision is assembled (`revision_of`).
    pub fn plan(
        sc: &Scenario,
        hash: u64,
        h: &PlanHeader,
        segs: &[SegmentMsg],
    ) -> Result<(), Refusal> {
        if h.scenario_hash != hash {
            return Err(Refusal::Scenario);
        }
        len("plan", h.n_segments, segs.len())?;
        if h.n_uavs as usize != sc.uavs.len() {
            return bad(format!(
                "plan for {} UAVs, the scenario has {}",
                h.n_uavs,
                sc.uavs.len()
            ));
        }
        segments(sc, "plan", segs)
    }

    pub fn routes(
        sc: &Scenario,
        hash: u64,
        h: &RoutesHeader,
        steps: &[RouteStepMsg],
    ) -> Result<(), Refusal> {
        if h.scenario_hash != hash {
            return Err(Refusal::Scenario);
        }
        len("routes", h.n_steps, steps.len())?;
        if h.n_uavs as usize != sc.uavs.len() {
            return bad(format!(
                "routes for {} UAVs, the scenario has {}",
                h.n_uavs,
                sc.uavs.len()
            ));
        }
        for s in steps {
            uav(sc, "routes", s.uav)?;
        }
        Ok(())
    }

    fn segments(sc: &Scenario, what: &str, segs: &[SegmentMsg]) -> Result<(), Refusal> {
        for (i, s) in segs.iter().enumerate() {
            uav(sc, what, s.uav)?;
            let vals = [
                s.t0, s.t1, s.from[0], s.from[1], s.from[2], s.to[0], s.to[1], s.to[2],
            ];
            // `speed` is NaN for "none" on the wire; infinity is never one.
            if vals.iter().any(|v| !v.is_finite()) || s.speed.is_infinite() {
                return bad(format!(
                    "{what}: segment {i} has a value that is not finite"
                ));
            }
            if s.t1 < s.t0 {
                return bad(format!("{what}: segment {i} ends before it starts"));
            }
        }
        Ok(())
    }

    /// A path update's header and segments (or its routes: `segs` empty).
    pub fn update(sc: &Scenario, h: &UpdateHeader, segs: &[SegmentMsg]) -> Result<(), Refusal> {
        let what = format!("update for alert {}", h.alert);
        if h.n_uavs == 0 || h.n_uavs as usize > MAX_GROUP {
            return bad(format!("{what}: {} UAVs", h.n_uavs));
        }
        let group = &h.uavs[..h.n_uavs as usize];
        for (i, &u) in group.iter().enumerate() {
            uav(sc, &what, u)?;
            if group[..i].contains(&u) {
                return bad(format!("{what}: UAV {u} twice"));
            }
        }
        boundary(sc, &format!("{what}: slot"), h.slot)?;
        if let Some(s) = segs.iter().find(|s| !group.contains(&s.uav)) {
            return bad(format!(
                "{what}: a segment of UAV {}, not in the update",
                s.uav
            ));
        }
        segments(sc, &what, segs)
    }

    /// The routes of a path update.
    pub fn update_routes(
        sc: &Scenario,
        h: &UpdateHeader,
        steps: &[RouteStepMsg],
    ) -> Result<(), Refusal> {
        update(sc, h, &[])?;
        let group = &h.uavs[..h.n_uavs as usize];
        if let Some(s) = steps.iter().find(|s| !group.contains(&s.uav)) {
            return bad(format!(
                "update routes for alert {}: a step of UAV {}, not in the update",
                h.alert, s.uav
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(seq: u64) -> Header {
        Header {
            schema: SCHEMA_VERSION,
            sender: role::ADJUST,
            instance: 7,
            port: 1,
            seq,
            sent_ns: 0,
        }
    }

    #[test]
    fn replays_and_foreign_schemas_are_refused_and_counted() {
        let mut g = Gate::new("test/replays");
        assert!(g.admit(&header(1), || Ok(())));
        assert!(g.admit(&header(3), || Ok(())), "a gap is not a replay");
        assert_eq!(
            g.judge(&header(3), || Ok(())),
            Err(Refusal::Replay { seq: 3, last: 3 })
        );
        assert!(!g.admit(&header(2), || Ok(())));
        let mut other = header(1);
        other.port = 2;
        assert!(g.admit(&other, || Ok(())), "another publisher's sequence");
        let mut foreign = header(9);
        foreign.schema = SCHEMA_VERSION + 1;
        assert_eq!(
            g.judge(&foreign, || Ok(())),
            Err(Refusal::Schema {
                got: SCHEMA_VERSION + 1
            })
        );
        assert_eq!((g.accepted(), g.refused()), (3, 3));
        let all = summary();
        assert_eq!(all["test/replays"]["replay"], 2);
        assert_eq!(all["test/replays"]["schema"], 1);
        assert!(summary_json().contains("\"test/replays\":{\"replay\":2,\"schema\":1}"));
    }

    /// What the services send passes; one fault of each kind the fuzzer
    /// makes is refused.
    #[test]
    fn real_messages_pass_and_each_fault_is_refused() {
        use crate::convert::{alert_to_msg, decision_to_msg, plan_to_msgs, state_to_msg};
        use fortune_interfaces::*;
        use fortune_model::decision::{Decision, DecisionRecord};
        use fortune_model::presets::{Preset, generate};
        use fortune_model::{AlertId, UavId};
        let sc = generate(Preset::S1, 3, None).unwrap();
        let n = sc.uavs.len() as u32;
        let refused = |r: Result<(), Refusal>| matches!(r, Err(Refusal::Invalid(_)));

        let a = alert_to_msg(&sc.alerts[0]);
        assert!(check::alert(&sc, &a).is_ok());
        for fault in [
            |m: &mut AlertMsg| m.x = f64::NAN,
            |m: &mut AlertMsg| m.reward = f64::INFINITY,
            |m: &mut AlertMsg| m.y = -1.0,
            |m: &mut AlertMsg| (m.start, m.end) = (m.end + 1, m.start),
            |m: &mut AlertMsg| m.end = 1_000_000,
            |m: &mut AlertMsg| m.data_mbit = -1.0,
        ] {
            let mut m = a;
            fault(&mut m);
            let (code, r) = check::alert(&sc, &m).unwrap_err();
            assert!(refused(Err(r)) && code != reason::ACCEPTED);
        }

        let accepted = decision_to_msg(&DecisionRecord::new(
            AlertId(3),
            2,
            Decision::Accepted {
                group: vec![UavId(0), UavId(n - 1)],
                delta_j: 1.5,
            },
        ));
        assert!(check::decision(&sc, &accepted).is_ok());
        for fault in [
            |d: &mut DecisionMsg| d.code = 99,
            |d: &mut DecisionMsg| d.n_group = MAX_GROUP as u32 + 1,
            |d: &mut DecisionMsg| d.n_group = 0,
            |d: &mut DecisionMsg| d.group[1] = d.group[0],
            |d: &mut DecisionMsg| d.group[0] = 10_000,
            |d: &mut DecisionMsg| d.delta_j = f64::NAN,
            |d: &mut DecisionMsg| d.slot = 1_000_000,
            |d: &mut DecisionMsg| d.repeat = 2,
        ] {
            let mut d = accepted;
            fault(&mut d);
            assert!(refused(check::decision(&sc, &d)), "{d:?}");
        }

        let states: Vec<UavStateMsg> = sc
            .uavs
            .iter()
            .map(|u| {
                state_to_msg(&fortune_model::state::UavState {
                    uav: u.id,
                    slot: 0,
                    pos: [u.start[0], u.start[1], 0.0],
                    speed: 0.0,
                    energy_used_j: 0.0,
                    energy_left_j: u.battery_j,
                    activity: fortune_model::state::Activity::Ground,
                    target: None,
                })
            })
            .collect();
        let fh = FleetHeader {
            phase: phase::BOUNDARY,
            n_uavs: n,
            ..Default::default()
        };
        assert!(check::fleet(&sc, &fh, &states).is_ok());
        assert!(refused(check::fleet(
            &sc,
            &FleetHeader {
                n_uavs: n + 1,
                ..fh
            },
            &states
        )));
        assert!(refused(check::fleet(
            &sc,
            &FleetHeader { phase: 9, ..fh },
            &states
        )));
        assert!(refused(check::fleet(&sc, &fh, &states[1..])));
        let mut nan = states.clone();
        nan[0].energy_left_j = f64::NAN;
        assert!(refused(check::fleet(&sc, &fh, &nan)));

        let pb = fortune_plan::Problem::new(&sc, sc.offline_tasks()).unwrap();
        let out = fortune_plan::run(
            &pb,
            fortune_plan::Method::Disg,
            3,
            &Default::default(),
            &mut |_| {},
        );
        let segs = plan_to_msgs(&out.plan);
        let ph = PlanHeader {
            n_uavs: n,
            n_segments: segs.len() as u32,
            scenario_hash: 7,
            ..Default::default()
        };
        assert!(check::plan(&sc, 7, &ph, &segs).is_ok());
        assert_eq!(check::plan(&sc, 8, &ph, &segs), Err(Refusal::Scenario));
        assert!(refused(check::plan(&sc, 7, &ph, &segs[1..])));
        let mut bad_segs = segs.clone();
        bad_segs[0].t1 = f64::INFINITY;
        assert!(refused(check::plan(&sc, 7, &ph, &bad_segs)));

        let uh = UpdateHeader {
            n_uavs: 1,
            slot: 3,
            ..Default::default()
        };
        let seg = segs[0];
        assert!(check::update(&sc, &uh, &[seg]).is_ok());
        assert!(refused(check::update(
            &sc,
            &UpdateHeader { n_uavs: 0, ..uh },
            &[seg]
        )));
        assert!(refused(check::update(
            &sc,
            &uh,
            &[SegmentMsg { uav: 1, ..seg }]
        )));

        let ch = ClockMsg {
            kind: clock::CLOSE,
            slot: 4,
            ..Default::default()
        };
        assert!(check::clock(&sc, &ch).is_ok());
        assert!(refused(check::clock(&sc, &ClockMsg { kind: 7, ..ch })));
        assert!(refused(check::clock(
            &sc,
            &ClockMsg {
                slot: sc.params.slots + 1,
                ..ch
            }
        )));
        assert!(refused(check::control(&ControlMsg {
            command: 9,
            ..Default::default()
        })));
    }

    /// A forged header that fails its content check must not advance its
    /// sender's sequence: the real next message still gets through.
    #[test]
    fn a_refused_message_does_not_advance_the_sequence() {
        let mut g = Gate::new("test/forged");
        assert!(g.admit(&header(1), || Ok(())));
        assert!(!g.admit(&header(1_000), || Err(Refusal::invalid("forged"))));
        assert!(g.admit(&header(2), || Ok(())));
    }
}
