//! The command lines of the service binaries, shared with their supervisor
//! (`fortune up`): the binaries parse them, and the supervisor builds the
//! children's argv from the same structs with `to_args`, so a flag renamed
//! here cannot silently drift from what the supervisor passes.

use crate::common::CommonArgs;
use clap::Parser;
use fortune_adjust::{Backlog, OnlineMethod};
use fortune_forecast::ForecasterKind;
use fortune_plan::Method;
use std::ffi::OsString;
use std::path::PathBuf;

/// An argv under construction: flags with their values, in order.
#[derive(Default)]
struct Argv(Vec<OsString>);

impl Argv {
    fn value(&mut self, flag: &str, v: impl Into<OsString>) -> &mut Self {
        self.0.push(flag.into());
        self.0.push(v.into());
        self
    }
    fn display(&mut self, flag: &str, v: impl std::fmt::Display) -> &mut Self {
        self.value(flag, v.to_string())
    }
    fn opt(&mut self, flag: &str, v: Option<impl std::fmt::Display>) -> &mut Self {
        if let Some(v) = v {
            self.display(flag, v);
        }
        self
    }
    fn path(&mut self, flag: &str, v: Option<&PathBuf>) -> &mut Self {
        if let Some(p) = v {
            self.value(flag, p.as_os_str());
        }
        self
    }
    fn switch(&mut self, flag: &str, on: bool) -> &mut Self {
        if on {
            self.0.push(flag.into());
        }
        self
    }
    fn closed(&mut self, c: &LoopArgs) -> &mut Self {
        self.display("--replan-every", c.replan_every)
    }
    fn common(&mut self, c: &CommonArgs) -> &mut Self {
        // The deployment is rendered even though children also inherit it
        // from the environment: the argv alone then says where a child runs.
        self.value("--scenario", c.scenario.as_os_str())
            .value("--deployment", c.deployment.as_str())
    }
}

/// The closed loop (issue 12) of the forecaster and the planner; the
/// adjuster and the fleet learn it from the plan (`PlanHeader::replan_every`).
#[derive(clap::Args, Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoopArgs {
    /// Closed loop: re-plan what is not yet flown every SLOTS slots (5 = at
    /// each new count) from the live counts on fortune/observations (0: plan
    /// once at take-off).
    #[arg(long, default_value_t = 0, value_name = "SLOTS")]
    pub replan_every: u32,
}

/// FORTUNE forecast service (Module A): forecasts when each Type-II PoI is
/// active and publishes the windows (kept in the topic's history for late
/// joiners). Stops on SIGINT/SIGTERM.
#[derive(Parser, Clone, Debug, PartialEq)]
#[command(name = "fortune-forecast", version)]
pub struct ForecastArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Where the windows come from; oracle: the scenario's true windows.
    /// Default: transformer when every Type-II PoI carries observations,
    /// else oracle.
    #[arg(long, value_enum)]
    pub forecast: Option<ForecasterKind>,
    /// Folder with transformer.onnx / lstm.onnx (default: the embedded
    /// models).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// Publish K window realisations sampled from the calibrated forecast
    /// with the windows, for planning on the expected reward (0: point
    /// windows only).
    #[arg(long, value_name = "K", default_value_t = fortune_forecast::live::DEFAULT_SAMPLES)]
    pub samples: usize,
    /// Mission seed: the realisations are drawn from its `samples` stream.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub closed: LoopArgs,
}

impl ForecastArgs {
    /// The argv (without the program name) that parses back into `self`.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a = Argv::default();
        a.common(&self.common)
            .opt("--forecast", self.forecast)
            .path("--models", self.models.as_ref())
            .display("--samples", self.samples)
            .display("--seed", self.seed)
            .closed(&self.closed);
        a.0
    }
}

/// FORTUNE planning service (Module B): plans all UAVs offline when the
/// Type-II windows arrive, publishes the plan (segments and priority
/// vector), and plans again on new windows or a re-plan request. Stops on
/// SIGINT/SIGTERM.
#[derive(Parser, Clone, Debug, PartialEq)]
#[command(name = "fortune-plan", version)]
pub struct PlanArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Offline method: fortune, es2a, ssa, ga, pso, disg, pureon.
    #[arg(long, default_value = "fortune")]
    pub method: Method,
    /// Seed of the optimizer (same seed ⇒ same plan, on any thread count).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Budget in decoder calls (default: the SPEC's).
    #[arg(long, value_name = "CALLS")]
    pub budget: Option<u64>,
    /// Worker threads for fitness evaluation (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub closed: LoopArgs,
    /// Closed loop: decoder-call budget of each re-plan.
    #[arg(long, value_name = "CALLS", default_value_t = PlanArgs::REPLAN_BUDGET)]
    pub replan_budget: u64,
    /// Closed loop: a re-plan due at boundary b (on the counts seen by b)
    /// takes effect at b + LAG, made from the fleet as it will be there.
    /// 0: the mission waits for it (lock-step); 1: real time, where the
    /// fleet flies slot b on the current plan while the planner works.
    #[arg(long, value_name = "LAG", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=1))]
    pub replan_lag: u32,
    /// Closed loop: also stop each re-plan after this many milliseconds
    /// (real time: a re-plan must land before its boundary).
    #[arg(long, value_name = "MS")]
    pub replan_wall_ms: Option<u64>,
    /// Closed loop: the adjuster's online method (the planner keeps a
    /// replica of the mission, which re-decides the adjuster's decisions).
    #[arg(long, default_value = "greedy")]
    pub online: OnlineMethod,
    /// Closed loop: journal (append-only JSONL) of the take-off windows
    /// and of the decisions followed and re-plans made; a restarted planner
    /// replays it and resumes the loop.
    #[arg(long, value_name = "FILE")]
    pub journal: Option<PathBuf>,
}

impl PlanArgs {
    /// Default of `--replan-budget`: a re-plan runs every 5 minutes of
    /// mission time, and lock-step suites run dozens per mission.
    pub const REPLAN_BUDGET: u64 = 1500;

    /// The argv (without the program name) that parses back into `self`.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a = Argv::default();
        a.common(&self.common)
            .display("--method", self.method)
            .display("--seed", self.seed)
            .opt("--budget", self.budget)
            .opt("--threads", self.threads)
            .closed(&self.closed)
            .display("--replan-budget", self.replan_budget)
            .display("--replan-lag", self.replan_lag)
            .opt("--replan-wall-ms", self.replan_wall_ms)
            .display("--online", self.online)
            .path("--journal", self.journal.as_ref());
        a.0
    }
}

/// FORTUNE online adjuster (Module C): decides every Type-III alert
/// (accepted with a cooperative UAV group, or rejected with a reason) and
/// publishes the group's new paths. Journals its decisions so a restart
/// resumes without duplicates. Stops on SIGINT/SIGTERM.
#[derive(Parser, Clone, Debug, PartialEq)]
#[command(name = "fortune-adjust", version)]
pub struct AdjustArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Online method: greedy, dist, reward, random, none.
    #[arg(long, default_value = "greedy")]
    pub online: OnlineMethod,
    /// Seed (the `random` method draws from it).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Decide alerts on arrival (real-time clock) instead of when the
    /// injector closes a boundary (lock-step).
    #[arg(long)]
    pub realtime: bool,
    /// Latency mode: poll (yielding the CPU) at most this many microseconds
    /// before blocking, in a window that grows while messages come within
    /// it and shrinks to nothing when they come further apart (0: always
    /// block).
    #[arg(long, default_value_t = 0, value_name = "US")]
    pub spin_us: u64,
    /// Decision journal (append-only JSONL) replayed on restart.
    #[arg(long, value_name = "FILE")]
    pub journal: Option<PathBuf>,
    /// Real time: how alerts waiting behind the one being decided are
    /// decided, the same decisions in every mode: `lookahead` decides the
    /// next one on a second thread meanwhile and keeps it when the one
    /// before is rejected; `prefetch` lays out the legs the waiting ones
    /// will need on a thread at idle priority; `sequential`, one after the
    /// other on one thread (benches/README.md, "A backlog decided two at a
    /// time").
    #[arg(long, default_value_t = Backlog::default(), value_name = "MODE")]
    pub backlog: Backlog,
}

impl AdjustArgs {
    /// The argv (without the program name) that parses back into `self`.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a = Argv::default();
        a.common(&self.common)
            .display("--online", self.online)
            .display("--seed", self.seed)
            .switch("--realtime", self.realtime)
            .display("--spin-us", self.spin_us)
            .path("--journal", self.journal.as_ref())
            .display("--backlog", self.backlog);
        a.0
    }
}

/// FORTUNE fleet executor: flies the plan slot by slot, applies path updates
/// at slot boundaries, publishes the fleet state at every boundary, and
/// writes the mission record (same format as `fortune mission -o`) when the
/// horizon ends. Exit 0 when the mission completed.
#[derive(Parser, Clone, Debug, PartialEq)]
#[command(name = "fortune-fleet", version)]
pub struct FleetArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Online method name, for the record's labels.
    #[arg(long, default_value = "greedy")]
    pub online: OnlineMethod,
    /// Real-time clock: a slot lasts dt / SPEEDUP seconds of wall-clock
    /// (default: lock-step, each boundary waits for the adjuster).
    #[arg(long, value_name = "X")]
    pub realtime: Option<f64>,
    /// Mission record (JSON) written at the end.
    #[arg(long, short = 'o', value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Real time: how long a boundary waits for the adjuster, ms.
    #[arg(long, default_value_t = FleetArgs::BOUNDARY_TIMEOUT_MS, value_name = "MS")]
    pub boundary_timeout_ms: u64,
    /// Real time: take-off (boundary t0) waits this long for an injector to
    /// close it, i.e. for the take-off alerts to be in and the adjuster to
    /// have answered, before the clock starts without it, ms.
    #[arg(long, default_value_t = FleetArgs::TAKE_OFF_WAIT_MS, value_name = "MS")]
    pub take_off_wait_ms: u64,
    /// Lock-step pacing: each boundary lasts at least this many ms.
    #[arg(long, default_value_t = 0, value_name = "MS")]
    pub min_slot_ms: u64,
    /// Stay up this long after the mission, seconds (SIGTERM ends it
    /// earlier).
    #[arg(long, default_value_t = 2.0, value_name = "S")]
    pub linger_s: f64,
    /// Journal of the mission's state changes (JSON lines), synced at every
    /// slot boundary. Refused if the file exists, unless --resume.
    #[arg(long, value_name = "FILE")]
    pub journal: Option<PathBuf>,
    /// Resume the mission of --journal at the boundary after its last
    /// synced one (a missing or empty journal starts afresh).
    #[arg(long, requires = "journal")]
    pub resume: bool,
}

impl FleetArgs {
    /// Default of `--boundary-timeout-ms`.
    pub const BOUNDARY_TIMEOUT_MS: u64 = 2000;
    /// Default of `--take-off-wait-ms`: an injector re-sends its close
    /// after a second of silence, so this allows for a few re-sends.
    pub const TAKE_OFF_WAIT_MS: u64 = 5000;

    /// The argv (without the program name) that parses back into `self`.
    /// Floats are rendered by `Display`, which round-trips exactly.
    pub fn to_args(&self) -> Vec<OsString> {
        let mut a = Argv::default();
        a.common(&self.common)
            .display("--online", self.online)
            .opt("--realtime", self.realtime)
            .path("--record", self.record.as_ref())
            .display("--boundary-timeout-ms", self.boundary_timeout_ms)
            .display("--take-off-wait-ms", self.take_off_wait_ms)
            .display("--min-slot-ms", self.min_slot_ms)
            .display("--linger-s", self.linger_s)
            .path("--journal", self.journal.as_ref())
            .switch("--resume", self.resume);
        a.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn common(dep: &str) -> CommonArgs {
        CommonArgs {
            scenario: PathBuf::from("/tmp/dir with space/sc.json"),
            deployment: dep.into(),
        }
    }

    /// Parse `args` as the binary would (program name first).
    fn parse<P: Parser>(args: Vec<OsString>) -> P {
        let argv = std::iter::once(OsString::from("bin")).chain(args);
        match P::try_parse_from(argv) {
            Ok(p) => p,
            Err(e) => panic!("does not parse: {e}"),
        }
    }

    #[test]
    fn forecast_args_round_trip() {
        for x in [
            ForecastArgs {
                common: common("default"),
                forecast: None,
                models: None,
                samples: 0,
                seed: 1,
                closed: LoopArgs::default(),
            },
            ForecastArgs {
                common: common("up-7"),
                forecast: Some(ForecasterKind::SeasonalNaive),
                models: Some("/m".into()),
                samples: 32,
                seed: u64::MAX,
                closed: LoopArgs { replan_every: 5 },
            },
        ] {
            assert_eq!(parse::<ForecastArgs>(x.to_args()), x);
        }
        for k in ForecasterKind::ALL {
            let x = ForecastArgs {
                common: common("d"),
                forecast: Some(k),
                models: None,
                samples: 8,
                seed: 3,
                closed: LoopArgs::default(),
            };
            assert_eq!(parse::<ForecastArgs>(x.to_args()), x);
        }
    }

    #[test]
    fn plan_args_round_trip() {
        for x in [
            PlanArgs {
                common: common("default"),
                method: Method::Es2a,
                seed: 1,
                budget: None,
                threads: None,
                closed: LoopArgs::default(),
                replan_budget: PlanArgs::REPLAN_BUDGET,
                replan_lag: 0,
                replan_wall_ms: None,
                online: OnlineMethod::Greedy,
                journal: None,
            },
            PlanArgs {
                common: common("up-7"),
                method: Method::Pureon,
                seed: u64::MAX,
                budget: Some(3000),
                threads: Some(2),
                closed: LoopArgs { replan_every: 10 },
                replan_budget: 7,
                replan_lag: 1,
                replan_wall_ms: Some(40),
                online: OnlineMethod::Dist,
                journal: Some("/tmp/plan journal".into()),
            },
        ] {
            assert_eq!(parse::<PlanArgs>(x.to_args()), x);
        }
    }

    #[test]
    fn adjust_args_round_trip() {
        for x in [
            AdjustArgs {
                common: common("default"),
                online: OnlineMethod::Greedy,
                seed: 1,
                realtime: false,
                spin_us: 0,
                journal: None,
                backlog: Backlog::Sequential,
            },
            AdjustArgs {
                common: common("up-7"),
                online: OnlineMethod::None,
                seed: 9,
                realtime: true,
                spin_us: 500,
                journal: Some("/tmp/j.jsonl".into()),
                backlog: Backlog::Prefetch,
            },
        ] {
            assert_eq!(parse::<AdjustArgs>(x.to_args()), x);
        }
    }

    #[test]
    fn fleet_args_round_trip() {
        for x in [
            FleetArgs {
                common: common("default"),
                online: OnlineMethod::Greedy,
                realtime: None,
                record: None,
                boundary_timeout_ms: 2000,
                take_off_wait_ms: 5000,
                min_slot_ms: 0,
                linger_s: 2.0,
                journal: None,
                resume: false,
            },
            FleetArgs {
                common: common("up-7"),
                online: OnlineMethod::Random,
                realtime: Some(61.234_567_890_123),
                record: Some("/tmp/rec.json".into()),
                boundary_timeout_ms: 17,
                take_off_wait_ms: 0,
                min_slot_ms: 5,
                linger_s: 0.1,
                journal: Some("/tmp/fleet journal".into()),
                resume: true,
            },
        ] {
            assert_eq!(parse::<FleetArgs>(x.to_args()), x);
        }
    }
}
