//! Runs the real binary (two processes) for a short alert ping-pong in
//! waitset mode and checks the shape of its JSON report. No timing
//! targets: the figures depend on the machine and its load.

use serde_json::Value;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_fortune-bench-ipc");

#[test]
fn alert_waitset_json_has_ordered_positive_percentiles() {
    let out = Command::new(BIN)
        .args([
            "--payloads",
            "alert",
            "--modes",
            "waitset",
            "--rounds",
            "200",
            "--json",
        ])
        .output()
        .expect("run fortune-bench-ipc");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "exit {:?}, stderr:\n{stderr}",
        out.status
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is not one JSON object ({e}):\n{}",
            String::from_utf8_lossy(&out.stdout)
        )
    });

    assert!(v["machine"].is_object(), "machine: {}", v["machine"]);
    assert!(v["machine"]["nproc"].as_u64().unwrap() >= 1);

    let results = v["results"].as_array().expect("results array");
    assert_eq!(results.len(), 2, "one result per transport: {results:?}");
    let mut transports: Vec<&str> = results
        .iter()
        .map(|r| r["transport"].as_str().unwrap())
        .collect();
    transports.sort();
    assert_eq!(transports, ["iceoryx2", "uds"]);
    for r in results {
        assert_eq!(r["mode"], "waitset");
        assert_eq!(r["payload"], "alert");
        assert_eq!(r["rounds"], 200);
        assert!(r["bytes"].as_u64().unwrap() > 0, "{r}");
        for prefix in ["", "rtt_"] {
            let f = |k: &str| {
                let key = format!("{prefix}{k}_us");
                r[&key]
                    .as_f64()
                    .unwrap_or_else(|| panic!("{key} missing or not a number in {r}"))
            };
            let (p50, p99, p999, max) = (f("p50"), f("p99"), f("p999"), f("max"));
            assert!(p50 > 0.0, "{prefix}p50 {p50} in {r}");
            assert!(
                p50 <= p99 && p99 <= p999 && p999 <= max,
                "{prefix}percentiles out of order in {r}"
            );
        }
        // The hop is half the round trip.
        let hop = r["p50_us"].as_f64().unwrap();
        let rtt = r["rtt_p50_us"].as_f64().unwrap();
        assert!((hop * 2.0 - rtt).abs() < 1e-9);
    }
    // iceoryx2 carries the repr(C) AlertMsg as it is.
    let iox = results
        .iter()
        .find(|r| r["transport"] == "iceoryx2")
        .unwrap();
    assert_eq!(iox["bytes"], 88);

    let ratios = v["ratios"].as_array().expect("ratios array");
    assert_eq!(ratios.len(), 1);
    assert_eq!(ratios[0]["payload"], "alert");
    assert_eq!(ratios[0]["mode"], "waitset");
    for k in ["p50", "p99", "p999", "max"] {
        assert!(
            ratios[0][k].as_f64().unwrap() > 0.0,
            "ratio {k}: {}",
            ratios[0]
        );
    }
}

#[test]
fn bad_arguments_exit_with_2() {
    for args in [
        &["--modes", "sleepy"][..],
        &["--rounds", "0"][..],
        &["--payloads", "plan7"][..],
        &["--transports", "tcp"][..],
    ] {
        let out = Command::new(BIN).args(args).output().expect("run");
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(!out.stderr.is_empty(), "{args:?}: no message");
    }
}
