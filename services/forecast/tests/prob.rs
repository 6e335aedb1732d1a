//! The probabilistic forecasts on generated scenarios: conditioning on an
//! observed prefix, sampling, determinism and refused input; and, with the
//! Basel data, that the committed ridge model and calibration are what the
//! commands write.

use fortune_forecast::prob::{CalibrationFile, StepDistribution, sample_distribution};
use fortune_forecast::score::mask;
use fortune_forecast::{
    Calibration, ForecastError, Forecaster, ForecasterKind, L_PRED, Observed, OnnxForecaster,
    Persistence, ProbForecast, SeasonalNaive, forecast_distribution, forecast_windows,
    forecast_windows_observed, realisations,
};
use fortune_model::PoiId;
use fortune_model::presets::{Preset, generate};
use fortune_model::scenario::{PoiKind, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models")
}

fn city(seed: u64) -> Scenario {
    generate(Preset::City, seed, None).unwrap()
}

fn type2(sc: &Scenario) -> Vec<PoiId> {
    sc.pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .map(|p| p.id)
        .collect()
}

/// A noisy pool: residuals of ±0.3 of a series' range, so windows vary.
fn noisy(model: &str, seed: u64) -> Calibration {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rows = (0..64)
        .map(|_| std::array::from_fn(|_| rng.random_range(-0.3..0.3)))
        .collect();
    Calibration::new(model, rows).unwrap()
}

fn all_forecasters() -> Vec<Box<dyn Forecaster>> {
    let mut v: Vec<Box<dyn Forecaster>> = vec![Box::new(SeasonalNaive), Box::new(Persistence)];
    for k in [
        ForecasterKind::Transformer,
        ForecasterKind::Lstm,
        ForecasterKind::Ridge,
    ] {
        v.push(k.forecaster(None).unwrap().unwrap());
    }
    v
}

#[test]
fn no_observation_equals_forecast_windows() {
    for seed in [1, 2, 3] {
        let sc = city(seed);
        for f in all_forecasters() {
            assert_eq!(
                forecast_windows_observed(&sc, f.as_ref(), &Observed::none()).unwrap(),
                forecast_windows(&sc, f.as_ref()).unwrap(),
                "seed {seed} {}",
                f.name()
            );
        }
    }
}

#[test]
fn zero_residuals_give_the_point_windows() {
    let sc = city(1);
    let f = OnnxForecaster::from_path(models_dir().join("lstm.onnx")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let d = forecast_distribution(
        &sc,
        &f,
        &Calibration::zero("lstm"),
        &Observed::none(),
        5,
        &mut rng,
    )
    .unwrap();
    let point = forecast_windows(&sc, &f).unwrap();
    assert_eq!(d.len(), point.len());
    let mut active = 0;
    for (p, (id, w)) in d.iter().zip(&point) {
        assert_eq!(p.poi, *id);
        assert_eq!(&p.point, w);
        // Slot windows back to steps (5 slots per step).
        let steps: Vec<[u32; 2]> = w.iter().map(|&[s, e]| [s / 5, e / 5]).collect();
        let m = mask(&steps);
        for (h, &mh) in m.iter().enumerate() {
            assert_eq!(p.p_active[h], f64::from(u8::from(mh)), "PoI {id} step {h}");
            for q in p.quantiles[h] {
                assert_eq!(q, p.point_counts[h].max(0.0));
            }
        }
        assert!(p.samples.iter().all(|s| s == w));
        active += m.iter().filter(|&&a| a).count();
    }
    assert!(active > 0, "city should have predicted windows");
}

#[test]
fn same_seed_same_samples() {
    let sc = city(2);
    let f = fortune_forecast::Ridge::from_json(
        &std::fs::read_to_string(models_dir().join("ridge.json")).unwrap(),
    )
    .unwrap();
    let cal = noisy("ridge", 3);
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        forecast_distribution(&sc, &f, &cal, &Observed::none(), 32, &mut rng).unwrap()
    };
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(a, b);
    assert_ne!(
        a.iter().map(|p| &p.samples).collect::<Vec<_>>(),
        c.iter().map(|p| &p.samples).collect::<Vec<_>>()
    );
    // The noise spreads P(active) strictly between 0 and 1 somewhere.
    assert!(
        a.iter()
            .flat_map(|p| &p.p_active)
            .any(|&p| p > 0.0 && p < 1.0)
    );
    // Quantiles are ordered.
    for p in &a {
        for q in &p.quantiles {
            assert!(q.windows(2).all(|w| w[0] <= w[1]), "{q:?}");
        }
    }
    let r = realisations(&a);
    assert_eq!(r.len(), 32);
    for (s, sample) in r.iter().enumerate() {
        assert_eq!(sample.len(), a.len());
        for (i, (id, w)) in sample.iter().enumerate() {
            assert_eq!((*id, w), (a[i].poi, &a[i].samples[s]));
        }
    }
}

fn observed(sc: &Scenario, k: usize, f: impl Fn(usize, usize) -> f64) -> Observed {
    Observed {
        steps: k,
        counts: type2(sc)
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, (0..k).map(|h| f(i, h)).collect()))
            .collect(),
    }
}

fn dist_of(sc: &Scenario, obs: &Observed) -> Vec<ProbForecast> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    forecast_distribution(
        sc,
        &SeasonalNaive,
        &noisy("seasonal_naive", 4),
        obs,
        64,
        &mut rng,
    )
    .unwrap()
}

/// PoI 0 counted far above o*, PoI 1 counted zero: the observed steps are
/// active (resp. inactive) in every sample, whatever the noise after them,
/// and the counts of observed steps are the observed ones.
#[test]
fn the_observed_prefix_is_kept() {
    let sc = city(1);
    let k = 10;
    let obs = observed(&sc, k, |i, h| match i {
        0 => 10_000.0,
        1 => 0.0,
        _ => 3.0 + h as f64,
    });
    let d = dist_of(&sc, &obs);
    for (i, p) in d.iter().enumerate() {
        for h in 0..k {
            assert_eq!(p.point_counts[h], obs.counts[i].1[h]);
            assert!(p.quantiles[h].iter().all(|&q| q == obs.counts[i].1[h]));
        }
    }
    assert!(
        d[0].p_active[..k].iter().all(|&p| p == 1.0),
        "{:?}",
        d[0].p_active
    );
    // Smoothing looks one step ahead: step k−1 may see the forecast.
    assert!(
        d[1].p_active[..k - 1].iter().all(|&p| p == 0.0),
        "{:?}",
        d[1].p_active
    );
    for s in &d[0].samples {
        assert_eq!(s[0][0], 0, "PoI 0 active from 06:00 in every sample: {s:?}");
    }
    // The point windows follow the same rule.
    let pw = forecast_windows_observed(&sc, &SeasonalNaive, &obs).unwrap();
    assert_eq!(pw[0].1[0][0], 0);
    assert!(pw[1].1.iter().all(|&[s, _]| s >= 5 * (k as u32 - 1)));
    assert_eq!(
        pw.iter().map(|(_, w)| w).collect::<Vec<_>>(),
        d.iter().map(|p| &p.point).collect::<Vec<_>>()
    );
}

/// Conditioning moves the origin: with k steps counted the model is asked
/// for a different input than at 06:00, so a prediction changes.
#[test]
fn observing_changes_the_forecast() {
    let sc = city(1);
    let f = ForecasterKind::Ridge.forecaster(None).unwrap().unwrap();
    let obs = observed(&sc, 12, |_, _| 50.0);
    let a = forecast_windows_observed(&sc, f.as_ref(), &Observed::none()).unwrap();
    let b = forecast_windows_observed(&sc, f.as_ref(), &obs).unwrap();
    assert_ne!(a, b);
    // The input is the 72 steps before 06:00 + k: its last tokens carry the
    // observed counts, its first the day's counts from k steps after 00:00.
    let poi = sc.pois.iter().find(|p| p.id == obs.counts[0].0).unwrap();
    let h = poi.observations.as_ref().unwrap();
    let inp = fortune_forecast::scenario::poi_input_observed("x", h, &obs.counts[0].1).unwrap();
    let norm = |c: f64| inp.stats.norm(c);
    assert_eq!(inp.input.x[71][0], norm(50.0));
    assert_eq!(inp.input.x[60][0], norm(50.0));
    assert_eq!(inp.input.x[59][0], norm(h.today.counts[71]));
    assert_eq!(inp.input.x[0][0], norm(h.today.counts[12]));
    // All 40 steps observed: the windows are those of the counts alone.
    let obs = observed(&sc, 40, |i, h| {
        if i == 0 && (10..20).contains(&h) {
            1e4
        } else {
            0.0
        }
    });
    let w = forecast_windows_observed(&sc, f.as_ref(), &obs).unwrap();
    // Smoothing widens the run by one step on each side.
    assert_eq!(w[0].1, vec![[45, 104]]);
    assert!(w[1..].iter().all(|(_, w)| w.is_empty()));
}

#[test]
fn bad_observed_is_refused() {
    let sc = city(1);
    let ids = type2(&sc);
    let type1 = sc
        .pois
        .iter()
        .find(|p| p.kind == PoiKind::TypeI)
        .unwrap()
        .id;
    let good = observed(&sc, 3, |_, _| 5.0);
    let check = |obs: &Observed, want: &str| {
        for r in [
            forecast_windows_observed(&sc, &SeasonalNaive, obs).map(|_| ()),
            forecast_distribution(
                &sc,
                &SeasonalNaive,
                &Calibration::zero("seasonal_naive"),
                obs,
                2,
                &mut ChaCha8Rng::seed_from_u64(1),
            )
            .map(|_| ()),
        ] {
            let e = r.unwrap_err();
            assert!(e.to_string().contains(want), "want {want:?} in: {e}");
        }
    };
    let mut o = good.clone();
    o.counts[2].1[1] = f64::NAN;
    check(&o, &format!("observed.counts[2] (PoI {})[1]", ids[2]));
    let mut o = good.clone();
    o.counts[0].1[2] = -1.0;
    check(&o, &format!("(PoI {})[2]", ids[0]));
    let mut o = good.clone();
    o.counts[1].1.push(4.0);
    check(&o, &format!("PoI {}", ids[1]));
    let mut o = good.clone();
    o.counts[3].0 = PoiId(999);
    check(&o, "no PoI 999");
    let mut o = good.clone();
    o.counts[3].0 = type1;
    check(&o, &format!("PoI {type1} is TypeI"));
    let mut o = good.clone();
    o.counts[3].0 = ids[4];
    check(&o, "listed twice");
    let mut o = good.clone();
    o.counts.pop();
    check(
        &o,
        &format!("no counts for Type-II PoI {}", ids[ids.len() - 1]),
    );
    let o = observed(&sc, 41, |_, _| 1.0);
    check(&o, "41 steps observed");
    let e = forecast_distribution(
        &sc,
        &SeasonalNaive,
        &Calibration::zero("lstm"),
        &good,
        2,
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap_err();
    assert!(matches!(e, ForecastError::Calibration { .. }), "{e}");
    let e = forecast_distribution(
        &sc,
        &SeasonalNaive,
        &Calibration::zero("seasonal_naive"),
        &good,
        0,
        &mut ChaCha8Rng::seed_from_u64(1),
    )
    .unwrap_err();
    assert!(e.to_string().contains("K must be at least 1"), "{e}");
    assert!(Calibration::new("x", vec![]).is_err());
    assert!(Calibration::new("x", vec![[f64::NAN; L_PRED]]).is_err());
}

/// Hand-made distribution: one residual vector lifting the flow far above
/// o* and one sinking it to 0, drawn alternately in proportion: P(active)
/// is the share of "up" draws on every step.
#[test]
fn p_active_is_the_share_of_samples_in_a_window() {
    let stats = fortune_forecast::SeriesStats {
        min: 0.0,
        max: 100.0,
        scale: 100.0,
        train_mean_norm: 0.2,
    };
    let pred = [0.2; L_PRED];
    let cal = Calibration::new("m", vec![[0.5; L_PRED], [-0.5; L_PRED]]).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let d: StepDistribution = sample_distribution(&pred, &stats, 50.0, &[], &cal, 400, &mut rng);
    let up = d.samples.iter().filter(|w| w == &&vec![[0, 39]]).count();
    let down = d.samples.iter().filter(|w| w.is_empty()).count();
    assert_eq!(up + down, 400);
    assert!(d.p_active.iter().all(|&p| p == up as f64 / 400.0));
    assert!(up > 150 && up < 250, "{up}");
    // Counts: 70 or 0 (clamped) per step; median is one of them.
    for q in &d.quantiles {
        assert_eq!((q[0], q[6]), (0.0, 70.0));
    }
    assert!(d.point.is_empty(), "point 20 < o* 50");
}

/// The committed files are what the commands write on the Basel data.
#[test]
fn committed_ridge_and_calibration_are_reproduced() {
    let Some(csv) = fortune_testdata::basel_csv("committed_ridge_and_calibration_are_reproduced")
    else {
        return;
    };
    let data = fortune_model::presets::BaselData::from_csv(&csv.series, &csv.flows).unwrap();
    let fitted = fortune_forecast::ridge::train_ridge(&data).unwrap();
    let committed = fortune_forecast::Ridge::from_json(
        &std::fs::read_to_string(models_dir().join("ridge.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(fitted, committed);
    let file = CalibrationFile::parse(
        &std::fs::read_to_string(models_dir().join("calibration.json")).unwrap(),
    )
    .unwrap();
    for k in ForecasterKind::CALIBRATED {
        let c = file.get(k.name()).unwrap();
        assert!(
            c.residuals().len() <= 1024 && c.residuals().len() > 500,
            "{k}"
        );
    }
    let sn = fortune_forecast::prob::calibrate(&data, &SeasonalNaive, 1024).unwrap();
    assert_eq!(&sn, &file.models["seasonal_naive"]);
    let ridge = fortune_forecast::prob::calibrate(&data, &committed, 1024).unwrap();
    assert_eq!(&ridge, &file.models["ridge"]);
    // The embedded copies are the committed files.
    assert_eq!(
        ForecasterKind::Ridge.calibration(None).unwrap().unwrap(),
        file.get("ridge").unwrap()
    );
}
