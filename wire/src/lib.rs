//! # fortune-wire
//!
//! The layer between the IPC contract (`fortune-interfaces`: message
//! layouts, topics, QoS) and the model (`fortune-model`): exact conversions
//! of alerts, decisions, segments, plans, windows and fleet state to and
//! from their messages ([`convert`]), and what every process of a
//! deployment does the same way — load the scenario, log, send heartbeats,
//! map errors to exit codes ([`service`]). It links no algorithm crate, so
//! a field client such as `fortune-inject` or `fortune-monitor` carries
//! neither the planner nor the forecaster.

pub mod bridge;
pub mod convert;
pub mod gate;
pub mod service;
