//! One leg of flight between two stops, laid out in whole slots.
//!
//! A leg departs at a slot boundary, changes altitude at the start, cruises
//! along an obstacle-free polyline at one speed level, changes altitude at
//! the end and hovers out the rest of its last slot (SPEC §1: "a flight that
//! ends mid-slot waits"); a landing leg ends on the ground instead. Because
//! every leg starts on a slot boundary its per-slot energy and eco penalty do
//! not depend on *when* it is flown, so they are computed once per scenario
//! and the decoder only adds numbers.
//!
//! C5 (slot-average horizontal speed changes ≤ `max_dv_xy`) is met by
//! choosing the distance flown in each slot: the first and last slot of a
//! leg border hover/ground slots (average 0), so the per-slot distances form
//! a sequence that starts and ends below `max_dv_xy·dt` and changes by at
//! most that much from slot to slot. Within a slot the UAV flies at the
//! chosen level and hovers for the remainder (the paper neglects
//! acceleration energy; SPEC defines C5 on slot averages).

use fortune_model::plan::{Segment, SegmentKind};
use fortune_model::timeline::{self, TIME_EPS};
use fortune_model::{Params, physics};
use nalgebra::Point2;

/// Where a leg ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LegEnd {
    /// Hover at the destination until the end of the last slot.
    Hover,
    /// Land: the sortie ends when the descent touches the ground.
    Land,
}

/// A leg flown at one speed level, laid out from time 0 (slot boundary).
#[derive(Clone, Debug, PartialEq)]
pub struct LegProfile {
    /// Slots the leg occupies (its last slot ends with hover, or landing).
    pub slots: u32,
    pub energy_j: f64,
    /// Σ over its slots of the eco penalty (airborne fraction × f_eco).
    pub eco: f64,
    /// Segments with times relative to the departure boundary.
    pub segments: Vec<Segment>,
}

/// Geometry of a leg: the horizontal polyline and the altitudes.
#[derive(Clone, Debug)]
pub struct LegGeometry<'a> {
    pub path: &'a [Point2<f64>],
    pub length: f64,
    pub h_from: f64,
    pub h_cruise: f64,
    pub h_to: f64,
    pub end: LegEnd,
}

/// Safety factor on the C5 step so that round-off never trips the validator.
const C5_SAFETY: f64 = 0.999;
/// Largest number of slots a single leg may take.
const MAX_LEG_SLOTS: u32 = 400;

/// Per-slot distance envelope for `k` slots with capacities `caps`: the
/// largest sequence below the caps that rises from 0 and falls back to 0 by
/// at most `step` per slot (a Lipschitz envelope).
fn envelope(caps: &[f64], step: f64, out: &mut Vec<f64>) {
    let k = caps.len();
    out.clear();
    for s in 0..k {
        // Virtual zero-capacity slots before (index −1) and after (index k).
        let mut x = step * (s as f64 + 1.0);
        x = x.min(step * (k - s) as f64);
        for (j, &c) in caps.iter().enumerate() {
            x = x.min(c + step * (s as f64 - j as f64).abs());
        }
        out.push(x.max(0.0));
    }
}

/// `Σ_{s<k} min(s + 1, k − s)`: the slot distances of a pure C5 ramp over
/// `k` slots, in units of the ramp's step.
fn ramp_sum(k: u32) -> f64 {
    let k = k as f64;
    ((k + 1.0) / 2.0).floor() * ((k + 1.0) / 2.0).ceil()
}

/// Lay out a leg at speed `v`, or `None` if it cannot be flown (e.g. the
/// vertical changes do not fit).
pub fn layout(p: &Params, g: &LegGeometry, v: f64) -> Option<LegProfile> {
    let mut scratch = Scratch::default();
    let (slots, energy_j, eco) = layout_cost(p, g, v, &mut scratch)?;
    Some(LegProfile {
        slots,
        energy_j,
        eco,
        segments: scratch.segments,
    })
}

/// Buffers [`layout_cost`] reuses from call to call.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    caps: Vec<f64>,
    dists: Vec<f64>,
    corners: Vec<Point2<f64>>,
    segments: Vec<Segment>,
    /// Per slot: airborne seconds and ∫ h dt.
    slots: Vec<(f64, f64)>,
    /// Calls of [`layout_cost`] with this scratch (what pricing saves is
    /// counted in these).
    pub layouts: u64,
}

impl Scratch {
    /// Swap the segments the last [`layout_cost`] left here with `into`
    /// (keeps a priced layout without copying it).
    pub fn swap_segments(&mut self, into: &mut Vec<Segment>) {
        std::mem::swap(&mut self.segments, into);
    }
}

/// What a leg costs at speed `v`, without its segments: `(slots,
/// energy_j, eco)` as [`layout`] gives them, or `None` where [`layout`]
/// gives `None`; the segments are left in `scratch`. Planners compare many
/// candidate legs and keep one; this prices the others without allocating.
/// Energy and eco come from the accounting the evaluator uses
/// (`timeline::total_energy`, and `timeline::slot_stats_n` reduced to what
/// the eco penalty reads), bit for bit.
pub fn layout_cost(
    p: &Params,
    g: &LegGeometry,
    v: f64,
    scratch: &mut Scratch,
) -> Option<(u32, f64, f64)> {
    let Scratch {
        caps,
        dists,
        corners,
        segments,
        slots,
        layouts,
    } = scratch;
    *layouts += 1;
    let k = slot_distances(p, g, v, caps, dists)?;
    if k == 0 {
        return Some((0, 0.0, 0.0));
    }
    build_segments(p, g, v, dists, corners, segments);
    let energy_j = timeline::total_energy(p, segments);
    // `timeline::slot_stats_n` and `SlotStats::eco_penalty` reduced to the
    // two sums the eco penalty reads, in the same order.
    let dt = p.dt_s;
    let n = k as usize + 1;
    slots.clear();
    slots.resize(n, (0.0, 0.0));
    for s in segments.iter() {
        let dur = s.duration();
        if dur <= 0.0 {
            continue;
        }
        let dh = s.dh();
        let first = ((s.t0 / dt).floor().max(0.0)) as usize;
        let last_excl = (((s.t1 / dt).ceil()).max(0.0) as usize).min(n);
        for (k, st) in slots.iter_mut().enumerate().take(last_excl).skip(first) {
            let a = s.t0.max(k as f64 * dt);
            let b = s.t1.min((k + 1) as f64 * dt);
            if b <= a {
                continue;
            }
            let fa = (a - s.t0) / dur;
            let fb = (b - s.t0) / dur;
            let ha = s.from[2] + dh * fa;
            let hb = s.from[2] + dh * fb;
            st.0 += b - a;
            st.1 += (b - a) * 0.5 * (ha + hb);
        }
    }
    let eco = slots
        .iter()
        .map(|&(airborne_s, h_integral)| {
            if airborne_s > TIME_EPS {
                physics::eco_penalty(p, h_integral / airborne_s) * (airborne_s / p.dt_s).min(1.0)
            } else {
                0.0
            }
        })
        .sum();
    Some((k, energy_j, eco))
}

/// A lower bound on the slots of any leg whose path is at least `length`
/// metres long, at any speed level and altitude; `None` if no such leg can
/// be flown at all. These are the two tests [`slot_distances`] skips a slot
/// count on, at the fastest level: they only get harder to pass with a
/// longer path or a slower level, so the real count is never below this.
/// Screening (Module C) uses it to discard a UAV before laying out its legs.
pub fn min_slots(p: &Params, length: f64) -> Option<u32> {
    min_slots_at(p, length, p.v_max(), 0.0)
}

/// [`min_slots`] at the speed level `v`, for a leg that also changes
/// altitude for `vertical_s` seconds at its ends (time its first and last
/// slots cannot cruise): no such leg of that level whose path is at least
/// `length` metres long takes fewer slots.
pub(crate) fn min_slots_at(p: &Params, length: f64, v: f64, vertical_s: f64) -> Option<u32> {
    if length <= 1e-9 {
        return Some(0);
    }
    let dt = p.dt_s;
    let step = p.max_dv_xy * dt * C5_SAFETY;
    // The vertical time fits in the first and last slot or not at all; a
    // cap is never below zero, so only what fits is taken off.
    let vertical_s = vertical_s.clamp(0.0, dt);
    (1..=MAX_LEG_SLOTS).find(|&kk| {
        (kk as f64 * (v * dt) - vertical_s * v) * (1.0 + 1e-9) >= length
            && ramp_sum(kk) * step * (1.0 + 1e-9) >= length
    })
}

/// Slots of the leg `g` at speed `v`, as [`layout_cost`] counts them, without
/// laying it out; `None` where [`layout_cost`] gives `None`.
pub fn slots_at(p: &Params, g: &LegGeometry, v: f64, scratch: &mut Scratch) -> Option<u32> {
    slot_distances(p, g, v, &mut scratch.caps, &mut scratch.dists)
}

/// The distance flown in each slot of the leg (into `dists`) and the number
/// of slots; `Some(0)` for a leg with nothing to fly, `None` if it cannot
/// be flown.
fn slot_distances(
    p: &Params,
    g: &LegGeometry,
    v: f64,
    caps: &mut Vec<f64>,
    dists: &mut Vec<f64>,
) -> Option<u32> {
    let dt = p.dt_s;
    let tv0 = (g.h_cruise - g.h_from).abs() / p.v_vertical;
    let tv1 = (g.h_cruise - g.h_to).abs() / p.v_vertical;
    let step = p.max_dv_xy * dt * C5_SAFETY;
    let d = g.length;
    dists.clear();
    if d <= 1e-9 {
        // Pure altitude change (or nothing at all).
        if tv0 + tv1 <= 1e-12 {
            return Some(0);
        }
        let k = ((tv0 + tv1) / dt).ceil().max(1.0) as u32;
        dists.resize(k as usize, 0.0);
        return Some(k);
    }
    for kk in 1..=MAX_LEG_SLOTS {
        // No slot flies more than `v·dt` (its capacity, which the envelope
        // never exceeds): fewer slots than `d / (v·dt)` cannot cover the
        // leg, whatever the round-off of their sum.
        if kk as f64 * (v * dt) * (1.0 + 1e-9) < d {
            continue;
        }
        // Nor can the C5 ramp: slot s flies at most `step · min(s + 1,
        // kk − s)`, so kk slots cover at most `step · ramp_sum(kk)`. The
        // envelope below costs kk² and would find the same; skipping here
        // keeps a leg that small `max_dv_xy` makes long (or impossible) at
        // linear cost. The envelope never exceeds these terms and a
        // floating-point sum is monotone in its terms, so no leg the
        // envelope would accept is skipped.
        if ramp_sum(kk) * step * (1.0 + 1e-9) < d {
            continue;
        }
        caps.clear();
        let n = kk as usize;
        for s in 0..n {
            let mut avail = dt;
            if s == 0 {
                avail -= tv0;
            }
            if s == n - 1 {
                avail -= tv1;
            }
            caps.push((v * avail).max(0.0));
        }
        envelope(caps, step, dists);
        let total: f64 = dists.iter().sum();
        if total >= d {
            let scale = d / total;
            for x in dists.iter_mut() {
                *x *= scale;
            }
            return Some(kk);
        }
    }
    None
}

/// Walks a polyline by arc length.
struct Walker<'a> {
    pts: &'a [Point2<f64>],
    seg: usize,
    /// Distance already covered on the current polyline piece.
    along: f64,
}

impl<'a> Walker<'a> {
    fn new(pts: &'a [Point2<f64>]) -> Self {
        Self {
            pts,
            seg: 0,
            along: 0.0,
        }
    }

    fn pos(&self) -> Point2<f64> {
        if self.seg + 1 >= self.pts.len() {
            return *self.pts.last().expect("non-empty path");
        }
        let a = self.pts[self.seg];
        let b = self.pts[self.seg + 1];
        let len = (b - a).norm();
        if len <= 0.0 {
            return a;
        }
        a + (b - a) * (self.along / len)
    }

    /// Advance by `dist`, returning the points passed (piece ends) and the
    /// final position, so a cruise can be split at polyline corners.
    fn advance(&mut self, mut dist: f64, out: &mut Vec<Point2<f64>>) {
        out.clear();
        while self.seg + 1 < self.pts.len() {
            let a = self.pts[self.seg];
            let b = self.pts[self.seg + 1];
            let len = (b - a).norm();
            let rest = len - self.along;
            if dist < rest - 1e-9 {
                self.along += dist;
                out.push(self.pos());
                return;
            }
            dist -= rest.max(0.0);
            self.seg += 1;
            self.along = 0.0;
            out.push(b);
            if dist <= 1e-9 {
                return;
            }
        }
    }
}

fn p3(p: Point2<f64>, h: f64) -> [f64; 3] {
    [p.x, p.y, h]
}

/// The segments of a leg with the given per-slot distances, into `segs`.
fn build_segments(
    p: &Params,
    g: &LegGeometry,
    v: f64,
    dists: &[f64],
    corners: &mut Vec<Point2<f64>>,
    segs: &mut Vec<Segment>,
) {
    let dt = p.dt_s;
    let start = g.path[0];
    segs.clear();
    let mut t = 0.0;
    let mut pos = start;
    let mut h = g.h_from;
    let vertical =
        |segs: &mut Vec<Segment>, t: &mut f64, pos: Point2<f64>, h: &mut f64, to: f64| {
            if (to - *h).abs() <= 1e-12 {
                return;
            }
            let dur = (to - *h).abs() / p.v_vertical;
            segs.push(Segment {
                kind: if to > *h {
                    SegmentKind::Climb
                } else {
                    SegmentKind::Descend
                },
                t0: *t,
                t1: *t + dur,
                from: p3(pos, *h),
                to: p3(pos, to),
                speed: None,
                target: None,
            });
            *t += dur;
            *h = to;
        };
    let hover_until =
        |segs: &mut Vec<Segment>, t: &mut f64, pos: Point2<f64>, h: f64, until: f64| {
            if until - *t > 1e-9 {
                segs.push(Segment {
                    kind: SegmentKind::Hover,
                    t0: *t,
                    t1: until,
                    from: p3(pos, h),
                    to: p3(pos, h),
                    speed: None,
                    target: None,
                });
            }
            *t = until.max(*t);
        };
    vertical(segs, &mut t, pos, &mut h, g.h_cruise);
    let mut walker = Walker::new(g.path);
    let n = dists.len();
    for (s, &x) in dists.iter().enumerate() {
        let slot_end = (s + 1) as f64 * dt;
        if x > 1e-9 {
            walker.advance(x, corners);
            // The final corner of the last slot is the destination itself.
            if s == n - 1
                && let Some(last) = corners.last_mut()
            {
                *last = *g.path.last().expect("non-empty path");
            }
            for &c in corners.iter() {
                let len = (c - pos).norm();
                if len <= 1e-9 {
                    continue;
                }
                let dur = len / v;
                segs.push(Segment {
                    kind: SegmentKind::Cruise,
                    t0: t,
                    t1: t + dur,
                    from: p3(pos, h),
                    to: p3(c, h),
                    speed: Some(v),
                    target: None,
                });
                t += dur;
                pos = c;
            }
        }
        if s == n - 1 {
            pos = *g.path.last().expect("non-empty path");
            vertical(segs, &mut t, pos, &mut h, g.h_to);
            if g.end == LegEnd::Hover {
                hover_until(segs, &mut t, pos, h, slot_end);
            }
        } else {
            hover_until(segs, &mut t, pos, h, slot_end);
        }
    }
    // Snap the final time onto the slot boundary for hover legs so the next
    // stop starts exactly there.
    if g.end == LegEnd::Hover
        && let Some(last) = segs.last_mut()
    {
        last.t1 = n as f64 * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geom(
        path: &[Point2<f64>],
        h_from: f64,
        h_cruise: f64,
        h_to: f64,
        end: LegEnd,
    ) -> LegGeometry<'_> {
        let length = path.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        LegGeometry {
            path,
            length,
            h_from,
            h_cruise,
            h_to,
            end,
        }
    }

    #[test]
    fn envelope_rises_and_falls() {
        let mut out = Vec::new();
        envelope(&[1200.0, 1200.0, 1200.0], 720.0, &mut out);
        assert_eq!(out, vec![720.0, 1200.0, 720.0]);
        envelope(&[450.0, 1200.0, 1200.0], 720.0, &mut out);
        assert_eq!(out, vec![450.0, 1170.0, 720.0]);
    }

    #[test]
    fn ramp_sum_is_the_sum_of_the_ramp() {
        for k in 1..=MAX_LEG_SLOTS {
            let direct: u32 = (0..k).map(|s| (s + 1).min(k - s)).sum();
            assert_eq!(ramp_sum(k), direct as f64, "k = {k}");
        }
    }

    /// [`slot_distances`] without the ramp skip, as it was: the skip must
    /// change no layout, only the time it takes.
    fn slot_distances_reference(
        p: &Params,
        g: &LegGeometry,
        v: f64,
        dists: &mut Vec<f64>,
    ) -> Option<u32> {
        let dt = p.dt_s;
        let tv0 = (g.h_cruise - g.h_from).abs() / p.v_vertical;
        let tv1 = (g.h_cruise - g.h_to).abs() / p.v_vertical;
        let step = p.max_dv_xy * dt * C5_SAFETY;
        let d = g.length;
        let mut caps = Vec::new();
        for kk in 1..=MAX_LEG_SLOTS {
            if kk as f64 * (v * dt) * (1.0 + 1e-9) < d {
                continue;
            }
            caps.clear();
            let n = kk as usize;
            for s in 0..n {
                let mut avail = dt;
                if s == 0 {
                    avail -= tv0;
                }
                if s == n - 1 {
                    avail -= tv1;
                }
                caps.push((v * avail).max(0.0));
            }
            envelope(&caps, step, dists);
            let total: f64 = dists.iter().sum();
            if total >= d {
                let scale = d / total;
                for x in dists.iter_mut() {
                    *x *= scale;
                }
                return Some(kk);
            }
        }
        None
    }

    #[test]
    fn skipping_what_the_ramp_cannot_cover_changes_no_layout() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(15);
        let (mut caps, mut dists, mut reference) = (Vec::new(), Vec::new(), Vec::new());
        let mut flown = 0;
        for _ in 0..1000 {
            let p = Params {
                max_dv_xy: [0.01, 0.1, 0.5, 2.0, 12.0, 100.0][rng.random_range(0..6)],
                ..Params::default()
            };
            let v = p.speeds[rng.random_range(0..3)];
            let len = 10f64.powf(rng.random_range(0.0..5.5));
            let path = [Point2::new(0.0, 0.0), Point2::new(len, 0.0)];
            let h = [0.0, 60.0, 120.0];
            let g = geom(
                &path,
                h[rng.random_range(0..3)],
                130.0,
                h[rng.random_range(0..3)],
                LegEnd::Hover,
            );
            let got = slot_distances(&p, &g, v, &mut caps, &mut dists);
            let want = slot_distances_reference(&p, &g, v, &mut reference);
            assert_eq!(got, want, "{len} m at {v} m/s, max_dv_xy {}", p.max_dv_xy);
            if got.is_some() {
                flown += 1;
                assert_eq!(dists, reference);
            }
        }
        assert!(flown > 150, "only {flown} legs flyable");
    }

    #[test]
    fn leg_respects_c5_and_covers_the_distance() {
        let p = Params::default();
        let path = [
            Point2::new(0.0, 0.0),
            Point2::new(3000.0, 0.0),
            Point2::new(3000.0, 1500.0),
        ];
        for &v in &p.speeds {
            let g = geom(&path, 60.0, 130.0, 55.0, LegEnd::Hover);
            let prof = layout(&p, &g, v).unwrap();
            let mut local = p.clone();
            local.slots = prof.slots + 2;
            let stats = timeline::slot_stats(&local, &prof.segments);
            let mut prev = 0.0;
            let mut total = 0.0;
            for st in &stats {
                let a = st.horiz_m / p.dt_s;
                assert!(
                    (a - prev).abs() <= p.max_dv_xy + 1e-9,
                    "speed {v}: {prev} -> {a}"
                );
                prev = a;
                total += st.horiz_m;
            }
            assert!((total - 4500.0).abs() < 1e-6);
            let last = prof.segments.last().unwrap();
            assert_eq!(last.t1, prof.slots as f64 * p.dt_s);
            assert_eq!(last.to, [3000.0, 1500.0, 55.0]);
            // Contiguous.
            for w in prof.segments.windows(2) {
                assert!((w[0].t1 - w[1].t0).abs() < 1e-9);
                assert_eq!(w[0].to, w[1].from);
            }
        }
    }

    #[test]
    fn faster_levels_need_no_more_slots() {
        let p = Params::default();
        let path = [Point2::new(0.0, 0.0), Point2::new(5000.0, 0.0)];
        let g = geom(&path, 0.0, 130.0, 60.0, LegEnd::Hover);
        let k: Vec<u32> = p
            .speeds
            .iter()
            .map(|&v| layout(&p, &g, v).unwrap().slots)
            .collect();
        assert!(k[0] >= k[1] && k[1] >= k[2], "{k:?}");
    }

    #[test]
    fn landing_leg_ends_on_the_ground() {
        let p = Params::default();
        let path = [Point2::new(0.0, 0.0), Point2::new(800.0, 0.0)];
        let g = geom(&path, 60.0, 60.0, 0.0, LegEnd::Land);
        let prof = layout(&p, &g, 14.0).unwrap();
        let last = prof.segments.last().unwrap();
        assert_eq!(last.kind, SegmentKind::Descend);
        assert_eq!(last.to[2], 0.0);
        assert!(last.t1 <= prof.slots as f64 * p.dt_s);
    }

    #[test]
    fn zero_leg_is_empty() {
        let p = Params::default();
        let path = [Point2::new(5.0, 5.0)];
        let g = LegGeometry {
            path: &path,
            length: 0.0,
            h_from: 60.0,
            h_cruise: 60.0,
            h_to: 60.0,
            end: LegEnd::Hover,
        };
        let prof = layout(&p, &g, 8.0).unwrap();
        assert_eq!(prof.slots, 0);
        assert!(prof.segments.is_empty());
    }

    /// Envelope total of `k` slots for the leg (what `slot_distances` tests).
    fn covered(p: &Params, g: &LegGeometry, v: f64, k: u32) -> f64 {
        let dt = p.dt_s;
        let tv0 = (g.h_cruise - g.h_from).abs() / p.v_vertical;
        let tv1 = (g.h_cruise - g.h_to).abs() / p.v_vertical;
        let n = k as usize;
        let caps: Vec<f64> = (0..n)
            .map(|s| {
                let mut avail = dt;
                if s == 0 {
                    avail -= tv0;
                }
                if s == n - 1 {
                    avail -= tv1;
                }
                (v * avail).max(0.0)
            })
            .collect();
        let mut out = Vec::new();
        envelope(&caps, p.max_dv_xy * dt * C5_SAFETY, &mut out);
        out.iter().sum()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// `layout_cost` prices a leg exactly as `layout` does, both as the
        /// evaluator prices the leg's segments (bit for bit), and the slot
        /// count is the least that covers the leg (the slot counts skipped
        /// without trying them could not have).
        #[test]
        fn layout_cost_equals_layout(
            pts in proptest::collection::vec((0.0f64..5000.0, 0.0f64..5000.0), 1..5),
            short in proptest::prelude::any::<bool>(),
            h_from in proptest::prop_oneof![proptest::strategy::Just(0.0), 0.0f64..150.0],
            h_cruise in 30.0f64..150.0,
            h_to in proptest::prop_oneof![proptest::strategy::Just(0.0), 0.0f64..150.0],
            land in proptest::prelude::any::<bool>(),
            level in 0usize..3,
        ) {
            let p = Params::default();
            // Short legs too (a few metres, or none), where slots are few.
            let mut path: Vec<Point2<f64>> = pts
                .iter()
                .map(|&(x, y)| if short { Point2::new(x / 1000.0, y / 1000.0) } else { Point2::new(x, y) })
                .collect();
            if short && path.len() == 1 {
                path.push(path[0]);
            }
            let end = if land { LegEnd::Land } else { LegEnd::Hover };
            let g = geom(&path, h_from, h_cruise, h_to, end);
            let v = p.speeds[level];
            let mut scratch = Scratch::default();
            // Twice through the same scratch: nothing carries over.
            for _ in 0..2 {
                let full = layout(&p, &g, v);
                let cost = layout_cost(&p, &g, v, &mut scratch);
                match (&full, cost) {
                    (None, None) => {}
                    (Some(f), Some((k, e, eco))) => {
                        // The evaluator's own accounting of the segments.
                        let stats = timeline::slot_stats_n(&p, &f.segments, f.slots as usize + 1);
                        let reference: f64 = stats.iter().map(|s| s.eco_penalty(&p)).sum();
                        proptest::prop_assert_eq!(f.eco.to_bits(), reference.to_bits());
                        let reference = timeline::total_energy(&p, &f.segments);
                        proptest::prop_assert_eq!(f.energy_j.to_bits(), reference.to_bits());
                        proptest::prop_assert_eq!(f.slots, k);
                        proptest::prop_assert_eq!(f.energy_j.to_bits(), e.to_bits());
                        proptest::prop_assert_eq!(f.eco.to_bits(), eco.to_bits());
                        if g.length > 1e-9 && k > 1 {
                            proptest::prop_assert!(covered(&p, &g, v, k - 1) < g.length);
                        }
                    }
                    _ => proptest::prop_assert!(false, "layout {:?} vs cost {:?}", full.map(|f| f.slots), cost),
                }
            }
        }
    }
}
