//! # fortune-fleet
//!
//! The fleet executor ([`Fleet`]) runs a plan slot by slot: it reports every
//! UAV's position, energy and activity at each slot boundary and accepts
//! path updates that take effect at a slot boundary (the past cannot be
//! rewritten). [`mission::run_mission`] drives a whole mission in lock-step:
//! offline plan (Module B), then for every slot the alerts that appear are
//! decided by the online adjuster (Module C) before the slot runs, in the
//! method's order; the realised trajectories are scored against ground
//! truth (true Type-II windows and Type-III arrivals). The fleet service
//! journals its mission ([`journal`]) and a restarted fleet resumes from it.

mod executor;
pub mod journal;
pub mod machine;
pub mod mission;

pub use executor::{Fleet, UpdateError};
pub use fortune_model::state::{Activity, FleetState, UavState};
pub use journal::{JournalError, JournaledMission, StepError};
pub use machine::{
    Decided, LoggedDecision, Mission, MissionSnapshot, PathUpdate, PlanRevision, ReplanSummary,
    Replanned,
};
