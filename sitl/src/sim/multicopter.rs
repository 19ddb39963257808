//! A PX4-like multicopter: the position and velocity loops of PX4's
//! `mc_pos_control` on the state estimate, the thrust vector limited in
//! tilt and magnitude, a first-order attitude/thrust response, linear drag
//! against the air, and wind.
//!
//! Per physics step h (ENU, z up, g = 9.81 m/s²):
//!
//! ```text
//! v_c  = v_ff + K_p (p_sp − p̂)                         (horizontal ≤ vel_max_xy)
//! a_sp = a_ff + K_v (v_c − v̂) + ∫ K_i (v_c − v̂) + K_d (a_ff − a)
//! T    = a_sp + g ẑ;  T_z ∈ [0.1 g, T_max];  ‖T_xy‖ ≤ min(T_z tan θ_max, √(T_max² − T_z²))
//! a_c ← a_c + (T − g ẑ − a_c)(1 − e^(−h/τ))             (attitude/thrust lag)
//! a    = a_c − (c_drag / m)(v − w)
//! v ← v + a h;  p ← p + v h
//! ```
//!
//! with p̂, v̂ the estimate ([`super::estimate`]) and w the wind
//! ([`super::wind`]). The integrator stops on an axis whose thrust was
//! limited (anti-windup), as PX4's does. A flying start begins trimmed: the
//! integrator and the thrust already hold the spawn velocity against the
//! drag in the mean wind.

// Axis-indexed loops read as the equations above (x, y share gains, z has its own).
#![allow(clippy::needless_range_loop)]

use std::collections::VecDeque;

use onboard::vec3::{self, sub};

use super::estimate::Estimate;
use super::vehicle::{Target, TimedSetpoint, Vehicle};
use super::wind::Wind;
use super::SimConfig;

/// Gravity, m/s².
pub const G: f64 = 9.81;
/// Largest vertical velocity setpoint of the position loop, m/s (PX4's MPC_Z_VEL_MAX_UP).
const VEL_MAX_Z: f64 = 3.0;
/// A stalled vehicle holds where it is once slower than this, m/s.
const BRAKED_M_S: f64 = 0.3;
/// The integrator's largest magnitude per axis, m/s².
const INTEGRATOR_LIMIT: f64 = 5.0;

/// One simulated multicopter with its controller, wind and estimator.
#[derive(Debug, Clone)]
pub struct Multicopter {
    cfg: SimConfig,
    /// Position (truth), ENU m.
    pub p: [f64; 3],
    /// Velocity (truth), m/s.
    pub v: [f64; 3],
    /// Acceleration of the last step (truth, drag and wind included), m/s².
    pub a: [f64; 3],
    /// The attitude/thrust loop's acceleration (gravity removed), m/s².
    a_ctrl: [f64; 3],
    integrator: [f64; 3],
    /// The estimate of the last step.
    pub estimate: ([f64; 3], [f64; 3]),
    /// The wind of the last step, ENU m/s.
    pub wind_now: [f64; 3],
    wind: Wind,
    estimator: Estimate,
    /// Stall windows, s after the launch.
    stalls: Vec<(f64, f64)>,
    stall_hold: Option<[f64; 3]>,
    /// Setpoints in transit on the companion link: (active from, setpoint).
    in_transit: VecDeque<(f64, TimedSetpoint)>,
    /// Steps spent stalled.
    pub stalled_steps: u64,
}

impl Multicopter {
    /// Drone `k` under `cfg`.
    pub fn new(cfg: &SimConfig, k: usize) -> Multicopter {
        Multicopter {
            cfg: cfg.clone(),
            p: [0.0; 3],
            v: [0.0; 3],
            a: [0.0; 3],
            a_ctrl: [0.0; 3],
            integrator: [0.0; 3],
            estimate: ([0.0; 3], [0.0; 3]),
            wind_now: [0.0; 3],
            wind: Wind::new(cfg, k),
            estimator: Estimate::new(cfg, k),
            stalls: cfg.faults.stalls(k),
            stall_hold: None,
            in_transit: VecDeque::new(),
            stalled_steps: 0,
        }
    }

    /// Drag over mass, 1/s.
    fn drag(&self) -> f64 {
        self.cfg.drag_n_per_m_s / self.cfg.mass_kg
    }

    /// The companion link's latency, s.
    pub fn latency_s(&self) -> f64 {
        self.cfg.latency_ms * 1e-3
    }

    fn velocity_command(&self, target: Target) -> [f64; 3] {
        let (pe, _) = self.estimate;
        let mut v = [0.0; 3];
        for c in 0..2 {
            v[c] = target.v[c] + self.cfg.pos_p * (target.p[c] - pe[c]);
        }
        let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
        if n > self.cfg.vel_max_xy {
            v[0] *= self.cfg.vel_max_xy / n;
            v[1] *= self.cfg.vel_max_xy / n;
        }
        v[2] =
            (target.v[2] + self.cfg.pos_p_z * (target.p[2] - pe[2])).clamp(-VEL_MAX_Z, VEL_MAX_Z);
        v
    }

    fn velocity_error(&self, target: Target) -> [f64; 3] {
        sub(self.velocity_command(target), self.estimate.1)
    }

    fn velocity_loop(&self, e: [f64; 3], target: Target) -> [f64; 3] {
        let mut a = [0.0; 3];
        for c in 0..3 {
            let (p, d) = if c < 2 {
                (self.cfg.vel_p, self.cfg.vel_d)
            } else {
                (self.cfg.vel_p_z, 0.0)
            };
            a[c] = target.a[c] + p * e[c] + self.integrator[c] + d * (target.a[c] - self.a[c]);
        }
        a
    }

    /// The commanded acceleration after the tilt and thrust limits, and
    /// which axes were limited.
    fn thrust_limits(&self, a_sp: [f64; 3]) -> ([f64; 3], [bool; 3]) {
        let t_max = self.cfg.thrust_to_weight * G;
        let tz_raw = a_sp[2] + G;
        let tz = tz_raw.clamp(0.1 * G, t_max);
        let xy_max = (tz * self.cfg.max_tilt_deg.to_radians().tan())
            .min((t_max * t_max - tz * tz).max(0.0).sqrt());
        let xy = (a_sp[0] * a_sp[0] + a_sp[1] * a_sp[1]).sqrt();
        let s = if xy > xy_max { xy_max / xy } else { 1.0 };
        let limited_xy = xy > xy_max;
        (
            [a_sp[0] * s, a_sp[1] * s, tz - G],
            [limited_xy, limited_xy, tz != tz_raw],
        )
    }
}

impl Vehicle for Multicopter {
    /// Starts flying at `p` with velocity `v`, trimmed against the mean wind.
    fn spawn(&mut self, p: [f64; 3], v: [f64; 3]) {
        self.p = p;
        self.v = v;
        let w = self.wind.shared_at(0.0);
        let d = self.drag();
        for c in 0..3 {
            self.a_ctrl[c] = d * (v[c] - w[c]);
            self.integrator[c] = self.a_ctrl[c].clamp(-INTEGRATOR_LIMIT, INTEGRATOR_LIMIT);
        }
        self.estimate = (p, v);
    }

    /// The setpoint reaches the controller after the link's latency.
    fn receive(&mut self, now: f64, sp: TimedSetpoint) -> Option<TimedSetpoint> {
        let at = now + self.latency_s();
        self.in_transit.push_back((at, sp));
        None
    }

    fn arrived(&mut self, now: f64) -> Option<TimedSetpoint> {
        let n = self
            .in_transit
            .iter()
            .take_while(|(at, _)| *at <= now + 1e-12)
            .count();
        self.in_transit.drain(..n).next_back().map(|(at, mut sp)| {
            sp.t = at;
            sp
        })
    }

    /// Stalled, it does what PX4's Hold does: brakes (the target follows
    /// the estimate while faster than 0.3 m/s) and holds where it stopped.
    fn stalled(&mut self, t: f64) -> Option<[f64; 3]> {
        let inside = self.stalls.iter().any(|&(a, b)| t >= a && t < b);
        if !inside {
            self.stall_hold = None;
            return None;
        }
        self.stalled_steps += 1;
        let (here, v) = self.estimate;
        if vec3::norm(v) > BRAKED_M_S {
            self.stall_hold = None;
            return Some(here);
        }
        Some(*self.stall_hold.get_or_insert(here))
    }

    fn step(&mut self, h: f64, t: f64, target: Target) {
        let airspeed = vec3::norm(sub(self.v, self.wind_now));
        self.wind_now = self.wind.step(t, h, airspeed);
        self.estimate = self.estimator.step(h, self.p, self.v);
        let e = self.velocity_error(target);
        let a_sp = self.velocity_loop(e, target);
        let (a_cmd, limited) = self.thrust_limits(a_sp);
        for c in 0..3 {
            if !limited[c] {
                let gain = if c < 2 {
                    self.cfg.vel_i
                } else {
                    self.cfg.vel_i_z
                };
                self.integrator[c] = (self.integrator[c] + gain * e[c] * h)
                    .clamp(-INTEGRATOR_LIMIT, INTEGRATOR_LIMIT);
            }
        }
        let lag = if self.cfg.attitude_tau_s > 0.0 {
            1.0 - (-h / self.cfg.attitude_tau_s).exp()
        } else {
            1.0
        };
        let d = self.drag();
        for c in 0..3 {
            self.a_ctrl[c] += (a_cmd[c] - self.a_ctrl[c]) * lag;
            self.a[c] = self.a_ctrl[c] - d * (self.v[c] - self.wind_now[c]);
            self.v[c] += self.a[c] * h;
            self.p[c] += self.v[c] * h;
        }
    }

    fn estimate(&self) -> ([f64; 3], [f64; 3]) {
        self.estimate
    }

    fn state(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        (self.p, self.v, self.a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Model;

    fn quiet() -> SimConfig {
        SimConfig {
            model: Model::Px4,
            noise_m: 0.0,
            velocity_noise_m_s: 0.0,
            bias_m_per_sqrt_s: 0.0,
            ..SimConfig::default()
        }
    }

    fn fly(cfg: &SimConfig, seconds: f64) -> (Multicopter, f64) {
        let mut m = Multicopter::new(cfg, 0);
        m.spawn([0.0, 0.0, 2.0], [0.0, 3.0, 0.0]);
        let h = 0.005;
        let mut worst: f64 = 0.0;
        for i in 0..(seconds / h) as usize {
            let t = i as f64 * h;
            let target = Target {
                p: [0.0, 3.0 * t, 2.0],
                v: [0.0, 3.0, 0.0],
                a: [0.0; 3],
            };
            m.step(h, t, target);
            let tp = [0.0, 3.0 * (t + h), 2.0];
            worst = worst.max(vec3::norm(sub(m.p, tp)));
        }
        (m, worst)
    }

    #[test]
    fn trimmed_start_tracks_a_straight_line_in_still_air() {
        let (_, worst) = fly(&quiet(), 10.0);
        assert!(worst < 0.01, "error {worst}");
    }

    #[test]
    fn steady_crosswind_is_rejected_by_the_integrator() {
        let cfg = SimConfig {
            wind_m_s: 3.0,
            turbulence_m_s: Some(0.0),
            ..quiet()
        };
        let (m, worst) = fly(&cfg, 30.0);
        // Trimmed for the mean wind at the spawn: nothing to reject.
        assert!(worst < 0.02, "error {worst}");
        // The tilt holds the drag of 3 m/s of crosswind.
        assert!((m.a_ctrl[0] + 0.25 * 3.0).abs() < 0.05, "{:?}", m.a_ctrl);
    }

    #[test]
    fn a_gust_pushes_the_vehicle_off_and_it_comes_back() {
        let cfg = SimConfig {
            faults: crate::sim::Faults(vec![crate::sim::Fault::Gust {
                speed: 8.0,
                t: 2.0,
                duration: 2.0,
            }]),
            ..quiet()
        };
        let (m, worst) = fly(&cfg, 20.0);
        assert!(worst > 0.1, "an 8 m/s gust moves it by {worst} m");
        assert!(worst < 1.5, "error {worst}");
        let back = (m.p[0].powi(2) + (m.p[1] - 3.0 * 20.0).powi(2)).sqrt();
        assert!(back < 0.1, "still {back} m off");
    }

    #[test]
    fn tilt_limits_the_horizontal_acceleration() {
        let m = Multicopter::new(&quiet(), 0);
        let (a, limited) = m.thrust_limits([50.0, 0.0, 0.0]);
        assert!(limited[0]);
        assert!((a[0] - G * 35f64.to_radians().tan()).abs() < 1e-9, "{a:?}");
        let (a, _) = m.thrust_limits([0.0, 0.0, 100.0]);
        assert!((a[2] - G).abs() < 1e-9, "thrust to weight 2: {a:?}");
    }
}
