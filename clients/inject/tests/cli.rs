//! fortune-inject's command line (its behaviour against a deployment is
//! tested end to end in the top-level tests/services.rs).

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_fortune-inject");

#[test]
fn help_lists_the_modes() {
    let out = Command::new(BIN).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--lockstep",
        "--rate",
        "--alerts",
        "--probe-bad",
        "--json",
        "--observations",
    ] {
        assert!(text.contains(flag), "{flag} missing from --help");
    }
}

#[test]
fn bad_arguments_are_exit_code_2() {
    let out = Command::new(BIN)
        .args([
            "--scenario",
            "/nonexistent/s.json",
            "--deployment",
            "inject-cli",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read scenario"));
}

/// A scenario file in a fresh temp dir, removed on drop.
struct ScenarioFile(std::path::PathBuf);

impl ScenarioFile {
    fn new(tag: &str, sc: &fortune_model::Scenario) -> Self {
        let dir = std::env::temp_dir().join(format!("fortune-inject-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.json");
        std::fs::write(&path, sc.to_json()).unwrap();
        Self(path)
    }

    fn arg(&self) -> &str {
        self.0.to_str().unwrap()
    }
}

impl Drop for ScenarioFile {
    fn drop(&mut self) {
        if let Some(dir) = self.0.parent() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

fn preset(p: fortune_model::presets::Preset) -> fortune_model::Scenario {
    fortune_model::presets::generate(p, 1, None).unwrap()
}

/// `--observations` on a scenario without mission-day counts is the user's
/// error, reported before any deployment is needed.
#[test]
fn observations_without_replay_counts_are_exit_code_2() {
    let f = ScenarioFile::new("no-counts", &preset(fortune_model::presets::Preset::S1));
    let out = Command::new(BIN)
        .args([
            "--scenario",
            f.arg(),
            "--deployment",
            "inject-cli-obs",
            "--observations",
            "--connect-s",
            "0",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--observations needs the mission day's counts")
            && err.contains("horizon_counts"),
        "{err}"
    );
    // The Poisson stream has no slot clock to replay counts on.
    let out = Command::new(BIN)
        .args(["--scenario", f.arg(), "--observations", "--rate", "10"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
}

/// `city` carries the counts: the replay check passes and the injector goes
/// on to look for a deployment (none runs, so it gives up, exit 1).
#[test]
fn observations_of_a_city_scenario_pass_the_check() {
    let f = ScenarioFile::new("city", &preset(fortune_model::presets::Preset::City));
    let name = format!("inject-cli-city-{}", std::process::id());
    let out = Command::new(BIN)
        .args([
            "--scenario",
            f.arg(),
            "--deployment",
            &name,
            "--observations",
            "--lockstep",
            "--connect-s",
            "0.2",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("no fleet state"), "{err}");
    if let Ok(d) = fortune_interfaces::Deployment::new(&name) {
        let _ = d.remove_files();
    }
}
