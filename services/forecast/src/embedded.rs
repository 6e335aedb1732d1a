//! The exported models, embedded so that binaries need no model files.

pub const TRANSFORMER_ONNX: &[u8] = include_bytes!("../../../models/transformer.onnx");
pub const LSTM_ONNX: &[u8] = include_bytes!("../../../models/lstm.onnx");
/// The fitted ridge forecaster (`fortune forecast train-ridge`).
pub const RIDGE_JSON: &str = include_str!("../../../models/ridge.json");
/// Residual pools of every model (`fortune forecast calibrate`).
pub const CALIBRATION_JSON: &str = include_str!("../../../models/calibration.json");
