//! The JSON reports of the command line (`--json`, one object on stdout),
//! typed. The field names are the keys of the published outputs; renaming
//! one is a breaking change for whoever reads them.

use fortune_fleet::mission::MissionRecord;
use fortune_model::Scenario;
use fortune_model::evaluate::{Evaluation, TaskOutcome, UavSummary};
use fortune_model::validate::Violation;
use serde::Serialize;
use std::collections::BTreeMap;

/// `fortune scenario check --json`.
#[derive(Clone, Debug, Serialize)]
#[serde(untagged)]
pub enum ScenarioCheck {
    Valid {
        valid: bool,
        file: String,
        name: String,
        uavs: usize,
        pois: usize,
        buildings: usize,
        offline_tasks: usize,
        alerts: usize,
    },
    Invalid {
        valid: bool,
        file: String,
        error: String,
    },
}

impl ScenarioCheck {
    pub fn valid(file: String, sc: &Scenario) -> Self {
        Self::Valid {
            valid: true,
            file,
            name: sc.name.clone(),
            uavs: sc.uavs.len(),
            pois: sc.pois.len(),
            buildings: sc.buildings.len(),
            offline_tasks: sc.n_offline_tasks(),
            alerts: sc.alerts.len(),
        }
    }

    pub fn invalid(file: String, error: String) -> Self {
        Self::Invalid {
            valid: false,
            file,
            error,
        }
    }
}

/// A plan's scores on the true windows (`fortune evaluate`, and the head
/// of `fortune plan`'s report).
#[derive(Clone, Debug, Serialize)]
pub struct EvaluationSummary {
    pub off_f2: f64,
    pub off_tcr: Option<f64>,
    pub f3tsr: Option<f64>,
    pub r_net: f64,
    pub r_plus: f64,
    pub r_minus: f64,
    pub violations: usize,
    pub tasks_type_i_ii: usize,
    pub completed_type_i_ii: usize,
    pub tasks_type_iii: usize,
    pub completed_type_iii: usize,
    pub energy_j: f64,
}

impl EvaluationSummary {
    pub fn new(ev: &Evaluation, violations: usize) -> Self {
        Self {
            off_f2: ev.off_f2,
            off_tcr: ev.off_tcr,
            f3tsr: ev.f3tsr,
            r_net: ev.r_net,
            r_plus: ev.r_plus,
            r_minus: ev.r_minus,
            violations,
            tasks_type_i_ii: ev.tasks_type_i_ii,
            completed_type_i_ii: ev.completed_type_i_ii,
            tasks_type_iii: ev.tasks_type_iii,
            completed_type_iii: ev.completed_type_iii,
            energy_j: ev.energy_j,
        }
    }
}

/// `fortune evaluate --json`: the summary and every task and UAV.
#[derive(Clone, Debug, Serialize)]
pub struct EvaluateReport<'a> {
    #[serde(flatten)]
    pub summary: EvaluationSummary,
    pub tasks: &'a [TaskOutcome],
    pub uavs: &'a [UavSummary],
}

/// `fortune validate --json`.
#[derive(Clone, Debug, Serialize)]
pub struct ValidateReport<'a> {
    pub violations: usize,
    pub list: &'a [Violation],
}

/// `fortune plan --json`.
#[derive(Clone, Debug, Serialize)]
pub struct PlanReport {
    #[serde(flatten)]
    pub evaluation: EvaluationSummary,
    pub method: &'static str,
    pub seed: u64,
    pub scenario: String,
    pub fitness: f64,
    pub decoder_calls: u64,
    /// Plans evaluated: the decoder calls, and for `fortune` also the moves
    /// it evaluated incrementally (a share of a call each).
    pub plans_evaluated: u64,
    /// Expected fitness over the sampled windows, when planned on them.
    pub expected_fitness: Option<f64>,
    /// Credit evaluations on sampled windows: K per plan scored on them
    /// (a `fortune` move whose decode rejoins the current plan needs none).
    pub evaluations: u64,
    pub generations: u32,
    pub runtime_s: f64,
    pub threads: usize,
    /// What produced the windows the planner saw.
    pub forecast: String,
    /// How the planner used them (point or sampled windows).
    pub planning: String,
    /// Where the plan and the trace were written.
    pub plan: Option<String>,
    pub trace: Option<String>,
}

/// The metrics of a mission (`fortune mission --json`, `fortune up
/// --json`).
#[derive(Clone, Debug, Serialize)]
pub struct MissionSummary {
    pub scenario: String,
    pub offline: String,
    pub online: String,
    pub seed: u64,
    pub off_f2: f64,
    pub off_tcr: Option<f64>,
    pub f3tsr: Option<f64>,
    pub prc_nr: f64,
    pub violations: usize,
    pub alerts: usize,
    pub accepted: usize,
    pub completed_type_iii: usize,
    pub decoder_calls: u64,
    pub runtime_s: f64,
    pub decision_us_median: Option<f64>,
}

impl MissionSummary {
    pub fn new(r: &MissionRecord) -> Self {
        let m = &r.metrics;
        let dec: Vec<f64> = r.timings.decisions.iter().map(|d| d.compute_us).collect();
        let dec = fortune_model::stats::sorted(&dec);
        Self {
            scenario: r.scenario.clone(),
            offline: r.offline_method.clone(),
            online: r.online_method.clone(),
            seed: r.seed,
            off_f2: m.off_f2,
            off_tcr: m.off_tcr,
            f3tsr: m.f3tsr,
            prc_nr: m.prc_nr,
            violations: m.violations,
            alerts: m.alerts,
            accepted: m.accepted,
            completed_type_iii: m.completed_type_iii,
            decoder_calls: r.offline.decoder_calls,
            runtime_s: r.timings.offline_plan_s + r.timings.mission_s,
            decision_us_median: fortune_model::stats::median(&dec),
        }
    }
}

/// `fortune mission --json`.
#[derive(Clone, Debug, Serialize)]
pub struct MissionReport {
    #[serde(flatten)]
    pub mission: MissionSummary,
    /// What produced the windows the offline planner saw.
    pub forecast: String,
    /// How the planner used them: point or sampled windows, re-planned or
    /// planned once.
    pub planning: String,
    /// Re-plans adopted (closed loop).
    pub replans: usize,
}

/// `fortune up --json`: the mission and how the processes ran it.
#[derive(Clone, Debug, Serialize)]
pub struct UpReport {
    #[serde(flatten)]
    pub mission: MissionSummary,
    pub forecast: String,
    /// `lockstep` or `realtime`.
    pub clock: &'static str,
    pub deployment: String,
    /// Restarts per service.
    pub restarts: BTreeMap<&'static str, u32>,
    /// fortune-inject's own report, passed through as it printed it
    /// (`null` when it printed none).
    pub inject: serde_json::Value,
}

/// `fortune plot mission --json`.
#[derive(Clone, Debug, Serialize)]
pub struct PlotReport {
    pub record: String,
    pub figures: Vec<String>,
}

/// `fortune forecast eval --json`.
#[derive(Clone, Debug, Serialize)]
pub struct ForecastEvalReport {
    pub split: &'static str,
    pub models: Vec<ForecasterScore>,
}

/// One forecaster on the Basel test split.
#[derive(Clone, Debug, Serialize)]
pub struct ForecasterScore {
    pub forecaster: &'static str,
    pub mse: f64,
    pub test_windows: usize,
    pub mse_last_day_0600: f64,
    pub mse_busy: f64,
    pub mse_last_day_0600_busy: f64,
    pub val_mse: f64,
    pub windows: WindowAgreement,
}

/// Step agreement of the predicted activation windows with the true ones.
#[derive(Clone, Debug, Serialize)]
pub struct WindowAgreement {
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    pub iou: f64,
}

/// `fortune experiment --suite offline`: stdout.
#[derive(Clone, Debug, Serialize)]
pub struct OfflineSuiteReport {
    pub suite: &'static str,
    pub out: String,
    pub runs: usize,
    pub summary: Vec<OfflineSummary>,
}

/// One (preset, method) of the offline suite, over seeds.
#[derive(Clone, Debug, Serialize)]
pub struct OfflineSummary {
    pub preset: String,
    /// "equal calls" or "equal time".
    pub budget: &'static str,
    pub method: &'static str,
    pub off_f2_mean: f64,
    pub off_f2_std: f64,
    pub off_tcr_mean: f64,
    pub off_tcr_std: f64,
    pub violations: usize,
    pub decoder_calls: u64,
    pub plans_evaluated: u64,
    pub runtime_s_mean: f64,
}

/// `fortune experiment --suite paper`: stdout.
#[derive(Clone, Debug, Serialize)]
pub struct PaperSuiteReport {
    pub suite: &'static str,
    pub out: String,
    pub runs: usize,
    pub presets: Vec<String>,
    pub seeds: u64,
    pub budget: u64,
    pub threads: usize,
    pub wall_s: f64,
    pub violations: usize,
    pub offline: Vec<PaperOfflineSummary>,
    pub online: Vec<PaperOnlineSummary>,
    pub figures: Vec<String>,
    pub figures_error: Option<String>,
}

/// One (preset, offline method) of the paper suite, over seeds.
#[derive(Clone, Debug, Serialize)]
pub struct PaperOfflineSummary {
    pub preset: String,
    pub method: &'static str,
    pub off_f2_mean: f64,
    pub off_f2_std: f64,
    pub off_tcr_mean: f64,
    pub off_tcr_std: f64,
    pub n: usize,
}

/// One (preset, online method) of the paper suite, over seeds.
#[derive(Clone, Debug, Serialize)]
pub struct PaperOnlineSummary {
    pub preset: String,
    pub method: &'static str,
    pub prc_nr_mean: f64,
    pub prc_nr_std: f64,
    pub f3tsr_mean: f64,
    pub f3tsr_std: f64,
    pub f3tsr_n: usize,
    pub n: usize,
}

/// `fortune bench alerts --json`.
#[derive(Clone, Debug, Serialize)]
pub struct BenchAlertsReport {
    pub machine: Machine,
    pub alerts: Vec<AlertsRun>,
    /// The latency target and whether this run met it (absent when the
    /// run did not include its preset and rate).
    pub target: Option<LatencyTarget>,
    pub lost_alerts: u64,
}

/// The machine a benchmark ran on.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    pub cpus: usize,
    pub cpu: String,
    pub kernel: String,
}

/// One preset at one offered rate. The counts and percentiles are
/// fortune-inject's, passed through as it reported them.
#[derive(Clone, Debug, Serialize)]
pub struct AlertsRun {
    pub preset: &'static str,
    pub uavs: usize,
    pub rate_per_s: f64,
    pub achieved_rate_per_s: f64,
    pub duration_s: f64,
    pub speedup: f64,
    pub spin_us: u64,
    /// How the alerts reached the adjuster: "iceoryx2" (same host) or
    /// "zenoh bridge" (`fortune bench alerts --bridge`).
    pub carrier: &'static str,
    /// How the adjuster decided a backlog (`fortune up --backlog`):
    /// sequential, prefetch or lookahead.
    pub backlog: &'static str,
    pub sent: serde_json::Value,
    pub decided: serde_json::Value,
    pub missing: serde_json::Value,
    pub duplicates: serde_json::Value,
    pub accepted: serde_json::Value,
    pub rejected: serde_json::Value,
    pub latency_us: serde_json::Value,
    /// Both hops on the wire: alert to adjuster, decision back.
    pub transport_us: serde_json::Value,
    /// On the adjuster, before its decision started.
    pub queueing_us: serde_json::Value,
    pub compute_us: serde_json::Value,
    /// From the decision's end to its send (its path updates go first).
    pub publish_us: serde_json::Value,
    pub mean_compute_us: f64,
    pub adjuster_utilisation: f64,
    pub saturated: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct LatencyTarget {
    pub what: &'static str,
    pub p99_us: f64,
    pub met: bool,
}

/// `fortune bench soak`: missions back to back in real time with a
/// service killed now and then.
#[derive(Clone, Debug, Serialize)]
pub struct SoakReport {
    pub machine: Machine,
    /// 1-minute load average when the soak began.
    pub load_at_start: f64,
    pub preset: &'static str,
    pub uavs: usize,
    pub rate_per_s: f64,
    pub minutes: f64,
    pub kill_every_min: f64,
    pub wall_s: f64,
    pub missions: Vec<SoakMission>,
    pub kills: Vec<SoakKill>,
    /// Alert → decision latency per window of `kill_every_min` minutes.
    pub windows: Vec<SoakWindow>,
    /// Per process: its peak RSS in each mission, KiB, and the trend.
    pub rss: Vec<SoakRss>,
    pub totals: SoakTotals,
}

#[derive(Clone, Debug, Serialize)]
pub struct SoakMission {
    pub index: usize,
    pub started_s: f64,
    pub wall_s: f64,
    /// `fortune up`'s exit code (0: every alert decided, nothing failed).
    pub exit_code: Option<i32>,
    /// Alerts sent by every injector of the mission (its --log).
    pub sent: u64,
    /// Of those, decided in the mission record.
    pub in_record: u64,
    /// Sent but with no decision in the record.
    pub lost: u64,
    /// Record entries beyond the first for an alert, plus decisions an
    /// injector heard twice.
    pub duplicates: u64,
    /// `fortune up`'s restarts per process.
    pub restarts: serde_json::Value,
    pub prc_nr: Option<f64>,
    pub rss_peak_kib: std::collections::BTreeMap<String, u64>,
    pub fds_max: std::collections::BTreeMap<String, u64>,
    /// Entries left in /dev/shm after the mission, less those before the soak.
    pub shm_leftover: i64,
}

#[derive(Clone, Debug, Serialize)]
pub struct SoakKill {
    pub at_s: f64,
    pub mission: usize,
    pub victim: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct SoakWindow {
    pub from_min: f64,
    pub to_min: f64,
    pub n: usize,
    pub p50_us: Option<f64>,
    pub p99_us: Option<f64>,
    pub max_us: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct SoakRss {
    pub process: String,
    pub peak_kib_per_mission: Vec<u64>,
    /// Least-squares slope of the per-mission peaks, KiB per mission.
    pub slope_kib_per_mission: f64,
    /// Largest per-mission peak over their median.
    pub max_over_median: f64,
    /// Goal: no mission's peak above 1.10 × the median.
    pub flat: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct SoakTotals {
    pub missions: usize,
    pub failed_missions: usize,
    pub sent: u64,
    pub lost: u64,
    pub duplicates: u64,
    pub kills: usize,
    pub lost_goal_met: bool,
    pub duplicates_goal_met: bool,
    pub rss_flat_goal_met: bool,
}
