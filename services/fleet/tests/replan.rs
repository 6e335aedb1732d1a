//! Re-planning a mission in flight (SPEC §7, closed loop): a re-plan never
//! rewrites the past, keeps every accepted Type-III commitment, and the
//! realised trajectories pass the validator; an adoption at the wrong
//! boundary or one that changes flown segments is refused with nothing
//! changed.

use fortune_adjust::{AdjusterConfig, OnlineMethod};
use fortune_fleet::machine::Mission;
use fortune_fleet::mission::{
    MissionConfig, MissionError, Replanner, run_closed_loop, run_mission_from,
};
use fortune_fleet::{PlanRevision, Replanned};
use fortune_model::plan::Segment;
use fortune_model::presets::{Preset, generate};
use fortune_model::{AlertId, PoiKind, Scenario};
use fortune_plan::opt::Stopping;
use fortune_plan::route::TaskRef;
use fortune_plan::{Method, Problem};
use std::collections::BTreeSet;

/// An adoption to check: its boundary, the segments and the commitments
/// before it.
type Adopted = (u32, Vec<Vec<Segment>>, BTreeSet<(usize, AlertId)>);

/// Re-plans every `every` slots on windows shifted by `shift` slots from the
/// true ones (so the plan really changes), checking each adoption against
/// the mission it is adopted into.
struct Checked<'a> {
    base: &'a Problem,
    method: Method,
    every: u32,
    shift: i64,
    adopted: usize,
    changed: usize,
    last: Option<Adopted>,
}

fn shifted(sc: &Scenario, shift: i64) -> Vec<fortune_model::Task> {
    let windows: Vec<_> = sc
        .pois
        .iter()
        .filter(|p| p.kind == PoiKind::TypeII)
        .map(|p| {
            let ws = p
                .windows
                .iter()
                .map(|&[s, e]| {
                    let mv = |x: u32| (x as i64 + shift).max(0) as u32;
                    [mv(s), mv(e)]
                })
                .collect();
            (p.id, ws)
        })
        .collect();
    sc.tasks_with_windows(&windows)
}

fn commitments(m: &Mission<'_>) -> BTreeSet<(usize, AlertId)> {
    m.routes()
        .iter()
        .flat_map(|r| {
            r.visits.iter().filter_map(move |v| match v.task {
                TaskRef::Alert(a) => Some((r.uav, a)),
                TaskRef::Offline(_) => None,
            })
        })
        .collect()
}

impl Replanner for Checked<'_> {
    fn replan(&mut self, m: &Mission<'_>) -> Result<Option<Replanned>, MissionError> {
        self.check_previous(m);
        let b = m.slot();
        if b == 0 || !b.is_multiple_of(self.every) {
            return Ok(None);
        }
        let sc = &self.base.scenario;
        let stop = Stopping::with_limits(Some(200), None).unwrap();
        let (r, _) = m.replan(
            self.base,
            shifted(sc, self.shift),
            None,
            self.method,
            b as u64,
            &stop,
        )?;
        self.adopted += 1;
        self.changed += r.summary.changed.len();
        let snapshot = m.snapshot();
        self.last = Some((b, snapshot.segments, commitments(m)));
        Ok(Some(r))
    }
}

impl Checked<'_> {
    /// After an adoption: every segment that ended by the boundary is
    /// unchanged, and every accepted visit is still in the routes.
    fn check_previous(&mut self, m: &Mission<'_>) {
        let Some((b, before, committed)) = self.last.take() else {
            return;
        };
        let t = b as f64 * self.base.scenario.params.dt_s;
        let now = m.snapshot().segments;
        for (u, (old, new)) in before.iter().zip(&now).enumerate() {
            let flown: Vec<&Segment> = old.iter().filter(|s| s.t1 <= t + 1e-9).collect();
            assert_eq!(
                flown,
                new.iter().take(flown.len()).collect::<Vec<_>>(),
                "UAV {u}: re-plan at {b} rewrote the past"
            );
        }
        let after = commitments(m);
        assert!(
            committed.is_subset(&after),
            "re-plan at {b} dropped commitments {:?}",
            committed.difference(&after).collect::<Vec<_>>()
        );
    }
}

fn config(seed: u64, offline: Method) -> MissionConfig {
    MissionConfig {
        offline,
        online: OnlineMethod::Greedy,
        seed,
        stop: Stopping::with_limits(Some(400), None).unwrap(),
        adjuster: AdjusterConfig::default(),
    }
}

#[test]
fn replanned_missions_keep_the_past_and_commitments_and_stay_valid() {
    // The GA and the `fortune` planner (whose plans use hinted UAV
    // choices and whose re-plans start from the current routes' order).
    for (preset, seed, shift, method) in [
        (Preset::S1, 1, 6, Method::Ga),
        (Preset::City, 2, -8, Method::Ga),
        (Preset::S1, 3, 0, Method::Ga),
        (Preset::City, 4, 7, Method::Fortune),
    ] {
        let sc = generate(preset, seed, None).unwrap();
        let base = Problem::for_replanning(&sc, shifted(&sc, -shift)).unwrap();
        let cfg = config(seed, method);
        let off = fortune_plan::run(&base, cfg.offline, seed, &cfg.stop, &mut |_| {});
        let mut rp = Checked {
            base: &base,
            method,
            every: 5,
            shift,
            adopted: 0,
            changed: 0,
            last: None,
        };
        let rec = run_closed_loop(&sc, &base, &off, &cfg, &mut rp).unwrap();
        assert_eq!(rec.metrics.violations, 0, "{preset} {seed}");
        assert!(rp.adopted > 20, "{preset}: {} re-plans", rp.adopted);
        assert_eq!(rec.replans.len(), rp.adopted);
        assert!(rp.changed > 0, "{preset}: no re-plan changed anything");
        assert!(
            rec.metrics.accepted > 0,
            "{preset} {seed}: no alert accepted"
        );
        let open = run_mission_from(&sc, &base, &off, &cfg).unwrap();
        assert_eq!(open.replans.len(), 0);
    }
}

#[test]
fn an_adoption_that_rewrites_the_past_or_misses_its_boundary_is_refused() {
    let sc = generate(Preset::S1, 4, None).unwrap();
    let base = Problem::for_replanning(&sc, sc.offline_tasks()).unwrap();
    let cfg = config(4, Method::Ga);
    let off = fortune_plan::run(&base, cfg.offline, 4, &cfg.stop, &mut |_| {});
    let rev = PlanRevision::from_outcome(&base, &off, 1);
    let labels = fortune_fleet::mission::RecordLabels {
        offline: "ga".into(),
        online: "greedy".into(),
        seed: 4,
    };
    let mut m = Mission::with_decider(
        &sc,
        &base,
        rev,
        labels,
        OnlineMethod::Greedy,
        AdjusterConfig::default(),
        4,
    );
    for _ in 0..70 {
        m.advance();
    }
    let stop = Stopping::with_limits(Some(100), None).unwrap();
    let (good, _) = m
        .replan(&base, shifted(&sc, 5), None, Method::Ga, 1, &stop)
        .unwrap();
    let before = m.snapshot();
    // A flown segment changed.
    let mut bad = good.clone();
    let u = (bad.segments.iter())
        .position(|s| s.first().is_some_and(|x| x.t1 < 60.0 * sc.params.dt_s))
        .expect("some UAV has flown by slot 70");
    bad.segments[u][0].to[0] += 10.0;
    assert!(matches!(m.adopt(&bad), Err(MissionError::Replan(_))));
    assert_eq!(m.snapshot(), before);
    // Made for another boundary.
    m.advance();
    assert!(matches!(
        m.adopt(&good),
        Err(MissionError::ReplanBoundary { .. })
    ));
    assert_eq!(m.snapshot().segments, before.segments);
    // Made for this boundary, it is adopted once; a second time is a stale
    // revision.
    let (now, _) = m
        .replan(&base, shifted(&sc, 5), None, Method::Ga, 1, &stop)
        .unwrap();
    m.adopt(&now).unwrap();
    assert_eq!(m.revision(), 2);
    assert!(matches!(
        m.adopt(&now),
        Err(MissionError::ReplanRevision { .. })
    ));
}
