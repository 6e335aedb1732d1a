//! The payloads of the benchmark — the project's own message types — and
//! their postcard mirror for the Unix-socket baseline.
//!
//! * `alert`: one [`AlertMsg`] (fixed size, 88 bytes in shared memory).
//! * `plan40` / `plan200`: a full plan revision, `[SegmentMsg]` under a
//!   [`PlanHeader`]. The segments come from a real plan: the `s3` preset
//!   (40 UAVs) planned with `disg` (one decode of the hierarchical decoder,
//!   the same segment structure as every other method), converted to
//!   `SegmentMsg` the way a plan revision is published. `plan40` is that
//!   plan as it is; `plan200` is it replicated five times with the UAV ids
//!   renumbered, so both carry the same segments per UAV.

use anyhow::{Context, Result};
use fortune_interfaces::{Header, PlanHeader, SegmentMsg, segment, target};
use fortune_model::Target;
use fortune_model::plan::{Plan, SegmentKind};
use fortune_model::presets::{self, Preset};
use serde::{Deserialize, Serialize};

/// Which message a run carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Payload {
    /// One AlertMsg.
    Alert,
    /// A plan revision for 40 UAVs.
    Plan40,
    /// A plan revision for 200 UAVs.
    Plan200,
}

impl Payload {
    pub fn name(self) -> &'static str {
        match self {
            Payload::Alert => "alert",
            Payload::Plan40 => "plan40",
            Payload::Plan200 => "plan200",
        }
    }

    pub fn parse(s: &str) -> Option<Payload> {
        [Payload::Alert, Payload::Plan40, Payload::Plan200]
            .into_iter()
            .find(|p| p.name() == s)
    }

    /// UAVs of a plan payload.
    pub fn uavs(self) -> usize {
        match self {
            Payload::Alert => 0,
            Payload::Plan40 => 40,
            Payload::Plan200 => 200,
        }
    }

    /// Default measured rounds.
    pub fn default_rounds(self) -> usize {
        match self {
            Payload::Alert => 20_000,
            _ => 2_000,
        }
    }
}

/// The alert every round sends (its header and `id` change per round).
pub fn alert_template() -> fortune_interfaces::AlertMsg {
    fortune_interfaces::AlertMsg {
        header: Header::default(),
        id: 0,
        start: 12,
        end: 19,
        reserved: 0,
        x: 1234.5,
        y: 2345.25,
        h: 80.0,
        data_mbit: 64.0,
        reward: 6.5,
    }
}

/// The real plan the plan payloads are built from.
pub struct PlanSource {
    pub preset: &'static str,
    pub seed: u64,
    pub method: &'static str,
    pub uavs: usize,
    /// UAVs with at least one segment.
    pub flying_uavs: usize,
    pub segments: Vec<SegmentMsg>,
}

impl PlanSource {
    pub fn segments_per_uav(&self) -> f64 {
        self.segments.len() as f64 / self.uavs as f64
    }
}

fn kind_code(k: SegmentKind) -> u32 {
    match k {
        SegmentKind::Climb => segment::CLIMB,
        SegmentKind::Descend => segment::DESCEND,
        SegmentKind::Cruise => segment::CRUISE,
        SegmentKind::Hover => segment::HOVER,
        SegmentKind::Collect => segment::COLLECT,
    }
}

/// A plan as the `[SegmentMsg]` of a plan revision (UAV order).
pub fn plan_to_segments(plan: &Plan) -> Vec<SegmentMsg> {
    let mut out = Vec::new();
    for u in &plan.uavs {
        for s in &u.segments {
            let (tk, tid) = match s.target {
                None => (target::NONE, 0),
                Some(Target::Poi(p)) => (target::POI, p.0),
                Some(Target::Alert(a)) => (target::ALERT, a.0),
            };
            out.push(SegmentMsg {
                uav: u.uav.0,
                kind: kind_code(s.kind),
                target_kind: tk,
                target_id: tid,
                t0: s.t0,
                t1: s.t1,
                from: s.from,
                to: s.to,
                speed: fortune_interfaces::opt_to_wire(s.speed),
            });
        }
    }
    out
}

/// Generate `s3` with `seed` and plan it with `disg`.
pub fn real_plan(seed: u64) -> Result<PlanSource> {
    let sc = presets::generate(Preset::S3, seed, None).context("generating the s3 scenario")?;
    let problem = fortune_plan::Problem::new(&sc, sc.offline_tasks())
        .map_err(|e| anyhow::anyhow!("preparing the s3 planning problem: {e}"))?;
    let out = fortune_plan::run(
        &problem,
        fortune_plan::Method::Disg,
        seed,
        &fortune_plan::opt::Stopping::default(),
        &mut |_| {},
    );
    let segments = plan_to_segments(&out.plan);
    Ok(PlanSource {
        preset: "s3",
        seed,
        method: "disg",
        uavs: sc.uavs.len(),
        flying_uavs: out
            .plan
            .uavs
            .iter()
            .filter(|u| !u.segments.is_empty())
            .count(),
        segments,
    })
}

/// `src` replicated to `uavs` UAVs (copy `k` renumbers UAV `i` to
/// `k·n + i`), truncated at the last UAV.
pub fn replicate(src: &PlanSource, uavs: usize) -> Vec<SegmentMsg> {
    let n = src.uavs as u32;
    let mut out = Vec::new();
    let mut k = 0u32;
    while (k * n) < uavs as u32 {
        for s in &src.segments {
            let uav = k * n + s.uav;
            if uav < uavs as u32 {
                out.push(SegmentMsg { uav, ..*s });
            }
        }
        k += 1;
    }
    out
}

/// The user header of a plan payload for round `seq`.
pub fn plan_header(seq: u64, n_uavs: usize, n_segments: usize) -> PlanHeader {
    PlanHeader {
        header: Header {
            schema: fortune_interfaces::SCHEMA_VERSION,
            sender: fortune_interfaces::role::PLAN,
            instance: std::process::id(),
            port: 0,
            seq,
            sent_ns: 0,
        },
        revision: seq,
        windows_revision: 1,
        seed: 1,
        method: 4,
        n_uavs: n_uavs as u32,
        n_tasks: n_uavs as u32,
        n_segments: n_segments as u32,
        fitness: 123.456,
        decoder_calls: 1,
        generations: 0,
        replan_every: 0,
        replan_lag: 0,
        reserved: 0,
        runtime_ns: 1_000_000,
        scenario_hash: 0x0123_4567_89ab_cdef,
    }
}

// ---------------------------------------------------------------------------
// postcard mirror (serde remote derives of the repr(C) types: the same
// fields, in the same order, no copies into other structs).

#[derive(Serialize, Deserialize)]
#[serde(remote = "Header")]
struct HeaderDef {
    schema: u32,
    sender: u32,
    instance: u32,
    port: u32,
    seq: u64,
    sent_ns: u64,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "fortune_interfaces::AlertMsg")]
struct AlertDef {
    #[serde(with = "HeaderDef")]
    header: Header,
    id: u32,
    start: u32,
    end: u32,
    reserved: u32,
    x: f64,
    y: f64,
    h: f64,
    data_mbit: f64,
    reward: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "SegmentMsg")]
struct SegmentDef {
    uav: u32,
    kind: u32,
    target_kind: u32,
    target_id: u32,
    t0: f64,
    t1: f64,
    from: [f64; 3],
    to: [f64; 3],
    speed: f64,
}

#[derive(Serialize, Deserialize)]
#[serde(remote = "PlanHeader")]
struct PlanHeaderDef {
    #[serde(with = "HeaderDef")]
    header: Header,
    revision: u64,
    windows_revision: u64,
    seed: u64,
    method: u32,
    n_uavs: u32,
    n_tasks: u32,
    n_segments: u32,
    fitness: f64,
    decoder_calls: u64,
    generations: u32,
    replan_every: u32,
    replan_lag: u32,
    reserved: u32,
    runtime_ns: u64,
    scenario_hash: u64,
}

/// An alert on the socket.
#[derive(Serialize, Deserialize)]
pub struct AlertFrame(#[serde(with = "AlertDef")] pub fortune_interfaces::AlertMsg);

/// A segment on the socket.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegW(#[serde(with = "SegmentDef")] pub SegmentMsg);

/// A plan revision to encode (borrows the segments).
#[derive(Serialize)]
pub struct PlanFrameRef<'a> {
    #[serde(with = "PlanHeaderDef")]
    pub header: PlanHeader,
    pub segments: &'a [SegW],
}

/// A decoded plan revision.
#[derive(Deserialize)]
pub struct PlanFrame {
    #[serde(with = "PlanHeaderDef")]
    pub header: PlanHeader,
    pub segments: Vec<SegW>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn postcard_mirror_round_trips() {
        let mut a = alert_template();
        a.header.seq = 77;
        let bytes = postcard::to_stdvec(&AlertFrame(a)).unwrap();
        let back: AlertFrame = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(back.0, a);

        let segs: Vec<SegW> = (0..5)
            .map(|i| {
                SegW(SegmentMsg {
                    uav: i,
                    t0: i as f64,
                    speed: f64::NAN,
                    ..Default::default()
                })
            })
            .collect();
        let h = plan_header(9, 1, segs.len());
        let bytes = postcard::to_stdvec(&PlanFrameRef {
            header: h,
            segments: &segs,
        })
        .unwrap();
        let back: PlanFrame = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(back.header, h);
        assert_eq!(back.segments.len(), 5);
        assert_eq!(back.segments[3].0.t0, 3.0);
        assert!(back.segments[3].0.speed.is_nan());
    }

    #[test]
    fn replication_renumbers_and_truncates() {
        let src = PlanSource {
            preset: "x",
            seed: 0,
            method: "disg",
            uavs: 3,
            flying_uavs: 2,
            segments: vec![
                SegmentMsg {
                    uav: 0,
                    ..Default::default()
                },
                SegmentMsg {
                    uav: 2,
                    ..Default::default()
                },
            ],
        };
        let r = replicate(&src, 7);
        let uavs: Vec<u32> = r.iter().map(|s| s.uav).collect();
        assert_eq!(uavs, vec![0, 2, 3, 5, 6]);
    }
}
