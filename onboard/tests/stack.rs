//! Worst-case stack of the node's poll path, measured: the whole path (plan
//! reception at the maximum size, the QP solve, the negotiation start,
//! launch, setpoints) runs on a thread with a given stack size in a child
//! process; a stack overflow aborts the child. Bisection finds the smallest
//! size that works, to 4 KiB. No `unsafe`, no stack painting.
//!
//! `cargo test -p onboard --features std --test stack -- --nocapture` prints
//! the figure; add `--release` for the optimised one.
#![cfg(feature = "std")]

mod common;

use std::process::Command as Process;

use onboard::node::{Node, NodeConfig, QpPlanner, TrajectorySolver};
use onboard::qp::synthetic::{Scenario, Shape};
use onboard::qp::Settings;
use onboard::Instant;
use protocol::{Command, CommandAction, DroneMask, DroneState, Message, PlanUplink};

/// Stack the poll path may need on the host at the build's most waypoints:
/// 256 KiB optimised (measured 164 KiB at 512 waypoints), 512 KiB
/// unoptimised (424 KiB). The microcontroller's figure is measured on the
/// firmware image itself (docs/method.md: 31 KB painted).
const STACK_BUDGET_BYTES: usize = if cfg!(debug_assertions) {
    512 * 1024
} else {
    256 * 1024
};
const ENV: &str = "ONBOARD_STACK_PROBE_BYTES";

/// Waypoints of the probed plan: the build's most (64 embedded, 512
/// host), so the figure covers the largest plan this build accepts.
const PROBE_WAYPOINTS: usize = onboard::MAX_WAYPOINTS;

/// One drone, [`PROBE_WAYPOINTS`] waypoints, from plan to setpoints.
fn workload(node: &mut Node<QpPlanner>, uplink: &[Message]) -> DroneState {
    let mut t = 0u64;
    let launch = Message::Command(Command {
        plan_id: 11,
        targets: DroneMask::ALL,
        seq: 1,
        action: CommandAction::Launch,
        start_at: 0,
    });
    let mut setpoints = 0;
    node.poll(Instant::ZERO, uplink.iter(), &mut |_| {});
    while t < 5_000_000 && setpoints < 40 {
        t += 10_000;
        let inbox: &[Message] = if node.state() == DroneState::Ready {
            std::slice::from_ref(&launch)
        } else {
            &[]
        };
        node.poll(Instant::from_micros(t), inbox.iter(), &mut |o| {
            if matches!(
                o,
                onboard::Output::Autopilot(onboard::node::AutopilotOutput::Setpoint { .. })
            ) {
                setpoints += 1;
            }
        });
    }
    node.state()
}

fn inputs() -> (Box<Node<QpPlanner>>, Vec<Message>) {
    let mut shape = Shape::REFERENCE;
    shape.n = PROBE_WAYPOINTS;
    let sc = Scenario::with_shape(shape, &[[0.0, 0.0]], 1.0);
    let plan = common::plan_for(&sc, 0, 11);
    let up = PlanUplink::new(&plan, 1).unwrap();
    let msgs = up.to_send(None).map(|i| up.message(i).unwrap()).collect();
    let node = Box::new(
        Node::new(
            NodeConfig::new(1),
            QpPlanner::new(Settings::default()).unwrap(),
        )
        .unwrap(),
    );
    (node, msgs)
}

#[test]
fn stack_probe_child() {
    let Ok(bytes) = std::env::var(ENV) else {
        return; // only meaningful as a child of the test below
    };
    let bytes: usize = bytes.parse().unwrap();
    let (mut node, msgs) = inputs();
    if std::env::var(QP_ONLY).is_ok() {
        // Attribution: the QP build and solve alone.
        let mut shape = Shape::REFERENCE;
        shape.n = PROBE_WAYPOINTS;
        let sc = Scenario::with_shape(shape, &[[0.0, 0.0]], 1.0);
        // Everything large is boxed on the main thread: only the solve's
        // own frames land on the probed stack.
        let plan = Box::new(common::plan_for(&sc, 0, 11));
        let mut planner = Box::new(QpPlanner::new(Settings::default()).unwrap());
        let mut input = Box::new(QpPlanner::scratch());
        let ok = std::thread::Builder::new()
            .stack_size(bytes)
            .spawn(move || {
                let mut w = Box::new(onboard::timeline::Waypoints::EMPTY);
                planner.solve(&plan, &mut input, &mut w).is_ok()
            })
            .unwrap()
            .join()
            .unwrap();
        assert!(ok);
        return;
    }
    let state = std::thread::Builder::new()
        .stack_size(bytes)
        .spawn(move || workload(&mut node, &msgs))
        .unwrap()
        .join()
        .unwrap();
    assert_eq!(state, DroneState::Flying);
}

const QP_ONLY: &str = "ONBOARD_STACK_PROBE_QP_ONLY";

fn fits(bytes: usize) -> bool {
    fits_mode(bytes, false)
}

fn fits_mode(bytes: usize, qp_only: bool) -> bool {
    let mut cmd = Process::new(std::env::current_exe().unwrap());
    if qp_only {
        cmd.env(QP_ONLY, "1");
    }
    cmd.args(["--exact", "stack_probe_child", "--test-threads", "1"])
        .env(ENV, bytes.to_string())
        .output()
        .unwrap()
        .status
        .success()
}

fn smallest(fits: impl Fn(usize) -> bool) -> usize {
    // The workload itself must work with a generous stack.
    assert!(fits(8 << 20), "the workload fails even with 8 MiB");
    let (mut lo, mut hi) = (4 * 1024, 8 << 20); // lo fails (or untested), hi works
    while hi - lo > 4 * 1024 {
        let mid = (lo + hi) / 2 / 4096 * 4096;
        if fits(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

#[test]
fn poll_path_stack_is_bounded() {
    let hi = smallest(fits);
    let qp = smallest(|b| fits_mode(b, true));
    println!(
        "poll path needs {} KiB of stack, the QP build and solve alone {} KiB \
         ({} build; thread overhead included)",
        hi / 1024,
        qp / 1024,
        if cfg!(debug_assertions) {
            "unoptimised"
        } else {
            "optimised"
        }
    );
    assert!(hi <= STACK_BUDGET_BYTES, "needs {hi} B of stack");
}
