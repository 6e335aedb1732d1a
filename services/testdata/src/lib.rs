//! # fortune-testdata
//!
//! Where the tests find the data that is not in the repository: the Basel
//! traffic data (`series.csv`, `flows_5min.csv`, see its README), kept in
//! `../shared/data/basel-radar` beside the checkout. A dev-dependency only;
//! it depends on no FORTUNE crate, so `fortune-model`'s own tests can use it.
//!
//! Without the data a test skips, and says so on stderr even when the
//! harness captures its output; under CI (env `CI` set) a missing folder
//! fails the test instead, so the parity and preset checks cannot pass
//! without running.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Overrides where the Basel data is; when set, the folder must hold it.
pub const BASEL_DIR_ENV: &str = "FORTUNE_BASEL_DIR";
/// The Basel data relative to the workspace root.
pub const BASEL_DIR_FROM_ROOT: &str = "../shared/data/basel-radar";
pub const SERIES_FILE: &str = "series.csv";
pub const FLOWS_FILE: &str = "flows_5min.csv";

/// The Basel CSV files, read once per test binary.
#[derive(Debug)]
pub struct BaselCsv {
    pub dir: PathBuf,
    /// Text of `series.csv`.
    pub series: String,
    /// Text of `flows_5min.csv`.
    pub flows: String,
}

/// The Basel data folder, or `None` after a note on stderr that `test` is
/// skipped. Panics when the data is missing under CI, or missing from a
/// folder named by [`BASEL_DIR_ENV`].
pub fn basel_dir(test: &str) -> Option<PathBuf> {
    let located = locate();
    match &located {
        Located::Found(dir) => Some(dir.clone()),
        Located::Missing { dir, explicit } => {
            if *explicit || under_ci() {
                panic!(
                    "the Basel data ({SERIES_FILE}, {FLOWS_FILE}) is missing at {}, needed by {test}: {}",
                    dir.display(),
                    if *explicit {
                        format!("{BASEL_DIR_ENV} names that folder")
                    } else {
                        format!(
                            "CI is set, so tests that need it fail instead of skipping; put the \
                             data at {BASEL_DIR_FROM_ROOT} beside the workspace or set {BASEL_DIR_ENV}"
                        )
                    }
                );
            }
            // Straight to the process's stderr: the test harness captures
            // `eprintln!` of a passing test, and a silent skip is the bug
            // this crate exists to prevent.
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED {test}: no Basel data at {} (set {BASEL_DIR_ENV}, or put it at \
                 {BASEL_DIR_FROM_ROOT} beside the workspace; under CI this fails)",
                dir.display()
            );
            None
        }
    }
}

/// The Basel CSV text, or `None` (skipped, see [`basel_dir`]).
pub fn basel_csv(test: &str) -> Option<&'static BaselCsv> {
    static CSV: OnceLock<BaselCsv> = OnceLock::new();
    let dir = basel_dir(test)?;
    Some(CSV.get_or_init(|| {
        let read = |f: &str| {
            let path = dir.join(f);
            std::fs::read_to_string(&path)
                .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
        };
        BaselCsv {
            series: read(SERIES_FILE),
            flows: read(FLOWS_FILE),
            dir: dir.clone(),
        }
    }))
}

enum Located {
    Found(PathBuf),
    Missing { dir: PathBuf, explicit: bool },
}

fn locate() -> Located {
    if let Some(dir) = std::env::var_os(BASEL_DIR_ENV).filter(|d| !d.is_empty()) {
        let dir = PathBuf::from(dir);
        return if holds_basel(&dir) {
            Located::Found(dir)
        } else {
            Located::Missing {
                dir,
                explicit: true,
            }
        };
    }
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let root = workspace_root(manifest).unwrap_or(manifest);
    let dir = normalise(&root.join(BASEL_DIR_FROM_ROOT));
    if holds_basel(&dir) {
        Located::Found(dir)
    } else {
        Located::Missing {
            dir,
            explicit: false,
        }
    }
}

/// The nearest ancestor of `from` (itself included) whose `Cargo.toml`
/// declares a `[workspace]`.
fn workspace_root(from: &Path) -> Option<&Path> {
    from.ancestors().find(|d| {
        std::fs::read_to_string(d.join("Cargo.toml"))
            .is_ok_and(|t| t.lines().any(|l| l.trim() == "[workspace]"))
    })
}

/// `a/b/../c` as `a/c`, so messages show a readable path (the folder may
/// not exist, so `canonicalize` cannot be used).
fn normalise(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::ParentDir if out.file_name().is_some() => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

fn holds_basel(dir: &Path) -> bool {
    dir.join(SERIES_FILE).is_file() && dir.join(FLOWS_FILE).is_file()
}

/// CI services set `CI`; as in `.ci/run`, any non-empty value counts.
fn under_ci() -> bool {
    std::env::var_os("CI").is_some_and(|v| !v.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_workspace_root() {
        let root = workspace_root(Path::new(env!("CARGO_MANIFEST_DIR"))).unwrap();
        assert!(root.join("services/testdata/Cargo.toml").is_file());
        assert!(workspace_root(Path::new("/")).is_none());
    }

    #[test]
    fn normalise_removes_parent_steps() {
        assert_eq!(
            normalise(Path::new("/w/repo/../shared/data")),
            PathBuf::from("/w/shared/data")
        );
        assert_eq!(normalise(Path::new("../x")), PathBuf::from("../x"));
    }
}
