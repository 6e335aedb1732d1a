//! Forecast inference benchmark (tract, the committed ONNX models): one
//! batched call for 1, 10 and 40 Type-II PoIs of a generated `city`
//! scenario's histories. Targets: ≤ 300 µs for batch 1, ≤ 2 ms for 40.
//!
//! Run: `cargo bench -p fortune-benches --bench forecast`.

use criterion::{Criterion, criterion_group, criterion_main};
use fortune_forecast::{Forecaster, OnnxForecaster};
use fortune_model::presets::{self, Preset};
use fortune_model::scenario::PoiKind;
use std::hint::black_box;

fn inference(c: &mut Criterion) {
    let sc = presets::generate(Preset::City, 1, None).expect("preset");
    let inputs: Vec<_> = sc
        .pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .map(|p| {
            fortune_forecast::scenario::poi_input(
                "poi",
                p.observations.as_ref().expect("city has histories"),
            )
            .expect("input")
            .input
        })
        .collect();
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/../models");
    let mut g = c.benchmark_group("forecast_inference");
    for name in ["transformer", "lstm"] {
        let f = OnnxForecaster::from_path(format!("{models}/{name}.onnx")).expect("model loads");
        for batch in [1usize, 10, 40] {
            let b: Vec<_> = inputs.iter().cycle().take(batch).cloned().collect();
            f.predict(&b)
                .expect("warm-up builds the plan for this batch size");
            g.bench_function(format!("{name}/batch{batch}"), |bn| {
                bn.iter(|| black_box(f.predict(black_box(&b)).expect("predict")))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, inference);
criterion_main!(benches);
