//! Seeded scenario presets (SPEC §2 and §7): `s1`, `s2`, `s3`, `stress`,
//! `city`, `basel` and `basel-dense`. The same preset and seed give the same scenario, byte for
//! byte (`Scenario::to_json`); how each part is drawn is written down in
//! `docs/scenario-presets.md`.
//!
//! Every part of a scenario draws from its own ChaCha8 stream (seeded with
//! the seed, stream number = preset × 16 + part), so that, e.g., the Basel
//! series picked do not move the buildings, and two presets with the same
//! seed are unrelated. Changing a stream number or the order of draws
//! inside a part changes every scenario of that preset: treat both as part
//! of the format.

pub mod basel;
pub mod calendar;
mod city;
mod layout;
pub mod scaled;

pub use basel::{BaselData, BaselError, BaselSeries};

use crate::flows::{self, HORIZON_START_STEP, HORIZON_STEPS};
use crate::ids::{AlertId, PoiId, UavId};
use crate::params::Params;
use crate::scenario::{
    Alert, MapSpec, ObservationDay, Observations, Poi, PoiKind, SCENARIO_SCHEMA, SCENARIO_VERSION,
    Scenario, ScenarioError, Uav,
};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// A built-in scenario family (SPEC §2 table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Preset {
    S1,
    S2,
    S3,
    Stress,
    City,
    Basel,
    /// `basel` with 40 Type-II PoIs on real series, 10 Type-I PoIs and 10
    /// UAVs of 200 kJ: more work than the fleet can do (SPEC §7). Last in
    /// the enum because the discriminant numbers the random streams.
    BaselDense,
}

impl Preset {
    pub const ALL: [Preset; 7] = [
        Preset::S1,
        Preset::S2,
        Preset::S3,
        Preset::Stress,
        Preset::City,
        Preset::Basel,
        Preset::BaselDense,
    ];

    /// The command-line name: `s1 s2 s3 stress city basel basel-dense`.
    pub fn name(self) -> &'static str {
        match self {
            Preset::S1 => "s1",
            Preset::S2 => "s2",
            Preset::S3 => "s3",
            Preset::Stress => "stress",
            Preset::City => "city",
            Preset::Basel => "basel",
            Preset::BaselDense => "basel-dense",
        }
    }

    /// Whether [`generate`] needs [`BaselData`] for this preset.
    pub fn needs_basel_data(self) -> bool {
        matches!(self, Preset::Basel | Preset::BaselDense)
    }

    fn spec(self) -> Spec {
        let base = Spec {
            uavs: 20,
            side_m: 4000.0,
            type_i: 10,
            type_ii: 10,
            battery_j: 300_000.0,
            t0: 0,
            windows: WindowSource::Synthetic,
        };
        match self {
            Preset::S1 => Spec {
                side_m: 3000.0,
                ..base
            },
            Preset::S2 => Spec {
                uavs: 30,
                type_i: 15,
                type_ii: 15,
                ..base
            },
            Preset::S3 => Spec {
                uavs: 40,
                side_m: 5000.0,
                type_i: 20,
                type_ii: 20,
                ..base
            },
            Preset::Stress => Spec {
                type_i: 30,
                type_ii: 60,
                battery_j: 200_000.0,
                ..base
            },
            Preset::City => Spec {
                t0: 60,
                windows: WindowSource::City,
                ..base
            },
            Preset::Basel => Spec {
                t0: 60,
                windows: WindowSource::Basel,
                ..base
            },
            Preset::BaselDense => Spec {
                uavs: 10,
                type_ii: 40,
                battery_j: 200_000.0,
                t0: 60,
                windows: WindowSource::Basel,
                ..base
            },
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Preset {
    type Err = PresetError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| PresetError::UnknownPreset(s.to_string()))
    }
}

/// Why a preset could not be generated.
#[derive(Debug, Error, PartialEq)]
pub enum PresetError {
    #[error("unknown preset {0:?} (expected one of s1, s2, s3, stress, city, basel, basel-dense)")]
    UnknownPreset(String),
    #[error(
        "presets basel and basel-dense need the Basel traffic data (data/basel-radar); none was given"
    )]
    MissingBaselData,
    #[error("the preset needs {needed} usable Basel series, the data has {usable}")]
    NotEnoughSeries { usable: usize, needed: usize },
    #[error("series {series}: {msg}")]
    Series { series: String, msg: String },
    #[error("could not place {what} within {attempts} attempts")]
    Placement { what: &'static str, attempts: usize },
    /// A generated scenario failed `Scenario::validate`: a bug in a preset.
    #[error("generated scenario is invalid: {0}")]
    Invalid(#[from] ScenarioError),
}

/// Where Type-II windows come from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum WindowSource {
    /// 1–3 random windows of 5–10 slots.
    Synthetic,
    /// From generated 5-minute counts (flow rules of SPEC §2).
    City,
    /// From the Basel series (flow rules of SPEC §2).
    Basel,
}

#[derive(Clone, Copy, Debug)]
struct Spec {
    uavs: usize,
    side_m: f64,
    type_i: usize,
    type_ii: usize,
    battery_j: f64,
    t0: u32,
    windows: WindowSource,
}

/// PoI value ranges (SPEC §1).
const POI_H_M: (f64, f64) = (50.0, 100.0);
const POI_DATA_MBIT: (f64, f64) = (40.0, 100.0);
const POI_REWARD: (f64, f64) = (2.0, 5.0);
/// Synthetic Type-II windows: how many per PoI and how long (slots).
const SYN_WINDOWS: (u32, u32) = (1, 3);
const SYN_WINDOW_LEN: (u32, u32) = (5, 10);
/// Type-III alerts (SPEC §1).
const ALERTS_AT_T0: usize = 10;
const ALERT_RATE_PER_SLOT: f64 = 0.3;
/// Poisson arrivals stop this many slots before the end (`T − 11`), so that
/// the longest alert still ends inside the horizon.
const ALERT_TAIL_SLOTS: u32 = 11;
const ALERT_DURATION: (u32, u32) = (5, 10);
const ALERT_H_M: (f64, f64) = (50.0, 100.0);
const ALERT_DATA_MBIT: (f64, f64) = (40.0, 120.0);
const ALERT_REWARD: (f64, f64) = (4.0, 8.0);
const ALERT_ATTEMPTS: usize = 10_000;
/// UAVs (SPEC §1).
const UAV_DATA_RATE_MBIT: f64 = 10.0;
const UAV_RHO: (f64, f64) = (0.8, 1.2);
/// One 5-minute step is five one-minute slots.
const SLOTS_PER_STEP: u32 = 5;

/// The independent random streams of a scenario.
#[derive(Clone, Copy)]
enum Part {
    Layout = 1,
    PoiValues = 2,
    Windows = 3,
    Traffic = 4,
    SeriesPick = 5,
    Uavs = 6,
    Alerts = 7,
}

fn part_rng(seed: u64, preset: Preset, part: Part) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(preset as u64 * 16 + part as u64);
    rng
}

/// `v` rounded to `decimals` decimals; `k / 10^d` is the double nearest to
/// the decimal, so the JSON shows the short form.
pub(crate) fn round_to(v: f64, decimals: i32) -> f64 {
    let s = 10f64.powi(decimals);
    (v * s).round() / s
}

fn uniform(rng: &mut ChaCha8Rng, (lo, hi): (f64, f64), decimals: i32) -> f64 {
    round_to(rng.random_range(lo..hi), decimals)
}

/// Generate a preset scenario. `basel` is needed for [`Preset::Basel`]
/// and [`Preset::BaselDense`] only (ignored otherwise). The result passes [`Scenario::validate`].
pub fn generate(
    preset: Preset,
    seed: u64,
    basel: Option<&BaselData>,
) -> Result<Scenario, PresetError> {
    let spec = preset.spec();
    // Fail before any work when the data is missing.
    if preset.needs_basel_data() && basel.is_none() {
        return Err(PresetError::MissingBaselData);
    }
    let params = Params {
        t0: spec.t0,
        ..Params::default()
    };
    let side = spec.side_m;
    let n_pois = spec.type_i + spec.type_ii;

    let mut rng = part_rng(seed, preset, Part::Layout);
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

    let type_ii = match spec.windows {
        WindowSource::Synthetic => {
            let mut rng = part_rng(seed, preset, Part::Windows);
            (0..spec.type_ii)
                .map(|_| (synthetic_windows(&mut rng, &params), None))
                .collect()
        }
        WindowSource::City => {
            let mut rng = part_rng(seed, preset, Part::Traffic);
            let first_day = city::first_day(&mut rng);
            let mut out = Vec::with_capacity(spec.type_ii);
            for j in 0..spec.type_ii {
                let days = city::street_days(&mut rng, first_day);
                let (w, obs) = observed(format!("synthetic:city-{}", spec.type_i + j), &days)?;
                out.push((w, Some(obs)));
            }
            out
        }
        WindowSource::Basel => {
            let data = basel.ok_or(PresetError::MissingBaselData)?;
            // `series()` is sorted by id, so the pick depends on the seed only.
            let mut usable: Vec<&BaselSeries> =
                data.series().iter().filter(|s| s.is_usable()).collect();
            // One series per Type-II PoI.
            if usable.len() < spec.type_ii {
                return Err(PresetError::NotEnoughSeries {
                    usable: usable.len(),
                    needed: spec.type_ii,
                });
            }
            let mut rng = part_rng(seed, preset, Part::SeriesPick);
            usable.shuffle(&mut rng);
            let mut out = Vec::with_capacity(spec.type_ii);
            for s in usable.into_iter().take(spec.type_ii) {
                let (w, obs) = observed(s.id.clone(), &s.days)?;
                out.push((w, Some(obs)));
            }
            out
        }
    };

    let mut rng = part_rng(seed, preset, Part::PoiValues);
    let mut type_ii = type_ii.into_iter();
    let mut pois = Vec::with_capacity(n_pois);
    for (i, &[x, y]) in sites.iter().enumerate() {
        let kind = if i < spec.type_i {
            PoiKind::TypeI
        } else {
            PoiKind::TypeII
        };
        let (windows, observations) = match kind {
            PoiKind::TypeI => (Vec::new(), None),
            // One entry per Type-II PoI was built above.
            PoiKind::TypeII => type_ii.next().unwrap_or_default(),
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
            observations,
        });
    }

    let mut rng = part_rng(seed, preset, Part::Uavs);
    let uavs = (0..spec.uavs)
        .map(|m| Uav {
            id: UavId(m as u32),
            start: depots[rng.random_range(0..depots.len())],
            end: depots[rng.random_range(0..depots.len())],
            battery_j: spec.battery_j,
            data_rate_mbit: UAV_DATA_RATE_MBIT,
            rho: uniform(&mut rng, UAV_RHO, 3),
        })
        .collect();

    let mut rng = part_rng(seed, preset, Part::Alerts);
    let alerts = alerts(&mut rng, &params, side, &buildings)?;

    let scenario = Scenario {
        schema: SCENARIO_SCHEMA.to_string(),
        version: SCENARIO_VERSION,
        name: format!("{preset}-seed{seed}"),
        preset: Some(preset.name().to_string()),
        seed: Some(seed),
        params,
        map: MapSpec {
            width_m: side,
            height_m: side,
        },
        buildings,
        pois,
        uavs,
        alerts,
    };
    scenario.validate()?;
    Ok(scenario)
}

/// 1–3 windows of 5–10 slots inside `[t0, T−1]`, sorted, with at least one
/// free slot between two windows: the slack left after the windows and
/// their minimum gaps is split at sorted uniform offsets.
fn synthetic_windows(rng: &mut ChaCha8Rng, p: &Params) -> Vec<[u32; 2]> {
    let span = p.slots - p.t0;
    let mut k = rng.random_range(SYN_WINDOWS.0..=SYN_WINDOWS.1);
    let mut lens: Vec<u32> = (0..k)
        .map(|_| rng.random_range(SYN_WINDOW_LEN.0..=SYN_WINDOW_LEN.1))
        .collect();
    // Only a horizon shorter than three windows could need this.
    while k > 0 && lens.iter().sum::<u32>() + (k - 1) > span {
        lens.pop();
        k -= 1;
    }
    let slack = span - (lens.iter().sum::<u32>() + k.saturating_sub(1));
    let mut offsets: Vec<u32> = (0..k).map(|_| rng.random_range(0..=slack)).collect();
    offsets.sort_unstable();
    let mut windows = Vec::with_capacity(k as usize);
    let mut before = 0; // slots taken by earlier windows and their gaps
    for (len, off) in lens.into_iter().zip(offsets) {
        let s = p.t0 + off + before;
        windows.push([s, s + len - 1]);
        before += len + 1;
    }
    windows
}

/// Observations and true windows of a Type-II PoI from its days (oldest
/// first, the last is the mission day): history = every day before the
/// last, today = the last day before 06:00, `o*` from the history, true
/// windows = the flow rules on the last day's 06:00–09:20, whose counts are
/// kept for closed-loop replay.
fn observed(
    series: String,
    days: &[ObservationDay],
) -> Result<(Vec<[u32; 2]>, Observations), PresetError> {
    let err = |msg: &str| PresetError::Series {
        series: series.clone(),
        msg: msg.to_string(),
    };
    let (last, history) = days.split_last().ok_or_else(|| err("has no days"))?;
    let refs: Vec<&[f64]> = history.iter().map(|d| d.counts.as_slice()).collect();
    let o_star = flows::o_star(&refs).ok_or_else(|| err("has no history day without an outage"))?;
    let horizon = last
        .counts
        .get(HORIZON_START_STEP..HORIZON_START_STEP + HORIZON_STEPS)
        .ok_or_else(|| err("last day does not cover the horizon"))?;
    let windows = flows::steps_to_slots(&flows::active_windows(horizon, o_star), SLOTS_PER_STEP);
    let today = ObservationDay {
        date: last.date.clone(),
        isoweekday: last.isoweekday,
        counts: last.counts[..HORIZON_START_STEP].to_vec(),
    };
    let obs = Observations {
        series,
        horizon_start_step: HORIZON_START_STEP as u32,
        slots_per_step: SLOTS_PER_STEP,
        o_star,
        days: history.to_vec(),
        today,
        horizon_counts: Some(horizon.to_vec()),
    };
    Ok((windows, obs))
}

/// Type-III alerts: [`ALERTS_AT_T0`] at `t0`, then Poisson arrivals of
/// [`ALERT_RATE_PER_SLOT`] per slot over `[t0+1, T−11]`; in order of
/// appearance, so ids are sorted by (start, generation order).
fn alerts(
    rng: &mut ChaCha8Rng,
    p: &Params,
    side: f64,
    buildings: &[crate::scenario::Building],
) -> Result<Vec<Alert>, PresetError> {
    // A positive finite constant rate: the constructor cannot fail.
    let arrivals = Poisson::new(ALERT_RATE_PER_SLOT).expect("constant positive rate");
    let last_arrival = p.slots.saturating_sub(ALERT_TAIL_SLOTS);
    let mut starts = vec![p.t0; ALERTS_AT_T0];
    for t in (p.t0 + 1)..=last_arrival {
        let k = arrivals.sample(rng) as usize;
        starts.extend(std::iter::repeat_n(t, k));
    }
    let mut out = Vec::with_capacity(starts.len());
    for start in starts {
        let dur = rng.random_range(ALERT_DURATION.0..=ALERT_DURATION.1);
        let end = (start + dur - 1).min(p.slots - 1);
        let data_mbit = uniform(rng, ALERT_DATA_MBIT, 2);
        let reward = uniform(rng, ALERT_REWARD, 2);
        let h = uniform(rng, ALERT_H_M, 1);
        let mut at = None;
        for _ in 0..ALERT_ATTEMPTS {
            let q = layout::interior_point(rng, side);
            if layout::clear_of_buildings(q, buildings, p.delta_safe) {
                at = Some(q);
                break;
            }
        }
        let [x, y] = at.ok_or(PresetError::Placement {
            what: "an alert",
            attempts: ALERT_ATTEMPTS,
        })?;
        out.push(Alert {
            id: AlertId(out.len() as u32),
            x,
            y,
            h,
            start,
            end,
            data_mbit,
            reward,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Rect, VisibilityGraph, segment_hits_rect};
    use nalgebra::Point2;
    use std::sync::OnceLock;

    /// The Basel data, parsed once; `None` (the test says it skipped) when
    /// it is missing outside CI.
    fn basel_data() -> Option<&'static BaselData> {
        static DATA: OnceLock<Option<BaselData>> = OnceLock::new();
        DATA.get_or_init(|| {
            let csv = fortune_testdata::basel_csv("fortune-model's basel preset tests")?;
            Some(BaselData::from_csv(&csv.series, &csv.flows).expect("the Basel data parses"))
        })
        .as_ref()
    }

    /// Presets to exercise: all of them, `basel` only with data.
    fn presets() -> Vec<Preset> {
        Preset::ALL
            .into_iter()
            .filter(|p| !p.needs_basel_data() || basel_data().is_some())
            .collect()
    }

    fn gen_ok(p: Preset, seed: u64) -> Scenario {
        generate(p, seed, basel_data()).unwrap_or_else(|e| panic!("{p} seed {seed}: {e}"))
    }

    fn inflated(b: &crate::scenario::Building, d: f64) -> Rect {
        Rect::new(b.x_min, b.y_min, b.x_max, b.y_max).inflate(d)
    }

    #[test]
    fn names_round_trip() {
        for p in Preset::ALL {
            assert_eq!(p.to_string().parse::<Preset>(), Ok(p));
        }
        let names: Vec<String> = Preset::ALL.iter().map(|p| p.to_string()).collect();
        assert_eq!(
            names,
            ["s1", "s2", "s3", "stress", "city", "basel", "basel-dense"]
        );
        assert_eq!("basel-dense".parse::<Preset>(), Ok(Preset::BaselDense));
        assert_eq!(
            "S1".parse::<Preset>(),
            Err(PresetError::UnknownPreset("S1".into()))
        );
    }

    #[test]
    fn same_seed_same_bytes_and_seeds_differ() {
        for p in presets() {
            let a = gen_ok(p, 7).to_json();
            assert_eq!(a, gen_ok(p, 7).to_json(), "{p}");
            assert_ne!(a, gen_ok(p, 8).to_json(), "{p}");
            // The file reads back as the same scenario.
            assert_eq!(Scenario::from_json(&a).unwrap().to_json(), a, "{p}");
        }
    }

    #[test]
    fn sizes_follow_the_spec_table() {
        let want = [
            (Preset::S1, 20, 3000.0, 10, 10, 300_000.0, 0),
            (Preset::S2, 30, 4000.0, 15, 15, 300_000.0, 0),
            (Preset::S3, 40, 5000.0, 20, 20, 300_000.0, 0),
            (Preset::Stress, 20, 4000.0, 30, 60, 200_000.0, 0),
            (Preset::City, 20, 4000.0, 10, 10, 300_000.0, 60),
            (Preset::Basel, 20, 4000.0, 10, 10, 300_000.0, 60),
            (Preset::BaselDense, 10, 4000.0, 10, 40, 200_000.0, 60),
        ];
        for (p, uavs, side, n1, n2, battery, t0) in want {
            if !presets().contains(&p) {
                continue;
            }
            let sc = gen_ok(p, 3);
            assert_eq!(sc.name, format!("{p}-seed3"));
            assert_eq!(sc.preset.as_deref(), Some(p.name()));
            assert_eq!(sc.seed, Some(3));
            assert_eq!(sc.uavs.len(), uavs, "{p}");
            assert_eq!((sc.map.width_m, sc.map.height_m), (side, side), "{p}");
            let count = |k| sc.pois.iter().filter(|q| q.kind == k).count();
            assert_eq!(
                (count(PoiKind::TypeI), count(PoiKind::TypeII)),
                (n1, n2),
                "{p}"
            );
            assert!(
                sc.uavs
                    .iter()
                    .all(|u| u.battery_j == battery && u.data_rate_mbit == 10.0),
                "{p}"
            );
            assert!(sc.uavs.iter().all(|u| (0.8..=1.2).contains(&u.rho)), "{p}");
            assert_eq!(
                sc.params,
                Params {
                    t0,
                    ..Params::default()
                },
                "{p}"
            );
            for q in &sc.pois {
                assert!((50.0..=100.0).contains(&q.h_poi) && (40.0..=100.0).contains(&q.data_mbit));
                assert!((2.0..=5.0).contains(&q.reward));
                let m = 100.0;
                assert!(q.x >= m && q.x <= side - m && q.y >= m && q.y <= side - m);
            }
            let expect_obs = matches!(p, Preset::City | Preset::Basel | Preset::BaselDense);
            for q in sc.pois.iter().filter(|q| q.kind == PoiKind::TypeII) {
                assert_eq!(q.observations.is_some(), expect_obs, "{p}");
            }
        }
    }

    #[test]
    fn every_preset_validates_for_seeds_0_to_20() {
        for p in presets() {
            for seed in 0..20 {
                let sc = gen_ok(p, seed);
                assert_eq!(sc.validate(), Ok(()));
            }
        }
    }

    #[test]
    fn buildings_keep_their_clearances_and_some_are_too_tall() {
        for p in presets() {
            for seed in 0..20 {
                let sc = gen_ok(p, seed);
                let d = sc.params.delta_safe;
                let side = sc.map.width_m;
                let n = sc.buildings.len();
                let target = (2.5 * side * side / 1e6_f64).round() as usize;
                assert!(
                    n * 10 >= target * 9,
                    "{p} seed {seed}: {n} of {target} buildings placed"
                );
                let tall = sc
                    .buildings
                    .iter()
                    .filter(|b| b.height_m > sc.params.h_max - d)
                    .count();
                assert!(
                    tall * 5 >= n && tall > 0,
                    "{p} seed {seed}: {tall} tall of {n}"
                );
                let points: Vec<[f64; 2]> = sc
                    .pois
                    .iter()
                    .map(|q| [q.x, q.y])
                    .chain(sc.alerts.iter().map(|a| [a.x, a.y]))
                    .chain(sc.uavs.iter().flat_map(|u| [u.start, u.end]))
                    .collect();
                for (i, b) in sc.buildings.iter().enumerate() {
                    assert!((20.0..=180.0).contains(&b.height_m));
                    let (w, h) = (b.x_max - b.x_min, b.y_max - b.y_min);
                    assert!(
                        (59.8..=250.2).contains(&w) && (59.8..=250.2).contains(&h),
                        "{w} x {h}"
                    );
                    let r = inflated(b, d);
                    assert!(
                        r.x_min >= 40.0
                            && r.y_min >= 40.0
                            && r.x_max <= side - 40.0
                            && r.y_max <= side - 40.0
                    );
                    for o in &sc.buildings[i + 1..] {
                        let s = inflated(o, d);
                        let apart = r.x_max + 40.0 <= s.x_min
                            || s.x_max + 40.0 <= r.x_min
                            || r.y_max + 40.0 <= s.y_min
                            || s.y_max + 40.0 <= r.y_min;
                        assert!(apart, "{p} seed {seed}: buildings too close");
                    }
                    for &q in &points {
                        assert!(
                            layout::distance_to_rect(q, &r) >= 30.0,
                            "{p} seed {seed}: {q:?} near building {i}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn some_straight_poi_legs_are_blocked_in_s1_seed_7() {
        let sc = gen_ok(Preset::S1, 7);
        let rects: Vec<Rect> = sc
            .buildings
            .iter()
            .map(|b| inflated(b, sc.params.delta_safe))
            .collect();
        let pts: Vec<Point2<f64>> = sc.pois.iter().map(|q| Point2::new(q.x, q.y)).collect();
        let mut blocked = 0;
        let mut blocked_tall = 0;
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                let hit: Vec<usize> = (0..rects.len())
                    .filter(|&k| segment_hits_rect(pts[i], pts[j], &rects[k], 0.0))
                    .collect();
                blocked += usize::from(!hit.is_empty());
                blocked_tall += usize::from(hit.iter().any(|&k| sc.buildings[k].height_m > 140.0));
            }
        }
        assert!(blocked >= 1, "no blocked PoI-PoI segment");
        eprintln!(
            "s1 seed 7: {blocked} of 190 PoI-PoI segments blocked, {blocked_tall} by a tall building"
        );
        assert!(blocked_tall >= 1);
    }

    #[test]
    fn every_poi_is_reachable_from_every_depot_around_all_buildings() {
        for (p, seed) in [(Preset::S1, 7), (Preset::S3, 1), (Preset::Stress, 2)] {
            let sc = gen_ok(p, seed);
            let rects: Vec<Rect> = sc
                .buildings
                .iter()
                .map(|b| inflated(b, sc.params.delta_safe))
                .collect();
            let side = sc.map.width_m;
            let g = VisibilityGraph::new(rects, Rect::new(0.0, 0.0, side, side), 1.0);
            for u in sc.uavs.iter().take(4) {
                let a = Point2::new(u.start[0], u.start[1]);
                for q in &sc.pois {
                    assert!(
                        g.shortest_path(a, Point2::new(q.x, q.y)).is_some(),
                        "{p} seed {seed}: PoI {}",
                        q.id
                    );
                }
            }
        }
    }

    #[test]
    fn synthetic_windows_are_sorted_disjoint_and_inside_the_mission() {
        for p in [Preset::S1, Preset::S2, Preset::S3, Preset::Stress] {
            for seed in 0..20 {
                let sc = gen_ok(p, seed);
                for q in sc.pois.iter().filter(|q| q.kind == PoiKind::TypeII) {
                    assert!((1..=3).contains(&q.windows.len()), "{p} seed {seed}");
                    for w in &q.windows {
                        assert!(w[0] >= sc.params.t0 && w[1] < sc.params.slots);
                        assert!((5..=10).contains(&(w[1] - w[0] + 1)));
                    }
                    for pair in q.windows.windows(2) {
                        assert!(
                            pair[1][0] >= pair[0][1] + 2,
                            "no free slot between {pair:?}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn alerts_follow_the_arrival_model() {
        for p in presets() {
            let mut total = 0usize;
            let mut expected = 0.0;
            for seed in 0..20 {
                let sc = gen_ok(p, seed);
                let t0 = sc.params.t0;
                let t_last = sc.params.slots - 1;
                assert!(
                    sc.alerts.iter().filter(|a| a.start == t0).count() >= 10,
                    "{p} seed {seed}"
                );
                for (i, a) in sc.alerts.iter().enumerate() {
                    assert_eq!(a.id.idx(), i);
                    assert!((5..=10).contains(&(a.end - a.start + 1)) && a.end <= t_last);
                    assert!(a.start == t0 || (t0 + 1..=sc.params.slots - 11).contains(&a.start));
                    assert!(
                        (40.0..=120.0).contains(&a.data_mbit) && (4.0..=8.0).contains(&a.reward)
                    );
                    assert!((50.0..=100.0).contains(&a.h));
                    assert!(sc.inside_inflated_footprint(a.x, a.y).is_none());
                }
                assert!(sc.alerts.windows(2).all(|w| w[0].start <= w[1].start));
                total += sc.alerts.len() - 10;
                expected += 0.3 * (sc.params.slots - 11 - t0) as f64;
            }
            // 20 seeds: sd of the Poisson total is sqrt(expected) (< 35).
            let dev = (total as f64 - expected).abs();
            assert!(
                dev < 5.0 * expected.sqrt(),
                "{p}: {total} arrivals, expected {expected}"
            );
        }
    }

    #[test]
    fn city_histories_follow_the_flow_rules() {
        let mut with_window = 0;
        let mut n = 0;
        for seed in 0..20 {
            let sc = gen_ok(Preset::City, seed);
            for q in sc.pois.iter().filter(|q| q.kind == PoiKind::TypeII) {
                let obs = q.observations.as_ref().unwrap();
                assert_eq!(obs.series, format!("synthetic:city-{}", q.id));
                assert_eq!((obs.horizon_start_step, obs.slots_per_step), (72, 5));
                assert_eq!(obs.days.len(), 13);
                assert_eq!(obs.today.counts.len(), 72);
                assert!(obs.today.isoweekday <= 5, "the mission day is a weekday");
                let hist: Vec<&[f64]> = obs.days.iter().map(|d| d.counts.as_slice()).collect();
                assert_eq!(flows::o_star(&hist), Some(obs.o_star));
                for pair in q.windows.windows(2) {
                    assert!(pair[1][0] > pair[0][1]);
                }
                assert!(
                    q.windows
                        .iter()
                        .all(|w| w[1] < 200 && w[0] % 5 == 0 && w[1] % 5 == 4)
                );
                // The replayed counts are the generated mission day's, the
                // windows' source.
                let replay = obs.horizon_counts.as_deref().unwrap();
                assert_eq!(replay.len(), 40);
                assert_eq!(
                    q.windows,
                    flows::steps_to_slots(&flows::active_windows(replay, obs.o_star), 5)
                );
                n += 1;
                with_window += usize::from(!q.windows.is_empty());
            }
        }
        assert!(
            with_window * 10 >= n * 8,
            "only {with_window} of {n} city PoIs have a window"
        );
    }

    #[test]
    fn basel_needs_data_and_enough_series() {
        assert_eq!(
            generate(Preset::Basel, 1, None),
            Err(PresetError::MissingBaselData)
        );
        let series =
            "series,location,direction,first_day,last_day,days\na-1,X,1,2015-03-02,2015-03-02,1\n";
        let mut flows = String::from("series,date,isoweekday");
        for k in 0..288 {
            flows.push_str(&format!(",s{k:03}"));
        }
        let data = BaselData::from_csv(series, &flows).unwrap();
        assert_eq!(
            generate(Preset::Basel, 1, Some(&data)),
            Err(PresetError::NotEnoughSeries {
                usable: 0,
                needed: 10
            })
        );
        assert_eq!(
            generate(Preset::BaselDense, 1, None),
            Err(PresetError::MissingBaselData)
        );
        assert_eq!(
            generate(Preset::BaselDense, 1, Some(&data)),
            Err(PresetError::NotEnoughSeries {
                usable: 0,
                needed: 40
            })
        );
        // Other presets ignore the data.
        assert_eq!(
            generate(Preset::S1, 1, Some(&data)),
            generate(Preset::S1, 1, None)
        );
    }

    #[test]
    fn basel_binds_usable_series_to_type_ii_pois() {
        binds_usable_series(Preset::Basel, 10);
    }

    #[test]
    fn basel_dense_binds_forty_usable_series_to_type_ii_pois() {
        binds_usable_series(Preset::BaselDense, 40);
    }

    /// `preset` binds `n` different usable series, one per Type-II PoI, with
    /// the SPEC §2 rules: history, today, `o*`, windows and the replayed
    /// mission day all from the series.
    fn binds_usable_series(preset: Preset, n: usize) {
        let Some(data) = basel_data() else { return };
        let usable = data.usable_ids();
        eprintln!(
            "Basel: {} series, {} usable",
            data.series().len(),
            usable.len()
        );
        assert!(usable.len() >= n);
        // Two campaigns share these ids: never usable.
        for id in ["1-flughafenstras-1", "1-flughafenstras-2"] {
            if let Some(s) = data.get(id) {
                assert!(s.ambiguous && !s.is_usable(), "{id}");
            }
        }
        let mut picks = Vec::new();
        for seed in 0..5 {
            let sc = gen_ok(preset, seed);
            let mut ids = Vec::new();
            for q in sc.pois.iter().filter(|q| q.kind == PoiKind::TypeII) {
                let obs = q.observations.as_ref().unwrap();
                let s = data.get(&obs.series).unwrap();
                assert!(s.is_usable());
                let (last, hist) = s.days.split_last().unwrap();
                assert_eq!(obs.days, hist);
                assert_eq!(obs.today.date, last.date);
                assert_eq!(obs.today.counts, last.counts[..72]);
                assert_eq!(Some(obs.o_star), s.o_star());
                let w = flows::steps_to_slots(
                    &flows::active_windows(&last.counts[72..112], obs.o_star),
                    5,
                );
                assert_eq!(q.windows, w);
                assert_eq!(obs.horizon_counts.as_deref(), Some(&last.counts[72..112]));
                ids.push(obs.series.clone());
            }
            let mut sorted = ids.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), n, "{preset}: {n} different series");
            picks.push(sorted);
        }
        picks.dedup();
        assert!(picks.len() > 1, "the seed picks the series");
    }
}
