//! The two reference forecasters of the model card, as fcommon
//! `baseline_preds` defines them. Both read their prediction from the
//! feature tensor, which already holds what they need in f64:
//!
//! * feature 1 of tokens 32..72 is `norm(x_prev[o .. o+40])` (token `t`
//!   carries step `o − 72 + t + 40`), or `train_mean_norm` everywhere when
//!   the previous day is missing or an outage — exactly seasonal naive's
//!   prediction and its fallback;
//! * feature 0 of token 71 is `norm(x_d[o − 1])`, the last observed count.

use crate::{ForecastError, ForecastInput, Forecaster, L_HIS, L_PRED, Prediction};

/// Yesterday's normalised count at the same step (`train_mean_norm` when
/// there is no usable previous day).
#[derive(Clone, Copy, Debug, Default)]
pub struct SeasonalNaive;

/// The last observed normalised count (step `o − 1`), repeated.
#[derive(Clone, Copy, Debug, Default)]
pub struct Persistence;

impl Forecaster for SeasonalNaive {
    fn name(&self) -> &str {
        "seasonal_naive"
    }

    fn predict(&self, batch: &[ForecastInput]) -> Result<Vec<Prediction>, ForecastError> {
        Ok(batch
            .iter()
            .map(|inp| std::array::from_fn(|h| inp.x[L_HIS - L_PRED + h][1]))
            .collect())
    }
}

impl Forecaster for Persistence {
    fn name(&self) -> &str {
        "persistence"
    }

    fn predict(&self, batch: &[ForecastInput]) -> Result<Vec<Prediction>, ForecastError> {
        Ok(batch
            .iter()
            .map(|inp| [inp.x[L_HIS - 1][0]; L_PRED])
            .collect())
    }
}
