//! `fortune vrp`: the bridge to an external vehicle-routing solver (PyVRP,
//! tools/pyvrp). `reduce` cuts a scenario down to what a prize-collecting
//! VRP with time windows can express, `export` writes that VRP, `import`
//! turns the solver's routes back into a FORTUNE plan (refusing any route
//! the model does not allow) and `decode` runs the ES²A decoder on a given
//! task order, to test whether priority search can reach a known optimum.
//!
//! The reduction (tools/pyvrp/README.md): no buildings, no alerts, no
//! observation histories (so the planners plan on the true windows), quality
//! and eco terms off (`delta_r = eco_eps = gamma1 = 0`, so `R_net` is the sum
//! of completed task rewards), one collector per PoI and slot
//! (`s_max = 1`, `theta_max = 0`: no cooperation), identical data rates and
//! sensing capabilities (one service time and one collection altitude per
//! task, whichever UAV serves it) and batteries so large that energy cannot
//! bind.

use crate::{bad, load_scenario, print_json, read_text, write_text};
use anyhow::Result;
use clap::{Args, Subcommand};
use fortune_model::evaluate;
use fortune_model::plan::{Plan, UavPlan};
use fortune_model::presets::Preset;
use fortune_model::validate;
use fortune_model::{PoiId, PoiKind, Scenario, Target, Task, UavId};
use fortune_plan::Problem;
use fortune_plan::decoder::{Decoder, DecoderConfig, Scratch};
use fortune_plan::route::{Place, Route, RouteVisit, TaskRef, build_plan};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub const INSTANCE_SCHEMA: &str = "fortune-pcvrptw";
const INSTANCE_VERSION: u32 = 1;
/// Battery of a reduced scenario's UAVs, J. Checked against the most a
/// UAV can spend over the horizon in `export`.
const REDUCED_BATTERY_J: f64 = 1.0e9;
/// Presets of the same kind share a map, so the PoIs of several seeds can be
/// pooled when one seed has fewer tasks than asked for.
const MAX_POOLED_SEEDS: u64 = 50;

#[derive(Args)]
pub struct VrpArgs {
    #[command(subcommand)]
    action: VrpAction,
}

#[derive(Subcommand)]
enum VrpAction {
    /// Reduce a preset or scenario file to a scenario a PC-VRPTW expresses exactly (see
    /// tools/pyvrp/README.md); the result is a valid FORTUNE scenario.
    Reduce(ReduceArgs),
    /// Write the prize-collecting VRP with time windows of a reduced scenario (JSON).
    Export {
        scenario: PathBuf,
        /// Time ticks per slot (a fine unit keeps the solver's time-warp penalties above the
        /// prizes).
        #[arg(long, default_value_t = 600)]
        ticks_per_slot: u32,
        /// Prize units per reward unit (prizes are integers).
        #[arg(long, default_value_t = 1000)]
        prize_scale: u32,
        #[arg(short, long)]
        out: PathBuf,
    },
    /// Turn a solver's routes into a FORTUNE plan; exit 2 if a route is not feasible in the
    /// model (the message says which UAV and task).
    Import {
        instance: PathBuf,
        /// `{"routes": [{"vehicle": V, "clients": [C, ...]}, ...]}`, indices into the
        /// instance's vehicles and clients, clients in visiting order.
        solution: PathBuf,
        #[arg(long)]
        scenario: PathBuf,
        #[arg(short, long)]
        out: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Decode a task order with the ES²A decoder: the tasks listed first, in that order, then
    /// the rest by index (priority = descending rank).
    Decode {
        #[arg(long)]
        scenario: PathBuf,
        /// `{"tasks": [T, ...]}`, offline task indices.
        #[arg(long)]
        order: PathBuf,
        #[arg(short, long)]
        out: Option<PathBuf>,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args)]
struct ReduceArgs {
    /// Preset to start from (its PoIs and UAVs; more seeds are pooled if it has too few tasks).
    #[arg(long, conflicts_with = "scenario")]
    preset: Option<Preset>,
    /// Scenario file to start from instead of a preset.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Offline tasks to keep.
    #[arg(long)]
    tasks: usize,
    /// UAVs to keep.
    #[arg(long)]
    uavs: usize,
    /// Seed of the preset and of the choice of PoIs and UAVs.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(short, long)]
    out: PathBuf,
}

pub fn run(a: VrpArgs) -> Result<ExitCode> {
    match a.action {
        VrpAction::Reduce(r) => cmd_reduce(r),
        VrpAction::Export {
            scenario,
            ticks_per_slot,
            prize_scale,
            out,
        } => {
            let sc = load_scenario(&scenario)?;
            let inst = export(&sc, ticks_per_slot, prize_scale)
                .map_err(|e| bad(format!("{}: {e}", scenario.display())))?;
            write_text(&out, &to_json(&inst)?, "instance")?;
            eprintln!(
                "wrote {} ({} clients, {} vehicles, {} tasks left out)",
                out.display(),
                inst.clients.len(),
                inst.vehicles.len(),
                inst.unservable.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        VrpAction::Import {
            instance,
            solution,
            scenario,
            out,
            json,
        } => cmd_import(&instance, &solution, &scenario, &out, json),
        VrpAction::Decode {
            scenario,
            order,
            out,
            json,
        } => cmd_decode(&scenario, &order, out.as_deref(), json),
    }
}

fn to_json<T: Serialize>(v: &T) -> Result<String> {
    let mut s = serde_json::to_string(v)?;
    s.push('\n');
    Ok(s)
}

/// SplitMix64: a few lines instead of a new dependency of the binary; the
/// choice of PoIs only has to be seeded and stable.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = (self.next() % (i as u64 + 1)) as usize;
            v.swap(i, j);
        }
    }
}

fn cmd_reduce(a: ReduceArgs) -> Result<ExitCode> {
    if a.tasks == 0 || a.uavs == 0 {
        return Err(bad("--tasks and --uavs must be at least 1"));
    }
    // Sources of PoIs and UAVs: the file, or the preset at seeds seed, seed+1, …
    let mut sources: Vec<Scenario> = Vec::new();
    let (base, name) = match (&a.preset, &a.scenario) {
        (Some(p), None) => {
            let sc = crate::generate(*p, a.seed, None)?;
            let name = format!("vrp-{p}-n{}-m{}-s{}", a.tasks, a.uavs, a.seed);
            (sc, name)
        }
        (None, Some(path)) => {
            let sc = load_scenario(path)?;
            let name = format!("vrp-{}-n{}-m{}-s{}", sc.name, a.tasks, a.uavs, a.seed);
            (sc, name)
        }
        _ => return Err(bad("give exactly one of --preset NAME or --scenario FILE")),
    };
    sources.push(base.clone());
    // The rate every reduced UAV gets (below). Windows too short to collect
    // a PoI's data at that rate are dropped, so that every task kept is one
    // some plan can complete.
    let rate = base.uavs[0].data_rate_mbit;
    let servable = |poi: &fortune_model::Poi| -> Vec<[u32; 2]> {
        let need = (poi.data_mbit / rate).ceil().max(1.0) as u32;
        match poi.kind {
            PoiKind::TypeI => Vec::new(),
            PoiKind::TypeII => poi
                .windows
                .iter()
                .copied()
                .filter(|w| w[1] + 1 >= w[0] + need)
                .collect(),
        }
    };
    let tasks_of = |poi: &fortune_model::Poi| match poi.kind {
        PoiKind::TypeI => 1,
        PoiKind::TypeII => servable(poi).len(),
    };
    let total = |s: &[Scenario]| -> (usize, usize) {
        (
            s.iter().flat_map(|x| &x.pois).map(tasks_of).sum(),
            s.iter().map(|x| x.uavs.len()).sum(),
        )
    };
    if let Some(p) = a.preset {
        let mut k = 1;
        while k < MAX_POOLED_SEEDS && {
            let (t, u) = total(&sources);
            t < a.tasks || u < a.uavs
        } {
            sources.push(crate::generate(p, a.seed.wrapping_add(k), None)?);
            k += 1;
        }
    }
    let mut rng = SplitMix(a.seed ^ 0x5652_505f_5245_4455);
    let mut pois: Vec<fortune_model::Poi> = sources.iter().flat_map(|s| s.pois.clone()).collect();
    rng.shuffle(&mut pois);
    let mut kept = Vec::new();
    let mut n = 0;
    for mut poi in pois {
        if n == a.tasks {
            break;
        }
        if poi.kind == PoiKind::TypeII {
            poi.windows = servable(&poi);
            poi.windows.truncate(a.tasks - n);
            if poi.windows.is_empty() {
                continue;
            }
        }
        n += tasks_of(&poi);
        poi.id = PoiId(kept.len() as u32);
        poi.observations = None;
        kept.push(poi);
    }
    if n < a.tasks {
        return Err(bad(format!(
            "--tasks {}: the source has only {n} offline tasks",
            a.tasks
        )));
    }
    let mut uavs: Vec<fortune_model::Uav> = sources.iter().flat_map(|s| s.uavs.clone()).collect();
    if uavs.len() < a.uavs {
        return Err(bad(format!(
            "--uavs {}: the source has only {} UAVs",
            a.uavs,
            uavs.len()
        )));
    }
    rng.shuffle(&mut uavs);
    uavs.truncate(a.uavs);
    // One data rate and one sensing capability: the VRP has one service time
    // per client whichever vehicle serves it.
    let rho = uavs[0].rho;
    for (i, u) in uavs.iter_mut().enumerate() {
        u.id = UavId(i as u32);
        u.data_rate_mbit = rate;
        u.rho = rho;
        u.battery_j = REDUCED_BATTERY_J;
    }
    let mut params = base.params.clone();
    params.delta_r = 0.0;
    params.eco_eps = 0.0;
    params.gamma1 = 0.0;
    params.s_max = 1;
    params.theta_max = 0.0;
    let sc = Scenario {
        name,
        preset: None,
        seed: Some(a.seed),
        params,
        buildings: Vec::new(),
        pois: kept,
        uavs,
        alerts: Vec::new(),
        ..base
    };
    sc.validate()
        .map_err(|e| anyhow::anyhow!("the reduced scenario is invalid: {e}"))?;
    write_text(&a.out, &sc.to_json(), "scenario")?;
    eprintln!(
        "wrote {} ({} UAVs, {} PoIs, {} offline tasks)",
        a.out.display(),
        sc.uavs.len(),
        sc.pois.len(),
        sc.n_offline_tasks()
    );
    Ok(ExitCode::SUCCESS)
}

/// A prize-collecting VRP with time windows. Times are in ticks
/// (`ticks_per_slot` per slot, slot boundary `b` at `b · ticks_per_slot`).
#[derive(Debug, Serialize, Deserialize)]
pub struct Instance {
    pub schema: String,
    pub version: u32,
    pub scenario: String,
    pub ticks_per_slot: u32,
    pub prize_scale: u32,
    /// Slot boundaries `t0` and `T`, in ticks: take-off and landing deadline.
    pub t0: u64,
    pub horizon: u64,
    /// Locations `0..depots.len()` are depots, the clients follow.
    pub depots: Vec<DepotLoc>,
    pub clients: Vec<Client>,
    pub vehicles: Vec<Vehicle>,
    /// `duration[from][to]`, ticks, over all locations; `unreachable` where
    /// no leg exists.
    pub duration: Vec<Vec<u64>>,
    pub unreachable: u64,
    /// Tasks no UAV can complete inside their window (not clients).
    pub unservable: Vec<usize>,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct DepotLoc {
    /// The problem stop of this depot.
    pub stop: usize,
    pub x: f64,
    pub y: f64,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Client {
    /// Offline task index.
    pub task: usize,
    pub x: f64,
    pub y: f64,
    pub reward: f64,
    pub prize: u64,
    /// Collecting slots, in ticks.
    pub service: u64,
    /// Earliest and latest start of collection, ticks.
    pub tw_early: u64,
    pub tw_late: u64,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct Vehicle {
    pub uav: usize,
    /// Location indices of the start and end depots.
    pub start_depot: usize,
    pub end_depot: usize,
}

/// The fewest slots any speed level flies the leg `from → to` in, and that
/// speed. Waiting is free in the reduction (energy does not bind, eco is
/// off), so the fastest layout dominates the others: any schedule the
/// planner can fly is at least as early with it, which makes the VRP's
/// optimum both feasible and optimal among the planner's plans.
fn fastest(pb: &Problem, from: usize, to: usize) -> Option<(u32, usize)> {
    let li = pb.leg_index(from, to)?;
    (0..pb.n_speeds)
        .filter_map(|j| {
            let s = pb.leg_levels[li * pb.n_speeds + j].slots;
            (s != u32::MAX).then_some((s, j))
        })
        .min()
}

/// Collecting slots `task` needs (the same for every UAV in a reduction).
fn slots_needed(sc: &Scenario, t: &Task) -> u32 {
    (t.data.0 / sc.uavs[0].data_rate_mbit).ceil().max(1.0) as u32
}

/// Why a scenario is not one the VRP expresses exactly.
fn check_reduced(sc: &Scenario, pb: &Problem) -> Result<(), String> {
    let p = &sc.params;
    if p.delta_r != 0.0 || p.eco_eps != 0.0 {
        return Err(format!(
            "params.delta_r = {} and params.eco_eps = {}: the VRP needs both 0 (run `fortune vrp reduce`)",
            p.delta_r, p.eco_eps
        ));
    }
    if pb.max_collectors != 1 {
        return Err(format!(
            "up to {} UAVs may collect at a PoI in one slot: the VRP needs 1 (params.s_max = 1, theta_max = 0)",
            pb.max_collectors
        ));
    }
    if !sc.alerts.is_empty() {
        return Err("the scenario has Type-III alerts: the VRP is offline only".into());
    }
    if sc.pois.iter().any(|q| q.observations.is_some()) {
        return Err(
            "PoIs carry observation histories: the planners would plan on forecast windows".into(),
        );
    }
    let u0 = &sc.uavs[0];
    for (m, u) in sc.uavs.iter().enumerate() {
        if u.data_rate_mbit != u0.data_rate_mbit {
            return Err(format!(
                "uavs[{m}].data_rate_mbit = {} differs from uavs[0]'s {}: the VRP has one service time per client",
                u.data_rate_mbit, u0.data_rate_mbit
            ));
        }
        for i in 0..pb.n_poi() {
            if pb.poi_stop[pb.uav_poi(m, i)] != pb.poi_stop[pb.uav_poi(0, i)] {
                return Err(format!(
                    "UAV {m} collects at PoI {i} at another altitude than UAV 0: the VRP has one place per client"
                ));
            }
        }
    }
    // Every airborne slot costs at most the dearest of hovering and any leg
    // slot, so this bounds the energy of any route within the horizon.
    let per_slot = (0..pb.legs.len())
        .flat_map(|li| (0..pb.n_speeds).map(move |j| li * pb.n_speeds + j))
        .map(|k| pb.leg_levels[k])
        .filter(|l| l.slots != u32::MAX && l.slots > 0)
        .map(|l| l.energy_j / l.slots as f64)
        .fold(pb.hover_slot_j, f64::max);
    let need = per_slot * p.slots as f64;
    for (m, u) in sc.uavs.iter().enumerate() {
        if u.battery_j < need {
            return Err(format!(
                "uavs[{m}].battery_j = {} J may bind (a route can spend up to {need:.0} J): the VRP has no energy limit",
                u.battery_j
            ));
        }
    }
    Ok(())
}

pub fn export(sc: &Scenario, ticks_per_slot: u32, prize_scale: u32) -> Result<Instance, String> {
    if ticks_per_slot == 0 || prize_scale == 0 {
        return Err("--ticks-per-slot and --prize-scale must be at least 1".into());
    }
    let tasks = sc.offline_tasks();
    let pb = Problem::new(sc, tasks.clone()).map_err(|e| e.to_string())?;
    check_reduced(sc, &pb)?;
    let p = &sc.params;
    let tick = ticks_per_slot as u64;
    let mut depot_stops: Vec<usize> = Vec::new();
    let mut depot_of = |s: usize| match depot_stops.iter().position(|&d| d == s) {
        Some(i) => i,
        None => {
            depot_stops.push(s);
            depot_stops.len() - 1
        }
    };
    let vehicles: Vec<Vehicle> = (0..pb.n_uav())
        .map(|m| Vehicle {
            uav: m,
            start_depot: depot_of(pb.start_stop[m]),
            end_depot: depot_of(pb.end_stop[m]),
        })
        .collect();
    let mut clients = Vec::new();
    let mut unservable = Vec::new();
    let mut client_stops = Vec::new();
    for (ti, t) in tasks.iter().enumerate() {
        let Target::Poi(poi) = t.target else {
            unservable.push(ti);
            continue;
        };
        let n = slots_needed(sc, t);
        // Collection `first..first + n − 1` must end inside the window.
        if t.start.0 + n > t.end.0 + 1 {
            unservable.push(ti);
            continue;
        }
        client_stops.push(pb.poi_stop[pb.uav_poi(0, poi.idx())]);
        clients.push(Client {
            task: ti,
            x: t.x,
            y: t.y,
            reward: t.reward,
            prize: (t.reward * prize_scale as f64).round().max(0.0) as u64,
            service: n as u64 * tick,
            tw_early: t.start.0 as u64 * tick,
            tw_late: (t.end.0 + 1 - n) as u64 * tick,
        });
    }
    let horizon = p.slots as u64 * tick;
    let unreachable = 10 * horizon;
    let stops: Vec<usize> = depot_stops.iter().chain(&client_stops).copied().collect();
    let duration = stops
        .iter()
        .enumerate()
        .map(|(i, &a)| {
            stops
                .iter()
                .enumerate()
                .map(|(j, &b)| {
                    if i == j || (i < depot_stops.len() && j < depot_stops.len()) {
                        // An unused vehicle's empty route.
                        0
                    } else {
                        fastest(&pb, a, b).map_or(unreachable, |(s, _)| s as u64 * tick)
                    }
                })
                .collect()
        })
        .collect();
    Ok(Instance {
        schema: INSTANCE_SCHEMA.into(),
        version: INSTANCE_VERSION,
        scenario: sc.name.clone(),
        ticks_per_slot,
        prize_scale,
        t0: p.t0 as u64 * tick,
        horizon,
        depots: depot_stops
            .iter()
            .map(|&s| DepotLoc {
                stop: s,
                x: pb.stops[s].pos.x,
                y: pb.stops[s].pos.y,
            })
            .collect(),
        clients,
        vehicles,
        duration,
        unreachable,
        unservable,
    })
}

/// Other fields (the solver's own figures) are ignored.
#[derive(Debug, Deserialize)]
pub struct Solution {
    pub routes: Vec<SolutionRoute>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolutionRoute {
    pub vehicle: usize,
    pub clients: Vec<usize>,
}

/// The earliest schedule of a route (fastest legs, collection as soon as the
/// window opens), as the model flies it; an error says why it is infeasible.
pub fn routes_to_plan(
    sc: &Scenario,
    inst: &Instance,
    sol: &Solution,
) -> Result<(Plan, Problem), String> {
    if inst.schema != INSTANCE_SCHEMA || inst.version != INSTANCE_VERSION {
        return Err(format!(
            "not a {INSTANCE_SCHEMA} v{INSTANCE_VERSION} instance (schema {:?}, version {})",
            inst.schema, inst.version
        ));
    }
    if inst.scenario != sc.name {
        return Err(format!(
            "the instance is of scenario {:?}, not {:?}",
            inst.scenario, sc.name
        ));
    }
    let tasks = sc.offline_tasks();
    let pb = Problem::new(sc, tasks.clone()).map_err(|e| e.to_string())?;
    check_reduced(sc, &pb)?;
    let last_boundary = sc.params.slots;
    let mut used_vehicle = vec![false; inst.vehicles.len()];
    let mut served = vec![None::<usize>; tasks.len()];
    let mut plan = Plan::new(sc, "pyvrp", None);
    for (ri, r) in sol.routes.iter().enumerate() {
        let at = format!("routes[{ri}]");
        let Some(veh) = inst.vehicles.get(r.vehicle) else {
            return Err(format!(
                "{at}.vehicle = {}: the instance has {} vehicles",
                r.vehicle,
                inst.vehicles.len()
            ));
        };
        if std::mem::replace(&mut used_vehicle[r.vehicle], true) {
            return Err(format!("{at}: vehicle {} has a second route", r.vehicle));
        }
        let m = veh.uav;
        if m >= pb.n_uav() {
            return Err(format!("{at}: UAV {m} is not in the scenario"));
        }
        let mut route = Route {
            uav: m,
            visits: Vec::new(),
            home: None,
        };
        let mut here = pb.start_stop[m];
        let mut free: Option<u32> = None;
        for (k, &c) in r.clients.iter().enumerate() {
            let Some(cl) = inst.clients.get(c) else {
                return Err(format!(
                    "{at}.clients[{k}] = {c}: the instance has {} clients",
                    inst.clients.len()
                ));
            };
            let ti = cl.task;
            let Some(t) = tasks.get(ti) else {
                return Err(format!("{at}: task {ti} is not in the scenario"));
            };
            if let Some(other) = served[ti].replace(ri) {
                return Err(format!(
                    "{at}: task {ti} is already served by routes[{other}]"
                ));
            }
            let Target::Poi(poi) = t.target else {
                return Err(format!("{at}: task {ti} is not at a PoI"));
            };
            let to = pb.poi_stop[pb.uav_poi(m, poi.idx())];
            let Some((slots, speed)) = fastest(&pb, here, to) else {
                return Err(format!("{at}: UAV {m} has no leg to task {ti}"));
            };
            let (s, e) = (t.start.0, t.end.0);
            // On the ground the UAV takes off to arrive as the window opens;
            // in the air it leaves as soon as it is free.
            let depart = match free {
                None => sc.params.t0.max(s.saturating_sub(slots)),
                Some(f) => f,
            };
            let arrive = depart + slots;
            let first = arrive.max(s);
            let n = slots_needed(sc, t);
            let last = first + n - 1;
            if last > e {
                return Err(format!(
                    "{at}: UAV {m} cannot complete task {ti} (window [{s}, {e}], {n} collecting slots): \
                     it arrives at slot {arrive} and would collect until slot {last}"
                ));
            }
            route.visits.push(RouteVisit {
                place: Place::Stop(to),
                target: t.target,
                task: TaskRef::Offline(ti),
                window: (s, e),
                speed,
                depart,
                arrive,
                first,
                last,
            });
            here = to;
            free = Some(last + 1);
        }
        if let Some(f) = free {
            let Some((slots, speed)) = fastest(&pb, here, pb.end_stop[m]) else {
                return Err(format!("{at}: UAV {m} has no leg home"));
            };
            if f + slots > last_boundary {
                return Err(format!(
                    "{at}: UAV {m} lands at slot boundary {} after the horizon T = {last_boundary}",
                    f + slots
                ));
            }
            route.home = Some((speed, f));
        }
        let cost = route
            .cost(&pb)
            .ok_or_else(|| format!("{at}: a leg of UAV {m}'s route is missing"))?;
        if cost.energy_j > sc.uavs[m].battery_j {
            return Err(format!(
                "{at}: UAV {m} needs {:.0} J, more than its battery {:.0} J",
                cost.energy_j, sc.uavs[m].battery_j
            ));
        }
        let segments = route.segments(&pb);
        if !segments.is_empty() {
            plan.uavs.push(UavPlan {
                uav: UavId(m as u32),
                segments,
            });
        }
    }
    plan.uavs.sort_by_key(|u| u.uav);
    let violations = validate::validate(sc, &plan);
    if let Some(v) = violations.first() {
        return Err(format!(
            "the routes give a plan with {} violations, first: {v}",
            violations.len()
        ));
    }
    Ok((plan, pb))
}

#[derive(Serialize)]
struct ImportReport {
    r_net: f64,
    completed: usize,
    tasks: usize,
    violations: usize,
    plan: String,
}

fn parse<T: for<'de> Deserialize<'de>>(path: &Path, what: &'static str) -> Result<T> {
    let text = read_text(path, what)?;
    serde_json::from_str(&text).map_err(|e| bad(format!("{}: invalid {what}: {e}", path.display())))
}

fn cmd_import(
    instance: &Path,
    solution: &Path,
    scenario: &Path,
    out: &Path,
    json: bool,
) -> Result<ExitCode> {
    let sc = load_scenario(scenario)?;
    let inst: Instance = parse(instance, "instance")?;
    let sol: Solution = parse(solution, "solution")?;
    let (plan, _) = routes_to_plan(&sc, &inst, &sol)
        .map_err(|e| bad(format!("{}: {e}", solution.display())))?;
    write_text(out, &plan.to_json(), "plan")?;
    let ev = evaluate::evaluate(&sc, &plan);
    let report = ImportReport {
        r_net: ev.r_net,
        completed: ev.completed_type_i_ii,
        tasks: ev.tasks_type_i_ii,
        violations: 0,
        plan: out.display().to_string(),
    };
    if json {
        print_json(&report)?;
    } else {
        println!(
            "{}: R_net {:.4}, {}/{} tasks completed, no violations",
            out.display(),
            ev.r_net,
            ev.completed_type_i_ii,
            ev.tasks_type_i_ii
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Order {
    tasks: Vec<usize>,
    /// The UAV the known plan gives each listed task (optional): the report
    /// then says how many the decoder gives the same UAV.
    #[serde(default)]
    uavs: Option<Vec<usize>>,
}

#[derive(Serialize)]
struct DecodeReport {
    fitness: f64,
    r_net: f64,
    completed: usize,
    /// Listed tasks the decoded plan completes.
    listed_completed: usize,
    listed: usize,
    /// Listed tasks the decoder gives the UAV the order names.
    #[serde(skip_serializing_if = "Option::is_none")]
    same_uav: Option<usize>,
    violations: usize,
}

fn cmd_decode(scenario: &Path, order: &Path, out: Option<&Path>, json: bool) -> Result<ExitCode> {
    let sc = load_scenario(scenario)?;
    let ord: Order = parse(order, "task order")?;
    let tasks = sc.offline_tasks();
    let n = tasks.len();
    // Rank r of the list gets weight 2n − r; unlisted tasks keep 0 and fall
    // back to the decoder's index tie-break.
    let mut priority = vec![0.0; n];
    let mut seen = vec![false; n];
    for (r, &t) in ord.tasks.iter().enumerate() {
        if t >= n || std::mem::replace(&mut seen[t], true) {
            return Err(bad(format!(
                "{}: tasks[{r}] = {t} is out of range (0..{n}) or repeated",
                order.display()
            )));
        }
        priority[t] = (2 * n - r) as f64;
    }
    if let Some(u) = ord.uavs.as_ref().filter(|u| u.len() != ord.tasks.len()) {
        return Err(bad(format!(
            "{}: {} uavs for {} tasks",
            order.display(),
            u.len(),
            ord.tasks.len()
        )));
    }
    let pb = Problem::new(&sc, tasks).map_err(|e| bad(e.to_string()))?;
    let dec = Decoder::new(&pb, DecoderConfig::ES2A);
    let d = dec.decode(&priority, &mut Scratch::default());
    let plan = build_plan(&pb, &d, "es2a-decoder", None);
    let ev = evaluate::evaluate(&sc, &plan);
    let violations = validate::validate(&sc, &plan).len();
    if let Some(path) = out {
        write_text(path, &plan.to_json(), "plan")?;
    }
    let mut uav_of = vec![None; n];
    for (m, visits) in d.visits.iter().enumerate() {
        for v in visits {
            uav_of[v.task] = Some(m);
        }
    }
    let same_uav = ord.uavs.as_ref().map(|u| {
        ord.tasks
            .iter()
            .zip(u)
            .filter(|&(&t, &m)| uav_of[t] == Some(m))
            .count()
    });
    let report = DecodeReport {
        same_uav,
        fitness: d.fitness,
        r_net: ev.r_net,
        completed: d.assigned.iter().filter(|&&a| a).count(),
        listed_completed: ord.tasks.iter().filter(|&&t| d.assigned[t]).count(),
        listed: ord.tasks.len(),
        violations,
    };
    if json {
        print_json(&report)?;
    } else {
        println!(
            "decoded: R_net {:.4} (fitness {:.4}), {} tasks completed ({}/{} of the order), {violations} violations",
            ev.r_net, d.fitness, report.completed, report.listed_completed, report.listed
        );
    }
    Ok(ExitCode::SUCCESS)
}
