//! Physical and reward formulas of SPEC §1 / paper §II. Pure functions of
//! [`Params`]; every planner, the evaluator and the validator call these.

use crate::params::Params;

/// Rotary-wing propulsion power `P(v)` in W at horizontal speed `v` m/s.
pub fn power_w(p: &Params, v: f64) -> f64 {
    let m = &p.power;
    if v == 0.0 {
        // Hover, the commonest piece of a timeline: what the terms below
        // give at v = 0, bit for bit (1 + 0, √1 − 0, and a zero parasite
        // term), without their two square roots.
        return m.p0_w + m.pi_w + 0.0;
    }
    let v2 = v * v;
    let blade = m.p0_w * (1.0 + 3.0 * v2 / (m.u_tip * m.u_tip));
    let v04 = m.v0.powi(4);
    let induced_inner = (1.0 + v2 * v2 / (4.0 * v04)).sqrt() - v2 / (2.0 * m.v0 * m.v0);
    // The inner term is positive for every real v, but round-off at large v
    // could make it a hair negative; clamp before the square root.
    let induced = m.pi_w * induced_inner.max(0.0).sqrt();
    let parasite = 0.5 * m.d0 * m.rho_air * m.solidity * m.disc_area * v2 * v;
    blade + induced + parasite
}

/// Hover power `P(0)` in W.
#[inline]
pub fn hover_power_w(p: &Params) -> f64 {
    power_w(p, 0.0)
}

/// Extra energy for climbing `dh` metres (`m·g·Δh/η`, on top of hover
/// power); descending costs nothing extra.
#[inline]
pub fn climb_energy_j(p: &Params, dh: f64) -> f64 {
    if dh > 0.0 {
        p.power.mass_kg * p.power.g * dh / p.power.eta
    } else {
        0.0
    }
}

/// Energy of a straight, constant-velocity piece of flight lasting `dur_s`
/// seconds with horizontal length `dxy` and altitude change `dh`.
#[inline]
pub fn piece_energy_j(p: &Params, dur_s: f64, dxy: f64, dh: f64) -> f64 {
    if dur_s <= 0.0 {
        return 0.0;
    }
    power_w(p, dxy / dur_s) * dur_s + climb_energy_j(p, dh)
}

/// Eco penalty `f_eco(h) = ε / (1 + exp(λ (h − h0)))` of one UAV for one
/// full airborne slot at altitude `h` (`eq:penalty`).
#[inline]
pub fn eco_penalty(p: &Params, h: f64) -> f64 {
    p.eco_eps / (1.0 + (p.eco_lambda * (h - p.eco_h0)).exp())
}

/// `h_eco`: the altitude where `f_eco = eco_escape_frac · ε` (≈ 129.4 m).
pub fn h_eco(p: &Params) -> f64 {
    p.eco_h0 + (1.0 / p.eco_escape_frac - 1.0).ln() / p.eco_lambda
}

/// `h_mid`: the inflection point of `f_eco`, where `f_eco = ε/2` (= `h0`).
#[inline]
pub fn h_mid(p: &Params) -> f64 {
    p.eco_h0
}

/// Data quality `q = ρ · exp(−κ_q (h − h_min))`.
#[inline]
pub fn quality(p: &Params, rho: f64, h: f64) -> f64 {
    rho * (-p.kappa_q * (h - p.h_min)).exp()
}

/// Collision risk `θ(n)` for `n` UAVs collecting at one PoI in one slot
/// (`eq:risk_I`–`eq:risk_III`).
pub fn collision_risk(p: &Params, n: u32) -> f64 {
    if n <= p.s_max {
        0.0
    } else {
        let x = n as f64 - p.s_max as f64;
        2.0 / (1.0 + (-p.risk_lambda * x).exp()) - 1.0
    }
}

/// The largest number of UAVs that may collect at one PoI in one slot
/// without exceeding `θ_max` (C2); 4 with the defaults.
pub fn max_collectors(p: &Params) -> u32 {
    let mut n = p.s_max;
    while n < 1000 && collision_risk(p, n + 1) <= p.theta_max {
        n += 1;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> Params {
        Params::default()
    }

    #[test]
    fn power_matches_spec_values() {
        // SPEC §1: P(0) ≈ 168.5, P(8) ≈ 129.0, P(14) ≈ 133.9, P(20) ≈ 178.3 W.
        assert!((power_w(&p(), 0.0) - 168.49).abs() < 0.01);
        assert!((power_w(&p(), 8.0) - 129.0).abs() < 0.1);
        assert!((power_w(&p(), 14.0) - 133.9).abs() < 0.1);
        assert!((power_w(&p(), 20.0) - 178.3).abs() < 0.1);
    }

    /// The hover shortcut gives what the general terms give at v = 0, bit
    /// for bit, for power models scaled around the default.
    #[test]
    fn hover_power_is_the_general_formula_at_zero() {
        let general = |m: &crate::params::PowerModel, v: f64| {
            let v2 = v * v;
            let blade = m.p0_w * (1.0 + 3.0 * v2 / (m.u_tip * m.u_tip));
            let v04 = m.v0.powi(4);
            let inner = (1.0 + v2 * v2 / (4.0 * v04)).sqrt() - v2 / (2.0 * m.v0 * m.v0);
            let parasite = 0.5 * m.d0 * m.rho_air * m.solidity * m.disc_area * v2 * v;
            blade + m.pi_w * inner.max(0.0).sqrt() + parasite
        };
        for k in 0..50 {
            let f = 0.5 + k as f64 * 0.037;
            let mut q = p();
            q.power.p0_w *= f;
            q.power.pi_w *= 2.0 - f;
            q.power.u_tip *= f;
            q.power.v0 *= 1.5 - f / 2.0;
            assert_eq!(
                power_w(&q, 0.0).to_bits(),
                general(&q.power, 0.0).to_bits(),
                "{f}"
            );
            assert_eq!(
                power_w(&q, -0.0).to_bits(),
                general(&q.power, 0.0).to_bits(),
                "{f}"
            );
            // Away from zero the general terms are what it computes.
            assert_eq!(
                power_w(&q, 9.5).to_bits(),
                general(&q.power, 9.5).to_bits(),
                "{f}"
            );
        }
    }

    #[test]
    fn power_by_hand_at_10() {
        // P0(1+3·100/14400) = 79.86·1.0208333 = 81.52375
        // inner = sqrt(1 + 10^4/(4·4.03^4)) − 100/(2·16.2409)
        //       = sqrt(1 + 10000/1055.08) − 3.07865 = sqrt(10.47785) − 3.07865
        //       = 3.23695 − 3.07865 = 0.15830
        // induced = 88.63·sqrt(0.15830) = 88.63·0.39787 = 35.263
        // parasite = 0.5·0.6·1.225·0.05·0.503·1000 = 9.2426
        let expect = 81.52375 + 35.263 + 9.2426;
        assert!(
            (power_w(&p(), 10.0) - expect).abs() < 0.05,
            "{}",
            power_w(&p(), 10.0)
        );
    }

    #[test]
    fn climb_energy_by_hand() {
        // 3 kg · 9.81 · 100 m / 0.75 = 3924 J
        assert!((climb_energy_j(&p(), 100.0) - 3924.0).abs() < 1e-9);
        assert_eq!(climb_energy_j(&p(), -50.0), 0.0);
    }

    #[test]
    fn eco_values() {
        // f(50) = 0.05/(1+e^-5) = 0.05/1.0067379 = 0.049665
        assert!((eco_penalty(&p(), 50.0) - 0.0497).abs() < 5e-5);
        assert!((eco_penalty(&p(), 100.0) - 0.025).abs() < 1e-12);
        assert!((h_eco(&p()) - 129.44).abs() < 0.01);
        assert!((eco_penalty(&p(), h_eco(&p())) - 0.0025).abs() < 1e-12);
        assert_eq!(h_mid(&p()), 100.0);
    }

    #[test]
    fn quality_values() {
        assert!((quality(&p(), 1.0, 50.0) - 1.0).abs() < 1e-12);
        // exp(-0.005·50) = 0.7788008
        assert!((quality(&p(), 1.2, 100.0) - 1.2 * 0.7788008).abs() < 1e-6);
    }

    #[test]
    fn risk_values() {
        assert_eq!(collision_risk(&p(), 3), 0.0);
        // θ(4) = 2/(1+e^-1) − 1 = 0.462117
        assert!((collision_risk(&p(), 4) - 0.462117).abs() < 1e-6);
        assert!(collision_risk(&p(), 5) > 0.5);
        assert!(collision_risk(&p(), 4) <= 0.5);
        assert_eq!(max_collectors(&p()), 4);
    }
}
