//! Checks on an alert before the adjuster looks at it: an alert from the
//! wire or a file may be malformed, and must be rejected with a reason, never
//! misread.

use crate::{Alert, AlertId, Scenario};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// A random alert (SPEC §1 ranges: 5-10 slots, 50-100 m, 40-120 Mbit,
/// reward 4-8) at a uniform position clear of buildings, appearing at slot
/// `start`: what `fortune-inject --rate` sends, and what the Module C
/// benchmark decides beside the preset's own alerts.
pub fn random_alert<R: Rng + ?Sized>(rng: &mut R, sc: &Scenario, id: AlertId, start: u32) -> Alert {
    let p = &sc.params;
    let dur = rng.random_range(5..=10u32);
    let end = (start + dur - 1).min(p.slots.saturating_sub(1));
    let (mut x, mut y) = (0.0, 0.0);
    for _ in 0..10_000 {
        x = rng.random_range(0.0..sc.map.width_m);
        y = rng.random_range(0.0..sc.map.height_m);
        if sc.inside_inflated_footprint(x, y).is_none() {
            break;
        }
    }
    Alert {
        id,
        x,
        y,
        h: rng.random_range(50.0..100.0),
        start,
        end,
        data_mbit: rng.random_range(40.0..120.0),
        reward: rng.random_range(4.0..8.0),
    }
}

/// Why an alert cannot be considered at all.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AlertCheck {
    /// A coordinate, altitude, data or reward is NaN or infinite.
    NotFinite,
    /// Outside the map.
    OutOfMap,
    /// Its window ends before it starts.
    EndBeforeStart,
    /// Its window is already over (or ends after the horizon).
    WindowPast,
    /// Inside a building's inflated footprint.
    InsideBuilding,
    /// Data requirement not positive, reward negative, altitude out of band.
    BadValue,
}

/// Check `a` at slot `now`.
pub fn check_alert(sc: &Scenario, a: &Alert, now: u32) -> Result<(), AlertCheck> {
    let vals = [a.x, a.y, a.h, a.data_mbit, a.reward];
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(AlertCheck::NotFinite);
    }
    if a.x < 0.0 || a.y < 0.0 || a.x > sc.map.width_m || a.y > sc.map.height_m {
        return Err(AlertCheck::OutOfMap);
    }
    if a.end < a.start {
        return Err(AlertCheck::EndBeforeStart);
    }
    if a.end < now || a.end >= sc.params.slots {
        return Err(AlertCheck::WindowPast);
    }
    if a.data_mbit <= 0.0 || a.reward < 0.0 || a.h < 0.0 || a.h > sc.params.h_max {
        return Err(AlertCheck::BadValue);
    }
    if sc.inside_inflated_footprint(a.x, a.y).is_some() {
        return Err(AlertCheck::InsideBuilding);
    }
    Ok(())
}

/// One line of a JSONL alert stream (the injector's format):
/// `{"id": 7, "x": 1200.0, "y": 800.0, "h": 60.0, "start": 12, "end": 19, "data": 80.0, "reward": 6.5}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlertLine {
    pub id: u32,
    pub x: f64,
    pub y: f64,
    pub h: f64,
    pub start: u32,
    pub end: u32,
    pub data: f64,
    pub reward: f64,
}

/// A line that could not be read.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineError {
    /// 1-based line number.
    pub line: usize,
    pub reason: String,
}

/// Parse a JSONL alert stream. Bad lines are reported with their number and
/// reason; the others are returned (blank lines and `#` comments skipped).
pub fn parse_alert_lines(text: &str) -> (Vec<AlertLine>, Vec<LineError>) {
    let mut ok: Vec<AlertLine> = Vec::new();
    let mut bad = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        match serde_json::from_str::<AlertLine>(line) {
            Ok(a) if ok.iter().any(|o| o.id == a.id) => bad.push(LineError {
                line: i + 1,
                reason: format!("duplicate alert id {}", a.id),
            }),
            Ok(a) => ok.push(a),
            Err(e) => bad.push(LineError {
                line: i + 1,
                reason: e.to_string(),
            }),
        }
    }
    (ok, bad)
}

/// The alerts of a stream in id order, renumbered 0, 1, … (the evaluator
/// and the realised plan refer to alerts by position).
pub fn alerts_from_lines(lines: &[AlertLine]) -> Vec<Alert> {
    let mut sorted: Vec<&AlertLine> = lines.iter().collect();
    sorted.sort_by_key(|a| a.id);
    sorted
        .iter()
        .enumerate()
        .map(|(i, a)| Alert {
            id: crate::AlertId(i as u32),
            x: a.x,
            y: a.y,
            h: a.h,
            start: a.start,
            end: a.end,
            data_mbit: a.data,
            reward: a.reward,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::{Preset, generate};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn random_alerts_are_valid_within_the_spec_ranges_and_seeded() {
        let sc = generate(Preset::S3, 1, None).unwrap();
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..200)
                .map(|i| random_alert(&mut rng, &sc, AlertId(i), 60))
                .collect::<Vec<_>>()
        };
        let alerts = draw(7);
        assert_eq!(alerts, draw(7), "same seed, same alerts");
        assert_ne!(alerts, draw(8));
        for a in &alerts {
            assert_eq!(check_alert(&sc, a, 60), Ok(()), "{a:?}");
            assert!((5..=10).contains(&(a.end - a.start + 1)), "{a:?}");
            assert!((50.0..100.0).contains(&a.h), "{a:?}");
            assert!((40.0..120.0).contains(&a.data_mbit), "{a:?}");
            assert!((4.0..8.0).contains(&a.reward), "{a:?}");
        }
        // The last boundary: the window is cut at the horizon.
        let last = sc.params.slots - 1;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(random_alert(&mut rng, &sc, AlertId(0), last).end, last);
    }
}
