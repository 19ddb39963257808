//! A restarted `onboard` process takes nothing recorded before it died.
//!
//! The test is the ground: it signs drone 0's plan of the paper corridor
//! and sends it to a real `onboard` process, recording the bytes. The
//! process is killed (SIGKILL) and started again with the same
//! `--state-file`; the recording, replayed to it, is refused frame by frame
//! and its plan never taken. A fresh plan signed after the reservation has
//! passed is taken, so the drone is not deaf. The control: a process
//! started without the state file takes the same recording, which is the
//! 60 s window the state file closes.

use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use ground::milp::MilpOptions;
use ground::station::{GROUND_COMPID, GROUND_SYSID};
use onboard::host::{NodeReportFile, RESERVE_AHEAD};
use protocol::uplink::PlanUplink;
use protocol::{DronePlan, Encoder, SigningKey, Timestamp, MAX_FRAME_LEN};
use tests::workspace_bin;

const KEY: [u8; 32] = [0x5a; 32];

struct Onboard {
    child: Child,
    port: u16,
    report: PathBuf,
}

impl Drop for Onboard {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Starts drone 0 with the key, and `state` as its `--state-file` if any;
/// returns once it listens.
fn start(dir: &Path, name: &str, state: Option<&Path>, runtime_s: f64) -> Onboard {
    let port = free_port();
    let report = dir.join(format!("{name}.json"));
    let log = dir.join(format!("{name}.log"));
    let mut cmd = Command::new(workspace_bin("onboard"));
    cmd.args(["--index", "0", "--listen", &format!("127.0.0.1:{port}")])
        .arg("--key")
        .arg(dir.join("key.hex"))
        .arg("--report")
        .arg(&report)
        .args(["--max-runtime-s", &runtime_s.to_string()])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap());
    if let Some(s) = state {
        cmd.arg("--state-file").arg(s);
    }
    let child = cmd.spawn().expect("onboard starts");
    let started = Instant::now();
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("listening on")
    {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "{name} never listened: {}",
            std::fs::read_to_string(&log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    Onboard {
        child,
        port,
        report,
    }
}

fn report(path: &Path) -> Option<NodeReportFile> {
    NodeReportFile::from_json(&std::fs::read_to_string(path).ok()?).ok()
}

/// The plan's frames, signed now by the ground.
fn signed_plan(plan: &DronePlan) -> Vec<Vec<u8>> {
    let uplink = PlanUplink::new(plan, 1).unwrap();
    let mut enc = Encoder::with_signing(GROUND_SYSID, GROUND_COMPID, SigningKey::new(KEY), 0);
    (0..uplink.message_count())
        .map(|i| {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let n = enc
                .encode(&uplink.message(i).unwrap(), Timestamp::now(), &mut buf)
                .unwrap();
            buf[..n].to_vec()
        })
        .collect()
}

fn send(ground: &UdpSocket, to: u16, frames: &[Vec<u8>]) {
    for f in frames {
        ground.send_to(f, ("127.0.0.1", to)).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Waits for the process to exit on its own (`--max-runtime-s`) and reads
/// its last report.
fn finish(mut o: Onboard) -> NodeReportFile {
    let status = o.child.wait().unwrap();
    assert!(status.success(), "onboard exited with {status}");
    report(&o.report).expect("a final report")
}

/// A fresh directory for this test with the key in `key.hex`.
fn keyed_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hex: String = KEY.iter().map(|b| format!("{b:02x}")).collect();
    std::fs::write(dir.join("key.hex"), hex).unwrap();
    dir
}

#[test]
fn a_restarted_drone_refuses_a_replayed_plan_with_its_state_file_and_takes_a_fresh_one() {
    let dir = keyed_dir("replay-restart");
    let state = dir.join("drone0.state");
    let _ = std::fs::remove_file(&state);

    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-corridor.toml");
    let planned = ground::pipeline::plan_file(&scenario, &MilpOptions::default()).unwrap();
    let mut plans = planned.drone_plans().unwrap();
    let mut plan = plans.swap_remove(0);
    plan.plan_id = 1_000;
    let ground = UdpSocket::bind("127.0.0.1:0").unwrap();

    // First life: the plan is taken, and the bytes are recorded.
    let recorded = signed_plan(&plan);
    let first = start(&dir, "first", Some(&state), 60.0);
    send(&ground, first.port, &recorded);
    let t = Instant::now();
    while report(&first.report).is_none_or(|r| r.plan_id != 1_000) {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the first life never took the plan"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(first); // SIGKILL: no clean exit, no last write
    assert!(
        state.is_file(),
        "the reservation was written before the kill"
    );

    // Second life, same state file: the recording is refused; a plan signed
    // once the old life's reservation has passed is taken.
    let second = start(
        &dir,
        "second",
        Some(&state),
        2.0 + RESERVE_AHEAD.as_secs_f64(),
    );
    let second_start = Instant::now();
    send(&ground, second.port, &recorded);
    std::thread::sleep(
        (RESERVE_AHEAD + Duration::from_millis(300)).saturating_sub(second_start.elapsed()),
    );
    plan.plan_id = 1_001;
    let fresh = signed_plan(&plan);
    send(&ground, second.port, &fresh);
    let r = finish(second);
    assert_eq!(r.plan_id, 1_001, "the fresh plan is taken: {r:?}");
    assert_eq!(
        r.radio_frames_in as usize,
        fresh.len(),
        "only the fresh frames are accepted, none of the {} replayed: {r:?}",
        recorded.len()
    );
    assert!(
        r.radio_rejected_in as usize >= recorded.len(),
        "every replayed frame is refused: {r:?}"
    );

    // The control: no state file, the same recording is taken (it is less
    // than 60 s old), so the refusal above is the state file's doing.
    let control = start(&dir, "control", None, 1.5);
    send(&ground, control.port, &recorded);
    let r = finish(control);
    assert_eq!(
        r.plan_id, 1_000,
        "without a state file the replay is taken: {r:?}"
    );
    assert_eq!(r.radio_frames_in as usize, recorded.len());
}

#[test]
fn a_damaged_state_file_is_refused_with_exit_2_naming_it() {
    let dir = keyed_dir("replay-damaged");
    let state = dir.join("bad.state");
    std::fs::write(&state, "replay_floor_ticks = soon\n").unwrap();
    let out = Command::new(workspace_bin("onboard"))
        .args([
            "--index",
            "0",
            "--listen",
            "127.0.0.1:0",
            "--max-runtime-s",
            "1",
        ])
        .arg("--key")
        .arg(dir.join("key.hex"))
        .arg("--state-file")
        .arg(&state)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad.state") && err.contains("replay_floor_ticks"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&state).unwrap(),
        "replay_floor_ticks = soon\n",
        "a refused file is left as it was"
    );
}
