//! `fortune-inject --fuzz SEED`: publishes random messages on every topic
//! a peer can write, each one invalid by construction — another schema
//! version, slice lengths that disagree with their header, NaN and
//! infinities, ids and slots out of range, and verbatim replays of real
//! messages (old sequence numbers). A well-formed deployment refuses every
//! one, counts and logs it, and flies the same mission as without the
//! fuzzer. The report says how many messages of each kind went to each
//! topic.

use anyhow::Result;
use fortune_interfaces::topics;
use fortune_interfaces::{
    AlertMsg, ClockMsg, ControlMsg, DecisionMsg, FleetHeader, Header, HeartbeatMsg, MAX_GROUP,
    ObservationMsg, PlanHeader, PoiWindowMsg, Ports, ReplanHeader, RouteStepMsg, RoutesHeader,
    SCHEMA_VERSION, SegmentMsg, SlotDoneMsg, UavStateMsg, UpdateHeader, WindowsHeader, clock,
    now_ns, phase, role,
};
use fortune_model::{PoiKind, Scenario};
use fortune_wire::gate::{Gate, check};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};
use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

type Out<P> = fortune_interfaces::Out<fortune_interfaces::Ipc, P, ()>;
type SliceOut<T, H> = fortune_interfaces::Out<fortune_interfaces::Ipc, [T], H>;
type In<P> = fortune_interfaces::In<fortune_interfaces::Ipc, P, ()>;

/// The fuzzer's publishers, one per topic.
struct Outs {
    alerts: Out<AlertMsg>,
    decisions: Out<DecisionMsg>,
    clock: Out<ClockMsg>,
    slot_done: Out<SlotDoneMsg>,
    control: Out<ControlMsg>,
    heartbeat: Out<HeartbeatMsg>,
    observations: Out<ObservationMsg>,
    fleet: SliceOut<UavStateMsg, FleetHeader>,
    windows: SliceOut<PoiWindowMsg, WindowsHeader>,
    plan: SliceOut<SegmentMsg, PlanHeader>,
    routes: SliceOut<RouteStepMsg, RoutesHeader>,
    updates: SliceOut<SegmentMsg, UpdateHeader>,
    update_routes: SliceOut<RouteStepMsg, UpdateHeader>,
    replans: SliceOut<u8, ReplanHeader>,
}

/// Real messages heard, to replay later.
struct Ears {
    alerts: In<AlertMsg>,
    decisions: In<DecisionMsg>,
    slot_done: In<SlotDoneMsg>,
    heartbeat: In<HeartbeatMsg>,
    fleet: fortune_interfaces::In<fortune_interfaces::Ipc, [UavStateMsg], FleetHeader>,
}

/// A captured message, replayed once it is old enough that every receiver
/// has seen the original.
enum Captured {
    Alert(AlertMsg),
    Decision(DecisionMsg),
    SlotDone(SlotDoneMsg),
    Heartbeat(HeartbeatMsg),
    Fleet(FleetHeader, Vec<UavStateMsg>),
}

const REPLAY_AFTER: Duration = Duration::from_millis(300);

pub struct FuzzConfig {
    pub seed: u64,
    /// Messages per second.
    pub rate: f64,
    /// Stop after this long even if the mission goes on.
    pub max_s: f64,
    pub connect_s: f64,
}

/// Alert ids the fuzzer uses: far from any injector's, so that the
/// adjuster's answers to them are never mistaken for a real alert's.
const FUZZ_ALERT_IDS: u32 = 0x8000_0000;

struct Fuzzer<'a> {
    sc: &'a Scenario,
    hash: u64,
    rng: ChaCha8Rng,
    seq: u64,
    sent: BTreeMap<&'static str, BTreeMap<&'static str, u64>>,
}

impl Fuzzer<'_> {
    /// A header every receiver would accept but for its content.
    fn header(&mut self) -> Header {
        self.seq += 1;
        Header {
            schema: SCHEMA_VERSION,
            sender: self.rng.random_range(role::FORECAST..=role::SUPERVISOR),
            instance: std::process::id(),
            port: u32::MAX,
            seq: self.seq,
            sent_ns: now_ns(),
        }
    }

    /// `kind` is "schema" (the header is another version's) or "invalid"
    /// (the content is broken): picks one at random and returns its header.
    fn pick(&mut self) -> (&'static str, Header) {
        let mut h = self.header();
        if self.rng.random_bool(0.2) {
            h.schema = SCHEMA_VERSION + self.rng.random_range(1..1000);
            ("schema", h)
        } else {
            ("invalid", h)
        }
    }

    fn count(&mut self, topic: &'static str, kind: &'static str) {
        *self.sent.entry(topic).or_default().entry(kind).or_default() += 1;
    }

    fn bad_f64(&mut self) -> f64 {
        [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][self.rng.random_range(0..3)]
    }

    /// A UAV id past the fleet.
    fn bad_uav(&mut self) -> u32 {
        self.sc.uavs.len() as u32 + self.rng.random_range(0..1000)
    }

    /// A slot past the horizon.
    fn bad_slot(&mut self) -> u32 {
        self.sc.params.slots + 1 + self.rng.random_range(0..1_000_000)
    }

    fn segment(&mut self, uav: u32) -> SegmentMsg {
        SegmentMsg {
            uav,
            t0: 0.0,
            t1: 1.0,
            from: [1.0, 1.0, 0.0],
            to: [2.0, 2.0, 0.0],
            speed: f64::NAN,
            ..Default::default()
        }
    }

    fn alert(&mut self, out: &mut Out<AlertMsg>) -> Result<()> {
        let (kind, header) = self.pick();
        let sc = self.sc;
        let mut a = AlertMsg {
            header,
            id: FUZZ_ALERT_IDS | self.rng.random_range(0..FUZZ_ALERT_IDS),
            start: sc.params.t0,
            end: sc.params.t0 + 1,
            x: sc.map.width_m / 2.0,
            y: sc.map.height_m / 2.0,
            h: sc.params.h_max / 2.0,
            data_mbit: 10.0,
            reward: 1.0,
            ..Default::default()
        };
        match self.rng.random_range(0..6) {
            0 => a.x = self.bad_f64(),
            1 => a.reward = self.bad_f64(),
            2 => a.y = sc.map.height_m + 1.0 + self.rng.random_range(0.0..1e6),
            3 => (a.start, a.end) = (a.end, a.start),
            4 => a.end = self.bad_slot(),
            _ => a.data_mbit = -self.rng.random_range(0.0..1e3),
        }
        out.send_raw(a)?;
        self.count(topics::ALERTS.name, kind);
        Ok(())
    }

    fn observation(&mut self, out: &mut Out<ObservationMsg>) -> Result<()> {
        let (kind, header) = self.pick();
        let sc = self.sc;
        let type_ii: Vec<u32> = sc
            .pois
            .iter()
            .filter(|p| p.kind == PoiKind::TypeII)
            .map(|p| p.id.0)
            .collect();
        let mut m = ObservationMsg {
            header,
            poi: type_ii.first().copied().unwrap_or(0),
            step: 0,
            count: 10.0,
            scenario_hash: self.hash,
            ..Default::default()
        };
        // Whatever the PoI's next step is, none of these is a valid count.
        match self.rng.random_range(0..4) {
            0 => m.count = self.bad_f64(),
            1 => m.count = -1.0 - self.rng.random_range(0.0..1e3),
            2 => m.poi = sc.pois.len() as u32 + self.rng.random_range(0..1000),
            _ => m.scenario_hash = !self.hash | 1,
        }
        out.send_raw(m)?;
        self.count(topics::OBSERVATIONS.name, kind);
        Ok(())
    }

    fn decision(&mut self, out: &mut Out<DecisionMsg>) -> Result<()> {
        let (kind, header) = self.pick();
        let mut d = DecisionMsg {
            header,
            alert: self.rng.random_range(0..100),
            slot: self.sc.params.t0,
            n_group: 1,
            delta_j: 1.0,
            ..Default::default()
        };
        match self.rng.random_range(0..5) {
            0 => d.code = 100 + self.rng.random_range(0..1000),
            1 => d.n_group = MAX_GROUP as u32 + 1 + self.rng.random_range(0..100),
            2 => d.group[0] = self.bad_uav(),
            3 => d.n_group = 0,
            _ => d.delta_j = f64::INFINITY,
        }
        out.send_raw(d)?;
        self.count(topics::DECISIONS.name, kind);
        Ok(())
    }

    fn clock(&mut self, out: &mut Out<ClockMsg>) -> Result<()> {
        let (kind, header) = self.pick();
        let mut c = ClockMsg {
            header,
            kind: clock::CLOSE,
            slot: self.sc.params.t0,
            ..Default::default()
        };
        if self.rng.random_bool(0.5) {
            c.kind = 2 + self.rng.random_range(0..100);
        } else {
            c.slot = self.bad_slot();
        }
        out.send_raw(c)?;
        self.count(topics::CLOCK.name, kind);
        Ok(())
    }

    fn slot_done(&mut self, out: &mut Out<SlotDoneMsg>) -> Result<()> {
        let (kind, header) = self.pick();
        let mut d = SlotDoneMsg {
            header,
            slot: self.sc.params.t0,
            ..Default::default()
        };
        if self.rng.random_bool(0.5) {
            d.slot = self.bad_slot();
        } else {
            d.updates = 1 + self.rng.random_range(0..100);
        }
        out.send_raw(d)?;
        self.count(topics::SLOT_DONE.name, kind);
        Ok(())
    }

    fn control(&mut self, out: &mut Out<ControlMsg>) -> Result<()> {
        let (kind, header) = self.pick();
        // A SHUTDOWN of the right schema would be obeyed (docs/security.md):
        // schema faults carry one, content faults an unknown command.
        let command = if kind == "schema" {
            fortune_interfaces::command::SHUTDOWN
        } else {
            3 + self.rng.random_range(0..1000)
        };
        out.send_raw(ControlMsg {
            header,
            command,
            ..Default::default()
        })?;
        self.count(topics::CONTROL.name, kind);
        Ok(())
    }

    fn heartbeat(&mut self, out: &mut Out<HeartbeatMsg>) -> Result<()> {
        let (kind, mut header) = self.pick();
        let mut h = HeartbeatMsg {
            state: fortune_interfaces::state::READY,
            ..Default::default()
        };
        if kind == "schema" {
            header.sender = role::FLEET;
        } else if self.rng.random_bool(0.5) {
            h.state = 4 + self.rng.random_range(0..100);
        } else {
            header.sender = 8 + self.rng.random_range(0..100);
        }
        h.header = header;
        out.send_raw(h)?;
        self.count(topics::HEARTBEAT.name, kind);
        Ok(())
    }

    fn fleet(&mut self, out: &mut SliceOut<UavStateMsg, FleetHeader>) -> Result<()> {
        let (kind, header) = self.pick();
        let n = self.sc.uavs.len();
        let mut uavs: Vec<UavStateMsg> = (0..n as u32)
            .map(|u| UavStateMsg {
                uav: u,
                ..Default::default()
            })
            .collect();
        let mut h = FleetHeader {
            header,
            slot: self.sc.params.t0,
            open: self.sc.params.t0,
            // A DONE that were trusted would end the mission for its
            // receivers.
            phase: phase::DONE,
            n_uavs: n as u32,
            ..Default::default()
        };
        match self.rng.random_range(0..4) {
            0 => h.n_uavs = n as u32 + 1 + self.rng.random_range(0..10),
            1 => h.phase = 4 + self.rng.random_range(0..100),
            2 => {
                if let Some(u) = uavs.first_mut() {
                    u.pos[0] = self.bad_f64();
                } else {
                    h.n_uavs = 1;
                }
            }
            _ => {
                uavs.push(UavStateMsg::default());
                h.n_uavs = uavs.len() as u32;
            }
        }
        out.send_slice_raw(h, &uavs)?;
        self.count(topics::FLEET_STATE.name, kind);
        Ok(())
    }

    fn windows(&mut self, out: &mut SliceOut<PoiWindowMsg, WindowsHeader>) -> Result<()> {
        let (kind, header) = self.pick();
        let sc = self.sc;
        let type_ii = sc
            .pois
            .iter()
            .find(|p| p.kind == PoiKind::TypeII)
            .map(|p| p.id.0);
        let mut ws = vec![PoiWindowMsg {
            poi: type_ii.unwrap_or(sc.pois.len() as u32),
            start: 0,
            end: 1,
            set: 0,
        }];
        let mut h = WindowsHeader {
            header,
            revision: 1 + self.rng.random_range(0..1000),
            n_windows: 1,
            scenario_hash: self.hash,
            ..Default::default()
        };
        match self.rng.random_range(0..5) {
            0 => h.n_windows = 2 + self.rng.random_range(0..100),
            1 => ws[0].poi = sc.pois.len() as u32 + self.rng.random_range(0..1000),
            2 => (ws[0].start, ws[0].end) = (5, 2),
            3 => ws[0].end = self.bad_slot(),
            _ => h.scenario_hash = !self.hash | 1,
        }
        out.send_slice_raw(h, &ws)?;
        self.count(topics::WINDOWS.name, kind);
        Ok(())
    }

    fn plan(&mut self, out: &mut SliceOut<SegmentMsg, PlanHeader>) -> Result<()> {
        let (kind, header) = self.pick();
        let n = self.sc.uavs.len() as u32;
        let mut segs = vec![self.segment(0)];
        let mut h = PlanHeader {
            header,
            revision: 1 + self.rng.random_range(0..1000),
            n_uavs: n,
            n_segments: 1,
            scenario_hash: self.hash,
            ..Default::default()
        };
        match self.rng.random_range(0..4) {
            0 => h.n_segments = 2 + self.rng.random_range(0..100),
            1 => segs[0].uav = self.bad_uav(),
            2 => segs[0].t1 = self.bad_f64(),
            _ => h.scenario_hash = !self.hash | 1,
        }
        out.send_slice_raw(h, &segs)?;
        self.count(topics::PLAN.name, kind);
        Ok(())
    }

    fn routes(&mut self, out: &mut SliceOut<RouteStepMsg, RoutesHeader>) -> Result<()> {
        let (kind, header) = self.pick();
        let mut steps = vec![RouteStepMsg::default()];
        let mut h = RoutesHeader {
            header,
            revision: 1 + self.rng.random_range(0..1000),
            n_steps: 1,
            n_uavs: self.sc.uavs.len() as u32,
            scenario_hash: self.hash,
        };
        match self.rng.random_range(0..3) {
            0 => h.n_steps = 0,
            1 => steps[0].uav = self.bad_uav(),
            _ => h.scenario_hash = !self.hash | 1,
        }
        out.send_slice_raw(h, &steps)?;
        self.count(topics::ROUTES.name, kind);
        Ok(())
    }

    /// An update header with one fault (or none, for `clean`).
    fn update_header(&mut self, header: Header) -> UpdateHeader {
        let mut h = UpdateHeader {
            header,
            slot: self.sc.params.t0,
            alert: self.rng.random_range(0..100),
            n_uavs: 1,
            ..Default::default()
        };
        match self.rng.random_range(0..3) {
            0 => h.n_uavs = 0,
            1 => h.n_uavs = MAX_GROUP as u32 + 1 + self.rng.random_range(0..100),
            _ => h.uavs[0] = self.bad_uav(),
        }
        h
    }

    fn update(&mut self, out: &mut SliceOut<SegmentMsg, UpdateHeader>) -> Result<()> {
        let (kind, header) = self.pick();
        let h = self.update_header(header);
        let segs = vec![self.segment(0)];
        out.send_slice_raw(h, &segs)?;
        self.count(topics::UPDATES.name, kind);
        Ok(())
    }

    fn update_routes(&mut self, out: &mut SliceOut<RouteStepMsg, UpdateHeader>) -> Result<()> {
        let (kind, header) = self.pick();
        let h = self.update_header(header);
        out.send_slice_raw(h, &[RouteStepMsg::default()])?;
        self.count(topics::UPDATE_ROUTES.name, kind);
        Ok(())
    }

    fn replan(&mut self, out: &mut SliceOut<u8, ReplanHeader>) -> Result<()> {
        let (kind, header) = self.pick();
        let garbage: Vec<u8> = (0..self.rng.random_range(1..64))
            .map(|_| self.rng.random())
            .collect();
        let mut h = ReplanHeader {
            header,
            slot: self.sc.params.t0 + 1,
            revision: 2,
            len: garbage.len() as u64,
            scenario_hash: self.hash,
            ..Default::default()
        };
        if self.rng.random_bool(0.5) {
            h.scenario_hash = !self.hash | 1;
        }
        out.send_slice_raw(h, &garbage)?;
        self.count(topics::REPLANS.name, kind);
        Ok(())
    }

    fn replay(&mut self, outs: &mut Outs, c: Captured) -> Result<()> {
        let topic = match c {
            Captured::Alert(m) => {
                outs.alerts.send_raw(m)?;
                topics::ALERTS.name
            }
            Captured::Decision(m) => {
                outs.decisions.send_raw(m)?;
                topics::DECISIONS.name
            }
            Captured::SlotDone(m) => {
                outs.slot_done.send_raw(m)?;
                topics::SLOT_DONE.name
            }
            Captured::Heartbeat(m) => {
                outs.heartbeat.send_raw(m)?;
                topics::HEARTBEAT.name
            }
            Captured::Fleet(h, uavs) => {
                outs.fleet.send_slice_raw(h, &uavs)?;
                topics::FLEET_STATE.name
            }
        };
        self.count(topic, "replay");
        Ok(())
    }
}

/// Run the fuzzer from the first slot flown until the mission is over (a
/// fleet state of phase DONE that passes the checks) or `max_s`; returns
/// the report.
pub fn run(
    cfg: &FuzzConfig,
    sc: &Scenario,
    hash: u64,
    ports: &Ports<'_, fortune_interfaces::Ipc>,
) -> Result<Value> {
    let refused = |e| anyhow::anyhow!("{e}");
    let mut outs = Outs {
        alerts: ports.alerts_out().map_err(refused)?,
        decisions: ports.decisions_out().map_err(refused)?,
        clock: ports.clock_out().map_err(refused)?,
        slot_done: ports.slot_done_out().map_err(refused)?,
        control: ports.control_out().map_err(refused)?,
        heartbeat: ports.heartbeat_out().map_err(refused)?,
        observations: ports.observations_out().map_err(refused)?,
        fleet: ports.fleet_out().map_err(refused)?,
        windows: ports.windows_out().map_err(refused)?,
        plan: ports.plan_out().map_err(refused)?,
        routes: ports.routes_out().map_err(refused)?,
        updates: ports.updates_out().map_err(refused)?,
        update_routes: ports.update_routes_out().map_err(refused)?,
        replans: ports.replans_out().map_err(refused)?,
    };
    let ears = Ears {
        alerts: ports.alerts_in().map_err(refused)?,
        decisions: ports.decisions_in().map_err(refused)?,
        slot_done: ports.slot_done_in().map_err(refused)?,
        heartbeat: ports.heartbeat_in().map_err(refused)?,
        fleet: ports.fleet_in().map_err(refused)?,
    };
    let mut f = Fuzzer {
        sc,
        hash,
        rng: ChaCha8Rng::seed_from_u64(cfg.seed),
        seq: 0,
        sent: BTreeMap::new(),
    };
    // Each real message is captured once (its replays come back to us).
    let mut gates: [Gate; 5] = [
        topics::FLEET_STATE.name,
        topics::ALERTS.name,
        topics::DECISIONS.name,
        topics::SLOT_DONE.name,
        topics::HEARTBEAT.name,
    ]
    .map(Gate::new);
    let mut captured: VecDeque<(Instant, Captured)> = VecDeque::new();
    let connect = Instant::now();
    let mut running = false;
    let mut over = false;
    let start = Instant::now();
    let period = Duration::from_secs_f64(1.0 / cfg.rate);
    let mut next = Instant::now();
    let mut tried = 0u64;
    while !over {
        // Hear: the fleet's progress, and real messages to replay.
        while let Some(s) = ears.fleet.receive().map_err(refused)? {
            let h = *s.user_header();
            if h.header.port == u32::MAX {
                continue; // ours
            }
            if gates[0].admit(&h.header, || check::fleet(sc, &h, s.payload())) {
                // The mission has begun once the fleet is past take-off: by
                // then every participant has subscribed.
                running |= h.slot > sc.params.t0 || h.phase == phase::RUNNING;
                over |= h.phase == phase::DONE;
                captured.push_back((Instant::now(), Captured::Fleet(h, s.payload().to_vec())));
            }
        }
        let ours = |h: &Header| h.port == u32::MAX;
        while let Some(s) = ears.alerts.receive().map_err(refused)? {
            if !ours(&s.header)
                && gates[1].admit(&s.header, || check::alert(sc, &s).map_err(|(_, r)| r))
            {
                captured.push_back((Instant::now(), Captured::Alert(*s)));
            }
        }
        while let Some(s) = ears.decisions.receive().map_err(refused)? {
            if !ours(&s.header) && gates[2].admit(&s.header, || check::decision(sc, &s)) {
                captured.push_back((Instant::now(), Captured::Decision(*s)));
            }
        }
        while let Some(s) = ears.slot_done.receive().map_err(refused)? {
            if !ours(&s.header) && gates[3].admit(&s.header, || check::slot_done(sc, &s)) {
                captured.push_back((Instant::now(), Captured::SlotDone(*s)));
            }
        }
        while let Some(s) = ears.heartbeat.receive().map_err(refused)? {
            if !ours(&s.header) && gates[4].admit(&s.header, || check::heartbeat(&s)) {
                captured.push_back((Instant::now(), Captured::Heartbeat(*s)));
            }
        }
        if !running {
            if connect.elapsed().as_secs_f64() > cfg.connect_s {
                anyhow::bail!(
                    "no fleet state after {:.0} s: is the deployment running?",
                    cfg.connect_s
                );
            }
            std::thread::sleep(Duration::from_millis(20));
            continue;
        }
        if over || start.elapsed().as_secs_f64() > cfg.max_s {
            break;
        }
        let now = Instant::now();
        if now < next {
            std::thread::sleep(next - now);
        }
        next += period;
        tried += 1;
        // One replay in four when one is old enough.
        if f.rng.random_bool(0.25)
            && captured
                .front()
                .is_some_and(|(at, _)| at.elapsed() >= REPLAY_AFTER)
        {
            // Replay a random old enough message, not always the oldest.
            let old = captured
                .iter()
                .take_while(|(at, _)| at.elapsed() >= REPLAY_AFTER)
                .count();
            let k = f.rng.random_range(0..old);
            let (_, c) = captured.remove(k).expect("in range");
            f.replay(&mut outs, c)?;
            continue;
        }
        match f.rng.random_range(0..14) {
            0 => f.alert(&mut outs.alerts)?,
            1 => f.observation(&mut outs.observations)?,
            2 => f.decision(&mut outs.decisions)?,
            3 => f.clock(&mut outs.clock)?,
            4 => f.slot_done(&mut outs.slot_done)?,
            5 => f.control(&mut outs.control)?,
            6 => f.heartbeat(&mut outs.heartbeat)?,
            7 => f.fleet(&mut outs.fleet)?,
            8 => f.windows(&mut outs.windows)?,
            9 => f.plan(&mut outs.plan)?,
            10 => f.routes(&mut outs.routes)?,
            11 => f.update(&mut outs.updates)?,
            12 => f.update_routes(&mut outs.update_routes)?,
            _ => f.replan(&mut outs.replans)?,
        }
        // Keep the capture bounded on a long mission.
        while captured.len() > 10_000 {
            captured.pop_front();
        }
    }
    let total: u64 = f.sent.values().flat_map(|k| k.values()).sum();
    Ok(json!({
        "seed": cfg.seed,
        "tried": tried,
        "sent": total,
        "duration_s": start.elapsed().as_secs_f64(),
        "mission_over": over,
        "per_topic": f.sent,
    }))
}
