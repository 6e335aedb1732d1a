//! Traffic-flow rules shared by scenarios and forecasters (SPEC §2).
//!
//! A Type-II PoI observes a traffic series of 5-minute vehicle counts (288
//! *steps* per day, step `k` = minutes `5k … 5k+4` after local midnight).
//! The planning horizon starts at 06:00 (step [`HORIZON_START_STEP`]) and
//! covers [`HORIZON_STEPS`] steps (06:00–09:20); with one-minute slots one
//! step is five slots. A PoI is active where the flow, smoothed by a 3-step
//! moving average, is at or above `o*`.
//!
//! The Python forecaster (`tools/forecast/fcommon.py`) implements the same
//! rules, and the two must agree bit for bit on windows, so every function
//! here fixes its floating-point operation order (noted on each function).
//! Known difference: when a history has no non-outage day, the Python
//! `o_star` pools all history days, while [`o_star`] returns `None` (the
//! scenario presets never reach that case: a usable series has at least one
//! non-outage history day).

use crate::stats;

/// 5-minute steps per day.
pub const STEPS_PER_DAY: usize = 288;
/// First step of the planning horizon: 06:00 (slot 0).
pub const HORIZON_START_STEP: usize = 72;
/// Steps in the planning horizon: 06:00–09:20 (200 one-minute slots).
pub const HORIZON_STEPS: usize = 40;
/// Outage detection covers steps `OUTAGE_FIRST_STEP .. OUTAGE_END_STEP`
/// (06:00–22:00, i.e. 72..=263).
pub const OUTAGE_FIRST_STEP: usize = 72;
pub const OUTAGE_END_STEP: usize = 264;
/// A run of this many consecutive zero counts (one hour) is an outage.
pub const OUTAGE_MIN_RUN: usize = 12;
/// Percentile used for the activation threshold `o*`.
pub const O_STAR_PERCENTILE: f64 = 75.0;

/// Whether a day contains a device outage: at least [`OUTAGE_MIN_RUN`]
/// consecutive zero counts among steps 72..264 (06:00–22:00). A daytime
/// hour without a single vehicle on a measured street is a dead device,
/// not traffic (the data README: handle outages as data quality).
///
/// Only the steps the slice holds are inspected, so a partial day (e.g. the
/// mission day up to 06:00) is never an outage day.
pub fn is_outage_day(counts: &[f64]) -> bool {
    let end = counts.len().min(OUTAGE_END_STEP);
    let mut run = 0usize;
    for &c in counts.get(OUTAGE_FIRST_STEP..end).unwrap_or(&[]) {
        if c == 0.0 {
            run += 1;
            if run >= OUTAGE_MIN_RUN {
                return true;
            }
        } else {
            run = 0;
        }
    }
    false
}

/// The activation threshold `o*` of a series: the 75th percentile of all
/// counts at steps 72..112 (06:00–09:20, 40 per day) pooled over the
/// history days that are not outage days.
///
/// The percentile is numpy's default (`method="linear"`), reproduced to the
/// bit: [`stats::percentile_linear`] of the sorted pooled values.
///
/// Days shorter than 112 counts are ignored (they cannot cover the
/// horizon). Returns `None` when no day qualifies. Counts are expected to
/// be finite; a NaN would sort last (IEEE total order).
pub fn o_star(history_days: &[&[f64]]) -> Option<f64> {
    let horizon = HORIZON_START_STEP..HORIZON_START_STEP + HORIZON_STEPS;
    let mut vals: Vec<f64> = history_days
        .iter()
        .filter(|d| !is_outage_day(d))
        .filter_map(|d| d.get(horizon.clone()))
        .flatten()
        .copied()
        .collect();
    vals.sort_by(f64::total_cmp);
    stats::percentile_linear(&vals, O_STAR_PERCENTILE)
}

/// Centred 3-step moving average. Interior steps average three values,
/// summed left to right: `((c[h−1] + c[h]) + c[h+1]) / 3`; the two edge
/// steps average the two values available: `(c0 + c1) / 2` and
/// `(c[n−2] + c[n−1]) / 2`. A single value is returned as is.
pub fn smooth3(flow: &[f64]) -> Vec<f64> {
    let n = flow.len();
    (0..n)
        .map(|h| {
            let lo = h.saturating_sub(1);
            let hi = (h + 1).min(n - 1);
            let sum = flow[lo..=hi].iter().fold(0.0, |acc, &c| acc + c);
            sum / (hi - lo + 1) as f64
        })
        .collect()
}

/// Activation windows of a flow over the horizon, as inclusive step
/// indices into `flow` (0 = the first step of `flow`):
///
/// 1. `active[h] = smooth3(flow)[h] >= o_star`;
/// 2. a single inactive step with active neighbours on both sides (judged
///    on the mask before merging) becomes active, so two runs separated by
///    exactly one step merge;
/// 3. maximal runs of active steps are the windows; runs shorter than two
///    steps are dropped.
///
/// Windows come out sorted and disjoint, with at least one inactive step
/// between two windows.
pub fn active_windows(flow: &[f64], o_star: f64) -> Vec<[u32; 2]> {
    let active: Vec<bool> = smooth3(flow).iter().map(|&s| s >= o_star).collect();
    windows_of_mask(&active)
}

/// Steps 2 and 3 of [`active_windows`] on an activity mask (also the
/// planning windows of a probabilistic forecast's likely steps).
pub fn windows_of_mask(active: &[bool]) -> Vec<[u32; 2]> {
    let n = active.len();
    let mut merged = active.to_vec();
    for h in 1..n.saturating_sub(1) {
        if !active[h] && active[h - 1] && active[h + 1] {
            merged[h] = true;
        }
    }
    let mut windows = Vec::new();
    let mut h = 0;
    while h < n {
        if !merged[h] {
            h += 1;
            continue;
        }
        let mut e = h;
        while e + 1 < n && merged[e + 1] {
            e += 1;
        }
        if e - h + 1 >= 2 {
            windows.push([h as u32, e as u32]);
        }
        h = e + 1;
    }
    windows
}

/// Step windows to slot windows: step `[s, e]` covers slots
/// `[s·k, e·k + k − 1]` with `k` slots per step.
pub fn steps_to_slots(windows: &[[u32; 2]], slots_per_step: u32) -> Vec<[u32; 2]> {
    let k = slots_per_step;
    windows
        .iter()
        .map(|&[s, e]| [s * k, e * k + k - 1])
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn day_with(f: impl Fn(usize) -> f64) -> Vec<f64> {
        (0..STEPS_PER_DAY).map(f).collect()
    }

    #[test]
    fn outage_needs_twelve_zeros_in_daytime() {
        // Eleven zeros in the daytime: not an outage.
        let d = day_with(|k| if (100..111).contains(&k) { 0.0 } else { 5.0 });
        assert!(!is_outage_day(&d));
        // Twelve: outage.
        let d = day_with(|k| if (100..112).contains(&k) { 0.0 } else { 5.0 });
        assert!(is_outage_day(&d));
        // A whole night of zeros does not count.
        let d = day_with(|k| if !(72..264).contains(&k) { 0.0 } else { 5.0 });
        assert!(!is_outage_day(&d));
        // A run straddling 06:00: 60..=83 are zero, 72..=83 (12 steps) inside.
        let d = day_with(|k| if (60..84).contains(&k) { 0.0 } else { 5.0 });
        assert!(is_outage_day(&d));
        let d = day_with(|k| if (60..83).contains(&k) { 0.0 } else { 5.0 });
        assert!(!is_outage_day(&d));
        // A run ending at 22:00 (252..=263) counts, one starting at 253 does not.
        let d = day_with(|k| if (252..280).contains(&k) { 0.0 } else { 5.0 });
        assert!(is_outage_day(&d));
        let d = day_with(|k| if (253..288).contains(&k) { 0.0 } else { 5.0 });
        assert!(!is_outage_day(&d));
        // Partial day up to 06:00 is never an outage.
        assert!(!is_outage_day(&[0.0; 72]));
    }

    #[test]
    fn o_star_is_numpy_linear_percentile() {
        // One day, steps 72..112 hold 1..=40: n = 40, p = 29.25,
        // v[29] = 30, v[30] = 31 -> 30.25.
        let d = day_with(|k| {
            if (72..112).contains(&k) {
                (k - 71) as f64
            } else {
                1000.0
            }
        });
        assert_eq!(o_star(&[&d]), Some(30.25));
        // Two days: 80 values 1..=40 twice; sorted v[2j] = v[2j+1] = j+1,
        // p = 59.25 -> v[59] = 30, v[60] = 31 -> 30.25.
        assert_eq!(o_star(&[&d, &d]), Some(30.25));
        // An outage day is ignored even if its counts would change o*.
        let out = day_with(|k| if (150..170).contains(&k) { 0.0 } else { 500.0 });
        assert_eq!(o_star(&[&d, &out]), Some(30.25));
        assert_eq!(o_star(&[&out]), None);
        assert_eq!(o_star(&[]), None);
        // Too short to cover the horizon: ignored.
        assert_eq!(o_star(&[&d[..100]]), None);
    }

    #[test]
    fn smooth3_edges_and_interior() {
        assert_eq!(smooth3(&[3.0, 6.0, 9.0, 0.0]), vec![4.5, 6.0, 5.0, 4.5]);
        assert_eq!(smooth3(&[2.0, 4.0]), vec![3.0, 3.0]);
        assert_eq!(smooth3(&[7.0]), vec![7.0]);
        assert!(smooth3(&[]).is_empty());
        // Left-to-right summation, as numpy does for three values.
        let s = smooth3(&[0.1, 0.2, 0.3]);
        assert_eq!(s[1].to_bits(), (((0.1f64 + 0.2) + 0.3) / 3.0).to_bits());
    }

    /// Mask from a compact picture: `#` active, `.` inactive.
    fn mask(p: &str) -> Vec<bool> {
        p.chars().map(|c| c == '#').collect()
    }

    #[test]
    fn mask_merging_and_dropping() {
        // Single-step gaps merge, two-step gaps do not.
        assert_eq!(windows_of_mask(&mask("##.##..##")), vec![[0, 4], [7, 8]]);
        // Two single steps one gap apart merge into a window of three.
        assert_eq!(windows_of_mask(&mask("..#.#..")), vec![[2, 4]]);
        // Alternating steps merge into one window.
        assert_eq!(windows_of_mask(&mask("#.#.#")), vec![[0, 4]]);
        // A lone active step is dropped (after merging had its chance).
        assert_eq!(windows_of_mask(&mask("#..##..#")), vec![[3, 4]]);
        // Edges: a gap at the very first or last step is not merged (one
        // neighbour only), runs touching the edges are kept.
        assert_eq!(windows_of_mask(&mask(".##.")), vec![[1, 2]]);
        assert_eq!(windows_of_mask(&mask("####")), vec![[0, 3]]);
        assert!(windows_of_mask(&mask("#")).is_empty());
        assert!(windows_of_mask(&mask("")).is_empty());
        assert!(windows_of_mask(&mask("....")).is_empty());
    }

    #[test]
    fn windows_threshold_and_edges() {
        // smooth3 = [10, 10, 10, 20/3, 10/3, 0, 0]: the edge step averages
        // two values; o* = 5 keeps [0, 3].
        let f = [10.0, 10.0, 10.0, 10.0, 0.0, 0.0, 0.0];
        assert_eq!(active_windows(&f, 5.0), vec![[0, 3]]);
        // Exactly at the threshold is active.
        assert_eq!(active_windows(&[4.0, 4.0, 4.0], 4.0), vec![[0, 2]]);
        // A run at the end: smoothed [0, 0, 10, 20, 30], the last step
        // averaging (c3 + c4) / 2.
        assert_eq!(
            active_windows(&[0.0, 0.0, 0.0, 30.0, 30.0], 10.0),
            vec![[2, 4]]
        );
        assert_eq!(
            active_windows(&[0.0, 0.0, 0.0, 30.0, 30.0], 25.0),
            Vec::<[u32; 2]>::new()
        );
    }

    #[test]
    fn windows_merge_single_gaps_only() {
        // flow:     9 9 9 0 9 9 9 0 0 9 9 9
        // smoothed: 9 9 6 6 6 9 6 3 3 6 9 9
        let f = [9.0, 9.0, 9.0, 0.0, 9.0, 9.0, 9.0, 0.0, 0.0, 9.0, 9.0, 9.0];
        let sm = smooth3(&f);
        assert_eq!(
            sm,
            vec![9.0, 9.0, 6.0, 6.0, 6.0, 9.0, 6.0, 3.0, 3.0, 6.0, 9.0, 9.0]
        );
        // o* = 7: active 0,1,5,10,11 -> runs [0,1], [5,5], [10,11]; no
        // single-step gaps; [5,5] is dropped.
        assert_eq!(active_windows(&f, 7.0), vec![[0, 1], [10, 11]]);
        // o* = 6: active 0..=6 and 9..=11; the gap 7,8 is two steps.
        assert_eq!(active_windows(&f, 6.0), vec![[0, 6], [9, 11]]);
    }

    #[test]
    fn windows_merge_one_step_gap_and_drop_length_one() {
        // flow:     30 30  0  0 30 30 30  0  0  0 30  0  0
        // smoothed: 30 20 10 10 20 30 20 10  0 10 10 10  0
        let f = [
            30.0, 30.0, 0.0, 0.0, 30.0, 30.0, 30.0, 0.0, 0.0, 0.0, 30.0, 0.0, 0.0,
        ];
        let sm = smooth3(&f);
        assert_eq!(
            sm,
            vec![
                30.0, 20.0, 10.0, 10.0, 20.0, 30.0, 20.0, 10.0, 0.0, 10.0, 10.0, 10.0, 0.0
            ]
        );
        // o* = 15: active 0,1 | 4,5,6 -> [0,1], [4,6].
        assert_eq!(active_windows(&f, 15.0), vec![[0, 1], [4, 6]]);
        // o* = 10: active 0..=7 and 9..=11; step 8 is a single gap -> [0, 11].
        assert_eq!(active_windows(&f, 10.0), vec![[0, 11]]);
        // smoothed of [0, 0, 10, 30, 10, 0, 0] = [0, 10/3, 40/3, 50/3, 40/3,
        // 10/3, 0]: with o* = 15 only step 3 is active -> dropped.
        assert!(active_windows(&[0.0, 0.0, 10.0, 30.0, 10.0, 0.0, 0.0], 15.0).is_empty());
        // ... with o* = 13 steps 2..=4 -> kept.
        assert_eq!(
            active_windows(&[0.0, 0.0, 10.0, 30.0, 10.0, 0.0, 0.0], 13.0),
            vec![[2, 4]]
        );
    }

    #[test]
    fn steps_to_slots_maps_inclusive_ranges() {
        assert_eq!(
            steps_to_slots(&[[0, 1], [10, 39]], 5),
            vec![[0, 9], [50, 199]]
        );
        assert_eq!(steps_to_slots(&[[3, 3]], 1), vec![[3, 3]]);
        assert!(steps_to_slots(&[], 5).is_empty());
    }
}
