//! # fortune-forecast
//!
//! FORTUNE Module A (paper §III-B, SPEC §2): forecast the 5-minute vehicle
//! counts of each Type-II PoI over the planning horizon (06:00–09:20, 40
//! steps) and turn them into predicted activation windows in slots.
//!
//! The forecasters were trained in Python (`tools/forecast/`); this crate
//! reproduces every rule of `tools/forecast/fcommon.py` (feature tensor,
//! normalisation, outage days, de-normalisation) so that the exported ONNX
//! models see exactly the inputs they were trained on. The flow rules that
//! turn counts into windows (outage, `o*`, smoothing, merging) are not
//! re-implemented here: they live in [`fortune_model::flows`], which was
//! checked bit for bit against the Python code.
//!
//! * [`features`]: per-series normalisation and the `[72, 5]` input tensor;
//! * [`Forecaster`] and its implementations [`OnnxForecaster`] (Transformer,
//!   LSTM), [`SeasonalNaive`] and [`Persistence`];
//! * [`forecast_windows`]: predicted slot windows of every Type-II PoI of a
//!   scenario, with one batched inference call;
//! * [`eval`]: the test-split MSE metrics (a) and (b) of the model card;
//! * [`Ridge`]: a linear autoregressive forecaster fitted with faer;
//! * [`prob`]: P(active), count quantiles and window samples by residual
//!   calibration of any forecaster, conditioned on the counts seen so far;
//!   [`score`]: their test-split scores (Brier, reliability, pinball).

pub mod baselines;
pub mod choice;
pub mod embedded;
pub mod eval;
pub mod features;
pub mod live;
pub mod onnx;
pub mod prob;
pub mod ridge;
pub mod scenario;
pub mod score;
pub mod split;

pub use baselines::{Persistence, SeasonalNaive};
pub use choice::ForecasterKind;
pub use eval::{EvalStats, MseStat, StepAgreement, evaluate_test_split};
pub use features::{DayRef, ForecastInput, SeriesStats};
pub use onnx::OnnxForecaster;
pub use prob::{
    Calibration, N_Q, Observed, ProbForecast, QUANTILE_LEVELS, forecast_distribution,
    forecast_windows_observed, realisations,
};
pub use ridge::Ridge;
pub use scenario::{PoiWindows, forecast_windows, predicted_windows};

use thiserror::Error;

/// Input window length in 5-minute steps (6 h).
pub const L_HIS: usize = 72;
/// Forecast horizon in 5-minute steps (3 h 20 min); equals
/// [`fortune_model::flows::HORIZON_STEPS`].
pub const L_PRED: usize = 40;
/// Features per input token.
pub const N_FEATURES: usize = 5;
/// The only origin the planner uses: 06:00, the first step of the horizon.
pub const PLANNER_ORIGIN: usize = 72;

/// A forecast: `L_PRED` normalised counts (`(c − min) / scale` of the
/// series), step 0 = the origin.
pub type Prediction = [f64; L_PRED];

/// Everything that can go wrong in this crate. Nothing here panics on bad
/// input; every failure is one of these.
#[derive(Debug, Error)]
pub enum ForecastError {
    /// The model file cannot be read (missing, permissions, …).
    #[error("model file {path}: {source}")]
    ModelIo {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The bytes are not an ONNX model tract can load and optimise.
    #[error("model {name}: not a loadable ONNX model: {msg}")]
    ModelCorrupt { name: String, msg: String },
    /// The model loads but does not map `x [batch, 72, 5]` to `y [batch, 40]`.
    #[error("model {name}: shape mismatch: {msg}")]
    ShapeMismatch { name: String, msg: String },
    /// The runtime failed while running a loaded model.
    #[error("model {name}: inference failed: {msg}")]
    Inference { name: String, msg: String },
    /// The model produced NaN or infinity.
    #[error("model {name}: non-finite output {value} in batch row {row}, step {step}")]
    NonFiniteOutput {
        name: String,
        row: usize,
        step: usize,
        value: f32,
    },
    /// A count is NaN, infinite or negative.
    #[error("{at}: {value} is not a finite count >= 0")]
    BadCount { at: String, value: f64 },
    /// Not enough data to build an input window or the normalisation.
    #[error("{at}: history too short: {msg}")]
    ShortHistory { at: String, msg: String },
    /// Anything else wrong with an observation history (dates, order, a
    /// horizon the models were not trained for, a Type-II PoI without one).
    #[error("{at}: {msg}")]
    BadObservations { at: String, msg: String },
    /// A residual calibration that cannot be used (missing model, bad
    /// file, or a pool for another model).
    #[error("calibration of {model}: {msg}")]
    Calibration { model: String, msg: String },
    /// The Basel CSV text passed to [`evaluate_test_split`] is malformed
    /// (the error names the file, line and column).
    #[error(transparent)]
    Basel(#[from] fortune_model::presets::BaselError),
}

/// A forecaster of normalised counts over the `L_PRED` steps after the
/// origin of each input window.
///
/// `predict` returns one [`Prediction`] per input, in order, in normalised
/// units; de-normalise with [`SeriesStats::denorm`]. Implementations are
/// `Send + Sync` so a service can share one behind an `Arc`.
pub trait Forecaster: Send + Sync {
    /// Short stable name (`transformer`, `lstm`, `seasonal_naive`,
    /// `persistence`, `ridge`), as used in `models/metrics.json`.
    fn name(&self) -> &str;
    /// Predictions for a batch of inputs; an empty batch gives an empty
    /// result.
    fn predict(&self, batch: &[ForecastInput]) -> Result<Vec<Prediction>, ForecastError>;
}
