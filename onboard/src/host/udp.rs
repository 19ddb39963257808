//! UDP transport for the protocol frames: one socket bound to the listen
//! address; datagrams go to every listed peer and to the ground. Each
//! datagram carries one frame. The ground's address is the `--ground`
//! argument, or else learnt from the source of the last plan or command
//! frame received.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration as StdDuration;

use protocol::MAX_FRAME_LEN;

use crate::node::Destination;

/// The drone's radio over UDP.
#[derive(Debug)]
pub struct UdpTransport {
    socket: UdpSocket,
    peers: Vec<SocketAddr>,
    ground: Option<SocketAddr>,
    ground_fixed: bool,
    /// Send errors seen (the stream goes on).
    pub send_errors: u64,
}

impl UdpTransport {
    /// Binds `listen`.
    pub fn bind(
        listen: SocketAddr,
        peers: Vec<SocketAddr>,
        ground: Option<SocketAddr>,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(listen)?;
        Ok(UdpTransport {
            socket,
            peers,
            ground_fixed: ground.is_some(),
            ground,
            send_errors: 0,
        })
    }

    /// The bound address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The ground's address, if known.
    pub fn ground(&self) -> Option<SocketAddr> {
        self.ground
    }

    /// Remembers `from` as the ground (unless fixed on the command line).
    pub fn learn_ground(&mut self, from: SocketAddr) {
        if !self.ground_fixed && !self.peers.contains(&from) {
            self.ground = Some(from);
        }
    }

    /// Sends one frame to `to`.
    pub fn send(&mut self, to: Destination, frame: &[u8]) {
        let ground = self
            .ground
            .filter(|_| matches!(to, Destination::Ground | Destination::Everyone));
        let peers = matches!(to, Destination::Peers | Destination::Everyone);
        let targets = peers
            .then_some(self.peers.iter().copied())
            .into_iter()
            .flatten()
            .chain(ground);
        let mut errors = 0;
        for addr in targets {
            if self.socket.send_to(frame, addr).is_err() {
                errors += 1;
            }
        }
        self.send_errors += errors;
    }

    /// Waits up to `timeout` for a datagram; `Ok(None)` on timeout.
    pub fn recv(
        &mut self,
        timeout: StdDuration,
        buf: &mut [u8; 2 * MAX_FRAME_LEN],
    ) -> std::io::Result<Option<(usize, SocketAddr)>> {
        self.socket
            .set_read_timeout(Some(timeout.max(StdDuration::from_micros(100))))?;
        match self.socket.recv_from(buf) {
            Ok(x) => Ok(Some(x)),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => Ok(None),
            // ICMP port unreachable of a peer that is not up yet.
            Err(e) if e.kind() == ErrorKind::ConnectionRefused => Ok(None),
            Err(e) => Err(e),
        }
    }
}
