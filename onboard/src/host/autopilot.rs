//! Where the MAVLink bytes for the autopilot go: `udpout:HOST:PORT` (a UDP
//! socket sending to the autopilot or a router), `serial:DEVICE:BAUD` (a
//! companion computer wired to its flight controller; 8N1, no flow control,
//! via the `serialport` crate), `file:PATH` (a raw byte log, or a tty that
//! was set up beforehand with `stty -F DEVICE BAUD raw -echo`), or `none`.
//! What the autopilot sends back on the same endpoint (UDP from the address
//! the setpoints go to, or the serial port) is read too
//! ([`AutopilotEndpoint::recv`]) and parsed by [`AutopilotListener`] into
//! the position reports and heartbeats the in-flight monitor needs.

use std::collections::VecDeque;
use std::fmt;
use std::io::{Read, Write};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

use mavlink::dialects::common::MavMessage;
use mavlink::{MavlinkReader, MavlinkVersion};

/// A parsed `--autopilot` argument.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AutopilotSpec {
    /// `udpout:HOST:PORT`.
    UdpOut(String),
    /// `serial:DEVICE:BAUD`.
    Serial {
        /// Device path.
        device: String,
        /// Baud rate.
        baud: u32,
    },
    /// `file:PATH`.
    File(String),
    /// `none`: MAVLink output discarded.
    None,
}

/// A bad `--autopilot` argument or an endpoint that cannot be opened.
#[derive(Debug)]
pub enum EndpointError {
    /// Not one of the accepted forms.
    Syntax(String),
    /// Opening failed.
    Open(String),
}

impl fmt::Display for EndpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EndpointError::Syntax(s) => write!(
                f,
                "bad autopilot endpoint {s:?}: expected udpout:HOST:PORT, serial:DEVICE:BAUD, file:PATH or none"
            ),
            EndpointError::Open(s) => write!(f, "cannot open autopilot endpoint: {s}"),
        }
    }
}

impl std::error::Error for EndpointError {}

impl std::str::FromStr for AutopilotSpec {
    type Err = EndpointError;
    fn from_str(s: &str) -> Result<Self, EndpointError> {
        let bad = || EndpointError::Syntax(s.to_string());
        if s == "none" {
            return Ok(AutopilotSpec::None);
        }
        let (kind, rest) = s.split_once(':').ok_or_else(bad)?;
        match kind {
            "udpout"
                if rest
                    .rsplit_once(':')
                    .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok()) =>
            {
                Ok(AutopilotSpec::UdpOut(rest.to_string()))
            }
            "serial" => {
                let (device, baud) = rest.rsplit_once(':').ok_or_else(bad)?;
                let baud = baud.parse().map_err(|_| bad())?;
                if device.is_empty() || baud == 0 {
                    return Err(bad());
                }
                Ok(AutopilotSpec::Serial {
                    device: device.to_string(),
                    baud,
                })
            }
            "file" if !rest.is_empty() => Ok(AutopilotSpec::File(rest.to_string())),
            _ => Err(bad()),
        }
    }
}

/// An open endpoint.
pub enum AutopilotEndpoint {
    /// UDP to one address.
    Udp(UdpSocket, SocketAddr),
    /// A serial port.
    Serial(Box<dyn serialport::SerialPort>),
    /// A file or pre-configured tty.
    File(std::fs::File),
    /// Discard.
    None,
}

impl AutopilotEndpoint {
    /// Opens `spec`.
    pub fn open(spec: &AutopilotSpec) -> Result<Self, EndpointError> {
        let open = |e: &dyn fmt::Display| EndpointError::Open(e.to_string());
        Ok(match spec {
            AutopilotSpec::UdpOut(addr) => {
                let to = addr
                    .to_socket_addrs()
                    .map_err(|e| open(&e))?
                    .next()
                    .ok_or_else(|| EndpointError::Open(format!("{addr}: no address")))?;
                let bind = if to.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" };
                let sock = UdpSocket::bind(bind).map_err(|e| open(&e))?;
                sock.set_nonblocking(true).map_err(|e| open(&e))?;
                AutopilotEndpoint::Udp(sock, to)
            }
            AutopilotSpec::Serial { device, baud } => AutopilotEndpoint::Serial(
                serialport::new(device, *baud)
                    .open()
                    .map_err(|e| EndpointError::Open(format!("{device}: {e}")))?,
            ),
            AutopilotSpec::File(path) => AutopilotEndpoint::File(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .map_err(|e| EndpointError::Open(format!("{path}: {e}")))?,
            ),
            AutopilotSpec::None => AutopilotEndpoint::None,
        })
    }

    /// Reads what the autopilot has sent, without waiting: 0 when nothing
    /// is there (and always for `file:` and `none`). Over UDP only datagrams
    /// from the autopilot's address count.
    pub fn recv(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let idle = |e: &std::io::Error| {
            matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock
                    | std::io::ErrorKind::TimedOut
                    | std::io::ErrorKind::ConnectionRefused
            )
        };
        match self {
            AutopilotEndpoint::Udp(s, to) => loop {
                match s.recv_from(buf) {
                    Ok((n, from)) if from == *to => return Ok(n),
                    Ok(_) => {}
                    Err(e) if idle(&e) => return Ok(0),
                    Err(e) => return Err(e),
                }
            },
            AutopilotEndpoint::Serial(p) => {
                let waiting = p.bytes_to_read().map_err(std::io::Error::other)?;
                if waiting == 0 {
                    return Ok(0);
                }
                let n = (waiting as usize).min(buf.len());
                match p.read(&mut buf[..n]) {
                    Ok(n) => Ok(n),
                    Err(e) if idle(&e) => Ok(0),
                    Err(e) => Err(e),
                }
            }
            AutopilotEndpoint::File(_) | AutopilotEndpoint::None => Ok(0),
        }
    }

    /// Writes one frame (errors are reported, the stream goes on).
    pub fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        match self {
            AutopilotEndpoint::Udp(s, to) => s.send_to(frame, *to).map(|_| ()),
            AutopilotEndpoint::Serial(p) => p.write_all(frame),
            AutopilotEndpoint::File(f) => f.write_all(frame),
            AutopilotEndpoint::None => Ok(()),
        }
    }
}

/// What the autopilot reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AutopilotReport {
    /// LOCAL_POSITION_NED: position (m) and velocity (m/s), NED.
    Position {
        /// North, east, down, m.
        ned: [f32; 3],
        /// Velocity, m/s.
        v_ned: [f32; 3],
    },
    /// A HEARTBEAT: the link is alive.
    Heartbeat,
}

/// Bytes waiting for the MAVLink reader.
#[derive(Debug, Default)]
struct Bytes(VecDeque<u8>);

impl Read for Bytes {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = buf.len().min(self.0.len());
        for (i, b) in self.0.drain(..n).enumerate() {
            buf[i] = b;
        }
        Ok(n)
    }
}

/// Parses the autopilot's byte stream, in any chunking, into
/// [`AutopilotReport`]s; anything else it sends is skipped, as is garbage.
pub struct AutopilotListener {
    reader: MavlinkReader<Bytes>,
}

impl Default for AutopilotListener {
    fn default() -> Self {
        AutopilotListener {
            reader: MavlinkReader::new(Bytes::default()),
        }
    }
}

impl AutopilotListener {
    /// Takes `bytes` and hands every complete report to `report`.
    pub fn feed(&mut self, bytes: &[u8], mut report: impl FnMut(AutopilotReport)) {
        self.reader.get_mut().0.extend(bytes);
        loop {
            match self.reader.read_message::<MavMessage>(MavlinkVersion::V2) {
                Ok((_, MavMessage::LOCAL_POSITION_NED(d))) => report(AutopilotReport::Position {
                    ned: [d.x, d.y, d.z],
                    v_ned: [d.vx, d.vy, d.vz],
                }),
                Ok((_, MavMessage::HEARTBEAT(_))) => report(AutopilotReport::Heartbeat),
                Ok(_) => {}
                Err(mavlink::error::MessageReadError::Io(e))
                    if e.kind() == std::io::ErrorKind::UnexpectedEof =>
                {
                    break
                }
                // A bad candidate: the reader resumes after it.
                Err(_) => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_listener_parses_positions_and_heartbeats_in_any_chunking() {
        use mavlink::dialects::common::{
            MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
        };
        let header = mavlink::MavHeader {
            system_id: 3,
            component_id: 1,
            sequence: 0,
        };
        let mut bytes = vec![0xFD, 0x09, 0x00, 0x42, 0x13];
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        let pos = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: 1,
            x: 1.5,
            y: -2.0,
            z: -3.0,
            vx: 0.5,
            vy: 0.25,
            vz: 0.0,
        });
        for m in [&hb, &pos] {
            mavlink::write_v2_msg(&mut bytes, header, m).unwrap();
        }
        for chunk in [1, 2, 7, 200] {
            let mut l = AutopilotListener::default();
            let mut got = Vec::new();
            for c in bytes.chunks(chunk) {
                l.feed(c, |r| got.push(r));
            }
            assert_eq!(
                got,
                vec![
                    AutopilotReport::Heartbeat,
                    AutopilotReport::Position {
                        ned: [1.5, -2.0, -3.0],
                        v_ned: [0.5, 0.25, 0.0]
                    }
                ],
                "chunk {chunk}"
            );
        }
    }

    #[test]
    fn endpoint_syntax() {
        assert_eq!(
            "udpout:127.0.0.1:14540".parse::<AutopilotSpec>().unwrap(),
            AutopilotSpec::UdpOut("127.0.0.1:14540".into())
        );
        assert_eq!(
            "serial:/dev/ttyUSB0:921600"
                .parse::<AutopilotSpec>()
                .unwrap(),
            AutopilotSpec::Serial {
                device: "/dev/ttyUSB0".into(),
                baud: 921600
            }
        );
        assert_eq!(
            "none".parse::<AutopilotSpec>().unwrap(),
            AutopilotSpec::None
        );
        for bad in [
            "udp:1.2.3.4:5",
            "udpout:host",
            "serial:/dev/x",
            "serial:/dev/x:fast",
            "file:",
            "",
        ] {
            assert!(bad.parse::<AutopilotSpec>().is_err(), "{bad}");
        }
    }
}
