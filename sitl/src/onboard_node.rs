//! The real onboard node (`onboard::OnboardNode`, the code a drone flies)
//! behind the harness's poll interface ([`crate::drone`]). Bytes ↔ messages through `onboard::node::Link` (the
//! protocol's signed encoder and decoder); the node's autopilot numbers are
//! framed as MAVLink 2 with the `mavlink` crate (the host build's encoder is
//! in `onboard::host`, which talks to sockets; here the bytes go to the
//! simulated autopilot).

use std::time::Instant as WallClock;

use onboard::host::{AutopilotListener, AutopilotReport};
use onboard::mavlink_out::{MavlinkEncoder, MAVLINK_MAX_FRAME};
use onboard::node::{AutopilotOutput, Link, QpPlanner};
use onboard::qp::Settings;
use onboard::{Duration, Instant, NodeConfig as OnboardConfig, OnboardNode, Output as NodeOutput};
use protocol::{DroneState, Message, Timestamp, MAX_FRAME_LEN};

use crate::drone::{Input, NodeConfig, NodeReport, NodeState, Output, QpReport};
use crate::trajectory::Trajectory;

/// Where a radio frame goes.
pub use onboard::node::Destination as RadioDestination;

/// One drone running `onboard::OnboardNode`.
pub struct OnboardAdapter {
    cfg: NodeConfig,
    /// Boxed: in the host capacity profile the node is ~0.5 MB, too big
    /// to move through a drone thread's stack.
    node: Box<OnboardNode>,
    link: Link,
    mavlink: MavlinkEncoder,
    report: NodeReport,
    last_state: DroneState,
    planning_ms: f64,
    neg_bytes: u64,
    neg_frames: u64,
    lands: u64,
    /// Shared-clock time of the last poll, s.
    last_poll_s: f64,
    /// The autopilot's bytes, parsed by the `mavlink` crate as a companion would.
    from_autopilot: AutopilotListener,
}

fn error_text(code: u16) -> String {
    let s = onboard::node::error_code::describe(code);
    format!("onboard error 0x{code:04x}: {s}; holding at the start")
}

impl OnboardAdapter {
    /// A drone in `Idle`.
    pub fn new(cfg: NodeConfig) -> Result<OnboardAdapter, String> {
        let mut oc = OnboardConfig::new(cfg.sysid);
        oc.expected_index = Some(cfg.sysid - 1);
        oc.setpoint_rate_hz = cfg.setpoint_hz.round() as u16;
        oc.heartbeat_period = Duration::from_micros((cfg.heartbeat_s * 1e6) as u64);
        // Instant::ZERO is shared-clock time 0, whose signing time is
        // `clock_base_ticks`: the swarm clock of a Launch's `start_at`.
        oc.swarm_clock_at_zero = cfg.clock_base_ticks * 10;
        let solver = QpPlanner::new(Settings::default()).map_err(|e| format!("{e:?}"))?;
        let node = Box::new(OnboardNode::new(oc, solver).map_err(|e| e.to_string())?);
        let link = Link::new(cfg.sysid, Some(cfg.key.clone()));
        let mavlink = MavlinkEncoder::new(cfg.sysid);
        Ok(OnboardAdapter {
            cfg,
            node,
            link,
            mavlink,
            report: NodeReport::waiting(),
            last_state: DroneState::Idle,
            planning_ms: 0.0,
            neg_bytes: 0,
            neg_frames: 0,
            lands: 0,
            last_poll_s: 0.0,
            from_autopilot: AutopilotListener::default(),
        })
    }

    /// The latest report.
    pub fn report(&self) -> &NodeReport {
        &self.report
    }

    fn stamp(&self, now: f64) -> Timestamp {
        Timestamp::from_ticks(self.cfg.clock_base_ticks + (now.max(0.0) * 1e5) as u64)
    }

    /// One poll of the node at shared-clock time `now`.
    pub fn poll(&mut self, now: f64, inbox: Vec<Input>, out: &mut Vec<Output>) {
        let ts = self.stamp(now);
        self.link.set_time(ts);
        let mut msgs: Vec<Message> = Vec::new();
        let at = Instant::from_micros((now * 1e6).round() as u64);
        for i in inbox {
            match i {
                Input::Radio(bytes) => self.link.receive(&bytes, |f| msgs.push(f.message)),
                Input::Autopilot(bytes) => self.hear_autopilot(at, &bytes),
            }
        }
        let before = self.node.state();
        let t0 = WallClock::now();
        let link = &mut self.link;
        let mavlink = &mut self.mavlink;
        let (mut neg_bytes, mut neg_frames, mut lands) = (0u64, 0u64, 0u64);
        let (mut deviations, mut holds) = (0u32, 0u32);
        let mut outbox = |o: NodeOutput<'_>| match o {
            NodeOutput::Radio { message, .. } => {
                let mut frame = [0u8; MAX_FRAME_LEN];
                if let Ok(n) = link.encode(message, ts, &mut frame) {
                    let negotiation = matches!(
                        message,
                        Message::Proposal(_) | Message::ProposalAck(_) | Message::Commit(_)
                    );
                    if negotiation {
                        neg_bytes += n as u64;
                        neg_frames += 1;
                    }
                    out.push(Output::Radio(frame[..n].to_vec()));
                }
            }
            // The companion's own encoder: the simulated autopilot parses
            // exactly the bytes a real one would receive.
            NodeOutput::Autopilot(AutopilotOutput::Setpoint { ned, .. }) => {
                let mut frame = [0u8; MAVLINK_MAX_FRAME];
                let n = mavlink.setpoint(&ned, &mut frame);
                out.push(Output::Autopilot(frame[..n].to_vec()));
            }
            NodeOutput::Autopilot(AutopilotOutput::Heartbeat(status)) => {
                let mut frame = [0u8; MAVLINK_MAX_FRAME];
                let n = mavlink.heartbeat(status, &mut frame);
                out.push(Output::Autopilot(frame[..n].to_vec()));
            }
            NodeOutput::Autopilot(AutopilotOutput::Land) => lands += 1,
            NodeOutput::StateChanged { to, .. } => match to {
                DroneState::Deviating { .. } => deviations += 1,
                DroneState::Holding => holds += 1,
                _ => {}
            },
        };
        self.node.poll(
            Instant::from_micros((now * 1e6).round() as u64),
            msgs.iter(),
            &mut outbox,
        );
        let elapsed_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.neg_bytes += neg_bytes;
        self.neg_frames += neg_frames;
        self.lands += lands;
        self.report.deviations += deviations;
        self.report.holds += holds;
        let paused = self.node.paused_for(at);
        if paused != self.report.paused_s {
            // The pause is linear between polls: the change began after the
            // poll before this one.
            let log = &mut self.report.paused_log;
            if log.last().map(|e| e.0) != Some(self.last_poll_s) {
                log.push((self.last_poll_s, self.report.paused_s));
            }
            log.push((now, paused));
        }
        self.report.paused_s = paused;
        self.last_poll_s = now;
        if self.report.qp.is_none()
            && (before == DroneState::Planning || self.node.stats().solve.is_some())
        {
            // The polls up to and including the one that finished the QP.
            self.planning_ms += elapsed_ms;
        }
        self.update_report(now, before);
    }

    /// LOCAL_POSITION_NED and HEARTBEAT from the autopilot go to the node's monitor.
    fn hear_autopilot(&mut self, at: Instant, bytes: &[u8]) {
        let node = &mut self.node;
        self.from_autopilot.feed(bytes, |r| match r {
            AutopilotReport::Position { ned, v_ned } => node.on_autopilot_position(at, ned, v_ned),
            AutopilotReport::Heartbeat => node.on_autopilot_heartbeat(at),
        });
    }

    fn update_report(&mut self, now: f64, before: DroneState) {
        let state = self.node.state();
        let stats = self.node.stats();
        if matches!(before, DroneState::Idle | DroneState::PlanIncomplete)
            && !matches!(state, DroneState::Idle | DroneState::PlanIncomplete)
        {
            self.report.plan_at = Some(now);
        }
        if let (Some(s), None) = (stats.solve, &self.report.qp) {
            self.report.qp = Some(QpReport {
                ms: self.planning_ms,
                status: "solved".into(),
                iterations: s.iterations,
                objective: s.objective,
                dropped_neighbour_constraints: s.dropped_neighbour_constraints,
                dropped_neighbour_constraints_violated: s.dropped_violated,
            });
        }
        let n = &mut self.report.negotiation;
        n.rounds = stats.negotiation.rounds;
        n.messages = self.neg_frames;
        n.bytes = self.neg_bytes;
        if state == DroneState::Ready && n.committed_at.is_none() {
            n.committed_at = Some(now);
            n.all_committed = true;
        }
        let agreed = matches!(
            state,
            DroneState::Ready | DroneState::Flying | DroneState::Holding | DroneState::Finished
        );
        if agreed && self.report.trajectory.is_none() {
            if let Some(tl) = self.node.timeline() {
                let codes = tl.intervals.codes();
                n.intervals = codes.iter().map(|&c| f32::from_bits(c)).collect();
                n.vector_crc = tl.intervals.digest();
                let p = tl.waypoints.points().to_vec();
                self.report.qp_waypoints = p.clone();
                let dt = n.intervals.iter().map(|&x| f64::from(x)).collect();
                let a_max = self.node.limits().a_max;
                self.report.trajectory = Some(Trajectory::new(p, dt, a_max));
            }
        }
        if let (Some(t0), None) = (self.node.trajectory_start(), self.report.launch_at) {
            self.report.launch_at = Some(t0.micros() as f64 * 1e-6);
        }
        self.report.state = match state {
            DroneState::Idle | DroneState::PlanIncomplete => NodeState::WaitingPlan,
            DroneState::Planning | DroneState::Negotiating => NodeState::Negotiating,
            DroneState::Ready => NodeState::Ready,
            // Airborne on the trajectory (its clock paused by the monitor's
            // rule while Deviating), or at its end hovering at its last point.
            DroneState::Flying | DroneState::Deviating { .. } | DroneState::Finished => {
                NodeState::Flying
            }
            DroneState::Holding if self.report.launch_at.is_some() => NodeState::Flying,
            DroneState::Holding => NodeState::Holding("holding (ordered by the ground)".into()),
            DroneState::Error { code } => NodeState::Holding(error_text(code)),
        };
        self.last_state = state;
    }
}
