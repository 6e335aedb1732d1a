//! `fortune bench soak`: missions back to back in real time under an alert
//! stream, a `kill -9` of a random process every few minutes, and an
//! account of every alert (sent, decided in the record, lost, duplicated),
//! of every process's memory and descriptors per mission, and of the
//! latency per window.
//!
//! Each mission is its own `fortune up`: the services exit with their
//! mission, so a flat RSS from one mission to the next shows that nothing
//! a mission leaves behind (shared memory, journals, files) makes the next
//! one heavier, and the curve inside a mission shows growth while it flies.

use crate::bad;
use anyhow::{Context, Result};
use clap::Args;
use fortune_lab::report::{SoakKill, SoakMission, SoakReport, SoakRss, SoakTotals, SoakWindow};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// The processes a soak may kill: the four services and the injector.
const VICTIMS: [&str; 5] = [
    "fortune-forecast",
    "fortune-plan",
    "fortune-adjust",
    "fortune-fleet",
    "fortune-inject",
];

#[derive(Args)]
pub struct SoakArgs {
    /// How long to soak, minutes (the mission running at the end finishes).
    #[arg(long, default_value_t = 30.0, value_name = "MIN")]
    minutes: f64,
    /// Preset of every mission (one scenario, generated with --seed).
    #[arg(long, default_value = "s3")]
    preset: fortune_model::presets::Preset,
    /// Offered alert rate, alerts per second (Poisson, open loop).
    #[arg(long, default_value_t = 100.0, value_name = "PER_S")]
    rate: f64,
    /// Seconds of alert stream per mission (the mission lasts 10 s more).
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    mission_s: f64,
    /// A random process is killed (SIGKILL) every this many minutes.
    #[arg(long, default_value_t = 5.0, value_name = "MIN")]
    kill_every_min: f64,
    /// Processes that may be killed (default: all five).
    #[arg(long, value_delimiter = ',', value_name = "NAME,...")]
    victims: Vec<String>,
    /// Seed of the scenario, the plan and the choice of victims.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Offline method of the plan the adjuster works on.
    #[arg(long, default_value = "es2a")]
    offline: fortune_plan::Method,
    /// Adjuster latency mode: at most this many µs of polling before
    /// blocking, in a window that adapts to the gaps between alerts.
    #[arg(long, default_value_t = 500, value_name = "US")]
    spin_us: u64,
    /// Directory for the records, the injectors' logs, the services' stderr
    /// and the figure (soak.png, soak.svg).
    #[arg(long, default_value = "results/bench/soak", value_name = "DIR")]
    out_dir: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// One sample of one process.
struct Sample {
    t_s: f64,
    name: &'static str,
    rss_kib: u64,
}

pub fn soak(a: SoakArgs) -> Result<ExitCode> {
    use fortune_services::common as svc;
    for (flag, v) in [
        ("--minutes", a.minutes),
        ("--kill-every-min", a.kill_every_min),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= 7.0 * 24.0 * 60.0) {
            return Err(bad(format!(
                "{flag} must be between 0 and a week of minutes, got {v}"
            )));
        }
    }
    if !(a.mission_s.is_finite() && a.mission_s >= 1.0) {
        return Err(bad(format!(
            "--mission-s must be at least 1, got {}",
            a.mission_s
        )));
    }
    svc::seconds("--mission-s", a.mission_s, svc::MAX_WAIT_S).map_err(|e| bad(e.to_string()))?;
    if a.rate.is_nan() || a.rate <= 0.0 {
        return Err(bad(format!("--rate must be positive, got {}", a.rate)));
    }
    svc::check_rate("--rate", a.rate).map_err(|e| bad(e.to_string()))?;
    let victims: Vec<&'static str> = if a.victims.is_empty() {
        VICTIMS.to_vec()
    } else {
        a.victims
            .iter()
            .map(|v| {
                let full = format!("fortune-{}", v.trim_start_matches("fortune-"));
                VICTIMS.iter().copied().find(|n| *n == full).ok_or_else(|| {
                    bad(format!(
                        "--victims: unknown process {v:?} (one of {})",
                        VICTIMS.join(", ")
                    ))
                })
            })
            .collect::<Result<_>>()?
    };
    std::fs::create_dir_all(&a.out_dir)
        .with_context(|| format!("creating {}", a.out_dir.display()))?;
    let me = std::env::current_exe().context("locating fortune")?;
    let sc = crate::generate(a.preset, a.seed, None)?;
    let sc_path = a.out_dir.join(format!("{}.json", a.preset.name()));
    crate::write_text(&sc_path, &sc.to_json(), "scenario")?;
    let horizon_s = (sc.params.slots - sc.params.t0) as f64 * sc.params.dt_s;
    let speedup = horizon_s / (a.mission_s + 10.0);
    let load_at_start = load_average();
    let shm_before = shm_entries();
    // Victims and their times come from a stream of their own.
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed ^ 0x50a4_c0de_50a4_c0de);
    let kill_every = Duration::from_secs_f64(a.kill_every_min * 60.0);
    let soak_for = Duration::from_secs_f64(a.minutes * 60.0);
    let t0 = Instant::now();
    let t0_ns = fortune_interfaces::now_ns();
    let mut next_kill = kill_every;
    let mut victim: Option<&'static str> = None;
    let mut samples: Vec<Sample> = Vec::new();
    let mut kills: Vec<SoakKill> = Vec::new();
    let mut missions: Vec<SoakMission> = Vec::new();
    // (seconds into the soak, latency µs) of every decision heard.
    let mut latencies: Vec<(f64, f64)> = Vec::new();
    eprintln!(
        "bench soak: {} ({} UAVs) for {} min, {} alerts/s, {} s of stream per mission (speed-up {speedup:.1}), a kill -9 every {} min; load {load_at_start:.2}",
        a.preset.name(),
        sc.uavs.len(),
        a.minutes,
        a.rate,
        a.mission_s,
        a.kill_every_min
    );
    while t0.elapsed() < soak_for {
        let i = missions.len();
        let started_s = t0.elapsed().as_secs_f64();
        let rec = a.out_dir.join(format!("mission-{i:03}.json"));
        let log = a.out_dir.join(format!("mission-{i:03}.alerts.jsonl"));
        let err = a.out_dir.join(format!("mission-{i:03}.stderr"));
        let _ = std::fs::remove_file(&log);
        let mut child = Command::new(&me)
            .args(["up", "--scenario"])
            .arg(&sc_path)
            .args(["--offline", a.offline.name(), "--online", "greedy"])
            .args(["--forecast", "oracle", "--seed", &a.seed.to_string()])
            .args(["--realtime", "--speedup", &speedup.to_string()])
            .args(["--rate", &a.rate.to_string()])
            .args(["--rate-duration-s", &a.mission_s.to_string()])
            .args(["--spin-us", &a.spin_us.to_string()])
            .args(["--deployment", &format!("soak-{}-{i}", std::process::id())])
            .arg("--alert-log")
            .arg(&log)
            .arg("-o")
            .arg(&rec)
            .arg("--json")
            .stdout(Stdio::piped())
            .stderr(
                std::fs::File::create(&err)
                    .with_context(|| format!("creating {}", err.display()))?,
            )
            .spawn()
            .context("running fortune up")?;
        let up_pid = child.id();
        let mut rss_peak: BTreeMap<String, u64> = BTreeMap::new();
        let mut fds_max: BTreeMap<String, u64> = BTreeMap::new();
        let mut last_sample = Instant::now() - Duration::from_secs(1);
        let status = loop {
            if let Some(st) = child.try_wait()? {
                break st;
            }
            let kids = children(up_pid);
            if last_sample.elapsed() >= Duration::from_secs(1) {
                last_sample = Instant::now();
                let t_s = t0.elapsed().as_secs_f64();
                for &(pid, name) in kids.iter().chain([(up_pid as i32, "fortune up")].iter()) {
                    if let Some((rss_kib, fds)) = rss_and_fds(pid) {
                        samples.push(Sample { t_s, name, rss_kib });
                        let r = rss_peak.entry(name.to_string()).or_default();
                        *r = (*r).max(rss_kib);
                        let f = fds_max.entry(name.to_string()).or_default();
                        *f = (*f).max(fds);
                    }
                }
            }
            if t0.elapsed() >= next_kill {
                let v = *victim.get_or_insert_with(|| victims[rng.random_range(0..victims.len())]);
                // The victim may not run yet (the injector starts once the
                // plan is made): strike it as soon as it does.
                if let Some(&(pid, _)) = kids.iter().find(|(_, n)| *n == v) {
                    // SAFETY: signalling a process this soak started.
                    if unsafe { libc::kill(pid, libc::SIGKILL) } == 0 {
                        let at_s = t0.elapsed().as_secs_f64();
                        eprintln!(
                            "bench soak: {at_s:.0} s: kill -9 {v} (pid {pid}) in mission {i}"
                        );
                        kills.push(SoakKill {
                            at_s,
                            mission: i,
                            victim: v.to_string(),
                        });
                        victim = None;
                        next_kill += kill_every;
                    }
                }
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        let mut out = String::new();
        if let Some(mut so) = child.stdout.take() {
            use std::io::Read;
            let _ = so.read_to_string(&mut out);
        }
        let up: Value = serde_json::from_str(out.trim()).unwrap_or(Value::Null);
        let acc = account(&log, &rec, t0_ns, &mut latencies)?;
        let m = SoakMission {
            index: i,
            started_s,
            wall_s: t0.elapsed().as_secs_f64() - started_s,
            exit_code: status.code(),
            sent: acc.sent,
            in_record: acc.in_record,
            lost: acc.lost,
            duplicates: acc.duplicates + up["inject"]["duplicates"].as_u64().unwrap_or(0),
            restarts: up["restarts"].clone(),
            prc_nr: up["mission"]["prc_nr"].as_f64(),
            rss_peak_kib: rss_peak,
            fds_max,
            shm_leftover: shm_entries() as i64 - shm_before as i64,
        };
        eprintln!(
            "bench soak: mission {i} ({:.0} s, exit {}): {} sent, {} in the record, {} lost, {} duplicated; restarts {}; peak RSS MiB {}",
            m.wall_s,
            m.exit_code.map_or("signal".to_string(), |c| c.to_string()),
            m.sent,
            m.in_record,
            m.lost,
            m.duplicates,
            m.restarts,
            m.rss_peak_kib
                .iter()
                .map(|(k, v)| format!(
                    "{}={:.0}",
                    k.trim_start_matches("fortune-"),
                    *v as f64 / 1024.0
                ))
                .collect::<Vec<_>>()
                .join(" "),
        );
        if m.exit_code != Some(0) {
            eprintln!(
                "bench soak: mission {i} failed; its stderr is {}",
                err.display()
            );
        }
        missions.push(m);
    }
    let wall_s = t0.elapsed().as_secs_f64();
    let mut windows = windows(&latencies, a.kill_every_min, wall_s);
    // The tail after the last mission's last decision holds none.
    while windows.last().is_some_and(|w| w.n == 0) {
        windows.pop();
    }
    let rss = rss_trends(&missions);
    let totals = SoakTotals {
        missions: missions.len(),
        failed_missions: missions.iter().filter(|m| m.exit_code != Some(0)).count(),
        sent: missions.iter().map(|m| m.sent).sum(),
        lost: missions.iter().map(|m| m.lost).sum(),
        duplicates: missions.iter().map(|m| m.duplicates).sum(),
        kills: kills.len(),
        lost_goal_met: missions.iter().all(|m| m.lost == 0),
        duplicates_goal_met: missions.iter().all(|m| m.duplicates == 0),
        rss_flat_goal_met: rss.iter().all(|r| r.flat),
    };
    let fig = figure(&a, &samples, &kills, &windows);
    let files = fortune_lab::figures::soak(&a.out_dir, "soak", &fig)?;
    eprintln!(
        "\nbench soak: {} missions in {:.1} min, {} kills; {} alerts sent, {} lost, {} duplicated; RSS flat: {}",
        totals.missions,
        wall_s / 60.0,
        totals.kills,
        totals.sent,
        totals.lost,
        totals.duplicates,
        totals.rss_flat_goal_met
    );
    for w in &windows {
        eprintln!(
            "  {:>5.1}–{:<5.1} min: {:>6} decisions, p50 {} µs, p99 {} µs, max {} µs",
            w.from_min,
            w.to_min,
            w.n,
            fmt(w.p50_us),
            fmt(w.p99_us),
            fmt(w.max_us)
        );
    }
    for r in &rss {
        eprintln!(
            "  {:<17} peak RSS per mission {:.1}–{:.1} MiB, slope {:+.1} KiB/mission, max/median {:.3}",
            r.process,
            *r.peak_kib_per_mission.iter().min().unwrap_or(&0) as f64 / 1024.0,
            *r.peak_kib_per_mission.iter().max().unwrap_or(&0) as f64 / 1024.0,
            r.slope_kib_per_mission,
            r.max_over_median
        );
    }
    eprintln!("  figure: {}", files[0].display());
    let ok = totals.lost_goal_met && totals.duplicates_goal_met && totals.failed_missions == 0;
    if a.json {
        let report = SoakReport {
            machine: crate::bench::machine(),
            load_at_start,
            preset: a.preset.name(),
            uavs: sc.uavs.len(),
            rate_per_s: a.rate,
            minutes: a.minutes,
            kill_every_min: a.kill_every_min,
            wall_s,
            missions,
            kills,
            windows,
            rss,
            totals,
        };
        println!("{}", serde_json::to_string(&report)?);
    }
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

fn fmt(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.0}"))
}

/// What became of a mission's alerts.
#[derive(Debug, Default, PartialEq)]
struct Account {
    sent: u64,
    in_record: u64,
    lost: u64,
    duplicates: u64,
}

/// Sent ids from the injectors' log against the record's decisions; the
/// latencies the injectors heard go to `latencies` on the soak's clock.
fn account(log: &Path, rec: &Path, t0_ns: u64, latencies: &mut Vec<(f64, f64)>) -> Result<Account> {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let mut sent = std::collections::BTreeSet::new();
    for line in text.lines() {
        // A torn last line (a kill in the middle of a write) is skipped.
        let Ok(v) = serde_json::from_str::<Value>(line) else {
            continue;
        };
        if let Some(id) = v["sent"].as_u64() {
            sent.insert(id);
        } else if let (Some(t), Some(l)) = (v["t_ns"].as_u64(), v["latency_us"].as_f64()) {
            latencies.push((t.saturating_sub(t0_ns) as f64 / 1e9, l));
        }
    }
    let record: Value = std::fs::read_to_string(rec)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null);
    let mut decided: HashMap<u64, u64> = HashMap::new();
    for d in record["alerts"].as_array().into_iter().flatten() {
        if let Some(id) = d["alert"].as_u64() {
            *decided.entry(id).or_default() += 1;
        }
    }
    Ok(tally(&sent, &decided))
}

fn tally(sent: &std::collections::BTreeSet<u64>, decided: &HashMap<u64, u64>) -> Account {
    let in_record = sent.iter().filter(|id| decided.contains_key(id)).count() as u64;
    Account {
        sent: sent.len() as u64,
        in_record,
        lost: sent.len() as u64 - in_record,
        duplicates: decided.values().map(|&n| n.saturating_sub(1)).sum(),
    }
}

/// Percentiles of the decisions heard in each window of `every_min`.
fn windows(lat: &[(f64, f64)], every_min: f64, wall_s: f64) -> Vec<SoakWindow> {
    let w_s = every_min * 60.0;
    let n = (wall_s / w_s).ceil().max(1.0) as usize;
    (0..n)
        .map(|k| {
            let (a, b) = (k as f64 * w_s, ((k + 1) as f64 * w_s).min(wall_s));
            let mut v: Vec<f64> = lat
                .iter()
                .filter(|(t, _)| *t >= a && *t < b)
                .map(|p| p.1)
                .collect();
            v.sort_by(f64::total_cmp);
            let q = |p| fortune_model::stats::nearest_rank(&v, p);
            SoakWindow {
                from_min: a / 60.0,
                to_min: b / 60.0,
                n: v.len(),
                p50_us: q(50.0),
                p99_us: q(99.0),
                max_us: q(100.0),
            }
        })
        .collect()
}

fn rss_trends(missions: &[SoakMission]) -> Vec<SoakRss> {
    let mut names: Vec<&String> = missions
        .iter()
        .flat_map(|m| m.rss_peak_kib.keys())
        .collect();
    names.sort();
    names.dedup();
    names
        .into_iter()
        .map(|name| {
            let peaks: Vec<u64> = missions
                .iter()
                .filter_map(|m| m.rss_peak_kib.get(name).copied())
                .collect();
            let slope = slope(&peaks);
            let mut sorted = peaks.clone();
            sorted.sort_unstable();
            let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0).max(1) as f64;
            let max_over_median = *sorted.last().unwrap_or(&0) as f64 / median;
            SoakRss {
                process: name.clone(),
                peak_kib_per_mission: peaks,
                slope_kib_per_mission: slope,
                max_over_median,
                flat: max_over_median <= 1.10,
            }
        })
        .collect()
}

/// Least-squares slope of `y` against its index.
fn slope(y: &[u64]) -> f64 {
    let n = y.len() as f64;
    if y.len() < 2 {
        return 0.0;
    }
    let mx = (n - 1.0) / 2.0;
    let my = y.iter().map(|&v| v as f64).sum::<f64>() / n;
    let (num, den) = y.iter().enumerate().fold((0.0, 0.0), |(a, b), (i, &v)| {
        let dx = i as f64 - mx;
        (a + dx * (v as f64 - my), b + dx * dx)
    });
    num / den
}

fn figure(
    a: &SoakArgs,
    samples: &[Sample],
    kills: &[SoakKill],
    windows: &[SoakWindow],
) -> fortune_lab::figures::SoakFigure {
    let mut rss: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
    for s in samples {
        rss.entry(s.name)
            .or_default()
            .push((s.t_s / 60.0, s.rss_kib as f64 / 1024.0));
    }
    fortune_lab::figures::SoakFigure {
        title: format!(
            "soak: {} at {} alerts/s, kill -9 every {} min",
            a.preset.name(),
            a.rate,
            a.kill_every_min
        ),
        rss: rss.into_iter().map(|(k, v)| (k.to_string(), v)).collect(),
        kills: kills
            .iter()
            .map(|k| (k.at_s / 60.0, k.victim.clone()))
            .collect(),
        p99: windows
            .iter()
            .filter_map(|w| w.p99_us.map(|p| (w.from_min, w.to_min, p / 1e3)))
            .collect(),
    }
}

/// The processes whose parent is `ppid`, named by their executable.
fn children(ppid: u32) -> Vec<(i32, &'static str)> {
    let Ok(rd) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    rd.filter_map(|e| {
        let pid: i32 = e.ok()?.file_name().to_str()?.parse().ok()?;
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        // The name in parentheses may hold spaces: fields follow its ')'.
        let rest = &stat[stat.rfind(')')? + 2..];
        let parent: u32 = rest.split(' ').nth(1)?.parse().ok()?;
        if parent != ppid {
            return None;
        }
        let exe = std::fs::read_link(format!("/proc/{pid}/exe")).ok()?;
        let base = exe.file_name()?.to_str()?;
        let name = VICTIMS.iter().find(|v| **v == base)?;
        Some((pid, *name))
    })
    .collect()
}

/// VmRSS in KiB and the number of open descriptors.
fn rss_and_fds(pid: i32) -> Option<(u64, u64)> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64;
    Some((rss, fds))
}

fn shm_entries() -> usize {
    std::fs::read_dir("/dev/shm")
        .map(|d| d.count())
        .unwrap_or(0)
}

fn load_average() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().next()?.parse().ok())
        .unwrap_or(f64::NAN)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_alert_missing_from_the_record_is_lost_and_a_second_entry_a_duplicate() {
        let sent = [1u64, 2, 3, 4].into_iter().collect();
        let decided: HashMap<u64, u64> = [(1, 1), (2, 2), (4, 1), (9, 1)].into_iter().collect();
        assert_eq!(
            tally(&sent, &decided),
            Account {
                sent: 4,
                in_record: 3,
                lost: 1,
                duplicates: 1
            }
        );
    }

    #[test]
    fn the_injectors_log_is_read_across_restarts_and_a_torn_tail_is_skipped() {
        let dir = std::env::temp_dir().join(format!("fortune-soak-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = dir.join("a.jsonl");
        let rec = dir.join("r.json");
        std::fs::write(
            &log,
            "{\"sent\":1,\"t_ns\":1000000000}\n{\"decided\":1,\"t_ns\":3000000000,\"latency_us\":250.0,\"accepted\":true}\n\
             {\"sent\":2,\"t_ns\":2000000000}\n{\"sent\":1000000,\"t_ns\":4000000000}\n{\"sent\":10",
        )
        .unwrap();
        std::fs::write(&rec, r#"{"alerts":[{"alert":1},{"alert":2}]}"#).unwrap();
        let mut lat = Vec::new();
        let acc = account(&log, &rec, 1_000_000_000, &mut lat).unwrap();
        assert_eq!(
            acc,
            Account {
                sent: 3,
                in_record: 2,
                lost: 1,
                duplicates: 0
            }
        );
        assert_eq!(lat, vec![(2.0, 250.0)]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn windows_split_the_latencies_by_time() {
        let lat = [(10.0, 100.0), (70.0, 300.0), (130.0, 900.0), (100.0, 200.0)];
        let w = windows(&lat, 1.0, 150.0);
        assert_eq!(w.len(), 3);
        assert_eq!((w[0].n, w[0].p99_us), (1, Some(100.0)));
        assert_eq!((w[1].n, w[1].p99_us), (2, Some(300.0)));
        assert_eq!((w[2].n, w[2].max_us), (1, Some(900.0)));
        assert!((w[2].to_min - 2.5).abs() < 1e-12);
    }

    #[test]
    fn a_growing_peak_is_not_flat() {
        assert!((slope(&[100, 110, 120, 130]) - 10.0).abs() < 1e-9);
        assert_eq!(slope(&[5]), 0.0);
    }
}
