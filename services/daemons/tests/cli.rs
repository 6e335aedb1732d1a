//! The service binaries' command lines (their behaviour as processes is
//! tested end to end in the top-level tests/services.rs).

use std::process::Command;

const BINS: [&str; 4] = [
    env!("CARGO_BIN_EXE_fortune-forecast"),
    env!("CARGO_BIN_EXE_fortune-plan"),
    env!("CARGO_BIN_EXE_fortune-adjust"),
    env!("CARGO_BIN_EXE_fortune-fleet"),
];

#[test]
fn help_explains_every_service() {
    for b in BINS {
        let out = Command::new(b).arg("--help").output().unwrap();
        assert!(out.status.success(), "{b} --help");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            text.contains("--scenario") && text.contains("--deployment"),
            "{b}: {text}"
        );
    }
}

#[test]
fn a_missing_or_invalid_scenario_is_exit_code_2() {
    let dir = std::env::temp_dir().join(format!("fortune-svc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"schema\": \"fortune-scenario\", ").unwrap();
    for b in BINS {
        for path in [dir.join("missing.json"), bad.clone()] {
            let out = Command::new(b)
                .args([
                    "--scenario",
                    path.to_str().unwrap(),
                    "--deployment",
                    "cli-test",
                ])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{b} {}: {err}", path.display());
            assert!(err.contains("scenario"), "{b}: {err}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
