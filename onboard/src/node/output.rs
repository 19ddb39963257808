//! What a node emits: radio messages with their [`Destination`], output
//! for the autopilot and state changes; and its counters.

use protocol::{DroneState, Message};

use super::solver::SolveReport;
use crate::mavlink_out::{CompanionStatus, PositionTargetNed};
use crate::negotiation::NegotiationStats;
use crate::setpoint::Setpoint;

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
    pub(super) const ZERO: NodeStats = NodeStats {
        messages_in: 0,
        messages_out: 0,
        setpoints: 0,
        solve: None,
        negotiation: NegotiationStats::ZERO,
    };
}
