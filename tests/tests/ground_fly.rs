//! `ground fly` against real `onboard` processes on loopback, through the
//! simulated network's UDP relay (10 % loss on every link, ground and
//! peers): the ground plans with `ground plan`, flies the plan.json with
//! `ground fly --plan … --link udp:… --launch`, and every drone must commit
//! the same intervals and stream setpoints along its committed trajectory.

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mavlink::dialects::common::MavMessage;
use mavlink::{MavlinkReader, MavlinkVersion};
use serde_json::Value;
use sitl::net::{NetworkConfig, Topology};
use sitl::relay::Relay;
use tests::workspace_bin;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

struct Kill(Vec<Child>);

impl Drop for Kill {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Everything an ended child wrote to its piped stderr.
fn stderr_of(child: &mut Child) -> String {
    use std::io::Read as _;
    let mut log = String::new();
    child
        .stderr
        .take()
        .expect("stderr piped")
        .read_to_string(&mut log)
        .unwrap();
    log
}

/// Every SET_POSITION_TARGET_LOCAL_NED position in a raw MAVLink byte log.
fn setpoints(log: &Path) -> Vec<[f64; 3]> {
    let bytes = std::fs::read(log).unwrap_or_default();
    let mut reader = MavlinkReader::new(&bytes[..]);
    let mut out = Vec::new();
    while let Ok((_, msg)) = reader.read_message::<MavMessage>(MavlinkVersion::V2) {
        if let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = msg {
            // NED → ENU, origin 0.
            out.push([f64::from(s.y), f64::from(s.x), -f64::from(s.z)]);
        }
    }
    out
}

/// Distance from `p` to the polyline `w`.
fn to_polyline(p: [f64; 3], w: &[[f64; 3]]) -> f64 {
    let d = |a: [f64; 3], b: [f64; 3]| {
        let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
        let len2 = ab.iter().map(|x| x * x).sum::<f64>();
        let t = if len2 > 0.0 {
            (ab.iter().zip(&ap).map(|(x, y)| x * y).sum::<f64>() / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (0..3)
            .map(|i| (ap[i] - t * ab[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    w.windows(2)
        .map(|s| d(s[0], s[1]))
        .fold(f64::INFINITY, f64::min)
}

/// A fresh temporary folder `name-PID` with `ground plan`'s output for the
/// paper corridor in `plan/`; returns the folder and the scenario.
fn planned_corridor(ground: &Path, name: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = root().join("scenarios/paper-corridor.toml");
    let planned = Command::new(ground)
        .args(["plan", scenario.to_str().unwrap(), "--out"])
        .arg(dir.join("plan"))
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(planned.success(), "ground plan");
    (dir, scenario)
}

/// A planned paper corridor and `n` `onboard` processes behind the
/// simulated network's relay (loss `loss` on every link), with the
/// `ground fly` command that flies them (`--launch`, `--report fly.json`).
struct Flight {
    dir: PathBuf,
    relay: Relay,
    procs: Kill,
    fly: Command,
}

impl Flight {
    fn start(name: &str, n: usize, loss: f64) -> Flight {
        let (onboard, ground) = (workspace_bin("onboard"), workspace_bin("ground"));
        let (dir, scenario) = planned_corridor(&ground, name);
        let key = dir.join("key.hex");
        std::fs::write(&key, "5a".repeat(32)).unwrap();

        // Drones on free ports, behind the relay.
        let listen: Vec<SocketAddr> = (0..n)
            .map(|_| {
                UdpSocket::bind("127.0.0.1:0")
                    .unwrap()
                    .local_addr()
                    .unwrap()
            })
            .collect();
        let net = NetworkConfig {
            loss,
            topology: Topology::Complete,
            seed: 11,
            ..NetworkConfig::default()
        };
        let mut relay = Relay::new(net, listen.clone()).unwrap();
        let entries = relay.external_ground().unwrap();
        let mut procs = Kill(Vec::new());
        for (k, addr) in listen.iter().enumerate() {
            let mut cmd = Command::new(&onboard);
            cmd.args(["--index", &k.to_string(), "--listen", &addr.to_string()])
                .args(["--ground", &relay.ground_of(k).unwrap().to_string()])
                .arg("--key")
                .arg(&key)
                .arg("--autopilot")
                .arg(format!("file:{}", dir.join(format!("ap{k}.mav")).display()))
                .arg("--report")
                .arg(dir.join(format!("drone{k}.json")))
                .args(["--max-runtime-s", "90"])
                .stdout(Stdio::null())
                .stderr(Stdio::null());
            for p in relay.peers_of(k).unwrap() {
                cmd.args(["--peer", &p.to_string()]);
            }
            procs.0.push(cmd.spawn().unwrap());
        }
        std::thread::sleep(Duration::from_millis(300));
        let mut fly = Command::new(&ground);
        fly.args(["fly", scenario.to_str().unwrap(), "--plan"])
            .arg(dir.join("plan/plan.json"))
            .arg("--key")
            .arg(&key)
            .args(["--launch", "--max-runtime-s", "80", "--report"])
            .arg(dir.join("fly.json"))
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        for e in &entries {
            fly.args(["--link", &format!("udp:{e}")]);
        }
        Flight {
            dir,
            relay,
            procs,
            fly,
        }
    }

    /// `ground fly`'s report as it stands.
    fn report(&self) -> Option<Value> {
        let text = std::fs::read_to_string(self.dir.join("fly.json")).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Drone k's own `--report`.
    fn drone(&self, k: usize) -> Value {
        let path = self.dir.join(format!("drone{k}.json"));
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }
}

#[test]
fn ground_fly_flies_onboard_processes_over_a_lossy_link() {
    let n = 4;
    let Flight {
        dir,
        mut relay,
        procs: _procs,
        mut fly,
    } = Flight::start("ground-fly", n, 0.1);
    let mut child = fly.spawn().unwrap();
    let t0 = Instant::now();
    let status = loop {
        relay.poll(t0.elapsed().as_micros() as u64);
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(100), "ground fly hung");
        std::thread::sleep(Duration::from_millis(1));
    };
    let log = stderr_of(&mut child);
    assert!(status.success(), "ground fly: {status}\n{log}");
    for phase in ["uplink", "negotiation", "launch", "flight"] {
        assert!(log.contains(phase), "no {phase} line:\n{log}");
    }
    let stats = relay.stats();
    assert!(stats.lost > 0, "the link lost nothing: {stats:?}");

    // The ground's report: every drone Finished, the same commit heard.
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fly.json")).unwrap()).unwrap();
    assert_eq!(report["outcome"], "flown");
    let drones = report["drones"].as_array().unwrap();
    assert_eq!(drones.len(), n);
    assert!(drones.iter().all(|d| d["state"] == "Finished"), "{report}");

    // Every drone committed the same intervals (its own report), and
    // streamed setpoints along its committed trajectory.
    let mut vectors = Vec::new();
    for (k, d) in drones.iter().enumerate() {
        let r: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("drone{k}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(
            r["plan_id"], report["plan_id"],
            "drone {k} flew another plan"
        );
        if let Some(c) = d["committed"].as_object() {
            assert_eq!(c["vector_crc"], r["vector_crc"], "drone {k}");
        }
        vectors.push((r["interval_codes"].clone(), r["vector_crc"].clone()));
        let w: Vec<[f64; 3]> = r["waypoints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| [0, 1, 2].map(|i| p[i].as_f64().unwrap()))
            .collect();
        let sp = setpoints(&dir.join(format!("ap{k}.mav")));
        let dur: f64 = r["intervals"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .sum();
        assert!(
            sp.len() as f64 >= dur * 15.0,
            "drone {k}: {} setpoints for a {dur:.1} s trajectory",
            sp.len()
        );
        // After the last waypoint the node brakes along its last segment:
        // the polyline goes on along it (far enough for any braking).
        let (a, b) = (w[w.len() - 2], w[w.len() - 1]);
        let dir = [0, 1, 2].map(|i| b[i] - a[i]);
        let len = dir.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut path = w.clone();
        path.push([0, 1, 2].map(|i| b[i] + dir[i] / len * 100.0));
        let off = sp
            .iter()
            .map(|&p| to_polyline(p, &path))
            .fold(0.0, f64::max);
        assert!(
            off < 0.5,
            "drone {k}: a setpoint {off:.2} m off its trajectory"
        );
        let passes = sp
            .iter()
            .map(|p| (0..3).map(|i| (p[i] - b[i]).powi(2)).sum::<f64>().sqrt())
            .fold(f64::INFINITY, f64::min);
        assert!(
            passes < 0.2,
            "drone {k} passes {passes:.3} m from its last waypoint"
        );
    }
    assert!(vectors.windows(2).all(|v| v[0] == v[1]), "{vectors:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A companion computer that dies in flight (issue #29): drone 2's
/// `onboard` process is killed (SIGKILL) 4 s after the launch. `ground
/// fly` declares it lost, lets the other three finish, sends no Abort to a
/// drone that has finished, and exits 13 naming it, without waiting for
/// `--max-runtime-s`.
#[test]
fn ground_fly_names_a_drone_whose_companion_died_and_lets_the_others_finish() {
    let n = 4;
    let dead = 2;
    let mut f = Flight::start("ground-fly-lost", n, 0.0);
    let mut child = f.fly.spawn().unwrap();
    let t0 = Instant::now();
    let mut killed_at = None;
    let mut launch_s = None;
    let status = loop {
        f.relay.poll(t0.elapsed().as_micros() as u64);
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        // The station's clock starts with the process, within milliseconds
        // of this loop's.
        if launch_s.is_none() {
            launch_s = f.report().and_then(|r| r["launch_s"].as_f64());
        }
        if killed_at.is_none() && launch_s.is_some_and(|l| t0.elapsed().as_secs_f64() >= l + 4.0) {
            f.procs.0[dead].kill().unwrap();
            f.procs.0[dead].wait().unwrap();
            killed_at = Some(t0.elapsed());
        }
        assert!(t0.elapsed() < Duration::from_secs(100), "ground fly hung");
        std::thread::sleep(Duration::from_millis(1));
    };
    let log = stderr_of(&mut child);
    assert!(killed_at.is_some(), "never launched:\n{log}");
    assert_eq!(status.code(), Some(13), "ground fly: {status}\n{log}");
    assert!(log.contains(&format!("drone {dead} not heard")), "{log}");
    assert!(log.contains("lost"), "{log}");
    assert!(
        t0.elapsed() < Duration::from_secs(60),
        "it waited for --max-runtime-s 80"
    );
    let report = f.report().expect("fly.json");
    assert_eq!(report["outcome"], "lost", "{report}");
    assert!(report["message"]
        .as_str()
        .unwrap()
        .contains(&format!("[{dead}]")));
    for (k, d) in report["drones"].as_array().unwrap().iter().enumerate() {
        assert_eq!(d["lost"], k == dead, "drone {k}: {d}");
        if k != dead {
            assert_eq!(d["state"], "Finished", "drone {k}: {d}");
        }
    }
    // The survivors' own reports: they finished and were never aborted.
    for k in (0..n).filter(|&k| k != dead) {
        let r = f.drone(k);
        assert_eq!(r["state"], "Finished", "drone {k}: {r}");
    }
    let _ = std::fs::remove_dir_all(&f.dir);
}

/// Ctrl-C aborts: against drones that never answer, SIGINT makes `ground
/// fly` send Abort and exit 10 naming it; bad arguments exit 2 first.
#[test]
fn ground_fly_aborts_on_ctrl_c_and_refuses_bad_links() {
    let ground = workspace_bin("ground");
    let (dir, scenario) = planned_corridor(&ground, "ground-fly-abort");
    let plan = dir.join("plan/plan.json");
    let fly = |links: &[String], extra: &[&str]| {
        let mut c = Command::new(&ground);
        c.args(["fly", scenario.to_str().unwrap(), "--plan"])
            .arg(&plan)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        for l in links {
            c.args(["--link", l]);
        }
        c
    };
    // Drones that hear but never answer.
    let deaf: Vec<UdpSocket> = (0..4)
        .map(|_| {
            let s = UdpSocket::bind("127.0.0.1:0").unwrap();
            s.set_nonblocking(true).unwrap();
            s
        })
        .collect();
    let silent: Vec<String> = deaf
        .iter()
        .map(|s| format!("udp:{}", s.local_addr().unwrap()))
        .collect();
    let report = dir.join("fly.json");
    let mut child = fly(
        &silent,
        &["--unsigned", "--report", report.to_str().unwrap()],
    )
    .spawn()
    .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "Ctrl-C did not end it"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let log = stderr_of(&mut child);
    assert_eq!(status.code(), Some(10), "{log}");
    assert!(log.contains("Ctrl-C"), "{log}");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["outcome"], "aborted");
    // Every drone was sent the Abort (after its uplink frames).
    for (k, s) in deaf.iter().enumerate() {
        let mut dec = protocol::Decoder::new();
        let mut buf = [0u8; 2048];
        let mut abort = false;
        while let Ok(n) = s.recv(&mut buf) {
            for f in dec.feed(&buf[..n]).flatten() {
                abort |= matches!(
                    f.message,
                    protocol::Message::Command(c) if c.action == protocol::CommandAction::Abort
                );
            }
        }
        assert!(abort, "drone {k} was not sent the Abort");
    }
    assert!(r["drones"]
        .as_array()
        .unwrap()
        .iter()
        .all(|d| d["last_heard_s"].is_null()));

    // Bad input: three links for four drones, a bad link, no key: exit 2.
    for (links, extra, want) in [
        (
            silent[..3].to_vec(),
            vec!["--unsigned"],
            "3 --link udp addresses for 4 drones",
        ),
        (
            vec!["tcp:1.2.3.4:5".into()],
            vec!["--unsigned"],
            "expected udp:HOST:PORT",
        ),
        (silent.clone(), vec![], "--key"),
    ] {
        let out = fly(&links, &extra).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{links:?}: {err}");
        assert!(err.contains(want), "{links:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
