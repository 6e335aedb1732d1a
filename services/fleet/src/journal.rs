//! The fleet's journal: every state change of the executing [`Mission`]
//! (the plan revision adopted at take-off, re-plans adopted, decisions
//! applied with their path updates or logged as not flown, slot advances),
//! appended as JSON lines after a versioned header and synced to disk at
//! every slot boundary, before the fleet announces the boundary.
//!
//! [`JournaledMission`] is the mission plus its journal: each transition
//! is applied to the [`Mission`] and then appended. A restarted fleet
//! ([`JournaledMission::resume`]) feeds the journal's entries through the
//! same transitions (one state machine, not a second slot loop) and is
//! then at the boundary after the last synced one. Entries after that
//! boundary are dropped and cut from the file: what the fleet heard for
//! the boundary it was at is asked again from its peers, so the journal is
//! always a sequence of whole boundaries. A torn last line (a crash in the
//! middle of a write) is detected and dropped; a bad line anywhere else is
//! an error, never a guess.
//!
//! JSON rather than postcard: the model types leave absent optional fields
//! out, which a format that does not describe itself cannot read back. The
//! alerts' floats are journalled as their bit patterns: a malformed alert's
//! NaN has no JSON number.

use crate::machine::{Decided, Mission, PlanRevision, Replanned};
use crate::mission::{DecisionTiming, MissionError, RecordLabels};
use fortune_adjust::DecisionRecord;
use fortune_model::state::FleetState;
use fortune_model::{Alert, AlertId, Scenario};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

pub const JOURNAL_SCHEMA: &str = "fortune-fleet-journal";
pub const JOURNAL_VERSION: u32 = 1;

/// The journal's first line: what it is and which mission it belongs to.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct JournalHeader {
    pub schema: String,
    pub version: u32,
    /// FNV-1a of the scenario file the mission flies.
    pub scenario_hash: u64,
    /// The online method whose decisions the fleet executes.
    pub online: String,
}

impl JournalHeader {
    pub fn new(scenario_hash: u64, online: &str) -> Self {
        Self {
            schema: JOURNAL_SCHEMA.into(),
            version: JOURNAL_VERSION,
            scenario_hash,
            online: online.into(),
        }
    }
}

/// An alert as journalled: its floats as bit patterns, so NaN and the
/// infinities of a malformed alert survive the round trip exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AlertBits {
    pub id: u32,
    pub start: u32,
    pub end: u32,
    /// x, y, h, data_mbit, reward.
    pub f: [u64; 5],
}

impl From<&Alert> for AlertBits {
    fn from(a: &Alert) -> Self {
        Self {
            id: a.id.0,
            start: a.start,
            end: a.end,
            f: [a.x, a.y, a.h, a.data_mbit, a.reward].map(f64::to_bits),
        }
    }
}

impl From<&AlertBits> for Alert {
    fn from(b: &AlertBits) -> Self {
        let [x, y, h, data_mbit, reward] = b.f.map(f64::from_bits);
        Alert {
            id: AlertId(b.id),
            x,
            y,
            h,
            start: b.start,
            end: b.end,
            data_mbit,
            reward,
        }
    }
}

/// One journal line after the header.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Entry {
    /// The plan revision adopted at take-off; the mission is at boundary
    /// `t0`. Synced.
    Plan {
        revision: PlanRevision,
        labels: RecordLabels,
        /// Closed-loop re-plan period of the plan (0: none).
        replan_every: u32,
        offline_plan_s: f64,
    },
    /// A re-plan adopted at its boundary.
    Adopt { replan: Replanned },
    /// A decision applied at the current boundary, with its path updates.
    Apply {
        alert: AlertBits,
        decided: Decided,
        timing: DecisionTiming,
    },
    /// A decision logged without changing a path (late, or refused).
    Late {
        alert: AlertBits,
        record: DecisionRecord,
        timing: DecisionTiming,
    },
    /// The current slot was flown: the mission is at boundary `slot`.
    /// Synced.
    Advance { slot: u32 },
}

impl Entry {
    /// Whether the journal is synced after it: the mission is at a new
    /// boundary.
    fn is_boundary(&self) -> bool {
        matches!(self, Entry::Plan { .. } | Entry::Advance { .. })
    }
}

#[derive(Debug, Error)]
pub enum JournalError {
    #[error("{}: {what}: {source}", path.display())]
    Io {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not a fleet journal (first line: {why})", path.display())]
    NotAJournal { path: PathBuf, why: String },
    #[error(
        "{}: fleet journal version {found}; this fleet reads version {JOURNAL_VERSION}",
        path.display()
    )]
    Version { path: PathBuf, found: u32 },
    #[error(
        "{}: line {line}: unreadable entry ({why}); only a torn last line is dropped",
        path.display()
    )]
    Corrupt {
        path: PathBuf,
        line: usize,
        why: String,
    },
    #[error("{}: written for another mission: {what}", path.display())]
    Mismatch { path: PathBuf, what: String },
    #[error("{}: line {line}: {what}", path.display())]
    Order {
        path: PathBuf,
        line: usize,
        what: String,
    },
    #[error("{}: line {line}: the mission refuses the entry on replay: {source}", path.display())]
    Replay {
        path: PathBuf,
        line: usize,
        #[source]
        source: MissionError,
    },
}

/// What reading a journal found.
#[derive(Debug)]
pub struct Contents {
    pub header: JournalHeader,
    /// The entries of the whole boundaries, with their line numbers (1 is
    /// the header).
    pub entries: Vec<(usize, Entry)>,
    /// Bytes of the file up to the end of the last synced boundary.
    pub keep: u64,
    /// Entries after that boundary (dropped).
    pub dropped: usize,
    /// Whether the last line was torn (dropped).
    pub torn: bool,
}

/// Read the journal at `path`. `None` when there is nothing to resume: no
/// file, an empty one, or one whose header line itself was torn (nothing
/// after it was ever synced).
pub fn read(path: &Path) -> Result<Option<Contents>, JournalError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(JournalError::Io {
                path: path.into(),
                what: "reading the journal",
                source,
            });
        }
    };
    // Every entry is one write ending in '\n': bytes after the last '\n'
    // are a write the crash cut short.
    let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let torn = complete < bytes.len();
    let mut lines = bytes[..complete].split_inclusive(|&b| b == b'\n');
    let Some(first) = lines.next() else {
        return Ok(None);
    };
    let header: JournalHeader =
        serde_json::from_slice(first).map_err(|e| JournalError::NotAJournal {
            path: path.into(),
            why: e.to_string(),
        })?;
    if header.schema != JOURNAL_SCHEMA {
        return Err(JournalError::NotAJournal {
            path: path.into(),
            why: format!("schema '{}'", header.schema),
        });
    }
    if header.version != JOURNAL_VERSION {
        return Err(JournalError::Version {
            path: path.into(),
            found: header.version,
        });
    }
    let mut offset = first.len() as u64;
    let mut keep = offset;
    let mut entries = Vec::new();
    let mut whole = 0;
    for (k, line) in lines.enumerate() {
        let n = k + 2;
        offset += line.len() as u64;
        let e: Entry = serde_json::from_slice(line).map_err(|e| JournalError::Corrupt {
            path: path.into(),
            line: n,
            why: e.to_string(),
        })?;
        let boundary = e.is_boundary();
        entries.push((n, e));
        if boundary {
            keep = offset;
            whole = entries.len();
        }
    }
    let dropped = entries.len() - whole;
    entries.truncate(whole);
    Ok(Some(Contents {
        header,
        entries,
        keep,
        dropped,
        torn,
    }))
}

/// Appends entries to a journal file.
pub struct JournalWriter {
    file: File,
    path: PathBuf,
}

impl JournalWriter {
    fn io(&self, what: &'static str) -> impl FnOnce(std::io::Error) -> JournalError + '_ {
        move |source| JournalError::Io {
            path: self.path.clone(),
            what,
            source,
        }
    }

    /// A new journal at `path` (replacing any file there) with `header`,
    /// synced, its directory entry included.
    pub fn create(path: &Path, header: &JournalHeader) -> Result<Self, JournalError> {
        let file = File::create(path).map_err(|source| JournalError::Io {
            path: path.into(),
            what: "creating the journal",
            source,
        })?;
        let mut w = Self {
            file,
            path: path.into(),
        };
        w.line(&serde_json::to_string(header).expect("a journal header serializes"))?;
        w.sync()?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            File::open(dir)
                .and_then(|d| d.sync_all())
                .map_err(w.io("syncing the journal's directory"))?;
        }
        Ok(w)
    }

    /// Continue the journal read as `contents`: what follows its last
    /// synced boundary is cut off.
    pub fn reopen(path: &Path, contents: &Contents) -> Result<Self, JournalError> {
        let file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|source| JournalError::Io {
                path: path.into(),
                what: "opening the journal",
                source,
            })?;
        let mut w = Self {
            file,
            path: path.into(),
        };
        w.file
            .set_len(contents.keep)
            .map_err(w.io("cutting the journal's unsynced tail"))?;
        w.file
            .seek(SeekFrom::End(0))
            .map_err(w.io("seeking to the journal's end"))?;
        w.sync()?;
        Ok(w)
    }

    fn line(&mut self, json: &str) -> Result<(), JournalError> {
        let mut line = String::with_capacity(json.len() + 1);
        line.push_str(json);
        line.push('\n');
        // One write per entry: a crash leaves at most that entry torn.
        let r = self.file.write_all(line.as_bytes());
        r.map_err(self.io("writing the journal"))
    }

    pub fn append(&mut self, e: &Entry) -> Result<(), JournalError> {
        self.line(&serde_json::to_string(e).expect("journal entries serialize"))
    }

    pub fn sync(&mut self) -> Result<(), JournalError> {
        let r = self.file.sync_data();
        r.map_err(self.io("syncing the journal"))
    }
}

/// A transition refused by the mission (the state is unchanged and
/// nothing was journalled) or a journal that could not be written.
#[derive(Debug, Error)]
pub enum StepError {
    #[error(transparent)]
    Refused(#[from] MissionError),
    #[error(transparent)]
    Journal(#[from] JournalError),
}

/// The take-off facts of a journalled mission.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeOff {
    pub labels: RecordLabels,
    pub replan_every: u32,
    pub offline_plan_s: f64,
}

/// An executing [`Mission`] whose every transition is journalled.
pub struct JournaledMission<'a> {
    mission: Mission<'a>,
    writer: Option<JournalWriter>,
    take_off: TakeOff,
    /// Compute time of every decision logged, in the mission's order.
    timings: Vec<DecisionTiming>,
    /// Path updates applied.
    updates: u32,
    /// The alerts of the decisions logged, in the mission's order.
    alerts: Vec<Alert>,
}

impl<'a> JournaledMission<'a> {
    /// Take off with `revision`; the journal (if any) gets the plan entry
    /// and is synced before this returns.
    pub fn start(
        sc: &'a Scenario,
        revision: PlanRevision,
        take_off: TakeOff,
        mut writer: Option<JournalWriter>,
    ) -> Result<Self, JournalError> {
        if let Some(w) = &mut writer {
            w.append(&Entry::Plan {
                revision: revision.clone(),
                labels: take_off.labels.clone(),
                replan_every: take_off.replan_every,
                offline_plan_s: take_off.offline_plan_s,
            })?;
            w.sync()?;
        }
        Ok(Self {
            mission: Mission::executor(sc, revision, take_off.labels.clone()),
            writer,
            take_off,
            timings: Vec::new(),
            updates: 0,
            alerts: Vec::new(),
        })
    }

    /// Rebuild the mission of the journal at `path` (written for the
    /// scenario hashed `scenario_hash` and online method `online`) and go
    /// on journalling there. `None` when the journal holds no take-off yet:
    /// start afresh.
    pub fn resume(
        sc: &'a Scenario,
        path: &Path,
        scenario_hash: u64,
        online: &str,
    ) -> Result<Option<(Self, Contents)>, JournalError> {
        let Some(contents) = read(path)? else {
            return Ok(None);
        };
        let expected = JournalHeader::new(scenario_hash, online);
        if contents.header.scenario_hash != scenario_hash {
            return Err(JournalError::Mismatch {
                path: path.into(),
                what: format!(
                    "scenario hash {:016x}, this one is {scenario_hash:016x}",
                    contents.header.scenario_hash
                ),
            });
        }
        if contents.header != expected {
            return Err(JournalError::Mismatch {
                path: path.into(),
                what: format!(
                    "online method '{}', this fleet runs '{online}'",
                    contents.header.online
                ),
            });
        }
        let Some(mut m) = Self::replay(sc, path, &contents.entries)? else {
            return Ok(None);
        };
        m.writer = Some(JournalWriter::reopen(path, &contents)?);
        Ok(Some((m, contents)))
    }

    /// The mission the entries describe, rebuilt through the same
    /// transitions that wrote them (nothing is written).
    pub fn replay(
        sc: &'a Scenario,
        path: &Path,
        entries: &[(usize, Entry)],
    ) -> Result<Option<Self>, JournalError> {
        let order = |line: usize, what: String| JournalError::Order {
            path: path.into(),
            line,
            what,
        };
        let mut it = entries.iter();
        let mut m = match it.next() {
            None => return Ok(None),
            Some((
                _,
                Entry::Plan {
                    revision,
                    labels,
                    replan_every,
                    offline_plan_s,
                },
            )) => Self::start(
                sc,
                revision.clone(),
                TakeOff {
                    labels: labels.clone(),
                    replan_every: *replan_every,
                    offline_plan_s: *offline_plan_s,
                },
                None,
            )?,
            Some((line, _)) => {
                return Err(order(
                    *line,
                    "the journal does not start with the plan".into(),
                ));
            }
        };
        for (line, e) in it {
            let line = *line;
            let refused = |r: Result<(), StepError>| match r {
                Ok(()) => Ok(()),
                Err(StepError::Refused(source)) => Err(JournalError::Replay {
                    path: path.into(),
                    line,
                    source,
                }),
                Err(StepError::Journal(e)) => Err(e),
            };
            match e {
                Entry::Plan { .. } => return Err(order(line, "a second take-off".into())),
                Entry::Adopt { replan } => refused(m.adopt(replan))?,
                Entry::Apply {
                    alert,
                    decided,
                    timing,
                } => refused(m.apply(&alert.into(), decided, timing.clone()))?,
                Entry::Late {
                    alert,
                    record,
                    timing,
                } => refused(m.record_late(&alert.into(), record.clone(), timing.clone()))?,
                Entry::Advance { slot } => {
                    if *slot != m.mission.slot() + 1 || m.mission.is_over() {
                        return Err(order(
                            line,
                            format!(
                                "advance to boundary {slot}, but the mission is at boundary {}",
                                m.mission.slot()
                            ),
                        ));
                    }
                    m.advance()?;
                }
            }
        }
        Ok(Some(m))
    }

    pub fn mission(&self) -> &Mission<'a> {
        &self.mission
    }

    pub fn take_off(&self) -> &TakeOff {
        &self.take_off
    }

    pub fn timings(&self) -> &[DecisionTiming] {
        &self.timings
    }

    pub fn updates(&self) -> u32 {
        self.updates
    }

    /// The alerts of the decisions logged so far, in the mission's order.
    pub fn alerts(&self) -> &[Alert] {
        &self.alerts
    }

    fn append(&mut self, e: Entry) -> Result<(), JournalError> {
        match &mut self.writer {
            Some(w) => w.append(&e),
            None => Ok(()),
        }
    }

    /// [`Mission::adopt`], journalled.
    pub fn adopt(&mut self, r: &Replanned) -> Result<(), StepError> {
        self.mission.adopt(r)?;
        self.append(Entry::Adopt { replan: r.clone() })?;
        Ok(())
    }

    /// [`Mission::apply`], journalled with the decision's compute time.
    pub fn apply(
        &mut self,
        alert: &Alert,
        d: &Decided,
        timing: DecisionTiming,
    ) -> Result<(), StepError> {
        self.mission.apply(alert, d)?;
        self.updates += d.updates.len() as u32;
        self.logged(alert, timing.clone());
        self.append(Entry::Apply {
            alert: alert.into(),
            decided: d.clone(),
            timing,
        })?;
        Ok(())
    }

    /// [`Mission::record_late`], journalled. A decision already logged
    /// for the alert is kept and nothing is written.
    pub fn record_late(
        &mut self,
        alert: &Alert,
        record: DecisionRecord,
        timing: DecisionTiming,
    ) -> Result<(), StepError> {
        if self.mission.decided(alert.id).is_some() {
            return Ok(());
        }
        self.mission.record_late(alert, record.clone());
        self.logged(alert, timing.clone());
        self.append(Entry::Late {
            alert: alert.into(),
            record,
            timing,
        })?;
        Ok(())
    }

    fn logged(&mut self, alert: &Alert, timing: DecisionTiming) {
        self.timings.push(timing);
        self.alerts.push(alert.clone());
    }

    /// [`Mission::advance`]; the journal is synced at the new boundary
    /// before this returns, so a boundary announced is never lost.
    pub fn advance(&mut self) -> Result<FleetState, JournalError> {
        let st = self.mission.advance();
        let slot = self.mission.slot();
        if let Some(w) = &mut self.writer {
            w.append(&Entry::Advance { slot })?;
            w.sync()?;
        }
        Ok(st)
    }
}
