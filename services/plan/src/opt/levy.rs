//! Lévy-flight steps by Mantegna's algorithm (used by ES²A's low-fitness
//! joiners, paper SubM B.3 and SPEC §1: β = 1.5).
//!
//! Mantegna (1994): with
//! `σ_u = [Γ(1+β)·sin(πβ/2) / (Γ((1+β)/2)·β·2^((β−1)/2))]^(1/β)`,
//! `u ~ N(0, σ_u²)` and `v ~ N(0, 1)`, the step `u / |v|^(1/β)` has the
//! heavy power-law tail `|s|^(−1−β)` of a symmetric Lévy-stable law.

use super::util::normal;
use rand::Rng;
use std::f64::consts::PI;

/// Γ(x) for real `x` (Lanczos approximation, g = 7, 9 coefficients; relative
/// error ~1e-15 for the arguments used here), with the reflection formula
/// below ½. Poles (0, −1, …) give ±inf or NaN.
pub fn gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Γ(x)·Γ(1−x) = π / sin(πx)
        PI / ((PI * x).sin() * gamma(1.0 - x))
    } else {
        let x = x - 1.0;
        let mut a = C[0];
        let t = x + G + 0.5;
        for (i, &c) in C.iter().enumerate().skip(1) {
            a += c / (x + i as f64);
        }
        (2.0 * PI).sqrt() * t.powf(x + 0.5) * (-t).exp() * a
    }
}

/// Mantegna's σ_u for exponent β.
pub fn mantegna_sigma_u(beta: f64) -> f64 {
    let num = gamma(1.0 + beta) * (PI * beta / 2.0).sin();
    let den = gamma((1.0 + beta) / 2.0) * beta * 2f64.powf((beta - 1.0) / 2.0);
    (num / den).powf(1.0 / beta)
}

/// A Lévy step generator for a fixed β (σ_u computed once).
#[derive(Clone, Debug)]
pub struct Mantegna {
    beta: f64,
    sigma_u: f64,
}

impl Mantegna {
    /// `beta` in (0, 2]; the algorithm is meant for roughly 0.3 ≤ β ≤ 1.99.
    pub fn new(beta: f64) -> Self {
        assert!(
            beta > 0.0 && beta <= 2.0,
            "Lévy exponent β must be in (0, 2], got {beta}"
        );
        Self {
            beta,
            sigma_u: mantegna_sigma_u(beta),
        }
    }

    pub fn sigma_u(&self) -> f64 {
        self.sigma_u
    }

    /// One Lévy-distributed step.
    pub fn step<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let u = self.sigma_u * normal(rng);
        // v = 0 has probability zero in theory but would give ±inf/NaN;
        // redraw instead of relying on the later clamp.
        let mut v = normal(rng);
        while v == 0.0 {
            v = normal(rng);
        }
        u / v.abs().powf(1.0 / self.beta)
    }

    /// A `d`-dimensional Lévy vector `L(D)` (independent components).
    pub fn vector<R: Rng + ?Sized>(&self, rng: &mut R, d: usize) -> Vec<f64> {
        (0..d).map(|_| self.step(rng)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn gamma_known_values() {
        let cases = [
            (1.0, 1.0),
            (2.0, 1.0),
            (5.0, 24.0),
            (0.5, PI.sqrt()),
            (2.5, 0.75 * PI.sqrt()),
            (1.25, 0.906_402_477_055_477),
            (-0.5, -2.0 * PI.sqrt()),
        ];
        for (x, want) in cases {
            let got = gamma(x);
            assert!(
                (got - want).abs() < 1e-12 * want.abs().max(1.0),
                "Γ({x}) = {got}, want {want}"
            );
        }
    }

    #[test]
    fn mantegna_sigma_u_for_beta_1_5() {
        // Reference value of σ_u for β = 1.5 used throughout the literature.
        let s = mantegna_sigma_u(1.5);
        assert!((s - 0.696_575).abs() < 1e-5, "σ_u = {s}");
        assert!((Mantegna::new(1.5).sigma_u() - 0.6966).abs() < 1e-4);
        // β = 1 is the Cauchy-like case: σ_u = 1 exactly.
        assert!((mantegna_sigma_u(1.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn levy_steps_are_symmetric_and_heavy_tailed() {
        let m = Mantegna::new(1.5);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 200_000;
        let s: Vec<f64> = (0..n).map(|_| m.step(&mut rng)).collect();
        assert!(s.iter().all(|x| x.is_finite()));
        let pos = s.iter().filter(|&&x| x > 0.0).count() as f64 / n as f64;
        assert!((pos - 0.5).abs() < 0.01, "positive fraction {pos}");
        // A Gaussian with the same median |step| would essentially never
        // exceed 20× its median; a Lévy tail with β = 1.5 does so regularly.
        let mut a: Vec<f64> = s.iter().map(|x| x.abs()).collect();
        a.sort_by(f64::total_cmp);
        let median = a[n / 2];
        let far = a.iter().filter(|&&x| x > 20.0 * median).count();
        assert!(far > 100, "only {far} steps beyond 20× the median");
    }
}
