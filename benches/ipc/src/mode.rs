//! How a receiver waits for the next message, the same three ways on both
//! transports.

use serde::{Deserialize, Serialize};
use std::time::Duration;

/// How long a receiver waits for its peer before giving up (a dead or
/// stopped peer must not hang the benchmark).
pub const PEER_TIMEOUT: Duration = Duration::from_secs(10);
pub const PEER_TIMEOUT_NS: u64 = 10_000_000_000;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Spin on receive (iceoryx2: `Subscriber::receive`; UDS: a nonblocking
    /// read returning WouldBlock). No notification is sent. Each peer keeps
    /// one core busy while it waits.
    #[value(name = "busy_poll")]
    BusyPoll,
    /// Spin up to --spin-us, then block (iceoryx2: the WaitSet on the event
    /// listener; UDS: poll(2)). The sender always notifies.
    #[value(name = "spin_block")]
    SpinBlock,
    /// Always block (iceoryx2: the WaitSet on the event listener, as the
    /// FORTUNE services wait; UDS: a blocking read).
    Waitset,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::BusyPoll => "busy_poll",
            Mode::SpinBlock => "spin_block",
            Mode::Waitset => "waitset",
        }
    }

    pub fn parse(s: &str) -> Option<Mode> {
        [Mode::BusyPoll, Mode::SpinBlock, Mode::Waitset]
            .into_iter()
            .find(|m| m.name() == s)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TransportKind {
    /// iceoryx2 zero-copy shared memory (publish-subscribe + event).
    Iceoryx2,
    /// Unix-domain stream socket, postcard frames with a length prefix.
    Uds,
}

impl TransportKind {
    pub fn name(self) -> &'static str {
        match self {
            TransportKind::Iceoryx2 => "iceoryx2",
            TransportKind::Uds => "uds",
        }
    }

    pub fn parse(s: &str) -> Option<TransportKind> {
        [TransportKind::Iceoryx2, TransportKind::Uds]
            .into_iter()
            .find(|t| t.name() == s)
    }
}

/// A spin that gives up after [`PEER_TIMEOUT`]: checks the clock every
/// 1024 turns only, so the check does not slow the spin down.
pub struct Spin {
    turns: u32,
    give_up_ns: u64,
}

impl Spin {
    pub fn new() -> Self {
        Self {
            turns: 0,
            give_up_ns: fortune_interfaces::now_ns() + PEER_TIMEOUT_NS,
        }
    }

    /// One turn; `Err` when the peer has not answered for too long.
    #[inline]
    pub fn turn(&mut self) -> anyhow::Result<()> {
        std::hint::spin_loop();
        self.turns = self.turns.wrapping_add(1);
        if self.turns & 1023 == 0 && fortune_interfaces::now_ns() > self.give_up_ns {
            anyhow::bail!(
                "the peer did not answer within {} s",
                PEER_TIMEOUT.as_secs()
            );
        }
        Ok(())
    }
}
