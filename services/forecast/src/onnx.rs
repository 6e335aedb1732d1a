//! The exported Transformer and LSTM, run with tract.
//!
//! Both ONNX files declare a symbolic batch axis. tract cannot optimise the
//! LSTM for a symbolic batch > 1, and an optimised plan is 14–70× faster than
//! an unoptimised one, so every batch size gets its own concrete,
//! optimised plan, built on first use and cached. [`OnnxForecaster::predict`]
//! splits large batches into chunks of [`MAX_BATCH`] so that an evaluation
//! over thousands of windows builds at most two plans.

use crate::{ForecastError, ForecastInput, Forecaster, L_HIS, L_PRED, N_FEATURES, Prediction};
use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;
use tract_onnx::tract_hir::internal::DimLike;

/// Largest batch run as one plan.
pub const MAX_BATCH: usize = 64;

type Plan = Arc<TypedRunnableModel>;

/// An ONNX forecaster: input `x` f32 `[batch, 72, 5]`, output `y` f32
/// `[batch, 40]` (normalised counts).
pub struct OnnxForecaster {
    name: String,
    /// The parsed model before any batch size is fixed; cloned per plan.
    model: InferenceModel,
    plans: Mutex<HashMap<usize, Plan>>,
}

impl std::fmt::Debug for OnnxForecaster {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxForecaster")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl OnnxForecaster {
    /// Load a model file; `name` is the file stem (`transformer`, `lstm`).
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, ForecastError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|source| ForecastError::ModelIo {
            path: path.display().to_string(),
            source,
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "onnx".into());
        Self::from_bytes(name, &bytes)
    }

    /// Load a model from its bytes. The model is checked eagerly: the
    /// batch-1 plan is built and run once on zeros, so a corrupt file or a
    /// model with the wrong input/output shape fails here, not on the first
    /// forecast.
    pub fn from_bytes(name: impl Into<String>, bytes: &[u8]) -> Result<Self, ForecastError> {
        let name = name.into();
        let corrupt = |e: TractError| ForecastError::ModelCorrupt {
            name: name.clone(),
            msg: format!("{e:#}"),
        };
        let model = tract_onnx::onnx()
            .model_for_read(&mut std::io::Cursor::new(bytes))
            .map_err(corrupt)?;
        check_declared_shapes(&name, &model)?;
        let f = Self {
            name,
            model,
            plans: Mutex::new(HashMap::new()),
        };
        f.run_chunk(&[ForecastInput {
            x: [[0.0; N_FEATURES]; L_HIS],
        }])?;
        Ok(f)
    }

    /// The cached optimised plan for `batch` rows, built if needed.
    fn plan(&self, batch: usize) -> Result<Plan, ForecastError> {
        // A poisoned lock only means another thread panicked while
        // inserting; the map itself is still valid.
        let mut plans = self.plans.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(p) = plans.get(&batch) {
            return Ok(p.clone());
        }
        let plan = self
            .model
            .clone()
            .with_input_fact(0, f32::fact([batch, L_HIS, N_FEATURES]).into())
            .and_then(|m| m.into_optimized())
            .and_then(|m| m.into_runnable())
            .map_err(|e| ForecastError::ShapeMismatch {
                name: self.name.clone(),
                msg: format!(
                    "cannot build a plan for input [{batch}, {L_HIS}, {N_FEATURES}]: {e:#}"
                ),
            })?;
        plans.insert(batch, plan.clone());
        Ok(plan)
    }

    /// One run of at most [`MAX_BATCH`] rows.
    fn run_chunk(&self, chunk: &[ForecastInput]) -> Result<Vec<Prediction>, ForecastError> {
        let b = chunk.len();
        let plan = self.plan(b)?;
        let mut data: Vec<f32> = Vec::with_capacity(b * L_HIS * N_FEATURES);
        for inp in chunk {
            data.extend(inp.to_f32().iter().flatten());
        }
        let inference = |e: TractError| ForecastError::Inference {
            name: self.name.clone(),
            msg: format!("{e:#}"),
        };
        let x = Tensor::from_shape(&[b, L_HIS, N_FEATURES], &data[..]).map_err(inference)?;
        let out = plan.run(tvec!(x.into_tvalue())).map_err(inference)?;
        let y = out.first().ok_or_else(|| ForecastError::ShapeMismatch {
            name: self.name.clone(),
            msg: "the model has no output".into(),
        })?;
        if y.shape() != [b, L_PRED] {
            return Err(ForecastError::ShapeMismatch {
                name: self.name.clone(),
                msg: format!("output shape {:?}, expected [{b}, {L_PRED}]", y.shape()),
            });
        }
        let y = y.cast_to::<f32>().map_err(inference)?;
        let view = y.to_plain_array_view::<f32>().map_err(inference)?;
        let mut preds = vec![[0.0; L_PRED]; b];
        for (i, &v) in view.iter().enumerate() {
            let (row, step) = (i / L_PRED, i % L_PRED);
            if !v.is_finite() {
                return Err(ForecastError::NonFiniteOutput {
                    name: self.name.clone(),
                    row,
                    step,
                    value: v,
                });
            }
            // Python de-normalises `y.astype(float64)`: widen exactly.
            preds[row][step] = f64::from(v);
        }
        Ok(preds)
    }
}

/// Reject a model whose declared input or output shape cannot be
/// `[batch, 72, 5]` → `[batch, 40]`. Dimensions tract does not know yet
/// (symbolic or unset) pass; the batch-1 test run catches the rest.
fn check_declared_shapes(name: &str, model: &InferenceModel) -> Result<(), ForecastError> {
    let bad = |msg: String| ForecastError::ShapeMismatch {
        name: name.to_string(),
        msg,
    };
    if model.inputs.len() != 1 || model.outputs.len() != 1 {
        return Err(bad(format!(
            "{} inputs and {} outputs, expected 1 and 1",
            model.inputs.len(),
            model.outputs.len()
        )));
    }
    for (outlet, want, what) in [
        (
            model.inputs[0],
            &[None, Some(L_HIS), Some(N_FEATURES)][..],
            "input",
        ),
        (model.outputs[0], &[None, Some(L_PRED)][..], "output"),
    ] {
        let fact = model
            .outlet_fact(outlet)
            .map_err(|e| bad(format!("{e:#}")))?;
        let Some(rank) = fact.shape.rank().concretize() else {
            continue;
        };
        let dims: Vec<Option<usize>> = fact
            .shape
            .dims()
            .map(|d| d.concretize().and_then(|d| d.to_usize().ok()))
            .collect();
        let shape_ok = rank as usize == want.len()
            && dims
                .iter()
                .zip(want)
                .all(|(got, want)| want.is_none() || got.is_none() || got == want);
        if !shape_ok {
            return Err(bad(format!(
                "declared {what} shape {:?}, expected {:?} (None = any)",
                dims, want
            )));
        }
    }
    Ok(())
}

impl Forecaster for OnnxForecaster {
    fn name(&self) -> &str {
        &self.name
    }

    fn predict(&self, batch: &[ForecastInput]) -> Result<Vec<Prediction>, ForecastError> {
        let mut out = Vec::with_capacity(batch.len());
        for chunk in batch.chunks(MAX_BATCH) {
            out.extend(self.run_chunk(chunk)?);
        }
        Ok(out)
    }
}
