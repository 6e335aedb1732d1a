//! The baseline: a `UnixStream` pair between the same two processes,
//! carrying the same messages postcard-encoded, each frame a 4-byte
//! little-endian length and the postcard bytes.
//!
//! Both sides pay what a real consumer pays: the sender encodes the
//! message into its frame buffer every round, the receiver decodes the
//! frame into owned messages (postcard has varints, so there is no reading
//! in place). The echo decodes the ping and encodes its pong from the
//! decoded value.

use crate::iox::{Measured, RunCfg};
use crate::mode::{Mode, PEER_TIMEOUT, Spin};
use crate::payload::{AlertFrame, PlanFrame, PlanFrameRef, SegW};
use anyhow::{Context, Result, bail};
use fortune_interfaces::{SegmentMsg, now_ns};
use std::io::{ErrorKind, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::net::UnixStream;

/// Upper bound of a postcard frame: 4-byte prefix, a header of at most
/// 256 bytes, at most 96 bytes a segment (4 varint u32 ≤ 5 bytes each,
/// 9 f64 of 8 bytes).
pub fn frame_capacity(segments: usize) -> usize {
    4 + 256 + 96 * segments
}

pub struct Conn {
    sock: UnixStream,
    mode: Mode,
    spin_ns: u64,
    rbuf: Vec<u8>,
    filled: usize,
    consumed: usize,
    pub wbuf: Vec<u8>,
}

impl Conn {
    pub fn new(sock: UnixStream) -> Self {
        Self {
            sock,
            mode: Mode::Waitset,
            spin_ns: 0,
            rbuf: Vec::new(),
            filled: 0,
            consumed: 0,
            wbuf: Vec::new(),
        }
    }

    /// Prepare for a run: socket flags of `mode`, buffers for frames of
    /// up to `segments` segments (allocated here, not in the timed loop).
    pub fn prepare(&mut self, mode: Mode, spin_ns: u64, segments: usize) -> Result<()> {
        self.mode = mode;
        self.spin_ns = spin_ns;
        let blocking = mode == Mode::Waitset;
        self.sock
            .set_nonblocking(!blocking)
            .context("setting the socket (non)blocking")?;
        self.sock.set_read_timeout(Some(PEER_TIMEOUT))?;
        self.sock.set_write_timeout(Some(PEER_TIMEOUT))?;
        let cap = frame_capacity(segments);
        self.rbuf.resize(cap.max(self.rbuf.len()), 0);
        self.wbuf.resize(cap.max(self.wbuf.len()), 0);
        self.filled = 0;
        self.consumed = 0;
        Ok(())
    }

    fn poll(&self, events: libc::c_short) -> Result<()> {
        loop {
            let mut p = libc::pollfd {
                fd: self.sock.as_raw_fd(),
                events,
                revents: 0,
            };
            // SAFETY: one valid pollfd.
            let rc = unsafe { libc::poll(&mut p, 1, PEER_TIMEOUT.as_millis() as libc::c_int) };
            if rc > 0 {
                return Ok(());
            }
            if rc == 0 {
                bail!(
                    "the peer did not answer within {} s",
                    PEER_TIMEOUT.as_secs()
                );
            }
            let e = std::io::Error::last_os_error();
            if e.kind() != ErrorKind::Interrupted {
                return Err(e).context("poll(2) on the socket");
            }
        }
    }

    /// What to do on WouldBlock: spin (busy_poll; spin_block within its
    /// spin budget) or poll(2).
    fn would_block(&self, events: libc::c_short, spin: &mut Spin, until: u64) -> Result<()> {
        match self.mode {
            Mode::BusyPoll => spin.turn(),
            Mode::SpinBlock if now_ns() < until => spin.turn(),
            Mode::SpinBlock => self.poll(events),
            Mode::Waitset => bail!(
                "the peer did not answer within {} s",
                PEER_TIMEOUT.as_secs()
            ),
        }
    }

    /// Read at least one more byte into the receive buffer.
    fn read_more(&mut self) -> Result<()> {
        if self.filled == self.rbuf.len() {
            let n = self.rbuf.len().max(4096) * 2;
            self.rbuf.resize(n, 0);
        }
        let mut spin = Spin::new();
        let until = now_ns() + self.spin_ns;
        loop {
            match self.sock.read(&mut self.rbuf[self.filled..]) {
                Ok(0) => bail!("the peer closed the socket"),
                Ok(k) => {
                    self.filled += k;
                    return Ok(());
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::TimedOut => {
                    self.would_block(libc::POLLIN, &mut spin, until)?
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e).context("reading the socket"),
            }
        }
    }

    /// The body of the next frame (valid until the next call).
    pub fn recv_frame(&mut self) -> Result<&[u8]> {
        if self.consumed > 0 {
            self.rbuf.copy_within(self.consumed..self.filled, 0);
            self.filled -= self.consumed;
            self.consumed = 0;
        }
        while self.filled < 4 {
            self.read_more()?;
        }
        let len = u32::from_le_bytes(self.rbuf[..4].try_into().unwrap()) as usize;
        if len > (1 << 30) {
            bail!("frame of {len} bytes: the stream is out of step");
        }
        if self.rbuf.len() < 4 + len {
            self.rbuf.resize(4 + len, 0);
        }
        while self.filled < 4 + len {
            self.read_more()?;
        }
        self.consumed = 4 + len;
        Ok(&self.rbuf[4..4 + len])
    }

    /// Encode `v` as the frame in the send buffer; returns the frame length.
    pub fn encode<T: serde::Serialize>(&mut self, v: &T) -> Result<usize> {
        let len = match postcard::to_slice(v, &mut self.wbuf[4..]) {
            Ok(b) => b.len(),
            Err(postcard::Error::SerializeBufferFull) => {
                let bytes = postcard::to_stdvec(v).context("postcard encode")?;
                self.wbuf.resize(4 + bytes.len(), 0);
                self.wbuf[4..].copy_from_slice(&bytes);
                bytes.len()
            }
            Err(e) => return Err(e).context("postcard encode"),
        };
        self.wbuf[..4].copy_from_slice(&(len as u32).to_le_bytes());
        Ok(4 + len)
    }

    /// Send the first `len` bytes of the send buffer.
    pub fn send(&mut self, len: usize) -> Result<()> {
        let mut off = 0;
        let mut spin = Spin::new();
        let mut until = now_ns() + self.spin_ns;
        while off < len {
            match self.sock.write(&self.wbuf[off..len]) {
                Ok(0) => bail!("the peer closed the socket"),
                Ok(k) => {
                    off += k;
                    until = now_ns() + self.spin_ns;
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::TimedOut => {
                    self.would_block(libc::POLLOUT, &mut spin, until)?
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e).context("writing the socket"),
            }
        }
        Ok(())
    }

    /// Termination check between rounds (the UDS loops do not go through
    /// an iceoryx2 wait, which would see SIGINT).
    pub fn check_terminate(
        node: &fortune_interfaces::iceoryx2::prelude::Node<crate::iox::Svc>,
        round: usize,
    ) -> Result<()> {
        if round % 1024 == 1023 && node.wait(std::time::Duration::ZERO).is_err() {
            bail!("interrupted (SIGINT/SIGTERM)");
        }
        Ok(())
    }
}

type Node = fortune_interfaces::iceoryx2::prelude::Node<crate::iox::Svc>;

pub fn ping_alert(
    node: &Node,
    conn: &mut Conn,
    cfg: RunCfg,
    start: impl FnOnce() -> Result<()>,
    finish: impl FnOnce() -> Result<()>,
) -> Result<Measured> {
    conn.prepare(cfg.mode, cfg.spin_ns, 0)?;
    start()?;
    let mut msg = crate::payload::alert_template();
    let mut rtt = Vec::with_capacity(cfg.rounds);
    let mut bytes = 0;
    for round in 0..cfg.total() {
        let seq = round as u64 + 1;
        let t0 = now_ns();
        msg.header.seq = seq;
        msg.header.sent_ns = t0;
        msg.id = seq as u32;
        let len = conn.encode(&AlertFrame(msg))?;
        conn.send(len)?;
        let AlertFrame(p) = postcard::from_bytes(conn.recv_frame()?).context("decode pong")?;
        if p.header.seq != seq || p.id != seq as u32 {
            bail!("pong {} answers ping {seq}", p.header.seq);
        }
        let t1 = now_ns();
        if round >= cfg.warmup {
            rtt.push(t1 - t0);
            bytes = bytes.max(len);
        }
        Conn::check_terminate(node, round)?;
    }
    finish()?;
    Ok(Measured { rtt_ns: rtt, bytes })
}

pub fn echo_alert(
    node: &Node,
    conn: &mut Conn,
    cfg: RunCfg,
    ready: impl FnOnce() -> Result<()>,
    finish: impl FnOnce() -> Result<()>,
) -> Result<()> {
    conn.prepare(cfg.mode, cfg.spin_ns, 0)?;
    ready()?;
    for round in 0..cfg.total() {
        let AlertFrame(mut m) = postcard::from_bytes(conn.recv_frame()?).context("decode ping")?;
        m.header.sender = fortune_interfaces::role::MONITOR;
        let len = conn.encode(&AlertFrame(m))?;
        conn.send(len)?;
        Conn::check_terminate(node, round)?;
    }
    finish()
}

pub fn ping_plan(
    node: &Node,
    conn: &mut Conn,
    cfg: RunCfg,
    template: &[SegmentMsg],
    n_uavs: usize,
    start: impl FnOnce() -> Result<()>,
    finish: impl FnOnce() -> Result<()>,
) -> Result<Measured> {
    let n = template.len();
    let mut segs: Vec<SegW> = template.iter().map(|s| SegW(*s)).collect();
    conn.prepare(cfg.mode, cfg.spin_ns, n)?;
    start()?;
    let mut rtt = Vec::with_capacity(cfg.rounds);
    let mut bytes = 0;
    for round in 0..cfg.total() {
        let seq = round as u64 + 1;
        segs[n - 1].0.t0 = seq as f64;
        let t0 = now_ns();
        let mut header = crate::payload::plan_header(seq, n_uavs, n);
        header.header.sent_ns = t0;
        let len = conn.encode(&PlanFrameRef {
            header,
            segments: &segs,
        })?;
        conn.send(len)?;
        let back: PlanFrame = postcard::from_bytes(conn.recv_frame()?).context("decode pong")?;
        if back.header.header.seq != seq
            || back.segments.len() != n
            || back.segments[n - 1].0.t0 != seq as f64
        {
            bail!(
                "pong {} ({} segments) answers ping {seq} ({n} segments)",
                back.header.header.seq,
                back.segments.len()
            );
        }
        drop(back);
        let t1 = now_ns();
        if round >= cfg.warmup {
            rtt.push(t1 - t0);
            bytes = bytes.max(len);
        }
        Conn::check_terminate(node, round)?;
    }
    finish()?;
    Ok(Measured { rtt_ns: rtt, bytes })
}

pub fn echo_plan(
    node: &Node,
    conn: &mut Conn,
    cfg: RunCfg,
    segments: usize,
    ready: impl FnOnce() -> Result<()>,
    finish: impl FnOnce() -> Result<()>,
) -> Result<()> {
    conn.prepare(cfg.mode, cfg.spin_ns, segments)?;
    ready()?;
    for round in 0..cfg.total() {
        let mut ping: PlanFrame =
            postcard::from_bytes(conn.recv_frame()?).context("decode ping")?;
        ping.header.header.sender = fortune_interfaces::role::MONITOR;
        let len = conn.encode(&PlanFrameRef {
            header: ping.header,
            segments: &ping.segments,
        })?;
        conn.send(len)?;
        Conn::check_terminate(node, round)?;
    }
    finish()
}
