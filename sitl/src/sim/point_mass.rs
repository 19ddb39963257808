//! The ideal vehicle: a point mass under a PD law with feed-forward
//! acceleration and acceleration saturation, the world of `model = "ideal"`.
//!
//! Per physics step h: a = a_ff + k_p (p_sp − p) + k_d (v_sp − v), clipped
//! to ‖a‖ ≤ a_sat, then v += a·h, p += v·h (semi-implicit Euler). It knows
//! its state exactly, takes setpoints the instant they arrive and never
//! stalls.

use onboard::vec3;

use super::vehicle::{Target, TimedSetpoint, Vehicle};

/// The point mass and its gains.
#[derive(Debug, Clone)]
pub struct PointMass {
    kp: f64,
    kd: f64,
    a_sat: f64,
    p: [f64; 3],
    v: [f64; 3],
    a: [f64; 3],
}

impl PointMass {
    /// A point mass with position gain `kp` (1/s²), velocity gain `kd`
    /// (1/s) and acceleration saturation `a_sat` (m/s²), at rest at the origin.
    pub fn new(kp: f64, kd: f64, a_sat: f64) -> PointMass {
        PointMass {
            kp,
            kd,
            a_sat,
            p: [0.0; 3],
            v: [0.0; 3],
            a: [0.0; 3],
        }
    }
}

impl Vehicle for PointMass {
    fn spawn(&mut self, p: [f64; 3], v: [f64; 3]) {
        self.p = p;
        self.v = v;
    }

    fn receive(&mut self, _now: f64, sp: TimedSetpoint) -> Option<TimedSetpoint> {
        Some(sp)
    }

    fn arrived(&mut self, _now: f64) -> Option<TimedSetpoint> {
        None
    }

    fn stalled(&mut self, _flight_t: f64) -> Option<[f64; 3]> {
        None
    }

    fn estimate(&self) -> ([f64; 3], [f64; 3]) {
        (self.p, self.v)
    }

    fn step(&mut self, h: f64, _flight_t: f64, target: Target) {
        // a_ff + k_p (p_sp − p) + k_d (v_sp − v), in that order of sums.
        let mut a = vec3::add(
            vec3::add(target.a, vec3::scale(vec3::sub(target.p, self.p), self.kp)),
            vec3::scale(vec3::sub(target.v, self.v), self.kd),
        );
        let n = vec3::norm(a);
        if n > self.a_sat {
            for x in &mut a {
                *x *= self.a_sat / n;
            }
        }
        for ((v, p), a) in self.v.iter_mut().zip(&mut self.p).zip(&a) {
            *v += a * h;
            *p += *v * h;
        }
        self.a = a;
    }

    fn state(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        (self.p, self.v, self.a)
    }
}
