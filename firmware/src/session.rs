//! One drone's node and radio link ([`Session`]), stepped tick by tick,
//! and the small tools the replay and the re-solve both use: the report's
//! hash ([`Fnv`]) and the platform's cycle counter ([`Cycles`]).
//!
//! The recorder (`tests/recording.rs`) steps four [`Session`]s with the same
//! [`Session::step`] and records what drone 0 receives, so the replay of
//! drone 0 is exactly the recorded run: every byte its peers answered with
//! was computed from the bytes this code sent.

use core::fmt;

use onboard::node::{AutopilotOutput, Destination, Link, NodeConfig, Output, QpPlanner};
use onboard::setpoint::Setpoint;
use onboard::{Instant, OnboardNode};
use protocol::{DroneState, Message, SigningKey, Timestamp, MAX_FRAME_LEN};

/// The swarm's signing key in the recording (a test key).
pub const KEY: [u8; 32] = [0x5A; 32];
/// Most frames one record may hold; one is the normal case.
pub const MAX_INBOX: usize = 4;

/// The signing timestamp at `now_us` of the session (10 µs ticks, with an
/// offset so that it is never 0).
pub fn timestamp(now_us: u64) -> Timestamp {
    Timestamp::from_ticks(1_000_000 + now_us / 10)
}

/// What one step emitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event<'a> {
    /// A signed radio frame.
    Radio {
        /// To whom.
        to: Destination,
        /// The frame's bytes.
        frame: &'a [u8],
    },
    /// The node changed state.
    State {
        /// Before.
        from: DroneState,
        /// After.
        to: DroneState,
    },
    /// A setpoint for the autopilot.
    Setpoint(Setpoint),
}

/// Drone `index`'s node with its signed radio link.
pub struct Session {
    /// The node.
    pub node: OnboardNode,
    /// Its radio endpoint (frame and rejection counters).
    pub link: Link,
    /// Frames beyond [`MAX_INBOX`] in one record, dropped.
    pub inbox_overflow: u32,
    /// Frames the link could not encode.
    pub encode_errors: u32,
}

impl Session {
    /// Drone `index` (system id `index + 1`) of a swarm signed with [`KEY`],
    /// built at compile time if need be (`static S: Session =
    /// Session::new(0)`): built at run time, the ~64 KB of the node would
    /// pass through several stack temporaries.
    pub const fn new(index: u8) -> Self {
        let mut cfg = NodeConfig::new(index + 1);
        cfg.expected_index = Some(index);
        Session {
            node: OnboardNode::new_const(cfg, QpPlanner::with_default_settings()),
            link: Link::signed(index + 1, SigningKey::new(KEY)),
            inbox_overflow: 0,
            encode_errors: 0,
        }
    }

    /// Feeds `bytes` (received at `now_us`, may be empty) to the link and
    /// the frames it accepts to one `Node::poll`.
    pub fn step(&mut self, now_us: u64, bytes: &[u8], on: &mut impl FnMut(Event<'_>)) {
        let mut inbox: [Option<Message>; MAX_INBOX] = [const { None }; MAX_INBOX];
        let mut n = 0;
        let overflow = &mut self.inbox_overflow;
        self.link.receive(bytes, |frame| match inbox.get_mut(n) {
            Some(slot) => {
                *slot = Some(frame.message);
                n += 1;
            }
            None => *overflow += 1,
        });
        let (link, errors) = (&mut self.link, &mut self.encode_errors);
        let now = Instant::from_micros(now_us);
        self.node
            .poll(now, inbox.iter().flatten(), &mut |o| match o {
                Output::Radio { to, message } => {
                    let mut buf = [0u8; MAX_FRAME_LEN];
                    match link.encode(message, timestamp(now_us), &mut buf) {
                        Ok(len) => on(Event::Radio {
                            to,
                            frame: &buf[..len],
                        }),
                        Err(_) => *errors += 1,
                    }
                }
                Output::StateChanged { from, to } => on(Event::State { from, to }),
                Output::Autopilot(AutopilotOutput::Setpoint { enu, .. }) => {
                    on(Event::Setpoint(enu))
                }
                Output::Autopilot(_) => {}
            });
    }
}

/// 64-bit FNV-1a, over the bytes of what is hashed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fnv(pub u64);

impl Default for Fnv {
    fn default() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv {
    /// Eats bytes.
    pub fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    /// Eats an f64's bits.
    pub fn f64(&mut self, x: f64) {
        self.bytes(&x.to_bits().to_le_bytes());
    }
}

impl fmt::Display for Fnv {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// A cycle counter of the platform (the image's SysTick); the host has none.
pub type Cycles<'c> = Option<&'c mut dyn FnMut() -> u64>;
