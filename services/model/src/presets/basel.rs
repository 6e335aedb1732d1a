//! The Basel traffic data (`data/basel-radar`, see its README): 5-minute
//! vehicle counts per series and day, parsed from the two CSV files' text.
//!
//! `series.csv`: `series,location,direction,first_day,last_day,days`, one
//! row per series (the location may be quoted and contain commas).
//! `flows_5min.csv`: `series,date,isoweekday,s000,…,s287`, one row per
//! series-day, not sorted (days are sorted by date here).
//!
//! A series id listed twice in `series.csv` names two different measuring
//! campaigns whose days share one id in `flows_5min.csv` (in the 2017 data:
//! `1-flughafenstras-1` and `-2`, two 6-day campaigns five months apart).
//! Joining them would fake a 12-day history, so such a series is kept but
//! marked [`BaselSeries::ambiguous`] and is never usable.

use super::calendar::{isoweekday, parse_iso_date};
use crate::flows::{self, HORIZON_START_STEP, HORIZON_STEPS, STEPS_PER_DAY};
use crate::scenario::ObservationDay;
use std::collections::BTreeMap;
use thiserror::Error;

/// Fewest days a usable series has (history plus the mission day).
pub const MIN_DAYS: usize = 8;
/// Lowest mean count per 5 minutes over 06:00–09:20 on the history days
/// for a usable series: quieter streets hardly ever cross `o*` clearly.
pub const MIN_MEAN_COUNT: f64 = 10.0;

pub const SERIES_FILE: &str = "series.csv";
pub const FLOWS_FILE: &str = "flows_5min.csv";
const SERIES_HEADER: [&str; 6] = [
    "series",
    "location",
    "direction",
    "first_day",
    "last_day",
    "days",
];

/// Why the Basel CSV text was rejected. Lines are 1-based, as an editor
/// shows them.
#[derive(Debug, Error, PartialEq)]
pub enum BaselError {
    #[error("{file}: empty, expected a header line")]
    Empty { file: &'static str },
    #[error("{file} line {line}: header must be {expected}, got {got}")]
    Header {
        file: &'static str,
        line: usize,
        expected: String,
        got: String,
    },
    #[error("{file} line {line}: expected {expected} fields, got {got}")]
    FieldCount {
        file: &'static str,
        line: usize,
        expected: usize,
        got: usize,
    },
    #[error("{file} line {line}: unterminated quoted field")]
    Quote { file: &'static str, line: usize },
    #[error("{file} line {line}, column {column}: {value:?} {why}")]
    BadValue {
        file: &'static str,
        line: usize,
        column: String,
        value: String,
        why: String,
    },
    #[error("{FLOWS_FILE} line {line}: series {series:?} is not listed in {SERIES_FILE}")]
    UnknownSeries { line: usize, series: String },
    #[error("{FLOWS_FILE} line {line}: series {series:?} has a second row for {date}")]
    DuplicateDay {
        line: usize,
        series: String,
        date: String,
    },
}

/// One series: a device location and driving direction.
#[derive(Clone, Debug, PartialEq)]
pub struct BaselSeries {
    pub id: String,
    /// Street name as written by the device.
    pub location: String,
    /// Driving direction, 1 or 2.
    pub direction: u8,
    /// Full days, sorted by date, each with 288 counts.
    pub days: Vec<ObservationDay>,
    /// Listed more than once in `series.csv` (two campaigns under one id).
    pub ambiguous: bool,
}

impl BaselSeries {
    /// The days before the last one (the forecaster's and `o*`'s history).
    pub fn history(&self) -> &[ObservationDay] {
        match self.days.split_last() {
            Some((_, h)) => h,
            None => &[],
        }
    }

    /// The last day: the mission day's ground truth.
    pub fn last_day(&self) -> Option<&ObservationDay> {
        self.days.last()
    }

    /// `o*` over the history days (see [`flows::o_star`]).
    pub fn o_star(&self) -> Option<f64> {
        let days: Vec<&[f64]> = self.history().iter().map(|d| d.counts.as_slice()).collect();
        flows::o_star(&days)
    }

    /// Mean count per 5 minutes over steps 72..112 of the non-outage
    /// history days, or `None` if there is no such day.
    pub fn history_morning_mean(&self) -> Option<f64> {
        let horizon = HORIZON_START_STEP..HORIZON_START_STEP + HORIZON_STEPS;
        let good: Vec<&ObservationDay> = self
            .history()
            .iter()
            .filter(|d| !flows::is_outage_day(&d.counts))
            .collect();
        if good.is_empty() {
            return None;
        }
        let sum: f64 = good
            .iter()
            .flat_map(|d| d.counts[horizon.clone()].iter())
            .sum();
        Some(sum / (good.len() * HORIZON_STEPS) as f64)
    }

    /// SPEC §2: [`BaselSeries::is_busy`], and never an ambiguous id.
    pub fn is_usable(&self) -> bool {
        !self.ambiguous && self.is_busy()
    }

    /// The usable rule on the counts alone (export.py `busy_series`): at
    /// least [`MIN_DAYS`] days, a mean of at least [`MIN_MEAN_COUNT`] over
    /// 06:00–09:20 on the non-outage history days, and no outage on the last
    /// day. The forecaster's metrics use it whatever the ambiguity, as the
    /// Python evaluation does.
    pub fn is_busy(&self) -> bool {
        if self.days.len() < MIN_DAYS {
            return false;
        }
        match self.last_day() {
            Some(last) if !flows::is_outage_day(&last.counts) => {}
            _ => return false,
        }
        matches!(self.history_morning_mean(), Some(m) if m >= MIN_MEAN_COUNT)
    }
}

/// The Basel data set, series sorted by id.
#[derive(Clone, Debug, PartialEq)]
pub struct BaselData {
    series: Vec<BaselSeries>,
}

impl BaselData {
    /// Parse the text of `series.csv` and `flows_5min.csv`. Every count
    /// must be a finite number >= 0, every date a real `YYYY-MM-DD` whose
    /// weekday matches the `isoweekday` column, every series of the flows
    /// listed in `series.csv`, and no series-day may appear twice.
    pub fn from_csv(series_csv: &str, flows_csv: &str) -> Result<BaselData, BaselError> {
        let mut by_id: BTreeMap<String, BaselSeries> = BTreeMap::new();
        let mut rows = data_lines(series_csv);
        let (hline, header) = rows.next().ok_or(BaselError::Empty { file: SERIES_FILE })?;
        let header = split_csv(header).ok_or(BaselError::Quote {
            file: SERIES_FILE,
            line: hline,
        })?;
        if header != SERIES_HEADER {
            return Err(BaselError::Header {
                file: SERIES_FILE,
                line: hline,
                expected: SERIES_HEADER.join(","),
                got: header.join(","),
            });
        }
        for (line, text) in rows {
            let f = split_csv(text).ok_or(BaselError::Quote {
                file: SERIES_FILE,
                line,
            })?;
            if f.len() != SERIES_HEADER.len() {
                return Err(BaselError::FieldCount {
                    file: SERIES_FILE,
                    line,
                    expected: SERIES_HEADER.len(),
                    got: f.len(),
                });
            }
            let bad = |column: &str, value: &str, why: &str| BaselError::BadValue {
                file: SERIES_FILE,
                line,
                column: column.into(),
                value: value.into(),
                why: why.into(),
            };
            if f[0].is_empty() {
                return Err(bad("series", &f[0], "is not a series id"));
            }
            let direction: u8 = f[2]
                .parse()
                .map_err(|_| bad("direction", &f[2], "is not a direction (1 or 2)"))?;
            for (col, v) in [("first_day", &f[3]), ("last_day", &f[4])] {
                if parse_iso_date(v).is_none() {
                    return Err(bad(col, v, "is not a date YYYY-MM-DD"));
                }
            }
            f[5].parse::<usize>()
                .map_err(|_| bad("days", &f[5], "is not a day count"))?;
            by_id
                .entry(f[0].clone())
                .and_modify(|s| s.ambiguous = true)
                .or_insert_with(|| BaselSeries {
                    id: f[0].clone(),
                    location: f[1].clone(),
                    direction,
                    days: Vec::new(),
                    ambiguous: false,
                });
        }

        // Day number next to each day, for sorting and duplicate checks.
        let mut days: BTreeMap<String, Vec<(i64, usize, ObservationDay)>> = BTreeMap::new();
        let mut rows = data_lines(flows_csv);
        let (hline, header) = rows.next().ok_or(BaselError::Empty { file: FLOWS_FILE })?;
        let header = split_csv(header).ok_or(BaselError::Quote {
            file: FLOWS_FILE,
            line: hline,
        })?;
        let expected: Vec<String> = ["series", "date", "isoweekday"]
            .iter()
            .map(|s| s.to_string())
            .chain((0..STEPS_PER_DAY).map(|k| format!("s{k:03}")))
            .collect();
        if header != expected {
            return Err(BaselError::Header {
                file: FLOWS_FILE,
                line: hline,
                expected: "series,date,isoweekday,s000,…,s287".into(),
                got: abbreviate(&header.join(",")),
            });
        }
        for (line, text) in rows {
            let f = split_csv(text).ok_or(BaselError::Quote {
                file: FLOWS_FILE,
                line,
            })?;
            if f.len() != expected.len() {
                return Err(BaselError::FieldCount {
                    file: FLOWS_FILE,
                    line,
                    expected: expected.len(),
                    got: f.len(),
                });
            }
            let bad = |column: &str, value: &str, why: &str| BaselError::BadValue {
                file: FLOWS_FILE,
                line,
                column: column.into(),
                value: value.into(),
                why: why.into(),
            };
            let id = &f[0];
            if !by_id.contains_key(id) {
                return Err(BaselError::UnknownSeries {
                    line,
                    series: id.clone(),
                });
            }
            let day = parse_iso_date(&f[1])
                .ok_or_else(|| bad("date", &f[1], "is not a date YYYY-MM-DD"))?;
            let wd: u8 = f[2]
                .parse()
                .map_err(|_| bad("isoweekday", &f[2], "is not a weekday 1..=7"))?;
            if wd != isoweekday(day) {
                return Err(bad(
                    "isoweekday",
                    &f[2],
                    &format!(
                        "does not match the date {} (isoweekday {})",
                        f[1],
                        isoweekday(day)
                    ),
                ));
            }
            let mut counts = Vec::with_capacity(STEPS_PER_DAY);
            for (k, v) in f[3..].iter().enumerate() {
                match v.trim().parse::<f64>() {
                    // `+ 0.0` turns a written "-0" into 0.
                    Ok(c) if c.is_finite() && c >= 0.0 => counts.push(c + 0.0),
                    _ => return Err(bad(&format!("s{k:03}"), v, "is not a finite count >= 0")),
                }
            }
            let entry = days.entry(id.clone()).or_default();
            if entry.iter().any(|(d, _, _)| *d == day) {
                return Err(BaselError::DuplicateDay {
                    line,
                    series: id.clone(),
                    date: f[1].clone(),
                });
            }
            entry.push((
                day,
                line,
                ObservationDay {
                    date: f[1].clone(),
                    isoweekday: wd,
                    counts,
                },
            ));
        }
        for (id, mut list) in days {
            list.sort_by_key(|(d, _, _)| *d);
            if let Some(s) = by_id.get_mut(&id) {
                s.days = list.into_iter().map(|(_, _, d)| d).collect();
            }
        }
        Ok(BaselData {
            series: by_id.into_values().collect(),
        })
    }

    /// Every series, sorted by id.
    pub fn series(&self) -> &[BaselSeries] {
        &self.series
    }

    pub fn get(&self, id: &str) -> Option<&BaselSeries> {
        self.series
            .binary_search_by(|s| s.id.as_str().cmp(id))
            .ok()
            .map(|i| &self.series[i])
    }

    /// Ids of the usable series ([`BaselSeries::is_usable`]), sorted.
    pub fn usable_ids(&self) -> Vec<&str> {
        self.series
            .iter()
            .filter(|s| s.is_usable())
            .map(|s| s.id.as_str())
            .collect()
    }
}

/// Non-blank lines with their 1-based numbers (`\r\n` endings accepted).
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty())
}

/// Split one CSV line (RFC 4180 quoting within the line: `"a,b"` and `""`
/// for a quote). `None` if a quoted field is not closed.
fn split_csv(line: &str) -> Option<Vec<String>> {
    let mut fields = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    while let Some(c) = chars.next() {
        if quoted {
            match c {
                '"' if chars.peek() == Some(&'"') => {
                    cur.push('"');
                    chars.next();
                }
                '"' => quoted = false,
                _ => cur.push(c),
            }
        } else {
            match c {
                '"' => quoted = true,
                ',' => fields.push(std::mem::take(&mut cur)),
                _ => cur.push(c),
            }
        }
    }
    if quoted {
        return None;
    }
    fields.push(cur);
    Some(fields)
}

fn abbreviate(s: &str) -> String {
    match s.char_indices().nth(80) {
        Some((i, _)) => format!("{}…", &s[..i]),
        None => s.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SERIES: &str = "series,location,direction,first_day,last_day,days\n\
        a-1,\"1 F,Miescher-Str\",1,2015-02-28,2015-03-01,2\n\
        b-2,Elsewhere,2,2015-02-28,2015-02-28,1\n";

    fn flows_header() -> String {
        let mut h = String::from("series,date,isoweekday");
        for k in 0..288 {
            h.push_str(&format!(",s{k:03}"));
        }
        h
    }

    fn row(series: &str, date: &str, wd: u8, count: impl Fn(usize) -> String) -> String {
        let mut r = format!("{series},{date},{wd}");
        for k in 0..288 {
            r.push(',');
            r.push_str(&count(k));
        }
        r
    }

    fn flows(rows: &[String]) -> String {
        let mut t = flows_header();
        for r in rows {
            t.push('\n');
            t.push_str(r);
        }
        t.push('\n');
        t
    }

    #[test]
    fn parses_and_sorts_days() {
        let text = flows(&[
            row("a-1", "2015-03-01", 7, |k| format!("{}", k % 5)),
            row("a-1", "2015-02-28", 6, |_| "3".into()),
            row("b-2", "2015-02-28", 6, |_| "0".into()),
        ]);
        let data = BaselData::from_csv(SERIES, &text).unwrap();
        assert_eq!(data.series().len(), 2);
        let a = data.get("a-1").unwrap();
        assert_eq!(a.location, "1 F,Miescher-Str");
        assert_eq!(a.direction, 1);
        assert_eq!(a.days.len(), 2);
        assert_eq!(a.days[0].date, "2015-02-28");
        assert_eq!(a.days[1].counts[7], 2.0);
        assert_eq!(a.history().len(), 1);
        assert!(!a.is_usable(), "two days are too few");
        assert!(data.get("zzz").is_none());
    }

    #[test]
    fn errors_name_line_and_field() {
        let good = row("a-1", "2015-02-28", 6, |_| "3".into());
        let e = BaselData::from_csv(
            SERIES,
            &flows(&[
                good.clone(),
                row("a-1", "2015-03-01", 7, |k| {
                    if k == 17 { "-1".into() } else { "2".into() }
                }),
            ]),
        )
        .unwrap_err();
        assert_eq!(
            e,
            BaselError::BadValue {
                file: FLOWS_FILE,
                line: 3,
                column: "s017".into(),
                value: "-1".into(),
                why: "is not a finite count >= 0".into()
            }
        );
        assert!(
            e.to_string()
                .starts_with("flows_5min.csv line 3, column s017"),
            "{e}"
        );
        let e = BaselData::from_csv(
            SERIES,
            &flows(&[row("a-1", "2015-02-28", 6, |_| "NaN".into())]),
        )
        .unwrap_err();
        assert!(matches!(e, BaselError::BadValue { line: 2, .. }), "{e}");
        let e = BaselData::from_csv(
            SERIES,
            &flows(&[row("a-1", "2015-02-28", 6, |_| "inf".into())]),
        )
        .unwrap_err();
        assert!(matches!(e, BaselError::BadValue { line: 2, .. }), "{e}");
        // Wrong weekday.
        let e = BaselData::from_csv(
            SERIES,
            &flows(&[row("a-1", "2015-02-28", 5, |_| "1".into())]),
        )
        .unwrap_err();
        assert!(
            matches!(e, BaselError::BadValue { ref column, .. } if column == "isoweekday"),
            "{e}"
        );
        // Unknown series, duplicate day, short row.
        let e = BaselData::from_csv(
            SERIES,
            &flows(&[row("c-9", "2015-02-28", 6, |_| "1".into())]),
        )
        .unwrap_err();
        assert_eq!(
            e,
            BaselError::UnknownSeries {
                line: 2,
                series: "c-9".into()
            }
        );
        let e = BaselData::from_csv(SERIES, &flows(&[good.clone(), good.clone()])).unwrap_err();
        assert!(matches!(e, BaselError::DuplicateDay { line: 3, .. }), "{e}");
        let short = good[..good.len() - 2].to_string();
        let e = BaselData::from_csv(SERIES, &flows(&[short])).unwrap_err();
        assert_eq!(
            e,
            BaselError::FieldCount {
                file: FLOWS_FILE,
                line: 2,
                expected: 291,
                got: 290
            }
        );
        // Bad headers and files.
        let e = BaselData::from_csv("series,location\n", &flows(&[])).unwrap_err();
        assert!(
            matches!(
                e,
                BaselError::Header {
                    file: SERIES_FILE,
                    line: 1,
                    ..
                }
            ),
            "{e}"
        );
        let e = BaselData::from_csv(SERIES, "series,date,isoweekday,s000\n").unwrap_err();
        assert!(
            matches!(
                e,
                BaselError::Header {
                    file: FLOWS_FILE,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(
            BaselData::from_csv("", "").unwrap_err(),
            BaselError::Empty { file: SERIES_FILE }
        );
        let e = BaselData::from_csv(
            &format!("{SERIES}x,\"open,1,2015-01-01,2015-01-01,1\n"),
            &flows(&[]),
        )
        .unwrap_err();
        assert_eq!(
            e,
            BaselError::Quote {
                file: SERIES_FILE,
                line: 4
            }
        );
        let e = BaselData::from_csv(
            &format!("{SERIES}x,y,one,2015-01-01,2015-01-01,1\n"),
            &flows(&[]),
        )
        .unwrap_err();
        assert!(
            matches!(e, BaselError::BadValue { line: 4, ref column, .. } if column == "direction"),
            "{e}"
        );
    }

    #[test]
    fn usable_rule() {
        // Ten days 2015-03-02 .. 2015-03-11, morning counts 12 (mean >= 10).
        let start = parse_iso_date("2015-03-02").unwrap();
        let mk = |morning: f64, outage_last: bool| {
            let rows: Vec<String> = (0..10)
                .map(|i| {
                    let d = start + i;
                    row(
                        "a-1",
                        &super::super::calendar::format_iso_date(d),
                        isoweekday(d),
                        |k| {
                            if i == 9 && outage_last && (200..220).contains(&k) {
                                "0".into()
                            } else if (72..112).contains(&k) {
                                format!("{morning}")
                            } else {
                                "4".into()
                            }
                        },
                    )
                })
                .collect();
            BaselData::from_csv(SERIES, &flows(&rows)).unwrap()
        };
        let data = mk(12.0, false);
        assert_eq!(data.usable_ids(), vec!["a-1"]);
        let a = data.get("a-1").unwrap();
        assert_eq!(a.history_morning_mean(), Some(12.0));
        assert_eq!(a.o_star(), Some(12.0));
        assert!(mk(9.5, false).usable_ids().is_empty(), "too quiet");
        assert!(
            mk(12.0, true).usable_ids().is_empty(),
            "outage on the last day"
        );
        // A duplicated id in series.csv is ambiguous and never usable.
        let dup = format!("{SERIES}a-1,Other,1,2016-01-01,2016-01-02,2\n");
        let rows: Vec<String> = (0..10)
            .map(|i| {
                let d = start + i;
                row(
                    "a-1",
                    &super::super::calendar::format_iso_date(d),
                    isoweekday(d),
                    |_| "50".into(),
                )
            })
            .collect();
        let data = BaselData::from_csv(&dup, &flows(&rows)).unwrap();
        assert!(data.get("a-1").unwrap().ambiguous);
        assert!(data.usable_ids().is_empty());
    }

    #[test]
    fn csv_quoting() {
        assert_eq!(split_csv("a,\"b,c\",d").unwrap(), vec!["a", "b,c", "d"]);
        assert_eq!(split_csv("\"x\"\"y\",").unwrap(), vec!["x\"y", ""]);
        assert!(split_csv("\"open").is_none());
    }
}
