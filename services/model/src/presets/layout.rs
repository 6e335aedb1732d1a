//! Synthetic city geometry: PoI sites, depot sites on the map edge, and
//! buildings placed with clearances (see `docs/scenario-presets.md`).

use super::{PresetError, round_to};
use crate::geometry::Rect;
use crate::scenario::Building;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// PoIs and alerts keep this distance from the map edge, m.
pub(crate) const POI_EDGE_MARGIN_M: f64 = 100.0;
/// Depots sit this far inside the map edge, m.
pub(crate) const DEPOT_INSET_M: f64 = 20.0;
/// Largest shift of a depot along the edge from its even spacing, m.
const DEPOT_JITTER_M: f64 = 40.0;
/// Buildings per km² of map.
pub(crate) const BUILDINGS_PER_KM2: f64 = 2.5;
/// Footprint side lengths, m.
const FOOTPRINT_MIN_M: f64 = 60.0;
const FOOTPRINT_MAX_M: f64 = 250.0;
/// Building heights, m.
const HEIGHT_MIN_M: f64 = 20.0;
const HEIGHT_MAX_M: f64 = 180.0;
/// Share of buildings that must be too tall to overfly.
const TALL_SHARE: f64 = 0.2;
/// Gap between two inflated footprints, and between an inflated footprint
/// and the map edge, m: a corridor always remains, so the free space is
/// connected and every PoI and depot can be reached by a detour.
pub(crate) const BUILDING_GAP_M: f64 = 40.0;
/// Distance from every PoI, alert and depot to every inflated footprint, m.
pub(crate) const POINT_CLEARANCE_M: f64 = 30.0;
/// Attempts to place one building before it is skipped.
const BUILDING_ATTEMPTS: usize = 200;
/// A segment-blocking building is centred at this fraction range of the
/// segment between its two PoIs, jittered by up to this many metres.
const SEGMENT_SPAN: (f64, f64) = (0.2, 0.8);
const SEGMENT_JITTER_M: f64 = 20.0;

/// `n` PoI sites uniform in the map, [`POI_EDGE_MARGIN_M`] from the edges.
pub(crate) fn poi_sites(rng: &mut ChaCha8Rng, side: f64, n: usize) -> Vec<[f64; 2]> {
    (0..n).map(|_| interior_point(rng, side)).collect()
}

/// A point uniform in the map, [`POI_EDGE_MARGIN_M`] from the edges, to 0.1 m.
pub(crate) fn interior_point(rng: &mut ChaCha8Rng, side: f64) -> [f64; 2] {
    let (lo, hi) = (POI_EDGE_MARGIN_M, side - POI_EDGE_MARGIN_M);
    [
        round_to(rng.random_range(lo..hi), 1),
        round_to(rng.random_range(lo..hi), 1),
    ]
}

/// Number of depot sites for a square map: 8 for 3 km, 10 for 4 km, 12 for 5 km.
pub(crate) fn depot_count(side: f64) -> usize {
    ((2.0 * side / 1000.0).round() as usize + 2).clamp(8, 12)
}

/// Depot sites evenly spaced along a square [`DEPOT_INSET_M`] inside the
/// map edge, from a random starting offset, each shifted along the edge by
/// up to [`DEPOT_JITTER_M`].
pub(crate) fn depot_sites(rng: &mut ChaCha8Rng, side: f64) -> Vec<[f64; 2]> {
    let n = depot_count(side);
    let inner = side - 2.0 * DEPOT_INSET_M;
    let perimeter = 4.0 * inner;
    let spacing = perimeter / n as f64;
    let offset = rng.random_range(0.0..spacing);
    (0..n)
        .map(|k| {
            let jitter = rng.random_range(-DEPOT_JITTER_M..DEPOT_JITTER_M);
            let s = (offset + k as f64 * spacing + jitter).rem_euclid(perimeter);
            // Walk the inner square counter-clockwise from its lower-left corner.
            let (x, y) = match (s / inner).floor() as u32 {
                0 => (s, 0.0),
                1 => (inner, s - inner),
                2 => (3.0 * inner - s, inner),
                _ => (0.0, perimeter - s),
            };
            let x =
                (x.clamp(0.0, inner) + DEPOT_INSET_M).clamp(DEPOT_INSET_M, side - DEPOT_INSET_M);
            let y =
                (y.clamp(0.0, inner) + DEPOT_INSET_M).clamp(DEPOT_INSET_M, side - DEPOT_INSET_M);
            [round_to(x, 1), round_to(y, 1)]
        })
        .collect()
}

/// Euclidean distance from a point to a rectangle (0 inside).
pub(crate) fn distance_to_rect(p: [f64; 2], r: &Rect) -> f64 {
    let dx = (r.x_min - p[0]).max(0.0).max(p[0] - r.x_max);
    let dy = (r.y_min - p[1]).max(0.0).max(p[1] - r.y_max);
    dx.hypot(dy)
}

/// At least `gap` apart along x or along y (so also diagonally).
fn separated(a: &Rect, b: &Rect, gap: f64) -> bool {
    a.x_max + gap <= b.x_min
        || b.x_max + gap <= a.x_min
        || a.y_max + gap <= b.y_min
        || b.y_max + gap <= a.y_min
}

fn inflated(b: &Building, d: f64) -> Rect {
    Rect::new(b.x_min, b.y_min, b.x_max, b.y_max).inflate(d)
}

/// Place about [`BUILDINGS_PER_KM2`] buildings per km². Every other one
/// (even indices) is centred near a random point of the straight segment
/// between two random PoIs, so that some PoI-to-PoI legs are blocked; the
/// rest are uniform in the map. A placement that breaks a clearance is
/// redrawn, up to [`BUILDING_ATTEMPTS`] times, then skipped. Afterwards at
/// least [`TALL_SHARE`] of the buildings are made taller than
/// `h_max − delta_safe`, so that no UAV can overfly them.
pub(crate) fn buildings(
    rng: &mut ChaCha8Rng,
    side: f64,
    pois: &[[f64; 2]],
    depots: &[[f64; 2]],
    delta_safe: f64,
    h_max: f64,
) -> Result<Vec<Building>, PresetError> {
    let area_km2 = side * side / 1.0e6;
    let target = (BUILDINGS_PER_KM2 * area_km2).round() as usize;
    let mut placed: Vec<Building> = Vec::with_capacity(target);
    for b in 0..target {
        let across_segment = b % 2 == 0 && pois.len() >= 2;
        for _ in 0..BUILDING_ATTEMPTS {
            let w = rng.random_range(FOOTPRINT_MIN_M..FOOTPRINT_MAX_M);
            let d = rng.random_range(FOOTPRINT_MIN_M..FOOTPRINT_MAX_M);
            let (cx, cy) = if across_segment {
                let i = rng.random_range(0..pois.len());
                // A different second PoI: shift by 1..len so j != i.
                let j = (i + rng.random_range(1..pois.len())) % pois.len();
                let u = rng.random_range(SEGMENT_SPAN.0..SEGMENT_SPAN.1);
                let (a, c) = (pois[i], pois[j]);
                (
                    a[0] + u * (c[0] - a[0])
                        + rng.random_range(-SEGMENT_JITTER_M..SEGMENT_JITTER_M),
                    a[1] + u * (c[1] - a[1])
                        + rng.random_range(-SEGMENT_JITTER_M..SEGMENT_JITTER_M),
                )
            } else {
                (rng.random_range(0.0..side), rng.random_range(0.0..side))
            };
            let cand = Building {
                x_min: round_to(cx - w / 2.0, 1),
                y_min: round_to(cy - d / 2.0, 1),
                x_max: round_to(cx + w / 2.0, 1),
                y_max: round_to(cy + d / 2.0, 1),
                height_m: 0.0,
            };
            let r = inflated(&cand, delta_safe);
            let edge = BUILDING_GAP_M;
            let inside = r.x_min >= edge
                && r.y_min >= edge
                && r.x_max <= side - edge
                && r.y_max <= side - edge;
            if !inside
                || placed
                    .iter()
                    .any(|o| !separated(&r, &inflated(o, delta_safe), BUILDING_GAP_M))
                || pois
                    .iter()
                    .chain(depots)
                    .any(|&p| distance_to_rect(p, &r) < POINT_CLEARANCE_M)
            {
                continue;
            }
            let height_m = round_to(rng.random_range(HEIGHT_MIN_M..HEIGHT_MAX_M), 1);
            placed.push(Building { height_m, ..cand });
            break;
        }
    }
    if placed.is_empty() && target > 0 {
        return Err(PresetError::Placement {
            what: "buildings",
            attempts: target * BUILDING_ATTEMPTS,
        });
    }
    // Tall: the inflated box reaches above h_max, so only a detour passes.
    let tall_from = h_max - delta_safe;
    let need = (TALL_SHARE * placed.len() as f64).ceil() as usize;
    let mut short: Vec<usize> = (0..placed.len())
        .filter(|&i| placed[i].height_m <= tall_from)
        .collect();
    let mut tall = placed.len() - short.len();
    while tall < need && !short.is_empty() {
        let k = short.swap_remove(rng.random_range(0..short.len()));
        // At least one metre above the limit so rounding cannot undo it.
        let lo = (tall_from + 1.0).min(HEIGHT_MAX_M);
        placed[k].height_m = round_to(rng.random_range(lo..=HEIGHT_MAX_M.max(lo)), 1);
        tall += 1;
    }
    Ok(placed)
}

/// Is `p` at least [`POINT_CLEARANCE_M`] from every inflated footprint?
pub(crate) fn clear_of_buildings(p: [f64; 2], buildings: &[Building], delta_safe: f64) -> bool {
    buildings
        .iter()
        .all(|b| distance_to_rect(p, &inflated(b, delta_safe)) >= POINT_CLEARANCE_M)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn depots_lie_on_the_inner_square() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for side in [3000.0, 4000.0, 5000.0] {
            let d = depot_sites(&mut rng, side);
            assert_eq!(d.len(), depot_count(side));
            for p in d {
                let on_edge = [p[0], p[1], side - p[0], side - p[1]]
                    .iter()
                    .any(|v| (v - DEPOT_INSET_M).abs() < 0.06);
                assert!(on_edge, "{p:?} on side {side}");
                assert!(
                    p.iter()
                        .all(|v| (DEPOT_INSET_M - 0.06..=side - DEPOT_INSET_M + 0.06).contains(v))
                );
            }
        }
        assert_eq!(
            (
                depot_count(3000.0),
                depot_count(4000.0),
                depot_count(5000.0)
            ),
            (8, 10, 12)
        );
    }

    #[test]
    fn distance_to_rect_is_euclidean() {
        let r = Rect::new(0.0, 0.0, 10.0, 10.0);
        assert_eq!(distance_to_rect([5.0, 5.0], &r), 0.0);
        assert_eq!(distance_to_rect([15.0, 5.0], &r), 5.0);
        assert_eq!(distance_to_rect([13.0, 14.0], &r), 5.0);
    }
}
