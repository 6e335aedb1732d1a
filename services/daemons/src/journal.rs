//! The append-only JSON-lines journal of a service that resumes after a
//! restart (the adjuster's decisions, the planner's closed loop): one
//! entry per line, written in one `write` so that a killed process loses at
//! most the entry it was writing, and a torn last line is skipped on replay.

use crate::common::bad;
use anyhow::{Context as _, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::io::{BufRead as _, Write as _};
use std::path::Path;

/// Appends entries to a journal file; without a file it journals nothing.
pub struct Journal {
    file: Option<std::fs::File>,
}

impl Journal {
    /// Open `path` for appending (created if missing); `None` journals
    /// nothing. A file that cannot be opened is the user's error.
    pub fn open(path: Option<&Path>) -> Result<Self> {
        let file = match path {
            Some(p) => Some(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(p)
                    .map_err(|e| bad(format!("{}: cannot open journal: {e}", p.display())))?,
            ),
            None => None,
        };
        Ok(Self { file })
    }

    pub fn append<E: Serialize>(&mut self, e: &E) -> Result<()> {
        if let Some(f) = &mut self.file {
            let mut line = serde_json::to_string(e).expect("journal entries serialize");
            line.push('\n');
            f.write_all(line.as_bytes())
                .context("writing the journal")?;
        }
        Ok(())
    }
}

/// The entries of the journal at `path`, in order; a missing file has none.
pub fn read<E: DeserializeOwned>(path: &Path) -> Result<Vec<E>> {
    let f = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(bad(format!("{}: cannot read journal: {e}", path.display()))),
    };
    let mut out = Vec::new();
    for line in std::io::BufReader::new(f).lines() {
        let line = line.context("reading the journal")?;
        match serde_json::from_str(&line) {
            Ok(e) => out.push(e),
            Err(_) => tracing::warn!(path = %path.display(), "torn journal line skipped"),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    enum E {
        A(u32),
        B { s: String },
    }

    #[test]
    fn entries_read_back_in_order_and_a_torn_last_line_is_skipped() {
        let dir = std::env::temp_dir().join(format!("fortune-journal-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("j.jsonl");
        let _ = std::fs::remove_file(&p);
        assert!(read::<E>(&p).unwrap().is_empty());
        let mut j = Journal::open(Some(&p)).unwrap();
        j.append(&E::A(1)).unwrap();
        j.append(&E::B { s: "x\ny".into() }).unwrap();
        drop(j);
        // Reopened: appends after what is there.
        let mut j = Journal::open(Some(&p)).unwrap();
        j.append(&E::A(3)).unwrap();
        drop(j);
        let mut f = std::fs::OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(b"{\"A\":").unwrap();
        drop(f);
        let got: Vec<E> = read(&p).unwrap();
        assert_eq!(got, vec![E::A(1), E::B { s: "x\ny".into() }, E::A(3)]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_unopenable_journal_is_the_users_error() {
        let e = Journal::open(Some(Path::new("/nonexistent-dir/j.jsonl")))
            .err()
            .expect("refused");
        assert!(e.to_string().contains("/nonexistent-dir/j.jsonl"), "{e}");
    }
}
