//! The exported models, embedded so that binaries need no model files.

pub const TRANSFORMER_ONNX: &[u8] = include_bytes!("../../../models/transformer.onnx");
pub const LSTM_ONNX: &[u8] = include_bytes!("../../../models/lstm.onnx");
