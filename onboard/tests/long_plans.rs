//! Plans up to the build's most waypoints reach Ready (the node solves,
//! sets up its timeline and starts negotiating), in both profiles' sizes
//! that the build holds. Interval and waypoint counts were once a u8, so
//! every plan over 256 waypoints failed with "interval count out of range".
#![cfg(feature = "std")]

mod common;

use onboard::node::{Node, NodeConfig, QpPlanner};
use onboard::qp::synthetic::{Scenario, Shape};
use onboard::qp::Settings;
use onboard::{Instant, MAX_WAYPOINTS};
use protocol::{DroneState, PlanUplink};

#[test]
fn plans_up_to_the_capacity_reach_ready() {
    let sizes = [64, 120, 250, 257, 400, MAX_WAYPOINTS];
    for n in sizes.into_iter().filter(|&n| n <= MAX_WAYPOINTS) {
        let shape = Shape {
            n,
            ..Shape::REFERENCE
        };
        let sc = Scenario::with_shape(shape, &[[0.0, 0.0]], 1.0);
        let plan = common::plan_for(&sc, 0, 11);
        let up = PlanUplink::new(&plan, 1).unwrap();
        let msgs: Vec<_> = up.to_send(None).map(|i| up.message(i).unwrap()).collect();
        let mut node = Box::new(
            Node::new(
                NodeConfig::new(1),
                QpPlanner::new(Settings::default()).unwrap(),
            )
            .unwrap(),
        );
        node.poll(Instant::ZERO, msgs.iter(), &mut |_| {});
        let mut t = 0;
        while t < 2_000_000 && node.state() != DroneState::Ready {
            t += 10_000;
            node.poll(Instant::from_micros(t), [].iter(), &mut |_| {});
        }
        let state = node.state();
        let why = match state {
            DroneState::Error { code } => onboard::node::error_code::describe(code).to_string(),
            _ => String::new(),
        };
        // One drone alone agrees with itself: Ready, holding its commit.
        assert_eq!(state, DroneState::Ready, "{n} waypoints: {why}");
        let timeline = node.timeline().expect("a committed timeline");
        assert_eq!(timeline.intervals.len(), n - 1, "{n} waypoints");
        assert_eq!(timeline.waypoints.len(), n, "{n} waypoints");
    }
}
