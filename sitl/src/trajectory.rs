//! A drone's agreed trajectory as the harness reads it: the waypoints and
//! intervals the real onboard node agreed, with an independent discrete
//! limit check and a smooth interpolation for `flight.json` and the metrics
//! (the setpoints the autopilots fly come from `onboard::setpoint`, as
//! MAVLink bytes).
//!
//! Discrete kinematics on non-uniform intervals (they reduce to the QP's
//! ‖ΔP‖/t_s and ‖Δ²P‖/t_s² when every Δt_i = t_s):
//! - segment velocity s_i = (P_{i+1} − P_i)/Δt_i, i = 0..N−2;
//! - acceleration at interior waypoint i: a_i = (s_i − s_{i−1}) / ((Δt_{i−1} + Δt_i)/2).
//!
//! Interpolation (what the setpoints sample): the velocity is linear in
//! time between the segment velocities s_i placed at the segment midpoints
//! τ_i = T_i + Δt_i/2 (constant s_0 before τ_0 and s_{N−2} after the last
//! midpoint), and the position is its integral from P_0. This is the
//! quadratic B-spline of the waypoint polygon: its acceleration is piecewise
//! constant and equal to the discrete a_i above, and its speed is a convex
//! combination of the segment speeds, so the interpolated trajectory keeps
//! exactly the limits the negotiation enforced. It passes within
//! ‖Δ²P‖/8 (≈ a_max·Δt²/8, 8 mm on paper-corridor) of every waypoint,
//! inside the triangle of the corner.

/// A trajectory in ENU metres, time from the launch.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Trajectory {
    /// Waypoints P_i (3D: the QP's x, y and the fixed altitude).
    pub p: Vec<[f64; 3]>,
    /// Intervals Δt_i (N − 1), s.
    pub dt: Vec<f64>,
    /// Times T_i = Σ_{j<i} Δt_j (N).
    pub t: Vec<f64>,
    /// Segment velocities s_i (N − 1).
    pub s: Vec<[f64; 3]>,
    /// Knots τ_i = T_i + Δt_i/2 (N − 1).
    pub knot: Vec<f64>,
    /// Position at each knot (N − 1).
    pub q: Vec<[f64; 3]>,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Euclidean norm.
pub fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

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
    /// Builds the interpolation.
    ///
    /// # Panics
    /// If `p.len() != dt.len() + 1` or there are fewer than 2 waypoints.
    pub fn new(p: Vec<[f64; 3]>, dt: Vec<f64>) -> Trajectory {
        assert!(
            p.len() >= 2 && dt.len() + 1 == p.len(),
            "N waypoints need N − 1 intervals"
        );
        let mut t = vec![0.0];
        for d in &dt {
            t.push(t.last().unwrap() + d);
        }
        let s = segment_velocities(&p, &dt);
        let knot: Vec<f64> = (0..dt.len()).map(|i| t[i] + 0.5 * dt[i]).collect();
        let mut q = vec![add(p[0], scale(s[0], knot[0]))];
        for j in 1..knot.len() {
            let h = knot[j] - knot[j - 1];
            // Linear velocity from s_{j−1} to s_j: the mean times the span.
            q.push(add(q[j - 1], scale(add(s[j - 1], s[j]), 0.5 * h)));
        }
        Trajectory {
            p,
            dt,
            t,
            s,
            knot,
            q,
        }
    }

    /// Duration T_{N−1}.
    pub fn duration(&self) -> f64 {
        *self.t.last().unwrap()
    }

    /// Position, velocity and acceleration at time `time` from the launch
    /// (before 0 and after the last knot it moves on at the end velocity).
    pub fn sample(&self, time: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let m = self.knot.len();
        if time <= self.knot[0] {
            return (add(self.p[0], scale(self.s[0], time)), self.s[0], [0.0; 3]);
        }
        if time >= self.knot[m - 1] {
            let tau = time - self.knot[m - 1];
            return (
                add(self.q[m - 1], scale(self.s[m - 1], tau)),
                self.s[m - 1],
                [0.0; 3],
            );
        }
        let j = self.knot.partition_point(|&k| k <= time) - 1;
        let h = self.knot[j + 1] - self.knot[j];
        let a = scale(sub(self.s[j + 1], self.s[j]), 1.0 / h);
        let tau = time - self.knot[j];
        let v = add(self.s[j], scale(a, tau));
        let p = add(
            self.q[j],
            add(scale(self.s[j], tau), scale(a, 0.5 * tau * tau)),
        );
        (p, v, a)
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
    fn interpolation_keeps_the_discrete_limits_and_stays_near_the_waypoints() {
        let p = wavy(10);
        let dt: Vec<f64> = (0..9).map(|i| 0.4 + 0.01 * i as f64).collect();
        let tr = Trajectory::new(p.clone(), dt.clone());
        let (speed, accel) = discrete_limits(&p, &dt);
        let (vmax, amax) = (
            speed.iter().fold(0.0f64, |m, &x| m.max(x)),
            accel.iter().fold(0.0f64, |m, &x| m.max(x)),
        );
        for (i, w) in p.iter().enumerate() {
            let (q, _, _) = tr.sample(tr.t[i]);
            assert!(
                norm(sub(q, *w)) <= amax * 0.5f64.powi(2) / 8.0 * 1.5 + 1e-9,
                "waypoint {i}"
            );
        }
        for s in 0..=500 {
            let (_, v, a) = tr.sample(tr.duration() * s as f64 / 500.0);
            assert!(norm(v) <= vmax + 1e-9 && norm(a) <= amax + 1e-9);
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
