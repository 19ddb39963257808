//! The in-flight monitor: where the autopilot says the drone is
//! (LOCAL_POSITION_NED, and that it still talks: HEARTBEAT), against where
//! the committed trajectory says it should be.
//!
//! The deviation judged is the larger of the position error now and the
//! one predicted [`MonitorConfig::look_ahead`] on at the velocity error:
//! a drone that stops dead is caught while it brakes, not once it has
//! fallen the whole threshold behind (position error grows only with the
//! square of time, the velocity error at once).
//!
//! The deviation budget comes from the plan's margins: the planner keeps
//! every pair ≥ c_d apart and two drones touch at 2 r_u, so a drone that
//! strays by less than the slack c_d − 2 r_u cannot touch a neighbour on
//! its own trajectory ([`trip_threshold`]). The monitor trips past that and
//! clears below half of it (hysteresis, so noise at the edge does not flap
//! the swarm). Half the slack (the bound if two neighbours stray towards
//! each other at once) tripped in most runs of 3 m/s wind with 5 m/s gusts
//! on the paper corridor and stalled the swarm for nothing: their tracking
//! errors reach 0.4–0.6 m while the flown pairs stay ≥ 1.6 m apart
//! (docs/robustness.md). A link that has spoken and then stays silent
//! for [`MonitorConfig::link_timeout`] is lost: the drone cannot know where
//! it is. What the swarm does about it is the node's rule
//! (`docs/protocol.md`, "In-flight monitor"). No clock, no heap: the
//! caller passes every instant.

use crate::time::{Duration, Instant};

/// The monitor's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorConfig {
    /// The autopilot link is lost after this long without a report or heartbeat.
    pub link_timeout: Duration,
    /// Clear below this fraction of the trip threshold, (0, 1].
    pub clear_fraction: f64,
    /// The trip threshold when the plan leaves no slack (c_d ≤ 2 r_u), m.
    pub floor_m: f64,
    /// How far ahead the velocity error is extrapolated.
    pub look_ahead: Duration,
}

impl MonitorConfig {
    /// 1 s of silence (PX4 streams LOCAL_POSITION_NED at 30–50 Hz), clear
    /// at ½, floor 5 cm, look 0.5 s ahead.
    pub const DEFAULT: MonitorConfig = MonitorConfig {
        link_timeout: Duration::from_secs(1),
        clear_fraction: 0.5,
        floor_m: 0.05,
        look_ahead: Duration::from_millis(500),
    };
}

/// The deviation one drone may have before the swarm reacts, m:
/// c_d − 2 r_u, at least `floor_m`.
pub fn trip_threshold(min_separation: f64, radius: f64, floor_m: f64) -> f64 {
    let t = min_separation - 2.0 * radius;
    if t.is_finite() && t > floor_m {
        t
    } else {
        floor_m
    }
}

/// What the monitor concludes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Nothing heard from the autopilot yet: nothing to judge.
    Unarmed,
    /// On the trajectory (deviation in m).
    Nominal(f64),
    /// Past the threshold (deviation in m); stays so until below the clear level.
    Deviating(f64),
    /// The autopilot link went silent.
    LinkLost,
}

/// One drone's monitor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Monitor {
    cfg: MonitorConfig,
    threshold_m: f64,
    /// The last estimate: position (plan ENU, m) and velocity (m/s).
    state: Option<([f64; 3], [f64; 3])>,
    /// When `state` was reported.
    state_at: Instant,
    /// Estimates reported at or before this are not judged ([`Monitor::rearm`]).
    fresh_after: Option<Instant>,
    last_heard: Option<Instant>,
    tripped: bool,
}

impl Monitor {
    /// A monitor that trips past `threshold_m`.
    pub const fn new(cfg: MonitorConfig, threshold_m: f64) -> Monitor {
        Monitor {
            cfg,
            threshold_m,
            state: None,
            state_at: Instant::ZERO,
            fresh_after: None,
            last_heard: None,
            tripped: false,
        }
    }

    /// The trip threshold, m.
    pub fn threshold_m(&self) -> f64 {
        self.threshold_m
    }

    /// The autopilot's estimate at `now`: position (plan ENU, m) and
    /// velocity (ENU, m/s). Non-finite numbers are not an estimate: they
    /// count as silence.
    pub fn on_estimate(&mut self, now: Instant, p: [f64; 3], v: [f64; 3]) {
        if p.iter().chain(&v).all(|x| x.is_finite()) {
            self.state = Some((p, v));
            self.state_at = now;
            self.last_heard = Some(now);
        }
    }

    /// The autopilot's HEARTBEAT at `now`.
    pub fn on_heartbeat(&mut self, now: Instant) {
        self.last_heard = Some(now);
    }

    /// Sets the trip threshold (a new plan), m.
    pub fn set_threshold(&mut self, threshold_m: f64) {
        self.threshold_m = threshold_m;
        self.tripped = false;
    }

    /// Judges only estimates reported after `now` (the launch: the vehicle
    /// at rest before it is not off a trajectory that starts moving).
    pub fn rearm(&mut self, now: Instant) {
        self.fresh_after = Some(now);
        self.tripped = false;
    }

    /// Forgets the trip (a new flight, or the ground took over).
    pub fn reset(&mut self) {
        self.tripped = false;
    }

    /// The verdict at `now` against the committed position and velocity.
    pub fn check(&mut self, now: Instant, committed: ([f64; 3], [f64; 3])) -> Verdict {
        let Some(heard) = self.last_heard else {
            return Verdict::Unarmed;
        };
        if now.saturating_since(heard) > self.cfg.link_timeout {
            return Verdict::LinkLost;
        }
        let Some((p, v)) = self.state else {
            return Verdict::Unarmed;
        };
        if self.fresh_after.is_some_and(|t| self.state_at <= t) {
            return Verdict::Unarmed;
        }
        let (pc, vc) = committed;
        let tau = self.cfg.look_ahead.secs_f64();
        let (mut now_sq, mut ahead_sq) = (0.0, 0.0);
        for c in 0..3 {
            let dp = p[c] - pc[c];
            let ahead = dp + (v[c] - vc[c]) * tau;
            now_sq += dp * dp;
            ahead_sq += ahead * ahead;
        }
        let by = libm::sqrt(if ahead_sq > now_sq { ahead_sq } else { now_sq });
        let clear = self.cfg.clear_fraction * self.threshold_m;
        self.tripped = if self.tripped {
            by >= clear
        } else {
            by > self.threshold_m
        };
        if self.tripped {
            Verdict::Deviating(by)
        } else {
            Verdict::Nominal(by)
        }
    }
}

/// A deviation in whole centimetres for the heartbeat, saturating
/// (`u16::MAX` also stands for "unknown": the link is lost).
pub fn centimetres(by_m: f64) -> u16 {
    let cm = by_m * 100.0;
    if cm.is_finite() && cm >= 0.0 {
        if cm >= f64::from(u16::MAX - 1) {
            u16::MAX - 1
        } else {
            cm as u16
        }
    } else {
        u16::MAX
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ZERO: ([f64; 3], [f64; 3]) = ([0.0; 3], [0.0; 3]);

    fn at(ms: u64) -> Instant {
        Instant::from_micros(ms * 1000)
    }

    #[test]
    fn the_threshold_is_the_separation_slack() {
        assert!((trip_threshold(1.0, 0.16, 0.05) - 0.68).abs() < 1e-12);
        assert_eq!(trip_threshold(0.35, 0.16, 0.05), 0.05);
        assert_eq!(trip_threshold(f64::NAN, 0.16, 0.05), 0.05);
    }

    #[test]
    fn trips_past_the_threshold_and_clears_below_half() {
        let mut m = Monitor::new(MonitorConfig::DEFAULT, 0.34);
        assert_eq!(m.check(at(0), ZERO), Verdict::Unarmed);
        m.on_estimate(at(0), [0.3, 0.0, 0.0], [0.0; 3]);
        assert!(matches!(m.check(at(0), ZERO), Verdict::Nominal(_)));
        m.on_estimate(at(20), [0.4, 0.0, 0.0], [0.0; 3]);
        assert!(matches!(m.check(at(20), ZERO), Verdict::Deviating(_)));
        m.on_estimate(at(40), [0.2, 0.0, 0.0], [0.0; 3]);
        assert!(
            matches!(m.check(at(40), ZERO), Verdict::Deviating(_)),
            "0.2 m is above the clear level 0.17 m"
        );
        m.on_estimate(at(60), [0.1, 0.0, 0.0], [0.0; 3]);
        assert!(matches!(m.check(at(60), ZERO), Verdict::Nominal(_)));
    }

    #[test]
    fn a_drone_braking_on_its_trajectory_trips_before_it_falls_behind() {
        let mut m = Monitor::new(MonitorConfig::DEFAULT, 0.34);
        // 10 cm behind but 1 m/s slower than committed: 0.6 m in 0.5 s.
        m.on_estimate(at(0), [0.0, -0.1, 0.0], [0.0, 2.5, 0.0]);
        assert!(matches!(
            m.check(at(0), ([0.0; 3], [0.0, 3.5, 0.0])),
            Verdict::Deviating(by) if (by - 0.6).abs() < 1e-9
        ));
    }

    #[test]
    fn a_silent_link_is_lost_and_garbage_is_silence() {
        let mut m = Monitor::new(MonitorConfig::DEFAULT, 0.34);
        m.on_heartbeat(at(0));
        assert_eq!(m.check(at(500), ZERO), Verdict::Unarmed);
        m.on_estimate(at(600), [f64::NAN, 0.0, 0.0], [0.0; 3]);
        assert_eq!(m.check(at(1001), ZERO), Verdict::LinkLost);
        m.on_heartbeat(at(1100));
        assert_eq!(m.check(at(1100), ZERO), Verdict::Unarmed);
    }

    #[test]
    fn centimetres_saturate() {
        assert_eq!(centimetres(0.345), 34);
        assert_eq!(centimetres(1e9), u16::MAX - 1);
        assert_eq!(centimetres(f64::NAN), u16::MAX);
    }
}
