//! Every constant of the model (SPEC §1), with the SPEC's defaults. A
//! scenario file carries its own `params`, so a user can change any of them;
//! missing fields take these defaults.

use serde::{Deserialize, Serialize};

/// Rotary-wing propulsion power model coefficients (SPEC §1, `P(v)`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PowerModel {
    /// Blade profile power `P0` in W.
    pub p0_w: f64,
    /// Induced power in hover `Pi` in W.
    pub pi_w: f64,
    /// Tip speed of the rotor blade `U` in m/s.
    pub u_tip: f64,
    /// Mean rotor induced velocity in hover `v0` in m/s.
    pub v0: f64,
    /// Fuselage drag ratio `d0`.
    pub d0: f64,
    /// Air density `ρ` in kg/m³.
    pub rho_air: f64,
    /// Rotor solidity `s`.
    pub solidity: f64,
    /// Rotor disc area `A` in m².
    pub disc_area: f64,
    /// UAV mass in kg (for climbing energy `m·g·Δh/η`).
    pub mass_kg: f64,
    /// Gravitational acceleration in m/s².
    pub g: f64,
    /// Climb efficiency `η`.
    pub eta: f64,
}

impl Default for PowerModel {
    fn default() -> Self {
        Self {
            p0_w: 79.86,
            pi_w: 88.63,
            u_tip: 120.0,
            v0: 4.03,
            d0: 0.6,
            rho_air: 1.225,
            solidity: 0.05,
            disc_area: 0.503,
            mass_kg: 3.0,
            g: 9.81,
            eta: 0.75,
        }
    }
}

/// All model parameters. Units are SI; rewards are dimensionless.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Number of slots `T`.
    pub slots: u32,
    /// Slot length `dt` in seconds.
    pub dt_s: f64,
    /// Earliest take-off slot `t0`.
    pub t0: u32,
    /// Lowest cruise / collection altitude in m.
    pub h_min: f64,
    /// Highest altitude in m.
    pub h_max: f64,
    /// Safety margin around every building on every side, in m (C4).
    pub delta_safe: f64,
    /// Horizontal speed levels in m/s.
    pub speeds: Vec<f64>,
    /// Vertical speed (climb and descent) in m/s.
    pub v_vertical: f64,
    /// Largest change of the slot-average horizontal speed between two
    /// consecutive slots, m/s (C5).
    pub max_dv_xy: f64,
    /// Largest change of the slot-average vertical speed, m/s (C5).
    pub max_dv_h: f64,
    /// Propulsion model.
    pub power: PowerModel,
    /// Quality decay `κ_q` per metre above `h_min`.
    pub kappa_q: f64,
    /// Quality reward per counted collecting UAV-slot: `Δr̃ · q`.
    pub delta_r: f64,
    /// Eco penalty amplitude `ε`.
    pub eco_eps: f64,
    /// Eco penalty slope `λ` per metre.
    pub eco_lambda: f64,
    /// Eco penalty critical altitude `h0` in m (= `h_mid`).
    pub eco_h0: f64,
    /// `h_eco` is where `f_eco(h) = eco_escape_frac · ε`.
    pub eco_escape_frac: f64,
    /// Collision risk: UAVs tolerated at one PoI before risk grows.
    pub s_max: u32,
    /// Collision risk slope `λn`.
    pub risk_lambda: f64,
    /// Largest tolerated collision risk (C2).
    pub theta_max: f64,
    /// Weight of the eco penalty in decoder/adjuster costs.
    pub gamma1: f64,
    /// Shadow price of energy, reward units per kJ.
    pub gamma2_per_kj: f64,
    /// Lateness cost per slot (reward units).
    pub omega: f64,
    /// A collecting UAV must hover within this horizontal distance of the PoI, m.
    pub collect_tolerance_m: f64,
    /// Grid step of the collection-altitude search, m.
    pub collect_search_step_m: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            slots: 200,
            dt_s: 60.0,
            t0: 0,
            h_min: 50.0,
            h_max: 150.0,
            delta_safe: 10.0,
            speeds: vec![8.0, 14.0, 20.0],
            v_vertical: 4.0,
            max_dv_xy: 12.0,
            max_dv_h: 5.0,
            power: PowerModel::default(),
            kappa_q: 0.005,
            delta_r: 0.5,
            eco_eps: 0.05,
            eco_lambda: 0.1,
            eco_h0: 100.0,
            eco_escape_frac: 0.05,
            s_max: 3,
            risk_lambda: 1.0,
            theta_max: 0.5,
            gamma1: 1.0,
            gamma2_per_kj: 0.01,
            omega: 0.1,
            collect_tolerance_m: 0.5,
            collect_search_step_m: 5.0,
        }
    }
}

impl Params {
    /// Mission horizon in seconds (`T · dt`).
    #[inline]
    pub fn horizon_s(&self) -> f64 {
        self.slots as f64 * self.dt_s
    }

    /// Largest horizontal speed level.
    pub fn v_max(&self) -> f64 {
        self.speeds.iter().copied().fold(0.0, f64::max)
    }

    /// Energy shadow price in reward units per joule.
    #[inline]
    pub fn gamma2_per_j(&self) -> f64 {
        self.gamma2_per_kj / 1000.0
    }
}
