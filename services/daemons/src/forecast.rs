//! fortune-forecast: observation histories and live counts → Type-II PoI
//! windows (and sampled realisations to plan on).
//!
//! Open loop it publishes one windows revision at start, from the
//! histories alone, as the paper plans. Closed loop (`--replan-every`) it
//! waits for the counts known at take-off (the steps that ended by `t0`),
//! publishes revision 1 from them, and a new revision each time another
//! 5-minute step has been counted at every Type-II PoI. Counts arrive on
//! `fortune/observations`; each is checked (finite, non-negative, a Type-II
//! PoI of this scenario, the PoI's next step) and a refused one is logged
//! with its reason and counted, never fatal. History 1 on the windows
//! topic, so planners that start later still get the latest.

use crate::common::{Heartbeat, Loaded};
use crate::wire::{Windows, sets_to_msgs};
use anyhow::{Context, Result};
use fortune_forecast::ForecasterKind;
use fortune_forecast::live::{ModuleA, slots_per_step, steps_seen};
use fortune_forecast::{Observed, live};
use fortune_interfaces::{Ports, Transport, Wake, WindowsHeader, role, source, state};
use fortune_model::observations::check_observation;
use fortune_model::{PoiId, PoiKind, Scenario};
use fortune_wire::gate::{Gate, Refusal};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

#[derive(Clone, Debug)]
pub struct ForecastConfig {
    pub forecast: ForecasterKind,
    pub models: Option<PathBuf>,
    /// Realisations published with each revision (0: point windows).
    pub samples: usize,
    /// Mission seed (the realisations' stream).
    pub seed: u64,
    /// Closed loop: re-forecast from the live counts (0: once, open loop).
    pub replan_every: u32,
}

/// What one revision carries: the planning windows and the realisations.
pub type Sets = (Windows, Option<Vec<Windows>>);

/// The windows and realisations from the counts in `obs` (`None` for the
/// true windows). `replan_at`: the boundary of a re-forecast (`None` at
/// take-off), which names the sampler's stream.
fn forecast(
    sc: &Scenario,
    module_a: &ModuleA,
    obs: &Observed,
    cfg: &ForecastConfig,
    replan_at: Option<u32>,
) -> Result<Sets> {
    let mut rng = live::samples_rng(cfg.seed, replan_at);
    match module_a
        .forecast(sc, obs, cfg.samples, &mut rng)
        .map_err(|e| crate::common::bad(e.to_string()))?
    {
        Some(f) => Ok((f.planning, f.realisations)),
        None => Ok((
            sc.pois
                .iter()
                .filter(|p| p.kind == PoiKind::TypeII)
                .map(|p| (p.id, p.windows.clone()))
                .collect(),
            None,
        )),
    }
}

/// The counts heard so far, each PoI's in step order.
struct Counts {
    per_poi: BTreeMap<PoiId, Vec<f64>>,
    gate: Gate,
}

impl Counts {
    fn new(sc: &Scenario) -> Self {
        Self {
            per_poi: sc
                .pois
                .iter()
                .filter(|p| p.kind == PoiKind::TypeII)
                .map(|p| (p.id, Vec::new()))
                .collect(),
            gate: Gate::new(fortune_interfaces::topics::OBSERVATIONS.name),
        }
    }

    /// Steps counted at every Type-II PoI.
    fn complete(&self) -> usize {
        self.per_poi.values().map(Vec::len).min().unwrap_or(0)
    }

    /// The first `k` steps of every PoI.
    fn observed(&self, k: usize) -> Observed {
        Observed {
            steps: k,
            counts: self
                .per_poi
                .iter()
                .map(|(id, c)| (*id, c[..k.min(c.len())].to_vec()))
                .collect(),
        }
    }

    fn hear(&mut self, sc: &Scenario, hash: u64, m: &fortune_interfaces::ObservationMsg) {
        let poi = PoiId(m.poi);
        let last = self
            .per_poi
            .get(&poi)
            .and_then(|c| c.len().checked_sub(1))
            .map(|l| l as u32);
        let admitted = self.gate.admit(&m.header, || {
            if m.scenario_hash != 0 && m.scenario_hash != hash {
                return Err(Refusal::Scenario);
            }
            check_observation(sc, poi, m.step, m.count, last)
                .map_err(|e| Refusal::invalid(format!("count: {e}")))
        });
        if admitted && let Some(c) = self.per_poi.get_mut(&poi) {
            c.push(m.count);
        }
    }
}

pub fn serve<S: Transport>(
    node: &fortune_interfaces::iceoryx2::prelude::Node<S>,
    loaded: &Loaded,
    cfg: &ForecastConfig,
) -> Result<()> {
    let sc = &loaded.scenario;
    let ports = Ports::new(node, role::FORECAST);
    let mut hb = Heartbeat::new(&ports)?;
    hb.tick()?;
    let control = ports.control_in()?;
    let mut g_control = Gate::new(control.topic);
    let observations = ports.observations_in()?;
    let sees = cfg.forecast != ForecasterKind::Oracle;
    if sees && !fortune_forecast::choice::has_histories(sc) {
        return Err(crate::common::bad(format!(
            "--forecast {} needs observation histories on every Type-II PoI; this scenario has none",
            cfg.forecast
        )));
    }
    let module_a = ModuleA::load(cfg.forecast, cfg.models.as_deref())
        .map_err(|e| crate::common::bad(e.to_string()))?;
    // The true windows need no counts: the closed loop only re-forecasts.
    let closed = cfg.replan_every > 0 && sees;
    let sps = slots_per_step(sc);
    let take_off = steps_seen(sps, sc.params.t0);
    let mut out = ports.windows_out()?;
    let mut counts = Counts::new(sc);
    let mut revision = 0u64;
    // Steps of the last revision published (None: nothing yet).
    let mut published: Option<usize> = None;
    let publish = |out: &mut fortune_interfaces::Out<
        S,
        [fortune_interfaces::PoiWindowMsg],
        WindowsHeader,
    >,
                   revision: u64,
                   slot: u32,
                   steps: usize,
                   (planning, real): &Sets|
     -> Result<()> {
        let msgs = sets_to_msgs(planning, real.as_deref());
        out.send_slice(
            WindowsHeader {
                revision,
                source: source::code(cfg.forecast.name()).unwrap_or(u32::MAX),
                n_windows: msgs.len() as u32,
                scenario_hash: loaded.hash,
                slot,
                steps: steps as u32,
                sets: real.as_ref().map_or(0, |r| r.len() as u32),
                ..Default::default()
            },
            &msgs,
        )
        .context("publishing windows")?;
        tracing::info!(
            forecaster = cfg.forecast.name(),
            revision,
            slot,
            steps,
            windows = msgs.len(),
            "windows published"
        );
        Ok(())
    };
    if !closed {
        let sets = forecast(sc, &module_a, &Observed::none(), cfg, None)?;
        revision = 1;
        publish(&mut out, revision, sc.params.t0, 0, &sets)?;
        published = Some(0);
        hb.set(state::READY)?;
    }
    let ws = fortune_interfaces::waitset::<S>()?;
    let _g = [
        S::attach(&ws, control.listener())?,
        S::attach(&ws, observations.listener())?,
    ];
    loop {
        observations.clear_events();
        while let Some(m) = observations.receive()? {
            counts.hear(sc, loaded.hash, &m);
        }
        if closed {
            // Take-off from the counts known by t0, then one revision per
            // newly counted step; a step counted at only some PoIs waits.
            let k = counts.complete().min(fortune_model::flows::HORIZON_STEPS);
            let next = match published {
                None if k >= take_off => Some((take_off, sc.params.t0, None)),
                // The sampler's stream is `live::replan_draw`'s.
                Some(p) if k > p => Some((k, k as u32 * sps, Some(k as u32 * sps))),
                _ => None,
            };
            if let Some((steps, slot, replan_at)) = next {
                let sets = forecast(sc, &module_a, &counts.observed(steps), cfg, replan_at)?;
                revision += 1;
                publish(&mut out, revision, slot, steps, &sets)?;
                published = Some(steps);
                hb.set(state::READY)?;
                continue;
            }
        }
        if fortune_wire::gate::control_requests(&control, &mut g_control)?.shutdown {
            break;
        }
        if fortune_interfaces::wait(&ws, Duration::from_millis(200))? == Wake::Terminate {
            break;
        }
        out.update_connections();
        hb.tick()?;
    }
    hb.set(state::STOPPING)?;
    fortune_wire::gate::log_summary();
    tracing::info!(refused = counts.gate.refused(), "stopped");
    Ok(())
}
