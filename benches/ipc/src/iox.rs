//! The iceoryx2 side: bench topics, ports, the pinger and the echo.
//!
//! `fortune_interfaces::Ports` opens only the project's own topics and the
//! constructors of `Out`/`In` are private to that crate, so the benchmark
//! declares its two services here in the same style — a [`Topic`] with an
//! explicit [`Qos`], a publish-subscribe service plus an event service of
//! the same name, a publisher paired with a notifier and a subscriber
//! paired with a listener — and waits with `fortune_interfaces::waitset`,
//! `wait` and `Transport::attach`, exactly as the services do.
//!
//! Ping and pong are `bench/ping/<kind>` and `bench/pong/<kind>`: one pair
//! for the fixed `AlertMsg`, one for the `[SegmentMsg]` + `PlanHeader`
//! slice (iceoryx2 ties a service name to one payload type).

use crate::mode::{Mode, PEER_TIMEOUT, Spin};
use anyhow::{Context, Result, bail};
use fortune_interfaces::iceoryx2::port::listener::Listener;
use fortune_interfaces::iceoryx2::port::notifier::Notifier;
use fortune_interfaces::iceoryx2::port::publisher::Publisher;
use fortune_interfaces::iceoryx2::port::subscriber::Subscriber;
use fortune_interfaces::iceoryx2::prelude::*;
use fortune_interfaces::{
    AlertMsg, IpcError, PlanHeader, Qos, SegmentMsg, Topic, Transport, Wake, now_ns,
};

pub type Svc = fortune_interfaces::Ipc;

/// Lossless, one message in flight at a time: a buffer of 2 leaves slack,
/// no history (both ends exist before the first send, see the handshake
/// in `main.rs`), a publisher that waits instead of dropping.
pub const BENCH_QOS: Qos = Qos {
    history: 0,
    buffer: 2,
    max_publishers: 2,
    max_subscribers: 2,
    max_nodes: 4,
    safe_overflow: false,
    initial_slice_len: 1,
};

pub const PING_ALERT: Topic = Topic {
    name: "bench/ping/alert",
    qos: BENCH_QOS,
};
pub const PONG_ALERT: Topic = Topic {
    name: "bench/pong/alert",
    qos: BENCH_QOS,
};
/// Plan topics: the publisher is created with the exact slice length of
/// the run (`initial_max_slice_len`), so no sample is ever reallocated.
pub const PING_PLAN: Topic = Topic {
    name: "bench/ping/plan",
    qos: BENCH_QOS,
};
pub const PONG_PLAN: Topic = Topic {
    name: "bench/pong/plan",
    qos: BENCH_QOS,
};

fn service_name(t: &Topic) -> Result<ServiceName, IpcError> {
    ServiceName::new(t.name).map_err(|e| IpcError::new(t.name, "service name", e))
}

macro_rules! pubsub {
    ($node:expr, $t:expr, $p:ty, $h:ty) => {{
        let t: &Topic = $t;
        let q = &t.qos;
        $node
            .service_builder(&service_name(t)?)
            .publish_subscribe::<$p>()
            .user_header::<$h>()
            .history_size(q.history)
            .subscriber_max_buffer_size(q.buffer)
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .enable_safe_overflow(q.safe_overflow)
            .open_or_create()
            .map_err(|e| IpcError::new(t.name, "open publish-subscribe service", e))?
    }};
}

fn notifier(node: &Node<Svc>, t: &Topic) -> Result<Notifier<Svc>, IpcError> {
    event(node, t)?
        .notifier_builder()
        .create()
        .map_err(|e| IpcError::new(t.name, "create notifier", e))
}

fn listener(node: &Node<Svc>, t: &Topic) -> Result<Listener<Svc>, IpcError> {
    event(node, t)?
        .listener_builder()
        .create()
        .map_err(|e| IpcError::new(t.name, "create listener", e))
}

fn event(
    node: &Node<Svc>,
    t: &Topic,
) -> Result<fortune_interfaces::iceoryx2::service::port_factory::event::PortFactory<Svc>, IpcError>
{
    node.service_builder(&service_name(t)?)
        .event()
        // One event id: a listener drains its counters on every clear, and
        // iceoryx2's default of 256 ids made that drain most of a wake-up's
        // CPU time (perf, issue 14).
        .event_id_max_value(0)
        .max_notifiers(t.qos.max_publishers)
        .max_listeners(t.qos.max_subscribers)
        .max_nodes(t.qos.max_nodes)
        .open_or_create()
        .map_err(|e| IpcError::new(t.name, "open event service", e))
}

/// One side's ports of a run: it publishes on `out` and subscribes to
/// `inp`.
pub struct Ends<
    P: std::fmt::Debug + IceoryxSend + ?Sized + 'static,
    H: std::fmt::Debug + ZeroCopySend,
> {
    pub publisher: Publisher<Svc, P, H>,
    pub notifier: Notifier<Svc>,
    pub subscriber: Subscriber<Svc, P, H>,
    pub listener: Listener<Svc>,
}

pub fn alert_ends(node: &Node<Svc>, out: &Topic, inp: &Topic) -> Result<Ends<AlertMsg, ()>> {
    let publisher = pubsub!(node, out, AlertMsg, ())
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .create()
        .map_err(|e| IpcError::new(out.name, "create publisher", e))?;
    let subscriber = pubsub!(node, inp, AlertMsg, ())
        .subscriber_builder()
        .buffer_size(inp.qos.buffer)
        .create()
        .map_err(|e| IpcError::new(inp.name, "create subscriber", e))?;
    Ok(Ends {
        publisher,
        notifier: notifier(node, out)?,
        subscriber,
        listener: listener(node, inp)?,
    })
}

pub fn plan_ends(
    node: &Node<Svc>,
    out: &Topic,
    inp: &Topic,
    slice_len: usize,
) -> Result<Ends<[SegmentMsg], PlanHeader>> {
    let publisher = pubsub!(node, out, [SegmentMsg], PlanHeader)
        .publisher_builder()
        .initial_max_slice_len(slice_len.max(out.qos.initial_slice_len))
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .create()
        .map_err(|e| IpcError::new(out.name, "create publisher", e))?;
    let subscriber = pubsub!(node, inp, [SegmentMsg], PlanHeader)
        .subscriber_builder()
        .buffer_size(inp.qos.buffer)
        .create()
        .map_err(|e| IpcError::new(inp.name, "create subscriber", e))?;
    Ok(Ends {
        publisher,
        notifier: notifier(node, out)?,
        subscriber,
        listener: listener(node, inp)?,
    })
}

/// Waits for the next sample in one of the three modes.
pub struct Waiter<'a> {
    pub mode: Mode,
    pub spin_ns: u64,
    pub ws: &'a fortune_interfaces::Waiter<Svc>,
    pub listener: &'a Listener<Svc>,
}

impl Waiter<'_> {
    fn clear(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    fn block(&self) -> Result<()> {
        match fortune_interfaces::wait(self.ws, PEER_TIMEOUT)? {
            Wake::Activity => Ok(()),
            Wake::Timeout => bail!(
                "the peer did not answer within {} s",
                PEER_TIMEOUT.as_secs()
            ),
            Wake::Terminate => bail!("interrupted (SIGINT/SIGTERM)"),
        }
    }

    /// `try_recv` until it yields a sample.
    pub fn recv<T>(&self, mut try_recv: impl FnMut() -> Result<Option<T>>) -> Result<T> {
        match self.mode {
            Mode::BusyPoll => {
                let mut spin = Spin::new();
                loop {
                    if let Some(s) = try_recv()? {
                        return Ok(s);
                    }
                    spin.turn()?;
                }
            }
            Mode::SpinBlock => {
                let until = now_ns() + self.spin_ns;
                let mut spin = Spin::new();
                loop {
                    if let Some(s) = try_recv()? {
                        return Ok(s);
                    }
                    if now_ns() >= until {
                        break;
                    }
                    spin.turn()?;
                }
                // Clear stale wake-ups (of samples taken while spinning)
                // before the last look, so a sample arriving in between
                // still wakes the wait.
                loop {
                    self.clear();
                    if let Some(s) = try_recv()? {
                        return Ok(s);
                    }
                    self.block()?;
                }
            }
            Mode::Waitset => loop {
                self.block()?;
                self.clear();
                if let Some(s) = try_recv()? {
                    return Ok(s);
                }
            },
        }
    }
}

/// The measured round trips of one run, ns.
pub struct Measured {
    pub rtt_ns: Vec<u64>,
    pub bytes: usize,
}

/// Termination check between rounds (outside the timed part): the node
/// was created with termination handling, so SIGINT sets a flag instead of
/// killing the process.
fn check_terminate(node: &Node<Svc>, round: usize) -> Result<()> {
    if round % 1024 == 1023 && node.wait(std::time::Duration::ZERO).is_err() {
        bail!("interrupted (SIGINT/SIGTERM)");
    }
    Ok(())
}

fn notify(mode: Mode, n: &Notifier<Svc>, topic: &str) -> Result<()> {
    if mode != Mode::BusyPoll {
        n.notify().map_err(|e| IpcError::new(topic, "notify", e))?;
    }
    Ok(())
}

/// Common run parameters.
#[derive(Clone, Copy, Debug)]
pub struct RunCfg {
    pub mode: Mode,
    pub spin_ns: u64,
    pub warmup: usize,
    pub rounds: usize,
}

impl RunCfg {
    pub fn total(&self) -> usize {
        self.warmup + self.rounds
    }
}

/// Pinger, alert payload. `start` runs once the ports exist (it tells the
/// peer to open its side and waits until it has).
pub fn ping_alert(
    node: &Node<Svc>,
    cfg: RunCfg,
    start: impl FnOnce() -> Result<()>,
    finish: impl FnOnce() -> Result<()>,
) -> Result<Measured> {
    let ends = alert_ends(node, &PING_ALERT, &PONG_ALERT)?;
    let ws = fortune_interfaces::waitset::<Svc>()?;
    let _guard = Svc::attach(&ws, &ends.listener)?;
    let w = Waiter {
        mode: cfg.mode,
        spin_ns: cfg.spin_ns,
        ws: &ws,
        listener: &ends.listener,
    };
    start()?;
    let mut msg = crate::payload::alert_template();
    let mut rtt = Vec::with_capacity(cfg.rounds);
    for round in 0..cfg.total() {
        let seq = round as u64 + 1;
        let t0 = now_ns();
        msg.header.seq = seq;
        msg.header.sent_ns = t0;
        msg.id = seq as u32;
        let s = ends
            .publisher
            .loan_uninit()
            .map_err(|e| IpcError::new(PING_ALERT.name, "loan", e))?;
        s.write_payload(msg)
            .send()
            .map_err(|e| IpcError::new(PING_ALERT.name, "send", e))?;
        notify(cfg.mode, &ends.notifier, PING_ALERT.name)?;
        let pong = w.recv(|| ends.subscriber.receive().context("receive pong"))?;
        let p = pong.payload();
        if p.header.seq != seq || p.id != seq as u32 {
            bail!("pong {} answers ping {seq}", p.header.seq);
        }
        drop(pong);
        let t1 = now_ns();
        if round >= cfg.warmup {
            rtt.push(t1 - t0);
        }
        check_terminate(node, round)?;
    }
    finish()?;
    Ok(Measured {
        rtt_ns: rtt,
        bytes: size_of::<AlertMsg>(),
    })
}

/// Echo, alert payload: answers every ping with a new sample of the same
/// message (read in place, written into a fresh loan).
pub fn echo_alert(
    node: &Node<Svc>,
    cfg: RunCfg,
    ready: impl FnOnce() -> Result<()>,
    finish: impl FnOnce() -> Result<()>,
) -> Result<()> {
    let ends = alert_ends(node, &PONG_ALERT, &PING_ALERT)?;
    let ws = fortune_interfaces::waitset::<Svc>()?;
    let _guard = Svc::attach(&ws, &ends.listener)?;
    let w = Waiter {
        mode: cfg.mode,
        spin_ns: cfg.spin_ns,
        ws: &ws,
        listener: &ends.listener,
    };
    ready()?;
    for round in 0..cfg.total() {
        let ping = w.recv(|| ends.subscriber.receive().context("receive ping"))?;
        let mut m = *ping.payload();
        drop(ping);
        m.header.sender = fortune_interfaces::role::MONITOR;
        let s = ends
            .publisher
            .loan_uninit()
            .map_err(|e| IpcError::new(PONG_ALERT.name, "loan", e))?;
        s.write_payload(m)
            .send()
            .map_err(|e| IpcError::new(PONG_ALERT.name, "send", e))?;
        notify(cfg.mode, &ends.notifier, PONG_ALERT.name)?;
        check_terminate(node, round)?;
    }
    finish()
}

/// Pinger, plan payload: every round loans a slice of `template.len()`
/// segments, writes the whole plan into it and stamps the header.
pub fn ping_plan(
    node: &Node<Svc>,
    cfg: RunCfg,
    template: &mut [SegmentMsg],
    n_uavs: usize,
    start: impl FnOnce() -> Result<()>,
    finish: impl FnOnce() -> Result<()>,
) -> Result<Measured> {
    let n = template.len();
    let ends = plan_ends(node, &PING_PLAN, &PONG_PLAN, n)?;
    let ws = fortune_interfaces::waitset::<Svc>()?;
    let _guard = Svc::attach(&ws, &ends.listener)?;
    let w = Waiter {
        mode: cfg.mode,
        spin_ns: cfg.spin_ns,
        ws: &ws,
        listener: &ends.listener,
    };
    start()?;
    let mut rtt = Vec::with_capacity(cfg.rounds);
    for round in 0..cfg.total() {
        let seq = round as u64 + 1;
        // The round number travels in the last segment too, so the check
        // below sees that the whole slice came back.
        template[n - 1].t0 = seq as f64;
        let t0 = now_ns();
        let mut s = ends
            .publisher
            .loan_slice_uninit(n)
            .map_err(|e| IpcError::new(PING_PLAN.name, "loan", e))?;
        let mut h = crate::payload::plan_header(seq, n_uavs, n);
        h.header.sent_ns = t0;
        *s.user_header_mut() = h;
        s.write_from_slice(template)
            .send()
            .map_err(|e| IpcError::new(PING_PLAN.name, "send", e))?;
        notify(cfg.mode, &ends.notifier, PING_PLAN.name)?;
        let pong = w.recv(|| ends.subscriber.receive().context("receive pong"))?;
        let segs = pong.payload();
        if pong.user_header().header.seq != seq || segs.len() != n || segs[n - 1].t0 != seq as f64 {
            bail!(
                "pong {} ({} segments) answers ping {seq} ({n} segments)",
                pong.user_header().header.seq,
                segs.len()
            );
        }
        drop(pong);
        let t1 = now_ns();
        if round >= cfg.warmup {
            rtt.push(t1 - t0);
        }
        check_terminate(node, round)?;
    }
    finish()?;
    Ok(Measured {
        rtt_ns: rtt,
        bytes: size_of::<PlanHeader>() + size_of_val(template),
    })
}

/// Echo, plan payload: copies the received plan (header and every
/// segment) into a fresh loan of the same length and sends it back.
pub fn echo_plan(
    node: &Node<Svc>,
    cfg: RunCfg,
    slice_len: usize,
    ready: impl FnOnce() -> Result<()>,
    finish: impl FnOnce() -> Result<()>,
) -> Result<()> {
    let ends = plan_ends(node, &PONG_PLAN, &PING_PLAN, slice_len)?;
    let ws = fortune_interfaces::waitset::<Svc>()?;
    let _guard = Svc::attach(&ws, &ends.listener)?;
    let w = Waiter {
        mode: cfg.mode,
        spin_ns: cfg.spin_ns,
        ws: &ws,
        listener: &ends.listener,
    };
    ready()?;
    for round in 0..cfg.total() {
        let ping = w.recv(|| ends.subscriber.receive().context("receive ping"))?;
        let mut s = ends
            .publisher
            .loan_slice_uninit(ping.payload().len())
            .map_err(|e| IpcError::new(PONG_PLAN.name, "loan", e))?;
        let mut h = *ping.user_header();
        h.header.sender = fortune_interfaces::role::MONITOR;
        *s.user_header_mut() = h;
        let s = s.write_from_slice(ping.payload());
        drop(ping);
        s.send()
            .map_err(|e| IpcError::new(PONG_PLAN.name, "send", e))?;
        notify(cfg.mode, &ends.notifier, PONG_PLAN.name)?;
        check_terminate(node, round)?;
    }
    finish()
}
