//! The two loops of a bridge: out (local deployment → zenoh) on the
//! calling thread, blocking on the topics' listeners; in (zenoh → local
//! deployment) on a thread of its own, blocking on the zenoh subscriber.
//! Each loop has its own iceoryx2 node, made on its own thread.

use crate::codec::{self, LocalIn, LocalOut};
use crate::{ROUTES, Side, Way, inbound_keys, route_of_key};
use fortune_interfaces::{Deployment, Header, Ipc, IpcError, Ports, Transport, Wake};
use fortune_wire::gate::Gate;
use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

#[derive(Debug, thiserror::Error)]
pub enum ForwardError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("zenoh: {what}: {why}")]
    Zenoh { what: &'static str, why: String },
    #[error("the inbound loop stopped: {0}")]
    Inbound(String),
}

fn zerr(what: &'static str) -> impl Fn(zenoh::Error) -> ForwardError {
    move |e| ForwardError::Zenoh {
        what,
        why: e.to_string(),
    }
}

/// Counts of one bridge, for its report and its log.
#[derive(Debug, Default)]
pub struct Counts {
    /// Messages read locally and put on the network.
    pub sent: AtomicU64,
    /// Messages from the network republished locally.
    pub received: AtomicU64,
    /// Messages from the network not taken (undecodable, another schema,
    /// a replayed sequence number).
    pub refused: AtomicU64,
    /// Messages not forwarded because this bridge already carried them.
    pub echoes: AtomicU64,
}

impl Counts {
    pub fn json(&self) -> String {
        format!(
            r#"{{"sent":{},"received":{},"refused":{},"echoes":{}}}"#,
            self.sent.load(Ordering::Relaxed),
            self.received.load(Ordering::Relaxed),
            self.refused.load(Ordering::Relaxed),
            self.echoes.load(Ordering::Relaxed)
        )
    }
}

/// Messages of a two-way topic this bridge has carried, by their sender's
/// sequence: a message heard back (the station returns a field alert to
/// every field host) is not carried again, so nothing loops. Bounded: the
/// oldest are forgotten first, long after any echo could come back.
#[derive(Debug, Default)]
pub struct Carried {
    set: HashSet<(u32, u32, u32, u64)>,
    order: VecDeque<(u32, u32, u32, u64)>,
}

const CARRIED_MAX: usize = 1 << 16;

impl Carried {
    /// `true` the first time this message is seen.
    pub fn first(&mut self, h: &Header) -> bool {
        let k = (h.sender, h.instance, h.port, h.seq);
        if !self.set.insert(k) {
            return false;
        }
        self.order.push_back(k);
        if self.order.len() > CARRIED_MAX
            && let Some(old) = self.order.pop_front()
        {
            self.set.remove(&old);
        }
        true
    }
}

/// Run both loops until a termination signal (or `stop`) ends them.
/// `ready` is called once both are subscribed on both sides.
pub fn run(
    side: Side,
    dep: &Deployment,
    session: &zenoh::Session,
    stop: Arc<AtomicBool>,
    counts: Arc<Counts>,
    ready: impl FnOnce(),
) -> Result<(), ForwardError> {
    let shared = Arc::new(Shared {
        side,
        dep: dep.clone(),
        session: session.clone(),
        stop,
        counts,
        carried: Mutex::new(Carried::default()),
    });
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), String>>();
    let inbound = {
        let shared = shared.clone();
        std::thread::Builder::new()
            .name("bridge-in".into())
            .spawn(move || {
                let r = inbound(&shared, &ready_tx);
                if let Err(e) = &r {
                    let _ = ready_tx.send(Err(e.to_string()));
                }
                // The out loop ends with this one.
                shared.stop.store(true, Ordering::Relaxed);
                r
            })
            .map_err(|e| ForwardError::Inbound(e.to_string()))?
    };
    let r = outbound(&shared, ready_rx, ready);
    shared.stop.store(true, Ordering::Relaxed);
    let inr = inbound
        .join()
        .map_err(|_| ForwardError::Inbound("it panicked".into()))?;
    r.and(inr)
}

/// What both loops of one bridge use.
struct Shared {
    side: Side,
    dep: Deployment,
    session: zenoh::Session,
    stop: Arc<AtomicBool>,
    counts: Arc<Counts>,
    carried: Mutex<Carried>,
}

fn outbound(
    sh: &Shared,
    ready_rx: std::sync::mpsc::Receiver<Result<(), String>>,
    ready: impl FnOnce(),
) -> Result<(), ForwardError> {
    let side = sh.side;
    let node = sh.dep.node::<Ipc>("bridge-out")?;
    let ports = Ports::new(&node, 0);
    let toward = match side {
        Side::Station => Side::Field,
        Side::Field => Side::Station,
    };
    let mut lanes: Vec<(
        Box<dyn LocalIn<Ipc> + '_>,
        zenoh::pubsub::Publisher<'_>,
        bool,
    )> = Vec::new();
    for r in ROUTES.iter().filter(|r| r.sends(side)) {
        let publisher = sh
            .session
            .declare_publisher(r.key(toward))
            // A lossless topic slows its sender down rather than drop; a
            // snapshot (state, plan) may lose an old one to a newer.
            .congestion_control(if r.topic.qos.safe_overflow {
                CongestionControl::Drop
            } else {
                CongestionControl::Block
            })
            .express(true)
            .wait()
            .map_err(zerr("declare publisher"))?;
        lanes.push((
            codec::local_in(&ports, &r.topic)?,
            publisher,
            r.way == Way::Both,
        ));
    }
    let ws = fortune_interfaces::waitset::<Ipc>()?;
    let _guards = lanes
        .iter()
        .map(|(l, _, _)| Ipc::attach(&ws, l.listener()))
        .collect::<Result<Vec<_>, _>>()?;
    match ready_rx.recv() {
        Ok(Ok(())) => ready(),
        Ok(Err(e)) => return Err(ForwardError::Inbound(e)),
        Err(_) => return Err(ForwardError::Inbound("it ended before it was ready".into())),
    }
    let mut first = true;
    loop {
        if sh.stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        // Drain once before the first wait: the topics' histories.
        if !std::mem::take(&mut first)
            && fortune_interfaces::wait(&ws, Duration::from_millis(100))? == Wake::Terminate
        {
            return Ok(());
        }
        for (lane, publisher, both) in &lanes {
            lane.clear();
            while let Some(o) = fortune_wire::service::received(lane.next()) {
                if *both
                    && !sh
                        .carried
                        .lock()
                        .map(|mut c| c.first(&o.header))
                        .unwrap_or(true)
                {
                    sh.counts.echoes.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                publisher.put(o.bytes).wait().map_err(zerr("put"))?;
                sh.counts.sent.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

fn inbound(
    sh: &Shared,
    ready: &std::sync::mpsc::Sender<Result<(), String>>,
) -> Result<(), ForwardError> {
    let side = sh.side;
    let node = sh.dep.node::<Ipc>("bridge-in")?;
    let ports = Ports::new(&node, 0);
    let mut outs: HashMap<&'static str, (Box<dyn LocalOut + '_>, Gate, bool)> = HashMap::new();
    for r in ROUTES.iter().filter(|r| r.receives(side)) {
        outs.insert(
            r.topic.name,
            (
                codec::local_out(&ports, &r.topic)?,
                Gate::new(r.topic.name),
                r.way == Way::Both,
            ),
        );
    }
    let sub = sh
        .session
        .declare_subscriber(inbound_keys(side))
        // Lossless topics: a full queue holds the network back, it does
        // not drop (the alerts topic's buffer is 16 384).
        .with(zenoh::handlers::FifoChannel::new(16_384))
        .wait()
        .map_err(zerr("declare subscriber"))?;
    let _ = ready.send(Ok(()));
    let mut connected_at = Instant::now();
    loop {
        if sh.stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        if connected_at.elapsed() >= Duration::from_millis(100) {
            // A restarted receiver on this host gets its connections.
            connected_at = Instant::now();
            for (out, _, _) in outs.values() {
                out.update_connections();
            }
        }
        let sample = match sub.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(s)) => s,
            Ok(None) => continue,
            Err(e) => return Err(ForwardError::Inbound(format!("zenoh subscriber: {e}"))),
        };
        let key = sample.key_expr().as_str();
        let Some(route) = route_of_key(side, key) else {
            sh.counts.refused.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(key, "a key of no route: refused");
            continue;
        };
        let Some((out, gate, both)) = outs.get_mut(route.topic.name) else {
            continue;
        };
        let bytes = sample.payload().to_bytes();
        let header = match out.peek(&bytes) {
            Ok(h) => h,
            Err(e) => {
                let n = sh.counts.refused.fetch_add(1, Ordering::Relaxed) + 1;
                if n.is_power_of_two() {
                    tracing::warn!(refused = n, "{e}: refused");
                }
                continue;
            }
        };
        // A field bridge remembers what came down so that it does not
        // send it back up, and drops its own alerts coming back. The
        // station remembers nothing here: what a field host sent goes on
        // down to every other field host.
        if *both
            && side == Side::Field
            && !sh
                .carried
                .lock()
                .map(|mut c| c.first(&header))
                .unwrap_or(true)
        {
            sh.counts.echoes.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        // The same schema and replay checks as every receiver: a message
        // of another build, or one heard twice (a restarted station bridge
        // forwards the topics' histories again), is not republished.
        if !gate.admit(&header, || Ok(())) {
            sh.counts.refused.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        match out.publish(&bytes) {
            Ok(_) => {
                sh.counts.received.fetch_add(1, Ordering::Relaxed);
            }
            Err(codec::PublishError::Ipc(e)) => return Err(e.into()),
            Err(e) => {
                sh.counts.refused.fetch_add(1, Ordering::Relaxed);
                tracing::warn!("{e}: refused");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_is_carried_once_and_old_ones_are_forgotten() {
        let mut c = Carried::default();
        let h = |seq| Header {
            sender: 5,
            instance: 9,
            port: 1,
            seq,
            ..Default::default()
        };
        assert!(c.first(&h(1)));
        assert!(!c.first(&h(1)));
        assert!(c.first(&Header { port: 2, ..h(1) }));
        for s in 2..(CARRIED_MAX as u64 + 3) {
            assert!(c.first(&h(s)));
        }
        assert!(c.set.len() <= CARRIED_MAX);
        assert!(c.first(&h(1)), "the oldest is forgotten");
    }
}
