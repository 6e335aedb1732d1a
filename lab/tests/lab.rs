//! The lab library on small inputs: the suites' files, the planners'
//! windows and the keys of the JSON reports.

use fortune_forecast::ForecasterKind;
use fortune_lab::UserError;
use fortune_lab::experiment::{self, ExperimentError, SuiteConfig};
use fortune_lab::planning::{self, PlanningError};
use fortune_lab::report::{EvaluationSummary, MissionSummary, PlanReport};
use fortune_model::presets::{self, Preset};
use fortune_plan::Method;
use fortune_plan::opt::Stopping;
use std::collections::BTreeSet;
use std::path::PathBuf;

struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("fortune-lab-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        Self(p)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn pool() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("a thread pool")
}

fn config(out: PathBuf, methods: Vec<Method>) -> SuiteConfig {
    SuiteConfig {
        seeds: 2,
        presets: Some(vec![Preset::S1]),
        methods,
        online: vec![],
        forecast: None,
        observations: None,
        stop: Stopping::with_limits(Some(400), None).expect("a budget"),
        equal_time: false,
        out,
        command_line: "test".into(),
    }
}

fn keys(v: &serde_json::Value) -> BTreeSet<String> {
    v.as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default()
}

/// results.csv: the header, then one row per (preset, seed, method) in that
/// order, each with the run's scores (timing aside) — the same rows on a
/// second run.
#[test]
fn the_offline_suite_writes_one_row_per_run_reproducibly() {
    let dir = TempDir::new("offline");
    let methods = vec![Method::Disg, Method::Es2a];
    let mut lines = Vec::new();
    let mut csvs = Vec::new();
    for round in 0..2 {
        let out = dir.0.join(format!("r{round}"));
        let report =
            experiment::run_offline(&config(out.clone(), methods.clone()), &pool(), &mut |l| {
                lines.push(l.to_string())
            })
            .expect("the suite runs");
        assert_eq!(report.runs, 4);
        assert_eq!(report.summary.len(), 2);
        let csv = std::fs::read_to_string(out.join("results.csv")).expect("results.csv");
        let rows: Vec<Vec<String>> = csv
            .lines()
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect();
        assert_eq!(
            rows[0].join(","),
            "preset,seed,method,budget,off_f2,off_tcr,violations,decoder_calls,runtime_s,plans_evaluated"
        );
        let ids: Vec<String> = rows[1..].iter().map(|r| r[..4].join(",")).collect();
        assert_eq!(
            ids,
            [
                "s1,0,disg,equal calls",
                "s1,0,es2a,equal calls",
                "s1,1,disg,equal calls",
                "s1,1,es2a,equal calls"
            ]
        );
        for r in &rows[1..] {
            assert_eq!(r[6], "0", "violations in {r:?}");
        }
        // Scores without the runtime column.
        csvs.push(rows.iter().map(|r| r[..8].join(",")).collect::<Vec<_>>());
        let md = std::fs::read_to_string(out.join("results.md")).expect("results.md");
        assert!(md.contains("| s1 | equal calls | es2a |"), "{md}");
    }
    assert_eq!(csvs[0], csvs[1]);
    assert_eq!(lines.len(), 8);
}

/// `--equal-time`: every searching method runs again at the wall time
/// `fortune` took on the same scenario, as a call budget from its own
/// speed there; `fortune`'s and the fixed-order methods' rows repeat their
/// equal-calls rows.
#[test]
fn the_equal_time_pass_gives_each_method_fortunes_wall_time() {
    let dir = TempDir::new("equal-time");
    let mut cfg = config(
        dir.0.clone(),
        vec![Method::Fortune, Method::Es2a, Method::Disg],
    );
    cfg.equal_time = true;
    let mut lines = Vec::new();
    let report = experiment::run_offline(&cfg, &pool(), &mut |l| lines.push(l.to_string()))
        .expect("the suite runs");
    assert_eq!(report.runs, 12);
    assert_eq!(report.summary.len(), 6);
    let csv = std::fs::read_to_string(dir.0.join("results.csv")).expect("results.csv");
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    for seed in ["0", "1"] {
        let row = |m: &str, b: &str| {
            rows.iter()
                .find(|r| r[1] == seed && r[2] == m && r[3] == b)
                .unwrap_or_else(|| panic!("no {m} {b} row for seed {seed}"))
        };
        let scores = |r: &Vec<String>| [&r[..3], &r[4..8]].concat();
        for m in ["fortune", "disg"] {
            assert_eq!(
                scores(row(m, "equal calls")),
                scores(row(m, "equal time")),
                "{m}"
            );
        }
        let runtime = |r: &Vec<String>| r[8].parse::<f64>().unwrap();
        let calls = |r: &Vec<String>| r[7].parse::<u64>().unwrap();
        let (es, f) = (row("es2a", "equal calls"), row("fortune", "equal calls"));
        let want = experiment::equal_time_budget(calls(es), runtime(es), runtime(f));
        // The csv rounds runtimes to 0.1 ms: allow the budget that rounding
        // moves; ES²A spends whole generations of 50 calls within it.
        let got = calls(row("es2a", "equal time"));
        let slack = want / 50 + 1;
        assert!(
            got <= want + slack && want < got + 50 + slack,
            "seed {seed}: es2a at fortune's time ran {got} calls, budget ≈ {want}"
        );
    }
    assert_eq!(lines.len(), 8, "{lines:?}");
}

#[test]
fn an_equal_time_budget_scales_a_methods_own_speed() {
    assert_eq!(experiment::equal_time_budget(15_050, 2.0, 1.0), 7_525);
    assert_eq!(experiment::equal_time_budget(15_050, 1.0, 1.5), 22_575);
    assert_eq!(experiment::equal_time_budget(100, 1.0, 0.0), 1);
    assert_eq!(experiment::equal_time_budget(100, 0.0, 1.0), 100);
}

#[test]
fn the_suites_refuse_zero_seeds_as_bad_input() {
    let dir = TempDir::new("zero");
    let mut cfg = config(dir.0.clone(), vec![Method::Disg]);
    cfg.seeds = 0;
    for r in [
        experiment::run_offline(&cfg, &pool(), &mut |_| {}).map(|_| ()),
        experiment::run_paper(&cfg, &pool(), &mut |_| {}).map(|_| ()),
    ] {
        match r {
            Err(e @ ExperimentError::NoSeeds) => assert!(e.is_bad_input()),
            Err(e) => panic!("unexpected error {e}"),
            Ok(()) => panic!("zero seeds accepted"),
        }
    }
    assert!(!dir.0.exists(), "nothing is written");
}

#[test]
fn forecast_windows_need_histories_and_the_oracle_is_the_truth() {
    let sc = presets::generate(Preset::S1, 0, None).expect("s1");
    let (tasks, from) = planning::planning_tasks(&sc, None, None).expect("the default");
    assert_eq!(from, "oracle");
    assert_eq!(tasks, sc.offline_tasks());
    match planning::planning_tasks(&sc, Some(ForecasterKind::Persistence), None) {
        Err(PlanningError::NoHistories(ForecasterKind::Persistence)) => {}
        other => panic!("expected NoHistories, got {:?}", other.map(|x| x.1)),
    }
}

#[test]
fn forecasts_change_the_windows_the_planners_see() {
    let sc = presets::generate(Preset::City, 1, None).expect("city");
    let (truth, _) =
        planning::planning_tasks(&sc, Some(ForecasterKind::Oracle), None).expect("oracle");
    let (fc, from) = planning::planning_tasks(&sc, Some(ForecasterKind::Persistence), None)
        .expect("persistence");
    assert_eq!(from, "persistence");
    assert_ne!(
        truth, fc,
        "persistence forecasts gave exactly the true windows"
    );
    let (_, from) = planning::planning_tasks(&sc, None, None).expect("the default");
    assert_eq!(from, "transformer");
}

/// The keys of `fortune plan --json` and `fortune mission --json`, as
/// published (docs, scripts and the benches read them).
#[test]
fn report_keys_are_the_published_ones() {
    let sc = presets::generate(Preset::S1, 0, None).expect("s1");
    let pb = fortune_plan::Problem::new(&sc, sc.offline_tasks()).expect("problem");
    let stop = Stopping::with_limits(Some(200), None).expect("a budget");
    let out = fortune_plan::run(&pb, Method::Es2a, 0, &stop, &mut |_| {});
    let ev = fortune_model::evaluate::evaluate(&sc, &out.plan);
    let plan = PlanReport {
        evaluation: EvaluationSummary::new(&ev, 0),
        method: "es2a",
        seed: 0,
        scenario: sc.name.clone(),
        fitness: out.fitness,
        decoder_calls: out.decoder_calls,
        plans_evaluated: out.plans_evaluated,
        expected_fitness: out.expected,
        evaluations: out.evaluations,
        generations: out.generations,
        runtime_s: 0.0,
        threads: 1,
        forecast: "oracle".into(),
        planning: "true windows".into(),
        plan: None,
        trace: None,
    };
    let v = serde_json::to_value(&plan).expect("json");
    let expected: BTreeSet<String> = [
        "off_f2",
        "off_tcr",
        "f3tsr",
        "r_net",
        "r_plus",
        "r_minus",
        "violations",
        "tasks_type_i_ii",
        "completed_type_i_ii",
        "tasks_type_iii",
        "completed_type_iii",
        "energy_j",
        "method",
        "seed",
        "scenario",
        "fitness",
        "decoder_calls",
        "plans_evaluated",
        "expected_fitness",
        "evaluations",
        "generations",
        "runtime_s",
        "threads",
        "forecast",
        "planning",
        "plan",
        "trace",
    ]
    .into_iter()
    .map(String::from)
    .collect();
    assert_eq!(keys(&v), expected);
    assert_eq!(v["off_f2"], serde_json::json!(ev.off_f2));
    assert_eq!(v["plan"], serde_json::Value::Null);

    let cfg = fortune_fleet::mission::MissionConfig {
        offline: Method::Es2a,
        online: fortune_adjust::OnlineMethod::Greedy,
        seed: 0,
        stop,
        adjuster: Default::default(),
    };
    let rec = fortune_fleet::mission::run_mission_from(&sc, &pb, &out, &cfg).expect("mission");
    let m = serde_json::to_value(MissionSummary::new(&rec)).expect("json");
    let expected: BTreeSet<String> = [
        "scenario",
        "offline",
        "online",
        "seed",
        "off_f2",
        "off_tcr",
        "f3tsr",
        "prc_nr",
        "violations",
        "alerts",
        "accepted",
        "completed_type_iii",
        "decoder_calls",
        "runtime_s",
        "decision_us_median",
    ]
    .into_iter()
    .map(String::from)
    .collect();
    assert_eq!(keys(&m), expected);
    assert_eq!(m["prc_nr"], serde_json::json!(rec.metrics.prc_nr));
    assert_eq!(m["online"], "greedy");
}

#[test]
fn fresh_temp_dirs_are_new_and_empty() {
    let a = fortune_lab::inputs::fresh_temp_dir("fortune-lab-test").expect("a folder");
    let b = fortune_lab::inputs::fresh_temp_dir("fortune-lab-test").expect("another");
    assert_ne!(a, b);
    for d in [&a, &b] {
        assert!(d.starts_with(std::env::temp_dir()), "{}", d.display());
        let entries = std::fs::read_dir(d)
            .map(|r| r.count())
            .unwrap_or(usize::MAX);
        assert_eq!(entries, 0, "{} is not a new empty folder", d.display());
    }
    let _ = std::fs::remove_dir(&a);
    let _ = std::fs::remove_dir(&b);
}

#[test]
fn equal_time_without_fortune_is_refused_as_bad_input() {
    let dir = TempDir::new("equal-time-no-fortune");
    let mut cfg = config(dir.0.clone(), vec![Method::Ga, Method::Disg]);
    cfg.equal_time = true;
    match experiment::run_offline(&cfg, &pool(), &mut |_| {}) {
        Err(e @ ExperimentError::EqualTimeWithoutFortune) => assert!(e.is_bad_input()),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("--equal-time without fortune accepted"),
    }
    assert!(!dir.0.exists(), "nothing is written");
}
