//! # fortune-interfaces
//!
//! The IPC contract between the FORTUNE processes (SPEC §5): message types
//! ([`msg`]), service names and QoS ([`topics`]), and the per-deployment
//! iceoryx2 configuration ([`Deployment`]) that keeps two deployments — or
//! two tests running in parallel — from ever seeing each other's services.
//!
//! Everything is generic over the iceoryx2 service type, so the same code
//! runs across processes ([`Ipc`]) and inside one process
//! (`local::Service`, unit tests).

pub mod futex;
pub mod msg;
pub mod spin;
pub mod topics;

pub use iceoryx2;
pub use msg::*;
pub use spin::Spin;
pub use topics::{HasHeader, In, Out, Ports, Qos, Topic};

use iceoryx2::prelude::*;
use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

/// An iceoryx2 call failed on a topic.
#[derive(Debug, thiserror::Error)]
#[error("{topic}: {what} failed: {detail}")]
pub struct IpcError {
    pub topic: String,
    pub what: &'static str,
    pub detail: String,
}

impl IpcError {
    pub fn new(topic: &str, what: &'static str, e: impl fmt::Debug) -> Self {
        Self {
            topic: topic.into(),
            what,
            detail: format!("{e:?}"),
        }
    }
}

/// CLOCK_MONOTONIC in ns: comparable between processes of one host (an
/// `Instant` is not).
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid out-pointer; CLOCK_MONOTONIC always exists on
    // Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum DeploymentError {
    #[error(
        "deployment name '{0}' is invalid: use 1-48 characters from A-Z a-z 0-9 _ - (it prefixes shared-memory files)"
    )]
    BadName(String),
}

/// One deployment: its own iceoryx2 root path and file prefix.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Deployment {
    name: String,
}

/// Environment variable the supervisor sets for its children.
pub const DEPLOYMENT_ENV: &str = "FORTUNE_DEPLOYMENT";

impl Deployment {
    pub fn new(name: &str) -> Result<Self, DeploymentError> {
        let ok = !name.is_empty()
            && name.len() <= 48
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
        if !ok {
            return Err(DeploymentError::BadName(name.into()));
        }
        Ok(Self { name: name.into() })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Where iceoryx2 keeps this deployment's service and node files.
    pub fn root(&self) -> PathBuf {
        std::env::temp_dir().join(format!("fortune-iox2-{}", self.name))
    }

    pub fn config(&self) -> Config {
        let mut c = Config::default();
        let root = format!("{}/", self.root().display());
        // Both are validated above: ASCII, short, no separators.
        c.global
            .set_root_path(&Path::new(root.as_bytes()).expect("valid root path"));
        c.global.prefix =
            FileName::new(format!("ft_{}_", self.name).as_bytes()).expect("valid prefix");
        c
    }

    /// A node of this deployment. Creating it also removes the resources of
    /// dead nodes (a crashed predecessor), which iceoryx2 does on creation.
    pub fn node<S: Service>(&self, name: &str) -> Result<Node<S>, IpcError> {
        let node_name = NodeName::new(name).map_err(|e| IpcError::new(name, "node name", e))?;
        NodeBuilder::new()
            .config(&self.config())
            .name(&node_name)
            // Ctrl-C and SIGTERM end the wait loops instead of the process,
            // so every service shuts down cleanly.
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<S>()
            .map_err(|e| IpcError::new(name, "create node", e))
    }
}

impl Deployment {
    /// Remove what iceoryx2 leaves behind of a finished deployment (its
    /// root directory and its global management segment in /dev/shm).
    /// Does nothing while any node of the deployment is registered.
    pub fn remove_files(&self) -> std::io::Result<()> {
        let nodes = self.root().join("nodes");
        if std::fs::read_dir(&nodes).is_ok_and(|mut d| d.next().is_some()) {
            return Ok(());
        }
        let prefix = format!("ft_{}_", self.name);
        if let Ok(dir) = std::fs::read_dir("/dev/shm") {
            for e in dir.flatten() {
                if e.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        match std::fs::remove_dir_all(self.root()) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
            _ => Ok(()),
        }
    }
}

/// Outcome of one wait.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wake {
    /// Something arrived (or the spin saw a sample).
    Activity,
    Timeout,
    /// SIGINT / SIGTERM.
    Terminate,
}

/// What a loop waits on: the listeners of the topics it serves. Attach
/// them with [`Transport::attach`], then call [`wait`].
pub struct Waiter<S: Transport> {
    inner: S::Wait,
}

/// A [`Waiter`] that returns on SIGINT/SIGTERM.
pub fn waitset<S: Transport>() -> Result<Waiter<S>, IpcError> {
    Ok(Waiter {
        inner: S::new_wait()?,
    })
}

/// Block until an attached listener fires, `timeout` passes, or a
/// termination signal arrives. Events are not consumed here: the caller
/// clears each topic's listener before draining it.
pub fn wait<S: Transport>(ws: &Waiter<S>, timeout: Duration) -> Result<Wake, IpcError> {
    S::wait_on(&ws.inner, timeout)
}

/// The service type FORTUNE runs on across processes: iceoryx2's `ipc`
/// with a futex-based event (see [`futex`]) instead of a Unix datagram
/// per notify, so that a blocking wake-up costs what a socket's does or
/// less. Every process of a deployment must use it (the event segments
/// differ from `ipc::Service`'s).
#[derive(Debug, Clone)]
pub struct Ipc {}

impl Service for Ipc {
    type StaticStorage = <ipc::Service as Service>::StaticStorage;
    type ConfigSerializer = <ipc::Service as Service>::ConfigSerializer;
    type PersistentDynamicStorage<T: fmt::Debug + Send + Sync + ZeroCopySend + 'static> =
        <ipc::Service as Service>::PersistentDynamicStorage<T>;
    type Bag = <ipc::Service as Service>::Bag;
    type DynamicStorage<T: fmt::Debug + Send + Sync + ZeroCopySend + 'static> =
        <ipc::Service as Service>::DynamicStorage<T>;
    type ServiceNameHasher = <ipc::Service as Service>::ServiceNameHasher;
    type SharedMemory = <ipc::Service as Service>::SharedMemory;
    type ResizableSharedMemory = <ipc::Service as Service>::ResizableSharedMemory;
    type Connection = <ipc::Service as Service>::Connection;
    type Event = futex::FutexEvent;
    type Monitoring = <ipc::Service as Service>::Monitoring;
    type Reactor = <ipc::Service as Service>::Reactor;
    type ArcThreadSafetyPolicy<
        T: Send + fmt::Debug + iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable,
    > = <ipc::Service as Service>::ArcThreadSafetyPolicy<T>;
    type BlackboardMgmt<K: Send + Sync + fmt::Debug + ZeroCopySend + 'static> =
        <ipc::Service as Service>::BlackboardMgmt<K>;
    type BlackboardPayload = <ipc::Service as Service>::BlackboardPayload;
    type UniqueId = <ipc::Service as Service>::UniqueId;
}

impl iceoryx2::service::internal::ServiceInternal<Ipc> for Ipc {}

/// The iceoryx2 service types the services run on: [`Ipc`] across
/// processes, `local::Service` inside one (unit tests), and iceoryx2's
/// stock `ipc::Service` (the benchmark's reference).
pub trait Transport: Service {
    type Wait;
    type Guard<'w, 'l>
    where
        Self: 'w + 'l;
    fn new_wait() -> Result<Self::Wait, IpcError>;
    fn attach<'w, 'l>(
        ws: &'w Waiter<Self>,
        listener: &'l iceoryx2::port::listener::Listener<Self>,
    ) -> Result<Self::Guard<'w, 'l>, IpcError>;
    fn wait_on(ws: &Self::Wait, timeout: Duration) -> Result<Wake, IpcError>;
}

impl Transport for Ipc {
    type Wait = futex::Waiter;
    type Guard<'w, 'l> = futex::Guard<'w, 'l>;

    fn new_wait() -> Result<Self::Wait, IpcError> {
        Ok(futex::Waiter::default())
    }

    fn attach<'w, 'l>(
        ws: &'w Waiter<Self>,
        listener: &'l iceoryx2::port::listener::Listener<Self>,
    ) -> Result<Self::Guard<'w, 'l>, IpcError> {
        // The name iceoryx2 gives the listener's event concept.
        let name = iceoryx2::testing::event_concept_name(&listener.id());
        ws.inner.attach(name.as_bytes())
    }

    fn wait_on(ws: &Self::Wait, timeout: Duration) -> Result<Wake, IpcError> {
        ws.wait(timeout)
    }
}

macro_rules! socket_transport {
    ($($t:ty),*) => {$(
        impl Transport for $t {
            type Wait = WaitSet<Self>;
            type Guard<'w, 'l> = WaitSetGuard<'w, 'l, Self>;

            fn new_wait() -> Result<Self::Wait, IpcError> {
                WaitSetBuilder::new()
                    .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
                    .create::<Self>()
                    .map_err(|e| IpcError::new("waitset", "create", e))
            }

            fn attach<'w, 'l>(
                ws: &'w Waiter<Self>,
                listener: &'l iceoryx2::port::listener::Listener<Self>,
            ) -> Result<Self::Guard<'w, 'l>, IpcError> {
                ws.inner
                    .attach_notification(listener)
                    .map_err(|e| IpcError::new("waitset", "attach", e))
            }

            fn wait_on(ws: &Self::Wait, timeout: Duration) -> Result<Wake, IpcError> {
                let mut fired = false;
                let r = ws
                    .wait_and_process_once_with_timeout(
                        |_| {
                            fired = true;
                            CallbackProgression::Stop
                        },
                        timeout,
                    )
                    .map_err(|e| IpcError::new("waitset", "wait", e))?;
                Ok(match r {
                    iceoryx2::waitset::WaitSetRunResult::TerminationRequest
                    | iceoryx2::waitset::WaitSetRunResult::Interrupt => Wake::Terminate,
                    _ if fired => Wake::Activity,
                    _ => Wake::Timeout,
                })
            }
        }
    )*};
}

socket_transport!(ipc::Service, local::Service);

#[cfg(test)]
mod tests {
    use super::*;

    /// A deployment of this test process only.
    pub(crate) fn deployment(tag: &str) -> Deployment {
        Deployment::new(&format!("unit-{tag}-{}", std::process::id())).unwrap()
    }

    #[test]
    fn bad_deployment_names_are_refused() {
        assert!(Deployment::new("").is_err());
        assert!(Deployment::new("a/b").is_err());
        assert!(Deployment::new(&"x".repeat(49)).is_err());
        assert!(Deployment::new("ok_name-1").is_ok());
    }

    #[test]
    fn fixed_and_slice_messages_round_trip_with_stamped_headers() {
        let d = deployment("rt");
        let node = d.node::<local::Service>("t").unwrap();
        let ports = Ports::new(&node, role::INJECT);
        let mut out = ports.alerts_out().unwrap();
        let input = ports.alerts_in().unwrap();
        let ws = waitset::<local::Service>().unwrap();
        let _g = local::Service::attach(&ws, input.listener()).unwrap();
        let before = now_ns();
        for id in 0..3 {
            out.send(AlertMsg {
                id,
                x: 1.5,
                ..Default::default()
            })
            .unwrap();
        }
        assert_eq!(wait(&ws, Duration::from_secs(5)).unwrap(), Wake::Activity);
        input.clear_events();
        let mut seen = Vec::new();
        while let Some(s) = input.receive().unwrap() {
            let h = s.header;
            assert!(h.schema_ok());
            assert_eq!(h.sender, role::INJECT);
            assert!(h.sent_ns >= before);
            seen.push((s.id, h.seq));
        }
        assert_eq!(seen, vec![(0, 1), (1, 2), (2, 3)]);
        // Nothing more: the next wait times out.
        assert_eq!(wait(&ws, Duration::from_millis(20)).unwrap(), Wake::Timeout);

        let mut plan_out = ports.plan_out().unwrap();
        let plan_in = ports.plan_in().unwrap();
        let segs: Vec<SegmentMsg> = (0..40_000)
            .map(|i| SegmentMsg {
                uav: i / 200,
                t0: i as f64,
                ..Default::default()
            })
            .collect();
        plan_out
            .send_slice(
                PlanHeader {
                    revision: 7,
                    n_segments: segs.len() as u32,
                    ..Default::default()
                },
                &segs,
            )
            .unwrap();
        let s = plan_in.receive().unwrap().expect("a plan sample");
        assert_eq!(s.user_header().revision, 7);
        assert_eq!(s.payload(), &segs[..]);
    }

    #[test]
    fn observations_round_trip_in_order_with_stamped_headers() {
        let d = deployment("obs");
        let node = d.node::<local::Service>("t").unwrap();
        let ports = Ports::new(&node, role::INJECT);
        let mut out = ports.observations_out().unwrap();
        let input = ports.observations_in().unwrap();
        let ws = waitset::<local::Service>().unwrap();
        let _g = local::Service::attach(&ws, input.listener()).unwrap();
        // Take-off's burst: every step that ended before it, at once.
        let sent: Vec<ObservationMsg> = (0..12)
            .flat_map(|step| {
                (10..14).map(move |poi| ObservationMsg {
                    poi,
                    step,
                    slot: 60,
                    count: f64::from(poi * 100 + step) + 0.5,
                    scenario_hash: 0xfeed_beef,
                    ..Default::default()
                })
            })
            .collect();
        for m in &sent {
            out.send(*m).unwrap();
        }
        assert_eq!(wait(&ws, Duration::from_secs(5)).unwrap(), Wake::Activity);
        input.clear_events();
        let mut got = Vec::new();
        while let Some(s) = input.receive().unwrap() {
            let m = *s;
            assert!(m.header.schema_ok());
            assert_eq!(m.header.sender, role::INJECT);
            assert_eq!(m.header.seq, got.len() as u64 + 1, "no gap, in order");
            got.push(ObservationMsg {
                header: Header::default(),
                ..m
            });
        }
        assert_eq!(got, sent);
    }

    #[test]
    fn late_joiners_get_the_latest_snapshot() {
        let d = deployment("late");
        let node = d.node::<local::Service>("t").unwrap();
        let ports = Ports::new(&node, role::FLEET);
        let mut out = ports.fleet_out().unwrap();
        for slot in 0..3 {
            out.send_slice(
                FleetHeader {
                    slot,
                    ..Default::default()
                },
                &[UavStateMsg::default(); 4],
            )
            .unwrap();
        }
        let late = ports.fleet_in().unwrap();
        assert!(late.receive().unwrap().is_none());
        out.update_connections();
        let s = late.receive().unwrap().expect("history");
        assert_eq!(s.user_header().slot, 2);
        assert!(late.receive().unwrap().is_none());
    }
}
