//! `evaluate_test_split` against `models/metrics.json` (the Python figures).
//! Needs the Basel data (`$FORTUNE_BASEL_DATA`, default
//! `/work/shared/data/basel-radar`); skipped with a message when absent.

use fortune_forecast::{EvalStats, Forecaster, OnnxForecaster, Persistence, SeasonalNaive, evaluate_test_split};
use serde_json::Value;
use std::path::PathBuf;

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn data() -> Option<(String, String)> {
    let dir = std::env::var("FORTUNE_BASEL_DATA").unwrap_or_else(|_| "/work/shared/data/basel-radar".into());
    let dir = PathBuf::from(dir);
    let s = std::fs::read_to_string(dir.join("series.csv")).ok()?;
    let f = std::fs::read_to_string(dir.join("flows_5min.csv")).ok()?;
    Some((s, f))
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
        assert_eq!(got.windows as u64, nw[key].as_u64().unwrap(), "{name} {key} windows");
        assert!((got.mse - want).abs() <= tol, "{name} {key}: {} vs {want}", got.mse);
    }
    assert_eq!(stats.last_day_fallback_count as u64, m["last_day_fallback_count"].as_u64().unwrap());
    assert_eq!(stats.n_busy_series as u64, m["n_busy_series"].as_u64().unwrap());
    assert_eq!(stats.n_series, 566);
}

#[test]
fn test_split_metrics_match_python() {
    let Some((series, flows)) = data() else {
        eprintln!("Basel data not found: skipped");
        return;
    };
    let m: Value =
        serde_json::from_str(&std::fs::read_to_string(models_dir().join("metrics.json")).unwrap()).unwrap();
    // The baselines are pure f64 arithmetic on the same counts.
    let fs: Vec<(Box<dyn Forecaster>, f64)> = vec![
        (Box::new(SeasonalNaive), 1e-12),
        (Box::new(Persistence), 1e-12),
        // tract vs PyTorch differ by ~1e-7 per output.
        (Box::new(OnnxForecaster::from_path(models_dir().join("transformer.onnx")).unwrap()), 1e-6),
        (Box::new(OnnxForecaster::from_path(models_dir().join("lstm.onnx")).unwrap()), 1e-6),
    ];
    for (f, tol) in fs {
        let t = std::time::Instant::now();
        let stats = evaluate_test_split(&series, &flows, f.as_ref()).unwrap();
        eprintln!("{}: evaluated in {:?}", f.name(), t.elapsed());
        check(&stats, &m, tol);
    }
}
