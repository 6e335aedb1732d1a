//! Slot-by-slot accounting of one UAV's segments: airborne time, altitude
//! integral, distances, energy and whole collecting slots (SPEC §1 "Time
//! inside a slot"). The evaluator and the validator both read a plan through
//! this; a brute-force 1-second integration in the tests checks it.

use crate::params::Params;
use crate::physics;
use crate::plan::{Segment, SegmentKind};
use crate::scenario::Target;

/// Round-off allowance on times, seconds.
pub const TIME_EPS: f64 = 1e-6;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SlotStats {
    /// Seconds of the slot spent airborne (inside some segment).
    pub airborne_s: f64,
    /// ∫ h dt over the airborne part, m·s.
    pub h_integral: f64,
    /// Horizontal distance flown in the slot, m.
    pub horiz_m: f64,
    /// Signed vertical displacement in the slot, m.
    pub vert_m: f64,
    /// Energy used in the slot, J.
    pub energy_j: f64,
    /// Seconds spent in stationary collect segments, per target (at most a
    /// couple of entries).
    pub collect: Vec<CollectPart>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct CollectPart {
    pub target: Target,
    pub seconds: f64,
    pub x: f64,
    pub y: f64,
    /// Lowest altitude sensed from in this slot.
    pub h_low: f64,
    pub h_high: f64,
}

impl SlotStats {
    /// Mean altitude over the airborne part of the slot.
    pub fn mean_altitude(&self) -> Option<f64> {
        (self.airborne_s > TIME_EPS).then(|| self.h_integral / self.airborne_s)
    }

    /// Eco penalty of this slot: `f_eco(mean altitude) × airborne fraction`.
    pub fn eco_penalty(&self, p: &Params) -> f64 {
        match self.mean_altitude() {
            Some(h) => physics::eco_penalty(p, h) * (self.airborne_s / p.dt_s).min(1.0),
            None => 0.0,
        }
    }

    /// The target this slot collects for, if the whole slot is one stationary
    /// collect at one place.
    pub fn whole_collect(&self, p: &Params) -> Option<&CollectPart> {
        match self.collect.as_slice() {
            [c] if c.seconds >= p.dt_s - TIME_EPS => Some(c),
            _ => None,
        }
    }
}

/// Energy of one segment, J: propulsion at its horizontal speed for its
/// duration plus climbing energy.
pub fn segment_energy(p: &Params, s: &Segment) -> f64 {
    physics::piece_energy_j(p, s.duration().max(0.0), s.horizontal_len(), s.dh())
}

/// Per-slot statistics over the horizon `0..T`; parts of segments outside
/// the horizon are not counted here (the validator flags them).
pub fn slot_stats(p: &Params, segments: &[Segment]) -> Vec<SlotStats> {
    slot_stats_n(p, segments, p.slots as usize)
}

/// [`slot_stats`] over the first `n` slots.
pub fn slot_stats_n(p: &Params, segments: &[Segment], n: usize) -> Vec<SlotStats> {
    let dt = p.dt_s;
    let mut out = vec![SlotStats::default(); n];
    for s in segments {
        let dur = s.duration();
        if dur <= 0.0 {
            continue;
        }
        let e = segment_energy(p, s);
        let dxy = s.horizontal_len();
        let dh = s.dh();
        let stationary = dxy < 1e-9 && dh.abs() < 1e-9;
        let first = ((s.t0 / dt).floor().max(0.0)) as usize;
        let last_excl = (((s.t1 / dt).ceil()).max(0.0) as usize).min(n);
        for (k, st) in out.iter_mut().enumerate().take(last_excl).skip(first) {
            let a = s.t0.max(k as f64 * dt);
            let b = s.t1.min((k + 1) as f64 * dt);
            if b <= a {
                continue;
            }
            let fa = (a - s.t0) / dur;
            let fb = (b - s.t0) / dur;
            let ha = s.from[2] + dh * fa;
            let hb = s.from[2] + dh * fb;
            let frac = fb - fa;
            st.airborne_s += b - a;
            st.h_integral += (b - a) * 0.5 * (ha + hb);
            st.horiz_m += dxy * frac;
            st.vert_m += dh * frac;
            st.energy_j += e * frac;
            if s.kind == SegmentKind::Collect
                && stationary
                && let Some(t) = s.target
            {
                let (x, y, h) = (s.from[0], s.from[1], s.from[2]);
                match st
                    .collect
                    .iter_mut()
                    .find(|c| c.target == t && (c.x - x).abs() < 1e-9 && (c.y - y).abs() < 1e-9)
                {
                    Some(c) => {
                        c.seconds += b - a;
                        c.h_low = c.h_low.min(h);
                        c.h_high = c.h_high.max(h);
                    }
                    None => st.collect.push(CollectPart {
                        target: t,
                        seconds: b - a,
                        x,
                        y,
                        h_low: h,
                        h_high: h,
                    }),
                }
            }
        }
    }
    out
}

/// Total energy of a UAV's segments, J.
pub fn total_energy(p: &Params, segments: &[Segment]) -> f64 {
    segments.iter().map(|s| segment_energy(p, s)).sum()
}
