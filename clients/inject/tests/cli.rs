//! fortune-inject's command line (its behaviour against a deployment is
//! tested end to end in the top-level tests/services.rs).

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_fortune-inject");

#[test]
fn help_lists_the_modes() {
    let out = Command::new(BIN).arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in ["--lockstep", "--rate", "--alerts", "--probe-bad", "--json"] {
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
