//! Bounds on scenario values that keep every algorithm's work and memory
//! bounded (the table in `docs/scenario-format.md`). Only values that could
//! hang a loop, overflow an `f64` or `u32`, or exhaust memory are refused;
//! every physically meaningful scenario lies far inside them (no buildings,
//! one speed level, `s_max` 1, eco or quality terms at 0 and huge batteries
//! all stay valid).
//!
//! Where the work depends on several values together and no static bound
//! can be stated per field, the algorithm caps itself and returns a typed
//! error instead (e.g. `fortune_plan::ProblemError::TooLarge`).

/// Most slots in a horizon.
pub const MAX_SLOTS: u32 = 100_000;
/// Slot length, seconds. Below a millisecond products such as `v · dt`
/// lose all precision; above ~115 days `T · dt` leaves what a clock holds.
pub const DT_S: (f64, f64) = (1e-3, 1e7);
/// Largest altitude (`h_max`, roof heights and sensing altitudes), metres.
pub const MAX_ALTITUDE_M: f64 = 1e4;
/// Largest map side (and `delta_safe`), metres.
pub const MAX_MAP_M: f64 = 1e6;
/// Speed levels: at most this many (every leg is laid out at each level).
pub const MAX_SPEED_LEVELS: usize = 16;
/// Horizontal speed levels, m/s. A leg needs `length / (v · dt)` slots; the
/// propulsion power grows with `v³`.
pub const SPEED_M_S: (f64, f64) = (0.5, 1e3);
/// Vertical speed, m/s.
pub const V_VERTICAL_M_S: (f64, f64) = (1e-3, 1e3);
/// C5 limits `max_dv_xy`, `max_dv_h`, m/s: a leg's slot distances ramp up
/// by `max_dv_xy · dt` per slot, so the layout search grows with its inverse.
pub const MAX_DV_M_S: (f64, f64) = (1e-2, 1e4);
/// Grid step of the collection-altitude search, metres.
pub const MIN_SEARCH_STEP_M: f64 = 0.1;
/// Most points of the collection-altitude grid, `(h_max − h_min) / step`
/// (it is searched for every UAV and PoI).
pub const MAX_SEARCH_POINTS: f64 = 1e5;
/// Positive coefficients of the power model lie in this range; zero-able
/// ones (`d0`, `rho_air`, `solidity`, `disc_area`) in `[0, max]`. Divisions
/// by `U²`, `v0⁴` and `η` stay finite.
pub const POWER_COEF: (f64, f64) = (1e-6, 1e6);
/// Largest reward-like value: rewards, `delta_r`, `eco_eps`, the cost
/// weights, `rho`. Sums over every task, slot and UAV stay finite.
pub const MAX_WEIGHT: f64 = 1e6;
/// Largest `|eco_h0|`, slope `eco_lambda`, `kappa_q` and `risk_lambda`.
pub const MAX_SHAPE: f64 = 1e6;
/// Largest `s_max`: the adjuster enumerates groups up to the collision
/// limit and reserves one entry per collector.
pub const MAX_S_MAX: u32 = 1000;
/// Data: per task and per collecting slot, Mbit.
pub const MAX_DATA_MBIT: f64 = 1e12;
/// Smallest data rate per collecting slot, Mbit: `data / rate` counts slots.
pub const MIN_DATA_RATE_MBIT: f64 = 1e-9;
/// Largest battery, joules (a petajoule: any "huge" battery fits).
pub const MAX_BATTERY_J: f64 = 1e15;
/// Object counts. The planner's precomputation is quadratic in the stops
/// (UAVs × PoIs) and the visibility graphs in the building corners.
pub const MAX_UAVS: usize = 1000;
pub const MAX_POIS: usize = 2000;
pub const MAX_BUILDINGS: usize = 2000;
pub const MAX_ALERTS: usize = 1_000_000;
/// Sampled window realisations a forecast may carry (the expected-reward
/// planner evaluates every plan on each).
pub const MAX_SAMPLES: usize = 4096;
/// Windows per Type-II PoI (at most one per slot anyway).
pub const MAX_WINDOWS: usize = MAX_SLOTS as usize;
/// History days per Type-II PoI (ten years).
pub const MAX_HISTORY_DAYS: usize = 3660;
/// Largest vehicle count per 5-minute step and activation threshold.
pub const MAX_COUNT: f64 = 1e9;
/// Longest name, series id or date string, bytes.
pub const MAX_NAME_LEN: usize = 4096;
