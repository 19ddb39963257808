//! `--processes`: every onboard instance in its own OS process
//! (`sitl node`), talking UDP on 127.0.0.1.
//!
//! The harness stays the radio medium and the clock: each drone process
//! has its own UDP endpoint; every tick the harness sends it one datagram
//! (the shared-clock time and what the simulated network delivered to it,
//! as JSON) and the process answers with one datagram (what it sends, and
//! its report when it changed). So the processes fly the same plan on the
//! same timeline as the threads of the default mode, with the same seeded
//! network in between, while each drone is a separate program with its own
//! memory and socket — the shape of a real swarm. A process that does not
//! answer within [`ANSWER_TIMEOUT`] ends the run with an error naming it.

use std::net::UdpSocket;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::thread;
use std::time::Duration;

use protocol::SigningKey;

use crate::node::NodeConfig;
use crate::runner::{Backend, DroneHandle, DroneInstance, FromDrone, ToDrone};

/// How long the harness waits for a drone process's answer.
pub const ANSWER_TIMEOUT: Duration = Duration::from_secs(10);
const MAX_DATAGRAM: usize = 65_507;

/// The `sitl` executable: `SITL_BIN`, this program if it is `sitl`, or the
/// `sitl` next to this program or one directory up (test binaries live in
/// `target/<profile>/deps`).
pub fn sitl_exe() -> Result<std::path::PathBuf, String> {
    if let Some(p) = std::env::var_os("SITL_BIN") {
        return Ok(p.into());
    }
    let me = std::env::current_exe().map_err(|e| format!("cannot find this program: {e}"))?;
    if me.file_stem().is_some_and(|s| s == "sitl") {
        return Ok(me);
    }
    let name = format!("sitl{}", std::env::consts::EXE_SUFFIX);
    for dir in me.ancestors().skip(1).take(2) {
        let c = dir.join(&name);
        if c.is_file() {
            return Ok(c);
        }
    }
    Err("--processes: the `sitl` executable was not found (build it, or set SITL_BIN)".into())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Parses 64 hex digits.
pub fn parse_key(s: &str) -> Result<SigningKey, String> {
    if s.len() != 64 {
        return Err("--key-hex: expected 64 hex digits".into());
    }
    let mut k = [0u8; 32];
    for (i, b) in k.iter_mut().enumerate() {
        *b = u8::from_str_radix(&s[2 * i..2 * i + 2], 16)
            .map_err(|_| "--key-hex: not hex".to_string())?;
    }
    Ok(SigningKey::new(k))
}

/// Starts drone `cfg.sysid − 1` as a process and bridges it to channels.
pub fn spawn(cfg: NodeConfig, backend: Backend) -> Result<DroneHandle, String> {
    let k = cfg.sysid - 1;
    let sock = UdpSocket::bind("127.0.0.1:0").map_err(|e| format!("drone {k}: UDP: {e}"))?;
    let addr = sock.local_addr().map_err(|e| e.to_string())?;
    let exe = sitl_exe()?;
    let mut child: Child = Command::new(&exe)
        .args([
            "node".to_string(),
            "--harness".into(),
            addr.to_string(),
            "--sysid".into(),
            cfg.sysid.to_string(),
            "--setpoint-hz".into(),
            cfg.setpoint_hz.to_string(),
            "--negotiation-timeout-s".into(),
            cfg.negotiation_timeout_s.to_string(),
            "--clock-base".into(),
            cfg.clock_base_ticks.to_string(),
            "--key-hex".into(),
            hex(cfg.key.as_bytes()),
            "--node".into(),
            match backend {
                Backend::Local => "local".into(),
                Backend::Onboard => "onboard".into(),
            },
        ])
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| format!("drone {k}: cannot start {}: {e}", exe.display()))?;
    sock.set_read_timeout(Some(ANSWER_TIMEOUT))
        .map_err(|e| e.to_string())?;
    let mut buf = vec![0u8; MAX_DATAGRAM];
    let peer = match sock.recv_from(&mut buf) {
        Ok((_, peer)) => peer,
        Err(e) => {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "drone {k}'s process did not say hello within {ANSWER_TIMEOUT:?}: {e}"
            ));
        }
    };
    sock.connect(peer).map_err(|e| e.to_string())?;
    let (tx, rx) = mpsc::channel::<ToDrone>();
    let (btx, brx) = mpsc::channel::<FromDrone>();
    let handle = thread::Builder::new()
        .name(format!("drone-{k}-bridge"))
        .spawn(move || {
            let mut buf = vec![0u8; MAX_DATAGRAM];
            while let Ok(msg) = rx.recv() {
                let finish = matches!(msg, ToDrone::Finish);
                let ok = serde_json::to_vec(&msg)
                    .ok()
                    .and_then(|b| sock.send(&b).ok())
                    .is_some();
                let answer = ok
                    .then(|| sock.recv(&mut buf).ok())
                    .flatten()
                    .and_then(|n| serde_json::from_slice::<FromDrone>(&buf[..n]).ok());
                let delivered = answer.is_some_and(|a| btx.send(a).is_ok());
                if !delivered || finish {
                    break;
                }
            }
            // Finished, or the process stopped answering: make sure it is gone.
            if child.wait_timeout_or_kill(Duration::from_secs(2)).is_err() {
                eprintln!("drone {k}: process did not exit");
            }
        })
        .map_err(|e| format!("cannot start a bridge thread: {e}"))?;
    Ok((tx, brx, handle))
}

trait WaitOrKill {
    fn wait_timeout_or_kill(&mut self, d: Duration) -> std::io::Result<()>;
}

impl WaitOrKill for Child {
    fn wait_timeout_or_kill(&mut self, d: Duration) -> std::io::Result<()> {
        let until = std::time::Instant::now() + d;
        while std::time::Instant::now() < until {
            if self.try_wait()?.is_some() {
                return Ok(());
            }
            thread::sleep(Duration::from_millis(10));
        }
        self.kill()?;
        self.wait().map(|_| ())
    }
}

/// The drone side (`sitl node`): says hello to the harness, then answers
/// every datagram until `Finish` or silence.
pub fn child_main(harness: &str, cfg: NodeConfig, backend: Backend) -> Result<(), String> {
    let sock = UdpSocket::bind("127.0.0.1:0").map_err(|e| format!("UDP: {e}"))?;
    sock.connect(harness)
        .map_err(|e| format!("{harness}: {e}"))?;
    sock.set_read_timeout(Some(Duration::from_secs(30)))
        .map_err(|e| e.to_string())?;
    let mut node = DroneInstance::new(cfg, backend)?;
    sock.send(b"hello").map_err(|e| e.to_string())?;
    let mut buf = vec![0u8; MAX_DATAGRAM];
    let mut last = None;
    loop {
        let n = sock
            .recv(&mut buf)
            .map_err(|e| format!("no word from the harness: {e}"))?;
        let msg: ToDrone =
            serde_json::from_slice(&buf[..n]).map_err(|e| format!("bad datagram: {e}"))?;
        let finish = matches!(msg, ToDrone::Finish);
        let answer = node.answer(msg, &mut last);
        let bytes = serde_json::to_vec(&answer).map_err(|e| e.to_string())?;
        sock.send(&bytes)
            .map_err(|e| format!("answer of {} bytes: {e}", bytes.len()))?;
        if finish {
            return Ok(());
        }
    }
}
