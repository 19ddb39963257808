//! The node's side of the in-flight monitor ([`crate::monitor`]): what the
//! autopilot reports goes in, the verdict becomes an event of the one state
//! machine (`transition.rs`), and peers' `Deviating` heartbeats become
//! the swarm's hold. The rule (`docs/protocol.md`, "In-flight monitor"):
//!
//! - a Flying drone whose monitor trips (or whose autopilot link goes
//!   silent) pauses its flight clock, holds its committed position and
//!   reports `Deviating { by_cm }` at once;
//! - every Flying peer that hears it pauses too (`Holding`), and resumes
//!   when no peer it knows of is `Deviating` any more;
//! - the deviating drone resumes (`Flying`) once back within half the
//!   threshold of its held point, or holds with the others while another
//!   drone still deviates. The paused clocks keep the timelines together.
//! - Resuming from such a pause does not jump back to full speed: the
//!   flight clock ramps back up (`clock.rs`), the same on every drone, so
//!   the timelines stay together.

use protocol::{DroneState, Heartbeat};

use super::phase::{Event, Phase};
use super::{Node, Output, TrajectorySolver};
use crate::mavlink_out::enu_of_local_ned;
use crate::monitor::{centimetres, Verdict};
use crate::time::Instant;

impl<S: TrajectorySolver> Node<S> {
    /// The autopilot's LOCAL_POSITION_NED at `now`: position (its local
    /// NED frame, m) and velocity (NED, m/s).
    pub fn on_autopilot_position(&mut self, now: Instant, ned: [f32; 3], v_ned: [f32; 3]) {
        let enu = enu_of_local_ned(ned, &self.frame);
        let v = [
            f64::from(v_ned[1]),
            f64::from(v_ned[0]),
            -f64::from(v_ned[2]),
        ];
        self.monitor.on_estimate(now, enu, v);
    }

    /// A HEARTBEAT from the autopilot at `now`.
    pub fn on_autopilot_heartbeat(&mut self, now: Instant) {
        self.monitor.on_heartbeat(now);
    }

    /// The monitor's trip threshold for the current plan, m.
    pub fn monitor_threshold_m(&self) -> f64 {
        self.monitor.threshold_m()
    }

    /// Peers currently known to be `Deviating`.
    pub fn peers_deviating(&self) -> protocol::DroneMask {
        self.peers_deviating
    }

    /// Flight-clock time lost (holds, deviations, ramps) up to `now`, s.
    pub fn paused_for(&self, now: Instant) -> f64 {
        self.clock.lost(now)
    }

    /// Judges the autopilot's report against the committed trajectory.
    pub(super) fn monitor_step(&mut self, now: Instant, out: &mut impl FnMut(Output<'_>)) {
        if !matches!(self.phase, Phase::Flying | Phase::Deviating { .. }) {
            return;
        }
        let Some(committed) = self.setpoint_at(now).map(|s| (s.position, s.velocity)) else {
            return;
        };
        let event = match self.monitor.check(now, committed) {
            Verdict::Unarmed | Verdict::Nominal(_) => Event::Recovered,
            Verdict::Deviating(by) => Event::Deviated(centimetres(by)),
            Verdict::LinkLost => Event::Deviated(u16::MAX),
        };
        self.transition(now, event, out);
    }

    /// A peer's heartbeat of our plan: keeps the set of deviating peers.
    pub(super) fn peer_status(
        &mut self,
        now: Instant,
        h: &Heartbeat,
        out: &mut impl FnMut(Output<'_>),
    ) {
        let k = h.drone_index;
        let was = self.peers_deviating.contains(k);
        let is = matches!(h.state, DroneState::Deviating { .. });
        if is && !was {
            self.peers_deviating = self.peers_deviating.with(k);
            self.transition(now, Event::PeerDeviating, out);
        } else if was && !is {
            self.peers_deviating = self.peers_deviating.without(k);
            if self.peers_deviating.is_empty() {
                self.transition(now, Event::PeersClear, out);
            }
        }
    }
}
