//! # fortune-adjust
//!
//! Module C of FORTUNE (paper §III-B, Alg. 5–6): when a Type-III alert
//! appears at slot `t`, find the UAVs that can reach it after their current
//! task and still finish their remaining pre-planned visits and fly home
//! (SubM C.1, candidate feasible set), form cooperative groups under the
//! collision limit whose joint available data covers the requirement, score
//! each group by net benefit — reward minus extra flight and hover energy,
//! plan disturbance and eco penalty, all in reward units — and insert the
//! best group if its net benefit is positive (SubM C.2). The online baselines
//! (`dist`, `reward`, `random`, `none`) share the same feasibility rules.

mod adjuster;
mod lookahead;
mod prefetch;

pub use adjuster::{Adjuster, AdjusterConfig, OnlineMethod};
pub use fortune_model::alerts::{
    AlertCheck, AlertLine, LineError, alerts_from_lines, check_alert, parse_alert_lines,
};
pub use fortune_model::decision::{Decision, DecisionRecord, RejectReason};
pub use lookahead::{Backlog, Lookahead, LookaheadStats};
pub use prefetch::{Prefetch, PrefetchStats};
