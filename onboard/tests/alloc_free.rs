//! A counting global allocator proves that the node's whole `poll` path
//! allocates nothing: plan reception (uplink through the protocol), the QP
//! solve, the negotiation between drones, launch and setpoint generation,
//! and the MAVLink encoding of the setpoints.
#![cfg(feature = "std")]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::plan_for;
use onboard::mavlink_out::{MavlinkEncoder, MAVLINK_MAX_FRAME};
use onboard::node::{AutopilotOutput, Destination, Node, NodeConfig, Output, QpPlanner};
use onboard::qp::synthetic::Scenario;
use onboard::qp::Settings;
use onboard::{Duration, Instant};
use protocol::{Command, CommandAction, DroneMask, DroneState, Message, PlanUplink};

struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            COUNT.with(|n| n.set(n.get() + 1));
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            COUNT.with(|n| n.set(n.get() + 1));
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

fn counted<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = COUNT.with(|n| n.get());
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, COUNT.with(|n| n.get()) - before)
}

#[test]
fn poll_path_allocates_nothing() {
    let sc = Scenario::reference();
    let n = sc.n_drones();
    let plans: Vec<_> = (0..n).map(|k| plan_for(&sc, k, 5)).collect();
    let mut nodes: Vec<Box<Node<QpPlanner>>> = (0..n)
        .map(|k| {
            Box::new(
                Node::new(
                    NodeConfig::new(k as u8 + 1),
                    QpPlanner::new(Settings::default()).unwrap(),
                )
                .unwrap(),
            )
        })
        .collect();
    // Every queue is allocated up front; pushing within capacity does not allocate.
    let mut inbox: Vec<Vec<Message>> = (0..n).map(|_| Vec::with_capacity(4096)).collect();
    let mut next_inbox: Vec<Vec<Message>> = (0..n).map(|_| Vec::with_capacity(4096)).collect();
    for (k, p) in plans.iter().enumerate() {
        let up = PlanUplink::new(p, k as u8 + 1).unwrap();
        for i in up.to_send(None) {
            inbox[k].push(up.message(i).unwrap());
        }
    }
    let mut mav = MavlinkEncoder::new(1);
    let mut frame = [0u8; MAVLINK_MAX_FRAME];
    let mut total = 0u64;
    let mut setpoints = 0u32;
    let mut launched = false;
    let mut t = 0u64;
    while t < 20_000_000 {
        let now = Instant::from_micros(t);
        if !launched && nodes.iter().all(|d| d.state() == DroneState::Ready) {
            launched = true;
            let c = Message::Command(Command {
                plan_id: 5,
                targets: DroneMask::ALL,
                seq: 1,
                action: CommandAction::Launch,
                start_at: 0,
            });
            for q in inbox.iter_mut() {
                q.push(c.clone());
            }
        }
        for k in 0..n {
            let (node_k, rest) = (&mut nodes[k], &mut next_inbox);
            let ((), allocs) = counted(|| {
                node_k.poll(now, inbox[k].iter(), &mut |out| match out {
                    Output::Radio {
                        to: Destination::Peers | Destination::Everyone,
                        message,
                    } => {
                        for (j, q) in rest.iter_mut().enumerate() {
                            if j != k && q.len() < q.capacity() {
                                q.push(message.clone());
                            }
                        }
                    }
                    Output::Autopilot(AutopilotOutput::Setpoint { ned, .. }) => {
                        setpoints += 1;
                        let _ = mav.setpoint(&ned, &mut frame);
                    }
                    _ => {}
                });
            });
            total += allocs;
            inbox[k].clear();
        }
        std::mem::swap(&mut inbox, &mut next_inbox);
        t += Duration::from_millis(10).micros();
        if launched && setpoints > 200 {
            break;
        }
    }
    assert!(
        launched,
        "drones never got Ready: {:?}",
        nodes.iter().map(|d| d.state()).collect::<Vec<_>>()
    );
    assert!(setpoints > 200, "only {setpoints} setpoints");
    assert_eq!(total, 0, "the poll path allocated {total} times");
}
