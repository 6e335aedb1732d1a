//! Parity with the Python forecaster, from `models/parity_fixture.json`
//! alone (no Python needed): for every fixture case, the normalisation,
//! `o*`, features, both ONNX models' outputs and the derived windows.

use fortune_forecast::features::{
    DayRef, SeriesStats, build_features, parse_iso_date, usable_prev,
};
use fortune_forecast::scenario::{poi_input, predicted_windows};
use fortune_forecast::{Forecaster, L_PRED, OnnxForecaster};
use fortune_model::flows::{active_windows, o_star};
use fortune_model::scenario::{ObservationDay, Observations};
use serde_json::Value;
use std::path::PathBuf;

const TOL: f64 = 1e-4;

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn fixture() -> Value {
    let text = std::fs::read_to_string(models_dir().join("parity_fixture.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn windows(v: &Value) -> Vec<[u32; 2]> {
    serde_json::from_value(v.clone()).unwrap()
}

struct Case {
    name: String,
    days: Vec<(i64, u8, Vec<f64>, String)>,
    v: Value,
}

fn cases() -> Vec<Case> {
    fixture()["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| Case {
            name: format!(
                "{} {}",
                c["series"].as_str().unwrap(),
                c["date"].as_str().unwrap()
            ),
            days: c["days"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| {
                    let date = d["date"].as_str().unwrap().to_string();
                    (
                        parse_iso_date(&date).unwrap(),
                        d["isoweekday"].as_u64().unwrap() as u8,
                        f64s(&d["counts"]),
                        date,
                    )
                })
                .collect(),
            v: c.clone(),
        })
        .collect()
}

impl Case {
    fn day_refs(&self) -> Vec<DayRef<'_>> {
        self.days
            .iter()
            .map(|(d, w, c, _)| DayRef {
                day: *d,
                isoweekday: *w,
                counts: c,
            })
            .collect()
    }
    fn i(&self) -> usize {
        self.v["day_index"].as_u64().unwrap() as usize
    }
    fn origin(&self) -> usize {
        self.v["origin_step"].as_u64().unwrap() as usize
    }
    fn stats(&self) -> SeriesStats {
        let n = self.v["n_days_in_series"].as_u64().unwrap() as usize;
        SeriesStats::from_days(&self.day_refs(), n).unwrap()
    }
}

fn max_abs(a: impl IntoIterator<Item = f64>, b: impl IntoIterator<Item = f64>) -> f64 {
    a.into_iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn load(kind: &str) -> OnnxForecaster {
    OnnxForecaster::from_path(models_dir().join(format!("{kind}.onnx"))).unwrap()
}

#[test]
fn fixture_has_the_cases_and_rules() {
    let fx = fixture();
    assert_eq!(fx["L_his"], 72);
    assert_eq!(fx["L_pred"], 40);
    assert_eq!(fx["n_features"], 5);
    assert!(cases().len() >= 5);
}

#[test]
fn normalisation_o_star_and_previous_day_match() {
    for c in cases() {
        let s = c.stats();
        assert_eq!(s.min, c.v["min"].as_f64().unwrap(), "{}", c.name);
        assert_eq!(s.max, c.v["max"].as_f64().unwrap(), "{}", c.name);
        assert_eq!(s.scale, c.v["scale"].as_f64().unwrap(), "{}", c.name);
        let tmn = c.v["train_mean_norm"].as_f64().unwrap();
        assert!(
            (s.train_mean_norm - tmn).abs() < 1e-12,
            "{}: {} vs {tmn}",
            c.name,
            s.train_mean_norm
        );
        let days = c.day_refs();
        let hist: Vec<&[f64]> = days[..c.i()].iter().map(|d| d.counts).collect();
        assert_eq!(o_star(&hist), c.v["o_star"].as_f64(), "{}", c.name);
        let prev = usable_prev(&days, c.i());
        assert_eq!(
            prev.is_some(),
            c.v["prev_day_used"].as_bool().unwrap(),
            "{}",
            c.name
        );
    }
}

#[test]
fn features_match() {
    let mut worst: f64 = 0.0;
    for c in cases() {
        let days = c.day_refs();
        let i = c.i();
        let inp = build_features(&c.stats(), &days[i], usable_prev(&days, i), c.origin()).unwrap();
        let want: Vec<f64> = c.v["features"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(f64s)
            .collect();
        let got: Vec<f64> = inp
            .to_f32()
            .iter()
            .flatten()
            .map(|&v| f64::from(v))
            .collect();
        assert_eq!(got.len(), want.len());
        let err = max_abs(got, want);
        eprintln!("{}: features max abs err {err:.2e}", c.name);
        assert!(err <= TOL, "{}: {err}", c.name);
        worst = worst.max(err);
    }
    eprintln!("features: worst max abs err {worst:.2e}");
}

/// The last-day cases through the scenario path (history + today before
/// 06:00, n = history + 1), which must give the fixture's features too.
#[test]
fn scenario_path_matches_fixture_on_last_days() {
    let mut checked = 0;
    for c in cases()
        .into_iter()
        .filter(|c| c.v["is_last_day"].as_bool().unwrap())
    {
        let i = c.i();
        let day = |j: usize, len: usize| ObservationDay {
            date: c.days[j].3.clone(),
            isoweekday: c.days[j].1,
            counts: c.days[j].2[..len].to_vec(),
        };
        let obs = Observations {
            series: c.name.clone(),
            horizon_start_step: 72,
            slots_per_step: 5,
            o_star: c.v["o_star"].as_f64().unwrap(),
            days: (0..i).map(|j| day(j, 288)).collect(),
            today: day(i, 72),
            horizon_counts: None,
        };
        let p = poi_input("case", &obs).unwrap();
        assert_eq!(p.stats, c.stats(), "{}", c.name);
        let want: Vec<f64> = c.v["features"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(f64s)
            .collect();
        let got: Vec<f64> = p
            .input
            .to_f32()
            .iter()
            .flatten()
            .map(|&v| f64::from(v))
            .collect();
        assert!(max_abs(got, want) <= TOL, "{}", c.name);
        checked += 1;
    }
    assert!(checked >= 3);
}

#[test]
fn onnx_outputs_and_windows_match() {
    let cs = cases();
    for kind in ["transformer", "lstm"] {
        let f = load(kind);
        assert_eq!(f.name(), kind);
        let inputs: Vec<_> = cs
            .iter()
            .map(|c| {
                let days = c.day_refs();
                build_features(
                    &c.stats(),
                    &days[c.i()],
                    usable_prev(&days, c.i()),
                    c.origin(),
                )
                .unwrap()
            })
            .collect();
        // One batch of all cases, and every case alone (batch 1): both plans
        // must agree with PyTorch.
        let batched = f.predict(&inputs).unwrap();
        let mut worst: f64 = 0.0;
        for (j, c) in cs.iter().enumerate() {
            let out = &c.v["outputs"][kind];
            let want = f64s(&out["y_norm"]);
            assert_eq!(want.len(), L_PRED);
            let single = f
                .predict(std::slice::from_ref(&inputs[j]))
                .unwrap()
                .remove(0);
            let e1 = max_abs(single, want.iter().copied());
            let eb = max_abs(batched[j], want.iter().copied());
            eprintln!(
                "{kind} {}: output max abs err batch1 {e1:.2e}, batch{} {eb:.2e}",
                c.name,
                cs.len()
            );
            assert!(e1 <= TOL && eb <= TOL, "{kind} {}: {e1} / {eb}", c.name);
            worst = worst.max(e1).max(eb);

            let stats = c.stats();
            let ostar = c.v["o_star"].as_f64().unwrap();
            let want_w = windows(&out["windows"]);
            assert_eq!(
                predicted_windows(&single, &stats, ostar),
                want_w,
                "{kind} {} (rust y)",
                c.name
            );
            assert_eq!(
                predicted_windows(&batched[j], &stats, ostar),
                want_w,
                "{kind} {} (rust y, batched)",
                c.name
            );
            assert_eq!(
                active_windows(&f64s(&out["y_counts"]), ostar),
                want_w,
                "{kind} {} (fixture y_counts)",
                c.name
            );
            // The fixture's y_counts are denorm(y_norm); Python's operation
            // order differs from ours in the last bit of some values.
            let yc = want.iter().map(|&y| stats.denorm(y));
            let e = max_abs(yc, f64s(&out["y_counts"]));
            assert!(e <= 1e-9, "{kind} {}: y_counts differ by {e}", c.name);
        }
        eprintln!("{kind}: worst output max abs err {worst:.2e}");
    }
}

#[test]
fn true_windows_match() {
    for c in cases() {
        let ostar = c.v["o_star"].as_f64().unwrap();
        let got = active_windows(&f64s(&c.v["true_counts"]), ostar);
        assert_eq!(got, windows(&c.v["true_windows"]), "{}", c.name);
    }
}
