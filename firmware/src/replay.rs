//! One drone's node and radio link ([`Session`]), stepped tick by tick
//! over recorded input, and the report both the image and the host print
//! ([`run`]).
//!
//! The recorder (`tests/recording.rs`) steps four [`Session`]s with the same
//! [`Session::step`] and records what drone 0 receives, so the replay of
//! drone 0 is exactly the recorded run: every byte its peers answered with
//! was computed from the bytes this code sent.

use core::fmt::{self, Write};

use onboard::node::{AutopilotOutput, Destination, Link, NodeConfig, Output, QpPlanner};
use onboard::setpoint::Setpoint;
use onboard::{Instant, OnboardNode};
use protocol::{DroneState, Message, SigningKey, Timestamp, MAX_FRAME_LEN};

use crate::resolve::{self, Resolve};
use crate::script::Script;

/// The swarm's signing key in the recording (a test key).
pub const KEY: [u8; 32] = [0x5A; 32];
/// Most frames one record may hold; one is the normal case.
pub const MAX_INBOX: usize = 4;
/// Setpoints hashed in the report.
pub const FIRST_SETPOINTS: u32 = 20;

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

#[derive(Default)]
struct Tally {
    radio: Fnv,
    radio_frames: u32,
    radio_bytes: u64,
    setpoints: Fnv,
    setpoint_count: u32,
    first_setpoint: Option<Setpoint>,
    solve_cycles: Option<u64>,
    max_step_cycles: u64,
}

/// Replays `script` into `s`, then re-solves its QP in flight with `r`
/// ([`resolve::report`]), and writes the report to `out`. Lines that
/// start with `# ` are the platform's own (cycle counts); the others are
/// the same on every platform that computes the same numbers.
pub fn run(
    s: &mut Session,
    r: &mut Resolve,
    script: &Script<'_>,
    out: &mut dyn Write,
    mut cycles: Cycles<'_>,
) -> fmt::Result {
    let mut t = Tally::default();
    let mut records = script.session().peekable();
    writeln!(
        out,
        "replay: {} ticks of {} us, {} records",
        script.ticks,
        script.tick_us,
        script.session().count()
    )?;
    for tick in 0..script.ticks {
        let now_us = u64::from(tick) * u64::from(script.tick_us);
        let mut fed = false;
        while let Some(r) = records.next_if(|r| r.tick == tick) {
            step_counted(s, now_us, r.bytes, out, &mut t, &mut cycles)?;
            fed = true;
        }
        if !fed {
            step_counted(s, now_us, &[], out, &mut t, &mut cycles)?;
        }
    }
    report_session(s, &t, out)?;
    if let Some(c) = t.solve_cycles {
        writeln!(out, "# solve poll: {c} cycles")?;
    }
    writeln!(out, "# longest poll: {} cycles", t.max_step_cycles)?;
    replay_bad_input(s, script, out)?;
    resolve::report(s, r, out, &mut cycles)?;
    writeln!(out, "end of replay")
}

fn step_counted(
    s: &mut Session,
    now_us: u64,
    bytes: &[u8],
    out: &mut dyn Write,
    t: &mut Tally,
    cycles: &mut Cycles<'_>,
) -> fmt::Result {
    let start = cycles.as_mut().map_or(0, |c| c());
    let mut solved = false;
    let mut result = Ok(());
    s.step(now_us, bytes, &mut |e| match e {
        Event::Radio { frame, .. } => {
            t.radio.bytes(frame);
            t.radio_frames += 1;
            t.radio_bytes += frame.len() as u64;
        }
        Event::State { from, to } => {
            solved |= from == DroneState::Planning;
            result = result.and(writeln!(
                out,
                "t {}.{:03} s: {from:?} -> {to:?}",
                now_us / 1_000_000,
                now_us / 1_000 % 1_000
            ));
        }
        Event::Setpoint(sp) => {
            if t.setpoint_count < FIRST_SETPOINTS {
                hash_setpoint(&mut t.setpoints, &sp);
                t.first_setpoint.get_or_insert(sp);
            }
            t.setpoint_count += 1;
        }
    });
    let spent = cycles.as_mut().map_or(0, |c| c()).wrapping_sub(start);
    t.max_step_cycles = t.max_step_cycles.max(spent);
    if solved && cycles.is_some() {
        t.solve_cycles = Some(spent);
    }
    result
}

fn hash_setpoint(h: &mut Fnv, sp: &Setpoint) {
    h.f64(sp.t);
    for x in sp
        .position
        .iter()
        .chain(&sp.velocity)
        .chain(&sp.acceleration)
    {
        h.f64(*x);
    }
}

fn report_session(s: &Session, t: &Tally, out: &mut dyn Write) -> fmt::Result {
    let node = &s.node;
    writeln!(out, "state {:?}, plan {:08x}", node.state(), node.plan_id())?;
    let sol = node.solver().solver().solution();
    let stats = node.stats();
    let objective = stats.solve.map_or(f64::NAN, |r| r.objective);
    writeln!(
        out,
        "qp: status {}, iterations {}, objective {objective} ({:016x})",
        sol.status,
        sol.iterations,
        objective.to_bits()
    )?;
    if let Some(tl) = node.timeline() {
        let mut h = Fnv::default();
        tl.waypoints
            .points()
            .iter()
            .flatten()
            .for_each(|&x| h.f64(x));
        writeln!(out, "waypoints: {} fnv {h}", tl.waypoints.len())?;
        let mut h = Fnv::default();
        tl.intervals
            .codes()
            .iter()
            .for_each(|c| h.bytes(&c.to_le_bytes()));
        writeln!(
            out,
            "committed intervals: {} digest {:08x} fnv {h}, total {} s",
            tl.intervals.len(),
            tl.intervals.digest(),
            tl.intervals.total()
        )?;
    } else {
        writeln!(out, "waypoints: none (no agreed timeline)")?;
    }
    let n = t.setpoint_count.min(FIRST_SETPOINTS);
    writeln!(out, "first {n} setpoints: fnv {}", t.setpoints)?;
    if let Some(sp) = t.first_setpoint {
        writeln!(out, "first setpoint: t {} position {:?}", sp.t, sp.position)?;
    }
    writeln!(
        out,
        "setpoints {}, radio out {} frames {} bytes fnv {}",
        t.setpoint_count, t.radio_frames, t.radio_bytes, t.radio
    )?;
    let neg = stats.negotiation;
    writeln!(
        out,
        "node: messages in {} out {}, negotiation {neg:?}",
        stats.messages_in, stats.messages_out
    )?;
    link_line(s, out)
}

fn link_line(s: &Session, out: &mut dyn Write) -> fmt::Result {
    let l = s.link.stats();
    writeln!(
        out,
        "link: frames in {} rejected {} bytes in {}, inbox overflow {}, encode errors {}",
        l.frames_in, l.rejected_in, l.bytes_in, s.inbox_overflow, s.encode_errors
    )
}

/// Feeds each corrupted sequence on its own tick after the session and
/// reports what the link accepted and rejected, and why.
fn replay_bad_input(s: &mut Session, script: &Script<'_>, out: &mut dyn Write) -> fmt::Result {
    let messages_before = s.node.stats().messages_in;
    for (i, (label, bytes)) in script.bad_input().enumerate() {
        let tick = u64::from(script.ticks) + i as u64;
        let before = s.link.stats();
        s.step(tick * u64::from(script.tick_us), bytes, &mut |_| {});
        let after = s.link.stats();
        writeln!(
            out,
            "bad input {}: {} bytes, accepted {}, rejected {}, last error {:?}",
            char::from(label),
            bytes.len(),
            after.frames_in - before.frames_in,
            after.rejected_in - before.rejected_in,
            s.link.last_error()
        )?;
    }
    writeln!(
        out,
        "after bad input: state {:?}, messages in +{}",
        s.node.state(),
        s.node.stats().messages_in - messages_before
    )?;
    link_line(s, out)
}
