//! `fortune replay`: a mission record in the operator's web page, with a
//! time slider. The fleet's positions at each boundary come from the
//! record's realised trajectories through the executor that flew them
//! (`Fleet::state`), so a replay shows what the live view showed.

use crate::{bad, load_scenario, read_text};
use anyhow::Result;
use clap::Args;
use fortune_fleet::Fleet;
use fortune_fleet::mission::{MISSION_SCHEMA, MISSION_VERSION};
use fortune_model::Scenario;
use fortune_model::evaluate::TaskOutcome;
use fortune_model::plan::{Plan, Segment};
use fortune_view::page::{
    AlertView, DecisionView, FinalView, FrameView, MapView, ReplayView, UavView,
};
use fortune_view::progress::{eco_by_slot, so_far};
use serde::Deserialize;
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Args)]
pub struct ReplayArgs {
    /// Mission record (JSON) from `fortune mission -o` or `fortune up -o`.
    pub record: PathBuf,
    /// The scenario file the mission ran on (the record names it only).
    #[arg(long, value_name = "FILE")]
    pub scenario: PathBuf,
    /// Serve the page on PORT or ADDR:PORT (loopback only unless
    /// --http-allow-remote; port 0: any free port, printed on stdout).
    #[arg(long, value_name = "ADDR:PORT", default_value = "127.0.0.1:8080")]
    pub http: String,
    /// Serve on a non-loopback address (the page has no authentication).
    #[arg(long)]
    pub http_allow_remote: bool,
    /// Stop after this many seconds (default: until interrupted).
    #[arg(long, value_name = "S")]
    pub max_s: Option<f64>,
}

/// The parts of a record the replay reads. Alerts are read as JSON: the
/// decision is flattened into them (see docs/mission-record.md).
#[derive(Deserialize)]
struct Record {
    schema: String,
    version: u32,
    scenario: String,
    metrics: Metrics,
    alerts: Vec<Value>,
    tasks: Vec<TaskOutcome>,
    realised: Plan,
    #[serde(default)]
    timings: Option<Timings>,
}

#[derive(Deserialize)]
struct Metrics {
    off_f2: f64,
    f3tsr: Option<f64>,
    prc_nr: f64,
    r_plus: f64,
    r_minus: f64,
    violations: usize,
    alerts: usize,
    accepted: usize,
}

#[derive(Deserialize)]
struct Timings {
    #[serde(default)]
    decisions: Vec<DecisionTiming>,
}

#[derive(Deserialize)]
struct DecisionTiming {
    alert: u32,
    compute_us: f64,
}

pub fn run(a: ReplayArgs) -> Result<ExitCode> {
    let sc = load_scenario(&a.scenario)?;
    let rec = read_record(&a.record)?;
    if rec.scenario != sc.name {
        return Err(bad(format!(
            "{} is a record of scenario '{}', but {} is scenario '{}'",
            a.record.display(),
            rec.scenario,
            a.scenario.display(),
            sc.name
        )));
    }
    let view = replay_view(&sc, &rec).map_err(|e| bad(format!("{}: {e}", a.record.display())))?;
    let addr =
        fortune_view::parse_addr(&a.http, a.http_allow_remote).map_err(|e| bad(e.to_string()))?;
    let map = MapView::new(&sc, "replay");
    let server = fortune_view::serve(addr, &map, fortune_view::Source::Replay(Box::new(view)))?;
    println!("fortune replay: web view on http://{}/", server.addr);
    let start = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(200));
        if a.max_s.is_some_and(|m| start.elapsed().as_secs_f64() >= m) {
            return Ok(ExitCode::SUCCESS);
        }
    }
}

fn read_record(path: &Path) -> Result<Record> {
    let text = read_text(path, "mission record")?;
    let rec: Record = serde_json::from_str(&text)
        .map_err(|e| bad(format!("{}: not a mission record: {e}", path.display())))?;
    if rec.schema != MISSION_SCHEMA || rec.version == 0 || rec.version > MISSION_VERSION {
        return Err(bad(format!(
            "{}: schema '{}' version {}; this build reads '{MISSION_SCHEMA}' versions 1 to {MISSION_VERSION}",
            path.display(),
            rec.schema,
            rec.version
        )));
    }
    Ok(rec)
}

fn num(v: &Value, key: &str) -> Result<f64, String> {
    v[key]
        .as_f64()
        .ok_or_else(|| format!("alert record without a number '{key}': {v}"))
}

fn int(v: &Value, key: &str) -> Result<u32, String> {
    v[key]
        .as_u64()
        .and_then(|x| u32::try_from(x).ok())
        .ok_or_else(|| format!("alert record without an integer '{key}': {v}"))
}

/// The rejection code's name: a plain name, or `{"invalid": "out_of_map"}`
/// for the alert checks.
fn code_name(code: &Value) -> String {
    match code {
        Value::String(s) => s.clone(),
        Value::Object(m) => m
            .values()
            .next()
            .and_then(Value::as_str)
            .unwrap_or("unknown")
            .to_string(),
        _ => "unknown".into(),
    }
}

fn replay_view(sc: &Scenario, rec: &Record) -> Result<ReplayView, String> {
    let p = &sc.params;
    let mut segments: Vec<Vec<Segment>> = vec![Vec::new(); sc.uavs.len()];
    for up in &rec.realised.uavs {
        let s = segments.get_mut(up.uav.idx()).ok_or_else(|| {
            format!(
                "realised trajectories name UAV {}, the scenario has {}",
                up.uav.0,
                sc.uavs.len()
            )
        })?;
        *s = up.segments.clone();
    }
    let eco = eco_by_slot(p, &rec.realised);
    let fleet = Fleet::from_segments(sc, segments, p.t0);
    let frames = (p.t0..=p.slots)
        .map(|slot| FrameView {
            slot,
            phase: if slot == p.slots { "done" } else { "boundary" },
            uavs: fleet.state(slot).uavs.iter().map(UavView::from).collect(),
            metrics: so_far(p, &rec.tasks, &eco, slot),
        })
        .collect();
    let compute: HashMap<u32, f64> = rec
        .timings
        .iter()
        .flat_map(|t| &t.decisions)
        .map(|d| (d.alert, d.compute_us / 1e3))
        .collect();
    let mut alerts = Vec::new();
    let mut decisions = Vec::new();
    for v in &rec.alerts {
        let id = int(v, "alert")?;
        // Version 1 records have no position: the scenario's own alert of
        // that id, if it has one.
        let pos = match v.get("pos").and_then(Value::as_array) {
            Some(a) if a.len() == 3 => {
                let c = |i: usize| a[i].as_f64().ok_or(format!("alert {id}: bad pos"));
                Some([c(0)?, c(1)?, c(2)?])
            }
            _ => sc
                .alert(fortune_model::AlertId(id))
                .map(|a| [a.x, a.y, a.h]),
        };
        if let Some([x, y, h]) = pos {
            alerts.push(AlertView {
                id,
                x,
                y,
                h,
                start: int(v, "start")?,
                end: int(v, "end")?,
                data_mbit: num(v, "data_mbit")?,
                reward: num(v, "reward")?,
            });
        }
        let accepted = v["decision"] == "accepted";
        decisions.push(DecisionView {
            alert: id,
            slot: int(v, "slot")?,
            accepted,
            reason: if accepted {
                "accepted".into()
            } else {
                code_name(&v["code"])
            },
            group: v["group"]
                .as_array()
                .map(|g| {
                    g.iter()
                        .filter_map(|u| u.as_u64())
                        .map(|u| u as u32)
                        .collect()
                })
                .unwrap_or_default(),
            delta_j: v["delta_j"].as_f64(),
            latency_ms: None,
            compute_ms: compute.get(&id).copied(),
        });
    }
    let m = &rec.metrics;
    Ok(ReplayView {
        frames,
        alerts,
        decisions,
        final_: FinalView {
            prc_nr: m.prc_nr,
            off_f2: m.off_f2,
            f3tsr: m.f3tsr,
            r_plus: m.r_plus,
            r_minus: m.r_minus,
            alerts: m.alerts,
            accepted: m.accepted,
            violations: Some(m.violations),
        },
    })
}
