//! What the figures were measured on: cores, CPU model, kernel, memory and
//! the load average when the run started (benchmarks are noisy under load).

use serde_json::{Value, json};

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path).ok()
}

/// The first `model name` line of `/proc/cpuinfo`.
pub fn cpu_model() -> Option<String> {
    read("/proc/cpuinfo")?
        .lines()
        .find(|l| l.starts_with("model name"))
        .and_then(|l| l.split_once(':'))
        .map(|(_, v)| v.trim().to_string())
}

/// The 1, 5 and 15-minute load averages.
pub fn load_average() -> Option<[f64; 3]> {
    let s = read("/proc/loadavg")?;
    let mut it = s.split_whitespace().map(|x| x.parse::<f64>().ok());
    Some([it.next()??, it.next()??, it.next()??])
}

fn mem_total_gib() -> Option<f64> {
    let s = read("/proc/meminfo")?;
    let kib: f64 = s
        .lines()
        .find(|l| l.starts_with("MemTotal:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some((kib / 1024.0 / 1024.0 * 10.0).round() / 10.0)
}

/// The `machine` object of every JSON report.
pub fn info() -> Value {
    let nproc = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    json!({
        "nproc": nproc,
        "cpu_model": cpu_model(),
        "kernel": read("/proc/sys/kernel/osrelease").map(|s| s.trim().to_string()),
        "mem_total_gib": mem_total_gib(),
        "load_average_at_start": load_average(),
    })
}

/// Peak resident set size of this process so far, MiB (`ru_maxrss` of
/// `getrusage(RUSAGE_SELF)`, which Linux reports in KiB).
pub fn peak_rss_mib() -> f64 {
    // SAFETY: `getrusage` only writes into the zeroed struct we pass.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    if rc != 0 {
        return f64::NAN;
    }
    ru.ru_maxrss as f64 / 1024.0
}

/// CPU time of this process so far (user + system), s.
pub fn own_cpu_s() -> f64 {
    // SAFETY: as in `peak_rss_mib`.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    if rc != 0 {
        return f64::NAN;
    }
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

/// Busy CPU time of the whole machine so far, all cores (user, nice,
/// system, irq, softirq and steal of the `cpu` line of `/proc/stat`), s.
pub fn machine_busy_s() -> f64 {
    let Some(stat) = read("/proc/stat") else {
        return f64::NAN;
    };
    let Some(line) = stat.lines().find(|l| l.starts_with("cpu ")) else {
        return f64::NAN;
    };
    let v: Vec<f64> = line
        .split_whitespace()
        .skip(1)
        .filter_map(|x| x.parse().ok())
        .collect();
    if v.len() < 8 {
        return f64::NAN;
    }
    // user nice system idle iowait irq softirq steal
    let busy = v[0] + v[1] + v[2] + v[5] + v[6] + v[7];
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if hz <= 0 {
        return f64::NAN;
    }
    busy / hz as f64
}

/// Measures how much CPU other processes (and the hypervisor, as steal)
/// took while this process ran a benchmark: machine busy time minus our
/// own CPU time over the same interval.
pub struct Contention {
    busy0: f64,
    own0: f64,
}

impl Contention {
    pub fn start() -> Self {
        Self {
            busy0: machine_busy_s(),
            own0: own_cpu_s(),
        }
    }

    /// (our CPU seconds, other CPU seconds) since [`Contention::start`].
    pub fn stop(&self) -> (f64, f64) {
        let own = own_cpu_s() - self.own0;
        let other = (machine_busy_s() - self.busy0 - own).max(0.0);
        (own, other)
    }
}
