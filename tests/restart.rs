//! No mission lost (issue 15): every process of a paced lock-step `fortune
//! up` — forecaster, planner, adjuster, fleet and injector — is killed
//! with SIGKILL at seeded random boundaries, several times per mission;
//! the supervisor restarts it, the fleet resumes from its journal, and the
//! mission record equals the in-process `fortune mission` of the same
//! inputs, every alert has exactly one decision, and nothing is left in
//! /dev/shm.
//!
//! Open loop (`--replan-every 0`); the restarts of a closed-loop mission
//! are tests/services.rs's `*_resumes_a_closed_loop_mission`.

mod common;

use common::*;
use rand::seq::{IndexedRandom, SliceRandom};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::collections::{BTreeMap, HashSet};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

const VICTIMS: [&str; 5] = [
    "fortune-forecast",
    "fortune-plan",
    "fortune-adjust",
    "fortune-fleet",
    "fortune-inject",
];
/// Missions, and kills of each process per mission: 10 kills of each
/// process in all, within CI's time (the figure; a longer run is
/// the soak benchmark's).
const MISSIONS: u64 = 5;
const KILLS_PER_MISSION: usize = 2;
/// Slot pacing: long enough that a kill lands inside a boundary, short
/// enough for CI (s1 has 200 slots).
const PACE_MS: &str = "30";

/// Boundaries the fleet has reached: the journal's synced advances.
fn boundaries(journal: &Path) -> usize {
    std::fs::read_to_string(journal)
        .map(|j| j.matches("{\"advance\":").count())
        .unwrap_or(0)
}

/// Whether the adjuster has decided boundary `b` (its journal's close).
fn closed(journal: &Path, b: usize) -> bool {
    std::fs::read_to_string(journal)
        .is_ok_and(|j| j.contains(&format!("{{\"close\":{{\"slot\":{b}}}}}")))
}

/// `n` boundaries in `[lo, hi)`, one at random in each of `n` equal
/// stretches, so that consecutive kills are at least a few boundaries
/// apart (each victim has re-attached before the next is killed).
fn spread(rng: &mut ChaCha8Rng, n: usize, lo: usize, hi: usize) -> Vec<usize> {
    let len = (hi - lo) / n;
    (0..n)
        .map(|k| lo + k * len + rng.random_range(0..len * 2 / 3))
        .collect()
}

fn in_process(tmp: &Tmp, sc: &str, seed: &str) -> Value {
    let rec = tmp.path(&format!("inproc-{seed}.json"));
    run_ok(
        fortune(&[
            "mission",
            "--scenario",
            sc,
            "--offline",
            "es2a",
            "--online",
            "greedy",
            "--seed",
            seed,
            "--forecast",
            "oracle",
            "--replan-every",
            "0",
            "-o",
            rec.to_str().unwrap(),
        ]),
        Duration::from_secs(120),
        "fortune mission",
    );
    record_without_timings(&rec)
}

#[test]
fn every_process_killed_at_random_boundaries_loses_no_mission() {
    require_bins();
    let tmp = Tmp::new("restart");
    let sc = s1(&tmp);
    let sc = sc.to_str().unwrap();
    let scenario: Value = serde_json::from_str(&std::fs::read_to_string(sc).unwrap()).unwrap();
    let n_alerts = scenario["alerts"].as_array().unwrap().len();
    let slots = scenario["params"]["slots"].as_u64().unwrap() as usize;
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let mut kills: BTreeMap<&str, usize> = BTreeMap::new();
    // Fleet kills after the adjuster had decided a boundary with an
    // accepted alert: the restarted fleet must get that boundary's
    // decisions and paths again.
    let mut hard = 0;
    for mission in 0..MISSIONS {
        let seed = (mission + 1).to_string();
        let want = in_process(&tmp, sc, &seed);
        let accepted_at: Vec<usize> = (want["alerts"].as_array().unwrap().iter())
            .filter(|a| a["decision"] == "accepted")
            .map(|a| a["slot"].as_u64().unwrap() as usize)
            .collect();
        let mut victims: Vec<&str> = (VICTIMS.iter())
            .flat_map(|v| [*v; KILLS_PER_MISSION])
            .collect();
        victims.shuffle(&mut rng);
        let (lo, hi) = (5, slots - 15);
        let mut at = spread(&mut rng, victims.len(), lo, hi);
        // Each kill in its stretch of the mission; the fleet's at a
        // boundary with an accepted alert where its stretch has one, and
        // late in the boundary (once the adjuster decided it) half the
        // time or when so aimed.
        let len = (hi - lo) / victims.len();
        let mut late = vec![false; victims.len()];
        for (k, v) in victims.iter().enumerate() {
            if *v != "fortune-fleet" {
                continue;
            }
            let stretch = lo + k * len..lo + k * len + len * 2 / 3;
            let aims: Vec<usize> = (accepted_at.iter().copied())
                .filter(|b| stretch.contains(b))
                .collect();
            late[k] = rng.random_bool(0.5);
            if let Some(&b) = aims.choose(&mut rng) {
                at[k] = b;
                late[k] = true;
            }
        }
        let dep = deployment(&format!("restart{mission}"));
        let rec = tmp.path(&format!("up-{seed}.json"));
        let child = fortune(&[
            "up",
            "--scenario",
            sc,
            "--offline",
            "es2a",
            "--online",
            "greedy",
            "--seed",
            &seed,
            "--forecast",
            "oracle",
            "--replan-every",
            "0",
            "--lockstep",
            "--pace-ms",
            PACE_MS,
            "--max-restarts",
            &(KILLS_PER_MISSION + 1).to_string(),
            "--deployment",
            &dep,
            "-o",
            rec.to_str().unwrap(),
            "--json",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
        let up = child.id();
        let state = std::env::temp_dir().join(format!("fortune-up-{dep}"));
        let journal = state.join("fleet.journal");
        let decided = state.join("adjust.journal");
        let t = Instant::now();
        let mut struck = Vec::new();
        for ((&victim, &b), &late) in victims.iter().zip(&at).zip(&late) {
            let pid = loop {
                assert!(
                    t.elapsed() < Duration::from_secs(180),
                    "mission {seed}: boundary {b} never came (killed so far: {struck:?})"
                );
                // Killed processes must be back (restarted) first.
                let back = struck
                    .iter()
                    .all(|&(v, _, old)| child_pid(up, v).is_some_and(|p| p != old));
                if back
                    && boundaries(&journal) >= b
                    && (!late || closed(&decided, b))
                    && let Some(p) = child_pid(up, victim)
                {
                    break p;
                }
                std::thread::sleep(Duration::from_millis(5));
            };
            // SAFETY: signalling a process of this test.
            assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
            if victim == "fortune-fleet" && late && accepted_at.contains(&b) {
                hard += 1;
            }
            struck.retain(|&(v, _, _)| v != victim);
            struck.push((victim, b, pid));
            *kills.entry(victim).or_default() += 1;
        }
        let (code, out, err) = wait_with_watchdog(child, Duration::from_secs(300), "fortune up");
        assert_eq!(code, 0, "mission {seed}: fortune up failed:\n{err}");
        let v: Value = serde_json::from_str(out.trim()).unwrap();
        for victim in VICTIMS {
            assert_eq!(
                v["restarts"][victim], KILLS_PER_MISSION,
                "mission {seed}: restarts of {victim}:\n{err}"
            );
        }
        assert!(
            err.contains("resumed from the journal"),
            "mission {seed}: the fleet did not resume:\n{err}"
        );
        let inject = &v["inject"];
        assert_eq!(inject["missing"], 0, "mission {seed}: {inject}");
        assert_eq!(inject["duplicates"], 0, "mission {seed}: {inject}");
        assert_eq!(inject["sent"], n_alerts, "mission {seed}: {inject}");
        assert_eq!(inject["decided"], n_alerts, "mission {seed}: {inject}");
        let got = record_without_timings(&rec);
        // Exactly one decision per alert.
        let ids: Vec<u64> = (got["alerts"].as_array().unwrap().iter())
            .map(|a| a["alert"].as_u64().unwrap())
            .collect();
        assert_eq!(ids.len(), n_alerts, "mission {seed}");
        assert_eq!(ids.iter().collect::<HashSet<_>>().len(), n_alerts);
        assert_eq!(got["metrics"], want["metrics"], "mission {seed}");
        assert!(
            got == want,
            "mission {seed}: the record after the kills {at:?} of {victims:?} differs from the in-process run"
        );
        let left = shm_leftovers(&dep);
        assert!(
            left.is_empty(),
            "mission {seed}: left in /dev/shm: {left:?}"
        );
        let plan: Vec<String> = (victims.iter().zip(&at).zip(&late))
            .map(|((v, b), l)| format!("{}@{b}{}", &v[8..], if *l { "+" } else { "" }))
            .collect();
        eprintln!(
            "mission {seed}: kills {} in {:.1} s; record = in-process (PrcNR {}, {} alerts, {} accepted)",
            plan.join(" "),
            t.elapsed().as_secs_f64(),
            got["metrics"]["prc_nr"],
            got["metrics"]["alerts"],
            got["metrics"]["accepted"],
        );
    }
    for victim in VICTIMS {
        assert_eq!(kills[victim], MISSIONS as usize * KILLS_PER_MISSION);
    }
    eprintln!("fleet kills after an accepted alert's boundary was decided: {hard}");
    assert!(hard > 0, "no fleet kill tested the re-sent paths");
}
