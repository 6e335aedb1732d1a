//! # fortune-bridge
//!
//! Carries the iceoryx2 topics a field client uses between a ground
//! station and another host over zenoh, with mutually authenticated TLS.
//! One bridge runs on the station (`listen`, a zenoh router), one on each
//! field host (`connect`, a zenoh client); each republishes what it hears
//! from the network into its own host's deployment with the sender's
//! header unchanged, so every receiver applies the same schema check,
//! replay refusal and content checks (`fortune_wire::gate`) as to a local
//! sender, and the adjuster's idempotent decisions hold across hosts.
//!
//! What crosses, and which way, is [`ROUTES`]; the byte layout on the
//! network is postcard of the message types ([`codec`]); the zenoh
//! session's configuration is [`config`]; the two forwarding loops are
//! [`forward`].

pub mod codec;
pub mod config;
pub mod forward;

use fortune_interfaces::Topic;
use fortune_interfaces::topics as t;

/// The two ends of a bridge.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The ground station: runs the services, listens for field hosts.
    Station,
    /// A field host: runs clients (injector, monitor), connects out.
    Field,
}

/// Which way a topic crosses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Way {
    /// Field clients publish it, the station's services read it.
    ToStation,
    /// The station's services publish it, field clients read it.
    ToField,
    /// Both: alerts, which a field injector sends and every monitor shows.
    /// A bridge never forwards a message it has already carried (either
    /// way), so a message cannot loop.
    Both,
}

#[derive(Clone, Copy, Debug)]
pub struct Route {
    pub topic: Topic,
    pub way: Way,
}

/// What a field injector and a field monitor use, and nothing else: the
/// control topic (shutdown requests) and the services' internal topics
/// (routes, update routes) never leave the station.
pub const ROUTES: [Route; 11] = [
    Route {
        topic: t::ALERTS,
        way: Way::Both,
    },
    Route {
        topic: t::CLOCK,
        way: Way::ToStation,
    },
    Route {
        topic: t::OBSERVATIONS,
        way: Way::ToStation,
    },
    Route {
        topic: t::DECISIONS,
        way: Way::ToField,
    },
    Route {
        topic: t::FLEET_STATE,
        way: Way::ToField,
    },
    Route {
        topic: t::SLOT_DONE,
        way: Way::ToField,
    },
    Route {
        topic: t::UPDATES,
        way: Way::ToField,
    },
    Route {
        topic: t::HEARTBEAT,
        way: Way::ToField,
    },
    Route {
        topic: t::PLAN,
        way: Way::ToField,
    },
    Route {
        topic: t::WINDOWS,
        way: Way::ToField,
    },
    Route {
        topic: t::REPLANS,
        way: Way::ToField,
    },
];

impl Route {
    /// Whether this side reads the topic from its deployment and sends it
    /// out.
    pub fn sends(&self, side: Side) -> bool {
        matches!(
            (self.way, side),
            (Way::Both, _) | (Way::ToStation, Side::Field) | (Way::ToField, Side::Station)
        )
    }

    /// Whether this side takes the topic from the network into its
    /// deployment.
    pub fn receives(&self, side: Side) -> bool {
        matches!(
            (self.way, side),
            (Way::Both, _) | (Way::ToStation, Side::Station) | (Way::ToField, Side::Field)
        )
    }

    /// The zenoh key a side publishes this topic on. Each direction has a
    /// key of its own, so a bridge never hears its own puts back.
    pub fn key(&self, toward: Side) -> String {
        let dir = match toward {
            Side::Station => "to-station",
            Side::Field => "to-field",
        };
        format!("{KEY_ROOT}/{dir}/{}", self.topic.name)
    }
}

/// Every key of the bridge starts with it.
pub const KEY_ROOT: &str = "fortune-bridge";

/// The key expression a side subscribes to.
pub fn inbound_keys(side: Side) -> String {
    match side {
        Side::Station => format!("{KEY_ROOT}/to-station/**"),
        Side::Field => format!("{KEY_ROOT}/to-field/**"),
    }
}

/// The route of a key one side received, if it is one this side takes.
pub fn route_of_key(side: Side, key: &str) -> Option<&'static Route> {
    let dir = match side {
        Side::Station => "to-station",
        Side::Field => "to-field",
    };
    let topic = key.strip_prefix(KEY_ROOT)?.strip_prefix('/')?;
    let topic = topic.strip_prefix(dir)?.strip_prefix('/')?;
    ROUTES
        .iter()
        .find(|r| r.topic.name == topic && r.receives(side))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_route_goes_out_on_one_side_and_in_on_the_other() {
        for r in &ROUTES {
            for (from, to) in [(Side::Station, Side::Field), (Side::Field, Side::Station)] {
                if r.sends(from) {
                    assert!(r.receives(to), "{}", r.topic.name);
                    assert_eq!(
                        route_of_key(to, &r.key(to)).map(|x| x.topic.name),
                        Some(r.topic.name)
                    );
                    // A side never takes what it sends toward the other.
                    assert!(route_of_key(from, &r.key(to)).is_none());
                }
            }
        }
    }

    #[test]
    fn the_field_sends_only_what_a_client_publishes() {
        let up: Vec<&str> = ROUTES
            .iter()
            .filter(|r| r.sends(Side::Field))
            .map(|r| r.topic.name)
            .collect();
        assert_eq!(
            up,
            ["fortune/alerts", "fortune/clock", "fortune/observations"]
        );
        assert!(ROUTES.iter().all(|r| r.topic.name != t::CONTROL.name));
    }

    #[test]
    fn foreign_keys_are_not_taken() {
        assert!(route_of_key(Side::Station, "fortune-bridge/to-station/fortune/control").is_none());
        assert!(route_of_key(Side::Station, "other/to-station/fortune/alerts").is_none());
        assert!(route_of_key(Side::Field, "fortune-bridge/to-field/fortune/clock").is_none());
    }
}
