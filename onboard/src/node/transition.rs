//! The node's state machine: every transition in one `match`
//! ([`Node::transition`]), what each message does to it, and the side
//! effects of entering a phase.

use protocol::{Command, CommandAction, DroneMask, DroneState, Message};

use super::phase::{Event, Hold, Phase};
use super::{error_code, Motion, Node, Output, TrajectorySolver, Work};
use crate::mavlink_out::ned_yaw_of_enu;
use crate::monitor::trip_threshold;
use crate::negotiation::{Failure, Negotiator, Setup};
use crate::reception::ReceptionEvent;
use crate::time::Instant;
use crate::timeline::{Limits, Waypoints};

impl<S: TrajectorySolver> Node<S> {
    /// Every state transition; the side effects of entering a phase are in
    /// the methods its arm calls.
    pub(super) fn transition(
        &mut self,
        now: Instant,
        event: Event,
        out: &mut impl FnMut(Output<'_>),
    ) {
        use CommandAction::{Abort, Hold as HoldCmd, Resume};
        use Phase as P;
        let next = match (self.phase, event) {
            // A new plan never replaces the one being flown (reception
            // refuses it; this is a second guard).
            (_, Event::PlanStarted | Event::PlanCompleted | Event::PlanRejected(_))
                if self.phase.airborne_on_trajectory() =>
            {
                None
            }
            (_, Event::PlanStarted) => {
                self.forget_plan();
                Some(P::PlanIncomplete)
            }
            (_, Event::PlanRejected(code)) => {
                self.work = Work::Idle;
                Some(P::Error { code })
            }
            (_, Event::PlanCompleted) => {
                self.adopt_plan();
                Some(P::Planning { reported: false })
            }
            (P::Planning { .. }, Event::Solved) => Some(P::Negotiating),
            (P::Planning { .. }, Event::SolveFailed(code)) => Some(P::Error { code }),
            (P::Negotiating, Event::Agreed) => {
                self.hold_at_start();
                Some(P::Ready)
            }
            (P::Negotiating, Event::NegotiationFailed(code)) => Some(P::Error { code }),
            (P::Negotiating, Event::PeerError(k)) => Some(P::Error {
                code: self.fail_for_peer(k),
            }),
            (P::Ready, Event::Launch(start)) => {
                self.launch(now, start);
                Some(P::Flying)
            }
            (P::Ready, Event::Command(HoldCmd)) => Some(P::Holding(Hold::BeforeLaunch)),
            (P::Flying, Event::Command(HoldCmd)) => {
                self.pause(now);
                Some(P::Holding(Hold::Commanded))
            }
            // The ground takes over a deviating drone: the clock is paused already.
            (P::Deviating { .. }, Event::Command(HoldCmd)) => Some(P::Holding(Hold::Commanded)),
            (P::Deviating { .. }, Event::Command(Resume)) => {
                self.unpause(now, true);
                self.monitor.reset();
                Some(P::Flying)
            }
            // The in-flight monitor's rule (monitoring.rs, docs/protocol.md).
            (P::Flying, Event::Deviated(by_cm)) => {
                self.pause(now);
                Some(P::Deviating { by_cm })
            }
            // The link went silent after the trip: tell everyone it is unknown now.
            (P::Deviating { by_cm }, Event::Deviated(u16::MAX)) if by_cm != u16::MAX => {
                Some(P::Deviating { by_cm: u16::MAX })
            }
            (P::Deviating { .. }, Event::Recovered) if self.peers_deviating.is_empty() => {
                self.unpause(now, true);
                Some(P::Flying)
            }
            (P::Deviating { .. }, Event::Recovered) => Some(P::Holding(Hold::ForPeer)),
            (P::Flying, Event::PeerDeviating) => {
                self.pause(now);
                Some(P::Holding(Hold::ForPeer))
            }
            (P::Holding(Hold::ForPeer), Event::PeersClear) => {
                self.unpause(now, true);
                Some(P::Flying)
            }
            (P::Holding(Hold::BeforeLaunch), Event::Command(Resume)) => Some(P::Ready),
            // After a peer's deviation the clock ramps back up; after a
            // commanded hold it goes on at once.
            (P::Holding(hold), Event::Command(Resume)) => {
                self.unpause(now, hold == Hold::ForPeer);
                Some(P::Flying)
            }
            (P::Flying, Event::TrajectoryDone) => {
                self.hold_here(now);
                Some(P::Finished)
            }
            (P::Error { code }, Event::Command(Abort)) if code == error_code::ABORTED => None,
            (_, Event::Command(Abort)) => {
                self.abort(now);
                Some(P::Error {
                    code: error_code::ABORTED,
                })
            }
            _ => None,
        };
        if let Some(to) = next {
            self.enter(to, out);
        }
    }

    /// Takes phase `to`; a change of the wire state is reported at once.
    fn enter(&mut self, to: Phase, out: &mut impl FnMut(Output<'_>)) {
        let (from, to_wire) = (self.phase.wire(), to.wire());
        self.phase = to;
        if to_wire != from {
            self.cadence.heartbeat.asap();
            out(Output::StateChanged { from, to: to_wire });
        }
    }

    /// A newer plan is coming: drop everything of the old one.
    fn forget_plan(&mut self) {
        self.clock.reset();
        self.work = Work::Idle;
        self.plan_id = 0;
        self.index = None;
    }

    /// Agreed: hold the trajectory's start until the launch.
    fn hold_at_start(&mut self) {
        let p0 = self
            .timeline()
            .map_or([0.0; 3], |t| t.waypoints.points()[0]);
        self.motion = Motion::Hold(p0);
    }

    /// A peer reported an error while negotiating: name the drones still
    /// missing if there are any (the reason the peer failed too, usually),
    /// else the failed peer. Returns the error code.
    fn fail_for_peer(&mut self, k: u8) -> u16 {
        let missing = self
            .negotiator()
            .map_or(DroneMask::EMPTY, Negotiator::missing);
        let failure = if missing.is_empty() {
            Failure::PeerFailed { peer: k }
        } else {
            Failure::Stalled { missing }
        };
        if let Some(n) = self.negotiator_mut() {
            n.abort(failure);
        }
        error_code::of_failure(failure)
    }

    /// The shared start: every drone's t = 0 is the same swarm instant.
    /// Until then the trajectory time stays 0 (the start point is
    /// streamed); a late Launch cannot rewind and starts at once.
    fn launch(&mut self, now: Instant, start: Option<Instant>) {
        let t0 = start.map_or(now, |s| s.max(now));
        self.clock.launch(t0);
        self.motion = Motion::Track;
        self.cadence.setpoint.restart(now);
        self.monitor.rearm(t0);
    }

    /// A Launch's start on the local clock (None: at once).
    fn launch_start(&self, c: &Command) -> Option<Instant> {
        (c.start_at != Command::AT_ONCE)
            .then(|| Instant::from_micros(c.start_at.saturating_sub(self.cfg.swarm_clock_at_zero)))
    }

    /// Pauses the flight clock and holds the committed position of `now`.
    fn pause(&mut self, now: Instant) {
        self.hold_here(now);
        self.clock.pause(now);
    }

    /// Takes the flight clock up where [`pause`](Self::pause) left it;
    /// `ramp`: at a rate ramping up from 0 (after a monitor pause), else at once.
    fn unpause(&mut self, now: Instant, ramp: bool) {
        self.clock.resume(now, ramp);
        self.motion = Motion::Track;
    }

    /// Holds the committed position of `now`.
    fn hold_here(&mut self, now: Instant) {
        let here = self.setpoint_at(now).map_or([0.0; 3], |s| s.position);
        self.motion = Motion::Hold(here);
    }

    /// Aborted: an airborne drone holds where it is and asks its autopilot
    /// to land (three times); the negotiation stops.
    fn abort(&mut self, now: Instant) {
        if self.motion != Motion::None {
            self.hold_here(now);
            self.cadence.land.start(now, 3);
        }
        if let Some(n) = self.negotiator_mut() {
            n.abort(Failure::PeerFailed { peer: 0xFF });
        }
        self.clock.stop(now);
    }

    /// Adopts the reception's complete plan: identity, limits, heading and
    /// the negotiation parameters (all the node keeps of it).
    fn adopt_plan(&mut self) {
        let Some(plan) = self.reception.plan() else {
            return;
        };
        self.plan_id = plan.plan_id;
        self.index = Some(plan.drone_index);
        self.limits = Limits::from_plan(plan.params.v_max, plan.params.a_max);
        self.clock.set_limits(self.limits);
        self.monitor.set_threshold(trip_threshold(
            f64::from(plan.params.min_separation),
            f64::from(plan.params.radius),
            self.cfg.monitor.floor_m,
        ));
        self.peers_deviating = DroneMask::EMPTY;
        let v0 = plan.leader_v[0].map(f64::from);
        self.frame.yaw = if v0[0] != 0.0 || v0[1] != 0.0 {
            ned_yaw_of_enu(v0)
        } else {
            0.0
        };
        self.setup = Setup {
            plan_id: plan.plan_id,
            n_drones: plan.n_drones,
            own_index: plan.drone_index,
            dt: plan.dt,
            limits: self.limits,
            stretch_factor: f64::from(plan.params.stretch_factor),
            max_rounds: plan.params.max_rounds,
        };
        self.work = Work::Solving(S::scratch());
    }

    fn command_applies(&mut self, c: &Command) -> bool {
        let plan_ok = c.plan_id == Command::ANY_PLAN || c.plan_id == self.plan_id;
        let target_ok = match self.index {
            Some(k) => c.targets.contains(k),
            None => c.targets == DroneMask::ALL,
        };
        if !plan_ok || !target_ok {
            return false;
        }
        // Newer in wrapping order: repeats and reordered old commands are dropped.
        let newer = match self.last_command_seq {
            None => true,
            Some(last) => {
                let d = c.seq.wrapping_sub(last);
                d != 0 && d < 0x8000
            }
        };
        if newer {
            self.last_command_seq = Some(c.seq);
        }
        newer
    }

    pub(super) fn on_message(
        &mut self,
        now: Instant,
        msg: &Message,
        out: &mut impl FnMut(Output<'_>),
    ) {
        self.stats.messages_in = self.stats.messages_in.saturating_add(1);
        match msg {
            Message::PlanHeader(_) | Message::PlanChunk(_) => {
                self.reception.set_availability(self.availability());
                match self.reception.handle(now, msg) {
                    ReceptionEvent::Nothing => {}
                    ReceptionEvent::Started { .. } => self.transition(now, Event::PlanStarted, out),
                    ReceptionEvent::Completed { .. } => {
                        self.transition(now, Event::PlanCompleted, out)
                    }
                    ReceptionEvent::Rejected { error, .. } => {
                        let code = error_code::of_plan_error(error);
                        self.transition(now, Event::PlanRejected(code), out)
                    }
                    // Acknowledged as refused; the flight goes on.
                    ReceptionEvent::Refused { .. } => {}
                }
            }
            Message::Proposal(_) | Message::Commit(_) => {
                if let Some(n) = self.negotiator_mut() {
                    n.handle(now, msg);
                }
            }
            Message::Command(c) => {
                if self.command_applies(c) {
                    let event = match c.action {
                        CommandAction::Launch => Event::Launch(self.launch_start(c)),
                        action => Event::Command(action),
                    };
                    self.transition(now, event, out);
                }
            }
            Message::Heartbeat(h) => {
                let peer = h.drone_index < self.setup.n_drones && Some(h.drone_index) != self.index;
                if h.plan_id == self.plan_id && self.plan_id != 0 && peer {
                    let ready = matches!(
                        h.state,
                        DroneState::Ready
                            | DroneState::Flying
                            | DroneState::Holding
                            | DroneState::Finished
                    );
                    if let Some(n) = self.negotiator_mut() {
                        n.peer_ready(h.drone_index, h.plan_id, ready);
                    }
                    if let DroneState::Error { .. } = h.state {
                        self.transition(now, Event::PeerError(h.drone_index), out);
                    }
                    self.peer_status(now, h, out);
                }
            }
            Message::PlanAck(_) | Message::ProposalAck(_) => {}
        }
    }

    /// Solves the QP of the adopted plan and starts the negotiation in the
    /// same storage.
    pub(super) fn plan_step(&mut self, now: Instant) -> Event {
        let Some(plan) = self.reception.plan().filter(|p| p.plan_id == self.plan_id) else {
            return Event::SolveFailed(error_code::QP_FAILED);
        };
        let Work::Solving(scratch) = &mut self.work else {
            return Event::SolveFailed(error_code::QP_FAILED);
        };
        let mut waypoints = Waypoints::EMPTY;
        match self.solver.solve(plan, scratch, &mut waypoints) {
            Ok(report) => self.stats.solve = Some(report),
            Err(e) => return Event::SolveFailed(error_code::QP_FAILED | u16::from(e.detail())),
        }
        let mut negotiator = Negotiator::new(self.cfg.negotiation);
        let started = negotiator.start(now, self.setup, &waypoints);
        self.work = Work::Negotiation(negotiator);
        match started {
            Ok(()) => Event::Solved,
            Err(Failure::Setup(e)) => {
                Event::SolveFailed(error_code::TIMELINE | error_code::timeline_detail(e))
            }
            Err(_) => Event::SolveFailed(error_code::TIMELINE),
        }
    }
}
