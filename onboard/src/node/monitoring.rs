//! The node's side of the in-flight monitor ([`crate::monitor`]): what the
//! autopilot reports goes in, the verdict becomes an event of the one state
//! machine ([`Node::transition`]), and peers' `Deviating` heartbeats become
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
//!   flight clock's rate s ramps from 0 to 1 over T = v_max / a_max (the
//!   plan's limits), so the setpoint's speed grows by at most a_max
//!   (v ← s v, a ← s² a + ṡ v); every drone resumes within a radio delay
//!   of the others and ramps the same, so the timelines stay together.

use protocol::{DroneState, Heartbeat};

use super::{Event, Motion, Node, Output, Resume, TrajectorySolver};
use crate::mavlink_out::AutopilotFrame;
use crate::monitor::{centimetres, Verdict};
use crate::setpoint::Setpoint;
use crate::time::{Duration, Instant};

/// `sp` flown on a clock running at `rate` (changing at `rate_dot` per s).
pub(super) fn time_scaled(mut sp: Setpoint, rate: f64, rate_dot: f64) -> Setpoint {
    for c in 0..3 {
        let v = sp.velocity[c];
        sp.velocity[c] = rate * v;
        sp.acceleration[c] = rate * rate * sp.acceleration[c] + rate_dot * v;
    }
    sp
}

/// Plan ENU of a LOCAL_POSITION_NED position in the autopilot's frame.
pub fn enu_of_local_ned(ned: [f32; 3], frame: &AutopilotFrame) -> [f64; 3] {
    let o = frame.origin_enu;
    [
        o[0] + f64::from(ned[1]),
        o[1] + f64::from(ned[0]),
        o[2] - f64::from(ned[2]),
    ]
}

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
        let ongoing = match self.motion {
            Motion::Hold(_) if self.resume == Resume::Flying => {
                now.saturating_since(self.paused_at)
            }
            _ => Duration::ZERO,
        };
        (self.paused_total + ongoing).secs_f64() + self.ramp(now).2
    }

    /// The ramp after a monitor pause at `now`: (clock rate s, ṡ per s,
    /// flight-clock seconds lost to it so far).
    pub(super) fn ramp(&self, now: Instant) -> (f64, f64, f64) {
        let Some(start) = self.ramp_start else {
            return (1.0, 0.0, 0.0);
        };
        // Half the plan's a_max: the vehicle's own lag adds to it.
        let length = 2.0 * self.limits.v_max / self.limits.a_max;
        if !(length.is_finite() && length > 0.0) {
            return (1.0, 0.0, 0.0);
        }
        let x = now.saturating_since(start).secs_f64();
        if x >= length {
            (1.0, 0.0, 0.5 * length)
        } else {
            (x / length, 1.0 / length, x - 0.5 * x * x / length)
        }
    }

    /// Pauses the flight clock and holds the committed position of `now`.
    pub(super) fn pause(&mut self, now: Instant) {
        let here = self.setpoint_at(now).map_or([0.0; 3], |s| s.position);
        // A ramp in progress ends here; what it lost stays lost.
        let lost = self.ramp(now).2;
        self.paused_total = self.paused_total + Duration::from_micros((lost * 1e6) as u64);
        self.ramp_start = None;
        self.paused_at = now;
        self.motion = Motion::Hold(here);
        self.resume = Resume::Flying;
    }

    /// Takes the flight clock up where [`pause`](Self::pause) left it;
    /// `ramp`: at a rate ramping up from 0 (after a monitor pause), else at once.
    pub(super) fn unpause(&mut self, now: Instant, ramp: bool) {
        self.paused_total = self.paused_total + now.saturating_since(self.paused_at);
        self.motion = Motion::Track;
        self.resume = Resume::Nothing;
        self.sympathetic = false;
        self.ramp_start = ramp.then_some(now);
    }

    /// Judges the autopilot's report against the committed trajectory.
    pub(super) fn monitor_step(&mut self, now: Instant, out: &mut impl FnMut(Output<'_>)) {
        if !matches!(
            self.state,
            DroneState::Flying | DroneState::Deviating { .. }
        ) {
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
