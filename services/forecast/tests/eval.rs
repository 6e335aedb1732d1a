//! `evaluate_test_split` against `models/metrics.json` (the Python figures).
//! Needs the Basel data (see `fortune-testdata`): skipped, with a note on
//! stderr, when it is missing, and a failure under CI.

use fortune_forecast::{
    EvalStats, Forecaster, OnnxForecaster, Persistence, SeasonalNaive, evaluate_test_split,
    forecast_windows,
};
use serde_json::Value;
use std::path::PathBuf;

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn check(stats: &EvalStats, m: &Value, tol: f64) {
    let name = stats.forecaster.as_str();
    let mse = &m["mse"][name];
    let nw = &m["n_windows"];
    for (key, got) in [
        ("val", stats.val),
        ("val_busy", stats.val_busy),
        ("test_all", stats.test_all),
        ("test_all_busy", stats.test_all_busy),
        ("test_last_0600", stats.test_last_0600),
        ("test_last_0600_busy", stats.test_last_0600_busy),
    ] {
        let want = mse[key].as_f64().unwrap();
        eprintln!(
            "{name} {key}: rust {:.8} python {want:.8} (diff {:.1e}), {} windows",
            got.mse,
            got.mse - want,
            got.windows
        );
        assert_eq!(
            got.windows as u64,
            nw[key].as_u64().unwrap(),
            "{name} {key} windows"
        );
        assert!(
            (got.mse - want).abs() <= tol,
            "{name} {key}: {} vs {want}",
            got.mse
        );
    }
    assert_eq!(
        stats.last_day_fallback_count as u64,
        m["last_day_fallback_count"].as_u64().unwrap()
    );
    assert_eq!(
        stats.n_busy_series as u64,
        m["n_busy_series"].as_u64().unwrap()
    );
    let ag = &stats.active_step_agreement_last_day_busy;
    let want = &m["active_step_agreement_last_day_busy"][name];
    eprintln!(
        "{name} step agreement: rust tp/fp/fn {}/{}/{} F1 {:.4}, python {}/{}/{} F1 {:.4}",
        ag.tp,
        ag.fp,
        ag.fn_,
        ag.f1,
        want["tp"],
        want["fp"],
        want["fn"],
        want["f1"].as_f64().unwrap()
    );
    assert_eq!(
        [ag.tp, ag.fp, ag.fn_].map(|v| v as u64),
        ["tp", "fp", "fn"].map(|k| want[k].as_u64().unwrap()),
        "{name} step agreement"
    );
    assert_eq!(stats.n_series, 566);
}

#[test]
fn test_split_metrics_match_python() {
    let Some(csv) = fortune_testdata::basel_csv("test_split_metrics_match_python") else {
        return;
    };
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(models_dir().join("metrics.json")).unwrap())
            .unwrap();
    // The baselines are pure f64 arithmetic on the same counts.
    let fs: Vec<(Box<dyn Forecaster>, f64)> = vec![
        (Box::new(SeasonalNaive), 1e-12),
        (Box::new(Persistence), 1e-12),
        // tract vs PyTorch differ by ~1e-7 per output.
        (
            Box::new(OnnxForecaster::from_path(models_dir().join("transformer.onnx")).unwrap()),
            1e-6,
        ),
        (
            Box::new(OnnxForecaster::from_path(models_dir().join("lstm.onnx")).unwrap()),
            1e-6,
        ),
    ];
    for (f, tol) in fs {
        let t = std::time::Instant::now();
        let stats = evaluate_test_split(&csv.series, &csv.flows, f.as_ref()).unwrap();
        eprintln!("{}: evaluated in {:?}", f.name(), t.elapsed());
        check(&stats, &m, tol);
    }
}

/// A `basel` scenario: each PoI's history is its series' days before the
/// last, so the normalisation recomputed from the scenario (n = history + 1)
/// must be the one of the whole series, i.e. the training statistics; and
/// the predicted windows must lie inside the horizon.
#[test]
fn basel_scenario_uses_the_training_normalisation() {
    use fortune_forecast::SeriesStats;
    use fortune_forecast::features::{DayRef, parse_iso_date};
    use fortune_forecast::scenario::poi_input;
    use fortune_model::presets::{BaselData, Preset, generate};

    let Some(csv) = fortune_testdata::basel_csv("basel_scenario_uses_the_training_normalisation")
    else {
        return;
    };
    let basel = BaselData::from_csv(&csv.series, &csv.flows).unwrap();
    let lstm = OnnxForecaster::from_path(models_dir().join("lstm.onnx")).unwrap();
    for seed in [1, 2, 3] {
        let sc = generate(Preset::Basel, seed, Some(&basel)).unwrap();
        let mut n = 0;
        for (i, poi) in sc.pois.iter().enumerate() {
            let Some(obs) = poi.observations.as_ref() else {
                continue;
            };
            let got = poi_input(&format!("pois[{i}]"), obs).unwrap().stats;
            // The full series, every day included (the scenario holds the
            // days before the last).
            let series = basel.get(&obs.series).unwrap();
            assert_eq!(series.days.len(), obs.days.len() + 1, "{}", obs.series);
            let refs: Vec<DayRef> = series
                .days
                .iter()
                .map(|d| DayRef {
                    day: parse_iso_date(&d.date).unwrap(),
                    isoweekday: d.isoweekday,
                    counts: &d.counts,
                })
                .collect();
            let want = SeriesStats::from_days(&refs, refs.len()).unwrap();
            assert_eq!(got, want, "{}", obs.series);
            n += 1;
        }
        assert_eq!(n, 10);
        for (id, ws) in forecast_windows(&sc, &lstm).unwrap() {
            assert!(
                ws.iter().all(|&[s, e]| s <= e && e < 200),
                "seed {seed} {id:?}: {ws:?}"
            );
        }
    }
}
