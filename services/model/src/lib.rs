//! # fortune-model
//!
//! The FORTUNE problem model (paper §II, SPEC §1): parameters, physics,
//! geometry, scenarios and presets, plans, the evaluator (rewards and
//! metrics) and the validator (constraints C1–C5). No I/O and no IPC: every
//! function takes values and returns values, so planners, services and tests
//! share one definition of the problem.

pub mod alerts;
pub mod decision;
pub mod evaluate;
pub mod flows;
pub mod geometry;
pub mod ids;
mod json;
pub mod limits;
pub mod observations;
pub mod params;
pub mod physics;
pub mod plan;
pub mod presets;
pub mod scenario;
pub mod seed;
pub mod state;
pub mod stats;
pub mod timeline;
pub mod validate;

pub use ids::*;
pub use params::Params;
pub use scenario::*;
