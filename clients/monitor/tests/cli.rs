//! fortune-monitor's command line.

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_fortune-monitor");

#[test]
fn help_explains_the_options() {
    let out = Command::new(BIN).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("--deployment") && text.contains("--out"));
}

#[test]
fn a_bad_deployment_name_is_exit_code_2() {
    let out = Command::new(BIN)
        .args(["--deployment", "no/slash"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn an_idle_deployment_ends_after_max_s() {
    let dep = format!("monitor-idle-{}", std::process::id());
    let out = Command::new(BIN)
        .args(["--deployment", &dep, "--max-s", "0.3"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
