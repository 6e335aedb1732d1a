//! The fleet as the ground station sees it at a slot boundary: where each
//! UAV is, what it does and how much energy it has left. Produced by the
//! fleet executor, carried on the wire, shown by clients.

use crate::plan::SegmentKind;
use crate::{Target, UavId};
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activity {
    Ground,
    Climb,
    Descend,
    Cruise,
    Hover,
    Collect,
    Landed,
}

/// One UAV at a slot boundary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UavState {
    pub uav: UavId,
    pub slot: u32,
    /// Position at the start of the slot.
    pub pos: [f64; 3],
    /// Slot-average horizontal speed over the previous slot, m/s.
    pub speed: f64,
    pub energy_used_j: f64,
    pub energy_left_j: f64,
    pub activity: Activity,
    /// What it collects for, or flies to collect for next.
    pub target: Option<Target>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FleetState {
    pub slot: u32,
    pub uavs: Vec<UavState>,
}

impl Activity {
    /// What a UAV flying a segment of this kind is doing.
    pub fn of(kind: SegmentKind) -> Self {
        match kind {
            SegmentKind::Climb => Activity::Climb,
            SegmentKind::Descend => Activity::Descend,
            SegmentKind::Cruise => Activity::Cruise,
            SegmentKind::Hover => Activity::Hover,
            SegmentKind::Collect => Activity::Collect,
        }
    }
}
