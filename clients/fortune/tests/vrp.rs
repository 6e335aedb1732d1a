//! `fortune vrp`: reduce → export → import round trip through the real
//! binary. Routes are made by hand from the exported instance (its travel
//! times and windows), so the test needs no external solver.

use fortune_model::Scenario;
use fortune_model::plan::{Plan, SegmentKind};
use serde_json::{Value, json};
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "fortune-vrp-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
    fn arg(&self, name: &str) -> String {
        self.0.join(name).to_str().unwrap().to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[derive(Debug)]
struct Run {
    code: i32,
    stdout: String,
    stderr: String,
}

fn fortune(args: &[&str]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_fortune"))
        .args(args)
        .output()
        .expect("the fortune binary runs");
    Run {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn ok(args: &[&str]) -> Run {
    let r = fortune(args);
    assert_eq!(r.code, 0, "fortune {args:?}: {r:?}");
    r
}

fn read_json(path: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A reduced scenario and its instance in `d`.
fn reduced(d: &TempDir, tasks: &str, uavs: &str) -> (Scenario, Value) {
    ok(&[
        "vrp",
        "reduce",
        "--preset",
        "stress",
        "--tasks",
        tasks,
        "--uavs",
        uavs,
        "--seed",
        "3",
        "--out",
        &d.arg("sc.json"),
    ]);
    ok(&[
        "vrp",
        "export",
        &d.arg("sc.json"),
        "--out",
        &d.arg("inst.json"),
    ]);
    let sc = Scenario::from_json(&std::fs::read_to_string(d.arg("sc.json")).unwrap()).unwrap();
    (sc, read_json(&d.arg("inst.json")))
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap()
}

/// A vehicle and the clients it visits, in order.
type Route = (usize, Vec<usize>);

/// Greedy routes on the instance's own terms: each vehicle in turn takes
/// the earliest-starting client it can still serve after its last one and
/// land in time. Returns the routes and each served client's start, ticks.
fn greedy_routes(inst: &Value, per_vehicle: usize) -> (Vec<Route>, Vec<(usize, u64)>) {
    let nd = inst["depots"].as_array().unwrap().len();
    let clients = inst["clients"].as_array().unwrap();
    let dur = |a: usize, b: usize| u(&inst["duration"][a][b]);
    let (t0, horizon) = (u(&inst["t0"]), u(&inst["horizon"]));
    let mut taken = vec![false; clients.len()];
    let mut routes = Vec::new();
    let mut starts = Vec::new();
    for (v, veh) in inst["vehicles"].as_array().unwrap().iter().enumerate() {
        let (sd, ed) = (
            u(&veh["start_depot"]) as usize,
            u(&veh["end_depot"]) as usize,
        );
        let (mut here, mut free, mut seq) = (sd, None::<u64>, Vec::new());
        while seq.len() < per_vehicle {
            let best = (0..clients.len())
                .filter(|&c| !taken[c])
                .filter_map(|c| {
                    let cl = &clients[c];
                    let arrive = match free {
                        None => (t0 + dur(here, nd + c)).max(u(&cl["tw_early"])),
                        Some(f) => f + dur(here, nd + c),
                    };
                    let first = arrive.max(u(&cl["tw_early"]));
                    let done = first + u(&cl["service"]);
                    (first <= u(&cl["tw_late"]) && done + dur(nd + c, ed) <= horizon)
                        .then_some((first, c, done))
                })
                .min();
            let Some((first, c, done)) = best else { break };
            taken[c] = true;
            seq.push(c);
            starts.push((c, first));
            here = nd + c;
            free = Some(done);
        }
        routes.push((v, seq));
    }
    (routes, starts)
}

fn solution(routes: &[Route]) -> Value {
    json!({ "routes": routes.iter().map(|(v, cs)| json!({"vehicle": v, "clients": cs})).collect::<Vec<_>>() })
}

#[test]
fn reduced_scenario_is_valid_and_expressible() {
    let d = TempDir::new("reduce");
    let (sc, inst) = reduced(&d, "15", "3");
    ok(&["scenario", "check", &d.arg("sc.json")]);
    assert_eq!(sc.n_offline_tasks(), 15);
    assert_eq!(sc.uavs.len(), 3);
    assert!(sc.buildings.is_empty() && sc.alerts.is_empty());
    let tick = u(&inst["ticks_per_slot"]);
    assert_eq!(tick, 600);
    let tasks = sc.offline_tasks();
    let clients = inst["clients"].as_array().unwrap();
    // Every kept task can be completed, so every one is a client.
    assert_eq!(clients.len(), 15, "{}", inst["unservable"]);
    for c in clients {
        let t = &tasks[u(&c["task"]) as usize];
        let n = (t.data.0 / sc.uavs[0].data_rate_mbit).ceil() as u64;
        assert_eq!(u(&c["service"]), n * tick);
        assert_eq!(u(&c["tw_early"]), t.start.0 as u64 * tick);
        // Collection started at tw_late ends with the window's last slot.
        assert_eq!(u(&c["tw_late"]) / tick + n - 1, t.end.0 as u64);
        assert_eq!(u(&c["prize"]), (t.reward * 1000.0).round() as u64);
    }
    assert_eq!(u(&inst["horizon"]), sc.params.slots as u64 * tick);
    // Same seed ⇒ same scenario.
    let again = TempDir::new("reduce2");
    let (sc2, _) = reduced(&again, "15", "3");
    assert_eq!(sc, sc2);
}

#[test]
fn hand_made_routes_import_into_a_valid_plan_on_the_instance_schedule() {
    let d = TempDir::new("import");
    let (sc, inst) = reduced(&d, "20", "3");
    let (routes, starts) = greedy_routes(&inst, 4);
    assert!(
        starts.len() >= 6,
        "the greedy serves {} clients",
        starts.len()
    );
    std::fs::write(d.arg("sol.json"), solution(&routes).to_string()).unwrap();
    let r = ok(&[
        "vrp",
        "import",
        &d.arg("inst.json"),
        &d.arg("sol.json"),
        "--scenario",
        &d.arg("sc.json"),
        "--out",
        &d.arg("plan.json"),
        "--json",
    ]);
    ok(&[
        "validate",
        "--scenario",
        &d.arg("sc.json"),
        "--plan",
        &d.arg("plan.json"),
    ]);
    let rep: Value = serde_json::from_str(&r.stdout).unwrap();
    let clients = inst["clients"].as_array().unwrap();
    let want: f64 = starts
        .iter()
        .map(|&(c, _)| clients[c]["reward"].as_f64().unwrap())
        .sum();
    assert!(
        (rep["r_net"].as_f64().unwrap() - want).abs() < 1e-9,
        "{rep}"
    );
    assert_eq!(rep["completed"], starts.len());
    let ev: Value = serde_json::from_str(
        &ok(&[
            "evaluate",
            "--scenario",
            &d.arg("sc.json"),
            "--plan",
            &d.arg("plan.json"),
            "--json",
        ])
        .stdout,
    )
    .unwrap();
    assert!((ev["r_net"].as_f64().unwrap() - want).abs() < 1e-9);
    // The plan collects exactly when the instance says: its travel times are
    // the ones the plan flies.
    let plan: Plan =
        serde_json::from_str(&std::fs::read_to_string(d.arg("plan.json")).unwrap()).unwrap();
    let tick = u(&inst["ticks_per_slot"]) as f64;
    let dt = sc.params.dt_s;
    let tasks = sc.offline_tasks();
    for &(c, first) in &starts {
        let t = &tasks[u(&clients[c]["task"]) as usize];
        let seg = plan
            .uavs
            .iter()
            .flat_map(|p| &p.segments)
            .find(|s| {
                s.kind == SegmentKind::Collect
                    && s.target == Some(t.target)
                    && (s.t0 / dt).round() >= t.start.0 as f64
                    && (s.t0 / dt).round() <= t.end.0 as f64
            })
            .unwrap_or_else(|| panic!("no collection for client {c}"));
        assert_eq!((seg.t0 / dt).round(), first as f64 / tick, "client {c}");
    }
}

fn import_err(d: &TempDir, sol: Value) -> Run {
    std::fs::write(d.arg("bad.json"), sol.to_string()).unwrap();
    let r = fortune(&[
        "vrp",
        "import",
        &d.arg("inst.json"),
        &d.arg("bad.json"),
        "--scenario",
        &d.arg("sc.json"),
        "--out",
        &d.arg("bad-plan.json"),
    ]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(
        !std::path::Path::new(&d.arg("bad-plan.json")).exists(),
        "no plan is written for refused routes"
    );
    r
}

#[test]
fn infeasible_routes_are_refused_with_exit_2() {
    let d = TempDir::new("refuse");
    let (_, inst) = reduced(&d, "20", "3");
    let clients = inst["clients"].as_array().unwrap();
    // The client whose window closes last, then the one that closes first:
    // the second window is over by the time the first collection ends.
    let by_late = |c: &usize| u(&clients[*c]["tw_late"]);
    let late = (0..clients.len()).max_by_key(by_late).unwrap();
    let early = (0..clients.len()).min_by_key(by_late).unwrap();
    assert!(
        u(&clients[late]["tw_early"]) + u(&clients[late]["service"])
            > u(&clients[early]["tw_late"])
    );
    let r = import_err(
        &d,
        json!({"routes": [{"vehicle": 0, "clients": [late, early]}]}),
    );
    assert!(
        r.stderr.contains("cannot complete task")
            && r.stderr
                .contains(&format!("task {}", u(&clients[early]["task"]))),
        "{r:?}"
    );
    // A client vehicle 0 can serve, served once more by vehicle 1.
    let (routes, _) = greedy_routes(&inst, 1);
    let c = routes[0].1[0];
    let r = import_err(
        &d,
        json!({"routes": [{"vehicle": 0, "clients": [c]}, {"vehicle": 1, "clients": [c]}]}),
    );
    assert!(r.stderr.contains("already served"), "{r:?}");
    let r = import_err(&d, json!({"routes": [{"vehicle": 9, "clients": []}]}));
    assert!(r.stderr.contains("routes[0].vehicle = 9"), "{r:?}");
    let r = import_err(
        &d,
        json!({"routes": [{"vehicle": 0, "clients": [clients.len()]}]}),
    );
    assert!(r.stderr.contains("routes[0].clients[0]"), "{r:?}");
    let r = import_err(&d, json!({"paths": []}));
    assert!(r.stderr.contains("invalid solution"), "{r:?}");
}

#[test]
fn export_refuses_a_scenario_the_vrp_cannot_express() {
    let d = TempDir::new("export");
    ok(&[
        "scenario",
        "--preset",
        "s1",
        "--seed",
        "1",
        "--out",
        &d.arg("s1.json"),
    ]);
    let r = fortune(&[
        "vrp",
        "export",
        &d.arg("s1.json"),
        "--out",
        &d.arg("i.json"),
    ]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("params.delta_r"), "{r:?}");
    let r = fortune(&[
        "vrp",
        "reduce",
        "--preset",
        "s1",
        "--tasks",
        "0",
        "--uavs",
        "2",
        "--out",
        &d.arg("x.json"),
    ]);
    assert_eq!(r.code, 2, "{r:?}");
}

#[test]
fn decode_runs_the_es2a_decoder_on_a_task_order() {
    let d = TempDir::new("decode");
    let (_, inst) = reduced(&d, "12", "3");
    let (_, starts) = greedy_routes(&inst, 3);
    let clients = inst["clients"].as_array().unwrap();
    let order: Vec<u64> = starts
        .iter()
        .map(|&(c, _)| u(&clients[c]["task"]))
        .collect();
    std::fs::write(d.arg("order.json"), json!({ "tasks": order }).to_string()).unwrap();
    let r = ok(&[
        "vrp",
        "decode",
        "--scenario",
        &d.arg("sc.json"),
        "--order",
        &d.arg("order.json"),
        "--json",
    ]);
    let rep: Value = serde_json::from_str(&r.stdout).unwrap();
    assert_eq!(rep["violations"], 0);
    assert_eq!(rep["listed"], order.len());
    assert!(rep["r_net"].as_f64().unwrap() > 0.0);
    assert!(rep.get("same_uav").is_none(), "{rep}");
    // With the known plan's UAVs the report counts the agreeing ones.
    let uavs = vec![0; order.len()];
    std::fs::write(
        d.arg("order.json"),
        json!({ "tasks": order, "uavs": uavs }).to_string(),
    )
    .unwrap();
    let rep: Value = serde_json::from_str(
        &ok(&[
            "vrp",
            "decode",
            "--scenario",
            &d.arg("sc.json"),
            "--order",
            &d.arg("order.json"),
            "--json",
        ])
        .stdout,
    )
    .unwrap();
    assert!(
        rep["same_uav"].as_u64().unwrap() <= order.len() as u64,
        "{rep}"
    );
    std::fs::write(
        d.arg("order.json"),
        json!({ "tasks": order, "uavs": [0] }).to_string(),
    )
    .unwrap();
    let r = fortune(&[
        "vrp",
        "decode",
        "--scenario",
        &d.arg("sc.json"),
        "--order",
        &d.arg("order.json"),
    ]);
    assert_eq!(r.code, 2, "{r:?}");
    std::fs::write(d.arg("order.json"), json!({ "tasks": [0, 0] }).to_string()).unwrap();
    let r = fortune(&[
        "vrp",
        "decode",
        "--scenario",
        &d.arg("sc.json"),
        "--order",
        &d.arg("order.json"),
    ]);
    assert_eq!(r.code, 2, "{r:?}");
}
