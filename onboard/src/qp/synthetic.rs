//! Synthetic plans for tests and benchmarks (feature `std`): a stand-in for
//! the ground pipeline's output on the paper's corridor scenario, and seeded
//! random variations of it.
//!
//! The leader flies north at 3.5 m/s with a gentle eastward S-bend and a
//! climb from 2 m to 5 m over the first 12 s; the lateral limit d_i,safe is
//! 3 m in the open and narrows to 1 m (a 4 m wide corridor, drone radius
//! and wall inflation already taken off) between y ≈ 15 m and y ≈ 37 m.
//! Formation slots (h, l): (−2, 2), (−2, 0), (2, 0), (2, 2), narrowing to
//! h = ±1 at the tight spot.

use super::builder::DronePlanView;
use super::problem::Weights;

/// One formation's plan data (every drone's view can be taken from it).
#[derive(Debug, Clone)]
pub struct Scenario {
    /// t_s (s).
    pub dt: f64,
    /// v_max (m/s).
    pub v_max: f64,
    /// a_max (m/s²).
    pub a_max: f64,
    /// Objective weights.
    pub weights: Weights,
    /// c_d (m).
    pub min_separation: f64,
    /// v_ref (m/s).
    pub v_ref: f64,
    /// Leader positions (N).
    pub leader_p: Vec<[f64; 3]>,
    /// Leader velocities (N).
    pub leader_v: Vec<[f64; 3]>,
    /// d_i,safe (N).
    pub corridor: Vec<f64>,
    /// E_k per drone: [S_h, S_l, G_min,h, G_min,l].
    pub segments: Vec<[f64; 4]>,
    /// Start of each drone (m).
    pub starts: Vec<[f64; 3]>,
}

/// Small deterministic generator (xorshift64*), no dependency.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a non-zero seed.
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (r >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// Parameters of the synthetic leader and corridor.
#[derive(Debug, Clone, Copy)]
pub struct Shape {
    /// N.
    pub n: usize,
    /// Forward speed (m/s).
    pub speed: f64,
    /// Eastward S-bend amplitude (m).
    pub bend: f64,
    /// Climb (m) over the bend.
    pub climb: f64,
    /// Duration of the bend (s).
    pub bend_time: f64,
    /// d_i,safe in the open and at the tight spot (m).
    pub open: f64,
    /// Narrowest d_i,safe (m).
    pub narrow: f64,
    /// Tight section [start, end] along y (m), with 5 m ramps either side.
    pub tight: [f64; 2],
}

impl Shape {
    /// The paper-like corridor.
    pub const REFERENCE: Self = Self {
        n: 60,
        speed: 3.5,
        bend: 1.5,
        climb: 3.0,
        bend_time: 12.0,
        open: 3.0,
        narrow: 1.0,
        tight: [15.0, 37.0],
    };
}

impl Scenario {
    /// The reference scenario: 4 drones, N = 60, t_s = 0.4 s.
    pub fn reference() -> Self {
        Self::with_shape(
            Shape::REFERENCE,
            &[[-2.0, 2.0], [-2.0, 0.0], [2.0, 0.0], [2.0, 2.0]],
            1.0,
        )
    }

    /// A formation `slots` (h, l) on the corridor `shape`, each slot
    /// narrowing to h = ±`narrow_h`·sign(h) at the tight spot.
    pub fn with_shape(shape: Shape, slots: &[[f64; 2]], narrow_h: f64) -> Self {
        let dt = 0.4;
        let pi = core::f64::consts::PI;
        let mut leader_p = Vec::new();
        let mut leader_v = Vec::new();
        let mut corridor = Vec::new();
        for i in 0..shape.n {
            let t = i as f64 * dt;
            let (x, vx, z, vz) = if t < shape.bend_time {
                let ph = pi * t / shape.bend_time;
                let k = pi / shape.bend_time;
                (
                    0.5 * shape.bend * (1.0 - libm::cos(ph)),
                    0.5 * shape.bend * k * libm::sin(ph),
                    2.0 + 0.5 * shape.climb * (1.0 - libm::cos(ph)),
                    0.5 * shape.climb * k * libm::sin(ph),
                )
            } else {
                (shape.bend, 0.0, 2.0 + shape.climb, 0.0)
            };
            let y = shape.speed * t;
            leader_p.push([x, y, z]);
            leader_v.push([vx, shape.speed, vz]);
            let ramp = 5.0;
            let d = if y < shape.tight[0] - ramp || y > shape.tight[1] + ramp {
                shape.open
            } else if y < shape.tight[0] {
                shape.narrow + (shape.open - shape.narrow) * (shape.tight[0] - y) / ramp
            } else if y > shape.tight[1] {
                shape.narrow + (shape.open - shape.narrow) * (y - shape.tight[1]) / ramp
            } else {
                shape.narrow
            };
            corridor.push(d);
        }
        let segments: Vec<[f64; 4]> = slots
            .iter()
            .map(|s| {
                let h_min = if s[0].abs() > narrow_h {
                    narrow_h * s[0].signum()
                } else {
                    s[0]
                };
                [s[0], s[1], h_min, s[1]]
            })
            .collect();
        let mut sc = Self {
            dt,
            v_max: 4.0,
            a_max: 0.4,
            weights: Weights::default(),
            min_separation: 1.0,
            v_ref: shape.speed,
            leader_p,
            leader_v,
            corridor,
            segments,
            starts: Vec::new(),
        };
        sc.starts = (0..slots.len()).map(|k| sc.slot_start(k)).collect();
        sc
    }

    /// Ψ(S_k, 0): where drone k starts when it is on its slot.
    pub fn slot_start(&self, k: usize) -> [f64; 3] {
        let leader = crate::frenet::Leader::new(&self.leader_p, &self.leader_v, self.dt)
            .expect("synthetic leader is valid");
        let map = crate::frenet::FrenetMap::new(leader, self.v_ref).expect("v_ref > 0");
        let s = self.segments[k];
        map.psi(s[0], s[1], 0.0)
    }

    /// A seeded random variation: bend, climb, corridor, formation size and
    /// shape, weights, c_d, N and start offsets all perturbed.
    pub fn random(seed: u64) -> Self {
        let mut r = Rng::new(seed);
        let n_drones = 2 + (r.unit() * 5.0) as usize; // 2..=6
        let shape = Shape {
            n: 20 + (r.unit() * 45.0) as usize, // 20..=64
            speed: r.range(2.5, 4.0),
            bend: r.range(-3.0, 3.0),
            climb: r.range(-1.0, 3.0),
            bend_time: r.range(6.0, 14.0),
            open: r.range(2.5, 4.0),
            narrow: r.range(0.8, 1.5),
            tight: {
                let a = r.range(8.0, 25.0);
                [a, a + r.range(5.0, 20.0)]
            },
        };
        let mut slots = Vec::new();
        for k in 0..n_drones {
            let side = if k % 2 == 0 { -1.0 } else { 1.0 };
            let h = side * r.range(1.6, 3.0);
            let l = (k / 2) as f64 * r.range(1.5, 2.5);
            slots.push([h, l]);
        }
        let mut sc = Self::with_shape(shape, &slots, shape.narrow * r.range(0.6, 1.0));
        sc.weights = Weights {
            track: r.range(1.0, 20.0),
            smooth: r.range(0.1, 5.0),
            speed_slack: r.range(0.5, 5.0),
            accel_slack: r.range(10.0, 200.0),
        };
        sc.min_separation = r.range(0.5, 1.5);
        sc.a_max = r.range(0.3, 2.0);
        sc.v_max = r.range(3.0, 5.0);
        for s in &mut sc.starts {
            s[0] += r.range(-0.3, 0.3);
            s[1] += r.range(-0.3, 0.3);
        }
        sc
    }

    /// Number of drones.
    pub fn n_drones(&self) -> usize {
        self.segments.len()
    }

    /// Drone `k`'s plan view.
    pub fn view(&self, k: usize) -> DronePlanView<'_> {
        DronePlanView {
            drone_index: k,
            dt: self.dt,
            v_max: self.v_max,
            a_max: self.a_max,
            weights: self.weights,
            min_separation: self.min_separation,
            v_ref: self.v_ref,
            start: self.starts[k],
            leader_p: &self.leader_p,
            leader_v: &self.leader_v,
            corridor: &self.corridor,
            segments: &self.segments,
        }
    }
}
