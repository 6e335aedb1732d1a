//! The services as real processes over iceoryx2 (SPEC §5): `fortune up`
//! against the in-process `fortune mission`, a killed adjuster, fleet and
//! planner, a 10 000-alert open-loop burst, and malformed alerts on the
//! wire.
//!
//! Every test runs on a deployment of its own (unique iceoryx2 root and
//! prefix) and under a watchdog, so tests run in parallel and a hang fails
//! instead of blocking CI. The service binaries are built by `cargo test
//! --workspace` next to `fortune` (they belong to workspace members with
//! integration tests).

mod common;

use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The in-process mission with the same inputs, for comparison.
fn in_process(tmp: &Tmp, sc: &Path, alerts: Option<&Path>, tag: &str) -> Value {
    let rec = tmp.path(&format!("inproc-{tag}.json"));
    let mut args = vec![
        "mission",
        "--scenario",
        sc.to_str().unwrap(),
        "--offline",
        "es2a",
        "--online",
        "greedy",
        "--seed",
        "1",
        "--forecast",
        "oracle",
        "-o",
        rec.to_str().unwrap(),
        "--json",
    ];
    if let Some(a) = alerts {
        args.extend(["--alerts", a.to_str().unwrap()]);
    }
    run_ok(fortune(&args), Duration::from_secs(120), "fortune mission");
    record_without_timings(&rec)
}

/// The closed loop of the city tests: re-plans every 5 slots on 8 sampled
/// realisations, small budgets so that a mission takes seconds.
const LOOP_ARGS: [&str; 14] = [
    "--offline",
    "fortune",
    "--online",
    "greedy",
    "--seed",
    "3",
    "--budget",
    "1500",
    "--samples",
    "8",
    "--replan-every",
    "5",
    "--replan-budget",
    "150",
];

/// The city scenario of seed 2, written into `tmp`.
fn city(tmp: &Tmp) -> PathBuf {
    let sc = tmp.path("city.json");
    run_ok(
        fortune(&[
            "scenario",
            "--preset",
            "city",
            "--seed",
            "2",
            "-o",
            sc.to_str().unwrap(),
        ]),
        Duration::from_secs(60),
        "fortune scenario",
    );
    sc
}

/// The city scenario (seed 2) and the in-process closed-loop record on it.
fn city_closed_loop(tmp: &Tmp) -> (PathBuf, Value) {
    city_closed_loop_with(tmp, &[])
}

/// [`city_closed_loop`] with `extra` arguments to `fortune mission`.
fn city_closed_loop_with(tmp: &Tmp, extra: &[&str]) -> (PathBuf, Value) {
    let sc = city(tmp);
    let sc_s = sc.to_str().unwrap();
    let rec = tmp.path("inproc.json");
    let mut args = vec!["mission", "--scenario", sc_s];
    args.extend(LOOP_ARGS);
    args.extend(extra);
    args.extend(["-o", rec.to_str().unwrap(), "--json"]);
    run_ok(fortune(&args), Duration::from_secs(300), "fortune mission");
    (sc, record_without_timings(&rec))
}

/// `fortune up` on the closed-loop city mission of [`city_closed_loop`], in
/// lock-step, writing its record to `rec`.
fn loop_up_args<'a>(sc: &'a Path, dep: &'a str, rec: &'a Path) -> Vec<&'a str> {
    let mut args = vec!["up", "--scenario", sc.to_str().unwrap()];
    args.extend(LOOP_ARGS);
    args.extend(["--deployment", dep, "-o", rec.to_str().unwrap()]);
    args.extend(["--json", "--lockstep"]);
    args
}

fn up_args<'a>(sc: &'a str, dep: &'a str, rec: &'a str) -> Vec<&'a str> {
    vec![
        "up",
        "--scenario",
        sc,
        "--offline",
        "es2a",
        "--online",
        "greedy",
        "--seed",
        "1",
        "--forecast",
        "oracle",
        "--deployment",
        dep,
        "-o",
        rec,
        "--json",
    ]
}

#[test]
fn up_in_lockstep_writes_the_same_record_as_the_in_process_mission() {
    require_bins();
    let tmp = Tmp::new("e2e");
    let sc = s1(&tmp);
    let alerts = alert_file();
    let rec = tmp.path("up.json");
    let dep = deployment("e2e");
    let mut args = up_args(sc.to_str().unwrap(), &dep, rec.to_str().unwrap());
    args.extend(["--lockstep", "--alerts", alerts.to_str().unwrap()]);
    let out = run_ok(fortune(&args), Duration::from_secs(180), "fortune up");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["clock"], "lockstep");
    assert_eq!(v["inject"]["missing"], 0);
    assert_eq!(v["inject"]["duplicates"], 0);
    assert_eq!(v["inject"]["sent"], 34);
    let inproc = in_process(&tmp, &sc, Some(&alerts), "e2e");
    let up = record_without_timings(&rec);
    assert_eq!(up["metrics"], inproc["metrics"]);
    assert_eq!(
        up, inproc,
        "the process deployment and the in-process mission differ"
    );
    // The file's alerts were renumbered in id order and all decided.
    assert_eq!(up["metrics"]["alerts"], 34);
    // Nothing of the deployment is left in shared memory.
    let leftovers = shm_leftovers(&dep);
    assert!(leftovers.is_empty(), "left in /dev/shm: {leftovers:?}");
}

/// The closed loop (issue 12) as processes: the injector replays the
/// mission day's counts (with one malformed count of each kind first), the
/// forecaster re-forecasts at every counted step, the planner re-plans at
/// every fifth slot from its replica of the mission, the adjuster and the
/// fleet adopt each re-plan at its boundary — and the record equals the
/// in-process `fortune mission --replan-every 5` with the same inputs.
#[test]
fn a_closed_loop_in_lockstep_writes_the_same_record_as_the_in_process_mission() {
    require_bins();
    let tmp = Tmp::new("closed");
    let (sc, inproc) = city_closed_loop(&tmp);
    let replans = inproc["replans"].as_array().map_or(0, Vec::len);
    assert!(
        replans >= 20,
        "the in-process loop re-planned {replans} times"
    );

    let rec = tmp.path("up.json");
    let dep = deployment("closed");
    // The operator's live view beside it: its figures must follow the
    // re-plans too.
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let monitor = Command::new(bin_dir().join("fortune-monitor"))
        .args(["--deployment", &dep, "--scenario", sc.to_str().unwrap()])
        .args(["--http", &addr, "--max-s", "600"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let monitor = KillOnDrop(monitor);
    let mut args = loop_up_args(&sc, &dep, &rec);
    args.push("--probe-bad-observations");
    let (code, out, err) = up_watched(&args, "fortune up");
    assert_eq!(code, 0, "fortune up failed:\n{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["inject"]["missing"], 0);
    assert_eq!(v["inject"]["duplicates"], 0);
    assert!(
        v["inject"]["observations_sent"].as_u64().unwrap() > 0,
        "{v}"
    );
    assert_eq!(v["inject"]["bad_observations_sent"], 5);
    // Every malformed count was refused, with its reason in the log.
    assert_eq!(
        err.matches("fortune/observations: refused").count(),
        5,
        "{err}"
    );
    for why in [
        "not a finite number",
        "negative",
        "not in the scenario",
        "out of order",
        "another scenario",
    ] {
        assert!(
            err.contains(why),
            "no refusal for '{why}' in the log:\n{err}"
        );
    }
    assert!(
        !err.contains("the replica"),
        "the planner's replica diverged:\n{err}"
    );
    let up = record_without_timings(&rec);
    assert_eq!(up["replans"], inproc["replans"]);
    assert_eq!(up["metrics"], inproc["metrics"]);
    assert_eq!(
        up, inproc,
        "the closed loop as processes and in process differ"
    );
    let events = sse_history(port);
    let page: Vec<f64> = events
        .lines()
        .filter_map(|l| l.strip_prefix("data:"))
        .filter_map(|d| serde_json::from_str::<Value>(d.trim()).ok())
        .filter_map(|v| find_prc_nr(&v))
        .collect();
    assert!(
        !page.is_empty(),
        "no final figures from the live view:\n{events}"
    );
    assert_eq!(
        page.last().copied(),
        up["metrics"]["prc_nr"].as_f64(),
        "the live view's final PrcNR is not the record's"
    );
    // P(active) from the forecaster's 8 sampled window sets: a share of
    // them for every Type-II PoI and slot, somewhere uncertain.
    let scenario: Value = serde_json::from_str(&std::fs::read_to_string(&sc).unwrap()).unwrap();
    let slots = scenario["params"]["slots"].as_u64().unwrap() as usize;
    let type_ii: Vec<String> = scenario["pois"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["kind"] == "TypeII" || p["kind"] == "II")
        .map(|p| p["id"].to_string())
        .collect();
    assert!(!type_ii.is_empty());
    let p_active: Vec<Value> = events
        .lines()
        .filter_map(|l| l.strip_prefix("data:"))
        .filter_map(|d| serde_json::from_str::<Value>(d.trim()).ok())
        .filter(|v| v["type"] == "windows")
        .map(|v| v["p_active"].clone())
        .collect();
    // Each revision: a share for every Type-II PoI and slot. Uncertain
    // somewhere before the counts come in (the last revision has seen the
    // whole day).
    assert!(!p_active.is_empty(), "no windows in the live view");
    let mut uncertain = 0;
    for rev in &p_active {
        for id in &type_ii {
            let p = rev[id.as_str()]
                .as_array()
                .unwrap_or_else(|| panic!("no P(active) for PoI {id}"));
            assert_eq!(p.len(), slots);
            for x in p {
                let x = x.as_f64().unwrap();
                assert!((0.0..=1.0).contains(&x) && (x * 8.0).fract() == 0.0, "{x}");
                uncertain += usize::from(x > 0.0 && x < 1.0);
            }
        }
    }
    assert!(uncertain > 0, "P(active) is 0 or 1 everywhere");
    drop(monitor);
}

/// The rule a real-time closed loop follows, replayed in lock-step: a
/// re-plan made on the counts seen at boundary b takes effect at b + 1,
/// made from the fleet as it is there, and the alerts of b + 1 are decided
/// on it (`--replan-lag 1`). The services give the in-process record.
#[test]
fn a_closed_loop_with_a_one_slot_lag_in_lockstep_writes_the_same_record_as_in_process() {
    require_bins();
    let tmp = Tmp::new("closed-lag");
    let (sc, inproc) = city_closed_loop_with(&tmp, &["--replan-lag", "1"]);
    let (_, lag0) = city_closed_loop(&tmp);
    let slots = replan_slots(&inproc);
    assert!(slots.len() >= 20, "{slots:?}");
    // Each lands one slot after the boundary it was due at.
    assert!(slots.iter().all(|b| b % 5 == 1), "{slots:?}");
    assert_ne!(inproc["replans"], lag0["replans"]);

    let rec = tmp.path("up.json");
    let dep = deployment("closed-lag");
    let mut args = loop_up_args(&sc, &dep, &rec);
    args.extend(["--replan-lag", "1"]);
    let (code, _, err) = up_watched(&args, "fortune up");
    assert_eq!(code, 0, "fortune up failed:\n{err}");
    assert!(!err.contains("the replica"), "the replica diverged:\n{err}");
    let up = record_without_timings(&rec);
    assert_eq!(up["replans"], inproc["replans"]);
    assert_eq!(up, inproc, "lag 1: the processes and in process differ");
}

/// The closed loop in real time: the fleet flies on while the forecaster
/// and the planner work, each re-plan (capped in wall-clock) lands one slot
/// after it is due, and the adjuster and the fleet adopt every one of them
/// at that boundary: as many as in process, and no alert is lost.
#[test]
fn a_closed_loop_in_real_time_adopts_every_replan_one_slot_after_it_is_due() {
    require_bins();
    let tmp = Tmp::new("closed-rt");
    let (sc, inproc) = city_closed_loop_with(&tmp, &["--replan-lag", "1"]);
    let want = inproc["replans"].as_array().unwrap().len();
    let alerts = tmp.path("dense.jsonl");
    dense_alerts(&sc, &alerts, 3);
    let rec = tmp.path("up.json");
    let dep = deployment("closed-rt");
    let mut args = vec!["up", "--scenario", sc.to_str().unwrap()];
    args.extend(LOOP_ARGS);
    // 250 ms slots: a re-plan gets 83 ms of wall-clock. Alerts due at
    // every boundary (the scenario's, three a slot) go out as it opens,
    // before its re-plan is there if it is a landing one: they must wait
    // for it.
    args.extend(["--realtime", "--speedup", "240"]);
    args.extend(["--alerts", alerts.to_str().unwrap()]);
    args.extend(["--deployment", &dep, "-o", rec.to_str().unwrap(), "--json"]);
    let (code, out, err) = up_watched(&args, "fortune up --realtime");
    assert_eq!(code, 0, "fortune up failed:\n{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["inject"]["missing"], 0, "{v}");
    assert_eq!(v["inject"]["duplicates"], 0, "{v}");
    assert!(
        v["inject"]["observations_sent"].as_u64().unwrap() > 0,
        "{v}"
    );
    for bad in [
        "the replica",
        "re-plan not adopted",
        "flying on without it",
        "did not confirm",
    ] {
        assert!(!err.contains(bad), "'{bad}' in the log:\n{err}");
    }
    let up = record_without_timings(&rec);
    let got = replan_slots(&up);
    assert_eq!(got.len(), want, "re-plans adopted by the fleet: {got:?}");
    assert_eq!(got, replan_slots(&inproc));
    assert_eq!(
        up["metrics"]["violations"], 0,
        "the realised trajectories break a constraint: {}",
        up["metrics"]
    );
    // No re-plan dropped an accepted alert: each one was flown.
    assert!(up["metrics"]["accepted"].as_u64().unwrap() > 0);
    assert_eq!(
        up["metrics"]["accepted"], up["metrics"]["completed_type_iii"],
        "{}",
        up["metrics"]
    );
}

/// Real time: take-off is closed like a lock-step boundary, so the alerts
/// due at take-off are decided at t0: the fleet's clock waited for the
/// adjuster to have the plan and those alerts (it used to start on its
/// own, and a dozen of them were decided 1–3 slots late).
#[test]
fn in_real_time_the_take_off_alerts_are_decided_at_take_off() {
    require_bins();
    let tmp = Tmp::new("takeoff-rt");
    let sc = city(&tmp);
    let sc_s = sc.to_str().unwrap();
    let rec = tmp.path("up.json");
    let dep = deployment("takeoff-rt");
    let mut args = up_args(sc_s, &dep, rec.to_str().unwrap());
    args.extend(["--realtime", "--speedup", "240"]);
    let (code, out, err) = up_watched(&args, "fortune up --realtime");
    assert_eq!(code, 0, "fortune up failed:\n{err}");
    assert!(!err.contains("no injector closed take-off"), "{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["inject"]["missing"], 0, "{v}");
    let scenario: Value = serde_json::from_str(&std::fs::read_to_string(&sc).unwrap()).unwrap();
    let t0 = scenario["params"]["t0"].as_u64().unwrap();
    let record: Value = serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    let take_off: Vec<(u64, u64)> = record["alerts"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["start"].as_u64().unwrap() <= t0)
        .map(|a| (a["alert"].as_u64().unwrap(), a["slot"].as_u64().unwrap()))
        .collect();
    assert!(take_off.len() >= 5, "{take_off:?}");
    let late: Vec<_> = take_off.iter().filter(|(_, s)| *s != t0).collect();
    assert!(
        late.is_empty(),
        "decided after take-off t0 = {t0}: {late:?}"
    );
}

/// Real time with no injector: take-off waits `--take-off-wait-ms` for a
/// close that never comes, then the clock starts anyway, says so, and the
/// mission is flown.
#[test]
fn in_real_time_without_an_injector_the_clock_starts_after_the_take_off_wait() {
    require_bins();
    let tmp = Tmp::new("takeoff-none");
    let sc = s1(&tmp);
    let rec = tmp.path("up.json");
    let dep = deployment("takeoff-none");
    let mut args = up_args(sc.to_str().unwrap(), &dep, rec.to_str().unwrap());
    args.extend(["--realtime", "--speedup", "2000", "--no-inject"]);
    args.extend(["--linger-s", "0.2"]);
    let t = Instant::now();
    let (code, _, err) = up_watched(&args, "fortune up --realtime --no-inject");
    assert_eq!(code, 0, "fortune up failed:\n{err}");
    assert!(err.contains("no injector closed take-off"), "{err}");
    assert!(t.elapsed() >= Duration::from_secs(5), "{:?}", t.elapsed());
    let record: Value = serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    assert_eq!(record["alerts"].as_array().unwrap().len(), 0);
    assert_eq!(record["metrics"]["violations"], 0);
}

/// Run `fortune` with `args` under a 10-minute watchdog: exit code,
/// stdout, stderr.
fn up_watched(args: &[&str], what: &str) -> (i32, String, String) {
    let mut c = fortune(args);
    c.stdout(Stdio::piped()).stderr(Stdio::piped());
    wait_with_watchdog(c.spawn().unwrap(), Duration::from_secs(600), what)
}

/// The boundaries a mission record's re-plans were adopted at.
fn replan_slots(rec: &Value) -> Vec<u64> {
    rec["replans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["slot"].as_u64().unwrap())
        .collect()
}

/// An alert file with `per_slot` alerts due at every boundary after
/// take-off: the scenario's alerts, cycled, each moved to its slot with its
/// window length.
fn dense_alerts(sc: &Path, out: &Path, per_slot: usize) {
    let v: Value = serde_json::from_str(&std::fs::read_to_string(sc).unwrap()).unwrap();
    let p = &v["params"];
    let (t0, slots) = (p["t0"].as_u64().unwrap(), p["slots"].as_u64().unwrap());
    let base = v["alerts"].as_array().unwrap();
    assert!(!base.is_empty());
    let mut lines = String::new();
    let mut k = 0;
    for s in t0 + 1..slots - 2 {
        for _ in 0..per_slot {
            let a = &base[k % base.len()];
            let len = a["end"].as_u64().unwrap() - a["start"].as_u64().unwrap();
            let line = serde_json::json!({
                "id": 1000 + k, "x": a["x"], "y": a["y"], "h": a["h"],
                "start": s, "end": (s + len).min(slots - 1),
                "data": a["data_mbit"], "reward": a["reward"],
            });
            lines.push_str(&format!("{line}\n"));
            k += 1;
        }
    }
    std::fs::write(out, lines).unwrap();
}

/// The `prc_nr` of a view event, wherever the event nests it.
fn find_prc_nr(v: &Value) -> Option<f64> {
    match v {
        Value::Object(m) => m
            .get("prc_nr")
            .and_then(Value::as_f64)
            .or_else(|| m.values().find_map(find_prc_nr)),
        _ => None,
    }
}

struct KillOnDrop(Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// What the view's event stream holds so far: its history comes first, so
/// two seconds of reading get every event of a finished mission.
fn sse_history(port: u16) -> String {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).expect("the view listens");
    s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    write!(
        s,
        "GET /api/events HTTP/1.1\r\nHost: 127.0.0.1\r\nAccept: text/event-stream\r\n\r\n"
    )
    .unwrap();
    let mut out = Vec::new();
    let mut buf = [0u8; 65536];
    let until = Instant::now() + Duration::from_secs(2);
    while Instant::now() < until {
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(_) => break,
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Kill `victim` with SIGKILL in the middle of a paced lock-step mission;
/// the mission must complete with every alert decided exactly once, and,
/// since the adjuster replays its journal deterministically, with the
/// record of an undisturbed run.
fn kill_mid_mission(victim: &str, tag: &str) {
    require_bins();
    let tmp = Tmp::new(tag);
    let sc = s1(&tmp);
    let rec = tmp.path("up.json");
    let dep = deployment(tag);
    let mut args = up_args(sc.to_str().unwrap(), &dep, rec.to_str().unwrap());
    // 60 slots × 60 ms: long enough to strike in the middle.
    args.extend(["--lockstep", "--pace-ms", "60"]);
    let v = kill_once(&args, &dep, victim, CLOSED, &|_| true, Duration::ZERO, None);
    let inproc = in_process(&tmp, &sc, None, tag);
    assert_eq!(record_without_timings(&rec), inproc);
    assert_eq!(v["restarts"][victim], 1);
}

/// Run `fortune up` with `args`, SIGKILL `victim` `delay` after the
/// adjuster closed a boundary that `at` picks (and 15 boundaries were
/// closed), and check that the supervisor restarted it and the mission
/// lost no alert; returns the supervisor's report.
/// The adjuster's journal line of a boundary it closed.
const CLOSED: (&str, &str) = ("adjust.journal", "{\"close\":{\"slot\":");
/// The fleet's journal line of a boundary it reached (synced before it
/// announces the boundary).
const REACHED: (&str, &str) = ("fleet.journal", "{\"advance\":{\"slot\":");

/// Run `fortune up`, kill `victim` once the 15th boundary of `trigger`
/// (journal file, line prefix) for which `at` holds is in that journal,
/// and check the mission completed with every alert decided once.
fn kill_once(
    args: &[&str],
    dep: &str,
    victim: &str,
    trigger: (&str, &str),
    at: &dyn Fn(u32) -> bool,
    delay: Duration,
    frozen: Option<Duration>,
) -> Value {
    let child = fortune(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let up_pid = child.id();
    let journal = std::env::temp_dir().join(format!("fortune-up-{dep}/{}", trigger.0));
    let t = Instant::now();
    let pid = loop {
        let text = std::fs::read_to_string(&journal).unwrap_or_default();
        let closes: Vec<u32> = text
            .lines()
            .filter_map(|l| l.strip_prefix(trigger.1))
            .filter_map(|r| r.trim_end_matches('}').parse().ok())
            .collect();
        if closes.len() >= 15
            && closes.last().is_some_and(|&c| at(c))
            && let Some(p) = child_pid(up_pid, victim)
        {
            std::thread::sleep(delay);
            break p;
        }
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "the mission never got going"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    if let Some(f) = frozen {
        // Stopped first: its peers go on and publish what it will have
        // missed when it dies.
        // SAFETY: signalling a process of this test.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGSTOP) }, 0);
        std::thread::sleep(f);
    }
    // SAFETY: signalling a process of this test.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let (code, out, err) = wait_with_watchdog(child, Duration::from_secs(240), "fortune up");
    assert_eq!(code, 0, "fortune up failed after the kill:\n{err}");
    assert!(
        err.contains(&format!("{victim} died (signal 9); restarting")),
        "the supervisor did not report the restart:\n{err}"
    );
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["inject"]["missing"], 0, "{}", v["inject"]);
    assert_eq!(v["inject"]["duplicates"], 0);
    assert_eq!(v["inject"]["decided"], v["inject"]["sent"]);
    v
}

/// Kill `victim` once in the default closed-loop mission (paced) when its
/// `trigger` journal line names a boundary `at` accepts (frozen first for
/// `frozen`); its successor resumes and the record is the in-process one.
fn resume_closed_loop(
    victim: &str,
    name: &str,
    trigger: (&str, &str),
    at: &dyn Fn(u32) -> bool,
    frozen: Option<Duration>,
) {
    require_bins();
    let tmp = Tmp::new(name);
    let (sc, inproc) = city_closed_loop(&tmp);
    let rec = tmp.path("up.json");
    let dep = deployment(name);
    let mut args = loop_up_args(&sc, &dep, &rec);
    args.extend(["--pace-ms", "60"]);
    let v = kill_once(&args, &dep, victim, trigger, at, Duration::ZERO, frozen);
    assert_eq!(v["restarts"][victim], 1);
    let up = record_without_timings(&rec);
    assert_eq!(up["replans"], inproc["replans"]);
    assert_eq!(up["metrics"], inproc["metrics"]);
    assert!(up == inproc, "the resumed closed loop's record differs");
}

/// The default mission re-plans in closed loop: a killed fleet resumes it
/// from its journal, hears the re-plans it missed from the topic's
/// history, and the record is the in-process one.
#[test]
fn a_killed_fleet_resumes_a_closed_loop_mission() {
    // The fleet reaches re-plan boundary b and waits there. Frozen then,
    // it misses the re-plan of b (made from the counts sent at b) and the
    // adjuster's answer; killed 400 ms later, its successor must hear the
    // re-plan from the topic's history or wait for it forever.
    let due = |b: u32| b.is_multiple_of(5);
    resume_closed_loop(
        "fortune-fleet",
        "killfleetloop",
        REACHED,
        &due,
        Some(Duration::from_millis(400)),
    );
}

/// A killed adjuster resumes a closed-loop mission: its journal holds the
/// windows of its first plan revision and the re-plans it adopted (the
/// decisions after them were made on their routes), and the re-plan of the
/// next boundary, published while it was down, comes from the topic's
/// history.
#[test]
fn a_killed_adjuster_resumes_a_closed_loop_mission() {
    // Killed as it closes the boundary before a due one: by then it has
    // adopted at least two re-plans, and the planner publishes the next
    // as soon as that close is out.
    let before_due = |b: u32| b % 5 == 4;
    resume_closed_loop("fortune-adjust", "killadjloop", CLOSED, &before_due, None);
}

/// A killed planner resumes a closed-loop mission: it re-makes the take-off
/// plan from the windows in its journal, replays the decisions and
/// re-plans journalled there into a new replica, and hears what it missed
/// from the topics' history, so its next re-plan is the in-process one.
#[test]
fn a_killed_planner_resumes_a_closed_loop_mission() {
    // Killed as the adjuster closes the boundary before a due one: the
    // done it then sends, which the re-plan waits for, goes out while the
    // planner is down.
    let before_due = |b: u32| b % 5 == 4;
    resume_closed_loop("fortune-plan", "killplanloop", CLOSED, &before_due, None);
}

#[test]
fn a_killed_adjuster_is_restarted_and_resumes_from_its_journal() {
    kill_mid_mission("fortune-adjust", "killadj");
}

#[test]
fn a_killed_fleet_is_restarted_and_resumes_from_its_journal() {
    kill_mid_mission("fortune-fleet", "killfleet");
}

#[test]
fn a_killed_planner_is_restarted_and_the_mission_completes() {
    kill_mid_mission("fortune-plan", "killplan");
}

/// Real time: the fleet and the adjuster killed while a Poisson stream
/// runs. What they missed while down comes from the topics' history (and
/// the injector's re-sends), so every alert any injector sent (its
/// `--alert-log`) is decided exactly once in the record.
#[test]
fn processes_killed_in_real_time_lose_no_alert_from_the_record() {
    require_bins();
    let tmp = Tmp::new("killrt");
    let sc = s1(&tmp);
    let rec = tmp.path("up.json");
    let log = tmp.path("alerts.jsonl");
    let dep = deployment("killrt");
    let mut args = up_args(sc.to_str().unwrap(), &dep, rec.to_str().unwrap());
    // 0.17 s per slot: a 16 s stream over most of the mission.
    args.extend(["--realtime", "--speedup", "350", "--rate", "100"]);
    args.extend(["--rate-duration-s", "16", "--alert-log"]);
    args.push(log.to_str().unwrap());
    let child = fortune(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let up_pid = child.id();
    let t = Instant::now();
    while child_pid(up_pid, "fortune-inject").is_none() {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "the mission never got going"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    for (after_s, victim) in [
        (3, "fortune-fleet"),
        (7, "fortune-adjust"),
        (11, "fortune-fleet"),
    ] {
        while t.elapsed() < Duration::from_secs(after_s) {
            std::thread::sleep(Duration::from_millis(20));
        }
        let pid = child_pid(up_pid, victim).unwrap_or_else(|| panic!("{victim} not running"));
        // SAFETY: signalling a process of this test.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
        std::thread::sleep(Duration::from_secs(1));
    }
    let (code, out, err) = wait_with_watchdog(child, Duration::from_secs(240), "fortune up");
    assert_eq!(code, 0, "fortune up failed after the kills:\n{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["restarts"]["fortune-fleet"], 2, "{}", v["restarts"]);
    assert_eq!(v["restarts"]["fortune-adjust"], 1, "{}", v["restarts"]);
    assert_eq!(v["inject"]["missing"], 0, "{}", v["inject"]);
    assert_eq!(v["inject"]["duplicates"], 0);
    let sent: std::collections::BTreeSet<u64> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok()?["sent"].as_u64())
        .collect();
    assert!(sent.len() > 1000, "{} alerts sent", sent.len());
    let record: Value = serde_json::from_str(&std::fs::read_to_string(&rec).unwrap()).unwrap();
    let mut decided: std::collections::HashMap<u64, u32> = Default::default();
    for d in record["alerts"].as_array().unwrap() {
        *decided.entry(d["alert"].as_u64().unwrap()).or_default() += 1;
    }
    let lost: Vec<&u64> = sent.iter().filter(|id| !decided.contains_key(id)).collect();
    assert!(
        lost.is_empty(),
        "{} of {} alerts missing from the record: {:?}",
        lost.len(),
        sent.len(),
        &lost[..lost.len().min(10)]
    );
    assert!(decided.values().all(|&n| n == 1), "an alert decided twice");
    assert_eq!(record["metrics"]["violations"], 0);
}

#[test]
fn ten_thousand_open_loop_alerts_each_get_exactly_one_decision() {
    require_bins();
    let tmp = Tmp::new("load");
    let sc = s1(&tmp);
    let rec = tmp.path("up.json");
    let dep = deployment("load");
    let mut args = up_args(sc.to_str().unwrap(), &dep, rec.to_str().unwrap());
    args.extend([
        "--realtime",
        "--speedup",
        "600",
        "--rate",
        "0",
        "--rate-count",
        "10000",
    ]);
    let out = run_ok(
        fortune(&args),
        Duration::from_secs(300),
        "fortune up (load)",
    );
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    let inj = &v["inject"];
    assert_eq!(inj["sent"], 10_000);
    assert_eq!(inj["decided"], 10_000, "{inj}");
    assert_eq!(inj["missing"], 0);
    assert_eq!(inj["duplicates"], 0);
    assert_eq!(inj["decision_seq_gaps"], 0);
    assert_eq!(inj["unknown_decisions"], 0);
    let acc = inj["accepted"].as_u64().unwrap();
    let rej = inj["rejected"].as_u64().unwrap();
    assert_eq!(acc + rej, 10_000);
    // Percentiles for each class that occurred, ordered.
    for (class, n) in [("accepted", acc), ("rejected", rej)] {
        let p = &inj["latency_us"][class];
        if n == 0 {
            assert!(p.is_null());
            continue;
        }
        let q: Vec<f64> = ["p50", "p90", "p99", "p999", "max"]
            .iter()
            .map(|k| p[k].as_f64().unwrap())
            .collect();
        assert!(q.windows(2).all(|w| w[0] <= w[1]), "{class}: {p}");
        assert_eq!(p["n"], n);
    }
    // The fleet heard and recorded every alert.
    assert_eq!(v["alerts"], 10_000);
    assert_eq!(v["violations"], 0);
}

#[test]
fn malformed_alerts_are_rejected_with_their_reason_and_the_service_keeps_running() {
    require_bins();
    let tmp = Tmp::new("bad");
    let sc = s1(&tmp);
    let rec = tmp.path("up.json");
    let dep = deployment("bad");
    let mut args = up_args(sc.to_str().unwrap(), &dep, rec.to_str().unwrap());
    // Real time, 0.2 s per slot: the mission runs while the probes arrive.
    args.extend(["--realtime", "--speedup", "300"]);
    // An operator's monitor follows the deployment slot by slot.
    let view = tmp.path("monitor.jsonl");
    let monitor = Command::new(bin_dir().join("fortune-monitor"))
        .args([
            "--deployment",
            &dep,
            "-o",
            view.to_str().unwrap(),
            "--max-s",
            "200",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let up = fortune(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let probe = Command::new(bin_dir().join("fortune-inject"))
        .args([
            "--scenario",
            sc.to_str().unwrap(),
            "--deployment",
            &dep,
            "--probe-bad",
            "--json",
            "--connect-s",
            "120",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, out, err) = wait_with_watchdog(
        probe,
        Duration::from_secs(180),
        "fortune-inject --probe-bad",
    );
    assert_eq!(code, 0, "probe injector failed:\n{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    let probes = &v["probes"];
    assert_eq!(probes["nan_coordinate"], "not_finite", "{v}");
    assert_eq!(probes["out_of_map"], "out_of_map");
    assert_eq!(probes["end_before_start"], "end_before_start");
    assert_eq!(probes["window_past"], "window_past");
    assert_eq!(probes["schema_version"], "schema_mismatch");
    assert_eq!(v["missing"], 0);
    // The adjuster kept serving: the mission (with the scenario's own
    // alerts) completes normally.
    let (code, out, err) = wait_with_watchdog(up, Duration::from_secs(240), "fortune up");
    assert_eq!(code, 0, "fortune up failed:\n{err}");
    let m: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(m["inject"]["missing"], 0);
    assert_eq!(m["restarts"]["fortune-adjust"], 0);
    let (code, _, err) = wait_with_watchdog(monitor, Duration::from_secs(60), "fortune-monitor");
    assert_eq!(code, 0, "monitor failed:\n{err}");
    let lines: Vec<Value> = std::fs::read_to_string(&view)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(lines.len() > 10, "the monitor saw {} slots", lines.len());
    let last = lines.last().unwrap();
    assert_eq!(last["phase"], "done", "{last}");
    let rejected: u64 = lines
        .iter()
        .filter_map(|l| l["rejected"].as_object())
        .flat_map(|r| r.values().filter_map(|v| v.as_u64()))
        .sum();
    assert!(rejected >= 5, "the monitor missed the probes' rejections");
    assert!(lines.iter().any(|l| l["services"]["adjust"] == "ready"));
}

#[test]
fn up_refuses_bad_input_with_exit_code_2() {
    require_bins();
    let tmp = Tmp::new("badin");
    let sc = s1(&tmp);
    let dep = deployment("badin");
    let missing = tmp.path("nope.json");
    for (args, needle) in [
        (
            vec![
                "up",
                "--scenario",
                missing.to_str().unwrap(),
                "--deployment",
                &dep,
            ],
            "cannot read scenario",
        ),
        (
            vec![
                "up",
                "--scenario",
                sc.to_str().unwrap(),
                "--deployment",
                "bad/name",
            ],
            "deployment name",
        ),
        (
            vec![
                "up",
                "--scenario",
                sc.to_str().unwrap(),
                "--forecast",
                "transformer",
                "--deployment",
                &dep,
            ],
            "observation histories",
        ),
        // Values a child refuses: the supervisor says which child and exits
        // 2, it does not report a mission that never ran as asked.
        (
            vec![
                "up",
                "--scenario",
                sc.to_str().unwrap(),
                "--offline",
                "disg",
                "--realtime",
                "--speedup",
                "1e-300",
                "--deployment",
                &dep,
            ],
            "--speedup 1e-300: a slot of 60 s would last 6e301 s of wall-clock, more than a day",
        ),
        (
            vec![
                "up",
                "--scenario",
                sc.to_str().unwrap(),
                "--offline",
                "disg",
                "--realtime",
                "--speedup",
                "1000",
                "--rate",
                "1e-300",
                "--rate-count",
                "1",
                "--deployment",
                &dep,
            ],
            "--rate must be 0 (as fast as possible) or between one alert a day",
        ),
        (
            vec![
                "up",
                "--scenario",
                sc.to_str().unwrap(),
                "--realtime",
                "--replan-lag",
                "0",
                "--deployment",
                &dep,
            ],
            "--replan-lag 0 cannot run in real time",
        ),
        (
            vec![
                "up",
                "--scenario",
                sc.to_str().unwrap(),
                "--realtime",
                "--replan-wall-ms",
                "0",
                "--deployment",
                &dep,
            ],
            "--replan-wall-ms must be at least 1",
        ),
    ] {
        let t = Instant::now();
        let out = fortune(&args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        // Refused before any service started (no offline plan was made).
        assert!(!err.contains("fortune up: deployment"), "{args:?}: {err}");
        assert!(t.elapsed() < Duration::from_secs(30), "{args:?}");
    }
    // A child that refuses a value the supervisor let through still makes
    // it exit 2 naming the child: fortune-inject on its own command line.
    let out = Command::new(bin_dir().join("fortune-inject"))
        .args([
            "--scenario",
            sc.to_str().unwrap(),
            "--deployment",
            &dep,
            "--rate",
            "1e-300",
            "--count",
            "1",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--rate must be 0"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_killed_injector_is_restarted_and_the_mission_completes() {
    kill_mid_mission("fortune-inject", "killinj");
}

/// A process that dies more often than `--max-restarts` allows has failed
/// for good: `fortune up` says which and exits non-zero, it never reports
/// the mission as done.
#[test]
fn a_process_that_dies_for_good_makes_up_fail_and_say_so() {
    require_bins();
    let tmp = Tmp::new("forgood");
    let sc = s1(&tmp);
    let rec = tmp.path("up.json");
    let dep = deployment("forgood");
    let mut args = up_args(sc.to_str().unwrap(), &dep, rec.to_str().unwrap());
    args.extend(["--lockstep", "--pace-ms", "60", "--max-restarts", "0"]);
    let child = fortune(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let up_pid = child.id();
    let t = Instant::now();
    let pid = loop {
        if let Some(p) = child_pid(up_pid, "fortune-inject") {
            break p;
        }
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "no injector started"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: signalling a process of this test.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    let (code, out, err) = wait_with_watchdog(child, Duration::from_secs(120), "fortune up");
    assert_ne!(code, 0, "fortune up reported success:\n{err}");
    assert!(
        err.contains("fortune-inject died (signal 9) 1 times; giving up"),
        "{err}"
    );
    assert!(out.trim().is_empty(), "a report was printed: {out}");
    assert!(!rec.exists(), "a record was written");
}

/// `cmd` run as `nobody` (another uid, no groups), via setpriv.
fn as_nobody(cmd: &Path, args: &[&str]) -> (i32, String) {
    let out = Command::new("setpriv")
        .args(["--reuid=nobody", "--regid=nogroup", "--clear-groups"])
        .arg(cmd)
        .args(args)
        .output()
        .expect("setpriv (util-linux) is needed by this test");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// docs/security.md: a process of another user can neither publish an
/// alert into a running deployment nor read what it carries, and the
/// clients say so (exit non-zero, no panic). First with the directories
/// iceoryx2 made (0750: the other user cannot even enter them), then with
/// every directory opened to all, so that the files' own modes (0600 and
/// 0400) are what refuses. The mission runs on, undisturbed.
#[test]
fn another_user_can_neither_publish_an_alert_nor_read_the_deployment() {
    require_bins();
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI runs as root; this test needs root to act as another user"
        );
        eprintln!("SKIPPED (not root): needs root to run a process as another uid");
        return;
    }
    let tmp = Tmp::new("otheruid");
    let sc = s1(&tmp);
    // The other user must be able to read the scenario and alert file:
    // the refusal must come from the deployment, not from them.
    let alerts = tmp.path("alerts.jsonl");
    std::fs::write(
        &alerts,
        "{\"id\":777777,\"x\":1500,\"y\":1500,\"h\":60,\"start\":0,\"end\":50,\"data\":50,\"reward\":5}\n",
    )
    .unwrap();
    let rec = tmp.path("up.json");
    let dep = deployment("otheruid");
    let mut args = up_args(sc.to_str().unwrap(), &dep, rec.to_str().unwrap());
    let es2a = args.iter().position(|a| *a == "es2a").unwrap();
    args[es2a] = "disg";
    args.extend(["--lockstep", "--pace-ms", "150"]);
    let up = fortune(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t = Instant::now();
    while child_pid(up.id(), "fortune-inject").is_none() {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "the mission never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let root = std::env::temp_dir().join(format!("fortune-iox2-{dep}"));
    let inject = bin_dir().join("fortune-inject");
    let monitor = bin_dir().join("fortune-monitor");
    let try_both = |stage: &str| {
        let (code, err) = as_nobody(
            &inject,
            &[
                "--scenario",
                sc.to_str().unwrap(),
                "--deployment",
                &dep,
                "--alerts",
                alerts.to_str().unwrap(),
                "--connect-s",
                "5",
            ],
        );
        assert_ne!(
            code, 0,
            "{stage}: fortune-inject as nobody succeeded:\n{err}"
        );
        assert!(!err.contains("panicked"), "{stage}: {err}");
        assert!(
            err.contains(&format!("refused: deployment '{dep}' belongs to uid 0")),
            "{stage}: {err}"
        );
        let (code, err) = as_nobody(&monitor, &["--deployment", &dep, "--max-s", "3"]);
        assert_ne!(
            code, 0,
            "{stage}: fortune-monitor as nobody succeeded:\n{err}"
        );
        assert!(!err.contains("panicked"), "{stage}: {err}");
        assert!(err.contains("refused: deployment"), "{stage}: {err}");
        err
    };
    // 1. As iceoryx2 made them: the root directory is 0750.
    let mode = |p: &Path| {
        use std::os::unix::fs::PermissionsExt;
        std::fs::metadata(p).unwrap().permissions().mode() & 0o777
    };
    assert_eq!(mode(&root), 0o750, "{}", root.display());
    try_both("directories as created");
    // Every shared-memory segment of the deployment is owner-only, but for
    // iceoryx2's node counter (world read-write by design, 16 bytes).
    let segments: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&format!("ft_{dep}_")))
        })
        .collect();
    assert!(segments.len() > 10, "{segments:?}");
    for s in &segments {
        let name = s.file_name().unwrap().to_string_lossy().into_owned();
        let m = mode(s);
        if name.ends_with(".global_mgmt") {
            assert_eq!(m, 0o666, "{name}");
        } else {
            // 0600 once made; iceoryx2 holds a segment it is still making
            // (a publisher's data segment grows mid-mission) at 0200.
            assert!(m == 0o600 || m == 0o200, "{name}: {m:o}");
        }
    }
    // The plan, the fleet state and every other topic live in those
    // segments: the other user cannot read one of them.
    let cat = Path::new("/bin/cat");
    for s in segments
        .iter()
        .filter(|s| !s.to_string_lossy().ends_with(".global_mgmt"))
    {
        let (code, err) = as_nobody(cat, &[s.to_str().unwrap()]);
        assert_ne!(code, 0, "nobody read {}", s.display());
        assert!(err.contains("Permission denied"), "{err}");
    }
    // 2. Every directory opened to all: the files' modes alone refuse.
    for e in walk_dirs(&root) {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&e, std::fs::Permissions::from_mode(0o777)).unwrap();
    }
    let err = try_both("directories open to all");
    assert!(err.contains("InsufficientPermissions"), "{err}");
    // The mission was not disturbed: the other user's alert never arrived.
    let (code, out, err) = wait_with_watchdog(up, Duration::from_secs(240), "fortune up");
    assert_eq!(code, 0, "fortune up failed:\n{err}");
    let v: Value = serde_json::from_str(out.trim()).unwrap();
    let scenario: Value = serde_json::from_str(&std::fs::read_to_string(&sc).unwrap()).unwrap();
    assert_eq!(v["alerts"], scenario["alerts"].as_array().unwrap().len());
    assert_eq!(v["inject"]["missing"], 0);
    let record = std::fs::read_to_string(&rec).unwrap();
    assert!(
        !record.contains("777777"),
        "the other user's alert was recorded"
    );
}

fn walk_dirs(root: &Path) -> Vec<PathBuf> {
    let mut out = vec![root.to_path_buf()];
    let mut i = 0;
    while i < out.len() {
        if let Ok(rd) = std::fs::read_dir(&out[i]) {
            for e in rd.flatten() {
                if e.file_type().is_ok_and(|t| t.is_dir()) {
                    out.push(e.path());
                }
            }
        }
        i += 1;
    }
    out
}

/// The `wire refusals` summary each service logs when it stops (topic →
/// kind → count), by service name.
fn refusals(log: &str) -> std::collections::BTreeMap<String, Value> {
    let mut out = std::collections::BTreeMap::new();
    for line in log.lines() {
        let Some(json) = line.split(" wire refusals refused=").nth(1) else {
            continue;
        };
        let name = line
            .split("svc{name=\"")
            .nth(1)
            .and_then(|r| r.split('"').next())
            .unwrap_or("?");
        out.insert(name.to_string(), serde_json::from_str(json.trim()).unwrap());
    }
    if let Some(json) = log
        .lines()
        .find_map(|l| l.strip_prefix("fortune up: wire refusals "))
    {
        out.insert("up".into(), serde_json::from_str(json.trim()).unwrap());
    }
    out
}

fn total(v: &Value) -> u64 {
    v.as_object()
        .map_or(0, |kinds| kinds.values().filter_map(Value::as_u64).sum())
}

/// Issue 15 item 3: a fuzzer publishes thousands of messages, each invalid
/// by construction, on every topic a peer can write, during a paced
/// closed-loop mission (re-plans, live counts, the planner's replica: the
/// most receivers). No process panics; every service refuses, counts and
/// logs each message it hears on a lossless topic; and the record equals
/// the in-process mission's, as without the fuzzer.
#[test]
fn a_fuzzed_wire_is_refused_message_by_message_and_the_mission_is_unchanged() {
    require_bins();
    let tmp = Tmp::new("fuzz");
    let (sc, inproc) = city_closed_loop(&tmp);

    let rec = tmp.path("up.json");
    let dep = deployment("fuzz");
    // Paced, so that the fuzzer's 4 s end well before the mission does
    // and every service is still there to hear its last messages.
    let mut args = loop_up_args(&sc, &dep, &rec);
    args.extend(["--pace-ms", "100"]);
    // A file, not a pipe: the refusals' log lines would fill a pipe.
    let up_log = tmp.path("up.log");
    let up = fortune(&args)
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&up_log).unwrap())
        .spawn()
        .unwrap();
    let fuzz_log = tmp.path("fuzz.log");
    let fuzzer = Command::new(bin_dir().join("fortune-inject"))
        .args([
            "--scenario",
            sc.to_str().unwrap(),
            "--deployment",
            &dep,
            "--fuzz",
            "7",
            "--fuzz-rate",
            "1000",
            "--fuzz-max-s",
            "4",
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&fuzz_log).unwrap())
        .spawn()
        .unwrap();
    let (code, out, _) = wait_with_watchdog(fuzzer, Duration::from_secs(240), "the fuzzer");
    let fuzz_err = std::fs::read_to_string(&fuzz_log).unwrap();
    assert_eq!(code, 0, "the fuzzer failed:\n{fuzz_err}");
    let report: Value = serde_json::from_str(out.trim()).unwrap();
    let (code, _, _) = wait_with_watchdog(up, Duration::from_secs(240), "fortune up");
    let log = std::fs::read_to_string(&up_log).unwrap();
    assert_eq!(code, 0, "fortune up failed:\n{log}");
    assert!(!log.contains("panicked"), "{log}");
    assert_eq!(
        report["mission_over"], false,
        "the mission ended too soon: {report}"
    );
    let sent = &report["per_topic"];
    assert_eq!(
        sent.as_object().unwrap().len(),
        14,
        "every topic is fuzzed: {report}"
    );
    assert!(
        report["sent"].as_u64().unwrap() > 2_000,
        "too few messages for a test: {report}"
    );
    for kinds in sent.as_object().unwrap().values() {
        assert!(total(kinds) > 0 && kinds["invalid"].as_u64() > Some(0));
    }
    // The mission is the one without the fuzzer.
    let up = record_without_timings(&rec);
    assert!(
        !log.contains("the replica"),
        "the planner's replica diverged"
    );
    assert_eq!(
        up["metrics"], inproc["metrics"],
        "the fuzzer changed the mission"
    );
    assert!(up == inproc, "the fuzzer changed the mission's record");
    // Every message on a lossless topic reaches every subscriber, and each
    // one refuses it: the counts are equal.
    let refused = refusals(&log);
    let lossless = [
        ("adjust", "fortune/alerts"),
        ("adjust", "fortune/clock"),
        ("adjust", "fortune/control"),
        ("adjust", "fortune/plan/replans"),
        ("fleet", "fortune/alerts"),
        ("fleet", "fortune/decisions"),
        ("fleet", "fortune/adjust/slot-done"),
        ("fleet", "fortune/plan/updates"),
        ("fleet", "fortune/plan/update-routes"),
        ("fleet", "fortune/plan/replans"),
        ("forecast", "fortune/control"),
        ("forecast", "fortune/observations"),
        ("plan", "fortune/control"),
        ("plan", "fortune/alerts"),
        ("plan", "fortune/decisions"),
        ("plan", "fortune/adjust/slot-done"),
        ("inject", "fortune/decisions"),
        ("inject", "fortune/adjust/slot-done"),
    ];
    for (service, topic) in lossless {
        let got = refused.get(service).map_or(0, |r| total(&r[topic]));
        assert_eq!(
            got,
            total(&sent[topic]),
            "{service} on {topic}: refused {got} of {} ({:?})",
            sent[topic],
            refused.get(service)
        );
    }
    // Snapshot topics keep only the latest samples: some are overwritten
    // before they are read, none is accepted.
    for (service, topic) in [
        ("adjust", "fortune/fleet/state"),
        ("inject", "fortune/fleet/state"),
        ("up", "fortune/fleet/state"),
        ("up", "fortune/heartbeat"),
        ("plan", "fortune/forecast/windows"),
    ] {
        let got = refused.get(service).map_or(0, |r| total(&r[topic]));
        assert!(
            got > 0 && got <= total(&sent[topic]),
            "{service} on {topic}: refused {got} of {}",
            sent[topic]
        );
    }
    let leftovers: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!("ft_{dep}_")))
        .collect();
    assert!(leftovers.is_empty(), "left in /dev/shm: {leftovers:?}");
}
