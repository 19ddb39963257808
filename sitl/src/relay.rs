//! The UDP relay of `--processes`: the simulated network ([`Network`])
//! between real `onboard` processes, on the wall clock.
//!
//! No drone process gets another's address. For every directed drone link
//! a → b of the topology the relay binds one socket, and drone a is given
//! it as its `--peer` for b; for every drone k it binds the ground's socket,
//! which is drone k's `--ground`. What arrives on a socket is, by the socket
//! alone, a datagram of one directed link: the relay hands it to the same
//! [`Network`] thread mode uses (so loss, delay, jitter, duplication,
//! reordering, cut-off drones and the counters all come from one place) and,
//! once the network delivers it, sends it to the receiver from the socket
//! the receiver knows as the sender (b gets a's datagrams from its own
//! `--peer` for a, and the ground's from its `--ground`), so source addresses
//! stay what a real radio network would show.
//!
//! Each directed link keeps its own seeded generator, so the n-th datagram
//! on a link always meets the same fate for a given seed; which datagram is
//! the n-th depends on the processes' real-time scheduling, so a run is not
//! repeatable bit for bit the way a thread-mode run is (its plan and agreed
//! timeline are: the protocol makes them independent of what is lost).
//! Deliveries happen when the harness polls (every ~1 ms), which adds up to
//! about a millisecond to each delay.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};

use crate::net::{drone_node, Datagram, NetStats, Network, NetworkConfig, GROUND};

/// Largest datagram the relay carries, bytes (a protocol frame is far smaller).
pub const MAX_DATAGRAM: usize = 2048;

/// One directed drone link's socket.
struct LinkSocket {
    /// Sending drone index.
    from: usize,
    /// Receiving drone index.
    to: usize,
    socket: UdpSocket,
}

/// The relay: its sockets and the simulated network behind them.
pub struct Relay {
    net: Network,
    /// Drone k's protocol address (its `--listen`).
    drones: Vec<SocketAddr>,
    /// The ground's socket of drone k (its `--ground`).
    ground: Vec<UdpSocket>,
    /// One socket per directed drone link of the topology.
    links: Vec<LinkSocket>,
    /// `by_pair[a * K + b]`: index in `links` of the link a → b.
    by_pair: Vec<Option<usize>>,
    /// An external ground station's entry socket per drone
    /// ([`Relay::external_ground`]), and the station's address once heard.
    entries: Vec<UdpSocket>,
    station: Option<SocketAddr>,
    /// Datagrams the relay could not hand to the operating system.
    pub send_errors: u64,
}

fn bind() -> std::io::Result<UdpSocket> {
    let s = UdpSocket::bind("127.0.0.1:0")?;
    s.set_nonblocking(true)?;
    Ok(s)
}

impl Relay {
    /// A relay for drones listening on `drones` (drone k on `drones[k]`),
    /// with `config`'s topology, cut-off drones and impairments.
    pub fn new(config: NetworkConfig, drones: Vec<SocketAddr>) -> std::io::Result<Relay> {
        let k_count = drones.len();
        let net = Network::new(config, k_count);
        let ground = (0..k_count).map(|_| bind()).collect::<Result<_, _>>()?;
        let mut links = Vec::new();
        let mut by_pair = vec![None; k_count * k_count];
        for a in 0..k_count {
            for n in net.drone_neighbours(drone_node(a)) {
                let b = n - 1;
                by_pair[a * k_count + b] = Some(links.len());
                links.push(LinkSocket {
                    from: a,
                    to: b,
                    socket: bind()?,
                });
            }
        }
        Ok(Relay {
            net,
            drones,
            ground,
            links,
            by_pair,
            entries: Vec::new(),
            station: None,
            send_errors: 0,
        })
    }

    /// Lets a ground station in another process (`ground fly`) take the
    /// ground's place: returns one relay address per drone for its
    /// `--link udp:` k. What arrives there is the ground's datagram to
    /// drone k on the simulated network; what the network delivers to the
    /// ground from drone k goes to the station from that address (learnt
    /// from its first datagram), and [`Relay::poll`] no longer returns it.
    pub fn external_ground(&mut self) -> std::io::Result<Vec<SocketAddr>> {
        if self.entries.is_empty() {
            self.entries = (0..self.drones.len())
                .map(|_| bind())
                .collect::<Result<_, _>>()?;
        }
        self.entries.iter().map(UdpSocket::local_addr).collect()
    }

    /// What drone `k` is given as `--peer`s: one relay address per
    /// neighbour, in increasing neighbour order.
    pub fn peers_of(&self, k: usize) -> std::io::Result<Vec<SocketAddr>> {
        self.links
            .iter()
            .filter(|l| l.from == k)
            .map(|l| l.socket.local_addr())
            .collect()
    }

    /// What drone `k` is given as `--ground`.
    pub fn ground_of(&self, k: usize) -> std::io::Result<SocketAddr> {
        self.ground[k].local_addr()
    }

    /// The network's counters (as in thread mode: one datagram per
    /// receiving link).
    pub fn stats(&self) -> NetStats {
        self.net.stats
    }

    /// Datagrams still held by the network.
    pub fn in_flight(&self) -> usize {
        self.net.in_flight()
    }

    /// The ground sends `bytes` to drone `k` at `now_us` (µs of the
    /// caller's clock, the one [`Relay::poll`] is given).
    pub fn send_from_ground(&mut self, now_us: u64, k: usize, bytes: &[u8]) {
        self.net.send(now_us, GROUND, drone_node(k), bytes);
    }

    /// Reads every socket into the network, sends the drones what is due
    /// by `now_us`, and returns what is due for the ground (`from` is the
    /// sending drone's node number).
    pub fn poll(&mut self, now_us: u64) -> Vec<Datagram> {
        let mut buf = [0u8; MAX_DATAGRAM];
        for k in 0..self.entries.len() {
            while let Ok((n, from)) = self.entries[k].recv_from(&mut buf) {
                self.station = Some(from);
                self.net.send(now_us, GROUND, drone_node(k), &buf[..n]);
            }
        }
        for k in 0..self.ground.len() {
            while let Some(n) = recv_from(&self.ground[k], self.drones[k], &mut buf) {
                self.net.send(now_us, drone_node(k), GROUND, &buf[..n]);
            }
        }
        for l in &self.links {
            while let Some(n) = recv_from(&l.socket, self.drones[l.from], &mut buf) {
                self.net
                    .send(now_us, drone_node(l.from), drone_node(l.to), &buf[..n]);
            }
        }
        let k_count = self.drones.len();
        let mut to_ground = Vec::new();
        for d in self.net.deliver(now_us) {
            if d.to == GROUND {
                match (self.entries.get(d.from.wrapping_sub(1)), self.station) {
                    (Some(entry), Some(station)) => {
                        if entry.send_to(&d.bytes, station).is_err() {
                            self.send_errors += 1;
                        }
                    }
                    (Some(_), None) => {}
                    (None, _) => to_ground.push(d),
                }
                continue;
            }
            let to = d.to - 1;
            let socket = if d.from == GROUND {
                &self.ground[to]
            } else {
                // The receiver's own `--peer` for the sender: the link
                // exists both ways, since the network delivered on it.
                match self.by_pair[to * k_count + (d.from - 1)] {
                    Some(i) => &self.links[i].socket,
                    None => continue,
                }
            };
            if socket.send_to(&d.bytes, self.drones[to]).is_err() {
                self.send_errors += 1;
            }
        }
        to_ground
    }
}

/// The next datagram on `socket` sent by `expected` (others are dropped:
/// they are on no link), or `None` when none is waiting.
fn recv_from(socket: &UdpSocket, expected: SocketAddr, buf: &mut [u8]) -> Option<usize> {
    loop {
        match socket.recv_from(buf) {
            Ok((n, from)) if from == expected => return Some(n),
            Ok(_) => {}
            // The ICMP "port unreachable" of a send to a drone that had not
            // bound its socket yet: reported once, nothing is lost.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => {}
            Err(_) => return None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::Topology;
    use std::time::{Duration, Instant};

    /// Two "drones" (plain sockets) on a relay with `config`.
    fn pair(config: NetworkConfig) -> (Relay, [UdpSocket; 2]) {
        let d = [0, 1].map(|_| UdpSocket::bind("127.0.0.1:0").unwrap());
        for s in &d {
            s.set_read_timeout(Some(Duration::from_millis(5))).unwrap();
        }
        let addrs = d.iter().map(|s| s.local_addr().unwrap()).collect();
        (Relay::new(config, addrs).unwrap(), d)
    }

    /// What a drone socket received: (µs since `t0`, source, bytes).
    type Received = Vec<(u64, SocketAddr, Vec<u8>)>;

    /// Polls the relay until `want` datagrams arrived (at `rx` and at the
    /// ground together), or at least `ms` passed and nothing is in flight;
    /// returns what `rx` received and what the ground got.
    fn pump(
        relay: &mut Relay,
        t0: Instant,
        ms: u64,
        want: usize,
        rx: &UdpSocket,
    ) -> (Received, Vec<Datagram>) {
        rx.set_nonblocking(true).unwrap();
        let (mut got, mut ground) = (Vec::new(), Vec::new());
        let mut buf = [0u8; MAX_DATAGRAM];
        loop {
            ground.extend(relay.poll(t0.elapsed().as_micros() as u64));
            // Loopback hands a datagram over within `send_to`.
            while let Ok((n, from)) = rx.recv_from(&mut buf) {
                got.push((t0.elapsed().as_micros() as u64, from, buf[..n].to_vec()));
            }
            let waited = t0.elapsed();
            if got.len() + ground.len() >= want
                || (waited >= Duration::from_millis(ms) && relay.in_flight() == 0)
                || waited >= Duration::from_secs(5)
            {
                return (got, ground);
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    }

    #[test]
    fn peers_follow_the_topology() {
        let d: Vec<SocketAddr> = (0..4)
            .map(|p| SocketAddr::from(([127, 0, 0, 1], 40_000 + p)))
            .collect();
        let ring = NetworkConfig {
            topology: Topology::Ring,
            ..Default::default()
        };
        let relay = Relay::new(ring.clone(), d.clone()).unwrap();
        let peers: Vec<usize> = (0..4).map(|k| relay.peers_of(k).unwrap().len()).collect();
        assert_eq!(peers, [2, 2, 2, 2]);
        let line = NetworkConfig {
            topology: Topology::Line,
            cut_off: vec![3],
            ..ring
        };
        let relay = Relay::new(line, d).unwrap();
        let peers: Vec<usize> = (0..4).map(|k| relay.peers_of(k).unwrap().len()).collect();
        assert_eq!(peers, [1, 2, 1, 0]);
    }

    #[test]
    fn delivers_after_the_delay_from_the_receivers_peer_address() {
        let (mut relay, d) = pair(NetworkConfig {
            delay_ms: 40.0,
            ..Default::default()
        });
        let t0 = Instant::now();
        let to_1 = relay.peers_of(0).unwrap()[0];
        let as_0 = relay.peers_of(1).unwrap()[0];
        d[0].send_to(b"hello", to_1).unwrap();
        d[1].send_to(b"ground", relay.ground_of(1).unwrap())
            .unwrap();
        relay.send_from_ground(t0.elapsed().as_micros() as u64, 1, b"uplink");
        let (got, ground) = pump(&mut relay, t0, 0, 3, &d[1]);
        let times: Vec<u64> = got.iter().map(|g| g.0).collect();
        assert_eq!(got.len(), 2, "{got:?}");
        assert!(
            times.iter().all(|&t| t >= 40_000),
            "delivered early: {times:?} µs"
        );
        // Drone 1 hears drone 0 from its own `--peer` for 0, and the ground
        // from its `--ground`.
        let from_0 = got.iter().find(|g| g.2 == b"hello").expect("delivered");
        assert_eq!(from_0.1, as_0);
        let uplink = got.iter().find(|g| g.2 == b"uplink").expect("delivered");
        assert_eq!(uplink.1, relay.ground_of(1).unwrap());
        assert_eq!(ground.len(), 1);
        assert_eq!(
            (ground[0].from, ground[0].to, &ground[0].bytes[..]),
            (drone_node(1), GROUND, &b"ground"[..])
        );
        let s = relay.stats();
        assert_eq!((s.sent, s.delivered, s.lost), (3, 3, 0));
        assert_eq!(s.sent_bytes, 5 + 6 + 6);
    }

    #[test]
    fn a_lossy_link_drops_and_counts() {
        // Loss 1.0 is outside what a run accepts, but the link model takes it.
        let (mut relay, d) = pair(NetworkConfig {
            loss: 1.0,
            delay_ms: 1.0,
            ..Default::default()
        });
        let t0 = Instant::now();
        let to_1 = relay.peers_of(0).unwrap()[0];
        for i in 0..20u8 {
            d[0].send_to(&[i], to_1).unwrap();
        }
        relay.send_from_ground(0, 1, b"uplink");
        let (got, _) = pump(&mut relay, t0, 30, usize::MAX, &d[1]);
        assert!(got.is_empty(), "{got:?}");
        let s = relay.stats();
        assert_eq!((s.sent, s.lost, s.delivered), (21, 21, 0));
        assert_eq!(relay.in_flight(), 0);

        // Loss 0.5: about half, and the same half for the same seed.
        let run = || {
            let (mut relay, d) = pair(NetworkConfig {
                loss: 0.5,
                delay_ms: 1.0,
                ..Default::default()
            });
            let to_1 = relay.peers_of(0).unwrap()[0];
            for i in 0..100u8 {
                d[0].send_to(&[i], to_1).unwrap();
            }
            let (got, _) = pump(&mut relay, Instant::now(), 10, usize::MAX, &d[1]);
            (
                got.into_iter().map(|g| g.2[0]).collect::<Vec<u8>>(),
                relay.stats(),
            )
        };
        let (a, sa) = run();
        let (b, _) = run();
        assert_eq!(a, b, "same seed, same datagrams lost");
        assert!((30..=70).contains(&a.len()), "{} of 100 delivered", a.len());
        assert_eq!((sa.sent, sa.lost + sa.delivered), (100, 100));
    }

    #[test]
    fn a_cut_off_drone_hears_nothing() {
        let (mut relay, d) = pair(NetworkConfig {
            cut_off: vec![1],
            ..Default::default()
        });
        assert!(relay.peers_of(0).unwrap().is_empty());
        relay.send_from_ground(0, 1, b"uplink");
        d[1].send_to(b"ack", relay.ground_of(1).unwrap()).unwrap();
        let (got, ground) = pump(&mut relay, Instant::now(), 30, usize::MAX, &d[1]);
        assert!(got.is_empty() && ground.is_empty());
        assert_eq!(relay.stats().lost, 2);
    }
}
