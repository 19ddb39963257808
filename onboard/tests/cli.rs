//! The `onboard` binary: bad arguments and keys fail cleanly; a real
//! process receives a plan over UDP on loopback, reports Ready, launches on
//! command and streams MAVLink setpoints that the `mavlink` crate decodes.
#![cfg(feature = "std")]

mod common;

use std::net::UdpSocket;
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{MavFrame, MavMessage};
use mavlink::{MavlinkReader, MavlinkVersion};
use onboard::qp::synthetic::{Scenario, Shape};
use protocol::{
    AckStatus, Command, CommandAction, Decoder, DroneMask, DroneState, Encoder, Message,
    PlanUplink, SigningKey, Timestamp, MAX_FRAME_LEN,
};

const BIN: &str = env!("CARGO_BIN_EXE_onboard");

fn run(args: &[&str]) -> (i32, String) {
    let out = Process::new(BIN)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_arguments_and_keys_fail_with_a_message() {
    let dir = std::env::temp_dir().join(format!("onboard-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let short = dir.join("short.key");
    std::fs::write(&short, b"0123").unwrap();
    let short = short.to_str().unwrap();
    let missing = dir.join("missing.key");
    let missing = missing.to_str().unwrap();
    // The first index past this build's capacity.
    let too_far = onboard::MAX_DRONES.to_string();
    let too_far = too_far.as_str();
    let cases: &[(&[&str], &str)] = &[
        (&["--listen", "127.0.0.1:0", "--unsigned"], "--index"),
        (&["--index", "0", "--listen", "127.0.0.1:0"], "--key"),
        (
            &["--index", "0", "--listen", "127.0.0.1:0", "--key", short],
            "32 raw bytes or 64 hex",
        ),
        (
            &["--index", "0", "--listen", "127.0.0.1:0", "--key", missing],
            "cannot read key file",
        ),
        (
            &["--index", "0", "--listen", "nowhere", "--unsigned"],
            "--listen",
        ),
        (
            &[
                "--index",
                "0",
                "--listen",
                "127.0.0.1:0",
                "--unsigned",
                "--autopilot",
                "udp:x",
            ],
            "autopilot",
        ),
        (
            &[
                "--index",
                "0",
                "--listen",
                "127.0.0.1:0",
                "--unsigned",
                "--setpoint-rate",
                "1",
            ],
            "setpoint rate",
        ),
        (
            &["--index", too_far, "--listen", "127.0.0.1:0", "--unsigned"],
            "--index must be below",
        ),
        (
            &[
                "--index",
                "0",
                "--listen",
                "127.0.0.1:0",
                "--unsigned",
                "--origin",
                "1,2",
            ],
            "three",
        ),
    ];
    for (args, needle) in cases {
        let (code, err) = run(args);
        assert_ne!(code, 0, "{args:?} should fail");
        assert_ne!(code, -1, "{args:?} died from a signal");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(
            err.contains(needle),
            "{args:?}: expected {needle:?} in {err}"
        );
    }
    let (code, err) = run(&[
        "--index",
        "0",
        "--listen",
        "127.0.0.1:0",
        "--unsigned",
        "--max-runtime-s",
        "0.2",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("listening on"));
}

#[test]
fn process_receives_plan_and_streams_setpoints_over_udp() {
    let key = [0x33u8; 32];
    let dir = std::env::temp_dir().join(format!("onboard-e2e-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let key_path = dir.join("key.hex");
    std::fs::write(
        &key_path,
        key.iter().map(|b| format!("{b:02x}")).collect::<String>() + "\n",
    )
    .unwrap();

    let ground = UdpSocket::bind("127.0.0.1:0").unwrap();
    ground
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let autopilot = UdpSocket::bind("127.0.0.1:0").unwrap();
    autopilot
        .set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let drone_port = {
        let s = UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap().port()
    };
    let drone_addr = format!("127.0.0.1:{drone_port}");
    let mut child = Process::new(BIN)
        .args([
            "--index",
            "0",
            "--listen",
            &drone_addr,
            "--ground",
            &ground.local_addr().unwrap().to_string(),
            "--autopilot",
            &format!("udpout:{}", autopilot.local_addr().unwrap()),
            "--key",
            key_path.to_str().unwrap(),
            "--setpoint-rate",
            "25",
            "--max-runtime-s",
            "30",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    let mut shape = Shape::REFERENCE;
    shape.n = 20;
    let sc = Scenario::with_shape(shape, &[[0.0, 0.0]], 1.0);
    let plan = common::plan_for(&sc, 0, 9);
    let uplink = PlanUplink::new(&plan, 1).unwrap();
    let mut enc = Encoder::with_signing(255, 190, SigningKey::new(key), 0);
    let mut dec = Decoder::with_key(SigningKey::new(key));
    let mut ack = None;
    let mut state = DroneState::Idle;
    let mut launched = false;
    let mut setpoints = 0;
    let mut heartbeats = 0;
    let mut buf = [0u8; 2 * MAX_FRAME_LEN];
    let t0 = Instant::now();
    let mut last_send = t0 - Duration::from_secs(1);
    while t0.elapsed() < Duration::from_secs(25) && setpoints < 50 {
        if last_send.elapsed() > Duration::from_millis(300) {
            last_send = Instant::now();
            let mut out = [0u8; MAX_FRAME_LEN];
            let msgs: Vec<Message> = if state == DroneState::Ready || launched {
                launched = true;
                vec![Message::Command(Command {
                    plan_id: 9,
                    targets: DroneMask::ALL,
                    seq: 1,
                    action: CommandAction::Launch,
                    start_at: 0,
                })]
            } else {
                uplink
                    .to_send(ack.as_ref())
                    .map(|i| uplink.message(i).unwrap())
                    .collect()
            };
            for m in msgs {
                let n = enc.encode(&m, Timestamp::now(), &mut out).unwrap();
                ground.send_to(&out[..n], &drone_addr).unwrap();
            }
        }
        if let Ok((n, _)) = ground.recv_from(&mut buf) {
            dec.set_time(Timestamp::now());
            for f in dec.feed(&buf[..n]).flatten() {
                match f.message {
                    Message::PlanAck(a) => ack = Some(a),
                    Message::Heartbeat(h) => state = h.state,
                    _ => {}
                }
            }
        }
        if let Ok((n, _)) = autopilot.recv_from(&mut buf) {
            match MavlinkReader::new(&buf[..n]).read_message::<MavMessage>(MavlinkVersion::V2) {
                Ok((h, MavMessage::SET_POSITION_TARGET_LOCAL_NED(d))) => {
                    assert_eq!(h.system_id, 1);
                    assert_eq!(d.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
                    assert_eq!(d.type_mask.bits(), 0x0800);
                    if launched {
                        setpoints += 1;
                    }
                }
                Ok((_, MavMessage::HEARTBEAT(_))) => heartbeats += 1,
                other => panic!("unexpected autopilot bytes: {other:?}"),
            }
        }
    }
    let _ = child.kill();
    let out = child.wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert!(
        ack.is_some_and(|a| a.status == AckStatus::Complete),
        "ack {ack:?}\n{log}"
    );
    assert!(launched, "never Ready (last {state:?})\n{log}");
    assert!(setpoints >= 50, "{setpoints} setpoints\n{log}");
    assert!(heartbeats >= 1, "no companion heartbeat");
    assert!(
        log.contains("Negotiating -> Ready"),
        "state changes are logged:\n{log}"
    );
}
