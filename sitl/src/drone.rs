//! What the harness exchanges with one drone's onboard instance: its
//! settings, its inputs and outputs (radio datagrams, MAVLink bytes to and
//! from the autopilot) and the report it reads after every poll. The
//! instance itself is the real `onboard::OnboardNode`
//! ([`crate::onboard_node`]).

use protocol::SigningKey;

use crate::trajectory::Trajectory;

/// Settings of one onboard instance (the rest is `onboard::NodeConfig`'s defaults).
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// MAVLink system id on the radio and towards the autopilot (drone k → k + 1).
    pub sysid: u8,
    /// Setpoint rate, Hz.
    pub setpoint_hz: f64,
    /// Protocol heartbeat period, s.
    pub heartbeat_s: f64,
    /// Radio signing key.
    pub key: SigningKey,
    /// Signing timestamp of shared-clock time 0, 10 µs ticks (so the swarm
    /// clock of a Launch's `start_at` is `10 × clock_base_ticks` µs there).
    pub clock_base_ticks: u64,
}

/// What a drone is doing.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum NodeState {
    /// No complete plan yet.
    WaitingPlan,
    /// QP solved, negotiating the intervals.
    Negotiating,
    /// Intervals committed; waiting for launch.
    Ready,
    /// Flying the agreed trajectory.
    Flying,
    /// Held on the ground after a failure or a hold/abort command.
    Holding(String),
}

/// The QP's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QpReport {
    /// Wall time of build + solve, ms.
    pub ms: f64,
    /// Solver status.
    pub status: String,
    /// Iterations.
    pub iterations: u32,
    /// Objective.
    pub objective: f64,
    /// Inter-drone half-planes the onboard QP could not hold (more
    /// neighbours within reach at a waypoint than it has room for).
    pub dropped_neighbour_constraints: u32,
    /// How many of those the QP's solution violates.
    pub dropped_neighbour_constraints_violated: u32,
}

/// The negotiation's figures.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NegotiationReport {
    /// Times this drone's vector changed (its round).
    pub rounds: u16,
    /// Negotiation frames sent (proposal parts, relays and commits).
    pub messages: u64,
    /// Their bytes on the wire.
    pub bytes: u64,
    /// When this drone committed (shared clock, s).
    pub committed_at: Option<f64>,
    /// Commits seen from every drone.
    pub all_committed: bool,
    /// The committed intervals, s.
    pub intervals: Vec<f32>,
    /// CRC-32 of the committed codes.
    pub vector_crc: u32,
    /// Time from the QP to the commit, s (shared clock).
    pub duration_s: f64,
}

/// Everything the harness reads after a poll.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NodeReport {
    /// State.
    pub state: NodeState,
    /// QP, once solved.
    pub qp: Option<QpReport>,
    /// Negotiation.
    pub negotiation: NegotiationReport,
    /// The agreed trajectory (after the commit).
    pub trajectory: Option<Trajectory>,
    /// The QP's waypoints on the nominal intervals.
    pub qp_waypoints: Vec<[f64; 3]>,
    /// Launch time on the shared clock, s.
    pub launch_at: Option<f64>,
    /// When the complete plan was received (shared clock, s).
    pub plan_at: Option<f64>,
    /// Flight-clock time paused so far (holds, the monitor's rule), s.
    #[serde(default)]
    pub paused_s: f64,
    /// How that pause grew: (shared-clock time, s; pause then, s), an entry
    /// whenever it changed. The flight clock at shared time t is
    /// t − launch − pause(t), the timeline the node was following, which
    /// the tracking error is measured against (docs/metrics.md). Not
    /// written to flight.json.
    #[serde(skip)]
    pub paused_log: Vec<(f64, f64)>,
    /// Times the node's in-flight monitor tripped (entered `Deviating`).
    #[serde(default)]
    pub deviations: u32,
    /// Times the node entered `Holding` (ordered, or for a deviating peer).
    #[serde(default)]
    pub holds: u32,
}

impl NodeReport {
    /// The report of a drone that has not started.
    pub fn waiting() -> NodeReport {
        NodeReport {
            state: NodeState::WaitingPlan,
            qp: None,
            negotiation: NegotiationReport::default(),
            trajectory: None,
            qp_waypoints: Vec::new(),
            launch_at: None,
            plan_at: None,
            paused_s: 0.0,
            paused_log: Vec::new(),
            deviations: 0,
            holds: 0,
        }
    }
}

/// An input to a poll.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub enum Input {
    /// A datagram from the radio.
    Radio(Vec<u8>),
    /// Bytes from the autopilot link.
    Autopilot(Vec<u8>),
}

/// An output of a poll.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Output {
    /// One frame broadcast on the radio (the ground and the neighbours hear it).
    Radio(Vec<u8>),
    /// MAVLink bytes to the autopilot.
    Autopilot(Vec<u8>),
}
