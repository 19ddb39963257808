//! When each of the node's periodic outputs is next due: the radio
//! heartbeat, the companion heartbeat to the autopilot, the setpoint stream
//! and the repeated land request. One [`Cadence`] per output, each with its
//! own `due(now)`, so that [`Node::poll`](super::Node::poll) reads as a list
//! of outputs.

use crate::time::{Duration, Instant};

/// A periodic output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Cadence {
    next: Instant,
    period: Duration,
}

impl Cadence {
    /// Due at once, then every `period`.
    pub(super) const fn every(period: Duration) -> Self {
        Cadence {
            next: Instant::ZERO,
            period,
        }
    }

    /// Whether the output is due at `now`.
    pub(super) fn due(&self, now: Instant) -> bool {
        now >= self.next
    }

    /// When it is next due.
    pub(super) fn next(&self) -> Instant {
        self.next
    }

    /// Due at the next poll, whenever that is (a state change is reported
    /// at once).
    pub(super) fn asap(&mut self) {
        self.next = Instant::ZERO;
    }

    /// Due at `now`, then on a grid from there.
    pub(super) fn restart(&mut self, now: Instant) {
        self.next = now;
    }

    /// Sent at `now`: due again one period later.
    pub(super) fn sent(&mut self, now: Instant) {
        self.next = now + self.period;
    }

    /// Sent at a tick of the grid: due at the next tick, skipping the ticks
    /// a late poll missed.
    pub(super) fn ticked(&mut self, now: Instant) {
        self.next = self.next + self.period;
        if self.next <= now {
            self.next = now + self.period;
        }
    }
}

/// An output sent a fixed number of times, a period apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Repeats {
    left: u8,
    cadence: Cadence,
}

impl Repeats {
    /// None left, once a second when started.
    pub(super) const NONE: Repeats = Repeats {
        left: 0,
        cadence: Cadence::every(Duration::from_secs(1)),
    };

    /// `times` sends, the first at `now`.
    pub(super) fn start(&mut self, now: Instant, times: u8) {
        self.left = times;
        self.cadence.restart(now);
    }

    /// Whether one is due at `now`.
    pub(super) fn due(&self, now: Instant) -> bool {
        self.left > 0 && self.cadence.due(now)
    }

    /// One was sent at `now`.
    pub(super) fn sent(&mut self, now: Instant) {
        self.left = self.left.saturating_sub(1);
        self.cadence.sent(now);
    }

    /// When the next one is due, if any is left.
    pub(super) fn next(&self) -> Option<Instant> {
        (self.left > 0).then_some(self.cadence.next())
    }
}

/// The node's periodic outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Cadences {
    /// HEARTBEAT to everyone on the radio.
    pub(super) heartbeat: Cadence,
    /// The companion HEARTBEAT to the autopilot.
    pub(super) autopilot_heartbeat: Cadence,
    /// SET_POSITION_TARGET_LOCAL_NED, on a fixed grid.
    pub(super) setpoint: Cadence,
    /// The land request after an abort.
    pub(super) land: Repeats,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(x: u64) -> Instant {
        Instant::from_micros(x * 1000)
    }

    #[test]
    fn a_grid_keeps_its_phase_and_skips_missed_ticks() {
        let mut c = Cadence::every(Duration::from_micros(50_000));
        c.restart(ms(10));
        assert!(c.due(ms(10)));
        c.ticked(ms(12));
        assert_eq!(c.next(), ms(60));
        assert!(!c.due(ms(59)));
        // A poll 200 ms late: the next tick is a period after it.
        c.ticked(ms(260));
        assert_eq!(c.next(), ms(310));
    }

    #[test]
    fn a_sent_output_waits_a_period_unless_asked_for_at_once() {
        let mut c = Cadence::every(Duration::from_secs(1));
        assert!(c.due(Instant::ZERO));
        c.sent(ms(500));
        assert!(!c.due(ms(1499)) && c.due(ms(1500)));
        c.asap();
        assert!(c.due(ms(501)));
    }

    #[test]
    fn repeats_stop_after_their_count() {
        let mut r = Repeats::NONE;
        assert!(!r.due(ms(0)) && r.next().is_none());
        r.start(ms(100), 2);
        assert!(r.due(ms(100)));
        r.sent(ms(100));
        assert_eq!(r.next(), Some(ms(1100)));
        r.sent(ms(1100));
        assert!(!r.due(ms(5000)) && r.next().is_none());
    }
}
