//! Where the MAVLink bytes for the autopilot go: `udpout:HOST:PORT` (a UDP
//! socket sending to the autopilot or a router), `serial:DEVICE:BAUD` (a
//! companion computer wired to its flight controller; 8N1, no flow control,
//! via the `serialport` crate), `file:PATH` (a raw byte log, or a tty that
//! was set up beforehand with `stty -F DEVICE BAUD raw -echo`), or `none`.

use std::fmt;
use std::io::Write;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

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

#[cfg(test)]
mod tests {
    use super::*;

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
