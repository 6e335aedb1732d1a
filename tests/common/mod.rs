//! Helpers shared by the integration tests that run the binaries.

#![allow(dead_code)]

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub fn bin_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_fortune"))
        .parent()
        .expect("target dir")
        .to_path_buf()
}

pub fn require_bins() {
    for b in [
        "fortune-forecast",
        "fortune-plan",
        "fortune-adjust",
        "fortune-fleet",
        "fortune-inject",
        "fortune-monitor",
    ] {
        assert!(
            bin_dir().join(b).exists(),
            "{b} is not built next to fortune: run `cargo test --release --workspace` (or cargo build --release --workspace first)"
        );
    }
}

pub struct Tmp(pub PathBuf);

impl Tmp {
    pub fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("fortune-svc-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        Tmp(p)
    }
    pub fn path(&self, f: &str) -> PathBuf {
        self.0.join(f)
    }
}

impl Drop for Tmp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn deployment(tag: &str) -> String {
    format!("t-{tag}-{}", std::process::id())
}

pub fn fortune(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_fortune"));
    c.args(args);
    c
}

/// Wait for `child` at most `limit`; kill it (and fail) on timeout.
pub fn wait_with_watchdog(mut child: Child, limit: Duration, what: &str) -> (i32, String, String) {
    let t = Instant::now();
    loop {
        if let Some(_st) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            return (
                out.status.code().unwrap_or(-1),
                String::from_utf8_lossy(&out.stdout).into_owned(),
                String::from_utf8_lossy(&out.stderr).into_owned(),
            );
        }
        if t.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "{what}: watchdog fired after {limit:?}\nstderr:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn run_ok(mut c: Command, limit: Duration, what: &str) -> String {
    let child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, out, err) = wait_with_watchdog(child, limit, what);
    assert_eq!(code, 0, "{what} failed ({code}):\n{err}");
    out
}

pub fn s1(tmp: &Tmp) -> PathBuf {
    let p = tmp.path("s1.json");
    run_ok(
        fortune(&[
            "scenario",
            "--preset",
            "s1",
            "--seed",
            "1",
            "-o",
            p.to_str().unwrap(),
        ]),
        Duration::from_secs(60),
        "fortune scenario",
    );
    p
}

/// The 34 alerts of the s1 tests (JSONL).
pub fn alert_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/alerts-s1.jsonl")
}

pub fn record_without_timings(path: &Path) -> Value {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("timings");
    v
}

/// Children of `pid` called `name` (from /proc).
pub fn child_pid(pid: u32, name: &str) -> Option<i32> {
    for e in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let Some(close) = stat.rfind(')') else {
            continue;
        };
        let comm = &stat[stat.find('(').unwrap_or(0) + 1..close];
        let ppid: u32 = stat[close + 2..]
            .split_whitespace()
            .nth(1)
            .and_then(|x| x.parse().ok())
            .unwrap_or(0);
        // comm is truncated to 15 characters by the kernel; a child not yet
        // exec'd is still called `fortune`, like its parent.
        let same = comm == name || (comm.len() == 15 && name.starts_with(comm));
        if ppid == pid && same {
            return Some(p);
        }
    }
    None
}

/// What a deployment left in /dev/shm.
pub fn shm_leftovers(dep: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&format!("ft_{dep}_")))
        .collect()
}
