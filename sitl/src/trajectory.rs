//! A drone's agreed trajectory as the harness reads it: the waypoints and
//! intervals the real onboard node agreed, sampled with
//! `onboard::setpoint::sample` — the interpolation the node's setpoints come
//! from, so the tracking error measures the autopilot alone — and an
//! independent discrete limit check.
//!
//! Discrete kinematics on non-uniform intervals (they reduce to the QP's
//! ‖ΔP‖/t_s and ‖Δ²P‖/t_s² when every Δt_i = t_s):
//! - segment velocity s_i = (P_{i+1} − P_i)/Δt_i, i = 0..N−2;
//! - acceleration at interior waypoint i: a_i = (s_i − s_{i−1}) / ((Δt_{i−1} + Δt_i)/2).
//!
//! The interpolation (see `onboard::setpoint`) is linear segments with
//! parabolic blends of span min(Δt_{i−1}, Δt_i) around each interior
//! waypoint; after the last waypoint it brakes to rest.

use onboard::setpoint;
use onboard::timeline::{encode_interval, Intervals, Timeline, Waypoints};
use onboard::vec3::{scale, sub};

/// A trajectory in ENU metres, time from the launch.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Trajectory {
    /// Waypoints P_i (3D: the QP's x, y and the fixed altitude).
    pub p: Vec<[f64; 3]>,
    /// Intervals Δt_i (N − 1), s (f32 values, as agreed).
    pub dt: Vec<f64>,
    /// Times T_i = Σ_{j<i} Δt_j (N).
    pub t: Vec<f64>,
    /// The acceleration limit the node brakes with after the end, m/s².
    pub a_max: f64,
}

/// Euclidean norm (the workspace's one, re-exported for sitl's callers).
pub use onboard::vec3::norm;

/// Segment velocities s_i.
pub fn segment_velocities(p: &[[f64; 3]], dt: &[f64]) -> Vec<[f64; 3]> {
    (0..dt.len())
        .map(|i| scale(sub(p[i + 1], p[i]), 1.0 / dt[i]))
        .collect()
}

/// Speeds ‖s_i‖ per interval and accelerations ‖a_i‖ per interior waypoint
/// (index i − 1 for waypoint i).
pub fn discrete_limits(p: &[[f64; 3]], dt: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let s = segment_velocities(p, dt);
    let speed = s.iter().map(|v| norm(*v)).collect();
    let accel = (1..s.len())
        .map(|i| norm(sub(s[i], s[i - 1])) / (0.5 * (dt[i - 1] + dt[i])))
        .collect();
    (speed, accel)
}

impl Trajectory {
    /// The agreed trajectory through `p` with intervals `dt`.
    ///
    /// # Panics
    /// If `p.len() != dt.len() + 1` or there are fewer than 2 waypoints.
    pub fn new(p: Vec<[f64; 3]>, dt: Vec<f64>, a_max: f64) -> Trajectory {
        assert!(
            p.len() >= 2 && dt.len() + 1 == p.len(),
            "N waypoints need N − 1 intervals"
        );
        let mut t = vec![0.0];
        for d in &dt {
            t.push(t.last().unwrap() + d);
        }
        Trajectory { p, dt, t, a_max }
    }

    /// Duration T_{N−1}.
    pub fn duration(&self) -> f64 {
        *self.t.last().unwrap()
    }

    /// The onboard timeline of these waypoints and intervals.
    fn timeline(&self) -> Option<Timeline> {
        let codes: Vec<u32> = self.dt.iter().map(|&d| encode_interval(d)).collect();
        let w = Waypoints::from_points(&self.p).ok()?;
        let i = Intervals::from_codes(&codes).ok()?;
        Timeline::new(w, i).ok()
    }

    /// Position, velocity and acceleration at time `time` from the launch,
    /// as the node's setpoints sample them (NaN if the node could not hold
    /// this trajectory, which it then never agreed to).
    pub fn sample(&self, time: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        match self.timeline() {
            Some(tl) => {
                let s = setpoint::sample(&tl, self.a_max, time);
                (s.position, s.velocity, s.acceleration)
            }
            None => ([f64::NAN; 3], [f64::NAN; 3], [f64::NAN; 3]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wavy(n: usize) -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| [0.3 * (i as f64 * 0.7).sin(), 1.6 * i as f64, 2.0])
            .collect()
    }

    #[test]
    fn sampling_keeps_the_discrete_limits_and_passes_near_the_waypoints() {
        let p = wavy(10);
        let dt: Vec<f64> = (0..9)
            .map(|i| f64::from(0.4f32 + 0.01 * i as f32))
            .collect();
        let tr = Trajectory::new(p.clone(), dt.clone(), 0.4);
        let (speed, _) = discrete_limits(&p, &dt);
        let vmax = speed.iter().fold(0.0f64, |m, &x| m.max(x));
        for (i, w) in p.iter().enumerate() {
            let (q, _, a) = tr.sample(tr.t[i]);
            // The blend cuts the corner by at most ‖a‖ r²/8.
            let r = dt[i.saturating_sub(1)].min(dt[i.min(dt.len() - 1)]);
            assert!(
                norm(sub(q, *w)) <= norm(a) * r * r / 8.0 + 1e-9,
                "waypoint {i}"
            );
        }
        for s in 0..=500 {
            let (_, v, _) = tr.sample(tr.duration() * s as f64 / 500.0);
            assert!(norm(v) <= vmax + 1e-9);
        }
        // Velocity is the derivative of position.
        let (t, h) = (1.37, 1e-5);
        let (a, _, _) = tr.sample(t - h);
        let (b, _, _) = tr.sample(t + h);
        let (_, v, _) = tr.sample(t);
        let fd = scale(sub(b, a), 0.5 / h);
        assert!(norm(sub(fd, v)) < 1e-5);
    }
}
