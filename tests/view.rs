//! The operator's web page in a real browser: headless Chromium driven by
//! chromedriver (WebDriver, over a few lines of HTTP on a local socket),
//! against `fortune-monitor --http` during a paced lock-step mission and
//! against `fortune replay` of a record. The page's DOM carries the values
//! it shows (data-* attributes); the tests read them back and compare with
//! the mission record.
//!
//! Under CI a missing chromium or chromedriver is a failure; elsewhere the
//! tests print why they skip.

mod common;

use common::{Tmp, alert_file, bin_dir, fortune, require_bins, s1};
use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// A child process killed when the test ends, however it ends.
struct Proc(Child, &'static str);

impl Drop for Proc {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

impl Proc {
    fn terminate(&mut self, limit: Duration) -> i32 {
        // SAFETY: signalling a child of this test.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let t = Instant::now();
        loop {
            if let Some(st) = self.0.try_wait().unwrap() {
                return st.code().unwrap_or(-1);
            }
            assert!(t.elapsed() < limit, "{} ignored SIGTERM", self.1);
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

fn run_ok(mut c: Command, what: &str) -> String {
    let out = c.output().unwrap();
    assert!(
        out.status.success(),
        "{what} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn which(name: &str) -> Option<PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| Path::new(d).join(name))
        .find(|p| p.is_file())
}

/// Spawn `c` and wait for the `http://ADDR/` it prints on stdout (it was
/// asked for port 0); its stdout is drained afterwards.
fn spawn_server(mut c: Command, what: &'static str) -> (Proc, String) {
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let out = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut sent = false;
        for line in BufReader::new(out).lines() {
            let Ok(line) = line else { break };
            if !sent && let Some(i) = line.find("http://") {
                let _ = tx.send(line[i..].trim().trim_end_matches('/').to_string());
                sent = true;
            }
        }
    });
    let p = Proc(child, what);
    let url = rx
        .recv_timeout(Duration::from_secs(60))
        .unwrap_or_else(|_| panic!("{what} did not print its web address"));
    (p, url)
}

/// Plain HTTP/1.1 on a loopback socket: enough for chromedriver.
fn http(port: u16, method: &str, path: &str, body: Option<&Value>) -> Value {
    try_http(port, method, path, body).unwrap_or_else(|e| panic!("{method} {path}: {e}"))
}

fn try_http(port: u16, method: &str, path: &str, body: Option<&Value>) -> std::io::Result<Value> {
    let mut s = TcpStream::connect(("127.0.0.1", port))?;
    s.set_read_timeout(Some(Duration::from_secs(120)))?;
    let body = body.map(|b| b.to_string()).unwrap_or_default();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )?;
    // chromedriver keeps the connection open whatever the request asks:
    // read the head, then exactly the body it announces.
    let mut r = BufReader::new(s);
    let mut length = None;
    let mut chunked = false;
    loop {
        let mut line = String::new();
        if r.read_line(&mut line)? == 0 {
            return Err(std::io::Error::other("connection closed"));
        }
        let l = line.trim_end().to_ascii_lowercase();
        if l.is_empty() {
            break;
        }
        if let Some(v) = l.strip_prefix("content-length:") {
            length = v.trim().parse::<usize>().ok();
        }
        chunked |= l.starts_with("transfer-encoding:") && l.contains("chunked");
    }
    let mut raw = Vec::new();
    if chunked {
        loop {
            let mut size = String::new();
            r.read_line(&mut size)?;
            let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
            if n == 0 {
                break;
            }
            let mut chunk = vec![0; n + 2];
            r.read_exact(&mut chunk)?;
            raw.extend_from_slice(&chunk[..n]);
        }
    } else if let Some(n) = length {
        raw.resize(n, 0);
        r.read_exact(&mut raw)?;
    } else {
        r.read_to_end(&mut raw)?;
    }
    let body = String::from_utf8_lossy(&raw);
    serde_json::from_str(&body).map_err(|e| std::io::Error::other(format!("{e}: {body}")))
}

/// A browser profile of this test only. On drop, every process started
/// with it (Chromium outlives a killed chromedriver) is killed, by pid,
/// and the folder removed.
struct Profile(PathBuf);

impl Drop for Profile {
    fn drop(&mut self) {
        let needle = format!("--user-data-dir={}", self.0.display());
        for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
            let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
                continue;
            };
            let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
                continue;
            };
            if cmd.split(|b| *b == 0).any(|a| a == needle.as_bytes()) {
                // SAFETY: a process this test's browser started.
                unsafe { libc::kill(pid, libc::SIGKILL) };
            }
        }
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// One headless Chromium session, closed (browser and driver) on drop.
struct Browser {
    port: u16,
    session: String,
    driver: Proc,
    _profile: Profile,
}

impl Browser {
    /// `None` (with the reason printed) when Chromium is not installed
    /// outside CI; a failure under CI.
    fn start(tag: &str) -> Option<Self> {
        let (Some(chromium), Some(driver)) = (which("chromium"), which("chromedriver")) else {
            let why = "chromium and chromedriver are needed (Debian: apt-get install chromium chromium-driver)";
            assert!(std::env::var_os("CI").is_none(), "{why}");
            eprintln!("skipped: {why}");
            return None;
        };
        let profile = Profile(std::env::temp_dir().join(format!(
            "fortune-view-chromium-{tag}-{}",
            std::process::id()
        )));
        let _ = std::fs::remove_dir_all(&profile.0);
        let port = {
            let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
            l.local_addr().unwrap().port()
        };
        let driver = Proc(
            Command::new(driver)
                .arg(format!("--port={port}"))
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
            "chromedriver",
        );
        let t = Instant::now();
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "chromedriver did not listen"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        // Root in a container: no sandbox; and nothing that reaches out to
        // the network on its own (there is none to reach).
        let args = [
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
            "--window-size=1400,1000",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([format!("--user-data-dir={}", profile.0.display())])
        .collect::<Vec<_>>();
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": chromium, "args": args}
        }}});
        // On a loaded 2-core machine chromedriver has once reset the
        // connection while Chromium started (CI dry run, issue 14 stop):
        // try the session twice more before failing.
        let mut tries = 0;
        let r = loop {
            tries += 1;
            match try_http(port, "POST", "/session", Some(&caps)) {
                Ok(r) => break r,
                Err(e) if tries < 3 => {
                    eprintln!("WebDriver session attempt {tries} failed: {e}; retrying");
                    std::thread::sleep(Duration::from_secs(2));
                }
                Err(e) => panic!("POST /session failed {tries} times: {e}"),
            }
        };
        let session = r["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no WebDriver session: {r}"))
            .to_string();
        Some(Self {
            port,
            session,
            driver,
            _profile: profile,
        })
    }

    fn cmd(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let p = format!("/session/{}{path}", self.session);
        let r = http(self.port, method, &p, body.as_ref());
        // A WebDriver error is {"value": {"error": "...", "message": ...}}.
        assert!(
            !r["value"]["error"].is_string(),
            "WebDriver {method} {path}: {r}"
        );
        r["value"].clone()
    }

    fn open(&self, url: &str) {
        self.cmd("POST", "/url", Some(json!({ "url": url })));
    }

    /// The values the page shows, from its DOM.
    fn state(&self) -> Value {
        let script = r#"
            const b = document.body.dataset;
            const rows = [...document.querySelectorAll('#uavs tbody tr')].map(r => ({
                uav: Number(r.dataset.uav), x: Number(r.dataset.x), y: Number(r.dataset.y),
                h: Number(r.dataset.h), activity: r.dataset.activity }));
            const feed = [...document.querySelectorAll('#feed tbody tr')].map(r => ({
                alert: Number(r.dataset.alert), decision: r.dataset.decision,
                group: r.dataset.group, text: r.innerText }));
            return { mode: b.mode || null, slot: b.slot === undefined ? null : Number(b.slot),
                     phase: b.phase || null, n_uavs: Number(b.nUavs), done: b.done === 'true',
                     prc_nr: b.prcNr === undefined ? null : b.prcNr,
                     off_f2: b.offF2 === undefined ? null : b.offF2,
                     accepted: Number(b.accepted), error: b.error || null,
                     uavs_text: document.getElementById('n-uavs').textContent,
                     prc_nr_text: document.getElementById('m-prc-nr').textContent,
                     rows, feed };"#;
        self.cmd(
            "POST",
            "/execute/sync",
            Some(json!({"script": script, "args": []})),
        )
    }

    /// Poll the page until `ok` holds (or fail after `limit`).
    fn wait_for(&self, limit: Duration, what: &str, ok: impl Fn(&Value) -> bool) -> Value {
        let t = Instant::now();
        loop {
            let s = self.state();
            assert!(s["error"].is_null(), "the page failed: {s}");
            if ok(&s) {
                return s;
            }
            assert!(
                t.elapsed() < limit,
                "timed out waiting for {what}; page: {s}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn element(&self, css: &str) -> String {
        let v = self.cmd(
            "POST",
            "/element",
            Some(json!({"using": "css selector", "value": css})),
        );
        v.as_object()
            .and_then(|o| o.values().next())
            .and_then(Value::as_str)
            .expect("an element reference")
            .to_string()
    }

    fn keys(&self, element: &str, keys: &str) {
        self.cmd(
            "POST",
            &format!("/element/{element}/value"),
            Some(json!({ "text": keys })),
        );
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = http(
            self.port,
            "DELETE",
            &format!("/session/{}", self.session),
            None,
        );
        let _ = self.driver.0.kill();
    }
}

fn record(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The page's number (a data attribute holds the shortest round-trip
/// text of the f64, as JSON does).
fn page_f64(v: &Value) -> f64 {
    v.as_str()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("not a number on the page: {v}"))
}

#[test]
fn the_live_page_follows_a_lockstep_mission_in_a_real_browser() {
    require_bins();
    let Some(browser) = Browser::start("live") else {
        return;
    };
    let tmp = Tmp::new("live");
    let sc = s1(&tmp);
    let sc_s = sc.to_str().unwrap();
    let n_uavs = record(&sc)["uavs"].as_array().unwrap().len();
    let rec = tmp.path("up.json");
    let dep = format!("t-view-{}", std::process::id());
    let mut monitor = Command::new(bin_dir().join("fortune-monitor"));
    monitor.args([
        "--deployment",
        &dep,
        "--scenario",
        sc_s,
        "--http",
        "127.0.0.1:0",
        "-o",
        tmp.path("monitor.jsonl").to_str().unwrap(),
    ]);
    let (mut monitor, url) = spawn_server(monitor, "fortune-monitor");
    let alerts = alert_file();
    let mut up = Proc(
        fortune(&[
            "up",
            "--scenario",
            sc_s,
            "--offline",
            "es2a",
            "--online",
            "greedy",
            "--seed",
            "1",
            "--forecast",
            "oracle",
            "--deployment",
            &dep,
            "-o",
            rec.to_str().unwrap(),
            "--json",
            "--lockstep",
            "--pace-ms",
            "120",
            "--alerts",
            alerts.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap(),
        "fortune up",
    );
    browser.open(&url);
    // While the mission runs, the page moves on by itself (events pushed
    // by the server; the test only reads the DOM).
    let early = browser.wait_for(Duration::from_secs(180), "a boundary past take-off", |s| {
        s["slot"].as_u64().is_some_and(|k| k >= 5) && !s["done"].as_bool().unwrap()
    });
    assert!(
        up.0.try_wait().unwrap().is_none(),
        "the mission ended before the page showed it running"
    );
    assert_eq!(early["mode"], "live");
    assert_eq!(early["n_uavs"].as_u64(), Some(n_uavs as u64));
    assert_eq!(early["uavs_text"], n_uavs.to_string());
    assert_eq!(early["rows"].as_array().unwrap().len(), n_uavs);
    let later = browser.wait_for(Duration::from_secs(60), "later boundaries", |s| {
        s["slot"].as_u64() > early["slot"].as_u64()
    });
    assert!(later["slot"].as_u64() > early["slot"].as_u64());
    let end = browser.wait_for(Duration::from_secs(240), "the end of the mission", |s| {
        s["done"].as_bool().unwrap()
    });
    let t = Instant::now();
    let code = loop {
        if let Some(st) = up.0.try_wait().unwrap() {
            break st.code();
        }
        assert!(t.elapsed() < Duration::from_secs(120), "fortune up hangs");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(code, Some(0), "fortune up failed");
    let r = record(&rec);
    // The final figures equal the record's (computed by the monitor from
    // the wire, not read from the record).
    assert_eq!(
        page_f64(&end["prc_nr"]),
        r["metrics"]["prc_nr"].as_f64().unwrap(),
        "{end}"
    );
    assert_eq!(
        page_f64(&end["off_f2"]),
        r["metrics"]["off_f2"].as_f64().unwrap()
    );
    assert_eq!(
        end["prc_nr_text"],
        format!("{:.3}", r["metrics"]["prc_nr"].as_f64().unwrap())
    );
    // Every accepted alert of the record is on the page with its group.
    let accepted: Vec<&Value> = r["alerts"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["decision"] == "accepted")
        .collect();
    assert!(!accepted.is_empty(), "the mission accepted no alert");
    assert_eq!(end["accepted"].as_u64(), Some(accepted.len() as u64));
    let feed = end["feed"].as_array().unwrap();
    for a in accepted {
        let group: Vec<String> = a["group"]
            .as_array()
            .unwrap()
            .iter()
            .map(|u| u.to_string())
            .collect();
        let row = feed
            .iter()
            .find(|f| f["alert"] == a["alert"])
            .unwrap_or_else(|| panic!("alert {} is not in the feed", a["alert"]));
        assert_eq!(row["decision"], "accepted");
        assert!(!group.is_empty());
        assert_eq!(row["group"], group.join(","), "alert {}", a["alert"]);
    }
    assert_eq!(monitor.terminate(Duration::from_secs(20)), 0);
}

/// Where the record's realised trajectory puts each UAV at the start of
/// `slot` (linear within a segment, at its depot on the ground before the
/// first one).
fn expected_positions(sc: &Value, rec: &Value, slot: u32) -> Vec<[f64; 3]> {
    let dt = sc["params"]["dt_s"].as_f64().unwrap_or(60.0);
    let t = slot as f64 * dt;
    let mut out: Vec<[f64; 3]> = sc["uavs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|u| {
            [
                u["start"][0].as_f64().unwrap(),
                u["start"][1].as_f64().unwrap(),
                0.0,
            ]
        })
        .collect();
    for up in rec["realised"]["uavs"].as_array().unwrap() {
        let id = up["uav"].as_u64().unwrap() as usize;
        for s in up["segments"].as_array().unwrap() {
            let (t0, t1) = (s["t0"].as_f64().unwrap(), s["t1"].as_f64().unwrap());
            let p = |k: &str, i: usize| s[k][i].as_f64().unwrap();
            if t1 <= t0 {
                continue;
            }
            if t1 <= t {
                out[id] = [p("to", 0), p("to", 1), p("to", 2)];
            } else if t0 <= t {
                let f = (t - t0) / (t1 - t0);
                out[id] = [0, 1, 2].map(|i| p("from", i) + (p("to", i) - p("from", i)) * f);
            }
        }
    }
    out
}

#[test]
fn the_replay_slider_shows_the_record_at_that_slot_in_a_real_browser() {
    let Some(browser) = Browser::start("replay") else {
        return;
    };
    let tmp = Tmp::new("replay");
    let sc = s1(&tmp);
    let sc_s = sc.to_str().unwrap();
    let rec = tmp.path("mission.json");
    let alerts = alert_file();
    run_ok(
        fortune(&[
            "mission",
            "--scenario",
            sc_s,
            "--offline",
            "es2a",
            "--online",
            "greedy",
            "--seed",
            "1",
            "--forecast",
            "oracle",
            "--alerts",
            alerts.to_str().unwrap(),
            "-o",
            rec.to_str().unwrap(),
        ]),
        "fortune mission",
    );
    let scv = record(&sc);
    let r = record(&rec);
    let mut replay = fortune(&[
        "replay",
        rec.to_str().unwrap(),
        "--scenario",
        sc_s,
        "--http",
        "127.0.0.1:0",
    ]);
    replay.stderr(Stdio::inherit());
    let (_replay, url) = spawn_server(replay, "fortune replay");
    browser.open(&url);
    let first = browser.wait_for(Duration::from_secs(60), "the replay", |s| {
        s["mode"] == "replay" && !s["rows"].as_array().unwrap().is_empty()
    });
    let t0 = scv["params"]["t0"].as_u64().unwrap_or(0) as u32;
    assert_eq!(first["slot"].as_u64(), Some(t0 as u64));
    // A slot with UAVs in the air, moving (positions differ from the
    // slot before), so the check below tells slots apart.
    let slots = scv["params"]["slots"].as_u64().unwrap() as u32;
    let slot = (t0 + 1..slots)
        .find(|&k| {
            let now = expected_positions(&scv, &r, k);
            let before = expected_positions(&scv, &r, k - 1);
            now.iter().filter(|p| p[2] > 0.0).count() >= 2 && now != before
        })
        .expect("a slot with UAVs in the air");
    let slider = browser.element("#slider");
    // Home, then one step per slot: as an operator would with the keyboard.
    let mut keys = String::from("\u{E011}");
    keys.extend(std::iter::repeat_n('\u{E014}', (slot - t0) as usize));
    browser.keys(&slider, &keys);
    let at = browser.wait_for(Duration::from_secs(20), "the slider's slot", |s| {
        s["slot"].as_u64() == Some(slot as u64)
    });
    let want = expected_positions(&scv, &r, slot);
    let rows = at["rows"].as_array().unwrap();
    assert_eq!(rows.len(), want.len());
    for row in rows {
        let id = row["uav"].as_u64().unwrap() as usize;
        let got = ["x", "y", "h"].map(|k| row[k].as_f64().unwrap());
        for i in 0..3 {
            assert!(
                (got[i] - want[id][i]).abs() < 1e-6,
                "UAV {id} at slot {slot}: page {got:?}, record {:?}",
                want[id]
            );
        }
    }
    assert!(!at["done"].as_bool().unwrap());
    // The end of the slider: the record's figures.
    browser.keys(&slider, "\u{E010}");
    let end = browser.wait_for(Duration::from_secs(20), "the last slot", |s| {
        s["done"].as_bool().unwrap()
    });
    assert_eq!(end["slot"].as_u64(), Some(slots as u64));
    assert_eq!(
        page_f64(&end["prc_nr"]),
        r["metrics"]["prc_nr"].as_f64().unwrap()
    );
    let accepted = r["alerts"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["decision"] == "accepted")
        .count();
    assert_eq!(end["accepted"].as_u64(), Some(accepted as u64));
}

#[test]
fn the_web_views_refuse_bad_input_with_exit_code_2() {
    let tmp = Tmp::new("bad");
    let sc = s1(&tmp);
    let sc_s = sc.to_str().unwrap();
    let no_auth = Command::new(bin_dir().join("fortune-monitor"))
        .args([
            "--deployment",
            &format!("t-view-bad-{}", std::process::id()),
        ])
        .args(["--scenario", sc_s, "--http", "0.0.0.0:0"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&no_auth.stderr);
    assert_eq!(no_auth.status.code(), Some(2), "{err}");
    assert!(err.contains("not a loopback address"), "{err}");
    let rec = tmp.path("mission.json");
    run_ok(
        fortune(&[
            "mission",
            "--scenario",
            sc_s,
            "--offline",
            "es2a",
            "--online",
            "greedy",
            "--seed",
            "1",
            "--forecast",
            "oracle",
            "-o",
            rec.to_str().unwrap(),
        ]),
        "fortune mission",
    );
    let replay = |record: &Path, scenario: &str| {
        let out = fortune(&["replay", record.to_str().unwrap(), "--scenario", scenario])
            .args(["--http", "127.0.0.1:0", "--max-s", "5"])
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let other = tmp.path("s1-seed2.json");
    run_ok(
        fortune(&[
            "scenario",
            "--preset",
            "s1",
            "--seed",
            "2",
            "-o",
            other.to_str().unwrap(),
        ]),
        "fortune scenario",
    );
    let (code, err) = replay(&rec, other.to_str().unwrap());
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is a record of scenario 's1-seed1'"), "{err}");
    let mut v = record(&rec);
    v["version"] = json!(99);
    let newer = tmp.path("newer.json");
    std::fs::write(&newer, v.to_string()).unwrap();
    let (code, err) = replay(&newer, sc_s);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("version 99"), "{err}");
    let (code, err) = replay(&sc, sc_s);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("not a mission record"), "{err}");
}
