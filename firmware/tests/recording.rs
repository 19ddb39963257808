//! The image's input, `data/paper-corridor.replay`, and what it must do.
//!
//! `record` (ignored: it runs the ground pipeline with HiGHS and rewrites
//! the file) plans `scenarios/paper-corridor.toml` with
//! `ground::pipeline::plan_file`, uplinks each drone's plan as signed
//! frames with `protocol::PlanUplink`, and steps four drones' [`Session`]s
//! in lock step (every frame a drone sends reaches every other drone one
//! tick later) until all are Ready, launches them and lets them fly 1 s.
//! What drone 0 received, in order, is the session part of the script; a
//! sequence of corrupted frames follows. Re-record with
//!
//! ```sh
//! cargo test --release -p firmware --test recording -- --ignored record
//! ```
//!
//! The other tests replay the committed file on the host, as
//! `.ci/qemu-onboard` does on the image.
#![cfg(not(target_os = "none"))]

use std::fmt::Write as _;
use std::path::Path;

use firmware::replay::run;
use firmware::script::{record_header, script_header, Script, BAD_INPUT};
use firmware::session::{timestamp, Event, Fnv, Session, KEY};
use onboard::node::Destination;
use protocol::{
    Command, CommandAction, DroneMask, DroneState, Encoder, Heartbeat, Message, PlanUplink,
    SigningKey, MAX_FRAME_LEN,
};

const TICK_US: u32 = 10_000;
/// Ticks flown after the launch.
const FLIGHT_TICKS: u32 = 100;
/// Give up if the swarm is not Ready by then (60 s).
const MAX_TICKS: u32 = 6_000;
const GROUND_SYSID: u8 = 255;
const GROUND_COMPID: u8 = 190;

fn script_path() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("data/paper-corridor.replay")
}

fn frame(enc: &mut Encoder, msg: &Message, now_us: u64) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let len = enc
        .encode(msg, timestamp(now_us), &mut buf)
        .expect("encodes");
    buf[..len].to_vec()
}

struct Recording {
    script: Vec<u8>,
    /// FNV of every frame drone 0 sent during the session.
    drone0_radio: Fnv,
}

fn record_session() -> Recording {
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-corridor.toml");
    let planned = ground::pipeline::plan_file(&scenario, &Default::default()).expect("plans");
    let plans = planned.drone_plans().expect("drone plans");
    let n = plans.len();
    let mut drones: Vec<Box<Session>> = (0..n).map(|k| Box::new(Session::new(k as u8))).collect();
    let mut ground = Encoder::with_signing(GROUND_SYSID, GROUND_COMPID, SigningKey::new(KEY), 0);

    // Frames arriving at the current tick, per drone.
    let mut arriving: Vec<Vec<Vec<u8>>> = vec![Vec::new(); n];
    for (k, plan) in plans.iter().enumerate() {
        let up = PlanUplink::new(plan, k as u8 + 1).expect("valid plan");
        for i in up.to_send(None) {
            let m = up.message(i).expect("in range");
            arriving[k].push(frame(&mut ground, &m, 0));
        }
    }
    let mut records: Vec<(u32, Vec<u8>)> = Vec::new();
    let mut drone0_radio = Fnv::default();
    let mut ready = vec![false; n];
    let mut launched_at = None;
    let mut tick = 0u32;
    let end = loop {
        assert!(
            tick < MAX_TICKS,
            "the swarm is not Ready after {tick} ticks"
        );
        if launched_at.is_some_and(|t| tick >= t + FLIGHT_TICKS) {
            break tick;
        }
        let now_us = u64::from(tick) * u64::from(TICK_US);
        if launched_at.is_none() && ready.iter().all(|&r| r) {
            let launch = Message::Command(Command {
                plan_id: 0,
                targets: DroneMask::ALL,
                seq: 1,
                action: CommandAction::Launch,
                start_at: Command::AT_ONCE,
            });
            let f = frame(&mut ground, &launch, now_us);
            arriving.iter_mut().for_each(|a| a.push(f.clone()));
            launched_at = Some(tick);
        }
        let mut next: Vec<Vec<Vec<u8>>> = vec![Vec::new(); n];
        for k in 0..n {
            let frames = std::mem::take(&mut arriving[k]);
            if k == 0 {
                records.extend(frames.iter().map(|f| (tick, f.clone())));
            }
            let mut on = |e: Event<'_>| match e {
                Event::Radio { to, frame } => {
                    if k == 0 {
                        drone0_radio.bytes(frame);
                    }
                    if matches!(to, Destination::Peers | Destination::Everyone) {
                        for (j, inbox) in next.iter_mut().enumerate() {
                            if j != k {
                                inbox.push(frame.to_vec());
                            }
                        }
                    }
                }
                Event::State { to, .. } => ready[k] = to == DroneState::Ready,
                Event::Setpoint(_) => {}
            };
            if frames.is_empty() {
                drones[k].step(now_us, &[], &mut on);
            }
            for f in &frames {
                drones[k].step(now_us, f, &mut on);
            }
        }
        arriving = next;
        tick += 1;
    };
    for (k, d) in drones.iter().enumerate() {
        assert_eq!(d.node.state(), DroneState::Flying, "drone {k}");
    }

    let mut script = script_header(TICK_US, end).to_vec();
    for (tick, f) in &records {
        script.extend_from_slice(&record_header(*tick, f.len() as u16));
        script.extend_from_slice(f);
    }
    let first_plan_frame = records[0].1.clone();
    for (label, bytes) in bad_input(
        &mut ground,
        u64::from(end) * u64::from(TICK_US),
        first_plan_frame,
    ) {
        script.extend_from_slice(&record_header(BAD_INPUT, bytes.len() as u16 + 1));
        script.push(label);
        script.extend_from_slice(&bytes);
    }
    Recording {
        script,
        drone0_radio,
    }
}

/// Corrupted sequences, each fed on its own tick after the session. The
/// valid frames among them are ground heartbeats, which the node takes in
/// and ignores.
fn bad_input(ground: &mut Encoder, at_us: u64, first_plan_frame: Vec<u8>) -> Vec<(u8, Vec<u8>)> {
    let hb = Message::Heartbeat(Heartbeat {
        state: DroneState::Idle,
        plan_id: 0,
        drone_index: Heartbeat::NO_INDEX,
        round: 0,
        uptime_ms: 0,
    });
    let a = frame(ground, &hb, at_us);
    let b = frame(ground, &hb, at_us);
    let c = frame(ground, &hb, at_us);
    let d = frame(ground, &hb, at_us);
    let mut truncated_then_valid = a[..a.len() / 2].to_vec();
    truncated_then_valid.extend_from_slice(&b);
    let mut bad_crc = c;
    bad_crc[12] ^= 0x01; // a payload byte: the CRC no longer matches
    let mut bad_signature = d;
    *bad_signature.last_mut().expect("signed frame") ^= 0x80;
    let mut unsigned = Encoder::new(GROUND_SYSID, GROUND_COMPID);
    let mut other_key = Encoder::with_signing(GROUND_SYSID, 191, SigningKey::new([0xA5; 32]), 0);
    vec![
        (b'T', truncated_then_valid),
        (b'C', bad_crc),
        (b'S', bad_signature),
        (b'R', b),
        (b'P', first_plan_frame),
        (b'U', frame(&mut unsigned, &hb, at_us)),
        (b'K', frame(&mut other_key, &hb, at_us)),
    ]
}

fn replay_report(script: &[u8]) -> String {
    let script = Script::parse(script).expect("the script parses");
    let mut session = Box::new(Session::new(0));
    let mut resolve = Box::new(firmware::resolve::Resolve::new());
    let mut out = String::new();
    run(&mut session, &mut resolve, &script, &mut out, None).expect("writes to a String");
    out
}

#[test]
#[ignore = "runs the ground pipeline and rewrites data/paper-corridor.replay"]
fn record() {
    let rec = record_session();
    std::fs::write(script_path(), &rec.script).expect("writes the script");
    // The replay of drone 0 is the recorded run: it sends the same bytes.
    let report = replay_report(&rec.script);
    let radio = format!("fnv {}\n", rec.drone0_radio);
    assert!(
        report
            .lines()
            .any(|l| l.starts_with("setpoints ") && l.ends_with(radio.trim_end())),
        "{report}"
    );
    println!("{report}");
}

fn committed_report() -> String {
    let bytes = std::fs::read(script_path()).expect("the committed recording");
    replay_report(&bytes)
}

fn line<'r>(report: &'r str, prefix: &str) -> &'r str {
    report
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no line {prefix:?} in\n{report}"))
}

#[test]
fn replay_solves_negotiates_launches_and_streams() {
    let report = committed_report();
    let mut states = String::new();
    for l in report.lines().filter(|l| l.starts_with("t ")) {
        writeln!(states, "{}", l.split(": ").nth(1).unwrap_or("")).unwrap();
    }
    assert_eq!(
        states,
        "Idle -> PlanIncomplete\nPlanIncomplete -> Planning\nPlanning -> Negotiating\n\
         Negotiating -> Ready\nReady -> Flying\n",
        "{report}"
    );
    assert!(
        line(&report, "qp: ").starts_with("qp: status solved,"),
        "{report}"
    );
    assert!(line(&report, "first 20 setpoints").starts_with("first 20 setpoints: fnv"));
    assert!(line(&report, "link: ").contains("rejected 0 "), "{report}");
}

#[test]
fn replay_rejects_and_counts_bad_input() {
    let report = committed_report();
    let cases = [
        ('T', "accepted 1, rejected 1, last error Some(BadCrc"),
        ('C', "accepted 0, rejected 1, last error Some(BadCrc"),
        ('S', "accepted 0, rejected 1, last error Some(BadSignature"),
        ('R', "accepted 0, rejected 1, last error Some(Replay"),
        ('P', "accepted 0, rejected 1, last error Some(Replay"),
        ('U', "accepted 0, rejected 1, last error Some(Unsigned"),
        ('K', "accepted 0, rejected 1, last error Some(BadSignature"),
    ];
    for (label, expect) in cases {
        let l = line(&report, &format!("bad input {label}:"));
        assert!(l.contains(expect), "{l}\n{report}");
    }
    assert_eq!(
        line(&report, "after bad input"),
        "after bad input: state Flying, messages in +1"
    );
}
