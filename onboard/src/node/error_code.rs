//! Error codes carried in `DroneState::Error { code }`: category in the high
//! byte, detail (often a drone index) in the low byte, and each code in words.

use crate::negotiation::{Failure, MAX_INTERVAL_STRETCH};
use crate::timeline::TimelineError;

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

/// The code of a failed negotiation.
pub(crate) fn of_failure(f: Failure) -> u16 {
    let peer = u16::from(f.peer());
    match f {
        Failure::Stalled { .. } => STALLED | peer,
        Failure::CommitMissing { .. } => COMMIT_MISSING | peer,
        Failure::Disagreement { .. } => DISAGREEMENT | peer,
        Failure::PeerFailed { .. } => PEER_FAILED | peer,
        Failure::RoundsExceeded => ROUNDS_EXCEEDED,
        Failure::Setup(e) => TIMELINE | timeline_detail(e),
    }
}

/// The code of a rejected plan.
pub(crate) fn of_plan_error(e: protocol::PlanError) -> u16 {
    use protocol::PlanError as E;
    PLAN_REJECTED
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
                    MAX_INTERVAL_STRETCH
                ),
                _ => f.write_str("waypoints and t_s do not form a timeline"),
            },
            _ => write!(f, "unknown error"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_codes_read_as_their_cause() {
        use std::string::ToString;
        let text = |c: u16| describe(c).to_string();
        assert_eq!(text(0x0104), "negotiation stalled: nothing from drone 4");
        assert_eq!(TIMELINE | timeline_detail(TimelineError::TooLong), 0x0905);
        assert!(text(0x0905).contains("10 × t_s"), "{}", text(0x0905));
        assert!(text(0x0613).contains("solver status 3"), "{}", text(0x0613));
        assert_eq!(text(0x0800), "aborted by the ground");
        assert_eq!(text(0xAB00), "unknown error");
    }
}
