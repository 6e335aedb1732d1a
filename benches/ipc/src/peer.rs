//! The echo peer: this binary re-executed with the hidden `__echo`
//! subcommand, and the line-based control socket between the two.
//!
//! The parent hands the child two sockets of `UnixStream::pair()` as fds
//! 3 (the UDS data stream) and 4 (control). The child dies with its parent
//! (`prctl(PR_SET_PDEATHSIG, SIGKILL)`, set between fork and exec) and
//! also ends when the control socket closes.
//!
//! Control protocol, one line each:
//!
//! ```text
//! parent: run <transport> <mode> <payload> <segments> <warmup> <rounds> <spin_ns>
//! child:  ready | error <message>     (its ports exist / the socket is set)
//!         ... warmup + rounds ping-pongs ...
//! parent: end
//! child:  done | error <message>      (after dropping its ports)
//! parent: quit                        (or closes the socket)
//! ```

use crate::iox::{self, RunCfg, Svc};
use crate::mode::{Mode, TransportKind};
use crate::payload::Payload;
use crate::uds::{self, Conn};
use anyhow::{Context, Result, bail};
use fortune_interfaces::Deployment;
use std::cell::RefCell;
use std::io::{BufRead, BufReader, Write};
use std::os::fd::{AsRawFd, FromRawFd};
use std::os::unix::net::UnixStream;
use std::os::unix::process::CommandExt;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

pub const ECHO_CMD: &str = "__echo";
const DATA_FD: i32 = 3;
const CTL_FD: i32 = 4;
/// Setting up ports for a plan run allocates the shared memory; generous.
const CTL_TIMEOUT: Duration = Duration::from_secs(60);

/// The control socket, usable through `&self` from several closures.
pub struct Ctl {
    w: UnixStream,
    r: RefCell<BufReader<UnixStream>>,
}

impl Ctl {
    pub fn new(s: UnixStream) -> Result<Self> {
        s.set_read_timeout(Some(CTL_TIMEOUT))?;
        let r = s.try_clone().context("cloning the control socket")?;
        Ok(Self {
            w: s,
            r: RefCell::new(BufReader::new(r)),
        })
    }

    pub fn send(&self, line: &str) -> Result<()> {
        (&self.w)
            .write_all(format!("{line}\n").as_bytes())
            .context("writing to the peer's control socket")
    }

    /// The next line; `None` at end of stream.
    pub fn line(&self) -> Result<Option<String>> {
        let mut s = String::new();
        let n = self
            .r
            .borrow_mut()
            .read_line(&mut s)
            .context("reading the peer's control socket")?;
        Ok((n > 0).then(|| s.trim_end().to_string()))
    }

    pub fn expect(&self, want: &str) -> Result<()> {
        match self.line()? {
            Some(l) if l == want => Ok(()),
            Some(l) => match l.strip_prefix("error ") {
                Some(msg) => bail!("the echo peer failed: {msg}"),
                None => bail!("the echo peer said {l:?}, expected {want:?}"),
            },
            None => bail!("the echo peer exited (expected {want:?})"),
        }
    }

    /// After a failure: what the peer reported, if it did within `wait`.
    pub fn peer_error(&self, wait: Duration) -> Option<String> {
        let _ = self.w.set_read_timeout(Some(wait));
        let l = self.line().ok().flatten()?;
        l.strip_prefix("error ").map(str::to_string)
    }
}

/// The running echo process. Dropping it closes the control socket and
/// reaps the child (killing it after 3 s).
pub struct Peer {
    pub ctl: Option<Ctl>,
    pub data: Option<Conn>,
    child: Child,
}

impl Peer {
    /// Start the echo peer; `cpu`: pin it to that CPU.
    pub fn spawn(deployment: &Deployment, cpu: Option<usize>) -> Result<Peer> {
        let (data_a, data_b) = UnixStream::pair().context("creating the data socket pair")?;
        let (ctl_a, ctl_b) = UnixStream::pair().context("creating the control socket pair")?;
        let exe = std::env::current_exe().context("locating this executable")?;
        let (db, cb) = (data_b.as_raw_fd(), ctl_b.as_raw_fd());
        let mut cmd = Command::new(exe);
        cmd.arg(ECHO_CMD)
            .arg("--deployment")
            .arg(deployment.name())
            .arg("--parent")
            .arg(std::process::id().to_string());
        if let Some(c) = cpu {
            cmd.arg("--cpu").arg(c.to_string());
        }
        // SAFETY: only async-signal-safe calls (fcntl, dup2, prctl) between
        // fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                // Move both ends above 10 first, so dup2 onto 3 and 4 cannot
                // clobber the other one; dup2 clears FD_CLOEXEC on 3 and 4.
                let d = libc::fcntl(db, libc::F_DUPFD_CLOEXEC, 10);
                let c = libc::fcntl(cb, libc::F_DUPFD_CLOEXEC, 10);
                if d < 0
                    || c < 0
                    || libc::dup2(d, DATA_FD) < 0
                    || libc::dup2(c, CTL_FD) < 0
                    || libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0
                {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd.spawn().context("starting the echo peer")?;
        drop(data_b);
        drop(ctl_b);
        let ctl = Ctl::new(ctl_a)?;
        ctl.expect("hello")?;
        Ok(Peer {
            ctl: Some(ctl),
            data: Some(Conn::new(data_a)),
            child,
        })
    }

    pub fn ctl(&self) -> &Ctl {
        self.ctl.as_ref().expect("control socket open")
    }

    /// Ask the peer to quit and wait for it.
    pub fn quit(mut self) -> Result<()> {
        if let Some(c) = self.ctl.take() {
            let _ = c.send("quit");
        }
        self.data.take();
        let st = self.reap()?;
        if !st.success() {
            bail!("the echo peer exited with {st}");
        }
        Ok(())
    }

    fn reap(&mut self) -> Result<std::process::ExitStatus> {
        let t = Instant::now();
        loop {
            if let Some(st) = self.child.try_wait()? {
                return Ok(st);
            }
            if t.elapsed() > Duration::from_secs(3) {
                let _ = self.child.kill();
                return Ok(self.child.wait()?);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.ctl.take();
        self.data.take();
        let _ = self.reap();
    }
}

/// Pin the calling process to one CPU (`sched_setaffinity`).
pub fn pin_to_cpu(cpu: usize) -> Result<()> {
    if cpu >= libc::CPU_SETSIZE as usize {
        bail!("CPU {cpu} is out of range");
    }
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET stays in range.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error())
                .with_context(|| format!("pinning to CPU {cpu}"));
        }
    }
    Ok(())
}

/// `run ...` line for one measurement.
pub fn run_line(
    t: TransportKind,
    mode: Mode,
    payload: Payload,
    segments: usize,
    cfg: &RunCfg,
) -> String {
    format!(
        "run {} {} {} {segments} {} {} {}",
        t.name(),
        mode.name(),
        payload.name(),
        cfg.warmup,
        cfg.rounds,
        cfg.spin_ns
    )
}

struct RunCmd {
    transport: TransportKind,
    mode: Mode,
    payload: Payload,
    segments: usize,
    cfg: RunCfg,
}

fn parse_run(line: &str) -> Result<RunCmd> {
    let f: Vec<&str> = line.split_whitespace().collect();
    if f.len() != 8 || f[0] != "run" {
        bail!("bad control line {line:?}");
    }
    let transport = TransportKind::parse(f[1]).context("bad transport")?;
    let mode = Mode::parse(f[2]).context("bad mode")?;
    let payload = Payload::parse(f[3]).context("bad payload")?;
    let num = |s: &str| {
        s.parse::<u64>()
            .with_context(|| format!("bad number {s:?}"))
    };
    Ok(RunCmd {
        transport,
        mode,
        payload,
        segments: num(f[4])? as usize,
        cfg: RunCfg {
            mode,
            warmup: num(f[5])? as usize,
            rounds: num(f[6])? as usize,
            spin_ns: num(f[7])?,
        },
    })
}

/// The hidden `__echo` subcommand.
pub fn echo_main(args: &[String]) -> Result<()> {
    let mut deployment = None;
    let mut parent = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--deployment" => deployment = it.next().cloned(),
            "--parent" => parent = it.next().and_then(|p| p.parse::<i32>().ok()),
            "--cpu" => {
                let c = it.next().and_then(|c| c.parse::<usize>().ok());
                pin_to_cpu(c.context("--cpu needs a CPU number")?)?;
            }
            other => bail!("{ECHO_CMD}: unexpected argument {other:?} (internal subcommand)"),
        }
    }
    let deployment = Deployment::new(&deployment.context("--deployment is missing")?)?;
    // The parent may have died before PR_SET_PDEATHSIG took effect.
    // SAFETY: getppid cannot fail.
    if let Some(p) = parent
        && unsafe { libc::getppid() } != p
    {
        bail!("the parent process {p} is gone");
    }
    // SAFETY: the parent passed these descriptors (see `Peer::spawn`); we
    // own them from here on.
    let (data, ctl) = unsafe {
        (
            UnixStream::from_raw_fd(DATA_FD),
            UnixStream::from_raw_fd(CTL_FD),
        )
    };
    let ctl = Ctl::new(ctl)?;
    // No deadline for the next command: the parent may spend a while on
    // other runs (the child is killed with it anyway).
    ctl.w.set_read_timeout(None)?;
    let node = deployment.node::<Svc>("bench-echo")?;
    let mut conn = Conn::new(data);
    ctl.send("hello")?;
    while let Some(line) = ctl.line()? {
        if line == "quit" {
            break;
        }
        let r = (|| -> Result<()> {
            let cmd = parse_run(&line)?;
            let ready = || ctl.send("ready");
            let finish = || ctl.expect("end");
            match (cmd.transport, cmd.payload) {
                (TransportKind::Iceoryx2, Payload::Alert) => {
                    iox::echo_alert(&node, cmd.cfg, ready, finish)
                }
                (TransportKind::Iceoryx2, _) => {
                    iox::echo_plan(&node, cmd.cfg, cmd.segments, ready, finish)
                }
                (TransportKind::Uds, Payload::Alert) => {
                    uds::echo_alert(&node, &mut conn, cmd.cfg, ready, finish)
                }
                (TransportKind::Uds, _) => {
                    uds::echo_plan(&node, &mut conn, cmd.cfg, cmd.segments, ready, finish)
                }
            }
            .with_context(|| {
                format!(
                    "{} {} {}",
                    cmd.transport.name(),
                    cmd.mode.name(),
                    cmd.payload.name()
                )
            })
        })();
        match r {
            Ok(()) => ctl.send("done")?,
            Err(e) => {
                let msg = format!("{e:#}").replace('\n', " ");
                let _ = ctl.send(&format!("error {msg}"));
                return Err(e);
            }
        }
    }
    Ok(())
}
