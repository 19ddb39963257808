//! The drone's top-level state machine.
//!
//! A [`Node`] owns plan reception, the trajectory solver, the negotiation
//! and the flight clock. The caller owns time and transport:
//! [`Node::poll`]`(now, inbox, outbox)` consumes the messages received since
//! the last call, emits everything due through `outbox` (radio messages
//! with a [`Destination`], autopilot output, state changes) and returns the
//! instant it wants to be polled next. Every state transition is in one
//! `match` ([`Node::transition`]).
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

mod link;
mod monitoring;
mod solver;

pub use link::{Link, LinkStats};
pub use monitoring::enu_of_local_ned;
pub use solver::{
    build_qp, build_qp_ranked, violated_dropped_qp, QpPlanner, SolveError, SolveReport,
    TrajectorySolver, DROPPED_VIOLATION_TOLERANCE, MAX_NEIGHBOUR_PASSES,
};

use core::fmt;

use protocol::{Command, CommandAction, DroneMask, DroneState, Heartbeat, Message};

use crate::mavlink_out::{ned_yaw_of_enu, AutopilotFrame, CompanionStatus, PositionTargetNed};
use crate::monitor::{trip_threshold, Monitor, MonitorConfig};
use crate::negotiation::{Failure, NegotiationConfig, NegotiationStats, Negotiator, Phase, Setup};
use crate::reception::{Availability, Reception, ReceptionConfig, ReceptionEvent};
use crate::setpoint::{self, Setpoint, DEFAULT_RATE_HZ, MIN_RATE_HZ};
use crate::time::{earliest, Duration, Instant};
use crate::timeline::{Limits, Timeline, Waypoints};

/// Error codes carried in `DroneState::Error { code }`: category in the high
/// byte, detail (often a drone index) in the low byte.
pub mod error_code {
    /// Negotiation stalled; low byte = lowest missing drone.
    pub const STALLED: u16 = 0x0100;
    /// Commits missing; low byte = lowest drone whose commit is missing.
    pub const COMMIT_MISSING: u16 = 0x0200;
    /// A drone committed another vector; low byte = that drone.
    pub const DISAGREEMENT: u16 = 0x0300;
    /// A neighbour reported an error while negotiating; low byte = that drone.
    pub const PEER_FAILED: u16 = 0x0400;
    /// No agreement within the plan's `max_rounds`.
    pub const ROUNDS_EXCEEDED: u16 = 0x0500;
    /// The QP failed; low byte = `SolveError::detail`.
    pub const QP_FAILED: u16 = 0x0600;
    /// The plan was rejected; low byte = PlanError kind (1 zero id,
    /// 2 waypoint count, 3 drone count, 4 drone index, 5 non-finite,
    /// 6 out of range, 7 content digest).
    pub const PLAN_REJECTED: u16 = 0x0700;
    /// Aborted by the ground.
    pub const ABORTED: u16 = 0x0800;
    /// The waypoints and t_s do not form a timeline; low byte =
    /// [`timeline_detail`] of the cause (5: the limits need an interval
    /// longer than peers accept).
    pub const TIMELINE: u16 = 0x0900;

    use crate::timeline::TimelineError;

    /// The low byte of [`TIMELINE`] for `e`.
    pub const fn timeline_detail(e: TimelineError) -> u16 {
        match e {
            TimelineError::Length => 1,
            TimelineError::BadCode => 2,
            TimelineError::Mismatch => 3,
            TimelineError::NotFinite => 4,
            TimelineError::TooLong => 5,
        }
    }

    /// A code in words, for logs and the ground's console:
    /// `describe(0x0104)` reads "negotiation stalled: nothing from drone 4".
    pub const fn describe(code: u16) -> Description {
        Description(code)
    }

    /// See [`describe`].
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub struct Description(pub u16);

    impl core::fmt::Display for Description {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            let (what, low) = (self.0 & 0xFF00, self.0 & 0x00FF);
            match what {
                STALLED => write!(f, "negotiation stalled: nothing from drone {low}"),
                COMMIT_MISSING => write!(f, "commit of drone {low} missing"),
                DISAGREEMENT => write!(f, "drone {low} committed another vector"),
                PEER_FAILED => write!(f, "drone {low} reported an error while negotiating"),
                ROUNDS_EXCEEDED => f.write_str("no agreement within max_rounds"),
                QP_FAILED => match low {
                    1 => f.write_str("QP failed: the plan does not build a QP"),
                    2 => f.write_str("QP failed: solver setup"),
                    3 => f.write_str("QP failed: its solution is not a trajectory"),
                    0x10..=0x1F => write!(f, "QP failed: solver status {}", low - 0x10),
                    _ => write!(f, "QP failed (detail {low})"),
                },
                PLAN_REJECTED => write!(f, "plan rejected (kind {low})"),
                ABORTED => f.write_str("aborted by the ground"),
                TIMELINE => match low {
                    1 => f.write_str("timeline: interval count out of range"),
                    2 => f.write_str("timeline: an interval is not a positive finite f32"),
                    3 => f.write_str("timeline: waypoint and interval counts do not match"),
                    4 => f.write_str("timeline: a waypoint is not finite"),
                    5 => write!(
                        f,
                        "timeline: the QP's waypoints need an interval over {} × t_s to meet \
                         v_max/a_max (the formation change asks more than the limits give; \
                         give it more distance before the narrowest point, or wider limits)",
                        crate::negotiation::MAX_INTERVAL_STRETCH
                    ),
                    _ => f.write_str("waypoints and t_s do not form a timeline"),
                },
                _ => write!(f, "unknown error"),
            }
        }
    }
}

/// Where a radio message goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Destination {
    /// The ground station (PLAN_ACK).
    Ground,
    /// The other drones (negotiation).
    Peers,
    /// Ground and drones (HEARTBEAT).
    Everyone,
}

/// Output towards the autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AutopilotOutput {
    /// A setpoint: the ENU sample and its MAVLink numbers.
    Setpoint {
        /// Trajectory sample, ENU.
        enu: Setpoint,
        /// SET_POSITION_TARGET_LOCAL_NED fields.
        ned: PositionTargetNed,
    },
    /// Time for the companion HEARTBEAT (1 Hz).
    Heartbeat(CompanionStatus),
    /// Ask the autopilot to land here (after an abort; repeated 3 times).
    Land,
}

/// One item of the node's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output<'a> {
    /// A protocol message to send.
    Radio {
        /// To whom.
        to: Destination,
        /// What.
        message: &'a Message,
    },
    /// Something for the autopilot.
    Autopilot(AutopilotOutput),
    /// The state changed (for logs).
    StateChanged {
        /// Before.
        from: DroneState,
        /// After.
        to: DroneState,
    },
}

/// A configuration value out of range.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigError {
    /// `setpoint_rate_hz` below [`MIN_RATE_HZ`] or above 1000.
    SetpointRate,
    /// A period or timeout is zero.
    ZeroPeriod,
    /// The monitor's clear fraction is outside (0, 1] or its floor ≤ 0.
    Monitor,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::SetpointRate => {
                write!(f, "setpoint rate must be in {MIN_RATE_HZ}..=1000 Hz")
            }
            ConfigError::ZeroPeriod => f.write_str("periods and timeouts must be > 0"),
            ConfigError::Monitor => {
                f.write_str("monitor clear fraction must be in (0, 1] and its floor > 0")
            }
        }
    }
}

impl core::error::Error for ConfigError {}

/// Everything a node is configured with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeConfig {
    /// MAVLink system id of this drone (plans are addressed to it).
    pub sysid: u8,
    /// Formation index this drone must have, if known (plans for another
    /// index are rejected).
    pub expected_index: Option<u8>,
    /// Setpoint rate, Hz (default 20).
    pub setpoint_rate_hz: u16,
    /// Radio heartbeat period (default 1 s).
    pub heartbeat_period: Duration,
    /// Companion HEARTBEAT period to the autopilot (default 1 s).
    pub autopilot_heartbeat_period: Duration,
    /// The autopilot's local origin in plan ENU coordinates, m.
    pub autopilot_origin_enu: [f64; 3],
    /// Plan acknowledgement timing.
    pub reception: ReceptionConfig,
    /// Negotiation timing.
    pub negotiation: NegotiationConfig,
    /// The swarm clock at this node's `Instant::ZERO`: µs since
    /// 2015-01-01 00:00:00 UTC (`protocol::sign::SIGNING_EPOCH_UNIX_SECS`, the MAVLink
    /// signing epoch). A Launch's `start_at` is on that clock; the host
    /// supplies the offset (system clock on a drone, simulated clock in
    /// SITL). Default 0: `Instant`s are swarm-clock µs already.
    pub swarm_clock_at_zero: u64,
    /// The in-flight monitor ([`crate::monitor`]).
    pub monitor: MonitorConfig,
}

impl NodeConfig {
    /// Defaults for drone `sysid`.
    pub const fn new(sysid: u8) -> Self {
        NodeConfig {
            sysid,
            expected_index: None,
            setpoint_rate_hz: DEFAULT_RATE_HZ,
            heartbeat_period: Duration::from_secs(1),
            autopilot_heartbeat_period: Duration::from_secs(1),
            autopilot_origin_enu: [0.0; 3],
            reception: ReceptionConfig::DEFAULT,
            negotiation: NegotiationConfig::DEFAULT,
            swarm_clock_at_zero: 0,
            monitor: MonitorConfig::DEFAULT,
        }
    }

    /// Checks the ranges.
    pub const fn validate(&self) -> Result<(), ConfigError> {
        if self.setpoint_rate_hz < MIN_RATE_HZ || self.setpoint_rate_hz > 1000 {
            return Err(ConfigError::SetpointRate);
        }
        let periods = [
            self.heartbeat_period,
            self.autopilot_heartbeat_period,
            self.reception.ack_quiet,
            self.reception.ack_max_interval,
            self.negotiation.retransmit,
            self.negotiation.stall_timeout,
            self.monitor.link_timeout,
        ];
        let mut i = 0;
        while i < periods.len() {
            if periods[i].micros() == 0 {
                return Err(ConfigError::ZeroPeriod);
            }
            i += 1;
        }
        let c = self.monitor.clear_fraction;
        if !(c > 0.0 && c <= 1.0 && self.monitor.floor_m > 0.0) {
            return Err(ConfigError::Monitor);
        }
        Ok(())
    }
}

/// Counters of a node.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NodeStats {
    /// Messages taken from the inbox.
    pub messages_in: u32,
    /// Radio messages emitted.
    pub messages_out: u32,
    /// Setpoints emitted.
    pub setpoints: u32,
    /// The last QP solve.
    pub solve: Option<SolveReport>,
    /// Negotiation counters.
    pub negotiation: NegotiationStats,
}

impl NodeStats {
    const ZERO: NodeStats = NodeStats {
        messages_in: 0,
        messages_out: 0,
        setpoints: 0,
        solve: None,
        negotiation: NegotiationStats::ZERO,
    };
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Resume {
    Nothing,
    Ready,
    Flying,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    None,
    Hold([f64; 3]),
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

#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    PlanStarted,
    PlanCompleted,
    PlanRejected(u16),
    Solved,
    SolveFailed(u16),
    Agreed,
    NegotiationFailed(u16),
    PeerError(u8),
    Command(CommandAction),
    TrajectoryDone,
    /// The monitor tripped (deviation, cm; `u16::MAX`: autopilot link lost).
    Deviated(u16),
    /// The monitor is within its clear level (or has nothing to judge).
    Recovered,
    /// A peer of this plan reported `Deviating`.
    PeerDeviating,
    /// No peer is `Deviating` any more.
    PeersClear,
}

/// The drone: plan reception, QP, negotiation, flight, setpoints.
/// Fixed size; see [`NODE_BUDGET_BYTES`].
pub struct Node<S: TrajectorySolver> {
    cfg: NodeConfig,
    solver: S,
    reception: Reception,
    work: Work<S::Scratch>,
    state: DroneState,
    resume: Resume,
    /// The plan being planned / negotiated / flown (a copy: reception may
    /// move on to a newer one meanwhile).
    plan_id: u32,
    index: Option<u8>,
    limits: Limits,
    frame: AutopilotFrame,
    motion: Motion,
    t0: Instant,
    /// Local start of the Launch being handled (None: on receipt).
    launch_start: Option<Instant>,
    /// t = 0 of the trajectory of the current plan, once launched.
    started_at: Option<Instant>,
    paused_at: Instant,
    paused_total: Duration,
    last_command_seq: Option<u16>,
    heartbeat_due: bool,
    next_heartbeat: Instant,
    next_setpoint: Instant,
    next_ap_heartbeat: Instant,
    lands_left: u8,
    next_land: Instant,
    setup: Setup,
    /// Set on entering Planning: the solve runs on the next poll, so the
    /// Planning state is reported (heartbeat, state change) before the
    /// solve takes its time.
    solve_deferred: bool,
    stats: NodeStats,
    monitor: Monitor,
    /// Peers whose last heartbeat said `Deviating`.
    peers_deviating: DroneMask,
    /// Holding because a peer deviates (not by command).
    sympathetic: bool,
    /// Since when the flight clock ramps back up after a monitor pause.
    ramp_start: Option<Instant>,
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
        Node {
            cfg,
            solver,
            reception: Reception::new(cfg.reception, cfg.sysid, cfg.expected_index),
            work: Work::Idle,
            state: DroneState::Idle,
            resume: Resume::Nothing,
            plan_id: 0,
            index: None,
            limits: Limits {
                v_max: 0.0,
                a_max: 0.0,
            },
            frame: AutopilotFrame {
                origin_enu: cfg.autopilot_origin_enu,
                yaw: 0.0,
            },
            motion: Motion::None,
            t0: Instant::ZERO,
            launch_start: None,
            started_at: None,
            paused_at: Instant::ZERO,
            paused_total: Duration::ZERO,
            last_command_seq: None,
            heartbeat_due: true,
            next_heartbeat: Instant::ZERO,
            next_setpoint: Instant::ZERO,
            next_ap_heartbeat: Instant::ZERO,
            lands_left: 0,
            next_land: Instant::ZERO,
            setup: Setup::NONE,
            solve_deferred: false,
            stats: NodeStats::ZERO,
            monitor: Monitor::new(cfg.monitor, cfg.monitor.floor_m),
            peers_deviating: DroneMask::EMPTY,
            sympathetic: false,
            ramp_start: None,
        }
    }

    /// Current state.
    pub fn state(&self) -> DroneState {
        self.state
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
        self.started_at
    }

    /// Trajectory time at `now` (s since launch, holds excluded), while flying.
    pub fn flight_time(&self, now: Instant) -> Option<f64> {
        match self.motion {
            Motion::Track => Some(
                now.saturating_since(self.t0).secs_f64()
                    - self.paused_total.secs_f64()
                    - self.ramp(now).2,
            ),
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
            Motion::Track if now < self.t0 => self
                .timeline()
                .map(|tl| Setpoint::hold(0.0, tl.waypoints.points()[0])),
            Motion::Track => self.timeline().map(|tl| {
                let sp = setpoint::sample(tl, self.limits.a_max, t);
                let (rate, rate_dot, _) = self.ramp(now);
                monitoring::time_scaled(sp, rate, rate_dot)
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
            state: self.state,
            plan_id,
            drone_index: self.index.unwrap_or(Heartbeat::NO_INDEX),
            round: self.negotiator().map_or(0, Negotiator::round),
            uptime_ms: now.millis() as u32,
        }
    }

    fn command_applies(&mut self, c: &Command) -> bool {
        let plan_ok = c.plan_id == Command::ANY_PLAN || c.plan_id == self.plan_id;
        let target_ok = match self.index {
            Some(k) => c.targets.contains(k),
            None => c.targets == DroneMask::ALL,
        };
        if !plan_ok || !target_ok {
            return false;
        }
        // Newer in wrapping order: repeats and reordered old commands are dropped.
        let newer = match self.last_command_seq {
            None => true,
            Some(last) => {
                let d = c.seq.wrapping_sub(last);
                d != 0 && d < 0x8000
            }
        };
        if newer {
            self.last_command_seq = Some(c.seq);
        }
        newer
    }

    /// Whether a new plan can be taken now: never on a trajectory; after a
    /// flight (finished or aborted, hovering) only one that starts here;
    /// before the launch (Ready at the start, or held there) any.
    fn availability(&self) -> Availability {
        let before_launch = self.state == DroneState::Ready
            || (self.state == DroneState::Holding && self.resume == Resume::Ready);
        match self.motion {
            _ if self.airborne_on_trajectory() => Availability::Airborne,
            Motion::Hold(p) if !before_launch => Availability::HoveringAt(p.map(|x| x as f32)),
            _ => Availability::Free,
        }
    }

    fn airborne_on_trajectory(&self) -> bool {
        matches!(
            self.state,
            DroneState::Flying | DroneState::Deviating { .. }
        ) || (self.state == DroneState::Holding && self.resume == Resume::Flying)
    }

    /// Adopts the reception's complete plan: identity, limits, heading and
    /// the negotiation parameters (all the node keeps of it).
    fn adopt_plan(&mut self) {
        let Some(plan) = self.reception.plan() else {
            return;
        };
        self.plan_id = plan.plan_id;
        self.index = Some(plan.drone_index);
        self.limits = Limits::from_plan(plan.params.v_max, plan.params.a_max);
        self.monitor.set_threshold(trip_threshold(
            f64::from(plan.params.min_separation),
            f64::from(plan.params.radius),
            self.cfg.monitor.floor_m,
        ));
        self.peers_deviating = DroneMask::EMPTY;
        let v0 = plan.leader_v[0].map(f64::from);
        self.frame.yaw = if v0[0] != 0.0 || v0[1] != 0.0 {
            ned_yaw_of_enu(v0)
        } else {
            0.0
        };
        self.setup = Setup {
            plan_id: plan.plan_id,
            n_drones: plan.n_drones,
            own_index: plan.drone_index,
            dt: plan.dt,
            limits: self.limits,
            stretch_factor: f64::from(plan.params.stretch_factor),
            max_rounds: plan.params.max_rounds,
        };
        self.work = Work::Solving(S::scratch());
    }

    fn failure_code(f: Failure) -> u16 {
        let peer = u16::from(f.peer());
        match f {
            Failure::Stalled { .. } => error_code::STALLED | peer,
            Failure::CommitMissing { .. } => error_code::COMMIT_MISSING | peer,
            Failure::Disagreement { .. } => error_code::DISAGREEMENT | peer,
            Failure::PeerFailed { .. } => error_code::PEER_FAILED | peer,
            Failure::RoundsExceeded => error_code::ROUNDS_EXCEEDED,
            Failure::Setup(e) => error_code::TIMELINE | error_code::timeline_detail(e),
        }
    }

    fn plan_error_code(e: protocol::PlanError) -> u16 {
        use protocol::PlanError as E;
        error_code::PLAN_REJECTED
            | match e {
                E::ZeroPlanId => 1,
                E::WaypointCount => 2,
                E::DroneCount => 3,
                E::DroneIndex => 4,
                E::NonFinite(_) => 5,
                E::OutOfRange(_) => 6,
                E::ContentMismatch => 7,
            }
    }

    /// Every state transition. Side effects of entering a state are in its arm.
    fn transition(&mut self, now: Instant, event: Event, out: &mut impl FnMut(Output<'_>)) {
        use DroneState as S;
        let airborne = self.airborne_on_trajectory();
        let next = match (self.state, event) {
            // A new plan never replaces the one being flown (reception
            // refuses it; this is a second guard).
            (_, Event::PlanStarted | Event::PlanCompleted | Event::PlanRejected(_)) if airborne => {
                None
            }
            (_, Event::PlanStarted) => {
                self.started_at = None;
                self.work = Work::Idle;
                self.plan_id = 0;
                self.index = None;
                Some(S::PlanIncomplete)
            }
            (_, Event::PlanRejected(code)) => {
                self.work = Work::Idle;
                Some(S::Error { code })
            }
            (_, Event::PlanCompleted) => {
                self.adopt_plan();
                self.solve_deferred = true;
                Some(S::Planning)
            }
            (S::Planning, Event::Solved) => Some(S::Negotiating),
            (S::Planning, Event::SolveFailed(code)) => Some(S::Error { code }),
            (S::Negotiating, Event::Agreed) => {
                let p0 = self
                    .timeline()
                    .map_or([0.0; 3], |t| t.waypoints.points()[0]);
                self.motion = Motion::Hold(p0);
                Some(S::Ready)
            }
            (S::Negotiating, Event::NegotiationFailed(code)) => Some(S::Error { code }),
            (S::Negotiating, Event::PeerError(k)) => {
                // Name the drones still missing if there are any (the reason
                // the peer failed too, usually), else the failed peer.
                let missing = self
                    .negotiator()
                    .map_or(DroneMask::EMPTY, Negotiator::missing);
                let failure = if missing.is_empty() {
                    Failure::PeerFailed { peer: k }
                } else {
                    Failure::Stalled { missing }
                };
                if let Some(n) = self.negotiator_mut() {
                    n.abort(failure);
                }
                Some(S::Error {
                    code: Self::failure_code(failure),
                })
            }
            (S::Ready, Event::Command(CommandAction::Launch)) => {
                // The shared start: every drone's t = 0 is the same swarm
                // instant. Until then the trajectory time stays 0 (the start
                // point is streamed); a late Launch cannot rewind and starts
                // at once.
                self.t0 = self.launch_start.map_or(now, |s| s.max(now));
                self.started_at = Some(self.t0);
                self.paused_total = Duration::ZERO;
                self.motion = Motion::Track;
                self.next_setpoint = now;
                self.monitor.rearm(self.t0);
                self.ramp_start = None;
                Some(S::Flying)
            }
            (S::Ready, Event::Command(CommandAction::Hold)) => {
                self.resume = Resume::Ready;
                Some(S::Holding)
            }
            (S::Flying, Event::Command(CommandAction::Hold)) => {
                self.pause(now);
                Some(S::Holding)
            }
            // The ground takes over a deviating drone: the clock is paused already.
            (S::Deviating { .. }, Event::Command(CommandAction::Hold)) => {
                self.sympathetic = false;
                Some(S::Holding)
            }
            (S::Deviating { .. }, Event::Command(CommandAction::Resume)) => {
                self.unpause(now, true);
                self.monitor.reset();
                Some(S::Flying)
            }
            // The in-flight monitor's rule (monitoring.rs, docs/protocol.md).
            (S::Flying, Event::Deviated(by_cm)) => {
                self.pause(now);
                self.sympathetic = false;
                Some(S::Deviating { by_cm })
            }
            // The link went silent after the trip: tell everyone it is unknown now.
            (S::Deviating { by_cm }, Event::Deviated(u16::MAX)) if by_cm != u16::MAX => {
                Some(S::Deviating { by_cm: u16::MAX })
            }
            (S::Deviating { .. }, Event::Recovered) if self.peers_deviating.is_empty() => {
                self.unpause(now, true);
                Some(S::Flying)
            }
            (S::Deviating { .. }, Event::Recovered) => {
                self.sympathetic = true;
                Some(S::Holding)
            }
            (S::Flying, Event::PeerDeviating) => {
                self.pause(now);
                self.sympathetic = true;
                Some(S::Holding)
            }
            (S::Holding, Event::PeersClear) if self.sympathetic => {
                self.unpause(now, true);
                Some(S::Flying)
            }
            (S::Holding, Event::Command(CommandAction::Resume)) => match self.resume {
                Resume::Flying => {
                    let ramp = self.sympathetic;
                    self.unpause(now, ramp);
                    Some(S::Flying)
                }
                Resume::Ready => {
                    self.resume = Resume::Nothing;
                    Some(S::Ready)
                }
                Resume::Nothing => None,
            },
            (S::Flying, Event::TrajectoryDone) => {
                let end = self.setpoint_at(now).map_or([0.0; 3], |s| s.position);
                self.motion = Motion::Hold(end);
                self.resume = Resume::Nothing;
                Some(S::Finished)
            }
            (S::Error { code }, Event::Command(CommandAction::Abort))
                if code == error_code::ABORTED =>
            {
                None
            }
            (_, Event::Command(CommandAction::Abort)) => {
                if self.motion != Motion::None {
                    let here = self.setpoint_at(now).map_or([0.0; 3], |s| s.position);
                    self.motion = Motion::Hold(here);
                    self.lands_left = 3;
                    self.next_land = now;
                }
                if let Some(n) = self.negotiator_mut() {
                    n.abort(Failure::PeerFailed { peer: 0xFF });
                }
                self.resume = Resume::Nothing;
                Some(S::Error {
                    code: error_code::ABORTED,
                })
            }
            _ => None,
        };
        if let Some(to) = next {
            if to != self.state {
                let from = self.state;
                self.state = to;
                self.heartbeat_due = true;
                out(Output::StateChanged { from, to });
            }
        }
    }

    fn on_message(&mut self, now: Instant, msg: &Message, out: &mut impl FnMut(Output<'_>)) {
        self.stats.messages_in = self.stats.messages_in.saturating_add(1);
        match msg {
            Message::PlanHeader(_) | Message::PlanChunk(_) => {
                self.reception.set_availability(self.availability());
                match self.reception.handle(now, msg) {
                    ReceptionEvent::Nothing => {}
                    ReceptionEvent::Started { .. } => self.transition(now, Event::PlanStarted, out),
                    ReceptionEvent::Completed { .. } => {
                        self.transition(now, Event::PlanCompleted, out)
                    }
                    ReceptionEvent::Rejected { error, .. } => {
                        let code = Self::plan_error_code(error);
                        self.transition(now, Event::PlanRejected(code), out)
                    }
                    // Acknowledged as refused; the flight goes on.
                    ReceptionEvent::Refused { .. } => {}
                }
            }
            Message::Proposal(_) | Message::Commit(_) => {
                if let Some(n) = self.negotiator_mut() {
                    n.handle(now, msg);
                }
            }
            Message::Command(c) => {
                if self.command_applies(c) {
                    self.launch_start = (c.start_at != Command::AT_ONCE).then(|| {
                        Instant::from_micros(
                            c.start_at.saturating_sub(self.cfg.swarm_clock_at_zero),
                        )
                    });
                    self.transition(now, Event::Command(c.action), out);
                }
            }
            Message::Heartbeat(h) => {
                let peer = h.drone_index < self.setup.n_drones && Some(h.drone_index) != self.index;
                if h.plan_id == self.plan_id && self.plan_id != 0 && peer {
                    let ready = matches!(
                        h.state,
                        DroneState::Ready
                            | DroneState::Flying
                            | DroneState::Holding
                            | DroneState::Finished
                    );
                    if let Some(n) = self.negotiator_mut() {
                        n.peer_ready(h.drone_index, h.plan_id, ready);
                    }
                    if let DroneState::Error { .. } = h.state {
                        self.transition(now, Event::PeerError(h.drone_index), out);
                    }
                    self.peer_status(now, h, out);
                }
            }
            Message::PlanAck(_) | Message::ProposalAck(_) => {}
        }
    }

    /// Solves the QP of the adopted plan and starts the negotiation in the
    /// same storage.
    fn plan_step(&mut self, now: Instant) -> Event {
        let Some(plan) = self.reception.plan().filter(|p| p.plan_id == self.plan_id) else {
            return Event::SolveFailed(error_code::QP_FAILED);
        };
        let Work::Solving(scratch) = &mut self.work else {
            return Event::SolveFailed(error_code::QP_FAILED);
        };
        let mut waypoints = Waypoints::EMPTY;
        match self.solver.solve(plan, scratch, &mut waypoints) {
            Ok(report) => self.stats.solve = Some(report),
            Err(e) => return Event::SolveFailed(error_code::QP_FAILED | u16::from(e.detail())),
        }
        let mut negotiator = Negotiator::new(self.cfg.negotiation);
        let started = negotiator.start(now, self.setup, &waypoints);
        self.work = Work::Negotiation(negotiator);
        match started {
            Ok(()) => Event::Solved,
            Err(Failure::Setup(e)) => {
                Event::SolveFailed(error_code::TIMELINE | error_code::timeline_detail(e))
            }
            Err(_) => Event::SolveFailed(error_code::TIMELINE),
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

        // Work of the current state.
        match self.state {
            DroneState::Planning if self.solve_deferred => self.solve_deferred = false,
            DroneState::Planning => {
                let event = self.plan_step(now);
                self.transition(now, event, outbox);
            }
            DroneState::Flying => {
                let end = self
                    .timeline()
                    .map_or(0.0, |tl| setpoint::end_time(tl, self.limits.a_max));
                if self.flight_time(now).is_some_and(|t| t >= end) {
                    self.transition(now, Event::TrajectoryDone, outbox);
                }
            }
            _ => {}
        }

        // The negotiation keeps serving peers (help, commit relays) after it agreed.
        // Commits go to the ground too: it reports (and checks) what every
        // drone adopted.
        let mut send_peers = |m: &Message| {
            let to = match m {
                Message::Commit(_) => Destination::Everyone,
                _ => Destination::Peers,
            };
            outbox(Output::Radio { to, message: m })
        };
        let mut sent = 0u32;
        let mut counting = |m: &Message| {
            sent += 1;
            send_peers(m)
        };
        let neg_deadline = match &mut self.work {
            Work::Negotiation(n) => n.poll(now, &mut counting),
            _ => None,
        };
        self.stats.messages_out += sent;
        if self.state == DroneState::Negotiating {
            match self.negotiator().map_or(Phase::Idle, Negotiator::phase) {
                Phase::Agreed => self.transition(now, Event::Agreed, outbox),
                Phase::Failed(f) => {
                    self.transition(now, Event::NegotiationFailed(Self::failure_code(f)), outbox)
                }
                _ => {}
            }
        }

        let mut acks = 0u32;
        let rec_deadline = self.reception.poll(now, &mut |m: &Message| {
            acks += 1;
            outbox(Output::Radio {
                to: Destination::Ground,
                message: m,
            })
        });
        self.stats.messages_out += acks;

        if self.heartbeat_due || now >= self.next_heartbeat {
            let hb = Message::Heartbeat(self.heartbeat(now));
            outbox(Output::Radio {
                to: Destination::Everyone,
                message: &hb,
            });
            self.stats.messages_out += 1;
            self.heartbeat_due = false;
            self.next_heartbeat = now + self.cfg.heartbeat_period;
        }

        if now >= self.next_ap_heartbeat {
            let status = match self.state {
                DroneState::Flying
                | DroneState::Holding
                | DroneState::Finished
                | DroneState::Deviating { .. } => CompanionStatus::Active,
                DroneState::Error { .. } => CompanionStatus::Critical,
                _ => CompanionStatus::Standby,
            };
            outbox(Output::Autopilot(AutopilotOutput::Heartbeat(status)));
            self.next_ap_heartbeat = now + self.cfg.autopilot_heartbeat_period;
        }

        let period = Duration::from_micros(1_000_000 / u64::from(self.cfg.setpoint_rate_hz));
        let setpoint_deadline = if self.motion == Motion::None {
            None
        } else {
            if now >= self.next_setpoint {
                if let Some(enu) = self.setpoint_at(now) {
                    let ned =
                        PositionTargetNed::from_setpoint(&enu, &self.frame, now.millis() as u32);
                    outbox(Output::Autopilot(AutopilotOutput::Setpoint { enu, ned }));
                    self.stats.setpoints += 1;
                }
                // Keep the cadence; skip ticks missed by a late poll.
                self.next_setpoint = self.next_setpoint + period;
                if self.next_setpoint <= now {
                    self.next_setpoint = now + period;
                }
            }
            Some(self.next_setpoint)
        };

        let land_deadline = if self.lands_left > 0 {
            if now >= self.next_land {
                outbox(Output::Autopilot(AutopilotOutput::Land));
                self.lands_left -= 1;
                self.next_land = now + Duration::from_secs(1);
            }
            (self.lands_left > 0).then_some(self.next_land)
        } else {
            None
        };

        let state_work = match self.state {
            DroneState::Planning => Some(now),
            DroneState::Flying => Some(self.next_setpoint),
            _ => None,
        };
        [
            neg_deadline,
            rec_deadline,
            Some(self.next_heartbeat),
            Some(self.next_ap_heartbeat),
            setpoint_deadline,
            land_deadline,
            state_work,
        ]
        .into_iter()
        .fold(None, earliest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_codes_read_as_their_cause() {
        use std::string::ToString;
        let text = |c: u16| error_code::describe(c).to_string();
        assert_eq!(text(0x0104), "negotiation stalled: nothing from drone 4");
        assert_eq!(
            error_code::TIMELINE
                | error_code::timeline_detail(crate::timeline::TimelineError::TooLong),
            0x0905
        );
        assert!(text(0x0905).contains("10 × t_s"), "{}", text(0x0905));
        assert!(text(0x0613).contains("solver status 3"), "{}", text(0x0613));
        assert_eq!(text(0x0800), "aborted by the ground");
        assert_eq!(text(0xAB00), "unknown error");
    }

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
