//! Integration tests: cli.
//!
//! The real `fortune` binary, spawned as a user would (SPEC §6): exit codes,
//! one JSON object on stdout with `--json`, messages that name the bad field,
//! byte-identical outputs for the same seed.

use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos();
        let dir = std::env::temp_dir().join(format!(
            "fortune-cli-{tag}-{}-{nanos}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    /// Path as a &str argument.
    fn arg(&self, name: &str) -> String {
        self.path(name).to_str().unwrap().to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

struct Run {
    code: i32,
    stdout: String,
    stderr: String,
}

impl std::fmt::Debug for Run {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "exit {}\n--- stdout\n{}\n--- stderr\n{}",
            self.code, self.stdout, self.stderr
        )
    }
}

fn fortune<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Run {
    let out = Command::new(env!("CARGO_BIN_EXE_fortune"))
        .args(args)
        .env_remove("FORTUNE_LOG")
        .output()
        .expect("spawn fortune");
    Run {
        code: out.status.code().expect("exited normally"),
        stdout: String::from_utf8(out.stdout).expect("utf-8 stdout"),
        stderr: String::from_utf8(out.stderr).expect("utf-8 stderr"),
    }
}

#[track_caller]
fn ok(args: &[&str]) -> Run {
    let r = fortune(args);
    assert_eq!(r.code, 0, "fortune {args:?}: {r:?}");
    r
}

/// stdout must be exactly one JSON object.
#[track_caller]
fn one_json_object(r: &Run) -> serde_json::Map<String, Value> {
    let v: Value = serde_json::from_str(r.stdout.trim_end())
        .unwrap_or_else(|e| panic!("not one JSON value ({e}): {r:?}"));
    match v {
        Value::Object(m) => m,
        other => panic!("not a JSON object: {other}"),
    }
}

/// Write the s1 scenario (seed 7) into `dir` and return its path.
fn s1_file(dir: &TempDir) -> String {
    let f = dir.arg("s1.json");
    ok(&["scenario", "--preset", "s1", "--seed", "7", "-o", &f]);
    f
}

fn read_json(path: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn write_json(path: &Path, v: &Value) {
    std::fs::write(path, serde_json::to_string_pretty(v).unwrap()).unwrap();
}

#[test]
fn scenario_generation_is_byte_identical() {
    let dir = TempDir::new("gen");
    let (a, b) = (dir.arg("a.json"), dir.arg("b.json"));
    let r = ok(&["scenario", "--preset", "s1", "--seed", "7", "-o", &a]);
    assert!(
        r.stdout.is_empty(),
        "the file goes to -o, not stdout: {r:?}"
    );
    ok(&["scenario", "--preset", "s1", "--seed", "7", "-o", &b]);
    let (x, y) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(!x.is_empty());
    assert_eq!(x, y, "same seed ⇒ same bytes");
    // Without -o the same bytes go to stdout; another seed gives another file.
    let r = ok(&["scenario", "--preset", "s1", "--seed", "7"]);
    assert_eq!(r.stdout.as_bytes(), x.as_slice());
    let r = ok(&["scenario", "--preset", "s1", "--seed", "8"]);
    assert_ne!(r.stdout.as_bytes(), x.as_slice());
    // The generated file checks clean.
    let r = ok(&["scenario", "check", &a]);
    assert!(r.stdout.contains("valid scenario"), "{r:?}");
    let r = ok(&["scenario", "check", &a, "--json"]);
    let m = one_json_object(&r);
    assert_eq!(m["valid"], json!(true));
    assert_eq!(m["uavs"], json!(20));
}

/// A bad variant of the s1 file: name, text, and what stderr must name.
fn bad_scenarios(good: &str) -> Vec<(&'static str, String, String)> {
    let v: Value = serde_json::from_str(good).unwrap();
    let edit = |f: &dyn Fn(&mut Value)| {
        let mut v = v.clone();
        f(&mut v);
        serde_json::to_string_pretty(&v).unwrap()
    };
    let ii = v["pois"]
        .as_array()
        .unwrap()
        .iter()
        .position(|p| p["kind"] == "II")
        .unwrap();
    let b0 = &v["buildings"][0];
    let center = [
        (b0["x_min"].as_f64().unwrap() + b0["x_max"].as_f64().unwrap()) / 2.0,
        (b0["y_min"].as_f64().unwrap() + b0["y_max"].as_f64().unwrap()) / 2.0,
    ];
    vec![
        (
            "truncated",
            good[..good.len() / 2].to_string(),
            "EOF".into(),
        ),
        (
            "wrong type",
            edit(&|v| v["uavs"][3]["battery_j"] = "x".into()),
            "uavs[3].battery_j".into(),
        ),
        (
            "negative battery",
            edit(&|v| v["uavs"][3]["battery_j"] = (-1.0).into()),
            "uavs[3].battery_j: must be > 0".into(),
        ),
        (
            "NaN",
            edit(&|v| v["uavs"][3]["battery_j"] = "__NAN__".into()).replace("\"__NAN__\"", "NaN"),
            "uavs[3].battery_j".into(),
        ),
        (
            "window end outside the horizon",
            edit(&|v| v["pois"][ii]["windows"] = json!([[195, 200]])),
            format!("pois[{ii}].windows[0]: end 200 outside the horizon"),
        ),
        (
            "window start after end",
            edit(&|v| v["pois"][ii]["windows"] = json!([[50, 40]])),
            format!("pois[{ii}].windows[0]: start 50 after end 40"),
        ),
        (
            "PoI inside a building",
            edit(&|v| {
                v["pois"][2]["x"] = center[0].into();
                v["pois"][2]["y"] = center[1].into();
            }),
            "pois[2].x".into(),
        ),
        (
            "depot outside the map",
            edit(&|v| v["uavs"][2]["start"] = json!([-5.0, 100.0])),
            "uavs[2].start[0]".into(),
        ),
        (
            "unknown field",
            edit(&|v| v["uavs"][1]["colour"] = "red".into()),
            "colour".into(),
        ),
        (
            "wrong schema",
            edit(&|v| v["schema"] = "fortune-plan".into()),
            "schema: must be".into(),
        ),
        (
            "wrong version",
            edit(&|v| v["version"] = 99.into()),
            "version: unsupported version 99".into(),
        ),
        (
            "missing field",
            edit(&|v| {
                v.as_object_mut().unwrap().remove("uavs");
            }),
            "uavs".into(),
        ),
        ("not JSON", "hello".into(), "line 1".into()),
    ]
}

#[test]
fn scenario_check_rejects_bad_files_naming_the_field() {
    let dir = TempDir::new("check");
    let good = std::fs::read_to_string(s1_file(&dir)).unwrap();
    for (name, text, field) in bad_scenarios(&good) {
        let f = dir.path("bad.json");
        std::fs::write(&f, &text).unwrap();
        let f = f.to_str().unwrap();
        let r = fortune(&["scenario", "check", f]);
        assert_eq!(r.code, 2, "{name}: {r:?}");
        assert!(
            r.stderr.contains(&field),
            "{name}: stderr should name {field:?}: {r:?}"
        );
        // --json: one object on stdout saying why.
        let r = fortune(&["scenario", "check", f, "--json"]);
        assert_eq!(r.code, 2, "{name}: {r:?}");
        let m = one_json_object(&r);
        assert_eq!(m["valid"], json!(false), "{name}");
        assert!(
            m["error"].as_str().unwrap().contains(&field),
            "{name}: {m:?}"
        );
        // Every command that reads a scenario refuses it with exit 2.
        let r = fortune(&["plan", "--scenario", f, "--method", "disg"]);
        assert_eq!(r.code, 2, "{name}: plan: {r:?}");
        assert!(r.stderr.contains(&field), "{name}: plan stderr: {r:?}");
    }
}

#[test]
fn missing_files_are_bad_input() {
    let dir = TempDir::new("missing");
    let nope = dir.arg("nope.json");
    let r = fortune(&["scenario", "check", &nope]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("nope.json"), "{r:?}");
    let f = s1_file(&dir);
    for cmd in ["evaluate", "validate"] {
        let r = fortune(&[cmd, "--scenario", &f, "--plan", &nope]);
        assert_eq!(r.code, 2, "{cmd}: {r:?}");
        assert!(r.stderr.contains("nope.json"), "{cmd}: {r:?}");
        let r = fortune(&[cmd, "--scenario", &nope, "--plan", &f]);
        assert_eq!(r.code, 2, "{cmd}: {r:?}");
    }
    let r = fortune(&["plan", "--scenario", &nope, "--method", "disg"]);
    assert_eq!(r.code, 2, "{r:?}");
    // Not UTF-8, and a directory instead of a file: unreadable, exit 2.
    let binary = dir.path("binary.json");
    std::fs::write(&binary, [0xff, 0xfe, 0x00, 0x7b]).unwrap();
    let r = fortune(&["scenario", "check", binary.to_str().unwrap()]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("binary.json"), "{r:?}");
    let r = fortune(&["scenario", "check", dir.0.to_str().unwrap()]);
    assert_eq!(r.code, 2, "{r:?}");
}

/// Plan s1 with disg into `dir`; returns (scenario, plan, the JSON summary).
fn disg_plan(dir: &TempDir) -> (String, String, serde_json::Map<String, Value>) {
    let f = s1_file(dir);
    let p = dir.arg("plan.json");
    let r = ok(&[
        "plan",
        "--scenario",
        &f,
        "--method",
        "disg",
        "--seed",
        "1",
        "-o",
        &p,
        "--json",
    ]);
    (f, p, one_json_object(&r))
}

#[test]
fn plan_evaluate_validate_round_trip() {
    let dir = TempDir::new("plan");
    let (f, p, m) = disg_plan(&dir);
    for key in [
        "off_f2",
        "off_tcr",
        "violations",
        "decoder_calls",
        "runtime_s",
    ] {
        assert!(m.contains_key(key), "plan --json lacks {key}: {m:?}");
    }
    assert_eq!(m["violations"], json!(0));
    assert_eq!(m["decoder_calls"], json!(1), "disg decodes once");
    assert!(m["runtime_s"].as_f64().unwrap() >= 0.0);
    let tcr = m["off_tcr"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&tcr) && tcr > 0.0, "{tcr}");
    let off_f2 = m["off_f2"].as_f64().unwrap();
    assert!(off_f2 > 0.0, "disg earns something on s1: {off_f2}");
    assert!(Path::new(&p).exists());

    // evaluate: the same OffF2 from the file.
    let r = ok(&["evaluate", "--scenario", &f, "--plan", &p, "--json"]);
    let e = one_json_object(&r);
    let f2 = e["off_f2"].as_f64().unwrap();
    assert!(
        (f2 - off_f2).abs() <= 1e-9 * off_f2.abs().max(1.0),
        "evaluate {f2} vs plan {off_f2}"
    );
    assert_eq!(e["off_tcr"], m["off_tcr"]);
    assert_eq!(e["violations"], json!(0));
    assert!(e["tasks"].as_array().is_some_and(|t| !t.is_empty()));

    // validate: clean.
    let r = ok(&["validate", "--scenario", &f, "--plan", &p]);
    assert!(r.stdout.contains("no violations"), "{r:?}");
    let r = ok(&["validate", "--scenario", &f, "--plan", &p, "--json"]);
    assert_eq!(one_json_object(&r)["violations"], json!(0));
}

#[test]
fn validate_flags_a_waypoint_inside_a_building() {
    let dir = TempDir::new("c4");
    let (f, p, _) = disg_plan(&dir);
    let sc = read_json(&f);
    let mut plan = read_json(&p);
    // A cruise below some building's inflated top (height + 10 m): move its end, and the
    // start of the next segment, to that building's centre.
    let buildings = sc["buildings"].as_array().unwrap();
    let mut hit = None;
    'search: for (ui, up) in plan["uavs"].as_array().unwrap().iter().enumerate() {
        let segs = up["segments"].as_array().unwrap();
        #[allow(clippy::needless_range_loop)] // segment k and k + 1
        for k in 0..segs.len().saturating_sub(1) {
            if segs[k]["kind"] != "cruise" {
                continue;
            }
            let h = segs[k]["to"][2].as_f64().unwrap();
            if let Some(b) = buildings
                .iter()
                .find(|b| b["height_m"].as_f64().unwrap() + 10.0 > h + 1.0)
            {
                let cx = (b["x_min"].as_f64().unwrap() + b["x_max"].as_f64().unwrap()) / 2.0;
                let cy = (b["y_min"].as_f64().unwrap() + b["y_max"].as_f64().unwrap()) / 2.0;
                hit = Some((ui, k, up["uav"].as_u64().unwrap(), cx, cy));
                break 'search;
            }
        }
    }
    let (ui, k, uav, cx, cy) = hit.expect("a cruise below a building top");
    let segs = plan["uavs"][ui]["segments"].as_array_mut().unwrap();
    segs[k]["to"][0] = cx.into();
    segs[k]["to"][1] = cy.into();
    segs[k + 1]["from"][0] = cx.into();
    segs[k + 1]["from"][1] = cy.into();
    let bad = dir.path("bad-plan.json");
    write_json(&bad, &plan);
    let bad = bad.to_str().unwrap();
    let r = fortune(&["validate", "--scenario", &f, "--plan", bad]);
    assert_eq!(r.code, 1, "{r:?}");
    assert!(
        r.stdout.contains(&format!("C4-building uav {uav}")),
        "{r:?}"
    );
    assert!(r.stdout.contains("violations"), "{r:?}");
    let r = fortune(&["validate", "--scenario", &f, "--plan", bad, "--json"]);
    assert_eq!(r.code, 1, "{r:?}");
    let m = one_json_object(&r);
    assert!(m["violations"].as_u64().unwrap() >= 1);
    let list = m["list"].as_array().unwrap();
    assert!(
        list.iter()
            .any(|v| v["constraint"] == "c4_building" && v["uav"] == json!(uav)),
        "{list:?}"
    );
    // evaluate still scores it, and reports the violations count.
    let r = ok(&["evaluate", "--scenario", &f, "--plan", bad, "--json"]);
    assert!(one_json_object(&r)["violations"].as_u64().unwrap() >= 1);
}

#[test]
fn bad_plans_are_bad_input() {
    let dir = TempDir::new("badplan");
    let (f, p, _) = disg_plan(&dir);
    let plan = read_json(&p);
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "unknown UAV",
            {
                let mut v = plan.clone();
                v["uavs"][0]["uav"] = 999.into();
                serde_json::to_string(&v).unwrap()
            },
            "unknown UAV 999",
        ),
        (
            "UAV twice",
            {
                let mut v = plan.clone();
                let first = v["uavs"][0].clone();
                v["uavs"].as_array_mut().unwrap().push(first);
                serde_json::to_string(&v).unwrap()
            },
            "listed twice",
        ),
        (
            "unknown PoI",
            {
                let mut v = plan.clone();
                let segs = v["uavs"][0]["segments"].as_array_mut().unwrap();
                let c = segs.iter_mut().find(|s| s["kind"] == "collect").unwrap();
                c["target"] = json!({"poi": 12345});
                serde_json::to_string(&v).unwrap()
            },
            "unknown PoI 12345",
        ),
        (
            "corrupt",
            std::fs::read_to_string(&p).unwrap()[..200].to_string(),
            "invalid plan",
        ),
        (
            "not a plan",
            std::fs::read_to_string(&f).unwrap(),
            "invalid plan",
        ),
    ];
    for (name, text, msg) in cases {
        let bad = dir.path("bad.json");
        std::fs::write(&bad, text).unwrap();
        for cmd in ["validate", "evaluate"] {
            let r = fortune(&[cmd, "--scenario", &f, "--plan", bad.to_str().unwrap()]);
            assert_eq!(r.code, 2, "{name} / {cmd}: {r:?}");
            assert!(
                r.stderr.contains(msg),
                "{name} / {cmd}: stderr should say {msg:?}: {r:?}"
            );
            assert!(
                r.stdout.is_empty(),
                "{name} / {cmd}: nothing on stdout: {r:?}"
            );
        }
    }
}

#[test]
fn bad_arguments_are_bad_input() {
    let dir = TempDir::new("args");
    let r = fortune(&[
        "scenario",
        "--preset",
        "basel",
        "--seed",
        "1",
        "-o",
        &dir.arg("b.json"),
    ]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("--observations"), "{r:?}");
    assert!(!dir.path("b.json").exists());
    let r = fortune(&["scenario", "--preset", "mars"]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("mars"), "{r:?}");
    let f = s1_file(&dir);
    let r = fortune(&["plan", "--scenario", &f, "--method", "simulated-annealing"]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("unknown method"), "{r:?}");
    let r = fortune(&[
        "plan",
        "--scenario",
        &f,
        "--method",
        "es2a",
        "--budget",
        "0",
    ]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("--budget"), "{r:?}");
    let r = fortune(&[
        "plan",
        "--scenario",
        &f,
        "--method",
        "es2a",
        "--budget",
        "10",
        "--threads",
        "0",
    ]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("--threads"), "{r:?}");
    let r = fortune(&["scenario"]);
    assert_eq!(r.code, 2, "{r:?}");
}

const SUBCOMMANDS: [&[&str]; 6] = [
    &["scenario"],
    &["scenario", "check"],
    &["plan"],
    &["evaluate"],
    &["validate"],
    &["experiment"],
];

fn help(cmd: &[&str]) -> Run {
    let mut args: Vec<&str> = cmd.to_vec();
    args.push("--help");
    ok(&args)
}

fn mentions_units(text: &str) -> bool {
    [
        "metres", "seconds", "joules", "m/s", "Mbit", "megabits", " s)", "unit",
    ]
    .iter()
    .any(|u| text.contains(u))
}

#[test]
fn help_exits_zero() {
    let r = ok(&["--help"]);
    assert!(r.stdout.contains("Units:"), "{r:?}");
    assert!(
        r.stdout.contains("metres") && r.stdout.contains("joules"),
        "{r:?}"
    );
    assert!(r.stdout.contains("Exit codes"), "{r:?}");
    for cmd in SUBCOMMANDS {
        let r = help(cmd);
        assert!(r.stdout.contains("Usage: fortune"), "{cmd:?}: {r:?}");
    }
    assert!(help(&["plan"]).stdout.contains("--budget"));
    assert!(help(&["scenario"]).stdout.contains("--preset"));
}

#[test]
fn every_subcommand_help_mentions_units() {
    let missing: Vec<String> = SUBCOMMANDS
        .iter()
        .filter(|cmd| !mentions_units(&help(cmd).stdout))
        .map(|cmd| cmd.join(" "))
        .collect();
    assert!(missing.is_empty(), "--help without units: {missing:?}");
}

#[test]
fn es2a_plans_do_not_depend_on_threads() {
    let dir = TempDir::new("threads");
    let f = s1_file(&dir);
    let mut plans = Vec::new();
    for threads in ["1", "2"] {
        let p = dir.arg(&format!("plan-{threads}.json"));
        let r = ok(&[
            "plan",
            "--scenario",
            &f,
            "--method",
            "es2a",
            "--seed",
            "5",
            "--budget",
            "500",
            "--threads",
            threads,
            "-o",
            &p,
            "--json",
        ]);
        let m = one_json_object(&r);
        assert_eq!(m["decoder_calls"], json!(500), "threads {threads}: {m:?}");
        assert_eq!(m["threads"], json!(threads.parse::<u64>().unwrap()));
        assert_eq!(m["violations"], json!(0));
        plans.push((std::fs::read(&p).unwrap(), m["fitness"].clone()));
    }
    assert_eq!(
        plans[0].0, plans[1].0,
        "same seed ⇒ same plan file, whatever the thread count"
    );
    assert_eq!(plans[0].1, plans[1].1);
    // Another seed searches elsewhere: other flights, another fitness (the
    // file also records the seed, so its bytes would differ regardless).
    let p6 = dir.arg("plan-seed6.json");
    let r = ok(&[
        "plan",
        "--scenario",
        &f,
        "--method",
        "es2a",
        "--seed",
        "6",
        "--budget",
        "500",
        "--threads",
        "2",
        "-o",
        &p6,
        "--json",
    ]);
    assert_ne!(
        read_json(&p6)["uavs"],
        read_json(&dir.arg("plan-1.json"))["uavs"],
        "seed 6 flies the seed-5 plan"
    );
    assert_ne!(one_json_object(&r)["fitness"], plans[0].1);
}

/// `fortune plan --json` on `scenario` with `extra` arguments, writing the
/// plan to `out`: the report and the plan file.
fn plan_json(scenario: &str, out: &str, extra: &[&str]) -> (serde_json::Map<String, Value>, Value) {
    let mut args = vec!["plan", "--scenario", scenario, "-o", out, "--json"];
    args.extend_from_slice(extra);
    let m = one_json_object(&ok(&args));
    (m, read_json(out))
}

#[test]
fn plan_on_forecast_windows_is_scored_on_true_ones() {
    let dir = TempDir::new("forecast");
    let f = dir.arg("city.json");
    ok(&["scenario", "--preset", "city", "--seed", "1", "-o", &f]);
    let mut plans = std::collections::BTreeMap::new();
    for fc in ["transformer", "lstm", "seasonal_naive", "oracle"] {
        let p = dir.arg(&format!("plan-{fc}.json"));
        let (m, plan) = plan_json(
            &f,
            &p,
            &["--forecast", fc, "--budget", "300", "--seed", "2"],
        );
        assert_eq!(m["forecast"], json!(fc));
        assert_eq!(m["violations"], json!(0));
        assert_eq!(
            m["tasks_type_i_ii"],
            json!(20),
            "{fc}: scored on the 20 true tasks"
        );
        // The report is the plan scored on the scenario's true windows, as
        // `fortune evaluate` scores it.
        let ev = one_json_object(&ok(&["evaluate", "--scenario", &f, "--plan", &p, "--json"]));
        assert_eq!(m["off_f2"], ev["off_f2"], "{fc}");
        assert_eq!(m["r_net"], ev["r_net"], "{fc}");
        plans.insert(fc, (m, plan));
    }
    // The windows the optimizer sees change the plan: on the same seed, the
    // forecast plan flies elsewhere than the oracle one. The fitness is the
    // decoded plan's R_net on the windows the optimizer was given, so it is
    // the true R_net for the oracle only.
    let (oracle, oracle_plan) = &plans["oracle"];
    let r_net_gap = |m: &serde_json::Map<String, Value>| {
        (m["fitness"].as_f64().unwrap() - m["r_net"].as_f64().unwrap()).abs()
    };
    // Equal up to the order of the sums (decoder vs evaluator).
    assert!(r_net_gap(oracle) < 1e-9, "oracle: {oracle:?}");
    for fc in ["transformer", "lstm", "seasonal_naive"] {
        let (_, plan) = &plans[fc];
        assert_ne!(
            plan["uavs"], oracle_plan["uavs"],
            "{fc} plans as the oracle does"
        );
    }
    // The fitness is on the forecast windows and the report on the true
    // ones; where a forecast plan collects inside the true windows too they
    // agree, but not for every forecaster.
    assert!(
        ["transformer", "lstm", "seasonal_naive"]
            .iter()
            .any(|fc| r_net_gap(&plans[fc].0) > 1e-6),
        "every forecast plan reports its fitness"
    );
    // A scenario without histories cannot be forecast.
    let s1 = dir.arg("s1.json");
    ok(&["scenario", "--preset", "s1", "--seed", "1", "-o", &s1]);
    let r = fortune(&[
        "plan",
        "--scenario",
        &s1,
        "--forecast",
        "transformer",
        "--json",
    ]);
    assert_eq!(r.code, 2, "{r:?}");
}

/// PureOn knows nothing in advance and reacts to the real activations, so a
/// forecast must not change its plan.
#[test]
fn pureon_plan_does_not_depend_on_the_forecast() {
    let dir = TempDir::new("pureon-plan");
    let f = dir.arg("city.json");
    ok(&["scenario", "--preset", "city", "--seed", "1", "-o", &f]);
    let run = |fc: &str| {
        plan_json(
            &f,
            &dir.arg(&format!("plan-{fc}.json")),
            &[
                "--method",
                "pureon",
                "--forecast",
                fc,
                "--budget",
                "300",
                "--seed",
                "2",
            ],
        )
    };
    let (oracle, oracle_plan) = run("oracle");
    let (sn, sn_plan) = run("seasonal_naive");
    assert_eq!(sn_plan["uavs"], oracle_plan["uavs"]);
    assert_eq!(sn["fitness"], oracle["fitness"]);
    assert_eq!(sn["off_f2"], oracle["off_f2"]);
}

/// The same rule for a whole mission: `fortune mission --offline pureon`
/// flies the same mission whatever `--forecast` says.
#[test]
fn pureon_mission_does_not_depend_on_the_forecast() {
    let dir = TempDir::new("pureon-mission");
    let f = dir.arg("city.json");
    ok(&["scenario", "--preset", "city", "--seed", "1", "-o", &f]);
    let run = |fc: &str| {
        let out = dir.arg(&format!("mission-{fc}.json"));
        ok(&[
            "mission",
            "--scenario",
            &f,
            "--offline",
            "pureon",
            "--online",
            "greedy",
            "--forecast",
            fc,
            "--budget",
            "300",
            "--seed",
            "2",
            "-o",
            &out,
        ]);
        let mut record = read_json(&out);
        record
            .as_object_mut()
            .expect("a mission record is an object")
            .remove("timings");
        record
    };
    assert_eq!(run("seasonal_naive"), run("oracle"));
}

#[test]
fn forecast_plot_draws_one_series_day() {
    let Some(data) = fortune_testdata::basel_dir("forecast_plot_draws_one_series_day") else {
        return;
    };
    let dir = TempDir::new("fcplot");
    let png = dir.arg("fig.png");
    let d = data.display().to_string();
    ok(&[
        "forecast",
        "plot",
        "--observations",
        &d,
        "--series",
        "3-hochbergerstra-1",
        "-o",
        &png,
    ]);
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    assert!(std::fs::metadata(dir.arg("fig.svg")).unwrap().len() > 1000);
    let r = fortune(&[
        "forecast",
        "plot",
        "--observations",
        &d,
        "--series",
        "no-such-series",
        "-o",
        &png,
    ]);
    assert_eq!(r.code, 2, "{r:?}");
}

/// `basel-dense` (SPEC §7) is a preset like `basel`: it needs the data,
/// is listed in the help, and on the data it has 10 UAVs of 200 kJ, 10
/// Type-I and 40 Type-II PoIs whose replay counts give their windows.
#[test]
fn basel_dense_preset_from_the_command_line() {
    let dir = TempDir::new("dense");
    let r = fortune(&["scenario", "--preset", "basel-dense", "--seed", "1"]);
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("--observations"), "{r:?}");
    assert!(r.stdout.is_empty(), "{r:?}");
    let r = ok(&["scenario", "--help"]);
    assert!(r.stdout.contains("basel-dense"), "{r:?}");
    let Some(data) = fortune_testdata::basel_dir("basel_dense_preset_from_the_command_line") else {
        return;
    };
    let f = dir.arg("d.json");
    let d = data.display().to_string();
    let args = [
        "scenario",
        "--preset",
        "basel-dense",
        "--seed",
        "2",
        "--observations",
        &d,
        "-o",
        &f,
    ];
    ok(&args);
    let first = std::fs::read(&f).unwrap();
    ok(&args);
    assert_eq!(std::fs::read(&f).unwrap(), first, "same seed, same bytes");
    ok(&["scenario", "check", &f]);
    let sc: Value = serde_json::from_slice(&first).unwrap();
    assert_eq!(sc["preset"], "basel-dense");
    let uavs = sc["uavs"].as_array().unwrap();
    assert_eq!(uavs.len(), 10);
    assert!(uavs.iter().all(|u| u["battery_j"] == 200_000.0));
    let pois = sc["pois"].as_array().unwrap();
    let kind = |k: &str| pois.iter().filter(|p| p["kind"] == k).count();
    assert_eq!((kind("I"), kind("II")), (10, 40));
    for p in pois.iter().filter(|p| p["kind"] == "II") {
        let n = p["observations"]["horizon_counts"].as_array().map(Vec::len);
        assert_eq!(n, Some(40), "{}", p["id"]);
    }
}

/// `fortune plan --samples K` plans on the expected reward over K sampled
/// window realisations: it reports the expected fitness and K credit
/// evaluations per plan scored; `--samples 0` plans on the point windows.
#[test]
fn plan_on_sampled_windows_reports_its_evaluations() {
    let dir = TempDir::new("samples");
    let f = dir.arg("city.json");
    ok(&["scenario", "--preset", "city", "--seed", "1", "-o", &f]);
    let p = dir.arg("plan.json");
    let (m, _) = plan_json(
        &f,
        &p,
        &["--samples", "8", "--budget", "300", "--seed", "2"],
    );
    assert_eq!(m["violations"], json!(0));
    // K credit evaluations per plan scored on the samples: every full
    // decode and every move whose decode did not rejoin the current plan's
    // (`fortune`'s default search).
    let calls = m["decoder_calls"].as_u64().unwrap();
    let plans = m["plans_evaluated"].as_u64().unwrap();
    let evaluations = m["evaluations"].as_u64().unwrap();
    assert!(plans >= calls, "{m:?}");
    assert_eq!(evaluations % 8, 0, "{m:?}");
    assert!((8..=plans * 8).contains(&evaluations), "{m:?}");
    assert!(m["expected_fitness"].is_number(), "{m:?}");
    assert_eq!(
        m["planning"],
        json!("transformer (8 sampled windows), planned once")
    );
    let (point, _) = plan_json(
        &f,
        &p,
        &["--samples", "0", "--budget", "300", "--seed", "2"],
    );
    assert_eq!(point["evaluations"], json!(0));
    assert_eq!(point["expected_fitness"], Value::Null);
    // Same seed, same samples, same plan.
    let (again, _) = plan_json(
        &f,
        &p,
        &["--samples", "8", "--budget", "300", "--seed", "2"],
    );
    assert_eq!(again["expected_fitness"], m["expected_fitness"]);
}

/// The closed loop replays the scenario's counts; a file without them is
/// bad input (exit 2) when it is asked for, and a scenario without
/// histories plans on the truth with a note.
#[test]
fn closed_loop_missions_from_the_command_line() {
    let dir = TempDir::new("closed-loop");
    let f = dir.arg("city.json");
    ok(&["scenario", "--preset", "city", "--seed", "1", "-o", &f]);
    let out = dir.arg("record.json");
    let args = |scenario: &str| {
        vec![
            "mission".to_string(),
            "--scenario".into(),
            scenario.to_string(),
            "--replan-every".into(),
            "5".into(),
            "--replan-budget".into(),
            "100".into(),
            "--samples".into(),
            "4".into(),
            "--budget".into(),
            "300".into(),
            "--json".into(),
            "-o".into(),
            out.clone(),
        ]
    };
    let r = fortune(&args(&f));
    assert_eq!(r.code, 0, "{r:?}");
    let m = one_json_object(&r);
    assert_eq!(m["violations"], json!(0));
    assert_eq!(m["replans"], json!(27), "boundaries 65, 70, …, 195");
    assert_eq!(
        m["planning"],
        json!("transformer (4 sampled windows), re-planned every 5 slots")
    );
    assert_eq!(read_json(&out)["replans"].as_array().unwrap().len(), 27);
    // The default: re-planned at each new count where the counts exist.
    let r = fortune(&[
        "mission",
        "--scenario",
        &f,
        "--replan-budget",
        "50",
        "--samples",
        "4",
        "--budget",
        "300",
        "--json",
    ]);
    assert_eq!(r.code, 0, "{r:?}");
    let d = one_json_object(&r);
    assert_eq!(d["replans"], json!(27), "{d:?}");
    assert_eq!(
        d["planning"],
        json!("transformer (4 sampled windows), re-planned every 5 slots")
    );

    let mut sc = read_json(&f);
    for p in sc["pois"].as_array_mut().unwrap() {
        if let Some(o) = p.get_mut("observations") {
            o.as_object_mut().unwrap().remove("horizon_counts");
        }
    }
    let bare = dir.0.join("bare.json");
    write_json(&bare, &sc);
    let r = fortune(&args(bare.to_str().unwrap()));
    assert_eq!(r.code, 2, "{r:?}");
    assert!(r.stderr.contains("horizon_counts"), "{r:?}");
    let r = fortune(&[
        "mission",
        "--scenario",
        &f,
        "--replan-every",
        "0",
        "--samples",
        "0",
        "--budget",
        "300",
    ]);
    assert_eq!(r.code, 0, "--replan-every 0 plans once: {r:?}");

    let s1 = s1_file(&dir);
    let r = fortune(&[
        "mission",
        "--scenario",
        &s1,
        "--replan-every",
        "5",
        "--budget",
        "300",
    ]);
    assert_eq!(r.code, 0, "{r:?}");
    assert!(r.stderr.contains("has no effect"), "{r:?}");
}

/// The uncertainty suite end to end on a small run: one row per arm and
/// seed, every mission valid, the table and the figure written.
#[test]
fn uncertainty_suite_writes_its_table() {
    let dir = TempDir::new("uncertainty");
    let out = dir.arg("out");
    let r = ok(&[
        "experiment",
        "--suite",
        "uncertainty",
        "--seeds",
        "1",
        "--presets",
        "city",
        "--budget",
        "300",
        "--replan-budget",
        "100",
        "--samples",
        "4",
        "--out",
        &out,
    ]);
    let m = one_json_object(&r);
    assert_eq!(m["runs"], json!(6));
    let csv = std::fs::read_to_string(format!("{out}/results.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let arms: Vec<&str> = rows.iter().map(|l| l.split(',').nth(2).unwrap()).collect();
    assert_eq!(
        arms,
        [
            "oracle",
            "point",
            "dist",
            "closed-point",
            "closed-dist",
            "pureon"
        ]
    );
    for l in &rows {
        assert_eq!(l.split(',').nth(6), Some("0"), "violations: {l}");
    }
    let md = std::fs::read_to_string(format!("{out}/results.md")).unwrap();
    assert!(md.contains("| city | closed-dist |"), "{md}");
    assert!(Path::new(&format!("{out}/uncertainty.png")).exists());
}
