//! What the online adjuster decides about an alert, as data: shared by
//! Module C, the mission record, the wire and every client that shows a
//! decision, so that none of them needs the adjuster itself.

use crate::alerts::AlertCheck;
use crate::{AlertId, UavId};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Why an alert was rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// The alert itself is malformed or already over.
    Invalid(AlertCheck),
    /// The online method is `none`.
    Disabled,
    /// No UAV can arrive before the deadline and still finish its plan.
    NoFeasibleUav,
    /// No group of at most `max_collectors` UAVs can collect `d_i` in time.
    NoCoveringGroup,
    /// The best group's net benefit is not positive.
    NotWorthIt,
    /// Arrived with another schema version (services only).
    SchemaMismatch,
    /// Its id was decided before for an alert with other contents
    /// (services only).
    IdConflict,
}

impl fmt::Display for RejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(c) => write!(f, "invalid alert: {c:?}"),
            Self::Disabled => f.write_str("online adjustment disabled"),
            Self::NoFeasibleUav => {
                f.write_str("no UAV can reach it in time and still finish its plan")
            }
            Self::NoCoveringGroup => {
                f.write_str("no group within the collision limit can collect the data in time")
            }
            Self::NotWorthIt => f.write_str("net benefit of the best group is not positive"),
            Self::SchemaMismatch => f.write_str("message schema version mismatch"),
            Self::IdConflict => {
                f.write_str("alert id already decided for an alert with other contents")
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "decision", rename_all = "snake_case")]
pub enum Decision {
    Accepted {
        group: Vec<UavId>,
        delta_j: f64,
    },
    /// `code` is machine-readable; the record's `reason` is the text.
    Rejected {
        code: RejectReason,
        delta_j: Option<f64>,
    },
}

/// One alert and what was decided (compute time lives elsewhere, so that
/// records of two runs compare equal).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DecisionRecord {
    pub alert: AlertId,
    pub slot: u32,
    #[serde(flatten)]
    pub decision: Decision,
    /// Human-readable reason.
    pub reason: String,
}

impl DecisionRecord {
    /// The record of `decision`, with its human-readable reason.
    pub fn new(alert: AlertId, slot: u32, decision: Decision) -> Self {
        let reason = match &decision {
            Decision::Accepted { group, delta_j } => {
                format!("accepted: {} UAV(s), net benefit {delta_j:.4}", group.len())
            }
            Decision::Rejected { code, .. } => code.to_string(),
        };
        Self {
            alert,
            slot,
            decision,
            reason,
        }
    }

    pub fn accepted(&self) -> bool {
        matches!(self.decision, Decision::Accepted { .. })
    }
}
