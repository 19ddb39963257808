//! The vector-field baseline: an artificial-potential formation controller
//! per drone, after Bui et al., "Reconfigurable V-shape formation in a
//! narrow corridor" (SII 2024):
//!
//! v_d = v_s − k_f (p − p_s) + Σ_obstacles within r_s k_o·½(1/d² − 1/r_s²)·n̂
//!       + Σ_neighbours within r_n k_n·½(1/d² − 1/r_n²)·n̂,
//!
//! with p_s, v_s the drone's slot on the virtual leader ([`super::guide`])
//! and its velocity (the leader's feed-forward), d the distance from the
//! drone's centre to an inflated obstacle (n̂ pointing away from it) or to a
//! neighbour's centre. v_d is clipped to v_max and tracked by a velocity
//! loop a = k_v (v_d − v_r), clipped to a_max, integrated into the
//! reference (p_r, v_r) sent as the setpoint. Neighbours' positions come
//! over the radio (each drone broadcasts its state every step), so they
//! are late or missing as the network makes them; they are extrapolated
//! with their velocity to the present.

use std::sync::Arc;

use ground::geometry::Rect;

use super::guide::Guide;
use super::online::{decode_f64s, encode_f64s, Command, Controller, State};
use onboard::vec3::{norm, sub};

/// Smallest distance the repulsion is evaluated at, m (the potential is
/// singular at contact; the saturation bounds the result anyway).
const D_MIN: f64 = 0.05;

/// The gains (tuned once on `scenarios/tuning-chicane.toml`; see
/// docs/method.md, "Baselines of `sitl compare`").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VfGains {
    /// Formation gain k_f, 1/s.
    pub k_f: f64,
    /// Obstacle gain k_o, m³/s.
    pub k_o: f64,
    /// Obstacle influence radius r_s, m.
    pub r_s: f64,
    /// Inter-drone gain k_n, m³/s.
    pub k_n: f64,
    /// Inter-drone influence radius r_n, m.
    pub r_n: f64,
    /// Velocity-loop gain k_v, 1/s.
    pub k_v: f64,
}

impl Default for VfGains {
    fn default() -> Self {
        // Chosen by `cargo run --release -p sitl --example tune_baselines`.
        VfGains {
            k_f: 1.2,
            k_o: 10.0,
            r_s: 1.5,
            k_n: 0.3,
            r_n: 1.5,
            k_v: 2.0,
        }
    }
}

/// Distance from `p` to `r` and the unit direction pointing away from it
/// (inside: 0 and the outward normal of the nearest side).
pub fn away_from(r: &Rect, p: [f64; 2]) -> (f64, [f64; 2]) {
    let c = [p[0].clamp(r.x_min, r.x_max), p[1].clamp(r.y_min, r.y_max)];
    let d = (p[0] - c[0]).hypot(p[1] - c[1]);
    if d > 0.0 {
        return (d, [(p[0] - c[0]) / d, (p[1] - c[1]) / d]);
    }
    let sides = [
        (p[0] - r.x_min, [-1.0, 0.0]),
        (r.x_max - p[0], [1.0, 0.0]),
        (p[1] - r.y_min, [0.0, -1.0]),
        (r.y_max - p[1], [0.0, 1.0]),
    ];
    let best = sides
        .iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or([1.0, 0.0], |s| s.1);
    (0.0, best)
}

/// A neighbour's last broadcast state.
#[derive(Debug, Clone, Copy)]
struct Heard {
    t: f64,
    p: [f64; 3],
    v: [f64; 3],
}

/// One drone's vector-field controller.
pub struct VectorField {
    k: usize,
    slot: [f64; 2],
    guide: Arc<Guide>,
    gains: VfGains,
    obstacles: Arc<Vec<Rect>>,
    v_max: f64,
    a_max: f64,
    neighbours: Vec<Option<Heard>>,
    reference: ([f64; 3], [f64; 3]),
    last_t: Option<f64>,
}

impl VectorField {
    /// Drone `k` of `drones`, in `slot`, starting at `start` with `v0`.
    #[allow(clippy::too_many_arguments)] // the controller's whole world
    pub fn new(
        k: usize,
        drones: usize,
        slot: [f64; 2],
        guide: Arc<Guide>,
        gains: VfGains,
        obstacles: Arc<Vec<Rect>>,
        limits: (f64, f64),
        start: ([f64; 3], [f64; 3]),
    ) -> VectorField {
        VectorField {
            k,
            slot,
            guide,
            gains,
            obstacles,
            v_max: limits.0,
            a_max: limits.1,
            neighbours: vec![None; drones],
            reference: start,
            last_t: None,
        }
    }

    /// The desired velocity at `t` for a drone at `p`, before saturation.
    pub fn field(&self, t: f64, p: [f64; 3]) -> [f64; 3] {
        let g = &self.gains;
        let (p_s, v_s) = self.guide.slot(t, self.slot);
        let mut v = [0, 1, 2].map(|c| v_s[c] - g.k_f * (p[c] - p_s[c]));
        for r in self.obstacles.iter() {
            let (d, n) = away_from(r, [p[0], p[1]]);
            if d < g.r_s {
                let d = d.max(D_MIN);
                let m = g.k_o * 0.5 * (1.0 / (d * d) - 1.0 / (g.r_s * g.r_s));
                v[0] += m * n[0];
                v[1] += m * n[1];
            }
        }
        for h in self.neighbours.iter().flatten() {
            let age = (t - h.t).max(0.0);
            let q = [0, 1, 2].map(|c| h.p[c] + h.v[c] * age);
            let r = sub(p, q);
            let d = norm(r);
            if d < g.r_n && d > 0.0 {
                let m = g.k_n * 0.5 * (1.0 / d.max(D_MIN).powi(2) - 1.0 / (g.r_n * g.r_n));
                for c in 0..3 {
                    v[c] += m * r[c] / d;
                }
            }
        }
        v
    }

    fn hear(&mut self, inbox: &[Vec<u8>]) {
        for bytes in inbox {
            let Some(m) = decode_f64s(bytes) else {
                continue;
            };
            if m.len() != 8 {
                continue;
            }
            let j = m[0] as usize;
            if j >= self.neighbours.len() || j == self.k {
                continue;
            }
            if self.neighbours[j].is_none_or(|h| h.t < m[1]) {
                self.neighbours[j] = Some(Heard {
                    t: m[1],
                    p: [m[2], m[3], m[4]],
                    v: [m[5], m[6], m[7]],
                });
            }
        }
    }
}

fn clip(v: [f64; 3], max: f64) -> [f64; 3] {
    let n = norm(v);
    if n > max {
        v.map(|c| c * max / n)
    } else {
        v
    }
}

impl Controller for VectorField {
    fn step(&mut self, t: f64, own: State, inbox: &[Vec<u8>]) -> Command {
        self.hear(inbox);
        let v_d = clip(self.field(t, own.p), self.v_max);
        let h = self.last_t.map_or(0.0, |l| t - l);
        self.last_t = Some(t);
        let (mut p_r, mut v_r) = self.reference;
        let a = clip(
            [0, 1, 2].map(|c| self.gains.k_v * (v_d[c] - v_r[c])),
            self.a_max,
        );
        for c in 0..3 {
            p_r[c] += v_r[c] * h + 0.5 * a[c] * h * h;
            v_r[c] += a[c] * h;
        }
        let v_r = clip(v_r, self.v_max);
        self.reference = (p_r, v_r);
        let broadcast = encode_f64s(&[
            self.k as f64,
            t,
            own.p[0],
            own.p[1],
            own.p[2],
            own.v[0],
            own.v[1],
            own.v[2],
        ]);
        Command {
            p: p_r,
            v: v_r,
            a,
            broadcast: Some(broadcast),
            computed: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within r_s the field pushes away from an obstacle, beyond it not at
    /// all; the command's acceleration never exceeds a_max.
    #[test]
    fn the_field_repels_within_r_s_and_the_loop_keeps_a_max() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/paper-corridor.toml");
        let sc = ground::scenario::Scenario::load(&path).unwrap();
        let guide = Arc::new(Guide::new(&sc, 30.0));
        let slot = sc.drones.slots[0];
        let (p_s, v_s) = guide.slot(0.0, slot);
        // A wall 1 m to the east of the slot, and one 3 m to the west.
        let near = Rect::new([p_s[0] + 1.0 + 1.0, p_s[1]], [1.0, 5.0]);
        let far = Rect::new([p_s[0] - 3.0 - 1.0, p_s[1]], [1.0, 5.0]);
        let gains = VfGains::default();
        let mk = |obstacles: Vec<Rect>| {
            VectorField::new(
                0,
                1,
                slot,
                guide.clone(),
                gains,
                Arc::new(obstacles),
                (sc.limits.v_max, sc.limits.a_max),
                (p_s, v_s),
            )
        };
        let free = mk(Vec::new()).field(0.0, p_s);
        let pushed = mk(vec![near, far]).field(0.0, p_s);
        let expect = gains.k_o * 0.5 * (1.0 - 1.0 / (gains.r_s * gains.r_s));
        assert!(
            (free[0] - pushed[0] - expect).abs() < 1e-9,
            "{free:?} {pushed:?}"
        );
        let mut vf = mk(vec![near]);
        let own = State { p: p_s, v: v_s };
        let mut v_prev = v_s;
        for i in 0..40 {
            let c = vf.step(i as f64 * 0.05, own, &[]);
            assert!(norm(c.a) <= sc.limits.a_max + 1e-12);
            let dv = norm([c.v[0] - v_prev[0], c.v[1] - v_prev[1], c.v[2] - v_prev[2]]);
            assert!(dv <= sc.limits.a_max * 0.05 + 1e-9, "{dv}");
            v_prev = c.v;
        }
    }

    #[test]
    fn away_from_points_out_of_the_rectangle() {
        let r = Rect::new([0.0, 0.0], [1.0, 1.0]);
        let (d, n) = away_from(&r, [2.0, 0.0]);
        assert_eq!((d, n), (1.0, [1.0, 0.0]));
        let (d, n) = away_from(&r, [0.2, 0.9]);
        assert_eq!((d, n), (0.0, [0.0, 1.0]));
    }
}
