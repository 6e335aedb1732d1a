//! The four services in one process on `local` iceoryx2 services, one
//! thread each, with this test as the lock-step injector: the same logic
//! as across processes, and the same record as the in-process mission.

use crate::adjust::AdjustConfig;
use crate::common::Loaded;
use crate::fleet::{Clock, FleetConfig};
use crate::plan::PlanConfig;
use crate::wire::alert_to_msg;
use fortune_interfaces::iceoryx2::prelude::local;
use fortune_interfaces::{
    ClockMsg, ControlMsg, Deployment, Ports, Transport, clock, command, phase, role, state,
};
use fortune_model::presets::{Preset, generate};
use std::time::{Duration, Instant};

fn loaded() -> Loaded {
    let sc = generate(Preset::S1, 4, None).unwrap();
    let text = sc.to_json();
    Loaded {
        hash: crate::wire::fnv1a(text.as_bytes()),
        scenario: sc,
    }
}

type ServiceFn = Box<dyn FnOnce(&Deployment) -> anyhow::Result<()> + Send>;

#[test]
fn services_on_local_transport_reproduce_the_in_process_mission() {
    let dep = Deployment::new(&format!("unit-svc-{}", std::process::id())).unwrap();
    let method = fortune_plan::Method::Disg;
    let online = fortune_adjust::OnlineMethod::Greedy;
    let l = loaded();
    let sc = l.scenario.clone();

    let spawn = |name: &'static str, f: ServiceFn| {
        let d = dep.clone();
        std::thread::Builder::new()
            .name(name.into())
            .spawn(move || f(&d))
            .unwrap()
    };
    let forecast = spawn(
        "forecast",
        Box::new(|d| {
            let node = d.node::<local::Service>("forecast")?;
            let cfg = crate::forecast::ForecastConfig {
                forecast: fortune_forecast::ForecasterKind::Oracle,
                models: None,
                samples: 0,
                seed: 4,
                replan_every: 0,
            };
            crate::forecast::serve(&node, &loaded(), &cfg)
        }),
    );
    let plan = spawn(
        "plan",
        Box::new(move |d| {
            let node = d.node::<local::Service>("plan")?;
            let cfg = PlanConfig {
                method,
                seed: 4,
                stop: Default::default(),
                threads: Some(1),
                replan_every: 0,
                replan_stop: Default::default(),
                replan_lag: 0,
                online,
                adjuster: Default::default(),
                journal: None,
            };
            crate::plan::serve(&node, &loaded(), &cfg)
        }),
    );
    let adjust = spawn(
        "adjust",
        Box::new(move |d| {
            let node = d.node::<local::Service>("adjust")?;
            let cfg = AdjustConfig {
                online,
                seed: 4,
                realtime: false,
                spin: Duration::ZERO,
                journal: None,
                adjuster: Default::default(),
                backlog: fortune_adjust::Backlog::Prefetch,
            };
            crate::adjust::serve(&node, &loaded(), &cfg)
        }),
    );
    let d = dep.clone();
    let fleet = std::thread::spawn(move || {
        let node = d.node::<local::Service>("fleet").unwrap();
        let cfg = FleetConfig {
            clock: Clock::Lockstep,
            online,
            record: None,
            boundary_timeout: Duration::from_secs(2),
            take_off_wait: Duration::from_secs(5),
            linger: Duration::ZERO,
            min_slot: Duration::ZERO,
            journal: None,
            resume: false,
        };
        crate::fleet::serve(&node, &loaded(), &cfg).unwrap()
    });

    // This thread: the lock-step injector.
    let node = dep.node::<local::Service>("inject").unwrap();
    let ports = Ports::new(&node, role::INJECT);
    let mut alerts_out = ports.alerts_out().unwrap();
    let mut clock_out = ports.clock_out().unwrap();
    let fleet_in = ports.fleet_in().unwrap();
    // Drive the clock only once the adjuster and the fleet are up, as
    // fortune-inject waits for its peers: a close sent before the
    // adjuster's subscriber exists is never delivered to it.
    let heartbeats = ports.heartbeat_in().unwrap();
    let t = Instant::now();
    let mut ready = std::collections::HashSet::new();
    while !(ready.contains(&role::ADJUST) && ready.contains(&role::FLEET)) {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "services not ready: {ready:?}"
        );
        match heartbeats.receive().unwrap() {
            Some(h) if h.state == state::READY => {
                ready.insert(h.header.sender);
            }
            Some(_) => {}
            None => std::thread::sleep(Duration::from_millis(1)),
        }
    }
    let mut next = sc.params.t0;
    loop {
        assert!(
            t.elapsed() < Duration::from_secs(120),
            "mission stuck at boundary {next}"
        );
        let Some(s) = fleet_in.receive().unwrap() else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        let h = *s.user_header();
        if h.phase == phase::DONE {
            break;
        }
        if h.phase == phase::BOUNDARY && h.slot == next {
            let due: Vec<_> = sc
                .alerts
                .iter()
                .filter(|a| a.due_slot(sc.params.t0) == next)
                .collect();
            for a in &due {
                alerts_out.send(alert_to_msg(a)).unwrap();
            }
            clock_out
                .send(ClockMsg {
                    kind: clock::CLOSE,
                    slot: next,
                    alerts: due.len() as u32,
                    ..Default::default()
                })
                .unwrap();
            next += 1;
        }
    }
    let record = fleet.join().unwrap().expect("a finished mission");
    let mut control = ports.control_out().unwrap();
    control
        .send(ControlMsg {
            command: command::SHUTDOWN,
            ..Default::default()
        })
        .unwrap();
    for h in [forecast, plan, adjust] {
        h.join().unwrap().unwrap();
    }

    let cfg = fortune_fleet::mission::MissionConfig {
        offline: method,
        online,
        seed: 4,
        stop: Default::default(),
        adjuster: Default::default(),
    };
    let reference =
        fortune_fleet::mission::run_mission(&sc, sc.offline_tasks(), &cfg, &mut |_| {}).unwrap();
    assert!(record.metrics.alerts > 0);
    assert_eq!(record.without_timings(), reference.without_timings());
    let _ = <local::Service as Transport>::attach;
}
