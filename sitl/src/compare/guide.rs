//! The baselines' virtual leader: a goal-attraction guide.
//!
//! The leader flies toward the goal at the scenario's cruise speed (the
//! start speed; if the start is at rest, the goal speed, or 3/4 of v_max
//! when both are zero), turning with at most half of a_max (the other half
//! is the followers' for keeping their slots), and once it has passed the
//! goal (crossed the plane through the goal normal to the goal velocity)
//! it takes the goal velocity. It knows nothing about obstacles: avoiding
//! them is the controllers' job, as in the vector-field and DMPC papers.
//! Every drone computes the same guide from the scenario, so it needs no
//! radio.

use ground::scenario::Scenario;

use onboard::vec3::{dot, norm, sub};

/// Integration step of the guide, s.
const GUIDE_STEP_S: f64 = 0.01;
/// Velocity gain of the guide's turn toward the goal, 1/s.
const GUIDE_GAIN: f64 = 1.0;
/// Fraction of a_max the leader may use.
const GUIDE_ACCEL_SHARE: f64 = 0.5;

/// The sampled guide.
#[derive(Debug, Clone)]
pub struct Guide {
    p: Vec<[f64; 3]>,
    v: Vec<[f64; 3]>,
    /// Heading of travel at the start, rad (kept while the leader is slow).
    heading0: f64,
}

/// The cruise speed the guide flies at, m/s.
pub fn cruise_speed(sc: &Scenario) -> f64 {
    let (s, g) = (
        norm(sc.leader.start_velocity),
        norm(sc.leader.goal_velocity),
    );
    let v = if s > 0.1 {
        s
    } else if g > 0.1 {
        g
    } else {
        0.75 * sc.limits.v_max
    };
    v.min(sc.limits.v_max)
}

impl Guide {
    /// The guide of `sc` over `duration_s`.
    pub fn new(sc: &Scenario, duration_s: f64) -> Guide {
        let (goal, goal_v) = (sc.leader.goal, sc.leader.goal_velocity);
        let v_c = cruise_speed(sc);
        let a_lim = GUIDE_ACCEL_SHARE * sc.limits.a_max;
        let mut p = sc.leader.start;
        let mut v = sc.leader.start_velocity;
        let n = (duration_s / GUIDE_STEP_S).ceil() as usize + 1;
        let (mut ps, mut vs) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let moving_goal = norm(goal_v) > 0.1;
        let mut passed = false;
        for _ in 0..n {
            ps.push(p);
            vs.push(v);
            let to_goal = sub(goal, p);
            let dist = norm(to_goal);
            passed |= if moving_goal {
                dot(sub(p, goal), goal_v) >= 0.0
            } else {
                dist < 0.05
            };
            let v_des = if passed {
                goal_v
            } else {
                // Slow down to stop at a goal at rest.
                let speed = if moving_goal {
                    v_c
                } else {
                    v_c.min((2.0 * a_lim * dist).sqrt())
                };
                to_goal.map(|c| c / dist.max(1e-9) * speed)
            };
            let mut a = sub(v_des, v).map(|c| c * GUIDE_GAIN);
            let an = norm(a);
            if an > a_lim {
                a = a.map(|c| c * a_lim / an);
            }
            for c in 0..3 {
                v[c] += a[c] * GUIDE_STEP_S;
                p[c] += v[c] * GUIDE_STEP_S;
            }
        }
        let d = sub(goal, sc.leader.start);
        let v0 = sc.leader.start_velocity;
        let heading0 = if v0[0].hypot(v0[1]) > 0.1 {
            v0[1].atan2(v0[0])
        } else {
            d[1].atan2(d[0])
        };
        Guide {
            p: ps,
            v: vs,
            heading0,
        }
    }

    /// The leader's position and velocity at `t` (linear between samples,
    /// extrapolated with the last velocity after the end).
    pub fn sample(&self, t: f64) -> ([f64; 3], [f64; 3]) {
        let x = (t.max(0.0) / GUIDE_STEP_S).min((self.p.len() - 1) as f64);
        let i = (x.floor() as usize).min(self.p.len() - 1);
        let j = (i + 1).min(self.p.len() - 1);
        let u = x - i as f64;
        let lerp = |a: [f64; 3], b: [f64; 3]| [0, 1, 2].map(|c| a[c] + u * (b[c] - a[c]));
        let (mut p, v) = (lerp(self.p[i], self.p[j]), lerp(self.v[i], self.v[j]));
        let beyond = t - (self.p.len() - 1) as f64 * GUIDE_STEP_S;
        if beyond > 0.0 {
            for c in 0..3 {
                p[c] += v[c] * beyond;
            }
        }
        (p, v)
    }

    /// The leader's heading at `t`, rad (that of its horizontal velocity;
    /// the start heading while it is slow).
    pub fn heading(&self, t: f64) -> f64 {
        let (_, v) = self.sample(t);
        if v[0].hypot(v[1]) > 0.1 {
            v[1].atan2(v[0])
        } else {
            self.heading0
        }
    }

    /// Where slot (h, l) is at `t`: the leader's position plus h to the left
    /// of travel and l behind, a rigid formation turned with the heading;
    /// and that point's velocity (central difference).
    pub fn slot(&self, t: f64, slot: [f64; 2]) -> ([f64; 3], [f64; 3]) {
        let at = |t: f64| {
            let (p, _) = self.sample(t);
            let th = self.heading(t);
            let (s, c) = th.sin_cos();
            [
                p[0] - slot[0] * s - slot[1] * c,
                p[1] + slot[0] * c - slot[1] * s,
                p[2],
            ]
        };
        let e = 0.02;
        let (a, b) = (at((t - e).max(0.0)), at(t + e));
        let span = t + e - (t - e).max(0.0);
        (at(t), [0, 1, 2].map(|c| (b[c] - a[c]) / span))
    }

    /// The leader's samples, every `dt` up to `until` (for flight.json).
    pub fn samples(&self, dt: f64, until: f64) -> (Vec<f64>, Vec<[f64; 3]>) {
        let n = (until / dt).floor() as usize + 1;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let p = t.iter().map(|&t| self.sample(t).0).collect();
        (t, p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corridor() -> Scenario {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/paper-corridor.toml");
        ground::scenario::Scenario::load(&path).unwrap()
    }

    #[test]
    fn the_guide_passes_the_goal_within_its_limits() {
        let sc = corridor();
        let g = Guide::new(&sc, 20.0);
        let goal = sc.leader.goal;
        let closest = (0..2000)
            .map(|i| norm(sub(g.sample(i as f64 * 0.01).0, goal)))
            .fold(f64::INFINITY, f64::min);
        assert!(closest < 0.3, "closest approach to the goal {closest}");
        let a_lim = GUIDE_ACCEL_SHARE * sc.limits.a_max;
        for w in g.v.windows(2) {
            let a = norm(sub(w[1], w[0])) / GUIDE_STEP_S;
            assert!(a <= a_lim * (1.0 + 1e-9), "{a}");
            assert!(norm(w[1]) <= sc.limits.v_max);
        }
    }

    #[test]
    fn slots_are_rigid_about_the_leader() {
        let sc = corridor();
        let g = Guide::new(&sc, 20.0);
        for t in [0.0, 3.0, 9.5] {
            let (a, _) = g.slot(t, [-2.0, 2.0]);
            let (b, _) = g.slot(t, [2.0, 0.0]);
            let d = norm(sub(a, b));
            assert!((d - 20f64.sqrt()).abs() < 1e-9, "{d}");
        }
    }
}
