//! The validator: an independent check of a plan against C1–C5 and the
//! rules of SPEC §1. It shares only the physics formulas and the slot
//! accounting with the rest of the model — never planner code — so that it
//! catches planner bugs. Every violation names the UAV, the slot, the
//! constraint and the numbers.

use crate::evaluate;
use crate::geometry::{Obstacle, Rect, segment_hits_box};
use crate::ids::UavId;
use crate::physics;
use crate::plan::{Plan, Segment, SegmentKind, target_h_min, target_xy};
use crate::scenario::Scenario;
use crate::timeline::{self, TIME_EPS};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Positional round-off allowance, metres.
const POS_EPS: f64 = 1e-6;
/// Buildings are shrunk by this much before the C4 test, so that a path
/// built to graze an inflated box is not flagged for round-off.
const BOX_TOL: f64 = 1e-6;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Constraint {
    /// C1: energy never below 0 J.
    C1Energy,
    /// C2: collision risk θ ≤ θ_max at every PoI and slot.
    C2Collision,
    /// C3: take off from the own start depot, land at the own end depot.
    C3Depot,
    /// C4: no segment inside a building inflated by `delta_safe`.
    C4Building,
    /// C5: slot-average speed changes within limits.
    C5Acceleration,
    /// Altitude band, sensing altitude.
    Altitude,
    /// Speed levels and vertical speed.
    Speed,
    /// Contiguous segments, no jump, no empty or reversed segment.
    Continuity,
    /// Inside the map.
    MapBounds,
    /// Take-off not before t0; landing by the end of slot T−1.
    Horizon,
    /// Segment kind does not match its motion.
    Kind,
    /// A collect segment away from its target.
    CollectPosition,
}

impl Constraint {
    pub fn name(self) -> &'static str {
        match self {
            Self::C1Energy => "C1-energy",
            Self::C2Collision => "C2-collision",
            Self::C3Depot => "C3-depot",
            Self::C4Building => "C4-building",
            Self::C5Acceleration => "C5-acceleration",
            Self::Altitude => "altitude",
            Self::Speed => "speed",
            Self::Continuity => "continuity",
            Self::MapBounds => "map-bounds",
            Self::Horizon => "horizon",
            Self::Kind => "kind",
            Self::CollectPosition => "collect-position",
        }
    }
}

impl fmt::Display for Constraint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    pub constraint: Constraint,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uav: Option<UavId>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slot: Option<u32>,
    /// Index of the offending segment in the UAV's list.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub segment: Option<usize>,
    pub message: String,
}

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.constraint)?;
        if let Some(u) = self.uav {
            write!(f, " uav {u}")?;
        }
        if let Some(s) = self.slot {
            write!(f, " slot {s}")?;
        }
        if let Some(k) = self.segment {
            write!(f, " segment {k}")?;
        }
        write!(f, ": {}", self.message)
    }
}

struct Ctx<'a> {
    sc: &'a Scenario,
    obstacles: Vec<Obstacle>,
    out: Vec<Violation>,
}

impl Ctx<'_> {
    fn push(
        &mut self,
        c: Constraint,
        uav: Option<UavId>,
        t: Option<f64>,
        seg: Option<usize>,
        msg: String,
    ) {
        let slot = t.map(|t| ((t / self.sc.params.dt_s).floor().max(0.0)) as u32);
        self.out.push(Violation {
            constraint: c,
            uav,
            slot,
            segment: seg,
            message: msg,
        });
    }
}

/// Every violation of `plan` on `sc`, in UAV then time order; C2 last. The
/// plan must have passed `Plan::check` (structural validity).
pub fn validate(sc: &Scenario, plan: &Plan) -> Vec<Violation> {
    let d = sc.params.delta_safe;
    let obstacles = sc
        .buildings
        .iter()
        .map(|b| Obstacle {
            rect: Rect::new(b.x_min, b.y_min, b.x_max, b.y_max).inflate(d),
            top: b.height_m + d,
        })
        .collect();
    let mut cx = Ctx {
        sc,
        obstacles,
        out: Vec::new(),
    };
    for up in &plan.uavs {
        check_uav(&mut cx, up.uav, &up.segments);
    }
    check_collisions(&mut cx, plan);
    cx.out
}

fn near2(a: [f64; 2], b: [f64; 2], tol: f64) -> bool {
    (a[0] - b[0]).hypot(a[1] - b[1]) <= tol
}

fn check_uav(cx: &mut Ctx, uid: UavId, segs: &[Segment]) {
    let sc = cx.sc;
    let p = &sc.params;
    let uav = &sc.uavs[uid.idx()];
    let u = Some(uid);
    let Some(first) = segs.first() else {
        return;
    };
    let last = segs.last().expect("non-empty");
    // C3 and horizon.
    if !near2([first.from[0], first.from[1]], uav.start, POS_EPS) || first.from[2].abs() > POS_EPS {
        let msg = format!(
            "take-off at ({:.2}, {:.2}, {:.2}), own start depot is ({:.2}, {:.2}, 0)",
            first.from[0], first.from[1], first.from[2], uav.start[0], uav.start[1]
        );
        cx.push(Constraint::C3Depot, u, Some(first.t0), Some(0), msg);
    }
    if !near2([last.to[0], last.to[1]], uav.end, POS_EPS) || last.to[2].abs() > POS_EPS {
        let msg = format!(
            "lands at ({:.2}, {:.2}, {:.2}), own end depot is ({:.2}, {:.2}, 0)",
            last.to[0], last.to[1], last.to[2], uav.end[0], uav.end[1]
        );
        cx.push(
            Constraint::C3Depot,
            u,
            Some(last.t1),
            Some(segs.len() - 1),
            msg,
        );
    }
    let t_takeoff_min = p.t0 as f64 * p.dt_s;
    if first.t0 < t_takeoff_min - TIME_EPS {
        let msg = format!(
            "takes off at {:.3} s, before t0 = slot {} ({t_takeoff_min} s)",
            first.t0, p.t0
        );
        cx.push(
            Constraint::Horizon,
            u,
            Some(first.t0.max(0.0)),
            Some(0),
            msg,
        );
    }
    if last.t1 > p.horizon_s() + TIME_EPS {
        let msg = format!(
            "lands at {:.3} s, after the end of slot T−1 ({} s)",
            last.t1,
            p.horizon_s()
        );
        cx.push(
            Constraint::Horizon,
            u,
            Some(p.horizon_s() - 1.0),
            Some(segs.len() - 1),
            msg,
        );
    }

    let vmax = p.v_max();
    let mut energy_left = uav.battery_j;
    let mut c1_flagged = false;
    for (k, s) in segs.iter().enumerate() {
        let seg = Some(k);
        let t = Some(s.t0);
        let dur = s.duration();
        // Continuity with the previous segment.
        if k > 0 {
            let prev = &segs[k - 1];
            if (s.t0 - prev.t1).abs() > TIME_EPS {
                let msg = format!(
                    "starts at {:.6} s but the previous segment ends at {:.6} s",
                    s.t0, prev.t1
                );
                cx.push(Constraint::Continuity, u, t, seg, msg);
            }
            let jump = (s.from_p() - prev.to_p()).norm();
            if jump > POS_EPS {
                let msg = format!(
                    "jumps {jump:.3} m: starts at ({:.2}, {:.2}, {:.2}), previous ended at ({:.2}, {:.2}, {:.2})",
                    s.from[0], s.from[1], s.from[2], prev.to[0], prev.to[1], prev.to[2]
                );
                cx.push(Constraint::Continuity, u, t, seg, msg);
            }
        }
        if dur <= TIME_EPS * 1e-3 {
            let msg = format!("empty or reversed segment ({:.6} s → {:.6} s)", s.t0, s.t1);
            cx.push(Constraint::Continuity, u, t, seg, msg);
            continue;
        }
        let dxy = s.horizontal_len();
        let dh = s.dh();
        let v_h = dxy / dur;
        let v_v = dh.abs() / dur;
        // Kind vs motion.
        match s.kind {
            SegmentKind::Cruise => {
                if dh.abs() > POS_EPS {
                    cx.push(
                        Constraint::Kind,
                        u,
                        t,
                        seg,
                        format!("cruise changes altitude by {dh:.3} m"),
                    );
                }
                let stated = s.speed.unwrap_or(v_h);
                if (stated - v_h).abs() > 1e-6 * stated.max(1.0) {
                    let msg = format!(
                        "states speed {stated} m/s but covers {dxy:.3} m in {dur:.3} s ({v_h:.4} m/s)"
                    );
                    cx.push(Constraint::Speed, u, t, seg, msg);
                } else if !p
                    .speeds
                    .iter()
                    .any(|&l| (l - v_h).abs() <= 1e-6 * l.max(1.0))
                {
                    let msg = format!("cruise at {v_h:.4} m/s is not a speed level {:?}", p.speeds);
                    cx.push(Constraint::Speed, u, t, seg, msg);
                }
            }
            SegmentKind::Climb | SegmentKind::Descend => {
                if dxy > POS_EPS {
                    cx.push(
                        Constraint::Kind,
                        u,
                        t,
                        seg,
                        format!("vertical segment moves {dxy:.3} m horizontally"),
                    );
                }
                let up = s.kind == SegmentKind::Climb;
                if (up && dh <= 0.0) || (!up && dh >= 0.0) {
                    let msg = format!("{:?} with altitude change {dh:.3} m", s.kind);
                    cx.push(Constraint::Kind, u, t, seg, msg);
                }
                if v_v > p.v_vertical * (1.0 + 1e-9) + 1e-9 {
                    let msg = format!("vertical speed {v_v:.4} m/s exceeds {} m/s", p.v_vertical);
                    cx.push(Constraint::Speed, u, t, seg, msg);
                }
            }
            SegmentKind::Hover | SegmentKind::Collect => {
                if dxy > POS_EPS || dh.abs() > POS_EPS {
                    let msg = format!("{:?} segment moves ({dxy:.3} m, {dh:.3} m)", s.kind);
                    cx.push(Constraint::Kind, u, t, seg, msg);
                }
            }
        }
        if v_h > vmax * (1.0 + 1e-9) + 1e-9 && s.kind != SegmentKind::Cruise {
            let msg = format!("horizontal speed {v_h:.3} m/s above the top level {vmax} m/s");
            cx.push(Constraint::Speed, u, t, seg, msg);
        }
        // Map bounds.
        for pt in [s.from, s.to] {
            if pt[0] < -POS_EPS
                || pt[1] < -POS_EPS
                || pt[0] > sc.map.width_m + POS_EPS
                || pt[1] > sc.map.height_m + POS_EPS
            {
                let msg = format!(
                    "({:.2}, {:.2}) is outside the map {} × {} m",
                    pt[0], pt[1], sc.map.width_m, sc.map.height_m
                );
                cx.push(Constraint::MapBounds, u, t, seg, msg);
                break;
            }
        }
        // Altitude band.
        let h_hi = s.from[2].max(s.to[2]);
        let h_lo = s.from[2].min(s.to[2]);
        if h_hi > p.h_max + POS_EPS {
            let msg = format!("altitude {h_hi:.2} m above h_max = {} m", p.h_max);
            cx.push(Constraint::Altitude, u, t, seg, msg);
        }
        if h_lo < -POS_EPS {
            cx.push(
                Constraint::Altitude,
                u,
                t,
                seg,
                format!("altitude {h_lo:.2} m below ground"),
            );
        }
        let at_depot = near2([s.from[0], s.from[1]], uav.start, POS_EPS)
            || near2([s.from[0], s.from[1]], uav.end, POS_EPS);
        if h_lo < p.h_min - POS_EPS {
            let low_ok = matches!(s.kind, SegmentKind::Climb | SegmentKind::Descend) && at_depot;
            if !low_ok {
                let msg = format!(
                    "{:?} at {h_lo:.2} m, below h_min = {} m away from the take-off/landing depot",
                    s.kind, p.h_min
                );
                cx.push(Constraint::Altitude, u, t, seg, msg);
            }
        }
        if s.kind == SegmentKind::Collect
            && let Some(target) = s.target
        {
            if let (Some(hmin), Some(txy)) = (target_h_min(sc, target), target_xy(sc, target)) {
                if h_lo < hmin - POS_EPS {
                    let msg = format!(
                        "collects at {h_lo:.2} m, below the sensing minimum {hmin:.2} m of {target:?}"
                    );
                    cx.push(Constraint::Altitude, u, t, seg, msg);
                }
                let off = (s.from[0] - txy[0]).hypot(s.from[1] - txy[1]);
                if off > p.collect_tolerance_m + 1e-9 {
                    let msg = format!(
                        "collects {off:.2} m from {target:?} (tolerance {} m)",
                        p.collect_tolerance_m
                    );
                    cx.push(Constraint::CollectPosition, u, t, seg, msg);
                }
            } else {
                let msg = format!("collects for {target:?}, which the scenario does not have");
                cx.push(Constraint::CollectPosition, u, t, seg, msg);
            }
        }
        // C4.
        let (a, b) = (s.from_p(), s.to_p());
        let hit = cx
            .obstacles
            .iter()
            .position(|ob| segment_hits_box(a, b, ob, BOX_TOL));
        if let Some(bi) = hit {
            let bld = &sc.buildings[bi];
            let msg = format!(
                "{:?} from ({:.1}, {:.1}, {:.1}) to ({:.1}, {:.1}, {:.1}) enters building {bi} \
                 ([{:.1}, {:.1}] × [{:.1}, {:.1}], {:.1} m tall, +{} m margin)",
                s.kind,
                a.x,
                a.y,
                a.z,
                b.x,
                b.y,
                b.z,
                bld.x_min,
                bld.x_max,
                bld.y_min,
                bld.y_max,
                bld.height_m,
                p.delta_safe
            );
            cx.push(Constraint::C4Building, u, t, seg, msg);
        }
        // C1.
        let e = timeline::segment_energy(p, s);
        energy_left -= e;
        if energy_left < -1e-6 && !c1_flagged {
            c1_flagged = true;
            let msg = format!(
                "battery exhausted: {:.1} J left after this segment (battery {:.0} J, segment uses {e:.1} J)",
                energy_left, uav.battery_j
            );
            cx.push(Constraint::C1Energy, u, Some(s.t1 - TIME_EPS), seg, msg);
        }
    }
    // C5 and per-slot reach, on slot averages (ground slots count as 0).
    let stats = timeline::slot_stats(p, segs);
    let dt = p.dt_s;
    let mut prev_xy = 0.0;
    let mut prev_h = 0.0;
    for (k, st) in stats.iter().enumerate() {
        let a_xy = st.horiz_m / dt;
        let a_h = st.vert_m / dt;
        if st.horiz_m > vmax * dt * (1.0 + 1e-9) + POS_EPS {
            let msg = format!(
                "moves {:.1} m horizontally in one slot; at most {:.1} m at {vmax} m/s",
                st.horiz_m,
                vmax * dt
            );
            cx.push(Constraint::Continuity, u, Some(k as f64 * dt), None, msg);
        }
        if (a_xy - prev_xy).abs() > p.max_dv_xy + 1e-6 {
            let msg = format!(
                "slot-average horizontal speed changes from {prev_xy:.3} to {a_xy:.3} m/s (limit {} m/s)",
                p.max_dv_xy
            );
            cx.push(
                Constraint::C5Acceleration,
                u,
                Some(k as f64 * dt),
                None,
                msg,
            );
        }
        if (a_h - prev_h).abs() > p.max_dv_h + 1e-6 {
            let msg = format!(
                "slot-average vertical speed changes from {prev_h:.3} to {a_h:.3} m/s (limit {} m/s)",
                p.max_dv_h
            );
            cx.push(
                Constraint::C5Acceleration,
                u,
                Some(k as f64 * dt),
                None,
                msg,
            );
        }
        prev_xy = a_xy;
        prev_h = a_h;
    }
}

fn check_collisions(cx: &mut Ctx, plan: &Plan) {
    let sc = cx.sc;
    let p = &sc.params;
    let ev = evaluate::evaluate(sc, plan);
    for c in &ev.slot_counts {
        let n = c.uavs.len() as u32;
        let theta = physics::collision_risk(p, n);
        if theta > p.theta_max {
            let t = &ev.tasks[c.task.idx()];
            let msg = format!(
                "{n} UAVs {:?} collect for {:?} (task {}) in one slot: θ = {theta:.4} > θ_max = {}",
                c.uavs, t.target, t.task, p.theta_max
            );
            cx.push(
                Constraint::C2Collision,
                None,
                Some(c.slot.0 as f64 * p.dt_s),
                None,
                msg,
            );
        }
    }
}
