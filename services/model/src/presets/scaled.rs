//! Scaled synthetic scenarios for the latency and scale benchmarks
//! (issue 7): any number of UAVs and of offline tasks, on a map whose area
//! grows with the number of tasks so that the density of work stays that
//! of the `s3` preset.
//!
//! Everything is drawn with the same building blocks and value ranges as
//! the synthetic presets (`s1`–`s3`, `stress`): PoI sites, depots and
//! buildings from [`super::layout`] (2.5 buildings per km², the same
//! clearances, at least 20 % too tall to overfly), PoI values, synthetic
//! Type-II windows (1–3 windows of 5–10 slots), UAVs (300 kJ, ρ uniform
//! [0.8, 1.2]) and Type-III alerts. Only the counts and the map side differ:
//!
//! * **Tasks.** `tasks` offline tasks exactly (a task is one Type-I PoI or
//!   one Type-II window). As in `s3` (20 Type-I + 20 Type-II PoIs, 2 windows
//!   per Type-II PoI on average), about a third of the tasks are Type-I
//!   PoIs (`round(tasks / 3)`); the rest are the windows of Type-II PoIs,
//!   added one PoI at a time until the count is reached (the last PoI keeps
//!   only its first windows if all of them would overshoot).
//! * **Map.** A square of area `tasks × 25/60 km²` (the `s3` density: 5 × 5
//!   km for its expected 60 tasks), side rounded to 10 m, at least 1 km.
//!   Depots: 8–12 along the edge as in the presets.
//!
//! Randomness: every part draws from its own `ChaCha8Rng` stream, seeded
//! with the seed and numbered [`STREAM_BASE`] + part (the part numbers of
//! the presets), so the same `(uavs, tasks, seed)` gives the same scenario,
//! byte for byte, and scaled scenarios are unrelated to the presets.

use super::{
    POI_DATA_MBIT, POI_H_M, POI_REWARD, Part, PresetError, UAV_DATA_RATE_MBIT, UAV_RHO, alerts,
    layout, synthetic_windows, uniform,
};
use crate::ids::{PoiId, UavId};
use crate::params::Params;
use crate::scenario::{MapSpec, Poi, PoiKind, SCENARIO_SCHEMA, SCENARIO_VERSION, Scenario, Uav};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

/// Why a scaled scenario could not be generated.
#[derive(Debug, Error, PartialEq)]
pub enum ScaledError {
    #[error("{what} must be in 1..={max}, got {got}")]
    BadCount {
        what: &'static str,
        got: usize,
        max: usize,
    },
    #[error("the horizon cannot hold a synthetic Type-II window")]
    NoWindow,
    #[error(transparent)]
    Preset(#[from] PresetError),
}

/// First stream number of scaled scenarios; the presets use `0 … 7 × 16`.
pub const STREAM_BASE: u64 = 4096;
/// Map area per offline task, km²: `s3` has 5 × 5 km for 20 Type-I PoIs
/// and 20 Type-II PoIs with 2 windows each on average (60 tasks).
pub const KM2_PER_TASK: f64 = 25.0 / 60.0;
/// Smallest map side, m.
pub const MIN_SIDE_M: f64 = 1000.0;
/// Largest counts accepted (the map would exceed the scenario limits far
/// later; this only guards against typos).
pub const MAX_COUNT: usize = 100_000;
/// Battery of every UAV, J (the `s1`–`s3` value).
const BATTERY_J: f64 = 300_000.0;

fn part_rng(seed: u64, part: Part) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(STREAM_BASE + part as u64);
    rng
}

/// Side of the square map for `tasks` offline tasks, m.
pub fn side_m(tasks: usize) -> f64 {
    let side = (tasks as f64 * KM2_PER_TASK).sqrt() * 1000.0;
    ((side / 10.0).round() * 10.0).max(MIN_SIDE_M)
}

/// Number of Type-I PoIs for `tasks` offline tasks.
pub fn type_i_count(tasks: usize) -> usize {
    (tasks as f64 / 3.0).round() as usize
}

/// A scaled synthetic scenario with `uavs` UAVs and exactly `tasks` offline
/// tasks (see the module docs). It passes [`Scenario::validate`].
pub fn generate_scaled(uavs: usize, tasks: usize, seed: u64) -> Result<Scenario, ScaledError> {
    for (what, got) in [("uavs", uavs), ("tasks", tasks)] {
        if got == 0 || got > MAX_COUNT {
            return Err(ScaledError::BadCount {
                what,
                got,
                max: MAX_COUNT,
            });
        }
    }
    let params = Params::default();
    let side = side_m(tasks);
    let type_i = type_i_count(tasks);

    // Type-II windows first (their own stream): they fix the PoI count.
    let mut rng = part_rng(seed, Part::Windows);
    let mut type_ii: Vec<Vec<[u32; 2]>> = Vec::new();
    let mut left = tasks - type_i;
    while left > 0 {
        let mut w = synthetic_windows(&mut rng, &params);
        if w.is_empty() {
            // Only a horizon too short for one window: impossible with the
            // defaults, but never loop forever.
            return Err(ScaledError::NoWindow);
        }
        w.truncate(left);
        left -= w.len();
        type_ii.push(w);
    }
    let n_pois = type_i + type_ii.len();

    let mut rng = part_rng(seed, Part::Layout);
    let sites = layout::poi_sites(&mut rng, side, n_pois);
    let depots = layout::depot_sites(&mut rng, side);
    let buildings = layout::buildings(
        &mut rng,
        side,
        &sites,
        &depots,
        params.delta_safe,
        params.h_max,
    )?;

    let mut rng = part_rng(seed, Part::PoiValues);
    let mut type_ii = type_ii.into_iter();
    let mut pois = Vec::with_capacity(n_pois);
    for (i, &[x, y]) in sites.iter().enumerate() {
        let (kind, windows) = if i < type_i {
            (PoiKind::TypeI, Vec::new())
        } else {
            (PoiKind::TypeII, type_ii.next().unwrap_or_default())
        };
        pois.push(Poi {
            id: PoiId(i as u32),
            kind,
            x,
            y,
            h_poi: uniform(&mut rng, POI_H_M, 1),
            data_mbit: uniform(&mut rng, POI_DATA_MBIT, 2),
            reward: uniform(&mut rng, POI_REWARD, 2),
            windows,
            observations: None,
        });
    }

    let mut rng = part_rng(seed, Part::Uavs);
    let uav_list = (0..uavs)
        .map(|m| Uav {
            id: UavId(m as u32),
            start: depots[rng.random_range(0..depots.len())],
            end: depots[rng.random_range(0..depots.len())],
            battery_j: BATTERY_J,
            data_rate_mbit: UAV_DATA_RATE_MBIT,
            rho: uniform(&mut rng, UAV_RHO, 3),
        })
        .collect();

    let mut rng = part_rng(seed, Part::Alerts);
    let alert_list = alerts(&mut rng, &params, side, &buildings)?;

    let scenario = Scenario {
        schema: SCENARIO_SCHEMA.to_string(),
        version: SCENARIO_VERSION,
        name: format!("scaled-u{uavs}-t{tasks}-seed{seed}"),
        preset: Some("scaled".to_string()),
        seed: Some(seed),
        params,
        map: MapSpec {
            width_m: side,
            height_m: side,
        },
        buildings,
        pois,
        uavs: uav_list,
        alerts: alert_list,
    };
    scenario.validate().map_err(PresetError::Invalid)?;
    Ok(scenario)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Rect;

    #[test]
    fn sizes_validate_and_have_exactly_the_tasks_asked_for() {
        for (uavs, tasks) in [(1, 1), (20, 20), (40, 40), (100, 100), (200, 200), (40, 60)] {
            for seed in 0..3 {
                let sc = generate_scaled(uavs, tasks, seed).unwrap();
                assert_eq!(sc.validate(), Ok(()));
                assert_eq!(sc.uavs.len(), uavs);
                assert_eq!(sc.offline_tasks().len(), tasks, "{uavs} x {tasks}");
                let n1 = sc.pois.iter().filter(|p| p.kind == PoiKind::TypeI).count();
                assert_eq!(n1, type_i_count(tasks));
                for q in sc.pois.iter().filter(|p| p.kind == PoiKind::TypeII) {
                    assert!((1..=3).contains(&q.windows.len()));
                    for w in &q.windows {
                        assert!((5..=10).contains(&(w[1] - w[0] + 1)));
                    }
                }
                assert_eq!(sc.map.width_m, side_m(tasks));
                assert!(sc.uavs.iter().all(|u| u.battery_j == 300_000.0));
            }
        }
    }

    #[test]
    fn same_seed_same_bytes_and_seeds_differ() {
        let a = generate_scaled(30, 45, 5).unwrap().to_json();
        assert_eq!(a, generate_scaled(30, 45, 5).unwrap().to_json());
        assert_ne!(a, generate_scaled(30, 45, 6).unwrap().to_json());
        assert_eq!(Scenario::from_json(&a).unwrap().to_json(), a);
    }

    #[test]
    fn density_follows_s3() {
        // s3's side for its expected 60 tasks, and area ∝ tasks.
        assert_eq!(side_m(60), 5000.0);
        let a = |t: usize| side_m(t).powi(2);
        // Within the rounding of the side to 10 m.
        assert!((a(200) / a(20) / 10.0 - 1.0).abs() < 0.01);
        assert_eq!(side_m(1), MIN_SIDE_M);
    }

    #[test]
    fn buildings_follow_the_preset_rules() {
        let sc = generate_scaled(200, 200, 1).unwrap();
        let side = sc.map.width_m;
        let target = (2.5 * side * side / 1e6_f64).round() as usize;
        assert!(sc.buildings.len() * 10 >= target * 9);
        let d = sc.params.delta_safe;
        let tall = sc
            .buildings
            .iter()
            .filter(|b| b.height_m > sc.params.h_max - d)
            .count();
        assert!(tall * 5 >= sc.buildings.len());
        for b in &sc.buildings {
            let r = Rect::new(b.x_min, b.y_min, b.x_max, b.y_max).inflate(d);
            for q in &sc.pois {
                assert!(layout::distance_to_rect([q.x, q.y], &r) >= 30.0);
            }
        }
    }

    #[test]
    fn bad_counts_are_errors() {
        assert_eq!(
            generate_scaled(0, 10, 1),
            Err(ScaledError::BadCount {
                what: "uavs",
                got: 0,
                max: MAX_COUNT
            })
        );
        assert!(matches!(
            generate_scaled(10, 0, 1),
            Err(ScaledError::BadCount { what: "tasks", .. })
        ));
    }
}
