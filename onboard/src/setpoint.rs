//! Setpoints: the agreed trajectory sampled at any time into position,
//! velocity and acceleration (ENU), for the autopilot.
//!
//! Interpolation: linear segments with parabolic blends. On interval j the
//! drone moves at u_j = (P_{j+1} − P_j)/Δt_j. Around each interior waypoint
//! i the velocity changes linearly from u_{i−1} to u_i over r_i =
//! min(Δt_{i−1}, Δt_i), centred on the waypoint's time T_i, with the constant
//! acceleration (u_i − u_{i−1})/r_i. Consequences:
//! - position, velocity and acceleration are consistent (v = ṗ, a = v̇),
//!   position and velocity are continuous;
//! - between blends the drone is exactly on the segment P_j → P_{j+1} at the
//!   time the agreed timeline says, so all drones stay synchronised; at T_i
//!   it cuts the corner by ‖u_i − u_{i−1}‖·r_i/8 (≤ a_max r_i²/8, 8 mm for
//!   a_max = 0.4 m/s² and r = 0.4 s);
//! - ‖v‖ never exceeds max ‖u_j‖ (a convex combination), and ‖a‖ is exactly
//!   the blend acceleration that `timeline::Timeline::check` bounds, so the
//!   samples respect the limits whenever the timeline passes its check.
//!
//! Before t = 0 the trajectory holds P_0 with the first interval's velocity
//! (the plan starts moving, as the leader does); the node holds P_0 at rest
//! until launch. After T_{N−1} the drone brakes along its last velocity at
//! [`BRAKE_FRACTION`]·a_max to rest, then holds that point.

use crate::timeline::Timeline;
use crate::vec3::{axpy, norm};

/// Deceleration after the last waypoint, as a fraction of a_max.
pub const BRAKE_FRACTION: f64 = 0.9;
/// Default setpoint rate, Hz.
pub const DEFAULT_RATE_HZ: u16 = 20;
/// Slowest rate accepted: PX4 offboard leaves offboard below 2 Hz.
pub const MIN_RATE_HZ: u16 = 5;

/// One sample of the trajectory, ENU.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoint {
    /// Trajectory time, s from the start (launch).
    pub t: f64,
    /// Position, m.
    pub position: [f64; 3],
    /// Velocity, m/s.
    pub velocity: [f64; 3],
    /// Acceleration, m/s².
    pub acceleration: [f64; 3],
}

impl Setpoint {
    /// At rest at `p`.
    pub const fn hold(t: f64, p: [f64; 3]) -> Self {
        Setpoint {
            t,
            position: p,
            velocity: [0.0; 3],
            acceleration: [0.0; 3],
        }
    }
}

/// Samples `tl` at trajectory time `t` (s). `a_max` sets the final braking.
pub fn sample(tl: &Timeline, a_max: f64, t: f64) -> Setpoint {
    let p = tl.waypoints.points();
    let n = p.len();
    if n < 2 {
        return Setpoint::hold(t, p.first().copied().unwrap_or([0.0; 3]));
    }
    if t <= 0.0 {
        return Setpoint {
            t,
            position: p[0],
            velocity: tl.velocity(0),
            acceleration: [0.0; 3],
        };
    }
    // Find interval j with T_j <= t < T_{j+1}.
    let mut t_j = 0.0;
    let mut j = 0;
    while j < n - 1 {
        let dt = tl.intervals.seconds(j);
        if t < t_j + dt {
            break;
        }
        t_j += dt;
        j += 1;
    }
    if j == n - 1 {
        return brake(tl, a_max, t, t - t_j);
    }
    let dt = tl.intervals.seconds(j);
    let u = tl.velocity(j);
    // Blend at waypoint j (left end), if interior and within r_j/2 of T_j.
    if j >= 1 {
        let r = tl.blend(j);
        if t - t_j < 0.5 * r {
            return in_blend(tl, j, p[j], r, t, t - t_j + 0.5 * r);
        }
    }
    // Blend at waypoint j + 1 (right end).
    if j < n - 2 {
        let r = tl.blend(j + 1);
        if t_j + dt - t < 0.5 * r {
            return in_blend(tl, j + 1, p[j + 1], r, t, 0.5 * r - (t_j + dt - t));
        }
    }
    Setpoint {
        t,
        position: axpy(p[j], t - t_j, u),
        velocity: u,
        acceleration: [0.0; 3],
    }
}

/// Inside the blend at waypoint `i` (at `p_i`, duration `r`), `tau` from its start.
fn in_blend(tl: &Timeline, i: usize, p_i: [f64; 3], r: f64, t: f64, tau: f64) -> Setpoint {
    let u0 = tl.velocity(i - 1);
    let a = tl.blend_accel(i);
    let start = axpy(p_i, -0.5 * r, u0);
    Setpoint {
        t,
        position: axpy(axpy(start, tau, u0), 0.5 * tau * tau, a),
        velocity: axpy(u0, tau, a),
        acceleration: a,
    }
}

fn brake(tl: &Timeline, a_max: f64, t: f64, tau: f64) -> Setpoint {
    let p = tl.waypoints.points();
    let end = p[p.len() - 1];
    let v = tl.velocity(p.len() - 2);
    let speed = norm(v);
    let decel = BRAKE_FRACTION * a_max;
    // NaN-safe: anything but a positive speed and deceleration holds.
    if speed.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater)
        || decel.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater)
    {
        return Setpoint::hold(t, end);
    }
    let t_stop = speed / decel;
    let dir = [v[0] / speed, v[1] / speed, v[2] / speed];
    let a = [-dir[0] * decel, -dir[1] * decel, -dir[2] * decel];
    if tau >= t_stop {
        return Setpoint::hold(t, axpy(end, 0.5 * t_stop, v));
    }
    Setpoint {
        t,
        position: axpy(axpy(end, tau, v), 0.5 * tau * tau, a),
        velocity: axpy(v, tau, a),
        acceleration: a,
    }
}

/// When the trajectory (with its braking) is over: T_{N−1} + stop time.
pub fn end_time(tl: &Timeline, a_max: f64) -> f64 {
    let p = tl.waypoints.points();
    if p.len() < 2 {
        return 0.0;
    }
    let speed = norm(tl.velocity(p.len() - 2));
    let decel = BRAKE_FRACTION * a_max;
    let stop = if speed > 0.0 && decel > 0.0 {
        speed / decel
    } else {
        0.0
    };
    tl.duration() + stop
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timeline::{Intervals, Limits, Waypoints};

    fn zigzag() -> Timeline {
        let mut pts = [[0.0; 3]; 12];
        for (i, q) in pts.iter_mut().enumerate() {
            *q = [0.05 * (i % 3) as f64, 1.2 * i as f64, 2.0 + 0.02 * i as f64];
        }
        let w = Waypoints::from_points(&pts).unwrap();
        let mut codes = [0u32; 11];
        for (j, c) in codes.iter_mut().enumerate() {
            *c = (0.4f32 + 0.01 * j as f32).to_bits();
        }
        Timeline::new(w, Intervals::from_codes(&codes).unwrap()).unwrap()
    }

    #[test]
    fn samples_are_continuous_and_consistent() {
        let tl = zigzag();
        let h = 1e-4;
        let end = end_time(&tl, 0.4);
        let a_bound = tl
            .check(Limits {
                v_max: 4.0,
                a_max: 0.4,
            })
            .max_accel
            .max(0.36);
        let mut t = 0.0;
        while t < end + 1.0 {
            let s0 = sample(&tl, 0.4, t);
            let s1 = sample(&tl, 0.4, t + h);
            for c in 0..3 {
                let fd = (s1.position[c] - s0.position[c]) / h;
                let mid = 0.5 * (s0.velocity[c] + s1.velocity[c]);
                assert!(
                    (fd - mid).abs() < 1e-6,
                    "v != dp/dt at t={t}: {fd} vs {mid}"
                );
                assert!((s1.velocity[c] - s0.velocity[c]).abs() <= a_bound * h * 1.0001 + 1e-12);
            }
            t += 0.0137;
        }
    }

    #[test]
    fn samples_stay_near_the_timed_waypoints() {
        let tl = zigzag();
        for i in 0..tl.waypoints.len() {
            let s = sample(&tl, 0.4, tl.time_of(i));
            let p = tl.waypoints.points()[i];
            let d = norm([
                s.position[0] - p[0],
                s.position[1] - p[1],
                s.position[2] - p[2],
            ]);
            assert!(d < 0.02, "waypoint {i} off by {d} m");
        }
    }

    #[test]
    fn samples_respect_the_limits_the_timeline_passes() {
        let tl = zigzag();
        let c = tl.check(Limits {
            v_max: 4.0,
            a_max: 0.4,
        });
        let mut t = -0.5;
        while t < end_time(&tl, 0.4) + 1.0 {
            let s = sample(&tl, 0.4, t);
            assert!(norm(s.velocity) <= c.max_speed * (1.0 + 1e-12));
            assert!(norm(s.acceleration) <= c.max_accel.max(0.9 * 0.4) * (1.0 + 1e-12));
            t += 0.01;
        }
    }
}
