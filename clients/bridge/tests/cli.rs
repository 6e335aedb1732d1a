//! The bridge's command line refuses bad input with exit code 2 and says
//! what is wrong (the multi-host behaviour is in the top-level
//! tests/bridge.rs, which also needs this binary built: a package's
//! integration test makes cargo build its binaries).

use std::process::Command;

fn bridge(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_fortune-bridge"))
        .args(args)
        .output()
        .expect("running fortune-bridge");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_endpoints_and_missing_files_are_refused_with_exit_code_2() {
    let dir = std::env::temp_dir().join(format!("bridge-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let pem = dir.join("c.pem");
    std::fs::write(
        &pem,
        "-----BEGIN CERTIFICATE-----\nx\n-----END CERTIFICATE-----\n",
    )
    .unwrap();
    let pem = pem.to_str().unwrap();
    let missing = dir.join("missing.key");
    let missing = missing.to_str().unwrap();
    let files = [
        "--bridge-ca",
        pem,
        "--bridge-cert",
        pem,
        "--bridge-key",
        missing,
    ];
    for (side, ep, want) in [
        ("listen", "tcp/127.0.0.1:7447", "quic/ADDR:PORT"),
        ("connect", "quic/localhost:7447", "quic/ADDR:PORT"),
        ("listen", "tls/127.0.0.1:7447", "zenoh#2557"),
        ("listen", "quic/127.0.0.1:7447", "--bridge-key"),
    ] {
        let mut args = vec![side, ep];
        args.extend(files);
        let (code, err) = bridge(&args);
        assert_eq!(code, 2, "{side} {ep}: {err}");
        assert!(err.contains(want), "{side} {ep}: {err}");
    }
    let (code, err) = bridge(&["connect"]);
    assert_eq!(code, 2, "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
