//! A linear autoregressive forecaster: direct multi-output ridge regression
//! from the model input to the 40 normalised counts, solved with faer.
//!
//! Features (from the `[72, 5]` tensor of [`crate::features`]): the 72
//! lagged counts of the day (feature 0), the 72 previous-day counts
//! (feature 1, which covers the whole target horizon on tokens 32..72),
//! time of day of the last input step (sin, cos), the weekend flag and a
//! bias — 148 in all. The other tokens' sin/cos are rotations of the last
//! one and the weekend flag is the same on every token, so flattening them
//! would add 357 collinear columns and nothing a linear map could use.
//!
//! The fit solves `(XᵀX + λD) W = XᵀY` by Cholesky, `D` the identity with
//! the bias left unpenalised; `λ` is the one of [`LAMBDAS`] with the lowest
//! validation MSE. faer runs without rayon here, so a fit is sequential and
//! bit-reproducible.

use crate::split::{Split, SplitWindow, split_windows};
use crate::{ForecastError, ForecastInput, Forecaster, L_HIS, L_PRED, PLANNER_ORIGIN, Prediction};
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use fortune_model::presets::BaselData;
use serde::{Deserialize, Serialize};

/// Features per window (see the module docs).
pub const N_RIDGE_FEATURES: usize = 2 * L_HIS + 4;

/// The λ grid searched on the validation split.
pub const LAMBDAS: [f64; 13] = [
    1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0,
];

/// The origins the ridge is fitted and validated at: the mission's
/// (06:00 to 09:20, where it re-forecasts from), every 2nd step for
/// training and every 4th for validation. One linear map cannot follow the
/// daily shape of traffic (time of day enters only as sin/cos terms), so
/// fitting it on the model card's all-day origins (72..=248) costs it the
/// morning it is used for: test (b) MSE 0.0259 then, against validation
/// 0.0186 over the day.
pub const RIDGE_ORIGINS: std::ops::RangeInclusive<usize> = PLANNER_ORIGIN..=PLANNER_ORIGIN + L_PRED;
const TRAIN_STRIDE: usize = 2;
const VAL_STRIDE: usize = 4;

/// The feature vector of one input.
pub fn ridge_features(inp: &ForecastInput) -> [f64; N_RIDGE_FEATURES] {
    let mut f = [0.0; N_RIDGE_FEATURES];
    for t in 0..L_HIS {
        f[t] = inp.x[t][0];
        f[L_HIS + t] = inp.x[t][1];
    }
    f[2 * L_HIS] = inp.x[L_HIS - 1][2];
    f[2 * L_HIS + 1] = inp.x[L_HIS - 1][3];
    f[2 * L_HIS + 2] = inp.x[0][4];
    f[2 * L_HIS + 3] = 1.0;
    f
}

/// A fitted ridge forecaster; also the schema of `models/ridge.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ridge {
    /// The λ the weights were fitted with.
    pub lambda: f64,
    /// Validation MSE per λ of [`LAMBDAS`] (empty for a model not fitted by
    /// [`train_ridge`]).
    #[serde(default)]
    pub val_mse: Vec<(f64, f64)>,
    pub train_windows: usize,
    pub val_windows: usize,
    /// `N_RIDGE_FEATURES` rows of 40 weights: prediction `h` is
    /// `Σ_j features[j] · weights[j][h]`.
    pub weights: Vec<Vec<f64>>,
}

/// A ridge model that cannot be used or fitted.
#[derive(Debug, thiserror::Error)]
pub enum RidgeError {
    #[error("ridge model JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("ridge model: {0}")]
    Shape(String),
    #[error("ridge fit: {0}")]
    Fit(String),
    #[error(transparent)]
    Data(#[from] ForecastError),
}

impl Ridge {
    /// Parse and check `models/ridge.json`.
    pub fn from_json(text: &str) -> Result<Self, RidgeError> {
        let r: Ridge = serde_json::from_str(text)?;
        r.check()?;
        Ok(r)
    }

    fn check(&self) -> Result<(), RidgeError> {
        if self.weights.len() != N_RIDGE_FEATURES {
            return Err(RidgeError::Shape(format!(
                "{} weight rows, expected {N_RIDGE_FEATURES}",
                self.weights.len()
            )));
        }
        for (j, row) in self.weights.iter().enumerate() {
            if row.len() != L_PRED {
                return Err(RidgeError::Shape(format!(
                    "weights[{j}] has {} entries, expected {L_PRED}",
                    row.len()
                )));
            }
            if let Some(h) = row.iter().position(|w| !w.is_finite()) {
                return Err(RidgeError::Shape(format!(
                    "weights[{j}][{h}] = {} is not finite",
                    row[h]
                )));
            }
        }
        Ok(())
    }

    pub fn to_json(&self) -> String {
        // Plain f64 structs always serialise.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    fn predict_one(&self, inp: &ForecastInput) -> Prediction {
        let f = ridge_features(inp);
        let mut y = [0.0; L_PRED];
        // Feature-major accumulation: one fixed order, so results do not
        // depend on the batch.
        for (fj, row) in f.iter().zip(&self.weights) {
            for (yh, w) in y.iter_mut().zip(row) {
                *yh += fj * w;
            }
        }
        y
    }
}

impl Forecaster for Ridge {
    fn name(&self) -> &str {
        "ridge"
    }

    fn predict(&self, batch: &[ForecastInput]) -> Result<Vec<Prediction>, ForecastError> {
        Ok(batch.iter().map(|inp| self.predict_one(inp)).collect())
    }
}

/// The normal equations of a data set: `XᵀX` and `XᵀY`.
pub struct Gram {
    xtx: Mat<f64>,
    xty: Mat<f64>,
    n: usize,
}

impl Gram {
    /// From (features, targets) rows.
    pub fn new(rows: &[([f64; N_RIDGE_FEATURES], [f64; L_PRED])]) -> Self {
        let x = Mat::<f64>::from_fn(rows.len(), N_RIDGE_FEATURES, |i, j| rows[i].0[j]);
        let y = Mat::<f64>::from_fn(rows.len(), L_PRED, |i, h| rows[i].1[h]);
        let xt = x.transpose();
        Self {
            xtx: xt * &x,
            xty: xt * &y,
            n: rows.len(),
        }
    }

    /// Ridge weights for `lambda` (the last feature, the bias, is not
    /// penalised).
    pub fn solve(&self, lambda: f64) -> Result<Vec<Vec<f64>>, RidgeError> {
        let p = N_RIDGE_FEATURES;
        let a = Mat::<f64>::from_fn(p, p, |i, j| {
            let pen = if i == j && i + 1 < p { lambda } else { 0.0 };
            self.xtx[(i, j)] + pen
        });
        let llt = a.llt(Side::Lower).map_err(|e| {
            RidgeError::Fit(format!(
                "XᵀX + {lambda}·I is not positive definite ({e:?}); {} windows",
                self.n
            ))
        })?;
        let w = llt.solve(&self.xty);
        Ok((0..p)
            .map(|j| (0..L_PRED).map(|h| w[(j, h)]).collect())
            .collect())
    }
}

/// Fit on `train`, pick λ on `val` by MSE (ties: the smaller λ).
pub fn fit_select(
    train: &[([f64; N_RIDGE_FEATURES], [f64; L_PRED])],
    val: &[(ForecastInput, [f64; L_PRED])],
    lambdas: &[f64],
) -> Result<Ridge, RidgeError> {
    if train.is_empty() || val.is_empty() || lambdas.is_empty() {
        return Err(RidgeError::Fit(format!(
            "{} train windows, {} validation windows, {} λ values: need at least one of each",
            train.len(),
            val.len(),
            lambdas.len()
        )));
    }
    let gram = Gram::new(train);
    let mut best: Option<(f64, Ridge)> = None;
    let mut curve = Vec::new();
    for &lambda in lambdas {
        let r = Ridge {
            lambda,
            val_mse: Vec::new(),
            train_windows: train.len(),
            val_windows: val.len(),
            weights: gram.solve(lambda)?,
        };
        let mut se = 0.0;
        for (inp, t) in val {
            let y = r.predict_one(inp);
            se += y.iter().zip(t).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
        }
        let mse = se / (val.len() * L_PRED) as f64;
        curve.push((lambda, mse));
        if best.as_ref().is_none_or(|(m, _)| mse < *m) {
            best = Some((mse, r));
        }
    }
    let (_, mut best) = best.ok_or_else(|| RidgeError::Fit("no λ".into()))?;
    best.val_mse = curve;
    best.check()?;
    Ok(best)
}

/// `fortune forecast train-ridge`: fit on the train windows of the Basel
/// data (model card split, outage and previous-day rules) at origins
/// [`RIDGE_ORIGINS`] every 2nd step, choose λ on the validation windows at
/// every 4th. Targets in f64.
pub fn train_ridge(data: &BaselData) -> Result<Ridge, RidgeError> {
    let train_o: Vec<usize> = RIDGE_ORIGINS.step_by(TRAIN_STRIDE).collect();
    let val_o: Vec<usize> = RIDGE_ORIGINS.step_by(VAL_STRIDE).collect();
    let rows = |w: Vec<SplitWindow>| {
        w.into_iter()
            .map(|w| (w.input, w.target))
            .collect::<Vec<_>>()
    };
    let train: Vec<_> = rows(split_windows(data, Split::Train, &train_o)?)
        .iter()
        .map(|(i, t)| (ridge_features(i), *t))
        .collect();
    let val = rows(split_windows(data, Split::Val, &val_o)?);
    fit_select(&train, &val, &LAMBDAS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_input(rng: &mut impl Rng) -> ForecastInput {
        let mut x = [[0.0; 5]; L_HIS];
        let w = if rng.random_bool(0.3) { 1.0 } else { 0.0 };
        for tok in x.iter_mut() {
            *tok = [
                rng.random(),
                rng.random(),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                w,
            ];
        }
        ForecastInput { x }
    }

    /// Noise-free data from a known linear map: the fit with a tiny λ
    /// recovers the map and λ selection prefers the smallest λ.
    #[test]
    fn recovers_a_known_linear_map() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let truth: Vec<Vec<f64>> = (0..N_RIDGE_FEATURES)
            .map(|_| (0..L_PRED).map(|_| rng.random_range(-0.5..0.5)).collect())
            .collect();
        let map = Ridge {
            lambda: 0.0,
            val_mse: vec![],
            train_windows: 0,
            val_windows: 0,
            weights: truth.clone(),
        };
        let data =
            |rng: &mut rand_chacha::ChaCha8Rng, n: usize| -> Vec<(ForecastInput, Prediction)> {
                (0..n)
                    .map(|_| {
                        let i = random_input(rng);
                        let y = map.predict_one(&i);
                        (i, y)
                    })
                    .collect()
            };
        let train: Vec<_> = data(&mut rng, 600)
            .into_iter()
            .map(|(i, y)| (ridge_features(&i), y))
            .collect();
        let val = data(&mut rng, 100);
        let r = fit_select(&train, &val, &[1e-9, 1.0, 100.0]).unwrap();
        assert_eq!(r.lambda, 1e-9, "{:?}", r.val_mse);
        let err = r
            .weights
            .iter()
            .flatten()
            .zip(truth.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-6, "max weight error {err}");
        assert!(r.val_mse[0].1 < 1e-12 && r.val_mse[2].1 > r.val_mse[0].1);
        // The JSON round trip keeps every bit.
        assert_eq!(Ridge::from_json(&r.to_json()).unwrap(), r);
    }

    #[test]
    fn bad_model_files_are_refused() {
        assert!(matches!(Ridge::from_json("{"), Err(RidgeError::Json(_))));
        let r = Ridge {
            lambda: 1.0,
            val_mse: vec![],
            train_windows: 0,
            val_windows: 0,
            weights: vec![vec![0.0; L_PRED]; 3],
        };
        let e = Ridge::from_json(&r.to_json()).unwrap_err();
        assert!(e.to_string().contains("3 weight rows"), "{e}");
    }
}
