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
        /// Slots from a re-plan's due boundary to the one it lands at.
        #[serde(default)]
        replan_lag: u32,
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
    pub replan_lag: u32,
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
                replan_lag: take_off.replan_lag,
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
                    replan_lag,
                    offline_plan_s,
                },
            )) => Self::start(
                sc,
                revision.clone(),
                TakeOff {
                    labels: labels.clone(),
                    replan_every: *replan_every,
                    replan_lag: *replan_lag,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::{MissionRecord, Timings};
    use fortune_adjust::{AdjusterConfig, OnlineMethod};
    use fortune_model::presets::{Preset, generate};
    use fortune_plan::opt::Stopping;
    use fortune_plan::{Method, Problem};

    const HASH: u64 = 0xfeed_beef;

    /// A finished mission's inputs, slot by slot: what the fleet service
    /// hears (the re-plan adopted at a boundary, then its decisions).
    struct Flown {
        sc: Scenario,
        revision: PlanRevision,
        labels: RecordLabels,
        replans: Vec<Replanned>,
        decided: Vec<(Alert, Decided)>,
        record: MissionRecord,
    }

    /// Boundary where the test mission adopts a re-plan.
    const REPLAN_AT: u32 = 60;

    fn fly(seed: u64) -> Flown {
        let sc = generate(Preset::S1, seed, None).unwrap();
        let pb = Problem::for_replanning(&sc, sc.offline_tasks()).unwrap();
        let off = fortune_plan::run(&pb, Method::Disg, seed, &Default::default(), &mut |_| {});
        let revision = PlanRevision::from_outcome(&pb, &off, 1);
        let labels = RecordLabels {
            offline: "disg".into(),
            online: "greedy".into(),
            seed,
        };
        let mut dec = Mission::with_decider(
            &sc,
            &pb,
            revision.clone(),
            labels.clone(),
            OnlineMethod::Greedy,
            AdjusterConfig::default(),
            seed,
        );
        let stop = Stopping::with_limits(Some(300), None).unwrap();
        let (mut replans, mut decided) = (Vec::new(), Vec::new());
        while !dec.is_over() {
            if dec.slot() == REPLAN_AT {
                let (r, _) = dec
                    .replan(&pb, sc.offline_tasks(), None, Method::Disg, 7, &stop)
                    .unwrap();
                dec.adopt(&r).unwrap();
                replans.push(r);
            }
            for a in dec.due_in_order(&sc.alerts) {
                let d = dec.decide(&a).unwrap();
                decided.push((a, d));
            }
            dec.advance();
        }
        let record = dec.finish(&sc, Timings::default());
        drop(dec);
        Flown {
            sc,
            revision,
            labels,
            replans,
            decided,
            record,
        }
    }

    fn timing(d: &Decided) -> DecisionTiming {
        DecisionTiming {
            alert: d.record.alert.0,
            accepted: d.record.accepted(),
            compute_us: 1.0,
        }
    }

    /// Feed the fleet's inputs to `m` from its boundary until boundary
    /// `until` (exclusive) or the end; `partial` more decisions of the
    /// boundary it stops at are applied without advancing (a crash in the
    /// middle of a boundary).
    fn feed(f: &Flown, m: &mut JournaledMission<'_>, until: u32, partial: usize) {
        while !m.mission().is_over() {
            let b = m.mission().slot();
            let mut here = f.decided.iter().filter(|(_, d)| d.record.slot == b);
            if b >= until {
                for (a, d) in here.take(partial) {
                    m.apply(a, d, timing(d)).unwrap();
                }
                return;
            }
            for r in f.replans.iter().filter(|r| r.slot == b) {
                m.adopt(r).unwrap();
            }
            for (a, d) in &mut here {
                m.apply(a, d, timing(d)).unwrap();
            }
            m.advance().unwrap();
        }
    }

    struct TmpFile(PathBuf);

    impl TmpFile {
        fn new(tag: &str) -> Self {
            let p = std::env::temp_dir().join(format!(
                "fortune-fleet-journal-{tag}-{}.jsonl",
                std::process::id()
            ));
            let _ = std::fs::remove_file(&p);
            TmpFile(p)
        }
    }

    impl Drop for TmpFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }

    fn start<'a>(f: &'a Flown, path: &Path) -> JournaledMission<'a> {
        let w = JournalWriter::create(path, &JournalHeader::new(HASH, "greedy")).unwrap();
        let take_off = TakeOff {
            labels: f.labels.clone(),
            replan_every: 0,
            replan_lag: 0,
            offline_plan_s: 0.25,
        };
        JournaledMission::start(&f.sc, f.revision.clone(), take_off, Some(w)).unwrap()
    }

    fn resume<'a>(f: &'a Flown, path: &Path) -> (JournaledMission<'a>, Contents) {
        JournaledMission::resume(&f.sc, path, HASH, "greedy")
            .unwrap()
            .expect("a mission to resume")
    }

    fn finish(m: &JournaledMission<'_>, f: &Flown) -> MissionRecord {
        m.mission().finish(&f.sc, Timings::default())
    }

    /// Killed at boundary 90 (after the re-plan), resumed, killed again and
    /// resumed at 150: the journal rebuilds exactly the mission it
    /// recorded each time, and the end is the uninterrupted mission's.
    #[test]
    fn a_resumed_journal_is_the_mission_it_recorded() {
        let f = fly(2);
        assert!(
            f.record.metrics.accepted > 0,
            "the test needs accepted alerts"
        );
        assert_eq!(f.replans.len(), 1);
        let tmp = TmpFile::new("replay");
        let mut live = start(&f, &tmp.0);
        feed(&f, &mut live, 90, 0);
        let before = (live.mission().snapshot(), live.timings().to_vec());
        let alerts = live.alerts().to_vec();
        drop(live);

        let (mut m, c) = resume(&f, &tmp.0);
        assert_eq!((c.dropped, c.torn), (0, false));
        assert_eq!(m.mission().slot(), 90);
        assert_eq!((m.mission().snapshot(), m.timings().to_vec()), before);
        assert_eq!(m.alerts(), &alerts[..]);
        assert_eq!(m.mission().revision(), 2, "the re-plan was not replayed");
        assert_eq!(
            m.take_off(),
            &TakeOff {
                labels: f.labels.clone(),
                replan_every: 0,
                replan_lag: 0,
                offline_plan_s: 0.25,
            }
        );
        feed(&f, &mut m, 150, 0);
        drop(m);
        let (mut m, _) = resume(&f, &tmp.0);
        assert_eq!(m.mission().slot(), 150);
        feed(&f, &mut m, u32::MAX, 0);
        assert!(m.mission().is_over());
        assert_eq!(finish(&m, &f), f.record);
        // The journal of the whole mission replays to its end.
        let (m, _) = resume(&f, &tmp.0);
        assert_eq!(finish(&m, &f), f.record);
    }

    /// What was journalled after the last synced boundary is dropped and
    /// cut from the file; the mission goes on from that boundary.
    #[test]
    fn entries_after_the_last_boundary_are_dropped_and_cut() {
        let f = fly(2);
        let b = (f.decided.iter())
            .map(|(_, d)| d.record.slot)
            .find(|&s| s > 20 && f.decided.iter().filter(|(_, d)| d.record.slot == s).count() >= 2)
            .expect("a boundary with two decisions");
        let tmp = TmpFile::new("cut");
        let mut live = start(&f, &tmp.0);
        feed(&f, &mut live, b, 0);
        let at_boundary = live.mission().snapshot();
        let synced = std::fs::metadata(&tmp.0).unwrap().len();
        feed(&f, &mut live, b, 2);
        assert_eq!(
            live.mission().decisions().len(),
            at_boundary.decisions.len() + 2
        );
        drop(live);
        assert!(std::fs::metadata(&tmp.0).unwrap().len() > synced);

        let (mut m, c) = resume(&f, &tmp.0);
        assert_eq!(c.dropped, 2);
        assert_eq!(c.keep, synced);
        assert_eq!(std::fs::metadata(&tmp.0).unwrap().len(), synced, "not cut");
        assert_eq!(m.mission().snapshot(), at_boundary);
        // The boundary's decisions, heard again, are applied once.
        feed(&f, &mut m, u32::MAX, 0);
        drop(m);
        let (m, c) = resume(&f, &tmp.0);
        assert_eq!(c.dropped, 0);
        assert_eq!(finish(&m, &f), f.record);
    }

    /// A crash in the middle of a write leaves a torn last line: dropped,
    /// not a panic and not an error. A torn header leaves nothing to
    /// resume.
    #[test]
    fn a_torn_last_line_is_dropped() {
        let f = fly(2);
        let tmp = TmpFile::new("torn");
        let mut live = start(&f, &tmp.0);
        feed(&f, &mut live, 40, 0);
        let at_boundary = live.mission().snapshot();
        drop(live);
        let whole = std::fs::read(&tmp.0).unwrap();
        // Half of the next advance, as a killed write would leave it.
        let next = serde_json::to_string(&Entry::Advance { slot: 41 }).unwrap();
        let mut torn = whole.clone();
        torn.extend_from_slice(&next.as_bytes()[..next.len() / 2]);
        std::fs::write(&tmp.0, &torn).unwrap();
        let (m, c) = resume(&f, &tmp.0);
        assert!(c.torn);
        assert_eq!(m.mission().snapshot(), at_boundary);
        assert_eq!(
            std::fs::read(&tmp.0).unwrap(),
            whole,
            "the torn tail is not cut"
        );
        drop(m);
        // Even a torn line that happens to parse is not trusted.
        let mut torn = whole.clone();
        torn.extend_from_slice(next.as_bytes());
        std::fs::write(&tmp.0, &torn).unwrap();
        let (m, c) = resume(&f, &tmp.0);
        assert!(c.torn);
        assert_eq!(m.mission().slot(), 40);
        drop(m);

        let header = serde_json::to_string(&JournalHeader::new(HASH, "greedy")).unwrap();
        std::fs::write(&tmp.0, &header.as_bytes()[..10]).unwrap();
        assert!(read(&tmp.0).unwrap().is_none());
        assert!(
            JournaledMission::resume(&f.sc, &tmp.0, HASH, "greedy")
                .unwrap()
                .is_none()
        );
        std::fs::write(&tmp.0, b"").unwrap();
        assert!(read(&tmp.0).unwrap().is_none());
        let _ = std::fs::remove_file(&tmp.0);
        assert!(read(&tmp.0).unwrap().is_none());
    }

    /// A bad line that is not the last, a journal of another mission or
    /// version, or entries the mission refuses: errors that say where,
    /// never a guess.
    #[test]
    fn a_journal_that_does_not_fit_is_refused_with_its_line() {
        let f = fly(2);
        let tmp = TmpFile::new("bad");
        let mut live = start(&f, &tmp.0);
        feed(&f, &mut live, 30, 0);
        drop(live);
        let good = std::fs::read_to_string(&tmp.0).unwrap();
        let lines: Vec<&str> = good.lines().collect();
        let with = |k: usize, line: &str| {
            let mut v = lines.clone();
            v[k] = line;
            let mut s = v.join("\n");
            s.push('\n');
            std::fs::write(&tmp.0, s).unwrap();
        };
        with(3, "{\"advance\":");
        match read(&tmp.0) {
            Err(JournalError::Corrupt { line: 4, .. }) => {}
            other => panic!("{other:?}"),
        }
        with(
            0,
            "{\"schema\":\"fortune-mission\",\"version\":1,\"scenario_hash\":1,\"online\":\"x\"}",
        );
        assert!(matches!(
            read(&tmp.0),
            Err(JournalError::NotAJournal { .. })
        ));
        let v9 = serde_json::to_string(&JournalHeader {
            version: 9,
            ..JournalHeader::new(HASH, "greedy")
        })
        .unwrap();
        with(0, &v9);
        assert!(matches!(
            read(&tmp.0),
            Err(JournalError::Version { found: 9, .. })
        ));
        std::fs::write(&tmp.0, &good).unwrap();
        let other = JournaledMission::resume(&f.sc, &tmp.0, HASH + 1, "greedy");
        assert!(matches!(other, Err(JournalError::Mismatch { .. })));
        let other = JournaledMission::resume(&f.sc, &tmp.0, HASH, "dist");
        assert!(matches!(other, Err(JournalError::Mismatch { .. })));
        // An advance that skips a boundary.
        let skip = serde_json::to_string(&Entry::Advance { slot: 99 }).unwrap();
        with(lines.len() - 1, &skip);
        match JournaledMission::resume(&f.sc, &tmp.0, HASH, "greedy") {
            Err(JournalError::Order { line, .. }) => assert_eq!(line, lines.len()),
            other => panic!("{:?}", other.map(|_| ())),
        }
        // A decision the mission refuses on replay (a second time).
        let apply = lines
            .iter()
            .position(|l| l.starts_with("{\"apply\""))
            .expect("an applied decision by slot 30");
        let mut v = lines.clone();
        v.insert(apply + 1, lines[apply]);
        std::fs::write(&tmp.0, v.join("\n") + "\n").unwrap();
        match JournaledMission::resume(&f.sc, &tmp.0, HASH, "greedy") {
            Err(JournalError::Replay { line, source, .. }) => {
                assert_eq!(line, apply + 2);
                assert!(matches!(source, MissionError::Duplicate { .. }));
            }
            other => panic!("{:?}", other.map(|_| ())),
        }
    }

    /// A malformed alert's NaN and infinities come back bit for bit.
    #[test]
    fn alerts_round_trip_bit_for_bit() {
        let a = Alert {
            id: AlertId(7),
            x: f64::NAN,
            y: f64::INFINITY,
            h: -0.0,
            start: 3,
            end: 2,
            data_mbit: f64::NEG_INFINITY,
            reward: 1e-300,
        };
        let e = Entry::Late {
            alert: (&a).into(),
            record: DecisionRecord::new(
                a.id,
                4,
                fortune_adjust::Decision::Rejected {
                    code: fortune_model::decision::RejectReason::SchemaMismatch,
                    delta_j: None,
                },
            ),
            timing: DecisionTiming {
                alert: 7,
                accepted: false,
                compute_us: 0.5,
            },
        };
        let back: Entry = serde_json::from_str(&serde_json::to_string(&e).unwrap()).unwrap();
        assert_eq!(back, e);
        let Entry::Late { alert, .. } = back else {
            unreachable!()
        };
        let b = Alert::from(&alert);
        assert!(b.x.is_nan() && b.y == f64::INFINITY && b.h.to_bits() == (-0.0f64).to_bits());
        assert_eq!(AlertBits::from(&b), AlertBits::from(&a));
    }
}
