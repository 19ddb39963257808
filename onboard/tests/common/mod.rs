//! Shared test helpers: a deterministic network simulator and plans built
//! from the synthetic corridor scenario.
#![allow(dead_code)]

use std::collections::BinaryHeap;

use onboard::qp::synthetic::Scenario;
use protocol::{DronePlan, QpParams};

/// xorshift64*.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topology {
    Complete,
    Ring,
    Line,
}

impl Topology {
    pub fn linked(self, n: usize, a: usize, b: usize) -> bool {
        if a == b {
            return false;
        }
        match self {
            Topology::Complete => true,
            Topology::Ring => (a + 1) % n == b || (b + 1) % n == a,
            Topology::Line => a + 1 == b || b + 1 == a,
        }
    }
}

/// Link behaviour.
#[derive(Debug, Clone, Copy)]
pub struct LinkModel {
    pub loss: f64,
    pub duplicate: f64,
    /// Base delay, µs.
    pub delay_us: u64,
    /// Uniform extra delay, µs (reorders messages).
    pub jitter_us: u64,
}

impl LinkModel {
    pub const PERFECT: LinkModel = LinkModel {
        loss: 0.0,
        duplicate: 0.0,
        delay_us: 1_000,
        jitter_us: 0,
    };
    pub fn lossy(loss: f64) -> LinkModel {
        LinkModel {
            loss,
            duplicate: 0.05,
            delay_us: 10_000,
            jitter_us: 30_000,
        }
    }
}

struct InFlight<T> {
    at: u64,
    seq: u64,
    to: usize,
    from: usize,
    item: T,
}

impl<T> PartialEq for InFlight<T> {
    fn eq(&self, o: &Self) -> bool {
        (self.at, self.seq) == (o.at, o.seq)
    }
}
impl<T> Eq for InFlight<T> {}
impl<T> PartialOrd for InFlight<T> {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl<T> Ord for InFlight<T> {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        // Min-heap on (time, sequence).
        (o.at, o.seq).cmp(&(self.at, self.seq))
    }
}

/// Seeded, deterministic broadcast network between `n` nodes.
pub struct SimNet<T> {
    pub n: usize,
    pub topology: Topology,
    pub model: LinkModel,
    rng: Rng,
    queue: BinaryHeap<InFlight<T>>,
    seq: u64,
    /// Nodes whose every link is down from this time (µs) on.
    pub cut: Vec<Option<u64>>,
    pub sent: u64,
    pub delivered: u64,
}

impl<T: Clone> SimNet<T> {
    pub fn new(n: usize, topology: Topology, model: LinkModel, seed: u64) -> Self {
        SimNet {
            n,
            topology,
            model,
            rng: Rng::new(seed),
            queue: BinaryHeap::new(),
            seq: 0,
            cut: vec![None; n],
            sent: 0,
            delivered: 0,
        }
    }

    fn is_cut(&self, k: usize, now: u64) -> bool {
        self.cut[k].is_some_and(|t| now >= t)
    }

    /// Broadcast from `from` to its neighbours at time `now` (µs).
    pub fn broadcast(&mut self, now: u64, from: usize, item: &T) {
        self.sent += 1;
        for to in 0..self.n {
            if !self.topology.linked(self.n, from, to) {
                continue;
            }
            self.unicast(now, from, to, item);
        }
    }

    /// One link's worth of delivery.
    pub fn unicast(&mut self, now: u64, from: usize, to: usize, item: &T) {
        if self.is_cut(from, now) || self.is_cut(to, now) {
            return;
        }
        let copies = if self.rng.unit() < self.model.duplicate {
            2
        } else {
            1
        };
        for _ in 0..copies {
            if self.rng.unit() < self.model.loss {
                continue;
            }
            let jitter = if self.model.jitter_us > 0 {
                self.rng.next_u64() % self.model.jitter_us
            } else {
                0
            };
            self.seq += 1;
            self.queue.push(InFlight {
                at: now + self.model.delay_us + jitter,
                seq: self.seq,
                to,
                from,
                item: item.clone(),
            });
        }
    }

    /// Time of the next delivery.
    pub fn next_at(&self) -> Option<u64> {
        self.queue.peek().map(|f| f.at)
    }

    /// Pops every delivery due at or before `now`: (to, from, item).
    pub fn due(&mut self, now: u64) -> Vec<(usize, usize, T)> {
        let mut out = Vec::new();
        while self.queue.peek().is_some_and(|f| f.at <= now) {
            let f = self.queue.pop().unwrap();
            if self.is_cut(f.to, f.at) {
                continue;
            }
            self.delivered += 1;
            out.push((f.to, f.from, f.item));
        }
        out
    }
}

/// Drone `k`'s protocol plan for the synthetic scenario `sc`.
pub fn plan_for(sc: &Scenario, k: usize, plan_id: u32) -> DronePlan {
    let n = sc.leader_p.len();
    let m = sc.n_drones();
    let mut p = DronePlan::zeroed();
    p.plan_id = plan_id;
    p.drone_index = k as u8;
    p.n_drones = m as u8;
    p.n_waypoints = n as u16;
    p.dt = sc.dt as f32;
    p.params = QpParams {
        v_max: sc.v_max as f32,
        a_max: sc.a_max as f32,
        track_weight: sc.weights.track as f32,
        smooth_weight: sc.weights.smooth as f32,
        speed_slack_weight: sc.weights.speed_slack as f32,
        accel_slack_weight: sc.weights.accel_slack as f32,
        min_separation: sc.min_separation as f32,
        radius: 0.16,
        v_ref: sc.v_ref as f32,
        stretch_factor: 1.0001,
        max_rounds: 50,
    };
    p.start = sc.starts[k].map(|x| x as f32);
    for i in 0..n {
        p.leader_p[i] = sc.leader_p[i].map(|x| x as f32);
        p.leader_v[i] = sc.leader_v[i].map(|x| x as f32);
        p.corridor[i] = sc.corridor[i] as f32;
    }
    for d in 0..m {
        p.segments[d] = sc.segments[d].map(|x| x as f32);
    }
    p.validate().expect("synthetic plan is valid");
    p
}
