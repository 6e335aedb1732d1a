//! Synthetic traffic histories for the `city` preset: 14 days of 5-minute
//! counts per Type-II PoI, with two weekday rush hours at per-PoI times and
//! volumes, quieter and flatter weekends, and Poisson noise.

use super::calendar::{format_iso_date, isoweekday, parse_iso_date};
use crate::flows::STEPS_PER_DAY;
use crate::scenario::ObservationDay;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson};

/// Days generated per PoI: 13 history days and the mission day.
pub(crate) const CITY_DAYS: usize = 14;
/// The first history day is this date plus 1..=5 days (seeded), so the
/// mission day (the 14th) is a weekday, Monday 2026-03-16 … Friday
/// 2026-03-20: a weekday morning has the rush hour the windows are about.
const FIRST_DATE_BASE: &str = "2026-03-02";

/// The traffic character of one street (per PoI).
#[derive(Clone, Debug)]
struct Street {
    /// Night-time floor, vehicles per 5 minutes.
    night: f64,
    /// Daytime level between the peaks.
    base: f64,
    /// Morning / evening peak: centre (hours), width (σ, hours), height.
    am: (f64, f64, f64),
    pm: (f64, f64, f64),
    /// Weekend volume relative to a weekday.
    weekend: f64,
}

impl Street {
    fn draw(rng: &mut ChaCha8Rng) -> Self {
        Street {
            night: rng.random_range(0.5..2.0),
            base: rng.random_range(6.0..16.0),
            am: (
                rng.random_range(6.5..8.5),
                rng.random_range(0.5..0.9),
                rng.random_range(20.0..50.0),
            ),
            pm: (
                rng.random_range(16.0..18.5),
                rng.random_range(0.7..1.2),
                rng.random_range(20.0..50.0),
            ),
            weekend: rng.random_range(0.5..0.75),
        }
    }

    /// Expected count at hour `t` of a day; `shift` moves the peaks
    /// (day-to-day variation), `scale` the volume.
    fn rate(&self, t: f64, weekend: bool, shift: f64, scale: f64) -> f64 {
        let bump =
            |(c, w, v): (f64, f64, f64)| v * (-(t - c - shift).powi(2) / (2.0 * w * w)).exp();
        let rate = if weekend {
            // Later start, no rush hours: one broad midday hump.
            let day = logistic((t - 8.0) / 0.6) * logistic((22.0 - t) / 0.6);
            let hump = 0.35
                * (self.am.2 + self.pm.2)
                * (-(t - 13.5 - shift).powi(2) / (2.0 * 2.5 * 2.5)).exp();
            self.weekend * (self.base * day + hump)
        } else {
            let day = logistic((t - 6.0) / 0.4) * logistic((21.5 - t) / 0.6);
            self.base * day + bump(self.am) + bump(self.pm)
        };
        (self.night + rate) * scale
    }
}

fn logistic(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// 14 days of counts for one PoI, oldest first; the last is the mission day.
pub(crate) fn street_days(rng: &mut ChaCha8Rng, first_day: i64) -> Vec<ObservationDay> {
    let street = Street::draw(rng);
    (0..CITY_DAYS as i64)
        .map(|i| {
            let day = first_day + i;
            let wd = isoweekday(day);
            let weekend = wd >= 6;
            let shift = rng.random_range(-0.15..0.15);
            let scale = rng.random_range(0.9..1.1);
            let counts = (0..STEPS_PER_DAY)
                .map(|k| {
                    // Centre of step k in hours.
                    let t = (k as f64 + 0.5) * 5.0 / 60.0;
                    let lambda = street.rate(t, weekend, shift, scale);
                    // lambda >= night floor * 0.9 > 0 and far below
                    // Poisson::MAX_LAMBDA, so the constructor cannot fail.
                    let poisson = Poisson::new(lambda).expect("rate is positive and finite");
                    poisson.sample(rng)
                })
                .collect();
            ObservationDay {
                date: format_iso_date(day),
                isoweekday: wd,
                counts,
            }
        })
        .collect()
}

/// Day number of the first history day: [`FIRST_DATE_BASE`] plus 1..=5.
pub(crate) fn first_day(rng: &mut ChaCha8Rng) -> i64 {
    // The base is a constant, valid date.
    let base = parse_iso_date(FIRST_DATE_BASE).expect("FIRST_DATE_BASE is a date");
    base + rng.random_range(1..=5i64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mission_day_is_a_weekday_and_dates_are_consecutive() {
        for seed in 0..30 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let d0 = first_day(&mut rng);
            let days = street_days(&mut rng, d0);
            assert_eq!(days.len(), CITY_DAYS);
            let last = days.last().unwrap();
            assert!(last.isoweekday <= 5, "{}", last.date);
            for (i, d) in days.iter().enumerate() {
                assert_eq!(parse_iso_date(&d.date), Some(d0 + i as i64));
                assert_eq!(d.isoweekday, isoweekday(d0 + i as i64));
                assert_eq!(d.counts.len(), 288);
                assert!(
                    d.counts
                        .iter()
                        .all(|c| c.is_finite() && *c >= 0.0 && c.fract() == 0.0)
                );
            }
        }
    }

    #[test]
    fn weekday_mornings_are_busier_than_weekend_mornings() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let d0 = first_day(&mut rng);
        let days = street_days(&mut rng, d0);
        let morning = |d: &ObservationDay| d.counts[72..112].iter().sum::<f64>();
        let wk: Vec<f64> = days
            .iter()
            .filter(|d| d.isoweekday <= 5)
            .map(morning)
            .collect();
        let we: Vec<f64> = days
            .iter()
            .filter(|d| d.isoweekday >= 6)
            .map(morning)
            .collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!(
            mean(&wk) > 1.5 * mean(&we),
            "{} vs {}",
            mean(&wk),
            mean(&we)
        );
    }
}
