//! Files in and out: scenarios, plans, the Basel data, result files. Every
//! failure names the file; all but a failed `mkdir` are the user's input.

use crate::UserError;
use fortune_model::Scenario;
use fortune_model::plan::Plan;
use fortune_model::presets::{self, BaselData, Preset};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum InputError {
    #[error("cannot read {what} {}: {error}", path.display())]
    Read {
        what: &'static str,
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("cannot write {what} {}: {error}", path.display())]
    Write {
        what: &'static str,
        path: PathBuf,
        error: std::io::Error,
    },
    /// The folder of an output file cannot be made: reported as an
    /// internal failure, as before the lab crate existed.
    #[error("creating {}: {error}", path.display())]
    CreateDir {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: invalid {what}: {msg}", path.display())]
    Invalid {
        what: &'static str,
        path: PathBuf,
        msg: String,
    },
    #[error("{}: plan does not fit the scenario: {msg}", path.display())]
    PlanMisfit { path: PathBuf, msg: String },
    #[error("{}: {msg}", dir.display())]
    Basel { dir: PathBuf, msg: String },
    #[error(
        "--preset basel and basel-dense need --observations DIR (a folder with series.csv and flows_5min.csv, \
         e.g. ../shared/data/basel-radar)"
    )]
    BaselWithoutObservations,
    #[error("cannot generate {what}: {msg}")]
    Generate { what: String, msg: String },
}

impl UserError for InputError {
    fn is_bad_input(&self) -> bool {
        !matches!(self, Self::CreateDir { .. })
    }
}

pub fn read_text(path: &Path, what: &'static str) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|error| InputError::Read {
        what,
        path: path.to_path_buf(),
        error,
    })
}

/// Write `text` to `path`, making its folder first.
pub fn write_text(path: &Path, text: &str, what: &'static str) -> Result<(), InputError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|error| InputError::CreateDir {
            path: dir.to_path_buf(),
            error,
        })?;
    }
    std::fs::write(path, text).map_err(|error| InputError::Write {
        what,
        path: path.to_path_buf(),
        error,
    })
}

/// [`write_text`], atomically: into a temporary file beside `path`, synced,
/// then renamed over it, so that a reader (or a crash) never sees half a
/// file. A path that exists and is not a regular file (`/dev/stdout`, a
/// pipe) cannot be renamed onto and is written in place.
pub fn write_text_atomic(path: &Path, text: &str, what: &'static str) -> Result<(), InputError> {
    use std::io::Write;
    if path.metadata().is_ok_and(|m| !m.is_file()) {
        return write_text(path, text, what);
    }
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir).map_err(|error| InputError::CreateDir {
            path: dir.to_path_buf(),
            error,
        })?;
    }
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let tmp_name = format!(
        ".{}.tmp-{}",
        name.as_deref().unwrap_or("out"),
        std::process::id()
    );
    let tmp = dir.map_or_else(|| PathBuf::from(&tmp_name), |d| d.join(&tmp_name));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    written.map_err(|error| {
        let _ = std::fs::remove_file(&tmp);
        InputError::Write {
            what,
            path: path.to_path_buf(),
            error,
        }
    })
}

pub fn load_scenario(path: &Path) -> Result<Scenario, InputError> {
    let text = read_text(path, "scenario")?;
    Scenario::from_json(&text).map_err(|e| InputError::Invalid {
        what: "scenario",
        path: path.to_path_buf(),
        msg: e.to_string(),
    })
}

/// A plan file, checked against the scenario it is meant for.
pub fn load_plan(path: &Path, sc: &Scenario) -> Result<Plan, InputError> {
    let text = read_text(path, "plan")?;
    let plan = Plan::from_json(&text).map_err(|e| InputError::Invalid {
        what: "plan",
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    plan.check(sc).map_err(|e| InputError::PlanMisfit {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    Ok(plan)
}

/// The Basel data of a folder holding series.csv and flows_5min.csv.
pub fn load_basel(dir: &Path) -> Result<BaselData, InputError> {
    let series = read_text(&dir.join("series.csv"), "Basel series list")?;
    let flows = read_text(&dir.join("flows_5min.csv"), "Basel flows")?;
    BaselData::from_csv(&series, &flows).map_err(|e| InputError::Basel {
        dir: dir.to_path_buf(),
        msg: e.to_string(),
    })
}

/// A preset scenario; `basel` reads its series from `observations`.
pub fn generate(
    preset: Preset,
    seed: u64,
    observations: Option<&Path>,
) -> Result<Scenario, InputError> {
    let data = match (preset, observations) {
        (p, Some(dir)) if p.needs_basel_data() => Some(load_basel(dir)?),
        (p, None) if p.needs_basel_data() => return Err(InputError::BaselWithoutObservations),
        _ => None,
    };
    presets::generate(preset, seed, data.as_ref()).map_err(|e| InputError::Generate {
        what: preset.to_string(),
        msg: e.to_string(),
    })
}

/// A new, empty folder under the system temp dir, named `PREFIX-PID-N`
/// with the first N not taken.
pub fn fresh_temp_dir(prefix: &str) -> Result<PathBuf, InputError> {
    let base = std::env::temp_dir();
    let pid = std::process::id();
    let mut n = 0u32;
    loop {
        let path = base.join(format!("{prefix}-{pid}-{n}"));
        match std::fs::create_dir(&path) {
            Ok(()) => return Ok(path),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < u32::MAX => n += 1,
            Err(error) => return Err(InputError::CreateDir { path, error }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_replace_the_file_whole_and_leave_no_temporary_behind() {
        let dir = fresh_temp_dir("fortune-atomic").unwrap();
        let path = dir.join("sub/record.json");
        write_text_atomic(&path, "first", "mission record").unwrap();
        write_text_atomic(&path, "second, longer", "mission record").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "second, longer");
        let names: Vec<String> = std::fs::read_dir(path.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["record.json"]);
        // Not a regular file: written in place.
        write_text_atomic(Path::new("/dev/null"), "x", "mission record").unwrap();
        // A folder cannot be replaced by a file: the error names the path,
        // and the temporary is gone.
        let e = write_text_atomic(&dir.join("sub"), "x", "mission record").unwrap_err();
        assert!(e.to_string().contains("cannot write mission record"), "{e}");
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert_eq!(left.len(), 1, "{left:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
