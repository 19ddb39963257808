//! One drone's onboard instance as SITL runs it: plan reception, the QP,
//! the time-reallocation negotiation over the radio, and the setpoint
//! stream to the autopilot, as a `poll(now, inbox, outbox)` state machine.
//!
//! LOCAL ADAPTER. `onboard`'s node (plan reception, negotiation, setpoints,
//! MAVLink output) is being written; until its API is final this module
//! plays its part with the finished pieces: `protocol`'s
//! `Decoder`/`Encoder`/`PlanAssembler`/`ProposalAssembler` and `onboard`'s
//! QP (`onboard::qp::build_input` + `QpSolver`). What SITL needs from the
//! real node is exactly this surface: `new(config)`, `poll(now, inbox,
//! outbox)` and a status report (see the report at the end of the file and
//! the sitl section of the closing note).
//!
//! Negotiation (max-consensus with relaying and a safe agreement test):
//! every drone holds an interval vector V (f32 bits; every code is a
//! positive f32, so the max of the bits is the max of the values). It only
//! ever announces a V that its own waypoints keep the limits with
//! ([`required_intervals`] after every merge), and V only grows. It
//! rebroadcasts its latest proposal and relays every other drone's latest
//! one every `resend_s`, so the vectors flood any connected topology
//! despite loss. A drone commits V once it holds, from every drone, a
//! latest proposal equal to V: each of them checked V, and no drone can
//! ever raise past a V that all have announced (a raise needs a larger
//! vector from someone, which would have to exist before), so every drone
//! that commits commits the same V, bit for bit. A drone that cannot reach
//! agreement within `negotiation_timeout_s` does not fly: it reports the
//! drones it misses and holds at its start (the documented safe outcome).

use std::time::Instant;

use onboard::qp::{build_input, DronePlanView, QpInput, QpSolver, Settings, Status, Weights};
use protocol::negotiation::{split_proposal, ProposalAssembler, ProposalMeta};
use protocol::uplink::{AssemblyState, PlanAssembler};
use protocol::{
    Command, CommandAction, Commit, Decoder, DroneMask, DronePlan, DroneState, Encoder, Heartbeat,
    Message, PlanAck, SigningKey, Timestamp, MAX_FRAME_LEN,
};

use crate::mav;
use crate::trajectory::{required_intervals, Trajectory};

/// Settings of one onboard instance.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// MAVLink system id on the radio and towards the autopilot (drone k → k + 1).
    pub sysid: u8,
    /// Setpoint rate, Hz.
    pub setpoint_hz: f64,
    /// Protocol heartbeat period, s.
    pub heartbeat_s: f64,
    /// Proposal rebroadcast period, s.
    pub resend_s: f64,
    /// Plan acknowledgement period while a plan is incomplete, s.
    pub ack_s: f64,
    /// Give up negotiating this long after the QP, s.
    pub negotiation_timeout_s: f64,
    /// The flight starts at the next multiple of this on the shared clock after the launch command, s.
    pub launch_grid_s: f64,
    /// Radio signing key.
    pub key: SigningKey,
    /// Signing timestamp of shared-clock time 0, 10 µs ticks.
    pub clock_base_ticks: u64,
}

/// What a drone is doing.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum NodeState {
    /// No complete plan yet.
    WaitingPlan,
    /// QP solved, negotiating the intervals.
    Negotiating,
    /// Intervals committed; waiting for launch.
    Ready,
    /// Flying the agreed trajectory.
    Flying,
    /// Held on the ground after a failure or a hold/abort command.
    Holding(String),
}

/// The QP's figures.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QpReport {
    /// Wall time of build + solve, ms.
    pub ms: f64,
    /// Solver status.
    pub status: String,
    /// Iterations.
    pub iterations: u32,
    /// Objective.
    pub objective: f64,
}

/// The negotiation's figures.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NegotiationReport {
    /// Times this drone's vector changed (its round).
    pub rounds: u16,
    /// Negotiation frames sent (proposal parts, relays and commits).
    pub messages: u64,
    /// Their bytes on the wire.
    pub bytes: u64,
    /// When this drone committed (shared clock, s).
    pub committed_at: Option<f64>,
    /// Commits seen from every drone.
    pub all_committed: bool,
    /// The committed intervals, s.
    pub intervals: Vec<f32>,
    /// CRC-32 of the committed codes.
    pub vector_crc: u32,
    /// Time from the QP to the commit, s (shared clock).
    pub duration_s: f64,
}

/// Everything the harness reads after a poll.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NodeReport {
    /// State.
    pub state: NodeState,
    /// QP, once solved.
    pub qp: Option<QpReport>,
    /// Negotiation.
    pub negotiation: NegotiationReport,
    /// The agreed trajectory (after the commit).
    pub trajectory: Option<Trajectory>,
    /// The QP's waypoints on the nominal intervals.
    pub qp_waypoints: Vec<[f64; 3]>,
    /// Launch time on the shared clock, s.
    pub launch_at: Option<f64>,
    /// When the complete plan was received (shared clock, s).
    pub plan_at: Option<f64>,
}

/// An input to a poll.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub enum Input {
    /// A datagram from the radio.
    Radio(Vec<u8>),
    /// Bytes from the autopilot link.
    Autopilot(Vec<u8>),
}

/// An output of a poll.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Output {
    /// One frame broadcast on the radio (the ground and the neighbours hear it).
    Radio(Vec<u8>),
    /// MAVLink bytes to the autopilot.
    Autopilot(Vec<u8>),
}

/// One onboard instance.
pub struct Node {
    cfg: NodeConfig,
    decoder: Decoder,
    encoder: Encoder,
    assembler: PlanAssembler,
    plan: Option<DronePlan>,
    proposals: ProposalAssembler,
    vector: Vec<u32>,
    commits: DroneMask,
    commit_msgs: Vec<Commit>,
    qp_done_at: f64,
    next_resend: f64,
    next_heartbeat: f64,
    next_ack: f64,
    ack_due: bool,
    next_setpoint: f64,
    next_mav_heartbeat: f64,
    mav_seq: u8,
    autopilot_bytes: u64,
    report: NodeReport,
    started: Option<f64>,
}

impl Node {
    /// A drone without a plan.
    pub fn new(cfg: NodeConfig) -> Node {
        let decoder = Decoder::with_key(cfg.key.clone());
        let encoder = Encoder::with_signing(cfg.sysid, mav::ONBOARD_COMPID, cfg.key.clone(), 0);
        let assembler = PlanAssembler::new(cfg.sysid);
        Node {
            cfg,
            decoder,
            encoder,
            assembler,
            plan: None,
            proposals: ProposalAssembler::new(0),
            vector: Vec::new(),
            commits: DroneMask::EMPTY,
            commit_msgs: Vec::new(),
            qp_done_at: 0.0,
            next_resend: 0.0,
            next_heartbeat: 0.0,
            next_ack: 0.0,
            ack_due: false,
            next_setpoint: 0.0,
            next_mav_heartbeat: 0.0,
            mav_seq: 0,
            autopilot_bytes: 0,
            report: NodeReport {
                state: NodeState::WaitingPlan,
                qp: None,
                negotiation: NegotiationReport::default(),
                trajectory: None,
                qp_waypoints: Vec::new(),
                launch_at: None,
                plan_at: None,
            },
            started: None,
        }
    }

    /// The latest report.
    pub fn report(&self) -> &NodeReport {
        &self.report
    }

    /// Bytes received from the autopilot.
    pub fn autopilot_bytes(&self) -> u64 {
        self.autopilot_bytes
    }

    fn index(&self) -> u8 {
        self.plan
            .as_ref()
            .map_or(Heartbeat::NO_INDEX, |p| p.drone_index)
    }

    fn stamp(&self, now: f64) -> Timestamp {
        Timestamp::from_ticks(self.cfg.clock_base_ticks + (now.max(0.0) * 1e5) as u64)
    }

    fn send(&mut self, now: f64, msg: &Message, out: &mut Vec<Output>, negotiation: bool) {
        let mut frame = [0u8; MAX_FRAME_LEN];
        let ts = self.stamp(now);
        if let Ok(n) = self.encoder.encode(msg, ts, &mut frame) {
            if negotiation {
                self.report.negotiation.messages += 1;
                self.report.negotiation.bytes += n as u64;
            }
            out.push(Output::Radio(frame[..n].to_vec()));
        }
    }

    /// Handles everything that arrived, runs the timers, and writes what to send.
    pub fn poll(&mut self, now: f64, inbox: Vec<Input>, out: &mut Vec<Output>) {
        self.started.get_or_insert(now);
        self.decoder.set_time(self.stamp(now));
        for input in inbox {
            match input {
                Input::Radio(bytes) => {
                    let mut msgs = Vec::new();
                    // Rejected frames (bad CRC, replay, wrong key) are dropped.
                    for frame in self.decoder.feed(&bytes).flatten() {
                        msgs.push(frame.message);
                    }
                    for m in msgs {
                        self.handle(now, m);
                    }
                }
                Input::Autopilot(bytes) => self.autopilot_bytes += bytes.len() as u64,
            }
        }
        self.timers(now, out);
    }

    fn handle(&mut self, now: f64, msg: Message) {
        match msg {
            Message::PlanHeader(_) | Message::PlanChunk(_) => {
                if self.plan.is_some() {
                    self.ack_due = true; // the ground may have missed the Complete ack
                    return;
                }
                let _ = self.assembler.handle(&msg);
                self.ack_due = true;
                if let Some(plan) = self.assembler.plan() {
                    let plan = plan.clone();
                    self.report.plan_at = Some(now);
                    self.start_planning(now, plan);
                }
            }
            Message::Proposal(p) => {
                let stored = self.proposals.insert(&p).is_ok();
                if stored && self.report.state == NodeState::Negotiating {
                    let theirs = self
                        .proposals
                        .latest(p.sender)
                        .map(|l| l.intervals.to_vec());
                    if let Some(theirs) = theirs {
                        self.merge(&theirs);
                    }
                }
            }
            Message::Commit(c) => {
                if let Some(plan) = &self.plan {
                    if c.plan_id == plan.plan_id && !self.commits.contains(c.sender) {
                        self.commits = self.commits.with(c.sender);
                        self.commit_msgs.push(c);
                        if self.commits.includes(DroneMask::first(plan.drones())) {
                            self.report.negotiation.all_committed = true;
                        }
                    }
                }
            }
            Message::Command(c) => self.command(now, c),
            _ => {}
        }
    }

    fn command(&mut self, now: f64, c: Command) {
        let Some(plan) = &self.plan else { return };
        let mine = c.targets.contains(plan.drone_index) || c.targets == DroneMask::ALL;
        if !mine || (c.plan_id != plan.plan_id && c.plan_id != Command::ANY_PLAN) {
            return;
        }
        match c.action {
            CommandAction::Launch if self.report.state == NodeState::Ready => {
                let g = self.cfg.launch_grid_s;
                // 1 µs of slack so that rounding of `now` cannot move the boundary.
                let at = ((now / g + 1e-6).floor() + 1.0) * g;
                self.report.launch_at = Some(at);
                self.report.state = NodeState::Flying;
            }
            CommandAction::Abort | CommandAction::Hold
                if self.report.state != NodeState::Flying =>
            {
                self.report.state =
                    NodeState::Holding(format!("{:?} ordered by the ground", c.action));
            }
            _ => {}
        }
    }

    fn start_planning(&mut self, now: f64, plan: DronePlan) {
        self.proposals.reset(plan.plan_id);
        let t0 = Instant::now();
        let mut input = QpInput::empty();
        let solved = qp_input(&plan, &mut input)
            .map_err(|e| format!("QP input: {e}"))
            .and_then(|_| {
                let mut solver =
                    QpSolver::new(Settings::default()).map_err(|e| format!("{e:?}"))?;
                let status = solver
                    .solve(&input)
                    .map_err(|e| format!("QP setup: {e:?}"))?;
                Ok((status, solver.solution().clone()))
            });
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        self.plan = Some(plan.clone());
        match solved {
            Ok((status, sol)) if status.is_ok() => {
                self.report.qp = Some(QpReport {
                    ms,
                    status: status.to_string(),
                    iterations: sol.iterations,
                    objective: sol.objective,
                });
                let n = plan.waypoints();
                self.report.qp_waypoints = (0..n)
                    .map(|w| [sol.waypoints[w][0], sol.waypoints[w][1], input.altitude[w]])
                    .collect();
                let nominal = vec![plan.dt; n - 1];
                let p = &plan.params;
                let v = required_intervals(
                    &self.report.qp_waypoints,
                    &nominal,
                    f64::from(p.v_max),
                    f64::from(p.a_max),
                    f64::from(p.stretch_factor),
                );
                self.vector = v.iter().map(|x| x.to_bits()).collect();
                self.report.negotiation.rounds = 1;
                self.qp_done_at = now;
                self.next_resend = now;
                self.report.state = NodeState::Negotiating;
            }
            Ok((status, _)) => {
                let s: Status = status;
                self.report.qp = Some(QpReport {
                    ms,
                    status: s.to_string(),
                    iterations: 0,
                    objective: f64::NAN,
                });
                self.report.state = NodeState::Holding(format!("QP failed: {s}"));
            }
            Err(e) => self.report.state = NodeState::Holding(e),
        }
    }

    fn merge(&mut self, theirs: &[u32]) {
        if theirs.len() != self.vector.len() {
            return;
        }
        let merged: Vec<u32> = self
            .vector
            .iter()
            .zip(theirs)
            .map(|(&a, &b)| a.max(b))
            .collect();
        if merged == self.vector {
            return;
        }
        let plan = self.plan.as_ref().expect("negotiating implies a plan");
        let p = &plan.params;
        let as_f32: Vec<f32> = merged.iter().map(|&b| f32::from_bits(b)).collect();
        let v = required_intervals(
            &self.report.qp_waypoints,
            &as_f32,
            f64::from(p.v_max),
            f64::from(p.a_max),
            f64::from(p.stretch_factor),
        );
        self.vector = v.iter().map(|x| x.to_bits()).collect();
        self.report.negotiation.rounds = self.report.negotiation.rounds.saturating_add(1);
        self.next_resend = 0.0; // announce now
    }

    fn agreed_mask(&self) -> DroneMask {
        let Some(plan) = &self.plan else {
            return DroneMask::EMPTY;
        };
        let mut m = DroneMask::EMPTY.with(plan.drone_index);
        for j in 0..plan.n_drones {
            if let Some(l) = self.proposals.latest(j) {
                if l.intervals == &self.vector[..] {
                    m = m.with(j);
                }
            }
        }
        m
    }

    fn timers(&mut self, now: f64, out: &mut Vec<Output>) {
        // Plan acknowledgements.
        let assembling = matches!(self.assembler.state(), AssemblyState::Assembling);
        if (self.ack_due && now >= self.next_ack - self.cfg.ack_s * 0.9)
            || (assembling && now >= self.next_ack)
        {
            if let Some(ack) = self.plan_ack() {
                self.send(now, &Message::PlanAck(ack), out, false);
            }
            self.ack_due = false;
            self.next_ack = now + self.cfg.ack_s;
        }
        // Negotiation.
        if self.report.state == NodeState::Negotiating {
            let plan = self.plan.clone().expect("negotiating implies a plan");
            let all = DroneMask::first(plan.drones());
            if self.agreed_mask().includes(all) {
                self.commit(now, &plan, out);
            } else if now - self.qp_done_at > self.cfg.negotiation_timeout_s {
                let missing: Vec<u8> = (0..plan.n_drones)
                    .filter(|&j| !self.agreed_mask().contains(j))
                    .collect();
                let silent: Vec<u8> = missing
                    .iter()
                    .copied()
                    .filter(|&j| self.proposals.latest(j).is_none())
                    .collect();
                self.report.state = NodeState::Holding(format!(
                    "negotiation timed out after {:.1} s: no agreement with drones {missing:?} (never heard from {silent:?}); holding at the start",
                    self.cfg.negotiation_timeout_s
                ));
            }
        }
        // Proposals and relays go on until every commit has been seen (so a
        // neighbour that misses a part still completes), and stop at the launch.
        let launched = self.report.launch_at.is_some_and(|l| now >= l);
        let negotiating_traffic = self.report.state == NodeState::Negotiating
            || (matches!(self.report.state, NodeState::Ready | NodeState::Flying)
                && !self.report.negotiation.all_committed
                && !launched);
        if negotiating_traffic && now >= self.next_resend && !self.vector.is_empty() {
            self.next_resend = now + self.cfg.resend_s;
            self.broadcast_proposals(now, out);
        }
        // Heartbeat to the ground.
        if now >= self.next_heartbeat {
            self.next_heartbeat = now + self.cfg.heartbeat_s;
            let hb = Heartbeat {
                state: self.drone_state(),
                plan_id: self
                    .plan
                    .as_ref()
                    .map_or(self.assembler.plan_id(), |p| p.plan_id),
                drone_index: self.index(),
                round: self.report.negotiation.rounds,
                uptime_ms: ((now - self.started.unwrap_or(0.0)) * 1e3) as u32,
            };
            self.send(now, &Message::Heartbeat(hb), out, false);
        }
        // MAVLink to the autopilot.
        if now >= self.next_mav_heartbeat {
            self.next_mav_heartbeat = now + 1.0;
            let mut b = Vec::new();
            mav::encode(
                &mut b,
                self.cfg.sysid,
                mav::ONBOARD_COMPID,
                &mut self.mav_seq,
                &mav::onboard_heartbeat(),
            );
            out.push(Output::Autopilot(b));
        }
        if let (Some(tr), true) = (&self.report.trajectory, now >= self.next_setpoint) {
            let period = 1.0 / self.cfg.setpoint_hz;
            self.next_setpoint = if self.next_setpoint == 0.0 {
                now + period
            } else {
                self.next_setpoint + period
            };
            let tau = self.report.launch_at.map_or(0.0, |l| (now - l).max(0.0));
            let (p, v, a) = tr.sample(tau);
            let a = if self.report.launch_at.is_some_and(|l| now >= l) {
                a
            } else {
                [0.0; 3]
            };
            let msg = mav::setpoint((now * 1e3) as u32, self.cfg.sysid, p, v, a);
            let mut b = Vec::new();
            mav::encode(
                &mut b,
                self.cfg.sysid,
                mav::ONBOARD_COMPID,
                &mut self.mav_seq,
                &msg,
            );
            out.push(Output::Autopilot(b));
        }
    }

    fn commit(&mut self, now: f64, plan: &DronePlan, out: &mut Vec<Output>) {
        let dt: Vec<f32> = self.vector.iter().map(|&b| f32::from_bits(b)).collect();
        let crc = protocol::negotiation::vector_crc(&self.vector);
        let n = &mut self.report.negotiation;
        n.committed_at = Some(now);
        n.intervals = dt.clone();
        n.vector_crc = crc;
        n.duration_s = now - self.qp_done_at;
        self.report.trajectory = Some(Trajectory::new(
            self.report.qp_waypoints.clone(),
            dt.iter().map(|&x| f64::from(x)).collect(),
        ));
        let c = Commit {
            plan_id: plan.plan_id,
            round: self.report.negotiation.rounds,
            sender: plan.drone_index,
            n_intervals: dt.len() as u8,
            vector_crc: crc,
        };
        self.commits = self.commits.with(plan.drone_index);
        self.commit_msgs.push(c);
        if self.commits.includes(DroneMask::first(plan.drones())) {
            self.report.negotiation.all_committed = true;
        }
        self.report.state = NodeState::Ready;
        self.next_setpoint = now;
        self.send(now, &Message::Commit(c), out, true);
    }

    fn broadcast_proposals(&mut self, now: f64, out: &mut Vec<Output>) {
        let Some(plan) = self.plan.clone() else {
            return;
        };
        let mut msgs = Vec::new();
        let agreed = self.agreed_mask();
        let own = ProposalMeta {
            plan_id: plan.plan_id,
            round: self.report.negotiation.rounds,
            sender: plan.drone_index,
            agreed,
            stable_rounds: 0,
        };
        if let Ok(parts) = split_proposal(own, &self.vector) {
            msgs.extend(parts.map(Message::Proposal));
        }
        for j in (0..plan.n_drones).filter(|&j| j != plan.drone_index) {
            if let Some(l) = self.proposals.latest(j) {
                let meta = ProposalMeta {
                    plan_id: plan.plan_id,
                    round: l.round,
                    sender: j,
                    agreed: l.agreed,
                    stable_rounds: l.stable_rounds,
                };
                let codes = l.intervals.to_vec();
                if let Ok(parts) = split_proposal(meta, &codes) {
                    msgs.extend(parts.map(Message::Proposal));
                }
            }
        }
        msgs.extend(self.commit_msgs.iter().map(|c| Message::Commit(*c)));
        for m in msgs {
            self.send(now, &m, out, true);
        }
    }

    fn plan_ack(&self) -> Option<PlanAck> {
        self.assembler.ack()
    }

    fn drone_state(&self) -> DroneState {
        match &self.report.state {
            NodeState::WaitingPlan => {
                if matches!(self.assembler.state(), AssemblyState::Assembling) {
                    DroneState::PlanIncomplete
                } else {
                    DroneState::Idle
                }
            }
            NodeState::Negotiating => DroneState::Negotiating,
            NodeState::Ready => DroneState::Ready,
            NodeState::Flying => DroneState::Flying,
            NodeState::Holding(_) => DroneState::Error { code: 1 },
        }
    }
}

/// The drone's QP from its plan (f32 on the wire, f64 in the QP).
pub fn qp_input(plan: &DronePlan, out: &mut QpInput) -> Result<(), onboard::qp::BuildError> {
    let n = plan.waypoints();
    let m = plan.drones();
    let f3 = |p: [f32; 3]| [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])];
    let leader_p: Vec<[f64; 3]> = plan.leader_p[..n].iter().map(|&p| f3(p)).collect();
    let leader_v: Vec<[f64; 3]> = plan.leader_v[..n].iter().map(|&p| f3(p)).collect();
    let corridor: Vec<f64> = plan.corridor[..n].iter().map(|&x| f64::from(x)).collect();
    let segments: Vec<[f64; 4]> = plan.segments[..m]
        .iter()
        .map(|s| {
            [
                f64::from(s[0]),
                f64::from(s[1]),
                f64::from(s[2]),
                f64::from(s[3]),
            ]
        })
        .collect();
    let p = &plan.params;
    let view = DronePlanView {
        drone_index: usize::from(plan.drone_index),
        dt: f64::from(plan.dt),
        v_max: f64::from(p.v_max),
        a_max: f64::from(p.a_max),
        weights: Weights {
            track: f64::from(p.track_weight),
            smooth: f64::from(p.smooth_weight),
            speed_slack: f64::from(p.speed_slack_weight),
            accel_slack: f64::from(p.accel_slack_weight),
        },
        min_separation: f64::from(p.min_separation),
        v_ref: f64::from(p.v_ref),
        start: f3(plan.start),
        leader_p: &leader_p,
        leader_v: &leader_v,
        corridor: &corridor,
        segments: &segments,
    };
    build_input(&view, out).map(|_| ())
}
