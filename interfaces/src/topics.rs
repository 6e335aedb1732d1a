//! Service names and their quality of service, fixed here for every
//! participant: iceoryx2 refuses to open a service with other capacities
//! than it was created with, so one table is the only safe place for them.
//!
//! Every topic is a publish-subscribe service plus an event service of the
//! same name: a publisher notifies after each send, a subscriber blocks on
//! the event's listener (WaitSet), never busy-polls at idle.

use crate::msg::*;
use crate::{Header, IpcError, now_ns};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use std::fmt::Debug;

/// Capacities of one topic. Lossless topics run without safe overflow and
/// with a publisher that retries until delivered, so a full subscriber
/// queue slows the sender down instead of dropping a message; snapshot
/// topics (state, plans) overwrite the oldest sample and keep the latest in
/// the history for late joiners.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    pub history: usize,
    pub buffer: usize,
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub max_nodes: usize,
    /// `true`: overwrite the oldest unread sample (lossy, snapshots only).
    pub safe_overflow: bool,
    /// Initial slice length of slice topics (grows by powers of two).
    pub initial_slice_len: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Topic {
    pub name: &'static str,
    pub qos: Qos,
}

/// Nodes per deployment: 4 services, injector, monitor, supervisor, plus
/// restarted instances until their dead predecessors are cleaned, plus
/// benchmark and test peers.
pub const MAX_NODES: usize = 32;

const LOSSLESS: Qos = Qos {
    history: 0,
    buffer: 64,
    max_publishers: 4,
    max_subscribers: 6,
    max_nodes: MAX_NODES,
    safe_overflow: false,
    initial_slice_len: 1,
};

const SNAPSHOT: Qos = Qos {
    history: 1,
    buffer: 2,
    max_publishers: 4,
    max_subscribers: 8,
    max_nodes: MAX_NODES,
    safe_overflow: true,
    initial_slice_len: 1,
};

/// Type-III alerts (injector → adjuster, fleet, planner, monitor, and a
/// fuzzer that replays them). The buffer holds
/// a 10 000-alert burst without back-pressure.
///
/// The history of this topic and of [`DECISIONS`], [`UPDATES`] and
/// [`UPDATE_ROUTES`] hands what a restarted fleet or adjuster missed while
/// it was down to its new instance (10 s at 100 alerts/s; a restart takes
/// well under one): the fleet then records every decision taken meanwhile,
/// the adjuster decides every alert sent meanwhile. Receivers already
/// take a message they have acted on as a repeat.
pub const ALERTS: Topic = Topic {
    name: "fortune/alerts",
    qos: Qos {
        history: 1_024,
        buffer: 16_384,
        max_subscribers: 5,
        ..LOSSLESS
    },
};

/// Alert decisions (adjuster → injector, fleet, planner, monitor,
/// supervisor, and a fuzzer that replays them).
pub const DECISIONS: Topic = Topic {
    name: "fortune/decisions",
    qos: Qos {
        history: 1_024,
        buffer: 16_384,
        max_subscribers: 6,
        ..LOSSLESS
    },
};

/// Fleet state at every slot boundary (fleet → all). Sized for 200 UAVs.
pub const FLEET_STATE: Topic = Topic {
    name: "fortune/fleet/state",
    qos: Qos {
        buffer: 4,
        initial_slice_len: 256,
        ..SNAPSHOT
    },
};

/// Type-II windows (forecast → planner, adjuster, monitor).
pub const WINDOWS: Topic = Topic {
    name: "fortune/forecast/windows",
    qos: Qos {
        initial_slice_len: 256,
        ..SNAPSHOT
    },
};

/// Offline plan revisions, all UAVs' segments (planner → adjuster, fleet,
/// monitor). 200 UAVs × ~80 segments fit the initial slice.
pub const PLAN: Topic = Topic {
    name: "fortune/plan/segments",
    qos: Qos {
        initial_slice_len: 16_384,
        ..SNAPSHOT
    },
};

/// The routes of each plan revision (planner → adjuster, fleet): the
/// visits the segments on [`PLAN`] fly.
pub const ROUTES: Topic = Topic {
    name: "fortune/plan/routes",
    qos: Qos {
        initial_slice_len: 4_096,
        ..SNAPSHOT
    },
};

/// Closed-loop re-plans of what is not yet flown (planner → adjuster,
/// fleet), one per re-plan boundary, adopted there. Lossless: the adjuster
/// and the fleet wait for the re-plan of a boundary that is due one, and
/// a dropped one would stop the mission. The history hands the latest
/// ones to a restarted fleet: the planner re-plans boundary b only after
/// the boundary before it is decided, which waits for the fleet, so a
/// fleet that died at any boundary missed at most the next one or two.
pub const REPLANS: Topic = Topic {
    name: "fortune/plan/replans",
    qos: Qos {
        history: 8,
        buffer: 16,
        max_subscribers: 4,
        initial_slice_len: 1 << 16,
        ..LOSSLESS
    },
};

/// Path updates of accepted alerts (adjuster → fleet, monitor).
pub const UPDATES: Topic = Topic {
    name: "fortune/plan/updates",
    qos: Qos {
        history: 256,
        buffer: 256,
        max_subscribers: 4,
        initial_slice_len: 512,
        ..LOSSLESS
    },
};

/// The new routes of the UAVs of each path update (adjuster → fleet),
/// published before the segments on [`UPDATES`].
pub const UPDATE_ROUTES: Topic = Topic {
    name: "fortune/plan/update-routes",
    qos: Qos {
        history: 256,
        buffer: 256,
        max_subscribers: 4,
        initial_slice_len: 128,
        ..LOSSLESS
    },
};

/// Boundary closes (injector in lock-step, fleet in real time → adjuster).
pub const CLOCK: Topic = Topic {
    name: "fortune/clock",
    qos: Qos {
        buffer: 1_024,
        ..LOSSLESS
    },
};

/// The adjuster's "boundary decided" (adjuster → fleet, injector,
/// planner). The history lets a restarted planner know the boundaries
/// finished while it was down: its next re-plan waits for the one before.
pub const SLOT_DONE: Topic = Topic {
    name: "fortune/adjust/slot-done",
    qos: Qos {
        history: 64,
        buffer: 1_024,
        ..LOSSLESS
    },
};

/// Heartbeats (every service → supervisor, monitor).
pub const HEARTBEAT: Topic = Topic {
    name: "fortune/heartbeat",
    qos: Qos {
        buffer: 64,
        max_publishers: 12,
        ..SNAPSHOT
    },
};

/// Live Type-II counts, one message per PoI and 5-minute step (injector or
/// a user's own counter → forecaster, planner, monitor). Lossless: a lost
/// count would be a gap the receivers refuse everything after. The buffer
/// holds a whole mission's replay of 400 PoIs × 40 steps without
/// back-pressure, and take-off's burst of the steps before it. The history
/// keeps a whole mission's counts of 100 PoIs (4 000 messages) for a
/// forecaster that subscribes after the counts known at take-off were
/// sent, or restarts.
pub const OBSERVATIONS: Topic = Topic {
    name: "fortune/observations",
    qos: Qos {
        buffer: 16_384,
        history: 4_096,
        ..LOSSLESS
    },
};

/// Requests (supervisor, operators → services).
pub const CONTROL: Topic = Topic {
    name: "fortune/control",
    qos: Qos {
        buffer: 16,
        ..LOSSLESS
    },
};

pub const ALL: [Topic; 14] = [
    ALERTS,
    DECISIONS,
    FLEET_STATE,
    WINDOWS,
    PLAN,
    ROUTES,
    UPDATES,
    UPDATE_ROUTES,
    CLOCK,
    SLOT_DONE,
    HEARTBEAT,
    CONTROL,
    OBSERVATIONS,
    REPLANS,
];

/// Access to the common header of a message (the payload's own field, or
/// the user header of a slice message).
pub trait HasHeader {
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

macro_rules! has_header {
    ($($t:ty),*) => {$(
        impl HasHeader for $t {
            fn header(&self) -> &Header { &self.header }
            fn header_mut(&mut self) -> &mut Header { &mut self.header }
        }
    )*};
}

has_header!(
    AlertMsg,
    DecisionMsg,
    ClockMsg,
    SlotDoneMsg,
    HeartbeatMsg,
    ControlMsg,
    ObservationMsg,
    FleetHeader,
    WindowsHeader,
    PlanHeader,
    RoutesHeader,
    UpdateHeader,
    ReplanHeader
);

fn service_name(t: &Topic) -> Result<ServiceName, IpcError> {
    ServiceName::new(t.name).map_err(|e| IpcError::new(t.name, "service name", e))
}

fn event<S: Service>(
    node: &Node<S>,
    t: &Topic,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, IpcError> {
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

/// A sender on one topic: stamps the header (schema, role, instance,
/// sequence number, send time) and wakes the subscribers.
pub struct Out<S: Service, P: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend> {
    topic: &'static str,
    publisher: Publisher<S, P, H>,
    notifier: Notifier<S>,
    role: u32,
    instance: u32,
    port: u32,
    seq: u64,
}

/// Publishers created by this process so far: numbers each one's
/// [`Header::port`].
static PORTS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// A receiver on one topic with its wake-up listener.
pub struct In<S: Service, P: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend> {
    pub topic: &'static str,
    subscriber: Subscriber<S, P, H>,
    listener: Listener<S>,
}

impl<S: Service, P: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend> Out<S, P, H> {
    fn stamp(&mut self, h: &mut Header) {
        self.seq += 1;
        *h = Header {
            schema: SCHEMA_VERSION,
            sender: self.role,
            instance: self.instance,
            port: self.port,
            seq: self.seq,
            sent_ns: now_ns(),
        };
    }

    fn notify(&self) -> Result<(), IpcError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| IpcError::new(self.topic, "notify", e))
    }

    /// Deliver the history to subscribers that connected since the last
    /// send (iceoryx2 does it only on send otherwise); publishers of
    /// snapshot topics call this on every idle tick.
    pub fn update_connections(&self) {
        use iceoryx2::port::update_connections::UpdateConnections;
        let _ = self.publisher.update_connections();
    }

    /// Sequence number of the last message sent.
    pub fn seq(&self) -> u64 {
        self.seq
    }
}

impl<S: Service, P: Debug + ZeroCopySend + Copy + HasHeader + 'static> Out<S, P, ()> {
    /// Send `msg` with a fresh header; returns the header sent.
    pub fn send(&mut self, mut msg: P) -> Result<Header, IpcError> {
        self.stamp(msg.header_mut());
        let h = *msg.header();
        self.publisher
            .send_copy(msg)
            .map_err(|e| IpcError::new(self.topic, "send", e))?;
        self.notify()?;
        Ok(h)
    }

    /// Send `msg` exactly as given (header included): for tests of how
    /// receivers treat foreign or malformed headers.
    pub fn send_raw(&mut self, msg: P) -> Result<(), IpcError> {
        self.publisher
            .send_copy(msg)
            .map_err(|e| IpcError::new(self.topic, "send", e))?;
        self.notify()
    }
}

impl<
    S: Service,
    T: Debug + ZeroCopySend + Copy + Default + 'static,
    H: Debug + ZeroCopySend + Default + HasHeader,
> Out<S, [T], H>
{
    /// Send `items` under user header `user` (its header is stamped).
    pub fn send_slice(&mut self, mut user: H, items: &[T]) -> Result<Header, IpcError> {
        let mut sample = self
            .publisher
            .loan_slice_uninit(items.len())
            .map_err(|e| IpcError::new(self.topic, "loan", e))?;
        self.stamp(user.header_mut());
        let h = *user.header();
        *sample.user_header_mut() = user;
        let sample = sample.write_from_slice(items);
        sample
            .send()
            .map_err(|e| IpcError::new(self.topic, "send", e))?;
        self.notify()?;
        Ok(h)
    }

    /// Send `items` under `user` exactly as given (header included): for
    /// tests and the fuzzer, which send headers and slice lengths that do
    /// not match.
    pub fn send_slice_raw(&mut self, user: H, items: &[T]) -> Result<(), IpcError> {
        let mut sample = self
            .publisher
            .loan_slice_uninit(items.len())
            .map_err(|e| IpcError::new(self.topic, "loan", e))?;
        *sample.user_header_mut() = user;
        sample
            .write_from_slice(items)
            .send()
            .map_err(|e| IpcError::new(self.topic, "send", e))?;
        self.notify()
    }
}

impl<S: Service, P: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend> In<S, P, H> {
    pub fn listener(&self) -> &Listener<S> {
        &self.listener
    }

    /// Consume pending wake-ups (call before draining the subscriber, so a
    /// sample that arrives in between wakes the next wait).
    pub fn clear_events(&self) {
        let _ = self.listener.try_wait(|_| {});
    }

    pub fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(false)
    }
}

impl<S: Service, P: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend> In<S, P, H> {
    pub fn receive(&self) -> Result<Option<Sample<S, P, H>>, IpcError> {
        self.subscriber
            .receive()
            .map_err(|e| IpcError::new(self.topic, "receive", e))
    }
}

impl<S: Service, T: Debug + ZeroCopySend + 'static, H: Debug + ZeroCopySend> In<S, [T], H> {
    pub fn receive(&self) -> Result<Option<Sample<S, [T], H>>, IpcError> {
        self.subscriber
            .receive()
            .map_err(|e| IpcError::new(self.topic, "receive", e))
    }
}

/// Opens topics for one node with a fixed role.
pub struct Ports<'n, S: Service> {
    pub node: &'n Node<S>,
    pub role: u32,
}

macro_rules! pubsub {
    ($self:ident, $t:ident, $p:ty, $h:ty) => {{
        let q = &$t.qos;
        $self
            .node
            .service_builder(&service_name($t)?)
            .publish_subscribe::<$p>()
            .user_header::<$h>()
            .history_size(q.history)
            .subscriber_max_buffer_size(q.buffer)
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .enable_safe_overflow(q.safe_overflow)
            .open_or_create()
            .map_err(|e| IpcError::new($t.name, "open publish-subscribe service", e))?
    }};
}

macro_rules! topic_fns {
    ($(#[$doc:meta])* $pub_fn:ident, $sub_fn:ident, $topic:expr, fixed $p:ty) => {
        $(#[$doc])*
        pub fn $pub_fn(&self) -> Result<Out<S, $p, ()>, IpcError> {
            let t = &$topic;
            let svc = pubsub!(self, t, $p, ());
            let publisher = svc
                .publisher_builder()
                .backpressure_strategy(backpressure(t))
                .create()
                .map_err(|e| IpcError::new(t.name, "create publisher", e))?;
            self.out(t, publisher)
        }
        pub fn $sub_fn(&self) -> Result<In<S, $p, ()>, IpcError> {
            let t = &$topic;
            let svc = pubsub!(self, t, $p, ());
            let subscriber = svc
                .subscriber_builder()
                .buffer_size(t.qos.buffer)
                .create()
                .map_err(|e| IpcError::new(t.name, "create subscriber", e))?;
            self.input(t, subscriber)
        }
    };
    ($(#[$doc:meta])* $pub_fn:ident, $sub_fn:ident, $topic:expr, slice $p:ty, $h:ty) => {
        $(#[$doc])*
        pub fn $pub_fn(&self) -> Result<Out<S, [$p], $h>, IpcError> {
            let t = &$topic;
            let svc = pubsub!(self, t, [$p], $h);
            let publisher = svc
                .publisher_builder()
                .initial_max_slice_len(t.qos.initial_slice_len)
                .allocation_strategy(AllocationStrategy::PowerOfTwo)
                .backpressure_strategy(backpressure(t))
                .create()
                .map_err(|e| IpcError::new(t.name, "create publisher", e))?;
            self.out(t, publisher)
        }
        pub fn $sub_fn(&self) -> Result<In<S, [$p], $h>, IpcError> {
            let t = &$topic;
            let svc = pubsub!(self, t, [$p], $h);
            let subscriber = svc
                .subscriber_builder()
                .buffer_size(t.qos.buffer)
                .create()
                .map_err(|e| IpcError::new(t.name, "create subscriber", e))?;
            self.input(t, subscriber)
        }
    };
}

fn backpressure(t: &Topic) -> BackpressureStrategy {
    if t.qos.safe_overflow {
        BackpressureStrategy::DiscardData
    } else {
        BackpressureStrategy::RetryUntilDelivered
    }
}

impl<'n, S: Service> Ports<'n, S> {
    pub fn new(node: &'n Node<S>, role: u32) -> Self {
        Self { node, role }
    }

    fn out<P: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend>(
        &self,
        t: &Topic,
        publisher: Publisher<S, P, H>,
    ) -> Result<Out<S, P, H>, IpcError> {
        let notifier = event(self.node, t)?
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::new(t.name, "create notifier", e))?;
        Ok(Out {
            topic: t.name,
            publisher,
            notifier,
            role: self.role,
            instance: std::process::id(),
            port: PORTS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
            seq: 0,
        })
    }

    fn input<P: Debug + IceoryxSend + ?Sized + 'static, H: Debug + ZeroCopySend>(
        &self,
        t: &Topic,
        subscriber: Subscriber<S, P, H>,
    ) -> Result<In<S, P, H>, IpcError> {
        let listener = event(self.node, t)?
            .listener_builder()
            .create()
            .map_err(|e| IpcError::new(t.name, "create listener", e))?;
        Ok(In {
            topic: t.name,
            subscriber,
            listener,
        })
    }

    topic_fns!(alerts_out, alerts_in, ALERTS, fixed AlertMsg);
    topic_fns!(decisions_out, decisions_in, DECISIONS, fixed DecisionMsg);
    topic_fns!(fleet_out, fleet_in, FLEET_STATE, slice UavStateMsg, FleetHeader);
    topic_fns!(windows_out, windows_in, WINDOWS, slice PoiWindowMsg, WindowsHeader);
    topic_fns!(plan_out, plan_in, PLAN, slice SegmentMsg, PlanHeader);
    topic_fns!(routes_out, routes_in, ROUTES, slice RouteStepMsg, RoutesHeader);
    topic_fns!(updates_out, updates_in, UPDATES, slice SegmentMsg, UpdateHeader);
    topic_fns!(update_routes_out, update_routes_in, UPDATE_ROUTES, slice RouteStepMsg, UpdateHeader);
    topic_fns!(clock_out, clock_in, CLOCK, fixed ClockMsg);
    topic_fns!(slot_done_out, slot_done_in, SLOT_DONE, fixed SlotDoneMsg);
    topic_fns!(heartbeat_out, heartbeat_in, HEARTBEAT, fixed HeartbeatMsg);
    topic_fns!(control_out, control_in, CONTROL, fixed ControlMsg);
    topic_fns!(observations_out, observations_in, OBSERVATIONS, fixed ObservationMsg);
    topic_fns!(replans_out, replans_in, REPLANS, slice u8, ReplanHeader);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names_are_distinct_and_namespaced() {
        let mut names = std::collections::HashSet::new();
        for t in ALL {
            assert!(t.name.starts_with("fortune/"), "{}", t.name);
            assert!(names.insert(t.name), "{} listed twice", t.name);
        }
        assert!(ALL.contains(&OBSERVATIONS));
    }

    /// A dropped count is a gap after which receivers refuse the PoI's
    /// counts, so the observations topic must never overwrite.
    #[test]
    fn observations_are_lossless_and_hold_a_mission() {
        let q = OBSERVATIONS.qos;
        assert_eq!(OBSERVATIONS.name, "fortune/observations");
        assert!(!q.safe_overflow);
        assert_eq!(
            backpressure(&OBSERVATIONS),
            BackpressureStrategy::RetryUntilDelivered
        );
        assert!(q.buffer >= 400 * 40, "{}", q.buffer);
        assert!(
            q.history >= 100 * 40 && q.history <= q.buffer,
            "{}",
            q.history
        );
    }
}
