//! The bytes of a message on the network: postcard of the message type
//! (a fixed message, or a slice topic's user header and items). The
//! header travels unchanged, so the receiving host's gates see the
//! original sender, sequence number and schema version.

use fortune_interfaces::{
    AlertMsg, ClockMsg, DecisionMsg, FleetHeader, HasHeader, Header, HeartbeatMsg, IpcError,
    ObservationMsg, PlanHeader, PoiWindowMsg, ReplanHeader, SegmentMsg, SlotDoneMsg, UavStateMsg,
    UpdateHeader, WindowsHeader,
};
use fortune_interfaces::{In, Out, Ports, Topic, Transport, topics as t};

/// Why bytes from the network were not taken.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("{topic}: {len} bytes that are no message of this build ({why})")]
    Malformed {
        topic: &'static str,
        len: usize,
        why: postcard::Error,
    },
    #[error("{topic}: {len} bytes left over after the message")]
    Trailing { topic: &'static str, len: usize },
}

fn decode<'a, T: serde::Deserialize<'a>>(
    topic: &'static str,
    bytes: &'a [u8],
) -> Result<T, DecodeError> {
    let (v, rest) = postcard::take_from_bytes(bytes).map_err(|why| DecodeError::Malformed {
        topic,
        len: bytes.len(),
        why,
    })?;
    if !rest.is_empty() {
        return Err(DecodeError::Trailing {
            topic,
            len: rest.len(),
        });
    }
    Ok(v)
}

fn encode<T: serde::Serialize + ?Sized>(v: &T) -> Vec<u8> {
    // Serializing plain structs of numbers into a growing Vec cannot fail.
    postcard::to_allocvec(v).expect("postcard serializes plain messages")
}

/// One message read from the local deployment, ready to send.
pub struct Outgoing {
    pub header: Header,
    pub bytes: Vec<u8>,
}

/// A topic's subscriber on the local deployment.
pub trait LocalIn<S: Transport> {
    fn listener(&self) -> &fortune_interfaces::iceoryx2::port::listener::Listener<S>;
    /// Consume the topic's wake-ups (before draining it).
    fn clear(&self);
    /// The next message, encoded, if any.
    fn next(&self) -> Result<Option<Outgoing>, IpcError>;
    fn topic(&self) -> &'static str;
}

/// A topic's publisher on the local deployment.
pub trait LocalOut {
    /// Decode and republish with the sender's header; returns the header.
    fn publish(&mut self, bytes: &[u8]) -> Result<Header, PublishError>;
    /// Decode only (what the receiver's gate judges before it is sent).
    fn peek(&self, bytes: &[u8]) -> Result<Header, DecodeError>;
    fn update_connections(&self);
}

#[derive(Debug, thiserror::Error)]
pub enum PublishError {
    #[error(transparent)]
    Decode(#[from] DecodeError),
    #[error(transparent)]
    Ipc(#[from] IpcError),
}

struct FixedIn<
    S: Transport,
    P: fortune_interfaces::iceoryx2::prelude::ZeroCopySend + std::fmt::Debug + 'static,
>(In<S, P, ()>);
struct FixedOut<
    S: Transport,
    P: fortune_interfaces::iceoryx2::prelude::ZeroCopySend + std::fmt::Debug + 'static,
>(&'static str, Out<S, P, ()>);
struct SliceIn<
    S: Transport,
    T: fortune_interfaces::iceoryx2::prelude::ZeroCopySend + std::fmt::Debug + 'static,
    H: fortune_interfaces::iceoryx2::prelude::ZeroCopySend + std::fmt::Debug,
>(In<S, [T], H>);
struct SliceOut<
    S: Transport,
    T: fortune_interfaces::iceoryx2::prelude::ZeroCopySend + std::fmt::Debug + 'static,
    H: fortune_interfaces::iceoryx2::prelude::ZeroCopySend + std::fmt::Debug,
>(&'static str, Out<S, [T], H>);

macro_rules! fixed_impls {
    ($($p:ty),*) => {$(
        impl<S: Transport> LocalIn<S> for FixedIn<S, $p> {
            fn listener(&self) -> &fortune_interfaces::iceoryx2::port::listener::Listener<S> {
                self.0.listener()
            }
            fn clear(&self) {
                self.0.clear_events();
            }
            fn next(&self) -> Result<Option<Outgoing>, IpcError> {
                Ok(self.0.receive()?.map(|s| Outgoing {
                    header: *s.payload().header(),
                    bytes: encode(s.payload()),
                }))
            }
            fn topic(&self) -> &'static str {
                self.0.topic
            }
        }
        impl<S: Transport> LocalOut for FixedOut<S, $p> {
            fn publish(&mut self, bytes: &[u8]) -> Result<Header, PublishError> {
                let m: $p = decode(self.0, bytes)?;
                self.1.send_raw(m)?;
                Ok(*m.header())
            }
            fn peek(&self, bytes: &[u8]) -> Result<Header, DecodeError> {
                let m: $p = decode(self.0, bytes)?;
                Ok(*m.header())
            }
            fn update_connections(&self) {
                self.1.update_connections();
            }
        }
    )*};
}

fixed_impls!(
    AlertMsg,
    ClockMsg,
    ObservationMsg,
    DecisionMsg,
    SlotDoneMsg,
    HeartbeatMsg
);

macro_rules! slice_impls {
    ($(($p:ty, $h:ty)),*) => {$(
        impl<S: Transport> LocalIn<S> for SliceIn<S, $p, $h> {
            fn listener(&self) -> &fortune_interfaces::iceoryx2::port::listener::Listener<S> {
                self.0.listener()
            }
            fn clear(&self) {
                self.0.clear_events();
            }
            fn next(&self) -> Result<Option<Outgoing>, IpcError> {
                Ok(self.0.receive()?.map(|s| Outgoing {
                    header: *s.user_header().header(),
                    bytes: encode(&(s.user_header(), s.payload())),
                }))
            }
            fn topic(&self) -> &'static str {
                self.0.topic
            }
        }
        impl<S: Transport> LocalOut for SliceOut<S, $p, $h> {
            fn publish(&mut self, bytes: &[u8]) -> Result<Header, PublishError> {
                let (h, items): ($h, Vec<$p>) = decode(self.0, bytes)?;
                self.1.send_slice_raw(h, &items)?;
                Ok(*h.header())
            }
            fn peek(&self, bytes: &[u8]) -> Result<Header, DecodeError> {
                let (h, _): ($h, Vec<$p>) = decode(self.0, bytes)?;
                Ok(*h.header())
            }
            fn update_connections(&self) {
                self.1.update_connections();
            }
        }
    )*};
}

slice_impls!(
    (UavStateMsg, FleetHeader),
    (PoiWindowMsg, WindowsHeader),
    (SegmentMsg, PlanHeader),
    (SegmentMsg, UpdateHeader),
    (u8, ReplanHeader)
);

/// A subscriber of `topic` on the local deployment, for a bridge route.
pub fn local_in<'p, S: Transport + 'p>(
    ports: &Ports<'p, S>,
    topic: &Topic,
) -> Result<Box<dyn LocalIn<S> + 'p>, IpcError> {
    Ok(match topic.name {
        n if n == t::ALERTS.name => Box::new(FixedIn(ports.alerts_in()?)),
        n if n == t::CLOCK.name => Box::new(FixedIn(ports.clock_in()?)),
        n if n == t::OBSERVATIONS.name => Box::new(FixedIn(ports.observations_in()?)),
        n if n == t::DECISIONS.name => Box::new(FixedIn(ports.decisions_in()?)),
        n if n == t::SLOT_DONE.name => Box::new(FixedIn(ports.slot_done_in()?)),
        n if n == t::HEARTBEAT.name => Box::new(FixedIn(ports.heartbeat_in()?)),
        n if n == t::FLEET_STATE.name => Box::new(SliceIn(ports.fleet_in()?)),
        n if n == t::WINDOWS.name => Box::new(SliceIn(ports.windows_in()?)),
        n if n == t::PLAN.name => Box::new(SliceIn(ports.plan_in()?)),
        n if n == t::UPDATES.name => Box::new(SliceIn(ports.updates_in()?)),
        n if n == t::REPLANS.name => Box::new(SliceIn(ports.replans_in()?)),
        n => return Err(IpcError::new(n, "bridge route", "no codec for this topic")),
    })
}

/// A publisher of `topic` on the local deployment, for a bridge route.
pub fn local_out<'p, S: Transport + 'p>(
    ports: &Ports<'p, S>,
    topic: &Topic,
) -> Result<Box<dyn LocalOut + 'p>, IpcError> {
    let n = topic.name;
    Ok(match n {
        _ if n == t::ALERTS.name => Box::new(FixedOut(n, ports.alerts_out()?)),
        _ if n == t::CLOCK.name => Box::new(FixedOut(n, ports.clock_out()?)),
        _ if n == t::OBSERVATIONS.name => Box::new(FixedOut(n, ports.observations_out()?)),
        _ if n == t::DECISIONS.name => Box::new(FixedOut(n, ports.decisions_out()?)),
        _ if n == t::SLOT_DONE.name => Box::new(FixedOut(n, ports.slot_done_out()?)),
        _ if n == t::HEARTBEAT.name => Box::new(FixedOut(n, ports.heartbeat_out()?)),
        _ if n == t::FLEET_STATE.name => Box::new(SliceOut(n, ports.fleet_out()?)),
        _ if n == t::WINDOWS.name => Box::new(SliceOut(n, ports.windows_out()?)),
        _ if n == t::PLAN.name => Box::new(SliceOut(n, ports.plan_out()?)),
        _ if n == t::UPDATES.name => Box::new(SliceOut(n, ports.updates_out()?)),
        _ if n == t::REPLANS.name => Box::new(SliceOut(n, ports.replans_out()?)),
        _ => return Err(IpcError::new(n, "bridge route", "no codec for this topic")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use fortune_interfaces::Deployment;
    use fortune_interfaces::iceoryx2::prelude::*;

    #[test]
    fn every_route_has_a_codec_and_a_message_crosses_unchanged() {
        let dep = Deployment::new(&format!("bridge-codec-{}", std::process::id())).unwrap();
        let node = dep.node::<local::Service>("codec").unwrap();
        let ports = Ports::new(&node, 5);
        for r in &crate::ROUTES {
            local_in(&ports, &r.topic).unwrap();
            local_out(&ports, &r.topic).unwrap();
        }
        // An alert and a fleet state through encode → publish → receive.
        let mut alerts_out = ports.alerts_out().unwrap();
        let alerts_in = local_in(&ports, &t::ALERTS).unwrap();
        let mut back = local_out(&ports, &t::ALERTS).unwrap();
        let sent = alerts_out
            .send(AlertMsg {
                id: 7,
                start: 3,
                end: 9,
                x: 1.5,
                y: -0.25,
                h: 80.0,
                data_mbit: 64.0,
                reward: f64::NAN,
                ..Default::default()
            })
            .unwrap();
        let o = alerts_in.next().unwrap().unwrap();
        assert_eq!(o.header, sent);
        assert_eq!(back.peek(&o.bytes).unwrap(), sent);
        back.publish(&o.bytes).unwrap();
        let again = alerts_in.next().unwrap().unwrap();
        assert_eq!(again.header, sent, "the sender's header is kept");
        assert_eq!(again.bytes, o.bytes, "bit for bit, NaN included");

        let mut fleet_out = ports.fleet_out().unwrap();
        let fleet_in = local_in(&ports, &t::FLEET_STATE).unwrap();
        let mut fleet_back = local_out(&ports, &t::FLEET_STATE).unwrap();
        let items = [
            UavStateMsg {
                uav: 0,
                pos: [1.0, 2.0, 3.0],
                ..Default::default()
            },
            UavStateMsg {
                uav: 1,
                energy_left_j: 5e4,
                ..Default::default()
            },
        ];
        let h = fleet_out
            .send_slice(
                FleetHeader {
                    slot: 4,
                    ..Default::default()
                },
                &items,
            )
            .unwrap();
        let o = fleet_in.next().unwrap().unwrap();
        assert_eq!(o.header, h);
        fleet_back.publish(&o.bytes).unwrap();
        let again = fleet_in.next().unwrap().unwrap();
        assert_eq!(again.bytes, o.bytes);
    }

    #[test]
    fn bytes_that_are_no_message_are_refused() {
        let dep = Deployment::new(&format!("bridge-bad-{}", std::process::id())).unwrap();
        let node = dep.node::<local::Service>("codec").unwrap();
        let ports = Ports::new(&node, 5);
        let mut out = local_out(&ports, &t::DECISIONS).unwrap();
        for bytes in [&[][..], &[1, 2, 3], &[0xff; 7]] {
            let e = out.publish(bytes).unwrap_err();
            assert!(e.to_string().contains("fortune/decisions"), "{e}");
        }
        let good = encode(&DecisionMsg::default());
        let mut long = good.clone();
        long.push(0);
        assert!(matches!(
            out.publish(&long),
            Err(PublishError::Decode(DecodeError::Trailing { .. }))
        ));
        out.publish(&good).unwrap();
    }
}
