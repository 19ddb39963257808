//! The flight clock: trajectory time since the launch, less the pauses, and
//! the ramp back to full rate after a monitor pause.
//!
//! A pause freezes the trajectory time; resuming after a monitor pause does
//! not jump back to full speed: the clock's rate s ramps from 0 to 1 over
//! T = 2·v_max/a_max (half the plan's a_max, since the vehicle's own lag adds
//! to it), so the setpoint's speed grows by at most a_max/2
//! (v ← s v, a ← s² a + ṡ v). Every drone resumes within a radio delay of
//! the others and ramps the same, so the timelines stay together.

use crate::setpoint::Setpoint;
use crate::time::{Duration, Instant};
use crate::timeline::Limits;

/// Trajectory time of one flight (all instants on the node's local clock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FlightClock {
    /// t = 0 of the trajectory, once launched.
    start: Option<Instant>,
    /// Since when the clock stands still, while it does.
    paused_since: Option<Instant>,
    /// Time the clock stood still in earlier pauses, and lost to ramps.
    paused_total: Duration,
    /// Since when the rate ramps back up after a monitor pause.
    ramp_start: Option<Instant>,
    /// How long a ramp takes, s (from the plan's limits; 0: no ramp).
    ramp_length: f64,
}

impl FlightClock {
    pub(super) const IDLE: FlightClock = FlightClock {
        start: None,
        paused_since: None,
        paused_total: Duration::ZERO,
        ramp_start: None,
        ramp_length: 0.0,
    };

    /// The ramp's length for a plan's limits.
    pub(super) fn set_limits(&mut self, limits: Limits) {
        let length = 2.0 * limits.v_max / limits.a_max;
        self.ramp_length = if length.is_finite() && length > 0.0 {
            length
        } else {
            0.0
        };
    }

    /// Starts the trajectory at `t0`.
    pub(super) fn launch(&mut self, t0: Instant) {
        self.start = Some(t0);
        self.paused_since = None;
        self.paused_total = Duration::ZERO;
        self.ramp_start = None;
    }

    /// Forgets the flight (a new plan is coming).
    pub(super) fn reset(&mut self) {
        self.start = None;
    }

    /// t = 0 of the trajectory, once launched.
    pub(super) fn start(&self) -> Option<Instant> {
        self.start
    }

    /// Trajectory time at `now`, s (0 before the start or the launch).
    pub(super) fn time(&self, now: Instant) -> f64 {
        let Some(t0) = self.start else {
            return 0.0;
        };
        now.saturating_since(t0).secs_f64() - self.paused_total.secs_f64() - self.ramp(now).2
    }

    /// Stops the clock at `now`; a ramp in progress ends here, and what it
    /// lost stays lost.
    pub(super) fn pause(&mut self, now: Instant) {
        let lost = self.ramp(now).2;
        self.paused_total = self.paused_total + Duration::from_micros((lost * 1e6) as u64);
        self.ramp_start = None;
        self.paused_since = Some(now);
    }

    /// Starts the clock again where [`pause`](Self::pause) left it; `ramp`:
    /// at a rate ramping up from 0, else at once.
    pub(super) fn resume(&mut self, now: Instant, ramp: bool) {
        self.end_pause(now);
        self.ramp_start = ramp.then_some(now);
    }

    /// The flight ended at `now` (aborted): a pause in progress counts as
    /// lost up to here, and the clock stops counting.
    pub(super) fn stop(&mut self, now: Instant) {
        self.end_pause(now);
    }

    fn end_pause(&mut self, now: Instant) {
        if let Some(since) = self.paused_since.take() {
            self.paused_total = self.paused_total + now.saturating_since(since);
        }
    }

    /// Flight-clock time lost (pauses and ramps) up to `now`, s.
    pub(super) fn lost(&self, now: Instant) -> f64 {
        let ongoing = self
            .paused_since
            .map_or(Duration::ZERO, |since| now.saturating_since(since));
        (self.paused_total + ongoing).secs_f64() + self.ramp(now).2
    }

    /// The ramp at `now`: (clock rate s, ṡ per s, flight-clock seconds lost
    /// to it so far).
    pub(super) fn ramp(&self, now: Instant) -> (f64, f64, f64) {
        let length = self.ramp_length;
        let Some(start) = self.ramp_start.filter(|_| length > 0.0) else {
            return (1.0, 0.0, 0.0);
        };
        let x = now.saturating_since(start).secs_f64();
        if x >= length {
            (1.0, 0.0, 0.5 * length)
        } else {
            (x / length, 1.0 / length, x - 0.5 * x * x / length)
        }
    }

    /// `sp` flown on this clock at `now`.
    pub(super) fn scaled(&self, now: Instant, sp: Setpoint) -> Setpoint {
        let (rate, rate_dot, _) = self.ramp(now);
        time_scaled(sp, rate, rate_dot)
    }
}

/// `sp` flown on a clock running at `rate` (changing at `rate_dot` per s).
fn time_scaled(mut sp: Setpoint, rate: f64, rate_dot: f64) -> Setpoint {
    for c in 0..3 {
        let v = sp.velocity[c];
        sp.velocity[c] = rate * v;
        sp.acceleration[c] = rate * rate * sp.acceleration[c] + rate_dot * v;
    }
    sp
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: Limits = Limits {
        v_max: 2.0,
        a_max: 1.0,
    };

    fn at(s: f64) -> Instant {
        Instant::from_micros((s * 1e6) as u64)
    }

    #[test]
    fn a_pause_freezes_the_time_and_a_ramp_loses_half_its_length() {
        let mut c = FlightClock::IDLE;
        c.set_limits(LIMITS);
        assert_eq!(c.time(at(5.0)), 0.0);
        c.launch(at(1.0));
        assert_eq!(c.time(at(3.0)), 2.0);
        c.pause(at(3.0));
        assert_eq!(c.lost(at(4.0)), 1.0);
        c.resume(at(4.0), true);
        // Ramp of 4 s: rate 1/2 half way, 2 s lost once it is over.
        let (rate, rate_dot, lost) = c.ramp(at(6.0));
        assert_eq!((rate, rate_dot, lost), (0.5, 0.25, 1.5));
        assert_eq!(c.time(at(10.0)), 9.0 - 1.0 - 2.0);
        assert_eq!(c.lost(at(10.0)), 3.0);
    }

    #[test]
    fn a_pause_cuts_a_ramp_short_and_keeps_what_it_lost() {
        let mut c = FlightClock::IDLE;
        c.set_limits(LIMITS);
        c.launch(at(0.0));
        c.pause(at(1.0));
        c.resume(at(1.0), true);
        c.pause(at(3.0)); // 2 s into the 4 s ramp: 1.5 s lost
        c.resume(at(3.0), false);
        assert_eq!(c.lost(at(5.0)), 1.5);
        assert_eq!(c.time(at(5.0)), 3.5);
    }

    #[test]
    fn a_stop_counts_the_pause_up_to_it_and_no_further() {
        let mut c = FlightClock::IDLE;
        c.launch(at(0.0));
        c.pause(at(1.0));
        c.stop(at(2.0));
        assert_eq!(c.lost(at(9.0)), 1.0);
    }

    #[test]
    fn the_scaled_setpoint_obeys_the_chain_rule() {
        let sp = Setpoint {
            t: 0.0,
            position: [0.0; 3],
            velocity: [2.0, 0.0, 0.0],
            acceleration: [1.0, 0.0, 0.0],
        };
        let s = time_scaled(sp, 0.5, 0.25);
        assert_eq!(s.velocity, [1.0, 0.0, 0.0]);
        assert_eq!(s.acceleration, [0.25 + 0.5, 0.0, 0.0]);
    }
}
