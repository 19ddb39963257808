//! The drone's top-level state machine.
//!
//! A [`Node`] owns plan reception, the trajectory solver, the negotiation
//! and the flight clock. The caller owns time and transport:
//! [`Node::poll`]`(now, inbox, outbox)` consumes the messages received since
//! the last call, emits everything due through `outbox` (radio messages
//! with a [`Destination`], autopilot output, state changes) and returns the
//! instant it wants to be polled next. Every state transition is in one
//! `match` (`transition.rs`).
//!
//! States are the protocol's [`DroneState`]s, reported in a heartbeat to
//! everyone every `heartbeat_period` and at once on every change:
//!
//! ```text
//! Idle ─header─► PlanIncomplete ─complete─► Planning ─QP ok─► Negotiating ─agreed─► Ready
//!                      │ rejected                │ QP failed       │ failed/stalled      │ Launch
//!                      ▼                         ▼                 ▼                     ▼
//!                 Error{0x07xx}              Error{0x06xx}     Error{0x01xx..0x05xx}   Flying ─end─► Holding
//!  Hold: Ready/Flying → Holding; Resume: back (the flight clock pauses while holding)
//!  Abort: any → Error{0x0800}; airborne drones hold their position and are told to land
//!  A header of a newer plan restarts from PlanIncomplete, except while airborne on a
//!  trajectory (Flying, or Holding mid-trajectory): that plan is kept and taken up
//!  once the trajectory is over.
//! ```

mod cadence;
mod clock;
mod config;
pub mod error_code;
mod link;
mod monitoring;
mod output;
mod phase;
mod solver;
mod transition;

pub use config::{ConfigError, NodeConfig};
pub use link::{Link, LinkStats};
pub use output::{AutopilotOutput, Destination, NodeStats, Output};
pub use solver::{
    build_qp, build_qp_ranked, violated_dropped_qp, QpPlanner, SolveError, SolveReport,
    TrajectorySolver, DROPPED_VIOLATION_TOLERANCE, MAX_NEIGHBOUR_PASSES,
};

use protocol::{DroneMask, DroneState, Heartbeat, Message};

use cadence::{Cadence, Cadences, Repeats};
use clock::FlightClock;
use phase::{Event, Phase};

use crate::mavlink_out::{AutopilotFrame, CompanionStatus, PositionTargetNed};
use crate::monitor::Monitor;
use crate::negotiation::{Negotiator, Setup};
use crate::reception::{Availability, Reception};
use crate::setpoint::{self, Setpoint};
use crate::time::{earliest, Duration, Instant};
use crate::timeline::{Limits, Timeline};

/// What the drone tells its autopilot to do.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// Nothing yet (no setpoints).
    None,
    /// Hold this position.
    Hold([f64; 3]),
    /// Fly the agreed timeline on the flight clock.
    Track,
}

/// Storage that is either the solver's scratch (while planning) or the
/// negotiation (from then on): the two are never needed at the same time.
// Sharing that storage is the point; there is no heap to box into.
#[allow(clippy::large_enum_variant)]
enum Work<X> {
    Idle,
    Solving(X),
    Negotiation(Negotiator),
}

/// The drone: plan reception, QP, negotiation, flight, setpoints.
/// Fixed size; see [`NODE_BUDGET_BYTES`].
pub struct Node<S: TrajectorySolver> {
    cfg: NodeConfig,
    solver: S,
    reception: Reception,
    work: Work<S::Scratch>,
    phase: Phase,
    /// The plan being planned / negotiated / flown (a copy: reception may
    /// move on to a newer one meanwhile).
    plan_id: u32,
    index: Option<u8>,
    limits: Limits,
    /// The negotiation parameters of that plan.
    setup: Setup,
    frame: AutopilotFrame,
    motion: Motion,
    clock: FlightClock,
    cadence: Cadences,
    last_command_seq: Option<u16>,
    stats: NodeStats,
    monitor: Monitor,
    /// Peers whose last heartbeat said `Deviating`.
    peers_deviating: DroneMask,
}

/// Memory the node needs besides the QP solver, at the maximum capacities:
/// the QP input's storage, which the negotiation reuses once the QP is
/// solved, plan reception and the node's own state. Embedded profile (64
/// waypoints, 16 drones): 16 KiB (QP input 6 416 B on thumbv7em, reception
/// 2 880 B, own state ~400 B), checked at compile time on 32-bit targets
/// such as thumbv7em and by a test on the host. Host profile (512 × 64):
/// 128 KiB, checked by the test.
pub const NODE_OWN_BUDGET_BYTES: usize = if protocol::capacity::BUILD_IS_EMBEDDED {
    16 * 1024
} else {
    128 * 1024
};

/// Memory budget of the whole node with the onboard QP. Embedded profile:
/// the issue's target of 64 KiB (on the host it is ~63.5 KB: the QP solver
/// 53 472 B, its input 6 424 B (f32 data, shared with the negotiation),
/// reception and the node's own state ~3.5 KB). Host profile: 1 MiB, for a
/// companion computer with megabytes (`docs/protocol.md` has the measured
/// sizes). A test checks `size_of::<OnboardNode>()` against it.
pub const NODE_BUDGET_BYTES: usize = if protocol::capacity::BUILD_IS_EMBEDDED {
    64 * 1024
} else {
    1024 * 1024
};

#[cfg(target_pointer_width = "32")]
const _: () = assert!(
    core::mem::size_of::<OnboardNode>() - core::mem::size_of::<QpPlanner>()
        <= NODE_OWN_BUDGET_BYTES,
    "the onboard node's own state exceeds its memory budget"
);

// The core and the wire format agree on the capacities.
const _: () = assert!(
    crate::MAX_WAYPOINTS == protocol::MAX_WAYPOINTS
        && crate::MAX_DRONES == protocol::MAX_DRONES
        && crate::timeline::MAX_INTERVALS == protocol::messages::MAX_INTERVALS
);

/// The node with the onboard QP.
pub type OnboardNode = Node<QpPlanner>;

impl<S: TrajectorySolver> Node<S> {
    /// A node in `Idle`.
    pub fn new(cfg: NodeConfig, solver: S) -> Result<Self, ConfigError> {
        cfg.validate()?;
        Ok(Self::idle(cfg, solver))
    }

    /// [`Node::new`] in a `const`: a node built at compile time, in a
    /// static, as a microcontroller needs it (its stack cannot hold the
    /// temporaries of building ~64 KB at run time).
    ///
    /// # Panics
    /// If `cfg` is invalid ([`NodeConfig::validate`]); in a `const` that is
    /// a compile error.
    pub const fn new_const(cfg: NodeConfig, solver: S) -> Self {
        assert!(cfg.validate().is_ok(), "invalid NodeConfig");
        Self::idle(cfg, solver)
    }

    const fn idle(cfg: NodeConfig, solver: S) -> Self {
        let setpoint_period = Duration::from_micros(1_000_000 / cfg.setpoint_rate_hz as u64);
        Node {
            cfg,
            solver,
            reception: Reception::new(cfg.reception, cfg.sysid, cfg.expected_index),
            work: Work::Idle,
            phase: Phase::Idle,
            plan_id: 0,
            index: None,
            limits: Limits {
                v_max: 0.0,
                a_max: 0.0,
            },
            setup: Setup::NONE,
            frame: AutopilotFrame {
                origin_enu: cfg.autopilot_origin_enu,
                yaw: 0.0,
            },
            motion: Motion::None,
            clock: FlightClock::IDLE,
            cadence: Cadences {
                heartbeat: Cadence::every(cfg.heartbeat_period),
                autopilot_heartbeat: Cadence::every(cfg.autopilot_heartbeat_period),
                setpoint: Cadence::every(setpoint_period),
                land: Repeats::NONE,
            },
            last_command_seq: None,
            stats: NodeStats::ZERO,
            monitor: Monitor::new(cfg.monitor, cfg.monitor.floor_m),
            peers_deviating: DroneMask::EMPTY,
        }
    }

    /// Current state.
    pub fn state(&self) -> DroneState {
        self.phase.wire()
    }

    /// The configuration.
    pub fn config(&self) -> &NodeConfig {
        &self.cfg
    }

    /// Plan reception (status, the last complete plan).
    pub fn reception(&self) -> &Reception {
        &self.reception
    }

    /// The negotiation (phase, round, final vector), once the QP is solved.
    pub fn negotiator(&self) -> Option<&Negotiator> {
        match &self.work {
            Work::Negotiation(n) => Some(n),
            _ => None,
        }
    }

    fn negotiator_mut(&mut self) -> Option<&mut Negotiator> {
        match &mut self.work {
            Work::Negotiation(n) => Some(n),
            _ => None,
        }
    }

    /// The solver.
    pub fn solver(&self) -> &S {
        &self.solver
    }

    /// The solver, mutable: an in-flight re-solve (`qp::ResolvePath`)
    /// falls back to it. The node itself only runs it while Planning.
    pub fn solver_mut(&mut self) -> &mut S {
        &mut self.solver
    }

    /// The plan this node works on (planning, negotiating or flying).
    pub fn plan_id(&self) -> u32 {
        self.plan_id
    }

    /// This drone's formation index, once it has a plan.
    pub fn index(&self) -> Option<u8> {
        self.index
    }

    /// The hard limits of the plan (as used onboard: the plan's f32
    /// values less [`crate::timeline::LIMIT_MARGIN`]).
    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// The agreed timeline (Ready and later).
    pub fn timeline(&self) -> Option<&Timeline> {
        self.negotiator().and_then(Negotiator::timeline)
    }

    /// Counters.
    pub fn stats(&self) -> NodeStats {
        let mut s = self.stats;
        s.negotiation = self.negotiator().map(Negotiator::stats).unwrap_or_default();
        s
    }

    /// When the trajectory of the current plan starts (its t = 0, local
    /// clock), once launched: the Launch's shared `start_at`, or its receipt
    /// when it came late or without one.
    pub fn trajectory_start(&self) -> Option<Instant> {
        self.clock.start()
    }

    /// Trajectory time at `now` (s since launch, holds excluded), while flying.
    pub fn flight_time(&self, now: Instant) -> Option<f64> {
        match self.motion {
            Motion::Track => Some(self.clock.time(now)),
            _ => None,
        }
    }

    /// The setpoint the autopilot should follow at `now`, if any.
    pub fn setpoint_at(&self, now: Instant) -> Option<Setpoint> {
        let t = self.flight_time(now).unwrap_or(0.0);
        match self.motion {
            Motion::None => None,
            Motion::Hold(p) => Some(Setpoint::hold(t, p)),
            // Launched, before the shared start: at rest on P_0 (the
            // trajectory's t = 0 sample already moves with u_0).
            Motion::Track if self.clock.start().is_some_and(|t0| now < t0) => self
                .timeline()
                .map(|tl| Setpoint::hold(0.0, tl.waypoints.points()[0])),
            Motion::Track => self.timeline().map(|tl| {
                self.clock
                    .scaled(now, setpoint::sample(tl, self.limits.a_max, t))
            }),
        }
    }

    fn heartbeat(&self, now: Instant) -> Heartbeat {
        // The plan worked on, else the one being received (or rejected).
        let plan_id = match self.plan_id {
            0 => self.reception.current_plan_id(),
            id => id,
        };
        Heartbeat {
            state: self.phase.wire(),
            plan_id,
            drone_index: self.index.unwrap_or(Heartbeat::NO_INDEX),
            round: self.negotiator().map_or(0, Negotiator::round),
            uptime_ms: now.millis() as u32,
        }
    }

    /// Whether a new plan can be taken now: never on a trajectory; after a
    /// flight (finished or aborted, hovering) only one that starts here;
    /// before the launch (Ready at the start, or held there) any.
    fn availability(&self) -> Availability {
        match self.motion {
            _ if self.phase.airborne_on_trajectory() => Availability::Airborne,
            Motion::Hold(p) if !self.phase.before_launch() => {
                Availability::HoveringAt(p.map(|x| x as f32))
            }
            _ => Availability::Free,
        }
    }

    /// Processes `inbox`, runs what is due at `now`, emits through `outbox`.
    /// Returns the next instant the node wants to be polled at (`now` itself
    /// while there is work left, e.g. right after a plan completed).
    pub fn poll<'m>(
        &mut self,
        now: Instant,
        inbox: impl IntoIterator<Item = &'m Message>,
        outbox: &mut impl FnMut(Output<'_>),
    ) -> Option<Instant> {
        for msg in inbox {
            self.on_message(now, msg, outbox);
        }
        self.monitor_step(now, outbox);
        self.state_work(now, outbox);
        [
            self.serve_negotiation(now, outbox),
            self.serve_reception(now, outbox),
            Some(self.send_heartbeat(now, outbox)),
            Some(self.send_autopilot_heartbeat(now, outbox)),
            self.send_setpoint(now, outbox),
            self.send_land(now, outbox),
            self.state_deadline(now),
        ]
        .into_iter()
        .fold(None, earliest)
    }

    /// The work of the current phase.
    fn state_work(&mut self, now: Instant, out: &mut impl FnMut(Output<'_>)) {
        match self.phase {
            Phase::Planning { reported: false } => {
                self.phase = Phase::Planning { reported: true };
            }
            Phase::Planning { reported: true } => {
                let event = self.plan_step(now);
                self.transition(now, event, out);
            }
            Phase::Flying => {
                let end = self
                    .timeline()
                    .map_or(0.0, |tl| setpoint::end_time(tl, self.limits.a_max));
                if self.flight_time(now).is_some_and(|t| t >= end) {
                    self.transition(now, Event::TrajectoryDone, out);
                }
            }
            _ => {}
        }
    }

    /// When the current phase wants to run again.
    fn state_deadline(&self, now: Instant) -> Option<Instant> {
        match self.phase {
            Phase::Planning { .. } => Some(now),
            Phase::Flying => Some(self.cadence.setpoint.next()),
            _ => None,
        }
    }

    /// The negotiation's messages (it keeps serving peers, with help and
    /// commit relays, after it agreed), and its outcome. Commits go to the
    /// ground too: it reports (and checks) what every drone adopted.
    fn serve_negotiation(
        &mut self,
        now: Instant,
        out: &mut impl FnMut(Output<'_>),
    ) -> Option<Instant> {
        let mut sent = 0u32;
        let deadline = match &mut self.work {
            Work::Negotiation(n) => n.poll(now, &mut |m: &Message| {
                sent += 1;
                let to = match m {
                    Message::Commit(_) => Destination::Everyone,
                    _ => Destination::Peers,
                };
                out(Output::Radio { to, message: m })
            }),
            _ => None,
        };
        self.stats.messages_out += sent;
        if self.phase == Phase::Negotiating {
            use crate::negotiation::Phase as Negotiation;
            match self
                .negotiator()
                .map_or(Negotiation::Idle, Negotiator::phase)
            {
                Negotiation::Agreed => self.transition(now, Event::Agreed, out),
                Negotiation::Failed(f) => {
                    let code = error_code::of_failure(f);
                    self.transition(now, Event::NegotiationFailed(code), out)
                }
                _ => {}
            }
        }
        deadline
    }

    /// Plan acknowledgements to the ground.
    fn serve_reception(
        &mut self,
        now: Instant,
        out: &mut impl FnMut(Output<'_>),
    ) -> Option<Instant> {
        let mut acks = 0u32;
        let deadline = self.reception.poll(now, &mut |m: &Message| {
            acks += 1;
            out(Output::Radio {
                to: Destination::Ground,
                message: m,
            })
        });
        self.stats.messages_out += acks;
        deadline
    }

    /// The radio HEARTBEAT, every period and at once on a state change.
    fn send_heartbeat(&mut self, now: Instant, out: &mut impl FnMut(Output<'_>)) -> Instant {
        if self.cadence.heartbeat.due(now) {
            let hb = Message::Heartbeat(self.heartbeat(now));
            out(Output::Radio {
                to: Destination::Everyone,
                message: &hb,
            });
            self.stats.messages_out += 1;
            self.cadence.heartbeat.sent(now);
        }
        self.cadence.heartbeat.next()
    }

    /// The companion HEARTBEAT to the autopilot.
    fn send_autopilot_heartbeat(
        &mut self,
        now: Instant,
        out: &mut impl FnMut(Output<'_>),
    ) -> Instant {
        if self.cadence.autopilot_heartbeat.due(now) {
            let status = match self.phase.wire() {
                DroneState::Flying
                | DroneState::Holding
                | DroneState::Finished
                | DroneState::Deviating { .. } => CompanionStatus::Active,
                DroneState::Error { .. } => CompanionStatus::Critical,
                _ => CompanionStatus::Standby,
            };
            out(Output::Autopilot(AutopilotOutput::Heartbeat(status)));
            self.cadence.autopilot_heartbeat.sent(now);
        }
        self.cadence.autopilot_heartbeat.next()
    }

    /// The setpoint stream, on its grid, once there is anything to hold or fly.
    fn send_setpoint(&mut self, now: Instant, out: &mut impl FnMut(Output<'_>)) -> Option<Instant> {
        if self.motion == Motion::None {
            return None;
        }
        if self.cadence.setpoint.due(now) {
            if let Some(enu) = self.setpoint_at(now) {
                let ned = PositionTargetNed::from_setpoint(&enu, &self.frame, now.millis() as u32);
                out(Output::Autopilot(AutopilotOutput::Setpoint { enu, ned }));
                self.stats.setpoints += 1;
            }
            self.cadence.setpoint.ticked(now);
        }
        Some(self.cadence.setpoint.next())
    }

    /// The land requests after an abort.
    fn send_land(&mut self, now: Instant, out: &mut impl FnMut(Output<'_>)) -> Option<Instant> {
        if self.cadence.land.due(now) {
            out(Output::Autopilot(AutopilotOutput::Land));
            self.cadence.land.sent(now);
        }
        self.cadence.land.next()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_node_fits_its_memory_budget() {
        let size = core::mem::size_of::<OnboardNode>();
        let qp = core::mem::size_of::<QpPlanner>();
        std::println!(
            "Node ({} profile, {}) {size} B: QpPlanner {qp} B, QpInput {} B (shared with Negotiator {} B), Reception {} B",
            protocol::capacity::BUILD_NAME,
            protocol::capacity::BUILD,
            core::mem::size_of::<crate::qp::QpInput>(),
            core::mem::size_of::<Negotiator>(),
            core::mem::size_of::<Reception>(),
        );
        let own = size - qp;
        assert!(own <= NODE_OWN_BUDGET_BYTES, "node's own state is {own} B");
        assert!(
            size <= NODE_BUDGET_BYTES,
            "Node is {size} B, budget {NODE_BUDGET_BYTES} B (QP solver {qp} B of it)"
        );
    }
}
