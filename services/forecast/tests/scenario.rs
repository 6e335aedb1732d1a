//! `forecast_windows` on generated scenarios, every typed error, and
//! inference timings (printed; run with `--nocapture` to see them).

use fortune_forecast::scenario::poi_input;
use fortune_forecast::{
    ForecastError, Forecaster, OnnxForecaster, Persistence, SeasonalNaive, forecast_windows,
};
use fortune_model::presets::{Preset, generate};
use fortune_model::scenario::{PoiKind, Scenario};
use std::path::PathBuf;
use std::time::Instant;

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn load(kind: &str) -> OnnxForecaster {
    OnnxForecaster::from_path(models_dir().join(format!("{kind}.onnx"))).unwrap()
}

fn city() -> Scenario {
    generate(Preset::City, 1, None).unwrap()
}

#[test]
fn city_windows_for_all_forecasters() {
    let sc = city();
    let type_ii: Vec<_> = sc
        .pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .map(|p| p.id)
        .collect();
    assert!(!type_ii.is_empty());
    let horizon = 40 * 5; // slots 0..200: 06:00-09:20
    let forecasters: Vec<Box<dyn Forecaster>> = vec![
        Box::new(load("transformer")),
        Box::new(load("lstm")),
        Box::new(SeasonalNaive),
        Box::new(Persistence),
    ];
    for f in &forecasters {
        let out = forecast_windows(&sc, f.as_ref()).unwrap();
        assert_eq!(
            out.iter().map(|(id, _)| *id).collect::<Vec<_>>(),
            type_ii,
            "{}",
            f.name()
        );
        let n: usize = out.iter().map(|(_, w)| w.len()).sum();
        eprintln!(
            "{}: {n} windows over {} PoIs: {:?}",
            f.name(),
            out.len(),
            out
        );
        for (id, ws) in &out {
            let mut last_end: Option<u32> = None;
            for &[s, e] in ws {
                assert!(
                    s <= e && e < horizon,
                    "{} PoI {id:?}: window [{s}, {e}]",
                    f.name()
                );
                // At least 2 steps = 10 slots; sorted and disjoint.
                assert!(e - s + 1 >= 10, "{}: {s}..{e}", f.name());
                assert!(last_end.is_none_or(|l| s > l + 1), "{}: {ws:?}", f.name());
                last_end = Some(e);
            }
        }
    }
}

#[test]
fn learned_forecasters_find_city_morning_peaks() {
    // City streets have a morning rush hour on the (weekday) mission day:
    // the learned forecasters should predict at least one window in all.
    let sc = city();
    for kind in ["transformer", "lstm"] {
        let out = forecast_windows(&sc, &load(kind)).unwrap();
        let total: usize = out.iter().map(|(_, w)| w.len()).sum();
        assert!(total > 0, "{kind}: no window at all");
    }
}

#[test]
fn missing_model_file() {
    let e = OnnxForecaster::from_path(models_dir().join("no_such_model.onnx")).unwrap_err();
    assert!(matches!(e, ForecastError::ModelIo { .. }), "{e}");
}

#[test]
fn corrupt_model_bytes() {
    let e = OnnxForecaster::from_bytes("garbage", b"this is not a protobuf").unwrap_err();
    assert!(matches!(e, ForecastError::ModelCorrupt { .. }), "{e}");
    let bytes = std::fs::read(models_dir().join("lstm.onnx")).unwrap();
    let e = OnnxForecaster::from_bytes("truncated", &bytes[..bytes.len() / 2]).unwrap_err();
    assert!(matches!(e, ForecastError::ModelCorrupt { .. }), "{e}");
    let e = OnnxForecaster::from_bytes("empty", &[]).unwrap_err();
    assert!(
        matches!(
            e,
            ForecastError::ModelCorrupt { .. } | ForecastError::ShapeMismatch { .. }
        ),
        "{e}"
    );
}

#[test]
fn wrong_shape_model() {
    // tests/data/wrong_shape.onnx: Identity, x [batch, 72, 5] -> y [batch, 72, 5].
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/wrong_shape.onnx");
    let e = OnnxForecaster::from_path(p).unwrap_err();
    assert!(matches!(e, ForecastError::ShapeMismatch { .. }), "{e}");
}

fn first_type_ii(sc: &mut Scenario) -> &mut fortune_model::scenario::Observations {
    sc.pois
        .iter_mut()
        .find(|p| p.kind == PoiKind::TypeII)
        .and_then(|p| p.observations.as_mut())
        .unwrap()
}

#[test]
fn nan_and_negative_observations() {
    for bad in [f64::NAN, -1.0, f64::INFINITY] {
        let mut sc = city();
        first_type_ii(&mut sc).days[3].counts[100] = bad;
        let e = forecast_windows(&sc, &SeasonalNaive).unwrap_err();
        assert!(matches!(e, ForecastError::BadCount { .. }), "{e}");
        assert!(e.to_string().contains("days[3].counts[100]"), "{e}");
        let mut sc = city();
        first_type_ii(&mut sc).today.counts[5] = bad;
        let e = forecast_windows(&sc, &SeasonalNaive).unwrap_err();
        assert!(matches!(e, ForecastError::BadCount { .. }), "{e}");
    }
}

#[test]
fn short_history() {
    let mut sc = city();
    first_type_ii(&mut sc).days.clear();
    let e = forecast_windows(&sc, &Persistence).unwrap_err();
    assert!(matches!(e, ForecastError::ShortHistory { .. }), "{e}");

    let mut sc = city();
    first_type_ii(&mut sc).today.counts.truncate(50);
    let e = forecast_windows(&sc, &Persistence).unwrap_err();
    assert!(matches!(e, ForecastError::ShortHistory { .. }), "{e}");

    let mut sc = city();
    first_type_ii(&mut sc).days[0].counts.truncate(200);
    let e = forecast_windows(&sc, &Persistence).unwrap_err();
    assert!(matches!(e, ForecastError::ShortHistory { .. }), "{e}");

    // One history day is enough (n = 2 -> one train day).
    let mut sc = city();
    let obs = first_type_ii(&mut sc);
    obs.days.drain(..obs.days.len() - 1);
    assert!(poi_input("x", obs).is_ok());
}

#[test]
fn bad_dates_and_unsupported_horizon() {
    let mut sc = city();
    first_type_ii(&mut sc).days.swap(2, 3);
    let e = forecast_windows(&sc, &Persistence).unwrap_err();
    assert!(matches!(e, ForecastError::BadObservations { .. }), "{e}");

    let mut sc = city();
    first_type_ii(&mut sc).horizon_start_step = 84;
    let e = forecast_windows(&sc, &Persistence).unwrap_err();
    assert!(matches!(e, ForecastError::BadObservations { .. }), "{e}");

    let mut sc = city();
    for p in sc.pois.iter_mut() {
        p.observations = None;
    }
    let e = forecast_windows(&sc, &Persistence).unwrap_err();
    assert!(matches!(e, ForecastError::BadObservations { .. }), "{e}");
}

#[test]
fn inference_timings() {
    let sc = city();
    let obs: Vec<_> = sc
        .pois
        .iter()
        .filter_map(|p| p.observations.as_ref())
        .collect();
    let one = poi_input("x", obs[0]).unwrap().input;
    for kind in ["transformer", "lstm"] {
        let t = Instant::now();
        let f = load(kind);
        eprintln!(
            "timing {kind}: load (parse, optimise and run the batch-1 plan) {:?}",
            t.elapsed()
        );
        for b in [1usize, 40] {
            let batch = vec![one.clone(); b];
            let t = Instant::now();
            f.predict(&batch).unwrap(); // builds and caches the plan (batch 1: built at load)
            let first = t.elapsed();
            let reps = 20;
            let t = Instant::now();
            for _ in 0..reps {
                f.predict(&batch).unwrap();
            }
            let per = t.elapsed() / reps;
            eprintln!("timing {kind} batch {b}: first call {first:?}, then {per:?} per call");
            // Batched rows equal the single-row result.
            let y1 = f.predict(std::slice::from_ref(&one)).unwrap()[0];
            for y in f.predict(&batch).unwrap() {
                let d = y
                    .iter()
                    .zip(&y1)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(d < 1e-5, "{kind} batch {b}: {d}");
            }
        }
    }
}
