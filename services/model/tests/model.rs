//! Integration tests: model.
//!
//! The evaluator and validator of `fortune-model` checked against
//! (1) hand-made scenarios whose outcome is computed by hand in the comments,
//! (2) an independent brute-force integrator of energy and eco penalty,
//! (3) mutants of valid planner plans that break one rule at a time,
//! (4) property tests on the crediting rules, (5) scenario-parser robustness
//! and (6) preset determinism.

// Test tables of closures and tuples: clearer inline than behind aliases.
#![allow(clippy::type_complexity, clippy::too_many_arguments)]

use fortune_model::evaluate::{self, Evaluation};
use fortune_model::physics;
use fortune_model::plan::{Plan, Segment, SegmentKind, UavPlan};
use fortune_model::presets::{self, Preset};
use fortune_model::validate::{self, Constraint, Violation};
use fortune_model::{
    Building, MapSpec, Params, Poi, PoiId, PoiKind, SCENARIO_SCHEMA, SCENARIO_VERSION, Scenario,
    ScenarioError, Slot, Target, Uav, UavId,
};
use fortune_plan::opt::Stopping;
use fortune_plan::{Method, Problem};
use proptest::prelude::*;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeMap, HashMap};
use std::sync::OnceLock;

// ---------------------------------------------------------------------------
// Building blocks: scenarios, hand-written flights, planner plans.
// ---------------------------------------------------------------------------

const DT: f64 = 60.0;

fn poi(
    id: u32,
    kind: PoiKind,
    x: f64,
    y: f64,
    h_poi: f64,
    data: f64,
    reward: f64,
    windows: Vec<[u32; 2]>,
) -> Poi {
    Poi {
        id: PoiId(id),
        kind,
        x,
        y,
        h_poi,
        data_mbit: data,
        reward,
        windows,
        observations: None,
    }
}

fn uav(id: u32, start: [f64; 2], end: [f64; 2], rate: f64, rho: f64) -> Uav {
    Uav {
        id: UavId(id),
        start,
        end,
        battery_j: 300_000.0,
        data_rate_mbit: rate,
        rho,
    }
}

/// A 2 × 2 km scenario with default parameters except the number of slots.
fn scenario(slots: u32, buildings: Vec<Building>, pois: Vec<Poi>, uavs: Vec<Uav>) -> Scenario {
    let sc = Scenario {
        schema: SCENARIO_SCHEMA.into(),
        version: SCENARIO_VERSION,
        name: "hand".into(),
        preset: None,
        seed: None,
        params: Params {
            slots,
            ..Params::default()
        },
        map: MapSpec {
            width_m: 2000.0,
            height_m: 2000.0,
        },
        buildings,
        pois,
        uavs,
        alerts: Vec::new(),
    };
    sc.validate().expect("hand-made scenario is valid");
    sc
}

/// Writes one UAV's segments in order, keeping time and position contiguous.
/// Vertical speed 4 m/s (SPEC §1); cruises at the given speed level.
struct Flight {
    segs: Vec<Segment>,
    t: f64,
    pos: [f64; 3],
}

impl Flight {
    fn from_ground(x: f64, y: f64) -> Self {
        Self {
            segs: Vec::new(),
            t: 0.0,
            pos: [x, y, 0.0],
        }
    }

    fn push(
        mut self,
        kind: SegmentKind,
        t1: f64,
        to: [f64; 3],
        speed: Option<f64>,
        target: Option<Target>,
    ) -> Self {
        self.segs.push(Segment {
            kind,
            t0: self.t,
            t1,
            from: self.pos,
            to,
            speed,
            target,
        });
        self.t = t1;
        self.pos = to;
        self
    }

    fn climb(self, h: f64) -> Self {
        let t1 = self.t + (h - self.pos[2]) / 4.0;
        let to = [self.pos[0], self.pos[1], h];
        self.push(SegmentKind::Climb, t1, to, None, None)
    }

    fn descend(self, h: f64) -> Self {
        let t1 = self.t + (self.pos[2] - h) / 4.0;
        let to = [self.pos[0], self.pos[1], h];
        self.push(SegmentKind::Descend, t1, to, None, None)
    }

    fn hover_until(self, t1: f64) -> Self {
        let to = self.pos;
        self.push(SegmentKind::Hover, t1, to, None, None)
    }

    fn cruise(self, x: f64, y: f64, v: f64) -> Self {
        let d = (x - self.pos[0]).hypot(y - self.pos[1]);
        let t1 = self.t + d / v;
        let to = [x, y, self.pos[2]];
        self.push(SegmentKind::Cruise, t1, to, Some(v), None)
    }

    fn collect_until(self, t1: f64, poi: u32) -> Self {
        let to = self.pos;
        self.push(
            SegmentKind::Collect,
            t1,
            to,
            None,
            Some(Target::Poi(PoiId(poi))),
        )
    }

    fn done(self, uav: u32) -> UavPlan {
        UavPlan {
            uav: UavId(uav),
            segments: self.segs,
        }
    }
}

fn hand_plan(sc: &Scenario, uavs: Vec<UavPlan>) -> Plan {
    let mut plan = Plan::new(sc, "hand", None);
    plan.uavs = uavs;
    plan.check(sc).expect("hand plan is structurally valid");
    plan
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[track_caller]
fn assert_close(actual: f64, expected: f64, tol: f64, what: &str) {
    assert!(
        close(actual, expected, tol),
        "{what}: got {actual}, expected {expected} (±{tol})"
    );
}

fn uav_summary(ev: &Evaluation, u: u32) -> &evaluate::UavSummary {
    ev.uavs
        .iter()
        .find(|s| s.uav == UavId(u))
        .expect("UAV evaluated")
}

fn plan_with(sc: &Scenario, method: Method, seed: u64, stop: &Stopping) -> Plan {
    let problem = Problem::new(sc, sc.offline_tasks()).expect("problem");
    fortune_plan::run(&problem, method, seed, stop, &mut |_| {}).plan
}

fn disg(sc: &Scenario) -> Plan {
    plan_with(sc, Method::Disg, 1, &Stopping::default())
}

fn small_es2a_budget() -> Stopping {
    Stopping {
        max_calls: 300,
        max_generations: 5,
        max_wall: None,
    }
}

/// Bounded proptest configuration without a failure-persistence file.
fn cfg(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn preset(p: Preset, seed: u64) -> Scenario {
    presets::generate(p, seed, None).expect("preset generates")
}

// ---------------------------------------------------------------------------
// 1. The evaluator on hand-made scenarios.
// ---------------------------------------------------------------------------

/// Scenario A: one UAV (rate 10 Mbit, ρ = 1.0) at depot (100, 100), 30 slots.
/// PoI 0: Type I at (580, 100), h_poi 60, 30 Mbit, reward 3.
/// PoI 1: Type II at (820, 100), h_poi 55, 30 Mbit, reward 4, windows [2,3], [6,8].
/// One building well off the path.
/// Tasks (PoI order, then windows): 0 = PoI 0 over [0, 29]; 1 = PoI 1 [2, 3];
/// 2 = PoI 1 [6, 8].
fn scenario_a() -> Scenario {
    scenario(
        30,
        vec![Building {
            x_min: 300.0,
            y_min: 300.0,
            x_max: 400.0,
            y_max: 400.0,
            height_m: 80.0,
        }],
        vec![
            poi(0, PoiKind::TypeI, 580.0, 100.0, 60.0, 30.0, 3.0, vec![]),
            poi(
                1,
                PoiKind::TypeII,
                820.0,
                100.0,
                55.0,
                30.0,
                4.0,
                vec![[2, 3], [6, 8]],
            ),
        ],
        vec![uav(0, [100.0, 100.0], [100.0, 100.0], 10.0, 1.0)],
    )
}

/// Plan A, all at 60 m:
/// - climb 0 → 60 m at the depot, 0..15 s; hover to 60 s (slot 0)
/// - cruise 480 m at 8 m/s to PoI 0, 60..120 s (slot 1)
/// - collect PoI 0 over 120..360 s = whole slots 2, 3, 4, 5
/// - cruise 240 m at 8 m/s to PoI 1, 360..390 s
/// - collect PoI 1 over 390..600 s: slot 6 only partly (390..420), whole slots 7, 8, 9
/// - cruise 720 m at 8 m/s home, 600..690 s; descend 60 → 0 m, 690..705 s (slot 11)
fn plan_a(sc: &Scenario) -> Plan {
    let f = Flight::from_ground(100.0, 100.0)
        .climb(60.0)
        .hover_until(60.0)
        .cruise(580.0, 100.0, 8.0)
        .collect_until(360.0, 0)
        .cruise(820.0, 100.0, 8.0)
        .collect_until(600.0, 1)
        .cruise(100.0, 100.0, 8.0)
        .descend(0.0);
    assert_close(f.t, 705.0, 1e-9, "landing time");
    hand_plan(sc, vec![f.done(0)])
}

#[test]
fn hand_plan_a_is_valid() {
    let sc = scenario_a();
    let v = validate::validate(&sc, &plan_a(&sc));
    assert!(v.is_empty(), "{v:#?}");
}

#[test]
fn hand_plan_a_evaluates_as_computed_by_hand() {
    let sc = scenario_a();
    let ev = evaluate::evaluate(&sc, &plan_a(&sc));
    assert_eq!(ev.tasks.len(), 3);
    // q at 60 m with ρ = 1: exp(−0.005·(60 − 50)) = exp(−0.05) = 0.951229424500714.
    let q = 0.951_229_424_500_714;

    // Task 0 (PoI 0, Type I, 30 Mbit): slots 2, 3, 4 give 10 + 10 + 10 = 30 → completed in
    // slot 4; slot 5 is extra hovering after completion and earns nothing (3 UAV-slots, not 4).
    // RoTC = 3, RoDQ = 0.5 · 3 · q = 1.426844136751071.
    let t0 = &ev.tasks[0];
    assert_eq!((t0.start, t0.end), (Slot(0), Slot(29)));
    assert_close(t0.collected_mbit, 30.0, 1e-12, "task 0 data");
    assert!(t0.completed);
    assert_eq!(t0.completion_slot, Some(Slot(4)));
    assert_eq!(
        t0.uav_slots, 3,
        "extra hovering after completion earns nothing"
    );
    assert_close(t0.quality_sum, 3.0 * q, 1e-12, "task 0 Σq");
    assert_close(t0.rotc, 3.0, 1e-12, "task 0 RoTC");
    assert_close(t0.rodq, 1.426_844_136_751_071, 1e-12, "task 0 RoDQ");

    // Task 1 (PoI 1, window [2, 3]): the UAV is at PoI 1 only from slot 6 on → nothing.
    let t1 = &ev.tasks[1];
    assert_eq!((t1.start, t1.end), (Slot(2), Slot(3)));
    assert_eq!(t1.collected_mbit, 0.0);
    assert!(!t1.completed);
    assert_eq!(t1.uav_slots, 0);

    // Task 2 (PoI 1, window [6, 8], 30 Mbit): slot 6 is a partial collecting slot (30 s) and
    // earns nothing; slots 7, 8 are whole and inside → 20 Mbit; slot 9 is whole but outside
    // the true window → no credit. 20 < 30: not completed, pays 0 (RoTC = RoDQ = 0) although
    // Σq = 2q is recorded.
    let t2 = &ev.tasks[2];
    assert_eq!((t2.start, t2.end), (Slot(6), Slot(8)));
    assert_close(t2.collected_mbit, 20.0, 1e-12, "task 2 data");
    assert!(!t2.completed);
    assert_eq!(t2.completion_slot, None);
    assert_eq!(t2.uav_slots, 2);
    assert_close(t2.quality_sum, 2.0 * q, 1e-12, "task 2 Σq");
    assert_eq!(
        (t2.rotc, t2.rodq),
        (0.0, 0.0),
        "an incomplete task pays nothing"
    );
    let counted: Vec<u32> = ev
        .slot_counts
        .iter()
        .filter(|c| c.task.0 == 2)
        .map(|c| c.slot.0)
        .collect();
    assert_eq!(counted, vec![7, 8]);

    // Eco penalty, f(h) = 0.05 / (1 + exp(0.1 (h − 100))):
    // slot 0: ∫h = climb ½·15·60 = 450 + hover 45·60 = 2700 → 3150 / 60 s = 52.5 m, full slot
    //         → f(52.5) = 0.04957112572931441
    // slots 1..=10 at 60 m → 10 · f(60) = 10 · 0.049100689501895424
    // slot 11: cruise 30 s at 60 m (1800) + descent 15 s from 60 to 0 (450) = 2250 over 45 s
    //         → mean 50 m, airborne 45/60 → 0.75 · f(50) = 0.75 · 0.049665357453785766
    // total = 0.577827038838608
    let eco = 0.577_827_038_838_608;
    assert_close(ev.r_minus, eco, 1e-12, "eco penalty");
    assert_close(uav_summary(&ev, 0).eco_penalty, eco, 1e-12, "UAV 0 eco");
    assert_close(
        uav_summary(&ev, 0).airborne_slots,
        705.0 / 60.0,
        1e-12,
        "airborne slots",
    );

    // Energy: P(0)·(15 + 45 + 450 + 15) s + P(8)·(60 + 30 + 90) s + m g Δh / η
    //       = 168.49·525 + 129.00785095199333·180 + 3·9.81·60/0.75 = 114033.0631713588 J.
    let p = &sc.params;
    let by_hand = 525.0 * physics::power_w(p, 0.0)
        + 180.0 * physics::power_w(p, 8.0)
        + 3.0 * 9.81 * 60.0 / 0.75;
    assert_close(by_hand, 114_033.063_171_358_8, 1e-6, "hand energy");
    assert_close(uav_summary(&ev, 0).energy_j, by_hand, 1e-6, "UAV 0 energy");
    assert_close(ev.energy_j, by_hand, 1e-6, "fleet energy");

    // R_net = 3 + 1.426844136751071 − 0.577827038838608 = 3.849017097912463.
    assert_close(ev.r_plus, 3.0 + 1.426_844_136_751_071, 1e-12, "R+");
    assert_close(ev.r_net, 3.849_017_097_912_463, 1e-12, "R_net");
    assert_close(
        ev.off_f2,
        3.849_017_097_912_463,
        1e-12,
        "OffF2 (no Type III)",
    );
    // OffTCR = 1 completed of 3 tasks.
    assert_close(ev.off_tcr.unwrap(), 1.0 / 3.0, 1e-12, "OffTCR");
    assert_eq!((ev.tasks_type_i_ii, ev.completed_type_i_ii), (3, 1));
    assert_eq!(ev.f3tsr, None);
}

/// Scenario B: two UAVs cooperate on one Type-II PoI at (1000, 1000): h_poi 70, 35 Mbit,
/// reward 5, window [3, 5]. UAV 0: rate 10, ρ 0.9, collects at 70 m. UAV 1: rate 15,
/// ρ 1.2, collects at 80 m. Both arrive at the end of slot 2 and collect slots 3, 4, 5.
fn scenario_b() -> Scenario {
    scenario(
        20,
        vec![],
        vec![poi(
            0,
            PoiKind::TypeII,
            1000.0,
            1000.0,
            70.0,
            35.0,
            5.0,
            vec![[3, 5]],
        )],
        vec![
            uav(0, [1000.0, 520.0], [1000.0, 520.0], 10.0, 0.9),
            uav(1, [520.0, 1000.0], [1000.0, 1480.0], 15.0, 1.2),
        ],
    )
}

fn plan_b(sc: &Scenario) -> Plan {
    // UAV 0: climb 0 → 70 m in 17.5 s, hover to 120 s, cruise 480 m at 8 m/s (slot 2),
    // collect 180..360 s (slots 3, 4, 5), cruise back 360..420 s, descend 420..437.5 s.
    let u0 = Flight::from_ground(1000.0, 520.0)
        .climb(70.0)
        .hover_until(120.0)
        .cruise(1000.0, 1000.0, 8.0)
        .collect_until(360.0, 0)
        .cruise(1000.0, 520.0, 8.0)
        .descend(0.0);
    // UAV 1: climb 0 → 80 m in 20 s, hover to 120 s, cruise 480 m (slot 2), collect slots
    // 3..5, cruise 480 m to its own end depot (1000, 1480), descend 420..440 s.
    let u1 = Flight::from_ground(520.0, 1000.0)
        .climb(80.0)
        .hover_until(120.0)
        .cruise(1000.0, 1000.0, 8.0)
        .collect_until(360.0, 0)
        .cruise(1000.0, 1480.0, 8.0)
        .descend(0.0);
    // Listed with UAV 1 first: counting must follow UAV ids, not plan order.
    hand_plan(sc, vec![u1.done(1), u0.done(0)])
}

#[test]
fn hand_plan_b_is_valid() {
    let sc = scenario_b();
    let v = validate::validate(&sc, &plan_b(&sc));
    assert!(v.is_empty(), "{v:#?}");
}

#[test]
fn hand_plan_b_cooperation_counts_lower_id_first() {
    let sc = scenario_b();
    let ev = evaluate::evaluate(&sc, &plan_b(&sc));
    assert_eq!(ev.tasks.len(), 1);
    let t = &ev.tasks[0];
    // Slot 3: UAV 0 (10) + UAV 1 (15) = 25 < 35, both counted.
    // Slot 4: UAV 0 first (lower id): 25 + 10 = 35 ≥ 35 → completed in slot 4;
    //         UAV 1 is not counted; slot 5 counts nobody.
    assert_close(t.collected_mbit, 35.0, 1e-12, "data");
    assert!(t.completed);
    assert_eq!(t.completion_slot, Some(Slot(4)));
    assert_eq!(t.uav_slots, 3);
    assert_eq!(t.contributors, vec![UavId(0), UavId(1)]);
    let counts: Vec<(u32, Vec<UavId>)> = ev
        .slot_counts
        .iter()
        .map(|c| (c.slot.0, c.uavs.clone()))
        .collect();
    assert_eq!(
        counts,
        vec![(3, vec![UavId(0), UavId(1)]), (4, vec![UavId(0)])]
    );
    // q0 = 0.9·exp(−0.005·20) = 0.8143536762323635; q1 = 1.2·exp(−0.005·30) = 1.0328495717100694.
    // Σq = 2·q0 + q1 = 2.6615569241747963 (UAV 1 counted in slot 4 would give q0 + 2 q1);
    // RoDQ = 0.5·Σq = 1.3307784620873981; RoTC = 5.
    assert_close(t.quality_sum, 2.661_556_924_174_796_3, 1e-12, "Σq");
    assert_close(t.rodq, 1.330_778_462_087_398_1, 1e-12, "RoDQ");
    assert_close(t.rotc, 5.0, 1e-12, "RoTC");
    // Eco, UAV 0: slot 0: (½·17.5·70 + 42.5·70)/60 = 3587.5/60 = 59.79 m → f = 0.04911890458040511;
    //   slots 1..=6 at 70 m: 6·0.047628706341121665; slot 7: descent 17.5 s, mean 35 m:
    //   0.049924940887163156·17.5/60 → 0.3494525837192244.
    // UAV 1: slot 0: (½·20·80 + 40·80)/60 = 66.67 m → 0.04827774021668944; slots 1..=6 at
    //   80 m: 6·0.04403985389889412; slot 7: 20 s, mean 40 m: 0.04987636884216827/3
    //   → 0.32914231989077697. Total 0.6785949036100014.
    assert_close(
        uav_summary(&ev, 0).eco_penalty,
        0.349_452_583_719_224_4,
        1e-12,
        "UAV 0 eco",
    );
    assert_close(
        uav_summary(&ev, 1).eco_penalty,
        0.329_142_319_890_776_97,
        1e-12,
        "UAV 1 eco",
    );
    assert_close(ev.r_minus, 0.678_594_903_610_001_4, 1e-12, "eco");
    // R_net = 5 + 1.3307784620873981 − 0.6785949036100014 = 5.652183558477397.
    assert_close(ev.r_net, 5.652_183_558_477_397, 1e-12, "R_net");
    assert_eq!(ev.off_tcr, Some(1.0));
}

#[test]
fn collection_partly_after_the_window_earns_only_inside_slots() {
    // Plan B two slots later: both UAVs hover until 240 s, cruise in slot 4 and collect
    // slots 5, 6, 7. Only slot 5 lies in the window [3, 5]: 10 + 15 = 25 < 35 → incomplete,
    // pays 0; slots 6 and 7 are credited to no task.
    let sc = scenario_b();
    let mut plan = plan_b(&sc);
    for up in &mut plan.uavs {
        for s in &mut up.segments {
            match s.kind {
                SegmentKind::Climb => {}
                SegmentKind::Hover => s.t1 += 2.0 * DT,
                _ => {
                    s.t0 += 2.0 * DT;
                    s.t1 += 2.0 * DT;
                }
            }
        }
    }
    let v = validate::validate(&sc, &plan);
    assert!(v.is_empty(), "{v:#?}");
    let ev = evaluate::evaluate(&sc, &plan);
    let t = &ev.tasks[0];
    assert_close(
        t.collected_mbit,
        25.0,
        1e-12,
        "only slot 5 is inside [3, 5]",
    );
    assert!(!t.completed);
    assert_eq!(t.completion_slot, None);
    assert_eq!(t.uav_slots, 2);
    assert_eq!(t.reward(), 0.0);
    assert_eq!(ev.r_plus, 0.0);
    assert!(ev.r_net < 0.0, "only the eco penalty remains: {}", ev.r_net);
    assert_close(ev.r_net, -ev.r_minus, 1e-15, "R_net = −R−");
}

#[test]
fn type_i_window_starts_at_t0() {
    // Scenario A with t0 = 3: task 0 (Type I) is [3, 29], so slot 2 no longer counts and
    // slots 3, 4, 5 complete it in slot 5 (the former "extra" slot now counts). PoI 1's
    // window [2, 3] is clipped to [3, 3]. The plan takes off at 0 s < 180 s: Horizon.
    let mut sc = scenario_a();
    sc.params.t0 = 3;
    let plan = plan_a(&sc);
    let ev = evaluate::evaluate(&sc, &plan);
    assert_eq!((ev.tasks[0].start, ev.tasks[0].end), (Slot(3), Slot(29)));
    assert_eq!(ev.tasks[0].completion_slot, Some(Slot(5)));
    assert_eq!(ev.tasks[0].uav_slots, 3);
    assert_eq!((ev.tasks[1].start, ev.tasks[1].end), (Slot(3), Slot(3)));
    let v = validate::validate(&sc, &plan);
    let x = expect_flag(&v, Constraint::Horizon, UavId(0), Some(0), "t0 = 3");
    assert_eq!(x.slot, Some(0));
    assert_eq!(kinds(&v), vec![Constraint::Horizon], "{v:#?}");
}

#[test]
fn battery_boundary_by_hand() {
    // Plan A needs 114033.0631713588 J (see above): a battery of 114033 J runs out in the
    // final descent (segment 7), one of 114034 J does not.
    let mut sc = scenario_a();
    let plan = plan_a(&sc);
    sc.uavs[0].battery_j = 114_033.0;
    let v = validate::validate(&sc, &plan);
    let x = expect_flag(
        &v,
        Constraint::C1Energy,
        UavId(0),
        Some(7),
        "battery 114033 J",
    );
    assert_eq!(x.slot, Some(11), "the descent ends at 705 s, in slot 11");
    sc.uavs[0].battery_j = 114_034.0;
    assert!(validate::validate(&sc, &plan).is_empty());
    // Half the battery: empty after the first collect (segments 0..=3 use
    // 168.49·60 + 2354.4 + 129.008·60 + 168.49·240 = 60641.9 J > 57016.5 J, while
    // segments 0..=2 use 20204.3 J).
    sc.uavs[0].battery_j = 114_033.0 / 2.0;
    let v = validate::validate(&sc, &plan);
    expect_flag(&v, Constraint::C1Energy, UavId(0), Some(3), "half battery");
}

/// A one-UAV plan that cruises at `h` from (x0, y) to (x1, y) in scenario A (building
/// [300, 400]² of 80 m, inflated by 10 m: [290, 410]², top 90 m), starting at a depot
/// placed at (x0, y).
fn c4_probe(x0: f64, x1: f64, y: f64, h: f64) -> Vec<Violation> {
    let mut sc = scenario_a();
    sc.uavs[0].start = [x0, y];
    sc.uavs[0].end = [x1, y];
    let f = Flight::from_ground(x0, y)
        .climb(h)
        .hover_until(60.0)
        .cruise(x1, y, 8.0)
        .descend(0.0);
    let plan = hand_plan(&sc, vec![f.done(0)]);
    validate::validate(&sc, &plan)
}

fn has_c4(v: &[Violation]) -> bool {
    v.iter().any(|x| x.constraint == Constraint::C4Building)
}

#[test]
fn c4_geometry_by_hand() {
    // Straight through the box below its inflated top (90 m): blocked.
    let v = c4_probe(100.0, 580.0, 350.0, 60.0);
    assert!(has_c4(&v), "{v:#?}");
    let x = v
        .iter()
        .find(|x| x.constraint == Constraint::C4Building)
        .unwrap();
    assert_eq!(
        (x.uav, x.segment, x.slot),
        (Some(UavId(0)), Some(2), Some(1)),
        "the cruise in slot 1"
    );
    // Between the building top (80 m) and the inflated top (90 m): still blocked.
    assert!(has_c4(&c4_probe(100.0, 580.0, 350.0, 85.0)));
    // Above the inflated top: free.
    assert!(!has_c4(&c4_probe(100.0, 580.0, 350.0, 95.0)));
    // Grazing the inflated footprint (y = 410 exactly): free; 0.1 m inside: blocked;
    // inside the margin but outside the footprint (y = 405): blocked.
    assert!(!has_c4(&c4_probe(100.0, 580.0, 410.0, 60.0)));
    assert!(has_c4(&c4_probe(100.0, 580.0, 409.9, 60.0)));
    assert!(has_c4(&c4_probe(100.0, 580.0, 405.0, 60.0)));
    // Stopping 1 m short of the inflated box: free.
    assert!(!has_c4(&c4_probe(100.0, 289.0, 350.0, 60.0)));
}

// ---------------------------------------------------------------------------
// 2. Brute force: energy and eco penalty by fine time steps.
// ---------------------------------------------------------------------------

/// Energy (J) and eco penalty of one UAV by stepping through its segments in
/// ≤ 0.1 s steps. Each segment is first cut at slot boundaries, so every step
/// belongs to one slot; altitude at the step midpoint. Uses only the power and
/// f_eco formulas of `physics`.
fn brute_force(p: &Params, segs: &[Segment]) -> (f64, f64) {
    const STEP: f64 = 0.1;
    let n = p.slots as usize;
    let mut airborne = vec![0.0f64; n];
    let mut h_time = vec![0.0f64; n];
    let mut energy = 0.0;
    let climb_force = p.power.mass_kg * p.power.g / p.power.eta; // J per metre climbed
    for s in segs {
        let dur = s.t1 - s.t0;
        if dur <= 0.0 {
            continue;
        }
        let v_h = (s.to[0] - s.from[0]).hypot(s.to[1] - s.from[1]) / dur;
        let v_z = (s.to[2] - s.from[2]) / dur;
        let power = physics::power_w(p, v_h);
        let mut a = s.t0;
        while a < s.t1 {
            let slot_end = ((a / DT).floor() + 1.0) * DT;
            let b = slot_end.min(s.t1);
            let steps = ((b - a) / STEP).ceil().max(1.0) as usize;
            let h = (b - a) / steps as f64;
            let slot = (a / DT).floor();
            for i in 0..steps {
                let mid = a + (i as f64 + 0.5) * h;
                let alt = s.from[2] + v_z * (mid - s.t0);
                energy += power * h;
                if v_z > 0.0 {
                    energy += climb_force * v_z * h;
                }
                if slot >= 0.0 && (slot as usize) < n {
                    airborne[slot as usize] += h;
                    h_time[slot as usize] += alt * h;
                }
            }
            a = b;
        }
    }
    let eco = (0..n)
        .filter(|&k| airborne[k] > 1e-9)
        .map(|k| physics::eco_penalty(p, h_time[k] / airborne[k]) * (airborne[k] / p.dt_s).min(1.0))
        .sum();
    (energy, eco)
}

fn check_brute_force(sc: &Scenario, plan: &Plan, what: &str) {
    let ev = evaluate::evaluate(sc, plan);
    let mut eco_total = 0.0;
    let mut energy_total = 0.0;
    for up in &plan.uavs {
        let (e, eco) = brute_force(&sc.params, &up.segments);
        let s = uav_summary(&ev, up.uav.0);
        assert!(
            close(s.energy_j, e, 1e-6 * e.max(1.0)),
            "{what}: UAV {} energy {} vs brute force {e}",
            up.uav,
            s.energy_j
        );
        assert!(
            close(s.eco_penalty, eco, 1e-6 * eco.max(1e-3)),
            "{what}: UAV {} eco {} vs brute force {eco}",
            up.uav,
            s.eco_penalty
        );
        eco_total += eco;
        energy_total += e;
    }
    assert!(
        close(ev.r_minus, eco_total, 1e-6 * eco_total.max(1e-3)),
        "{what}: R− {} vs {eco_total}",
        ev.r_minus
    );
    assert!(
        close(ev.energy_j, energy_total, 1e-6 * energy_total.max(1.0)),
        "{what}: energy"
    );
}

#[test]
fn brute_force_agrees_on_hand_plans() {
    let a = scenario_a();
    check_brute_force(&a, &plan_a(&a), "plan A");
    let b = scenario_b();
    check_brute_force(&b, &plan_b(&b), "plan B");
}

#[test]
fn brute_force_agrees_on_decoder_plans() {
    for (p, seed) in [(Preset::S1, 1), (Preset::S3, 1)] {
        let sc = preset(p, seed);
        let plan = disg(&sc);
        assert!(
            plan.uavs.iter().any(|u| !u.segments.is_empty()),
            "{p}: somebody flies"
        );
        check_brute_force(&sc, &plan, &format!("{p} seed {seed} disg"));
        let es = plan_with(&sc, Method::Es2a, seed, &small_es2a_budget());
        check_brute_force(&sc, &es, &format!("{p} seed {seed} es2a"));
    }
    let city = preset(Preset::City, 1);
    check_brute_force(&city, &disg(&city), "city seed 1 disg");
    check_brute_force(
        &city,
        &plan_with(&city, Method::Pureon, 1, &Stopping::default()),
        "city pureon",
    );
}

// ---------------------------------------------------------------------------
// 3. Mutation tests: each mutant breaks one rule and must be flagged.
// ---------------------------------------------------------------------------

struct Base {
    name: &'static str,
    sc: Scenario,
    plan: Plan,
}

fn bases() -> &'static [Base] {
    static B: OnceLock<Vec<Base>> = OnceLock::new();
    B.get_or_init(|| {
        let s1 = preset(Preset::S1, 3);
        let st = preset(Preset::Stress, 2);
        let v = vec![
            Base {
                name: "s1#3 disg",
                plan: disg(&s1),
                sc: s1.clone(),
            },
            Base {
                name: "s1#3 es2a",
                plan: plan_with(&s1, Method::Es2a, 3, &small_es2a_budget()),
                sc: s1,
            },
            Base {
                name: "stress#2 disg",
                plan: disg(&st),
                sc: st.clone(),
            },
            Base {
                name: "stress#2 es2a",
                plan: plan_with(&st, Method::Es2a, 2, &small_es2a_budget()),
                sc: st,
            },
        ];
        for b in &v {
            let viol = validate::validate(&b.sc, &b.plan);
            assert!(
                viol.is_empty(),
                "{}: planner plan has violations: {viol:#?}",
                b.name
            );
        }
        v
    })
}

#[test]
fn planner_plans_are_valid() {
    for b in bases() {
        assert!(
            b.plan
                .uavs
                .iter()
                .filter(|u| !u.segments.is_empty())
                .count()
                > 3,
            "{}",
            b.name
        );
        assert!(validate::validate(&b.sc, &b.plan).is_empty(), "{}", b.name);
    }
}

fn slot_of(t: f64) -> u32 {
    (t / DT).floor() as u32
}

/// Is there a violation of `c` for `uav` (and `segment`, if given)?
fn flagged(
    v: &[Violation],
    c: Constraint,
    uav: UavId,
    segment: Option<usize>,
) -> Option<&Violation> {
    v.iter().find(|x| {
        x.constraint == c && x.uav == Some(uav) && (segment.is_none() || x.segment == segment)
    })
}

#[track_caller]
fn expect_flag<'a>(
    v: &'a [Violation],
    c: Constraint,
    uav: UavId,
    segment: Option<usize>,
    what: &str,
) -> &'a Violation {
    flagged(v, c, uav, segment).unwrap_or_else(|| {
        panic!("{what}: expected {c} for UAV {uav} segment {segment:?}, got {v:#?}")
    })
}

fn kinds(v: &[Violation]) -> Vec<Constraint> {
    let mut k: Vec<Constraint> = v.iter().map(|x| x.constraint).collect();
    k.dedup();
    k
}

/// Apply `mutate` to one UAV's segments in a copy of the plan.
fn mutated(plan: &Plan, ui: usize, mutate: impl FnOnce(&mut Vec<Segment>)) -> Plan {
    let mut p = plan.clone();
    mutate(&mut p.uavs[ui].segments);
    p
}

/// Is (x, y, h) inside some building inflated by delta_safe (open box, below its top)?
fn inside_building(sc: &Scenario, x: f64, y: f64, h: f64) -> bool {
    let d = sc.params.delta_safe;
    sc.buildings.iter().any(|b| {
        x > b.x_min - d
            && x < b.x_max + d
            && y > b.y_min - d
            && y < b.y_max + d
            && h < b.height_m + d
    })
}

#[test]
fn mutant_waypoint_inside_building_is_c4() {
    for b in bases() {
        let d = b.sc.params.delta_safe;
        // A cruise whose altitude is below some building's inflated top.
        let found = b.plan.uavs.iter().enumerate().find_map(|(ui, up)| {
            up.segments.iter().enumerate().find_map(|(k, s)| {
                let h = s.to[2];
                (s.kind == SegmentKind::Cruise && k + 1 < up.segments.len())
                    .then(|| {
                        b.sc.buildings
                            .iter()
                            .position(|bl| bl.height_m + d > h + 1.0)
                    })
                    .flatten()
                    .map(|bi| (ui, k, bi))
            })
        });
        let (ui, k, bi) =
            found.unwrap_or_else(|| panic!("{}: no cruise below a building top", b.name));
        let bl = &b.sc.buildings[bi];
        let inside = [(bl.x_min + bl.x_max) / 2.0, (bl.y_min + bl.y_max) / 2.0];
        let m = mutated(&b.plan, ui, |segs| {
            segs[k].to[0] = inside[0];
            segs[k].to[1] = inside[1];
            segs[k + 1].from[0] = inside[0];
            segs[k + 1].from[1] = inside[1];
        });
        let uid = b.plan.uavs[ui].uav;
        let v = validate::validate(&b.sc, &m);
        let x = flagged(&v, Constraint::C4Building, uid, Some(k))
            .or_else(|| flagged(&v, Constraint::C4Building, uid, Some(k + 1)))
            .unwrap_or_else(|| panic!("{}: expected C4 at segment {k}: {v:#?}", b.name));
        let seg = &m.uavs[ui].segments[x.segment.unwrap()];
        assert_eq!(
            x.slot,
            Some(slot_of(seg.t0)),
            "{}: C4 names the slot",
            b.name
        );
    }
}

/// Cumulative energy of a UAV's segments, by the SPEC formula.
fn segment_energy_by_spec(p: &Params, s: &Segment) -> f64 {
    let dur = s.t1 - s.t0;
    let dxy = (s.to[0] - s.from[0]).hypot(s.to[1] - s.from[1]);
    let dh = s.to[2] - s.from[2];
    physics::power_w(p, dxy / dur) * dur
        + if dh > 0.0 {
            3.0 * 9.81 * dh / 0.75
        } else {
            0.0
        }
}

#[test]
fn mutant_small_battery_is_c1_only() {
    for b in bases() {
        let up = b
            .plan
            .uavs
            .iter()
            .find(|u| u.segments.len() > 4)
            .expect("a flying UAV");
        let p = &b.sc.params;
        let total: f64 = up
            .segments
            .iter()
            .map(|s| segment_energy_by_spec(p, s))
            .sum();
        // Half the energy the flight needs: runs out in the segment where the cumulative
        // energy first exceeds total/2.
        let battery = total / 2.0;
        let mut acc = 0.0;
        let k_out = up
            .segments
            .iter()
            .position(|s| {
                acc += segment_energy_by_spec(p, s);
                acc > battery
            })
            .unwrap();
        let mut sc = b.sc.clone();
        sc.uavs[up.uav.idx()].battery_j = battery;
        let v = validate::validate(&sc, &b.plan);
        let x = expect_flag(&v, Constraint::C1Energy, up.uav, Some(k_out), b.name);
        assert_eq!(
            x.slot,
            Some(slot_of(up.segments[k_out].t1 - 1e-6)),
            "{}",
            b.name
        );
        assert_eq!(
            kinds(&v),
            vec![Constraint::C1Energy],
            "{}: only C1: {v:#?}",
            b.name
        );
        assert_eq!(v.len(), 1, "{}: C1 reported once per UAV", b.name);
        // Just enough battery (1 J spare): no violation.
        sc.uavs[up.uav.idx()].battery_j = total + 1.0;
        assert!(validate::validate(&sc, &b.plan).is_empty(), "{}", b.name);
    }
}

#[test]
fn mutant_teleport_is_continuity() {
    for b in bases() {
        let (ui, k) = b
            .plan
            .uavs
            .iter()
            .enumerate()
            .find_map(|(ui, u)| {
                let segs = &u.segments;
                (1..segs.len().saturating_sub(1))
                    .find(|&k| matches!(segs[k].kind, SegmentKind::Hover | SegmentKind::Collect))
                    .map(|k| (ui, k))
            })
            .expect("a stationary middle segment");
        let w = b.sc.map.width_m;
        let m = mutated(&b.plan, ui, |segs| {
            // 1500 m: more than a slot at 20 m/s (1200 m) allows.
            let dx = if segs[k].from[0] + 1500.0 <= w {
                1500.0
            } else {
                -1500.0
            };
            segs[k].from[0] += dx;
            segs[k].to[0] += dx;
        });
        let uid = b.plan.uavs[ui].uav;
        let v = validate::validate(&b.sc, &m);
        let x = expect_flag(&v, Constraint::Continuity, uid, Some(k), b.name);
        assert_eq!(
            x.slot,
            Some(slot_of(m.uavs[ui].segments[k].t0)),
            "{}",
            b.name
        );
        // The jump back at the next segment is flagged too.
        expect_flag(&v, Constraint::Continuity, uid, Some(k + 1), b.name);
    }
}

/// (UAV index, segment index) of collect segments.
fn collects(plan: &Plan) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (ui, u) in plan.uavs.iter().enumerate() {
        for (k, s) in u.segments.iter().enumerate() {
            if s.kind == SegmentKind::Collect {
                out.push((ui, k));
            }
        }
    }
    out
}

fn target_poi(s: &Segment) -> usize {
    match s.target {
        Some(Target::Poi(p)) => p.idx(),
        other => panic!("not a PoI target: {other:?}"),
    }
}

#[test]
fn mutant_collect_below_h_poi_is_altitude() {
    for b in bases() {
        let (ui, k) = *collects(&b.plan)
            .iter()
            .find(|&&(ui, k)| b.plan.uavs[ui].segments[k].from[2] <= b.sc.params.h_max - 15.0)
            .expect("a collect below h_max − 15");
        let s = &b.plan.uavs[ui].segments[k];
        let mut sc = b.sc.clone();
        // The PoI's privacy altitude now lies 10 m above where the UAV senses it.
        sc.pois[target_poi(s)].h_poi = s.from[2] + 10.0;
        sc.validate().expect("still a valid scenario");
        let uid = b.plan.uavs[ui].uav;
        let v = validate::validate(&sc, &b.plan);
        let x = expect_flag(&v, Constraint::Altitude, uid, Some(k), b.name);
        assert_eq!(x.slot, Some(slot_of(s.t0)), "{}", b.name);
        assert!(
            kinds(&v).iter().all(|&c| c == Constraint::Altitude),
            "{}: {v:#?}",
            b.name
        );
        // ... and the evaluator credits nothing for that segment any more.
        let ev = evaluate::evaluate(&sc, &b.plan);
        let during = slot_of(s.t0)..slot_of(s.t1);
        assert!(
            !ev.slot_counts.iter().any(|c| during.contains(&c.slot.0)
                && c.uavs.contains(&uid)
                && ev.tasks[c.task.idx()].target == s.target.unwrap()),
            "{}: credited below h_poi",
            b.name
        );
    }
}

#[test]
fn mutant_above_h_max_is_altitude() {
    for b in bases() {
        let h_top = b.sc.params.h_max + 5.0;
        // A stationary segment long enough to climb to h_max + 5 and back at 4 m/s.
        let (ui, k) = b
            .plan
            .uavs
            .iter()
            .enumerate()
            .find_map(|(ui, u)| {
                u.segments
                    .iter()
                    .position(|s| {
                        matches!(s.kind, SegmentKind::Hover | SegmentKind::Collect)
                            && s.t1 - s.t0 >= (h_top - s.from[2]) / 2.0 * 1.2
                            && s.from[2] >= b.sc.params.h_min
                    })
                    .map(|k| (ui, k))
            })
            .expect("a long stationary segment");
        let m = mutated(&b.plan, ui, |segs| {
            let s = segs[k].clone();
            let mid = (s.t0 + s.t1) / 2.0;
            let top = [s.from[0], s.from[1], h_top];
            let up = Segment {
                kind: SegmentKind::Climb,
                t0: s.t0,
                t1: mid,
                from: s.from,
                to: top,
                speed: None,
                target: None,
            };
            let down = Segment {
                kind: SegmentKind::Descend,
                t0: mid,
                t1: s.t1,
                from: top,
                to: s.to,
                speed: None,
                target: None,
            };
            segs.splice(k..=k, [up, down]);
        });
        let uid = b.plan.uavs[ui].uav;
        let v = validate::validate(&b.sc, &m);
        expect_flag(&v, Constraint::Altitude, uid, Some(k), b.name);
        expect_flag(&v, Constraint::Altitude, uid, Some(k + 1), b.name);
        assert!(
            !v.iter().any(|x| matches!(
                x.constraint,
                Constraint::Speed | Constraint::Continuity | Constraint::C4Building
            )),
            "{}: only the altitude is wrong: {v:#?}",
            b.name
        );
    }
}

#[test]
fn mutant_speed_not_a_level_is_speed() {
    for b in bases() {
        let levels = &b.sc.params.speeds;
        // A cruise followed by a hover: stretch the cruise over the hover, keeping continuity.
        let (ui, k, v_new) = b
            .plan
            .uavs
            .iter()
            .enumerate()
            .find_map(|(ui, u)| {
                u.segments.windows(2).enumerate().find_map(|(k, w)| {
                    let v_new = w[0].horizontal_len() / (w[1].t1 - w[0].t0);
                    (w[0].kind == SegmentKind::Cruise
                        && w[1].kind == SegmentKind::Hover
                        && w[1].t1 - w[1].t0 > 1.0
                        && levels.iter().all(|l| (l - v_new).abs() > 0.01))
                    .then_some((ui, k, v_new))
                })
            })
            .expect("cruise then hover");
        let m = mutated(&b.plan, ui, |segs| {
            segs[k].t1 = segs[k + 1].t1;
            segs[k].speed = Some(v_new);
            segs.remove(k + 1);
        });
        let uid = b.plan.uavs[ui].uav;
        let v = validate::validate(&b.sc, &m);
        let x = expect_flag(&v, Constraint::Speed, uid, Some(k), b.name);
        assert_eq!(
            x.slot,
            Some(slot_of(m.uavs[ui].segments[k].t0)),
            "{}",
            b.name
        );
        assert!(
            !v.iter().any(|x| x.constraint == Constraint::Continuity),
            "{}: {v:#?}",
            b.name
        );
    }
}

#[test]
fn mutant_stated_speed_mismatch_is_speed() {
    let b = &bases()[0];
    let (ui, k) = b
        .plan
        .uavs
        .iter()
        .enumerate()
        .find_map(|(ui, u)| {
            u.segments
                .iter()
                .position(|s| s.kind == SegmentKind::Cruise)
                .map(|k| (ui, k))
        })
        .unwrap();
    // Same motion, but the segment claims another level.
    let m = mutated(&b.plan, ui, |segs| {
        let v = segs[k].speed.unwrap();
        segs[k].speed = Some(if v == 20.0 { 8.0 } else { 20.0 });
    });
    let v = validate::validate(&b.sc, &m);
    expect_flag(&v, Constraint::Speed, b.plan.uavs[ui].uav, Some(k), b.name);
}

#[test]
fn mutant_collect_away_from_target_is_collect_position() {
    for b in bases() {
        let (ui, k) = collects(&b.plan)[0];
        let s = &b.plan.uavs[ui].segments[k];
        let here = target_poi(s);
        // Retarget it at the farthest PoI.
        let far = (0..b.sc.pois.len())
            .max_by(|&i, &j| {
                let d = |p: &Poi| (p.x - s.from[0]).hypot(p.y - s.from[1]);
                d(&b.sc.pois[i]).total_cmp(&d(&b.sc.pois[j]))
            })
            .unwrap();
        assert_ne!(far, here);
        let m = mutated(&b.plan, ui, |segs| {
            segs[k].target = Some(Target::Poi(PoiId(far as u32)))
        });
        let uid = b.plan.uavs[ui].uav;
        let v = validate::validate(&b.sc, &m);
        let x = expect_flag(&v, Constraint::CollectPosition, uid, Some(k), b.name);
        assert_eq!(x.slot, Some(slot_of(s.t0)), "{}", b.name);
        // The evaluator gives that segment's slots no credit.
        let ev = evaluate::evaluate(&b.sc, &m);
        for c in &ev.slot_counts {
            let t = &ev.tasks[c.task.idx()];
            if t.target == Target::Poi(PoiId(far as u32)) {
                assert!(
                    !c.uavs.contains(&uid) || c.slot.0 < slot_of(s.t0) || c.slot.0 >= slot_of(s.t1),
                    "{}",
                    b.name
                );
            }
        }
    }
}

#[test]
fn mutant_wrong_depot_is_c3() {
    for b in bases() {
        let (ui, up) = b
            .plan
            .uavs
            .iter()
            .enumerate()
            .find(|(_, u)| !u.segments.is_empty())
            .unwrap();
        let last = up.segments.len() - 1;
        let uid = up.uav;
        // The UAV's end depot is elsewhere: the plan lands at the wrong one.
        let mut sc = b.sc.clone();
        let end = &mut sc.uavs[uid.idx()].end;
        end[0] = if end[0] > 100.0 {
            end[0] - 100.0
        } else {
            end[0] + 100.0
        };
        let v = validate::validate(&sc, &b.plan);
        let x = expect_flag(&v, Constraint::C3Depot, uid, Some(last), b.name);
        assert_eq!(x.slot, Some(slot_of(up.segments[last].t1)), "{}", b.name);
        // And taking off from the wrong depot.
        let mut sc = b.sc.clone();
        sc.uavs[uid.idx()].start[1] += if sc.uavs[uid.idx()].start[1] > 100.0 {
            -100.0
        } else {
            100.0
        };
        let v = validate::validate(&sc, &b.plan);
        expect_flag(&v, Constraint::C3Depot, uid, Some(0), b.name);
        // A plan mutation too: the whole flight lands 0.5 m off (the descent drifts).
        let m = mutated(&b.plan, ui, |segs| {
            let n = segs.len();
            segs[n - 1].to[2] = 0.5;
        });
        let v = validate::validate(&b.sc, &m);
        expect_flag(&v, Constraint::C3Depot, uid, Some(last), b.name);
    }
}

#[test]
fn mutant_acceleration_spike_is_c5() {
    for b in bases() {
        // A collect over ≥ 3 whole slots: replace its second whole slot by 30 s out at
        // 20 m/s and 30 s back (slot-average 20 m/s right after a stationary slot).
        let found = collects(&b.plan).into_iter().find_map(|(ui, k)| {
            let s = &b.plan.uavs[ui].segments[k];
            let first_whole = (s.t0 / DT).ceil();
            let slot = first_whole + 1.0;
            if (slot + 2.0) * DT > s.t1 + 1e-9 {
                return None;
            }
            // A direction whose out-and-back stays in the map and clear of buildings.
            (0..8).find_map(|d| {
                let a = d as f64 * std::f64::consts::FRAC_PI_4;
                let far = [s.from[0] + 600.0 * a.cos(), s.from[1] + 600.0 * a.sin()];
                let clear = (0..=600).all(|i| {
                    let f = i as f64 / 600.0;
                    let x = s.from[0] + f * (far[0] - s.from[0]);
                    let y = s.from[1] + f * (far[1] - s.from[1]);
                    x >= 0.0
                        && y >= 0.0
                        && x <= b.sc.map.width_m
                        && y <= b.sc.map.height_m
                        && !inside_building(&b.sc, x, y, s.from[2])
                });
                clear.then_some((ui, k, slot as u32, far))
            })
        });
        let (ui, k, slot, far) = found.unwrap_or_else(|| panic!("{}: no long collect", b.name));
        let m = mutated(&b.plan, ui, |segs| {
            let s = segs[k].clone();
            let (ta, tb) = (slot as f64 * DT, (slot + 1) as f64 * DT);
            let away = [far[0], far[1], s.from[2]];
            let mk = |kind, t0, t1, from, to, speed, target| Segment {
                kind,
                t0,
                t1,
                from,
                to,
                speed,
                target,
            };
            let pieces = vec![
                mk(
                    SegmentKind::Collect,
                    s.t0,
                    ta,
                    s.from,
                    s.from,
                    None,
                    s.target,
                ),
                mk(
                    SegmentKind::Cruise,
                    ta,
                    ta + 30.0,
                    s.from,
                    away,
                    Some(20.0),
                    None,
                ),
                mk(
                    SegmentKind::Cruise,
                    ta + 30.0,
                    tb,
                    away,
                    s.from,
                    Some(20.0),
                    None,
                ),
                mk(
                    SegmentKind::Collect,
                    tb,
                    s.t1,
                    s.from,
                    s.from,
                    None,
                    s.target,
                ),
            ];
            segs.splice(k..=k, pieces);
        });
        let uid = b.plan.uavs[ui].uav;
        let v = validate::validate(&b.sc, &m);
        let x = v
            .iter()
            .find(|x| {
                x.constraint == Constraint::C5Acceleration
                    && x.uav == Some(uid)
                    && x.slot == Some(slot)
            })
            .unwrap_or_else(|| panic!("{}: expected C5 in slot {slot}: {v:#?}", b.name));
        assert!(
            x.message.contains("20.000"),
            "{}: names the speeds: {}",
            b.name,
            x.message
        );
        // Slowing back to 0 in the next slot is a spike too.
        assert!(
            v.iter()
                .any(|x| x.constraint == Constraint::C5Acceleration && x.slot == Some(slot + 1))
        );
        assert!(
            kinds(&v).iter().all(|&c| c == Constraint::C5Acceleration),
            "{}: nothing but C5: {v:#?}",
            b.name
        );
    }
}

#[test]
fn mutant_ramp_within_limits_is_not_c5() {
    // Control for the spike: the same out-and-back at 8 m/s (slot-average 8 ≤ 12) passes.
    let sc = scenario_a();
    let mut plan = plan_a(&sc);
    // Plan A collects PoI 0 over slots 2..=5; fly slot 4 out 240 m and back at 8 m/s.
    let segs = &mut plan.uavs[0].segments;
    let k = segs
        .iter()
        .position(|s| s.kind == SegmentKind::Collect)
        .unwrap();
    let s = segs[k].clone();
    let away = [s.from[0], s.from[1] + 240.0, s.from[2]];
    let mk = |kind, t0, t1, from, to, speed, target| Segment {
        kind,
        t0,
        t1,
        from,
        to,
        speed,
        target,
    };
    segs.splice(
        k..=k,
        vec![
            mk(
                SegmentKind::Collect,
                s.t0,
                240.0,
                s.from,
                s.from,
                None,
                s.target,
            ),
            mk(
                SegmentKind::Cruise,
                240.0,
                270.0,
                s.from,
                away,
                Some(8.0),
                None,
            ),
            mk(
                SegmentKind::Cruise,
                270.0,
                300.0,
                away,
                s.from,
                Some(8.0),
                None,
            ),
            mk(
                SegmentKind::Collect,
                300.0,
                s.t1,
                s.from,
                s.from,
                None,
                s.target,
            ),
        ],
    );
    let v = validate::validate(&sc, &plan);
    assert!(v.is_empty(), "{v:#?}");
    // Slot 4 no longer collects, slot 5 does: task 0 still completes, in slot 5.
    let ev = evaluate::evaluate(&sc, &plan);
    assert_eq!(ev.tasks[0].completion_slot, Some(Slot(5)));
    // Same with 20 m/s (1200 m in one slot after a stationary one) is flagged.
    let segs = &mut plan.uavs[0].segments;
    for s in segs
        .iter_mut()
        .filter(|s| s.kind == SegmentKind::Cruise && s.t0 >= 240.0 && s.t1 <= 300.0)
    {
        s.speed = Some(20.0);
        if s.to[1] > s.from[1] {
            s.to[1] = s.from[1] + 600.0;
        } else {
            s.from[1] = s.to[1] + 600.0;
        }
    }
    let v = validate::validate(&sc, &plan);
    assert!(
        v.iter()
            .any(|x| x.constraint == Constraint::C5Acceleration && x.slot == Some(4)),
        "{v:#?}"
    );
}

/// Shift a UAV's whole flight by `slots` slots (keeps every slot-level property).
fn shift(segs: &mut [Segment], slots: f64) {
    for s in segs {
        s.t0 += slots * DT;
        s.t1 += slots * DT;
    }
}

#[test]
fn mutant_outside_the_horizon_is_horizon() {
    for b in bases() {
        let (ui, up) = b
            .plan
            .uavs
            .iter()
            .enumerate()
            .find(|(_, u)| !u.segments.is_empty())
            .unwrap();
        let uid = up.uav;
        let first = up.segments[0].t0;
        let last = up.segments.last().unwrap().t1;
        let horizon = b.sc.params.horizon_s();
        // Take-off before t0: move the flight earlier by whole slots until it starts < 0.
        let back = (first / DT).floor() + 1.0;
        let m = mutated(&b.plan, ui, |s| shift(s, -back));
        let v = validate::validate(&b.sc, &m);
        let x = expect_flag(&v, Constraint::Horizon, uid, Some(0), b.name);
        assert_eq!(x.slot, Some(0), "{}", b.name);
        // Landing after the end of slot T−1.
        let fwd = ((horizon - last) / DT).floor() + 1.0;
        let m = mutated(&b.plan, ui, |s| shift(s, fwd));
        let v = validate::validate(&b.sc, &m);
        let x = expect_flag(
            &v,
            Constraint::Horizon,
            uid,
            Some(up.segments.len() - 1),
            b.name,
        );
        assert_eq!(x.slot, Some(b.sc.params.slots - 1), "{}", b.name);
        // Take-off before a later t0 (scenario with t0 = 1 slot after the take-off slot).
        let mut sc = b.sc.clone();
        sc.params.t0 = slot_of(first) + 1;
        let v = validate::validate(&sc, &b.plan);
        expect_flag(&v, Constraint::Horizon, uid, Some(0), b.name);
    }
}

/// Scenario C: `n` UAVs around one Type-I PoI at (1000, 1000) (h_poi 60, `data` Mbit),
/// depots 480 m away, each collecting slots 2, 3, 4 at 60 m.
fn crowd(n: usize, data: f64) -> (Scenario, Plan) {
    let depots: Vec<[f64; 2]> = (0..5)
        .map(|i| {
            let a = i as f64 * 2.0 * std::f64::consts::PI / 5.0;
            [1000.0 + 480.0 * a.cos(), 1000.0 + 480.0 * a.sin()]
        })
        .collect();
    let sc = scenario(
        20,
        vec![],
        vec![poi(
            0,
            PoiKind::TypeI,
            1000.0,
            1000.0,
            60.0,
            data,
            4.0,
            vec![],
        )],
        depots
            .iter()
            .enumerate()
            .map(|(i, &d)| uav(i as u32, d, d, 10.0, 1.0))
            .collect(),
    );
    let flights = depots
        .iter()
        .take(n)
        .enumerate()
        .map(|(i, d)| {
            Flight::from_ground(d[0], d[1])
                .climb(60.0)
                .hover_until(60.0)
                .cruise(1000.0, 1000.0, 8.0)
                .collect_until(300.0, 0)
                .cruise(d[0], d[1], 8.0)
                .descend(0.0)
                .done(i as u32)
        })
        .collect();
    let plan = hand_plan(&sc, flights);
    (sc, plan)
}

#[test]
fn fifth_collector_is_c2() {
    // 60 Mbit: in slot 2 five UAVs bring 50 < 60, so all five are counted: θ(5) =
    // 2/(1 + e^−2) − 1 = 0.7616 > 0.5 → C2 in slot 2. Slot 3: UAV 0 completes (60), alone.
    let (sc, plan) = crowd(5, 60.0);
    let v = validate::validate(&sc, &plan);
    let c2: Vec<&Violation> = v
        .iter()
        .filter(|x| x.constraint == Constraint::C2Collision)
        .collect();
    assert_eq!(c2.len(), 1, "{v:#?}");
    assert_eq!(c2[0].slot, Some(2));
    assert!(c2[0].message.contains('5'), "{}", c2[0].message);
    assert_eq!(kinds(&v), vec![Constraint::C2Collision], "{v:#?}");
    let ev = evaluate::evaluate(&sc, &plan);
    assert_eq!(ev.slot_counts[0].uavs.len(), 5);
    assert_eq!(ev.tasks[0].completion_slot, Some(Slot(3)));
    assert_eq!(ev.tasks[0].uav_slots, 6);

    // Four collectors: θ(4) = 0.4621 ≤ 0.5 → fine.
    let (sc, plan) = crowd(4, 60.0);
    assert!(validate::validate(&sc, &plan).is_empty());

    // Five present but the task needs only 30 Mbit: three are counted, the other two earn
    // nothing and do not count towards C2.
    let (sc, plan) = crowd(5, 30.0);
    assert!(validate::validate(&sc, &plan).is_empty());
    let ev = evaluate::evaluate(&sc, &plan);
    assert_eq!(ev.slot_counts.len(), 1);
    assert_eq!(ev.slot_counts[0].uavs, vec![UavId(0), UavId(1), UavId(2)]);
}

#[test]
fn fifth_collector_on_a_planner_plan_is_c2() {
    // Add collectors to a planner plan: copies of one collecting UAV's schedule flown by
    // idle UAVs whose depots are moved to the copied UAV's depots in a scenario copy.
    let b = &bases()[0];
    let (ui, k) = *collects(&b.plan)
        .iter()
        .find(|&&(ui, k)| {
            let s = &b.plan.uavs[ui].segments[k];
            s.t1 >= ((s.t0 / DT).ceil() + 1.0) * DT
        })
        .expect("a collect with a whole slot");
    let src = b.plan.uavs[ui].clone();
    let s = &src.segments[k];
    let poi_i = target_poi(s);
    // A slot inside the collect, the PoI's task needing more data than 5 UAVs bring in a slot.
    let slot = (s.t0 / DT).ceil() as u32;
    let mut sc = b.sc.clone();
    sc.pois[poi_i].data_mbit = 1000.0;
    let mut plan = b.plan.clone();
    let idle: Vec<UavId> = sc
        .uavs
        .iter()
        .map(|u| u.id)
        .filter(|id| plan.segments_of(*id).is_empty())
        .collect();
    let mut uids: Vec<UavId> = idle.into_iter().take(4).collect();
    // Not enough idle UAVs: take others off their schedule.
    for u in &sc.uavs {
        if uids.len() >= 4 {
            break;
        }
        if u.id != src.uav && !uids.contains(&u.id) {
            uids.push(u.id);
        }
    }
    for &id in &uids {
        sc.uavs[id.idx()].start = sc.uavs[src.uav.idx()].start;
        sc.uavs[id.idx()].end = sc.uavs[src.uav.idx()].end;
        plan.uavs.retain(|u| u.uav != id);
        plan.uavs.push(UavPlan {
            uav: id,
            segments: src.segments.clone(),
        });
    }
    let v = validate::validate(&sc, &plan);
    let c2 = v
        .iter()
        .find(|x| x.constraint == Constraint::C2Collision && x.slot == Some(slot))
        .unwrap_or_else(|| panic!("C2 expected in slot {slot}: {v:#?}"));
    assert!(
        c2.message.contains(&format!("Poi(PoiId({poi_i}))")),
        "{}",
        c2.message
    );
}

/// s1 seed 2 with one change; the result must still be a valid scenario.
fn s1_tweaked(tweak: impl FnOnce(&mut Scenario)) -> Scenario {
    let mut sc = preset(Preset::S1, 2);
    tweak(&mut sc);
    sc.validate().expect("tweaked scenario is valid");
    sc
}

#[test]
fn evaluator_and_validator_handle_unusual_parameters() {
    // Scenario files may change any parameter; the model must neither panic nor accept
    // an invalid decoder plan.
    let tweaks: Vec<(&str, Box<dyn Fn(&mut Scenario)>)> = vec![
        (
            "take-off only in the last slot",
            Box::new(|s| s.params.t0 = 199),
        ),
        ("high h_min", Box::new(|s| s.params.h_min = 149.0)),
        (
            "one slow speed level",
            Box::new(|s| s.params.speeds = vec![0.5]),
        ),
        (
            "one fast speed level",
            Box::new(|s| s.params.speeds = vec![100.0]),
        ),
        ("huge slots", Box::new(|s| s.params.dt_s = 1e6)),
        ("no safety margin", Box::new(|s| s.params.delta_safe = 0.0)),
        (
            "1 J batteries",
            Box::new(|s| s.uavs.iter_mut().for_each(|u| u.battery_j = 1.0)),
        ),
        (
            "unreachable data",
            Box::new(|s| s.pois.iter_mut().for_each(|p| p.data_mbit = 1e9)),
        ),
        (
            "trivial data",
            Box::new(|s| s.pois.iter_mut().for_each(|p| p.data_mbit = 1e-9)),
        ),
        (
            "no collector tolerated",
            Box::new(|s| {
                s.params.s_max = 0;
                s.params.theta_max = 0.0;
            }),
        ),
        ("slow climbs", Box::new(|s| s.params.v_vertical = 0.01)),
        ("one UAV", Box::new(|s| s.uavs.truncate(1))),
        ("no PoIs", Box::new(|s| s.pois.clear())),
    ];
    for (name, tweak) in tweaks {
        let sc = s1_tweaked(tweak);
        if let Err(e) = Problem::new(&sc, sc.offline_tasks()) {
            // Parameters the planner cannot lay legs out for are refused
            // with a typed error, never planned invalidly.
            assert!(
                matches!(e, fortune_plan::ProblemError::UnsupportedSlotLength { .. }),
                "{name}: {e}"
            );
            continue;
        }
        let plan = disg(&sc);
        let v = validate::validate(&sc, &plan);
        assert!(
            v.is_empty(),
            "{name}: {:?}",
            v.first().map(|x| x.to_string())
        );
        let ev = evaluate::evaluate(&sc, &plan);
        assert!(ev.r_net.is_finite() && ev.off_f2.is_finite(), "{name}");
        check_crediting(&sc, &plan).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn short_slots_are_refused_long_ones_planned_validly() {
    // The leg layout needs dt ≥ max(h_max/v_vertical, 2·h_max/max_dv_h) = 60 s
    // with the defaults; below that the planner refuses instead of emitting
    // plans that break C5 or the vertical speed.
    for dt in [30.0, 20.0, 10.0, 1.0] {
        let sc = s1_tweaked(|s| s.params.dt_s = dt);
        let err = Problem::new(&sc, sc.offline_tasks()).err();
        assert!(
            matches!(
                err,
                Some(fortune_plan::ProblemError::UnsupportedSlotLength { .. })
            ),
            "dt_s = {dt}: {err:?}"
        );
    }
    for dt in [60.0, 90.0, 120.0] {
        let sc = s1_tweaked(|s| s.params.dt_s = dt);
        let plan = disg(&sc);
        let v = validate::validate(&sc, &plan);
        assert!(
            v.is_empty(),
            "dt_s = {dt}: {} violations, first: {}",
            v.len(),
            v[0]
        );
    }
}

// ---------------------------------------------------------------------------
// 4. Property tests: crediting rules, computed independently.
// ---------------------------------------------------------------------------

/// One whole collecting slot of one UAV, by the SPEC's definition.
struct WholeSlot {
    uav: UavId,
    slot: u32,
    target: Target,
    h: f64,
}

/// Whole collecting slots of one UAV: the slot is covered by stationary collect
/// segments for one target at one place, for (almost) all its 60 s.
fn whole_slots(sc: &Scenario, uid: UavId, segs: &[Segment]) -> Vec<WholeSlot> {
    // slot → list of (target, x, y, seconds, h_low, h_high)
    let mut parts: BTreeMap<u32, Vec<(Target, f64, f64, f64, f64, f64)>> = BTreeMap::new();
    for s in segs
        .iter()
        .filter(|s| s.kind == SegmentKind::Collect && s.t1 > s.t0)
    {
        let Some(target) = s.target else { continue };
        if s.from != s.to {
            continue;
        }
        let mut k = (s.t0 / DT).floor().max(0.0) as u32;
        while (k as f64) * DT < s.t1 && k < sc.params.slots {
            let overlap = s.t1.min((k + 1) as f64 * DT) - s.t0.max(k as f64 * DT);
            if overlap > 0.0 {
                let list = parts.entry(k).or_default();
                let h = s.from[2];
                match list
                    .iter_mut()
                    .find(|p| p.0 == target && p.1 == s.from[0] && p.2 == s.from[1])
                {
                    Some(p) => {
                        p.3 += overlap;
                        p.4 = p.4.min(h);
                        p.5 = p.5.max(h);
                    }
                    None => list.push((target, s.from[0], s.from[1], overlap, h, h)),
                }
            }
            k += 1;
        }
    }
    let p = &sc.params;
    parts
        .into_iter()
        .filter_map(|(slot, list)| match list.as_slice() {
            [(target, x, y, secs, h_lo, h_hi)] if *secs >= DT - 1e-6 => {
                let Target::Poi(pid) = *target else {
                    return None;
                };
                let poi = &sc.pois[pid.idx()];
                let at = (x - poi.x).hypot(y - poi.y) <= p.collect_tolerance_m + 1e-9;
                let legal = *h_lo >= p.h_min.max(poi.h_poi) - 1e-6 && *h_hi <= p.h_max + 1e-6;
                (at && legal).then_some(WholeSlot {
                    uav: uid,
                    slot,
                    target: *target,
                    h: *h_lo,
                })
            }
            _ => None,
        })
        .collect()
}

/// The offline tasks on the true windows, in the documented order: PoIs in order, a
/// Type-I PoI over [t0, T−1], one task per Type-II window.
fn my_tasks(sc: &Scenario) -> Vec<(Target, u32, u32, f64, f64)> {
    let p = &sc.params;
    let mut out = Vec::new();
    for poi in &sc.pois {
        let t = Target::Poi(poi.id);
        match poi.kind {
            PoiKind::TypeI => out.push((t, p.t0, p.slots - 1, poi.data_mbit, poi.reward)),
            PoiKind::TypeII => {
                for &[s, e] in &poi.windows {
                    let (s, e) = (s.max(p.t0), e.min(p.slots - 1));
                    if s <= e {
                        out.push((t, s, e, poi.data_mbit, poi.reward));
                    }
                }
            }
        }
    }
    out
}

/// Check the evaluator's crediting against an independent computation.
fn check_crediting(sc: &Scenario, plan: &Plan) -> Result<(), TestCaseError> {
    let p = &sc.params;
    let ev = evaluate::evaluate(sc, plan);
    let tasks = my_tasks(sc);
    prop_assert!(ev.tasks.len() >= tasks.len());
    for (i, &(target, s, e, _, _)) in tasks.iter().enumerate() {
        let o = &ev.tasks[i];
        prop_assert_eq!(
            (o.target, o.start.0, o.end.0),
            (target, s, e),
            "task {} order",
            i
        );
    }
    // (task, slot) → collectors.
    let mut by: BTreeMap<(usize, u32), Vec<&WholeSlot>> = BTreeMap::new();
    let all: Vec<WholeSlot> = plan
        .uavs
        .iter()
        .flat_map(|u| whole_slots(sc, u.uav, &u.segments))
        .collect();
    for w in &all {
        if let Some(ti) = tasks
            .iter()
            .position(|&(t, s, e, _, _)| t == w.target && s <= w.slot && w.slot <= e)
        {
            by.entry((ti, w.slot)).or_default().push(w);
        }
    }
    let rate = |u: UavId| sc.uavs[u.idx()].data_rate_mbit;
    let mut raw = vec![0.0f64; tasks.len()];
    let mut qsum = vec![0.0f64; tasks.len()];
    let mut n_slots = vec![0u32; tasks.len()];
    let mut done_at: Vec<Option<u32>> = vec![None; tasks.len()];
    let mut counted: HashMap<(usize, u32), Vec<UavId>> = HashMap::new();
    for ((ti, slot), mut list) in by {
        list.sort_by_key(|w| w.uav);
        let need = tasks[ti].3;
        for w in list {
            if raw[ti] >= need {
                break;
            }
            raw[ti] += rate(w.uav);
            qsum[ti] += physics::quality(p, sc.uavs[w.uav.idx()].rho, w.h);
            n_slots[ti] += 1;
            counted.entry((ti, slot)).or_default().push(w.uav);
            if raw[ti] >= need && done_at[ti].is_none() {
                done_at[ti] = Some(slot);
            }
        }
    }
    let mut reward = 0.0;
    for (i, &(_, _, _, need, r)) in tasks.iter().enumerate() {
        let o = &ev.tasks[i];
        prop_assert!(
            close(o.collected_mbit, raw[i].min(need), 1e-9),
            "task {} data {} vs {}",
            i,
            o.collected_mbit,
            raw[i]
        );
        prop_assert_eq!(o.completed, raw[i] >= need, "task {} completion", i);
        prop_assert_eq!(
            o.completion_slot.map(|s| s.0),
            done_at[i],
            "task {} completion slot",
            i
        );
        prop_assert_eq!(o.uav_slots, n_slots[i], "task {} UAV-slots", i);
        prop_assert!(close(o.quality_sum, qsum[i], 1e-9), "task {} Σq", i);
        let expect = if raw[i] >= need {
            r + p.delta_r * qsum[i]
        } else {
            0.0
        };
        prop_assert!(
            close(o.reward(), expect, 1e-9),
            "task {} reward {} vs {}",
            i,
            o.reward(),
            expect
        );
        reward += expect;
    }
    // Credit never lands outside a true window, and the counted collectors match.
    for c in &ev.slot_counts {
        let t = &ev.tasks[c.task.idx()];
        prop_assert!(
            t.start <= c.slot && c.slot <= t.end,
            "slot {} outside [{}, {}]",
            c.slot,
            t.start,
            t.end
        );
        prop_assert_eq!(
            Some(&c.uavs),
            counted.get(&(c.task.idx(), c.slot.0)),
            "collectors of {:?}",
            (c.task, c.slot)
        );
    }
    prop_assert_eq!(ev.slot_counts.len(), counted.len());
    // R_net = Σ task rewards − Σ eco.
    let eco: f64 = ev.uavs.iter().map(|u| u.eco_penalty).sum();
    prop_assert!(close(ev.r_minus, eco, 1e-9));
    prop_assert!(
        close(ev.r_plus, reward, 1e-9),
        "R+ {} vs {}",
        ev.r_plus,
        reward
    );
    prop_assert!(
        close(ev.r_net, reward - eco, 1e-9),
        "R_net {} vs {}",
        ev.r_net,
        reward - eco
    );
    Ok(())
}

/// Replace each collect by a hover with probability `frac`.
fn drop_collects(plan: &mut Plan, seed: u64, frac: f64) -> usize {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut n = 0;
    for u in &mut plan.uavs {
        for s in &mut u.segments {
            if s.kind == SegmentKind::Collect && rng.random_bool(frac) {
                s.kind = SegmentKind::Hover;
                s.target = None;
                n += 1;
            }
        }
    }
    n
}

fn cached_plan(p: Preset, seed: u64, method: Method) -> (Scenario, Plan) {
    static CACHE: OnceLock<std::sync::Mutex<HashMap<(Preset, u64, Method), (Scenario, Plan)>>> =
        OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    if let Some(hit) = cache.lock().unwrap().get(&(p, seed, method)) {
        return hit.clone();
    }
    let sc = preset(p, seed);
    let plan = plan_with(&sc, method, seed, &Stopping::default());
    cache
        .lock()
        .unwrap()
        .insert((p, seed, method), (sc.clone(), plan.clone()));
    (sc, plan)
}

#[test]
fn crediting_on_hand_plans() {
    let a = scenario_a();
    check_crediting(&a, &plan_a(&a)).unwrap();
    let b = scenario_b();
    check_crediting(&b, &plan_b(&b)).unwrap();
    let (c, p) = crowd(5, 60.0);
    check_crediting(&c, &p).unwrap();
}

proptest! {
    #![proptest_config(cfg(48))]

    #[test]
    fn crediting_matches_an_independent_count(
        preset_i in 0usize..3,
        seed in 0u64..6,
        pureon in any::<bool>(),
        drop_seed in any::<u64>(),
        frac in prop_oneof![Just(0.0), 0.0f64..1.0],
    ) {
        let p = [Preset::S1, Preset::S2, Preset::City][preset_i];
        let method = if pureon { Method::Pureon } else { Method::Disg };
        let (sc, mut plan) = cached_plan(p, seed, method);
        drop_collects(&mut plan, drop_seed, frac);
        check_crediting(&sc, &plan)?;
        // Dropping collects never raises the reward and keeps the plan valid (hover = collect
        // physically; C2 can only relax).
        prop_assert!(validate::validate(&sc, &plan).is_empty());
    }
}

/// Plan with disg on Type-II windows shifted by `shift` slots (a bad forecast): the
/// evaluator must still credit by the true windows.
fn plan_on_shifted_windows(sc: &Scenario, shift: i64) -> Plan {
    let windows: Vec<(PoiId, Vec<[u32; 2]>)> = sc
        .pois
        .iter()
        .map(|p| {
            let w = p
                .windows
                .iter()
                .map(|&[s, e]| {
                    let mv =
                        |x: u32| (x as i64 + shift).clamp(0, sc.params.slots as i64 - 1) as u32;
                    [mv(s), mv(e)]
                })
                .collect();
            (p.id, w)
        })
        .collect();
    let problem = Problem::new(sc, sc.tasks_with_windows(&windows)).expect("problem");
    fortune_plan::run(&problem, Method::Disg, 0, &Stopping::default(), &mut |_| {}).plan
}

proptest! {
    #![proptest_config(cfg(12))]

    #[test]
    fn crediting_follows_true_windows_on_forecast_plans(seed in 0u64..4, shift in prop_oneof![Just(-4i64), Just(3), Just(6)]) {
        let sc = preset(Preset::S1, seed);
        let plan = plan_on_shifted_windows(&sc, shift);
        check_crediting(&sc, &plan)?;
    }
}

/// Scenario D: six UAVs on the map edge, three PoIs close together (one Type I, two
/// Type II with windows), 30 slots — for random, messy plans.
fn scenario_d() -> Scenario {
    scenario(
        30,
        vec![Building {
            x_min: 1200.0,
            y_min: 1200.0,
            x_max: 1300.0,
            y_max: 1300.0,
            height_m: 60.0,
        }],
        vec![
            poi(0, PoiKind::TypeI, 1000.0, 1000.0, 60.0, 50.0, 3.0, vec![]),
            poi(
                1,
                PoiKind::TypeII,
                1100.0,
                1000.0,
                50.0,
                30.0,
                4.0,
                vec![[2, 4], [8, 12]],
            ),
            poi(
                2,
                PoiKind::TypeII,
                1000.0,
                1150.0,
                90.0,
                100.0,
                5.0,
                vec![[0, 6], [20, 29]],
            ),
        ],
        (0..6)
            .map(|i| {
                let d = [200.0 + 300.0 * i as f64, 100.0];
                uav(i, d, d, [10.0, 15.0][i as usize % 2], 0.8 + 0.07 * i as f64)
            })
            .collect(),
    )
}

/// A contiguous but otherwise arbitrary flight. Mostly "go and collect": cruise to a PoI
/// (sometimes 0.3 or 0.7 m off), change to a sensing altitude (sometimes too low), wait
/// for a slot boundary (or not), collect for it (or, rarely, for another PoI) for a few
/// slots (or an arbitrary time); plus stray hovers and altitude changes.
fn random_flight(sc: &Scenario, u: usize, rng: &mut ChaCha8Rng) -> Vec<Segment> {
    let depot = sc.uavs[u].start;
    let mut f = Flight::from_ground(depot[0], depot[1]);
    f.t = [0.0, 13.0, 60.0, 90.5][rng.random_range(0..4)];
    let mut f = f.climb(rng.random_range(40.0..160.0));
    for _ in 0..rng.random_range(0..6) {
        if f.t > 20.0 * DT {
            break;
        }
        match rng.random_range(0..6) {
            0 => {
                let d = [15.0, 30.0, 60.0, 45.5][rng.random_range(0..4)];
                let t = f.t + d;
                f = f.hover_until(t);
            }
            1 => {
                let h = rng.random_range(40.0..160.0);
                f = if h > f.pos[2] {
                    f.climb(h)
                } else {
                    f.descend(h)
                };
            }
            _ => {
                let j = rng.random_range(0..sc.pois.len());
                let p = &sc.pois[j];
                let off = [0.0, 0.0, 0.0, 0.0, 0.3, 0.7][rng.random_range(0..6)];
                let v = [8.0, 14.0, 20.0][rng.random_range(0..3)];
                f = f.cruise(p.x + off, p.y, v);
                let h_ok = p.h_poi.max(sc.params.h_min);
                let h = if rng.random_bool(0.85) {
                    h_ok + [0.0, 5.0, 30.0][rng.random_range(0..3)]
                } else {
                    h_ok - 5.0
                };
                if (h - f.pos[2]).abs() > 1e-9 {
                    f = if h > f.pos[2] {
                        f.climb(h)
                    } else {
                        f.descend(h)
                    };
                }
                if rng.random_bool(0.8) && f.t % DT > 0.0 {
                    let t = (f.t / DT).ceil() * DT;
                    f = f.hover_until(t);
                }
                let target = if rng.random_bool(0.9) {
                    j
                } else {
                    rng.random_range(0..sc.pois.len())
                } as u32;
                let t1 = if rng.random_bool(0.8) {
                    ((f.t / DT).floor() + rng.random_range(1..6) as f64) * DT
                } else {
                    f.t + rng.random_range(30.0..200.0)
                };
                f = f.collect_until(t1, target);
            }
        }
    }
    f.descend(0.0).segs
}

proptest! {
    #![proptest_config(cfg(200))]

    #[test]
    fn random_plans_credit_and_integrate_consistently(seed in any::<u64>(), n_uav in 1usize..=6) {
        let sc = scenario_d();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut plan = Plan::new(&sc, "random", None);
        for u in 0..n_uav {
            let segments = random_flight(&sc, u, &mut rng);
            plan.uavs.push(UavPlan { uav: UavId(u as u32), segments });
        }
        // Plan order is not UAV order: counting must follow UAV ids.
        plan.uavs.shuffle(&mut rng);
        prop_assert!(plan.check(&sc).is_ok());
        check_crediting(&sc, &plan)?;
        let ev = evaluate::evaluate(&sc, &plan);
        for up in &plan.uavs {
            let (e, eco) = brute_force(&sc.params, &up.segments);
            let s = uav_summary(&ev, up.uav.0);
            prop_assert!(close(s.energy_j, e, 1e-6 * e), "energy {} vs {}", s.energy_j, e);
            prop_assert!(close(s.eco_penalty, eco, 1e-6 * eco.max(1e-3)), "eco {} vs {}", s.eco_penalty, eco);
        }
        // The validator runs on anything that passed Plan::check, and flags collects away
        // from their target or below its sensing altitude.
        let v = validate::validate(&sc, &plan);
        for (ui, up) in plan.uavs.iter().enumerate() {
            for (k, s) in up.segments.iter().enumerate().filter(|(_, s)| s.kind == SegmentKind::Collect) {
                let poi = &sc.pois[target_poi(s)];
                let off = (s.from[0] - poi.x).hypot(s.from[1] - poi.y);
                let flagged_pos = flagged(&v, Constraint::CollectPosition, up.uav, Some(k)).is_some();
                prop_assert_eq!(flagged_pos, off > 0.5 + 1e-9, "UAV {} segment {} off by {}", ui, k, off);
                let low = s.from[2] < poi.h_poi.max(sc.params.h_min) - 1e-6;
                if low {
                    prop_assert!(flagged(&v, Constraint::Altitude, up.uav, Some(k)).is_some());
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------
// 5. Scenario parser robustness.
// ---------------------------------------------------------------------------

fn s1_json() -> &'static str {
    static J: OnceLock<String> = OnceLock::new();
    J.get_or_init(|| preset(Preset::S1, 7).to_json())
}

const TOP_FIELDS: [&str; 11] = [
    "schema",
    "version",
    "name",
    "preset",
    "seed",
    "params",
    "map",
    "buildings",
    "pois",
    "uavs",
    "alerts",
];

fn error_path(e: &ScenarioError) -> &str {
    match e {
        ScenarioError::Invalid { path, .. } | ScenarioError::Parse { path, .. } => path,
    }
}

/// Does the error name a JSON path: "." (the document) or a path starting with a field?
/// A trailing unknown segment "?" (serde_path_to_error's "no key read yet") is tolerated
/// here; `parse_error_path_names_the_known_parent` pins that down separately.
fn names_a_path(e: &ScenarioError) -> bool {
    let path = error_path(e);
    let known = path.trim_end_matches('?').trim_end_matches('.');
    let head = known.split(['.', '[']).next().unwrap_or("");
    e.to_string().contains(path) && (path == "." || path == "?" || TOP_FIELDS.contains(&head))
}

/// Spans of number tokens (outside strings) in a JSON text.
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let (mut i, mut in_str) = (0, false);
    while i < b.len() {
        let c = b[i];
        if in_str {
            if c == b'\\' {
                i += 1;
            } else if c == b'"' {
                in_str = false;
            }
            i += 1;
        } else if c == b'"' {
            in_str = true;
            i += 1;
        } else if c == b'-' || c.is_ascii_digit() {
            let s = i;
            while i < b.len() && (b[i].is_ascii_digit() || b"+-.eE".contains(&b[i])) {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

fn parse_check(text: &str) -> Result<(), TestCaseError> {
    match Scenario::from_json(text) {
        Ok(sc) => prop_assert!(sc.validate().is_ok()),
        Err(e) => prop_assert!(names_a_path(&e), "error does not name a path: {}", e),
    }
    Ok(())
}

proptest! {
    #![proptest_config(cfg(256))]

    #[test]
    fn parser_survives_arbitrary_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let text = String::from_utf8_lossy(&bytes);
        prop_assert!(Scenario::from_json(&text).is_err());
    }

    #[test]
    fn parser_survives_arbitrary_strings(text in "\\PC{0,300}") {
        prop_assert!(Scenario::from_json(&text).is_err());
    }

    #[test]
    fn parser_survives_json_like_strings(text in r#"[{}\[\]":,0-9a-z.eE+\- ]{0,200}"#) {
        if let Ok(sc) = Scenario::from_json(&text) {
            prop_assert!(sc.validate().is_ok());
        }
    }
}

proptest! {
    #![proptest_config(cfg(64))]

    #[test]
    fn parser_survives_truncation(cut in 0usize..100_000) {
        let full = s1_json();
        // Strictly shorter than the document without its trailing newline.
        let mut at = cut % full.trim_end().len();
        while !full.is_char_boundary(at) {
            at -= 1;
        }
        let r = Scenario::from_json(&full[..at]);
        prop_assert!(r.is_err(), "a truncated file is never a scenario");
        prop_assert!(names_a_path(&r.unwrap_err()));
    }

    #[test]
    fn parser_survives_number_replacement(pick in any::<prop::sample::Index>(), with in 0usize..6) {
        let full = s1_json();
        let spans = number_spans(full);
        let (s, e) = spans[pick.index(spans.len())];
        let repl = ["\"x\"", "-1", "1e309", "1e300", "18446744073709551616", "-0.0"][with];
        let text = format!("{}{}{}", &full[..s], repl, &full[e..]);
        parse_check(&text)?;
        let integer = !full[s..e].contains(['.', 'e', 'E']);
        if repl == "\"x\"" || repl == "1e309" || (repl == "18446744073709551616" && integer) {
            // A string where a number belongs, or a number no f64/u64 holds, is rejected.
            prop_assert!(Scenario::from_json(&text).is_err(), "{} accepted at {}", repl, s);
        }
    }

    #[test]
    fn parser_survives_deleted_fields(pick in any::<prop::sample::Index>()) {
        let v: serde_json::Value = serde_json::from_str(s1_json()).unwrap();
        let mut paths = Vec::new();
        object_paths(&v, &mut Vec::new(), &mut paths);
        let path = &paths[pick.index(paths.len())];
        let mut v = v;
        remove_at(&mut v, path);
        parse_check(&serde_json::to_string_pretty(&v).unwrap())?;
    }

    #[test]
    fn parser_survives_duplicated_lines(pick in any::<prop::sample::Index>()) {
        // Duplicating a `"key": scalar,` line duplicates the key; duplicating an array
        // element line changes a fixed-size array or a list.
        let full = s1_json();
        let lines: Vec<&str> = full.lines().collect();
        let candidates: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].trim_end().ends_with(',')).collect();
        let i = candidates[pick.index(candidates.len())];
        let mut out: Vec<&str> = lines.clone();
        out.insert(i, lines[i]);
        let text = out.join("\n");
        parse_check(&text)?;
        if lines[i].trim_start().starts_with('"') && lines[i].contains("\": ") {
            prop_assert!(Scenario::from_json(&text).is_err(), "duplicate key accepted: {}", lines[i]);
        }
    }
}

/// Every path (object keys and array indices) to an object member in `v`.
fn object_paths(
    v: &serde_json::Value,
    at: &mut Vec<serde_json::Value>,
    out: &mut Vec<Vec<serde_json::Value>>,
) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                at.push(serde_json::Value::String(k.clone()));
                out.push(at.clone());
                object_paths(x, at, out);
                at.pop();
            }
        }
        serde_json::Value::Array(a) => {
            // Only the first few elements: enough variety, bounded size.
            for (i, x) in a.iter().enumerate().take(3) {
                at.push(serde_json::Value::from(i));
                object_paths(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn remove_at(v: &mut serde_json::Value, path: &[serde_json::Value]) {
    let (last, parent) = path.split_last().unwrap();
    let mut cur = v;
    for p in parent {
        cur = match p {
            serde_json::Value::String(k) => cur.get_mut(k.as_str()).unwrap(),
            serde_json::Value::Number(i) => cur.get_mut(i.as_u64().unwrap() as usize).unwrap(),
            _ => unreachable!(),
        };
    }
    cur.as_object_mut().unwrap().remove(last.as_str().unwrap());
}

/// The s1 scenario as a JSON value, changed by `f`, back to text.
fn s1_edited(f: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut v: serde_json::Value = serde_json::from_str(s1_json()).unwrap();
    f(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

#[track_caller]
fn expect_invalid(text: &str, path: &str, msg_part: &str) {
    match Scenario::from_json(text) {
        Err(ScenarioError::Invalid { path: p, msg }) => {
            assert_eq!(p, path, "message: {msg}");
            assert!(
                msg.contains(msg_part),
                "{p}: {msg} (expected to contain {msg_part:?})"
            );
        }
        other => panic!("expected an invalid field {path}, got {other:?}"),
    }
}

#[track_caller]
fn expect_parse_error(text: &str, path_part: &str) -> String {
    match Scenario::from_json(text) {
        Err(e @ ScenarioError::Parse { .. }) => {
            let ScenarioError::Parse { path, .. } = &e else {
                unreachable!()
            };
            assert!(
                path.contains(path_part),
                "path {path:?} should name {path_part:?}: {e}"
            );
            e.to_string()
        }
        other => panic!("expected a parse error at {path_part}, got {other:?}"),
    }
}

#[test]
fn the_generated_file_parses_back() {
    let sc = Scenario::from_json(s1_json()).expect("valid");
    assert_eq!(sc.to_json(), s1_json());
}

#[test]
fn rejects_truncated_file() {
    let full = s1_json();
    let msg = expect_parse_error(&full[..full.len() / 2], "");
    assert!(msg.contains("EOF"), "{msg}");
}

#[test]
fn parse_error_path_names_the_known_parent() {
    // `{` alone: the error is in the top-level object, whose path is "." (scenario.rs maps
    // an empty path to "."), but serde_path_to_error yields "?" → "not valid JSON for a
    // scenario at ? (line 1, column 1)", which names no field.
    let e = Scenario::from_json("{").unwrap_err();
    assert_eq!(error_path(&e), ".", "{e}");
    // Cut inside pois[6] before a key was read: expected "pois[6]", got "pois[6].?".
    let full = s1_json();
    let cut = full
        .match_indices("\"id\": 6,")
        .next()
        .map(|(i, _)| i + 1)
        .unwrap();
    let e = Scenario::from_json(&full[..cut]).unwrap_err();
    assert!(!error_path(&e).contains('?'), "{e}");
}

#[test]
fn rejects_wrong_type() {
    let text = s1_edited(|v| v["uavs"][3]["battery_j"] = "x".into());
    let msg = expect_parse_error(&text, "uavs[3].battery_j");
    assert!(msg.contains("invalid type"), "{msg}");
}

#[test]
fn rejects_negative_battery() {
    let text = s1_edited(|v| v["uavs"][3]["battery_j"] = (-1.0).into());
    expect_invalid(&text, "uavs[3].battery_j", "must be > 0");
    let e = Scenario::from_json(&text).unwrap_err().to_string();
    assert!(e.starts_with("uavs[3].battery_j: must be > 0"), "{e}");
}

#[test]
fn rejects_nan_token() {
    // JSON has no NaN; a literal NaN token must not parse.
    let text =
        s1_edited(|v| v["uavs"][3]["battery_j"] = "__NAN__".into()).replace("\"__NAN__\"", "NaN");
    assert!(text.contains("NaN"));
    expect_parse_error(&text, "uavs[3].battery_j");
    let text = text.replace("NaN", "Infinity");
    expect_parse_error(&text, "uavs[3].battery_j");
}

fn first_type_ii(v: &serde_json::Value) -> usize {
    v["pois"]
        .as_array()
        .unwrap()
        .iter()
        .position(|p| p["kind"] == "II")
        .unwrap()
}

#[test]
fn rejects_window_end_outside_horizon() {
    let v: serde_json::Value = serde_json::from_str(s1_json()).unwrap();
    let i = first_type_ii(&v);
    let text = s1_edited(|v| v["pois"][i]["windows"] = serde_json::json!([[195, 200]]));
    expect_invalid(
        &text,
        &format!("pois[{i}].windows[0]"),
        "outside the horizon",
    );
}

#[test]
fn rejects_window_start_after_end() {
    let v: serde_json::Value = serde_json::from_str(s1_json()).unwrap();
    let i = first_type_ii(&v);
    let text = s1_edited(|v| v["pois"][i]["windows"] = serde_json::json!([[50, 40]]));
    expect_invalid(
        &text,
        &format!("pois[{i}].windows[0]"),
        "start 50 after end 40",
    );
    let text = s1_edited(|v| v["pois"][i]["windows"] = serde_json::json!([[50, 60], [55, 70]]));
    expect_invalid(&text, &format!("pois[{i}].windows[1]"), "disjoint");
}

#[test]
fn rejects_poi_inside_building() {
    let text = s1_edited(|v| {
        let b = v["buildings"][0].clone();
        let cx = (b["x_min"].as_f64().unwrap() + b["x_max"].as_f64().unwrap()) / 2.0;
        let cy = (b["y_min"].as_f64().unwrap() + b["y_max"].as_f64().unwrap()) / 2.0;
        v["pois"][2]["x"] = cx.into();
        v["pois"][2]["y"] = cy.into();
    });
    expect_invalid(&text, "pois[2].x", "inside building 0");
    // Within the safety margin (5 m outside the footprint, margin 10 m) is inside too.
    let text = s1_edited(|v| {
        let b = v["buildings"][0].clone();
        v["pois"][2]["x"] = (b["x_max"].as_f64().unwrap() + 5.0).into();
        v["pois"][2]["y"] = b["y_min"].as_f64().unwrap().into();
    });
    expect_invalid(&text, "pois[2].x", "inside building 0");
}

#[test]
fn rejects_depot_outside_map() {
    let text = s1_edited(|v| v["uavs"][2]["start"] = serde_json::json!([-5.0, 100.0]));
    expect_invalid(&text, "uavs[2].start[0]", "inside the map");
    let text = s1_edited(|v| v["uavs"][4]["end"] = serde_json::json!([100.0, 3000.5]));
    expect_invalid(&text, "uavs[4].end[1]", "inside the map");
}

#[test]
fn rejects_unknown_field() {
    let text = s1_edited(|v| v["uavs"][1]["colour"] = "red".into());
    let msg = expect_parse_error(&text, "uavs[1]");
    assert!(
        msg.contains("unknown field") && msg.contains("colour"),
        "{msg}"
    );
    let text = s1_edited(|v| v["params"]["dt"] = 60.into());
    let msg = expect_parse_error(&text, "params");
    assert!(
        msg.contains("unknown field") && msg.contains("`dt`"),
        "{msg}"
    );
}

#[test]
fn rejects_wrong_schema_or_version() {
    expect_invalid(
        &s1_edited(|v| v["schema"] = "fortune-plan".into()),
        "schema",
        "fortune-scenario",
    );
    expect_invalid(
        &s1_edited(|v| v["version"] = 2.into()),
        "version",
        "unsupported version 2",
    );
    let msg = expect_parse_error(&s1_edited(|v| v["version"] = (-1).into()), "version");
    assert!(msg.contains("invalid value"), "{msg}");
}

#[test]
fn rejects_missing_field_and_other_bad_values() {
    let msg = expect_parse_error(
        &s1_edited(|v| {
            v["uavs"][0].as_object_mut().unwrap().remove("rho");
        }),
        "uavs[0]",
    );
    assert!(msg.contains("missing field `rho`"), "{msg}");
    expect_invalid(
        &s1_edited(|v| v["map"]["width_m"] = 0.into()),
        "map.width_m",
        "must be > 0",
    );
    expect_invalid(
        &s1_edited(|v| v["params"]["slots"] = 0.into()),
        "params.slots",
        "must be in",
    );
    expect_invalid(
        &s1_edited(|v| v["uavs"][5]["id"] = 6.into()),
        "uavs[5].id",
        "must equal its index 5",
    );
    expect_invalid(
        &s1_edited(|v| v["params"]["t0"] = 200.into()),
        "params.t0",
        "must be < slots",
    );
    expect_invalid(
        &s1_edited(|v| v["pois"][0]["h_poi"] = 151.into()),
        "pois[0].h_poi",
        "h_max",
    );
    expect_invalid(
        &s1_edited(|v| v["uavs"] = serde_json::json!([])),
        "uavs",
        "at least one UAV",
    );
    expect_invalid(
        &s1_edited(|v| v["pois"][0]["windows"] = serde_json::json!([[1, 2]])),
        "pois[0].windows",
        "Type-I",
    );
}

// ---------------------------------------------------------------------------
// 6. Determinism of the presets.
// ---------------------------------------------------------------------------

#[test]
fn presets_are_deterministic() {
    let a = presets::generate(Preset::S1, 7, None).unwrap().to_json();
    let b = presets::generate(Preset::S1, 7, None).unwrap().to_json();
    assert_eq!(a, b);
    let c = presets::generate(Preset::S1, 8, None).unwrap().to_json();
    assert_ne!(a, c);
    for p in [Preset::S2, Preset::S3, Preset::Stress, Preset::City] {
        let x = presets::generate(p, 3, None).unwrap();
        let y = presets::generate(p, 3, None).unwrap();
        assert_eq!(x.to_json(), y.to_json(), "{p}");
        assert_ne!(
            x.to_json(),
            presets::generate(p, 4, None).unwrap().to_json(),
            "{p}"
        );
        // And the files round-trip through the parser.
        assert_eq!(Scenario::from_json(&x.to_json()).unwrap(), x, "{p}");
    }
    assert_eq!(
        presets::generate(Preset::Basel, 1, None),
        Err(presets::PresetError::MissingBaselData)
    );
}

#[test]
fn preset_sizes_follow_the_spec() {
    // SPEC §2 table: UAVs, map side, Type-I / Type-II PoIs.
    for (p, uavs, side, t1, t2) in [
        (Preset::S1, 20, 3000.0, 10, 10),
        (Preset::S2, 30, 4000.0, 15, 15),
        (Preset::S3, 40, 5000.0, 20, 20),
        (Preset::Stress, 20, 4000.0, 30, 60),
        (Preset::City, 20, 4000.0, 10, 10),
    ] {
        let sc = preset(p, 5);
        assert_eq!(sc.uavs.len(), uavs, "{p}");
        assert_eq!((sc.map.width_m, sc.map.height_m), (side, side), "{p}");
        let n1 = sc.pois.iter().filter(|q| q.kind == PoiKind::TypeI).count();
        let n2 = sc.pois.iter().filter(|q| q.kind == PoiKind::TypeII).count();
        assert_eq!((n1, n2), (t1, t2), "{p}");
        let battery = if p == Preset::Stress {
            200_000.0
        } else {
            300_000.0
        };
        assert!(sc.uavs.iter().all(|u| u.battery_j == battery), "{p}");
        assert_eq!(sc.params.t0, if p == Preset::City { 60 } else { 0 }, "{p}");
    }
}
