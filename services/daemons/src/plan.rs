//! fortune-plan: scenario + Type-II windows → offline plan (Module B).
//!
//! Plans when the first windows arrive, publishes the routes and then the
//! segments of revision 1, and plans again (revision + 1) on new windows or
//! a `REPLAN` request. Both topics keep the latest revision in their
//! history for late joiners.

use crate::common::{Heartbeat, Loaded, bad};
use crate::routes::{method_code, routes_to_msgs};
use crate::wire::{msgs_to_windows, plan_to_msgs};
use anyhow::{Context, Result};
use fortune_interfaces::{PlanHeader, Ports, RoutesHeader, Transport, Wake, command, role, state};
use fortune_plan::opt::Stopping;
use fortune_plan::route::Route;
use fortune_plan::{Method, Problem};
use std::time::Duration;

#[derive(Clone, Debug)]
pub struct PlanConfig {
    pub method: Method,
    pub seed: u64,
    pub stop: Stopping,
    pub threads: Option<usize>,
}

/// The stopping rule of `fortune plan` / `fortune mission` for a budget.
pub fn stopping(budget: Option<u64>) -> Result<Stopping> {
    Stopping::with_limits(budget, None).map_err(bad)
}

pub fn serve<S: Transport>(
    node: &fortune_interfaces::iceoryx2::prelude::Node<S>,
    loaded: &Loaded,
    cfg: &PlanConfig,
) -> Result<()> {
    let sc = &loaded.scenario;
    let ports = Ports::new(node, role::PLAN);
    let mut hb = Heartbeat::new(&ports)?;
    hb.tick()?;
    let windows_in = ports.windows_in()?;
    let control = ports.control_in()?;
    let mut routes_out = ports.routes_out()?;
    let mut plan_out = ports.plan_out()?;
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = cfg.threads {
        pool = pool.num_threads(t);
    }
    let pool = pool.build().context("starting the planner threads")?;
    let ws = fortune_interfaces::waitset::<S>()?;
    let _g1 = S::attach(&ws, windows_in.listener())?;
    let _g2 = S::attach(&ws, control.listener())?;

    let mut windows = None;
    let mut windows_revision = 0;
    let mut revision = 0u64;
    let mut replan = false;
    loop {
        windows_in.clear_events();
        while let Some(s) = windows_in.receive()? {
            let h = s.user_header();
            if !h.header.schema_ok() {
                tracing::error!(
                    schema = h.header.schema,
                    "windows with another schema version ignored"
                );
                continue;
            }
            if h.scenario_hash != loaded.hash {
                tracing::error!("windows made for another scenario file ignored");
                continue;
            }
            if h.revision != windows_revision {
                windows_revision = h.revision;
                windows = Some(msgs_to_windows(sc, s.payload()));
                replan = true;
                tracing::info!(revision = h.revision, "windows received");
            }
        }
        control.clear_events();
        let mut stop = false;
        while let Some(c) = control.receive()? {
            if c.header.schema_ok() && c.command == command::REPLAN {
                tracing::info!("re-plan requested");
                replan = true;
            }
            stop |= c.header.schema_ok() && c.command == command::SHUTDOWN;
        }
        if stop {
            break;
        }
        if replan && let Some(w) = &windows {
            replan = false;
            hb.set(state::STARTING)?;
            let pb = Problem::new(sc, fortune_plan::planning_tasks(sc, cfg.method, Some(w)))
                .map_err(|e| bad(format!("cannot plan this scenario: {e}")))?;
            tracing::info!(method = %cfg.method, tasks = pb.tasks.len(), "planning");
            let out = pool
                .install(|| fortune_plan::run(&pb, cfg.method, cfg.seed, &cfg.stop, &mut |_| {}));
            revision += 1;
            let steps = routes_to_msgs(&Route::from_decoded(&pb, &out.decoded));
            routes_out.send_slice(
                RoutesHeader {
                    revision,
                    n_steps: steps.len() as u32,
                    n_uavs: sc.uavs.len() as u32,
                    scenario_hash: loaded.hash,
                    ..Default::default()
                },
                &steps,
            )?;
            let segs = plan_to_msgs(&out.plan);
            plan_out.send_slice(
                PlanHeader {
                    revision,
                    windows_revision,
                    seed: cfg.seed,
                    method: method_code(cfg.method),
                    n_uavs: sc.uavs.len() as u32,
                    n_tasks: pb.tasks.len() as u32,
                    n_segments: segs.len() as u32,
                    fitness: out.fitness,
                    decoder_calls: out.decoder_calls,
                    generations: out.generations,
                    runtime_ns: out.runtime.as_nanos() as u64,
                    scenario_hash: loaded.hash,
                    ..Default::default()
                },
                &segs,
            )?;
            tracing::info!(
                revision,
                fitness = out.fitness,
                decoder_calls = out.decoder_calls,
                runtime_s = out.runtime.as_secs_f64(),
                segments = segs.len(),
                "plan published"
            );
            hb.plan_revision = revision;
            hb.set(state::READY)?;
        }
        match fortune_interfaces::wait(&ws, Duration::from_millis(200))? {
            Wake::Terminate => break,
            Wake::Activity | Wake::Timeout => {}
        }
        routes_out.update_connections();
        plan_out.update_connections();
        hb.tick()?;
    }
    hb.set(state::STOPPING)?;
    tracing::info!("stopped");
    Ok(())
}
