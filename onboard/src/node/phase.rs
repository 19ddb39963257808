//! The node's own phase: the protocol's [`DroneState`] plus the sub-states
//! the wire does not carry (whether Planning has been reported yet, what a
//! hold returns to and why it holds). [`Phase::wire`] maps it to the
//! `DroneState` that heartbeats report.

use protocol::{CommandAction, DroneState};

use crate::time::Instant;

/// Why a drone holds, and so what ends the hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Hold {
    /// Commanded at the start, before the launch: Resume goes back to Ready.
    BeforeLaunch,
    /// Commanded in flight, or a deviation the ground took over: the flight
    /// clock is paused; Resume flies on at once.
    Commanded,
    /// A peer deviates: the flight clock is paused; the peers' recovery (or
    /// Resume) flies on, the clock ramping back up.
    ForPeer,
}

/// The node's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    Idle,
    PlanIncomplete,
    /// `reported`: Planning has been announced, so the next poll solves
    /// (the solve takes its time; the state goes out first).
    Planning {
        reported: bool,
    },
    Negotiating,
    Ready,
    Flying,
    Holding(Hold),
    Deviating {
        by_cm: u16,
    },
    Finished,
    Error {
        code: u16,
    },
}

impl Phase {
    /// What heartbeats report.
    pub(super) const fn wire(self) -> DroneState {
        match self {
            Phase::Idle => DroneState::Idle,
            Phase::PlanIncomplete => DroneState::PlanIncomplete,
            Phase::Planning { .. } => DroneState::Planning,
            Phase::Negotiating => DroneState::Negotiating,
            Phase::Ready => DroneState::Ready,
            Phase::Flying => DroneState::Flying,
            Phase::Holding(_) => DroneState::Holding,
            Phase::Deviating { by_cm } => DroneState::Deviating { by_cm },
            Phase::Finished => DroneState::Finished,
            Phase::Error { code } => DroneState::Error { code },
        }
    }

    /// In the air on the trajectory (flying it, or paused on it): a new
    /// plan cannot replace it.
    pub(super) const fn airborne_on_trajectory(self) -> bool {
        matches!(
            self,
            Phase::Flying
                | Phase::Deviating { .. }
                | Phase::Holding(Hold::Commanded | Hold::ForPeer)
        )
    }

    /// Agreed and not launched yet.
    pub(super) const fn before_launch(self) -> bool {
        matches!(self, Phase::Ready | Phase::Holding(Hold::BeforeLaunch))
    }
}

/// What moves the phase machine (`transition.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Event {
    PlanStarted,
    PlanCompleted,
    PlanRejected(u16),
    Solved,
    SolveFailed(u16),
    Agreed,
    NegotiationFailed(u16),
    PeerError(u8),
    /// A command other than Launch.
    Command(CommandAction),
    /// A Launch: at the swarm's shared start (local clock), or at once.
    Launch(Option<Instant>),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_hold_reads_holding_on_the_wire_and_only_flight_holds_are_airborne() {
        for (hold, airborne) in [
            (Hold::BeforeLaunch, false),
            (Hold::Commanded, true),
            (Hold::ForPeer, true),
        ] {
            let p = Phase::Holding(hold);
            assert_eq!(p.wire(), DroneState::Holding);
            assert_eq!(p.airborne_on_trajectory(), airborne, "{hold:?}");
            assert_eq!(p.before_launch(), !airborne, "{hold:?}");
        }
        assert_eq!(
            Phase::Planning { reported: false }.wire(),
            Phase::Planning { reported: true }.wire()
        );
        assert!(Phase::Deviating { by_cm: 7 }.airborne_on_trajectory());
        assert!(!Phase::Finished.airborne_on_trajectory());
    }
}
