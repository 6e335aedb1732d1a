//! The zenoh bridge between a ground station and field hosts: mutual TLS
//! (a peer without a certificate of the operator's CA is refused), and a
//! lock-step mission flown from a second "host" — a network namespace
//! with its own mount and IPC namespace, /dev/shm and temp dir — whose
//! record equals the single-host run, with the station's bridge killed
//! mid-mission.
//!
//! The namespace test needs root (`ip netns`, `unshare`, `mount`), which CI
//! has; elsewhere it says why it does not run, and under `CI` a machine
//! that cannot run it is a failure.

mod common;

use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn certs(tmp: &Tmp, name: &str, station_ip: &str) -> PathBuf {
    let dir = tmp.path(name);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/bridge-certs.sh");
    let out = Command::new("bash")
        .arg(&script)
        .arg(&dir)
        .arg(station_ip)
        .arg("field")
        .output()
        .expect("running tools/bridge-certs.sh (needs bash and openssl)");
    assert!(
        out.status.success(),
        "bridge-certs.sh failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    dir
}

fn bridge_bin() -> PathBuf {
    let b = bin_dir().join("fortune-bridge");
    assert!(
        b.exists(),
        "fortune-bridge is not built next to fortune: run `cargo test --release --workspace` (or cargo build --release --workspace first)"
    );
    b
}

fn tls_args(dir: &Path, who: &str) -> Vec<String> {
    vec![
        "--bridge-ca".into(),
        dir.join("ca.pem").display().to_string(),
        "--bridge-cert".into(),
        dir.join(format!("{who}.pem")).display().to_string(),
        "--bridge-key".into(),
        dir.join(format!("{who}.key")).display().to_string(),
    ]
}

/// A free loopback UDP port (bound, then released).
fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

struct Kill(Child);

impl Drop for Kill {
    fn drop(&mut self) {
        // SAFETY: signalling our own child by pid.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let t = Instant::now();
        while t.elapsed() < Duration::from_secs(5) {
            if self.0.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// SIGKILLs the processes this test started in the namespaces if it ends
/// early (a failed assertion): their children follow (PDEATHSIG), and the
/// namespaces can go.
struct Reaper(Vec<u32>);

impl Drop for Reaper {
    fn drop(&mut self) {
        for &pid in &self.0 {
            let ours = std::fs::read(format!("/proc/{pid}/cmdline"))
                .map(|c| String::from_utf8_lossy(&c).contains("fortune"))
                .unwrap_or(false);
            if ours {
                // SAFETY: a process this test started.
                unsafe { libc::kill(pid as i32, libc::SIGKILL) };
            }
        }
    }
}

/// Wait for a line containing `what` on a child's stdout (read by a thread).
fn wait_line(rx: &std::sync::mpsc::Receiver<String>, what: &str, limit: Duration) -> String {
    let t = Instant::now();
    while t.elapsed() < limit {
        if let Ok(l) = rx.recv_timeout(Duration::from_millis(100))
            && l.contains(what)
        {
            return l;
        }
    }
    panic!("no line with {what} within {limit:?}");
}

fn lines(child: &mut Child) -> std::sync::mpsc::Receiver<String> {
    use std::io::BufRead;
    let out = child.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in std::io::BufReader::new(out).lines().map_while(Result::ok) {
            let _ = tx.send(l);
        }
    });
    rx
}

#[test]
fn the_bridge_lets_in_only_peers_with_a_certificate_of_the_operators_ca() {
    let tmp = Tmp::new("bridge-auth");
    let ours = certs(&tmp, "ours", "127.0.0.1");
    let theirs = certs(&tmp, "theirs", "127.0.0.1");
    let ep = format!("quic/127.0.0.1:{}", free_port());
    let mut station = Command::new(bridge_bin())
        .args(["listen", &ep, "--deployment", &deployment("bra-st")])
        .args(tls_args(&ours, "station"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let rx = lines(&mut station);
    let _station = Kill(station);
    wait_line(&rx, r#""ready":true"#, Duration::from_secs(20));

    let connect = |ca: &Path, who_dir: &Path, tag: &str| {
        let mut args = vec![
            "connect".to_string(),
            ep.clone(),
            "--deployment".into(),
            deployment(tag),
            "--connect-s".into(),
            "3".into(),
        ];
        let mut tls = tls_args(who_dir, "field");
        tls[1] = ca.join("ca.pem").display().to_string();
        args.extend(tls);
        let child = Command::new(bridge_bin())
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        wait_with_watchdog(child, Duration::from_secs(30), "fortune-bridge connect")
    };
    // A field host whose certificate another CA signed: the station
    // refuses it (the client side trusts the station, so only mTLS stops it).
    let (code, out, err) = connect(&ours, &theirs, "bra-f1");
    assert_eq!(code, 1, "stdout {out}\nstderr {err}");
    assert!(!out.contains(r#""ready":true"#), "{out}");
    assert!(err.contains("cannot reach the station"), "{err}");
    // A field host that does not trust the station's CA refuses it.
    let (code, out, _) = connect(&theirs, &theirs, "bra-f2");
    assert_eq!(code, 1);
    assert!(!out.contains(r#""ready":true"#), "{out}");
    // The operator's certificates: connected.
    let child = Command::new(bridge_bin())
        .args(["connect", &ep, "--deployment", &deployment("bra-f3")])
        .args(tls_args(&ours, "field"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut k = Kill(child);
    let rx = lines(&mut k.0);
    wait_line(&rx, r#""ready":true"#, Duration::from_secs(20));
}

#[test]
fn the_bridge_refuses_bad_input_with_exit_code_2() {
    let tmp = Tmp::new("bridge-bad");
    let ours = certs(&tmp, "ours", "127.0.0.1");
    let run = |args: &[String]| {
        let c = Command::new(bridge_bin())
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        wait_with_watchdog(c, Duration::from_secs(20), "fortune-bridge")
    };
    let mut a: Vec<String> = ["listen", "tcp/127.0.0.1:7447"].map(String::from).to_vec();
    a.extend(tls_args(&ours, "station"));
    let (code, _, err) = run(&a);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("quic/ADDR:PORT"), "{err}");
    // zenoh's TLS link is refused with the reason (it is unsound).
    let mut a: Vec<String> = ["listen", "tls/127.0.0.1:7447"].map(String::from).to_vec();
    a.extend(tls_args(&ours, "station"));
    let (code, _, err) = run(&a);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("zenoh#2557"), "{err}");
    let mut a: Vec<String> = ["listen", "quic/127.0.0.1:7447"].map(String::from).to_vec();
    let mut tls = tls_args(&ours, "station");
    tls[5] = tmp.path("missing.key").display().to_string();
    a.extend(tls);
    let (code, _, err) = run(&a);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--bridge-key") && err.contains("missing.key"),
        "{err}"
    );
    // The clients check the same before they start a bridge.
    let sc = s1(&tmp);
    let c = Command::new(bin_dir().join("fortune-inject"))
        .args(["--scenario", sc.to_str().unwrap(), "--lockstep"])
        .args(["--bridge-connect", "quic/127.0.0.1:1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, _, err) = wait_with_watchdog(c, Duration::from_secs(20), "fortune-inject");
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--bridge-ca"), "{err}");
    let (code, _, err) = wait_with_watchdog(
        fortune(&[
            "up",
            "--scenario",
            sc.to_str().unwrap(),
            "--bridge-listen",
            "127.0.0.1:7447",
        ])
        .args(tls_args(&ours, "station"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap(),
        Duration::from_secs(20),
        "fortune up",
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--bridge-listen"), "{err}");
}

/// Two "hosts" on one machine: network namespaces joined by a veth pair.
struct Hosts {
    station: String,
    field: String,
}

const STATION_IP: &str = "10.77.0.1";
const FIELD_IP: &str = "10.77.0.2";

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {args:?}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

impl Hosts {
    fn new() -> Result<Self, String> {
        let id = std::process::id() % 100_000;
        let h = Hosts {
            station: format!("fst{id}"),
            field: format!("ffd{id}"),
        };
        let (vs, vf) = (format!("vst{id}"), format!("vfd{id}"));
        // Made one by one so that Drop removes whatever was made.
        ip(&["netns", "add", &h.station])?;
        ip(&["netns", "add", &h.field])?;
        ip(&["link", "add", &vs, "type", "veth", "peer", "name", &vf])?;
        ip(&["link", "set", &vs, "netns", &h.station])?;
        ip(&["link", "set", &vf, "netns", &h.field])?;
        for (ns, dev, addr) in [(&h.station, &vs, STATION_IP), (&h.field, &vf, FIELD_IP)] {
            ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", dev])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(h)
    }

    /// `program args` on host `ns`: its own mount and IPC namespace, a
    /// fresh /dev/shm, and `tmpdir` as its temp dir (iceoryx2's files).
    fn command(ns: &str, tmpdir: &Path, program: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args([
            "netns",
            "exec",
            ns,
            "unshare",
            "--mount",
            "--ipc",
            "--propagation",
            "private",
        ])
        .args([
            "sh",
            "-c",
            r#"mount -t tmpfs -o mode=1777 tmpfs /dev/shm && exec "$0" "$@""#,
        ])
        .arg(program)
        .env("TMPDIR", tmpdir)
        .env("FORTUNE_BIN_DIR", bin_dir());
        c
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth end in it, and with it the
        // pair.
        let _ = ip(&["netns", "del", &self.station]);
        let _ = ip(&["netns", "del", &self.field]);
        // A pair made but not yet moved into the namespaces.
        let _ = ip(&["link", "del", &self.station.replace("fst", "vst")]);
    }
}

fn can_make_namespaces() -> Result<(), String> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return Err("not root".into());
    }
    for tool in ["ip", "unshare", "mount", "openssl"] {
        if Command::new("sh")
            .args(["-c", &format!("command -v {tool}")])
            .output()
            .map(|o| !o.status.success())
            .unwrap_or(true)
        {
            return Err(format!("{tool} is not installed"));
        }
    }
    Ok(())
}

#[test]
fn a_field_host_flies_the_single_host_mission_through_the_bridge_and_survives_its_restart() {
    require_bins();
    bridge_bin();
    if let Err(why) = can_make_namespaces() {
        assert!(
            std::env::var_os("CI").is_none(),
            "under CI the two-host test must run: {why}"
        );
        eprintln!("two-host bridge test not run: {why} (it needs root, ip, unshare, openssl)");
        return;
    }
    let tmp = Tmp::new("bridge-2h");
    let sc = s1(&tmp);
    let sc = sc.to_str().unwrap();
    let pki = certs(&tmp, "pki", STATION_IP);
    let hosts = Hosts::new().expect("making the two namespaces");
    let (st_tmp, fd_tmp) = (tmp.path("station-tmp"), tmp.path("field-tmp"));
    std::fs::create_dir_all(&st_tmp).unwrap();
    std::fs::create_dir_all(&fd_tmp).unwrap();
    let record = tmp.path("two-host.json");
    let dep = deployment("2h");
    let ep = format!("quic/{STATION_IP}:7447");

    // The reference: the same mission in one process.
    let single = tmp.path("single.json");
    run_ok(
        fortune(&[
            "mission",
            "--scenario",
            sc,
            "--seed",
            "1",
            "--forecast",
            "oracle",
            "-o",
            single.to_str().unwrap(),
        ]),
        Duration::from_secs(120),
        "fortune mission",
    );

    let mut up = Hosts::command(
        &hosts.station,
        &st_tmp,
        Path::new(env!("CARGO_BIN_EXE_fortune")),
    );
    up.args([
        "up",
        "--scenario",
        sc,
        "--seed",
        "1",
        "--forecast",
        "oracle",
        "--lockstep",
    ])
    .args([
        "--pace-ms",
        "80",
        "--no-inject",
        "--deployment",
        &dep,
        "--json",
    ])
    .args(["-o", record.to_str().unwrap(), "--bridge-listen", &ep])
    .args(tls_args(&pki, "station"))
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let up = up.spawn().unwrap();
    let up_pid = up.id();
    let mut reaper = Reaper(vec![up_pid]);

    // No way around the bridge: with the station running, an injector on
    // the field host finds no deployment of that name.
    std::thread::sleep(Duration::from_secs(2));
    let direct = Hosts::command(&hosts.field, &fd_tmp, &bin_dir().join("fortune-inject"))
        .args([
            "--scenario",
            sc,
            "--lockstep",
            "--deployment",
            &dep,
            "--connect-s",
            "3",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, _, err) = wait_with_watchdog(direct, Duration::from_secs(60), "direct injector");
    assert_eq!(
        code, 1,
        "the field host reached the station without the bridge:\n{err}"
    );
    assert!(err.contains("no fleet state"), "{err}");

    // A monitor on the field host, through a bridge of its own, started
    // before the injector so that it sees the mission from its first slot.
    let view = tmp.path("field-monitor.jsonl");
    let monitor = Hosts::command(&hosts.field, &fd_tmp, &bin_dir().join("fortune-monitor"))
        .args(["--deployment", "field", "-o", view.to_str().unwrap()])
        .args(["--bridge-connect", &ep, "--connect-s", "120"])
        .args(tls_args(&pki, "field"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let monitor_pid = monitor.id();
    reaper.0.push(monitor_pid);
    let t = Instant::now();
    while child_pid(monitor_pid, "fortune-bridge").is_none()
        && t.elapsed() < Duration::from_secs(30)
    {
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(1));

    let inject = Hosts::command(&hosts.field, &fd_tmp, &bin_dir().join("fortune-inject"))
        .args([
            "--scenario",
            sc,
            "--lockstep",
            "--retry-ms",
            "300",
            "--json",
        ])
        .args([
            "--deployment",
            "field",
            "--bridge-connect",
            &ep,
            "--connect-s",
            "120",
        ])
        .args(tls_args(&pki, "field"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let inject_pid = inject.id();
    reaper.0.push(inject_pid);

    // Kill the station's bridge twice mid-mission, once the field client
    // is flying it (its bridge child is running).
    let t = Instant::now();
    let mut kills = 0;
    while kills < 2 && t.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(1500));
        if child_pid(inject_pid, "fortune-bridge").is_none() {
            continue;
        }
        if let Some(b) = child_pid(up_pid, "fortune-bridge") {
            // SAFETY: a process this test started (through fortune up).
            unsafe { libc::kill(b, libc::SIGKILL) };
            kills += 1;
        }
    }
    assert_eq!(kills, 2, "the station's bridge was not found to kill");

    let (code, out, err) = wait_with_watchdog(inject, Duration::from_secs(300), "field injector");
    assert_eq!(code, 0, "field injector failed:\n{err}");
    let rep: Value = serde_json::from_str(out.trim()).unwrap();
    let (code, up_out, up_err) = wait_with_watchdog(up, Duration::from_secs(300), "fortune up");
    assert_eq!(code, 0, "fortune up failed:\n{up_err}");
    let up_rep: Value = serde_json::from_str(up_out.trim()).unwrap();
    let (code, _, mon_err) = wait_with_watchdog(monitor, Duration::from_secs(60), "field monitor");
    assert_eq!(code, 0, "field monitor failed:\n{mon_err}");
    drop(reaper);
    // The field monitor followed the mission to its end, alerts and
    // accepted decisions included (what it heard while the bridge was down
    // is lost to it: a monitor does not ask again).
    let lines: Vec<Value> = std::fs::read_to_string(&view)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(
        lines.last().map(|l| l["phase"].clone()),
        Some(Value::from("done"))
    );
    let heard: u64 = lines.iter().map(|l| l["alerts"].as_u64().unwrap()).sum();
    let accepted: u64 = lines.iter().map(|l| l["accepted"].as_u64().unwrap()).sum();
    assert!(
        heard > 0 && accepted > 0,
        "the field monitor heard {heard} alerts, {accepted} accepted"
    );

    assert_eq!(up_rep["restarts"]["fortune-bridge"], 2, "{up_rep}");
    assert!(
        record.exists() && record_without_timings(&record) == record_without_timings(&single),
        "the two-host record differs from the single-host one"
    );
    let alerts = record_without_timings(&single)["alerts"]
        .as_array()
        .map(Vec::len)
        .unwrap();
    assert!(alerts > 0);
    // Every alert one decision, none twice, none missing.
    assert_eq!(rep["sent"], alerts, "{rep}");
    assert_eq!(rep["decided"], alerts, "{rep}");
    assert_eq!(rep["missing"], 0, "{rep}");
    assert_eq!(rep["duplicates"], 0, "{rep}");
    assert_eq!(
        up_rep["prc_nr"],
        record_without_timings(&single)["metrics"]["prc_nr"]
    );
    drop(hosts);
    assert!(
        !Command::new("ip")
            .args(["netns", "list"])
            .output()
            .map(|o| String::from_utf8_lossy(&o.stdout)
                .contains(&format!("fst{}", std::process::id() % 100_000)))
            .unwrap_or(false),
        "the station namespace is left behind"
    );
}
