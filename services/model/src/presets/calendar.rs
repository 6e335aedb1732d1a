//! Proleptic Gregorian dates as day numbers (days since 1970-01-01), for
//! ISO date strings and weekdays in observation histories. Howard Hinnant's
//! `days_from_civil` / `civil_from_days` algorithms.

/// Day number of `YYYY-MM-DD`, or `None` if the text is not exactly that
/// form or not a real calendar date (e.g. 2015-02-29).
pub fn parse_iso_date(s: &str) -> Option<i64> {
    let b = s.as_bytes();
    if b.len() != 10 || b[4] != b'-' || b[7] != b'-' {
        return None;
    }
    let num = |r: std::ops::Range<usize>| -> Option<i64> {
        // `get`: a multi-byte character must not make slicing panic.
        let part = s.get(r)?;
        if !part.bytes().all(|c| c.is_ascii_digit()) {
            return None;
        }
        part.parse().ok()
    };
    let (y, m, d) = (num(0..4)?, num(5..7)?, num(8..10)?);
    if !(1..=12).contains(&m) || d < 1 || d > days_in_month(y, m) {
        return None;
    }
    Some(days_from_civil(y, m, d))
}

/// `YYYY-MM-DD` of a day number (years 0..=9999).
pub fn format_iso_date(days: i64) -> String {
    let (y, m, d) = civil_from_days(days);
    format!("{y:04}-{m:02}-{d:02}")
}

/// ISO weekday, 1 = Monday … 7 = Sunday (1970-01-01 was a Thursday).
pub fn isoweekday(days: i64) -> u8 {
    ((days + 3).rem_euclid(7) + 1) as u8
}

fn is_leap(y: i64) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

fn days_in_month(y: i64, m: i64) -> i64 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        _ if is_leap(y) => 29,
        _ => 28,
    }
}

fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_dates_and_weekdays() {
        assert_eq!(parse_iso_date("1970-01-01"), Some(0));
        assert_eq!(isoweekday(0), 4);
        let d = parse_iso_date("2026-03-02").unwrap();
        assert_eq!(isoweekday(d), 1, "2026-03-02 is a Monday");
        assert_eq!(format_iso_date(d + 13), "2026-03-15");
        assert_eq!(isoweekday(d + 13), 7);
        // Basel data: 2015-02-14 was a Saturday.
        assert_eq!(isoweekday(parse_iso_date("2015-02-14").unwrap()), 6);
        // Leap years.
        assert!(parse_iso_date("2016-02-29").is_some());
        assert!(parse_iso_date("2015-02-29").is_none());
        assert!(parse_iso_date("2000-02-29").is_some());
        assert!(parse_iso_date("1900-02-29").is_none());
        assert_eq!(
            format_iso_date(parse_iso_date("2016-12-31").unwrap() + 1),
            "2017-01-01"
        );
    }

    #[test]
    fn rejects_malformed() {
        for s in [
            "2015-2-14",
            "2015/02/14",
            "2015-13-01",
            "2015-00-10",
            "2015-01-32",
            "+015-01-01",
            "",
        ] {
            assert!(parse_iso_date(s).is_none(), "{s}");
        }
    }

    #[test]
    fn round_trip() {
        for z in -700_000..2_900_000i64 {
            if z % 997 != 0 {
                continue;
            }
            assert_eq!(parse_iso_date(&format_iso_date(z)), Some(z));
        }
    }
}
