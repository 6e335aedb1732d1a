//! # fortune-services
//!
//! The FORTUNE processes (SPEC §5). Each module is one service's logic,
//! generic over the iceoryx2 service type (`ipc` across processes, `local`
//! in unit tests); the binaries in `src/bin` only parse arguments ([`args`], shared
//! with the supervisor `fortune up`), create the node and call `serve`.
//!
//! ```text
//! forecast ──windows──▶ plan ──plan, priority──▶ adjust ──updates, decisions──▶ fleet
//!                                   ▲  alerts, closes          slot-done ▲        │
//!                         inject ───┘                                    └────────┘ state
//! ```

pub mod adjust;
pub mod args;
pub mod fleet;
pub mod forecast;
pub mod journal;
pub mod plan;
pub mod routes;

// Shared with the clients, which link only the wire crate.
pub use fortune_wire::convert as wire;
pub use fortune_wire::service as common;

#[cfg(test)]
mod inprocess_tests;
