//! The simulated network: seeded, deterministic, per-link loss, delay and
//! jitter, duplication and reordering over a chosen topology.
//!
//! Node 0 is the ground station, node k + 1 is drone k. The ground has a
//! direct link to every drone (the uplink radio); drones talk to each other
//! only along the edges of the [`Topology`]. Every directed link has its own
//! random generator, seeded from the run's seed and the two node numbers, so
//! what happens on one link never depends on the traffic of another and a
//! run is repeatable bit for bit. Thread mode and the `--processes` relay
//! ([`crate::relay`]) both carry their datagrams through [`Network`].

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::fmt;

use ground::rng::SplitMix64;

/// Which drones can hear each other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Topology {
    /// Every drone hears every other.
    Complete,
    /// Drone k hears k − 1 and k + 1 (mod K).
    Ring,
    /// Drone k hears k − 1 and k + 1 (no wrap-around).
    Line,
    /// Only the listed undirected edges (drone indices from 0).
    Edges(Vec<(usize, usize)>),
}

impl Topology {
    /// Parses `complete`, `ring`, `line` or `edges:0-1,1-2,...`.
    pub fn parse(s: &str) -> Result<Topology, String> {
        match s {
            "complete" => Ok(Topology::Complete),
            "ring" => Ok(Topology::Ring),
            "line" => Ok(Topology::Line),
            _ => {
                let list = s.strip_prefix("edges:").ok_or_else(|| {
                    format!("topology `{s}`: expected complete, ring, line or edges:A-B,C-D,...")
                })?;
                let mut edges = Vec::new();
                for e in list.split(',').filter(|e| !e.trim().is_empty()) {
                    let (a, b) = e
                        .split_once('-')
                        .ok_or_else(|| format!("topology edge `{e}`: expected A-B"))?;
                    let a = a
                        .trim()
                        .parse()
                        .map_err(|_| format!("topology edge `{e}`: bad drone index"))?;
                    let b = b
                        .trim()
                        .parse()
                        .map_err(|_| format!("topology edge `{e}`: bad drone index"))?;
                    edges.push((a, b));
                }
                Ok(Topology::Edges(edges))
            }
        }
    }

    /// Whether drones `a` and `b` (of `k` drones) hear each other.
    pub fn connected(&self, a: usize, b: usize, k: usize) -> bool {
        if a == b || a >= k || b >= k {
            return false;
        }
        match self {
            Topology::Complete => true,
            Topology::Ring => (a + 1) % k == b || (b + 1) % k == a,
            Topology::Line => a + 1 == b || b + 1 == a,
            Topology::Edges(e) => e.iter().any(|&(x, y)| (x, y) == (a, b) || (y, x) == (a, b)),
        }
    }

    /// Longest shortest path between two drones (`None` if disconnected).
    pub fn diameter(&self, k: usize) -> Option<usize> {
        let mut worst = 0;
        for s in 0..k {
            let mut dist = vec![usize::MAX; k];
            dist[s] = 0;
            let mut queue = std::collections::VecDeque::from([s]);
            while let Some(u) = queue.pop_front() {
                for v in 0..k {
                    if dist[v] == usize::MAX && self.connected(u, v, k) {
                        dist[v] = dist[u] + 1;
                        queue.push_back(v);
                    }
                }
            }
            worst = worst.max(*dist.iter().max()?);
            if worst == usize::MAX {
                return None;
            }
        }
        Some(worst)
    }
}

impl fmt::Display for Topology {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Topology::Complete => f.write_str("complete"),
            Topology::Ring => f.write_str("ring"),
            Topology::Line => f.write_str("line"),
            Topology::Edges(e) => {
                f.write_str("edges:")?;
                for (i, (a, b)) in e.iter().enumerate() {
                    if i > 0 {
                        f.write_str(",")?;
                    }
                    write!(f, "{a}-{b}")?;
                }
                Ok(())
            }
        }
    }
}

/// Behaviour of every link (each direction draws its own randomness).
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkConfig {
    /// Seed of every link's generator.
    pub seed: u64,
    /// Probability that a datagram is lost, [0, 1).
    pub loss: f64,
    /// Mean one-way delay, ms.
    pub delay_ms: f64,
    /// Uniform jitter ± this, ms.
    pub jitter_ms: f64,
    /// Probability that a datagram arrives twice.
    pub duplicate: f64,
    /// Probability that a datagram is held back (arrives after later ones).
    pub reorder: f64,
    /// Drone-to-drone topology.
    pub topology: Topology,
    /// Drones whose every link (to the ground and to peers) is dead.
    pub cut_off: Vec<usize>,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig {
            seed: 1,
            loss: 0.0,
            delay_ms: 5.0,
            jitter_ms: 0.0,
            duplicate: 0.0,
            reorder: 0.0,
            topology: Topology::Complete,
            cut_off: Vec::new(),
        }
    }
}

impl NetworkConfig {
    /// Checks the ranges; the message names the option.
    pub fn validate(&self, drones: usize) -> Result<(), String> {
        let prob = |name: &str, p: f64, hi_open: bool| {
            if !(0.0..=1.0).contains(&p) || (hi_open && p >= 1.0) {
                Err(format!(
                    "network.{name} = {p}: must be in [0, 1{}",
                    if hi_open { ")" } else { "]" }
                ))
            } else {
                Ok(())
            }
        };
        prob("loss", self.loss, true)?;
        prob("duplicate", self.duplicate, false)?;
        prob("reorder", self.reorder, false)?;
        for (name, v) in [("delay_ms", self.delay_ms), ("jitter_ms", self.jitter_ms)] {
            if !(0.0..=10_000.0).contains(&v) {
                return Err(format!("network.{name} = {v}: must be in [0, 10000]"));
            }
        }
        if let Topology::Edges(e) = &self.topology {
            if let Some(&(a, b)) = e
                .iter()
                .find(|&&(a, b)| a >= drones || b >= drones || a == b)
            {
                return Err(format!("network.topology edge {a}-{b}: drone indices must differ and be below {drones}"));
            }
        }
        if let Some(&k) = self.cut_off.iter().find(|&&k| k >= drones) {
            return Err(format!("network.cut_off = {k}: only {drones} drones"));
        }
        Ok(())
    }

    /// The defaults with the scenario's `[network]` table (if any) over them.
    pub fn from_table(table: Option<&toml::Table>) -> Result<NetworkConfig, String> {
        match table {
            Some(t) => NetworkConfig::default().apply_table(t),
            None => Ok(NetworkConfig::default()),
        }
    }

    /// Reads the optional `[network]` table of a scenario file. Returns the
    /// table's settings applied over `self`.
    pub fn apply_table(mut self, table: &toml::Table) -> Result<NetworkConfig, String> {
        for (key, value) in table {
            let num = || -> Result<f64, String> {
                value
                    .as_float()
                    .or_else(|| value.as_integer().map(|i| i as f64))
                    .ok_or_else(|| format!("network.{key} = {value}: expected a number"))
            };
            match key.as_str() {
                "seed" => {
                    self.seed = value
                        .as_integer()
                        .filter(|&i| i >= 0)
                        .ok_or_else(|| format!("network.seed = {value}: expected a non-negative integer"))?
                        as u64
                }
                "loss" => self.loss = num()?,
                "delay_ms" => self.delay_ms = num()?,
                "jitter_ms" => self.jitter_ms = num()?,
                "duplicate" => self.duplicate = num()?,
                "reorder" => self.reorder = num()?,
                "topology" => {
                    let s = value
                        .as_str()
                        .ok_or_else(|| format!("network.topology = {value}: expected a string"))?;
                    self.topology = Topology::parse(s)?;
                }
                "edges" => {
                    let arr = value
                        .as_array()
                        .ok_or_else(|| format!("network.edges = {value}: expected [[a, b], ...]"))?;
                    let mut edges = Vec::new();
                    for e in arr {
                        let pair = e.as_array().filter(|p| p.len() == 2).and_then(|p| {
                            Some((p[0].as_integer()? as usize, p[1].as_integer()? as usize))
                        });
                        edges.push(pair.ok_or_else(|| format!("network.edges entry {e}: expected [a, b]"))?);
                    }
                    self.topology = Topology::Edges(edges);
                }
                "cut_off" => {
                    let arr = value
                        .as_array()
                        .ok_or_else(|| format!("network.cut_off = {value}: expected a list of drone indices"))?;
                    self.cut_off = arr
                        .iter()
                        .map(|v| v.as_integer().map(|i| i as usize))
                        .collect::<Option<Vec<_>>>()
                        .ok_or_else(|| format!("network.cut_off = {value}: expected integers"))?;
                }
                other => return Err(format!("network.{other}: unknown field (known: seed, loss, delay_ms, jitter_ms, duplicate, reorder, topology, edges, cut_off)")),
            }
        }
        Ok(self)
    }
}

/// Node number of the ground station.
pub const GROUND: usize = 0;

/// Node number of drone `k`.
pub const fn drone_node(k: usize) -> usize {
    k + 1
}

/// A datagram in flight or delivered.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Datagram {
    /// Sending node.
    pub from: usize,
    /// Receiving node.
    pub to: usize,
    /// The bytes (one or more protocol frames).
    pub bytes: Vec<u8>,
}

/// Counters of one run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NetStats {
    /// Datagrams handed to the network (one per receiving link).
    pub sent: u64,
    /// Bytes handed to the network.
    pub sent_bytes: u64,
    /// Datagrams dropped by loss or a dead link.
    pub lost: u64,
    /// Extra copies made.
    pub duplicated: u64,
    /// Datagrams held back past later ones.
    pub reordered: u64,
    /// Datagrams delivered.
    pub delivered: u64,
}

struct Link {
    rng: SplitMix64,
    /// Latest delivery time scheduled in order (µs): FIFO unless reordered.
    last_us: u64,
}

/// The network: links, the datagrams in flight, counters.
pub struct Network {
    config: NetworkConfig,
    drones: usize,
    links: Vec<Link>,
    /// (deliver at µs, sequence) → datagram; the sequence keeps equal times in send order.
    queue: BinaryHeap<Reverse<(u64, u64, usize)>>,
    slots: Vec<Option<Datagram>>,
    /// Indices of the empty entries of `slots` (a free list: finding one
    /// by scanning made a 64-drone negotiation, ~300 000 datagrams in
    /// flight, quadratic).
    free: Vec<usize>,
    seq: u64,
    /// Counters.
    pub stats: NetStats,
}

impl Network {
    /// A network for `drones` drones and the ground.
    pub fn new(config: NetworkConfig, drones: usize) -> Network {
        let nodes = drones + 1;
        let links = (0..nodes * nodes)
            .map(|i| Link {
                rng: SplitMix64::new(
                    config.seed.wrapping_mul(0x1000_0000_01B3)
                        ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                ),
                last_us: 0,
            })
            .collect();
        Network {
            config,
            drones,
            links,
            queue: BinaryHeap::new(),
            slots: Vec::new(),
            free: Vec::new(),
            seq: 0,
            stats: NetStats::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &NetworkConfig {
        &self.config
    }

    /// Whether a link from `from` to `to` exists at all.
    pub fn has_link(&self, from: usize, to: usize) -> bool {
        let cut = |n: usize| n != GROUND && self.config.cut_off.contains(&(n - 1));
        if from == to || from > self.drones || to > self.drones || cut(from) || cut(to) {
            return false;
        }
        if from == GROUND || to == GROUND {
            return true;
        }
        self.config
            .topology
            .connected(from - 1, to - 1, self.drones)
    }

    /// Drone neighbours of node `from` (the ground excluded).
    pub fn drone_neighbours(&self, from: usize) -> Vec<usize> {
        (1..=self.drones)
            .filter(|&n| self.has_link(from, n))
            .collect()
    }

    /// Sends `bytes` from `from` to `to` at time `now_us`.
    pub fn send(&mut self, now_us: u64, from: usize, to: usize, bytes: &[u8]) {
        self.stats.sent += 1;
        self.stats.sent_bytes += bytes.len() as u64;
        if !self.has_link(from, to) {
            self.stats.lost += 1;
            return;
        }
        let nodes = self.drones + 1;
        let c = &self.config;
        let link = &mut self.links[from * nodes + to];
        // Every datagram draws the same number of values, whatever happens
        // to it, so one decision never shifts the randomness of the next.
        let (u_loss, u_jit, u_dup, u_reo, u_dup_jit) = (
            link.rng.unit(),
            link.rng.unit(),
            link.rng.unit(),
            link.rng.unit(),
            link.rng.unit(),
        );
        if u_loss < c.loss {
            self.stats.lost += 1;
            return;
        }
        let base = c.delay_ms + c.jitter_ms * (2.0 * u_jit - 1.0);
        let mut at = now_us + (base.max(0.0) * 1e3) as u64;
        let reordered = u_reo < c.reorder;
        if reordered {
            // Held back by two mean delays plus the jitter: later datagrams overtake it.
            at += ((2.0 * c.delay_ms + c.jitter_ms + 1.0) * 1e3) as u64;
            self.stats.reordered += 1;
        } else {
            at = at.max(link.last_us);
            link.last_us = at;
        }
        let dup_at =
            (u_dup < c.duplicate).then(|| at + ((c.jitter_ms * u_dup_jit + 0.5) * 1e3) as u64);
        self.push(
            at,
            Datagram {
                from,
                to,
                bytes: bytes.to_vec(),
            },
        );
        if let Some(t) = dup_at {
            self.stats.duplicated += 1;
            self.push(
                t,
                Datagram {
                    from,
                    to,
                    bytes: bytes.to_vec(),
                },
            );
        }
    }

    fn push(&mut self, at: u64, d: Datagram) {
        let slot = match self.free.pop() {
            Some(i) => {
                self.slots[i] = Some(d);
                i
            }
            None => {
                self.slots.push(Some(d));
                self.slots.len() - 1
            }
        };
        self.queue.push(Reverse((at, self.seq, slot)));
        self.seq += 1;
    }

    /// Every datagram due at or before `now_us`, in delivery order.
    pub fn deliver(&mut self, now_us: u64) -> Vec<Datagram> {
        let mut out = Vec::new();
        while let Some(&Reverse((at, _, slot))) = self.queue.peek() {
            if at > now_us {
                break;
            }
            self.queue.pop();
            if let Some(d) = self.slots[slot].take() {
                self.free.push(slot);
                self.stats.delivered += 1;
                out.push(d);
            }
        }
        out
    }

    /// Kills every link of drone `k` from now on (a radio that went
    /// silent mid-flight); datagrams already in flight still arrive.
    pub fn silence(&mut self, k: usize) {
        if !self.config.cut_off.contains(&k) {
            self.config.cut_off.push(k);
        }
    }

    /// Datagrams still in flight.
    pub fn in_flight(&self) -> usize {
        self.queue.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(cfg: &NetworkConfig) -> (Vec<(u64, Datagram)>, NetStats) {
        let mut net = Network::new(cfg.clone(), 4);
        let mut got = Vec::new();
        for t in 0..2000u64 {
            let now = t * 1000;
            net.send(now, 1, 2, &t.to_le_bytes());
            net.send(now, 0, 3, &t.to_le_bytes());
            for d in net.deliver(now) {
                got.push((now, d));
            }
        }
        for d in net.deliver(u64::MAX) {
            got.push((u64::MAX, d));
        }
        (got, net.stats)
    }

    #[test]
    fn same_seed_same_run_other_seed_other_run() {
        let cfg = NetworkConfig {
            loss: 0.2,
            jitter_ms: 3.0,
            duplicate: 0.05,
            reorder: 0.05,
            ..Default::default()
        };
        assert_eq!(run(&cfg), run(&cfg));
        let other = NetworkConfig {
            seed: 2,
            ..cfg.clone()
        };
        assert_ne!(run(&cfg).0, run(&other).0);
    }

    #[test]
    fn loss_rate_is_about_right_and_counted() {
        let cfg = NetworkConfig {
            loss: 0.2,
            ..Default::default()
        };
        let (got, stats) = run(&cfg);
        let rate = stats.lost as f64 / stats.sent as f64;
        assert!((rate - 0.2).abs() < 0.03, "loss rate {rate}");
        assert_eq!(got.len() as u64, stats.delivered);
        assert_eq!(stats.sent, stats.lost + stats.delivered);
    }

    #[test]
    fn fifo_without_reordering_even_with_jitter() {
        let cfg = NetworkConfig {
            jitter_ms: 4.0,
            ..Default::default()
        };
        let (got, _) = run(&cfg);
        let seq: Vec<u64> = got
            .iter()
            .filter(|(_, d)| d.from == 1)
            .map(|(_, d)| u64::from_le_bytes(d.bytes[..8].try_into().unwrap()))
            .collect();
        assert!(seq.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn reordering_and_duplication_happen() {
        let cfg = NetworkConfig {
            reorder: 0.1,
            duplicate: 0.1,
            ..Default::default()
        };
        let (got, stats) = run(&cfg);
        let seq: Vec<u64> = got
            .iter()
            .filter(|(_, d)| d.from == 1)
            .map(|(_, d)| u64::from_le_bytes(d.bytes[..8].try_into().unwrap()))
            .collect();
        assert!(seq.windows(2).any(|w| w[0] > w[1]));
        assert!(stats.duplicated > 100 && stats.reordered > 100);
    }

    #[test]
    fn topologies() {
        assert!(Topology::Ring.connected(0, 3, 4) && !Topology::Ring.connected(0, 2, 4));
        assert!(!Topology::Line.connected(0, 3, 4));
        assert_eq!(Topology::Ring.diameter(4), Some(2));
        assert_eq!(Topology::Line.diameter(4), Some(3));
        assert_eq!(Topology::Complete.diameter(4), Some(1));
        let e = Topology::parse("edges:0-1,2-3").unwrap();
        assert_eq!(e.diameter(4), None);
        assert_eq!(e.to_string(), "edges:0-1,2-3");
        assert!(Topology::parse("star").is_err());
    }

    #[test]
    fn cut_off_drone_has_no_links() {
        let cfg = NetworkConfig {
            cut_off: vec![2],
            ..Default::default()
        };
        let net = Network::new(cfg, 4);
        assert!(
            !net.has_link(GROUND, drone_node(2)) && !net.has_link(drone_node(1), drone_node(2))
        );
        assert!(net.has_link(GROUND, drone_node(1)));
    }

    #[test]
    fn network_table() {
        let t: toml::Table =
            toml::from_str("loss = 0.2\ndelay_ms = 30\ntopology = \"ring\"").unwrap();
        let c = NetworkConfig::default().apply_table(&t).unwrap();
        assert_eq!(
            (c.loss, c.delay_ms, c.topology),
            (0.2, 30.0, Topology::Ring)
        );
        let bad: toml::Table = toml::from_str("los = 0.2").unwrap();
        assert!(NetworkConfig::default()
            .apply_table(&bad)
            .unwrap_err()
            .contains("network.los"));
    }
}
