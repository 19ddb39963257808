//! The ground station's logic, the same in thread mode and `--processes`:
//! the plan uplink ([`GroundUplink`]), the drones' last heartbeat states,
//! the Launch (scheduled once every drone is Ready, sent in several copies
//! with a start on the drones' shared clock), and the safe outcomes, each
//! with the command every drone is told (Abort when a drone never got its
//! plan, Hold otherwise). The harnesses supply the time, carry the messages
//! and add what only they can see (thread mode reads the nodes' reports,
//! `--processes` their report files).

use protocol::{Command, CommandAction, DroneMask, DronePlan, DroneState, Message};

use crate::net::NetworkConfig;
use crate::runner::Outcome;
use crate::uplink::GroundUplink;

/// Copies of the Launch command the ground sends (each may be lost).
pub const LAUNCH_COPIES: u32 = 5;
/// Spacing of the Launch's copies, s.
pub const LAUNCH_COPY_SPACING_S: f64 = 0.1;
/// The shared start is this long after the Launch's first copy, s.
pub const LAUNCH_LEAD_S: f64 = 1.0;
const _: () = assert!(
    (LAUNCH_COPIES - 1) as f64 * LAUNCH_COPY_SPACING_S + LAUNCH_MAX_DELAY_MS / 1e3 < LAUNCH_LEAD_S
);

/// Longest a Launch copy may take to arrive, ms: the copies span 0.4 s of
/// the 1 s lead, and 0.1 s is kept spare.
pub const LAUNCH_MAX_DELAY_MS: f64 = 500.0;

/// Refuses a network whose delay could bring the Launch's last copy after
/// the shared start (a reordered datagram is held back by two more delays).
pub fn check_launch_margin(network: &NetworkConfig) -> Result<(), String> {
    let worst_delay = 3.0 * network.delay_ms + 2.0 * network.jitter_ms + 1.0;
    if worst_delay >= LAUNCH_MAX_DELAY_MS {
        return Err(format!(
            "network delay {} ms with jitter {} ms: the launch command's copies could arrive more than 0.5 s late (keep 3·delay + 2·jitter < 500 ms)",
            network.delay_ms, network.jitter_ms
        ));
    }
    Ok(())
}

/// The next ground command to the whole swarm, effective on receipt.
fn swarm_command(plan_id: u32, seq: &mut u16, action: CommandAction) -> Message {
    *seq = seq.wrapping_add(1);
    Message::Command(Command {
        plan_id,
        targets: DroneMask::ALL,
        seq: *seq,
        action,
        start_at: 0,
    })
}

/// How long the run goes on after a safe outcome, so that its command
/// reaches the drones, s.
pub const WIND_DOWN_S: f64 = 0.5;

/// What a message from a drone meant to the ground.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Heard {
    /// Nothing to report.
    Nothing,
    /// This acknowledgement completed the uplink to the whole swarm.
    UplinkComplete,
    /// The drone's heartbeat reports an onboard error.
    Error(u16),
}

/// The ground station of one run.
pub struct GroundStation<'a> {
    /// The plan uplink.
    pub uplink: GroundUplink<'a>,
    plan_id: u32,
    /// Each drone's last heartbeat state.
    pub states: Vec<Option<DroneState>>,
    /// How the run ended, once it has.
    pub outcome: Option<Outcome>,
    /// The first Launch copy and the start, harness s.
    pub launch: Option<(f64, f64)>,
    launch_copies: u32,
    cmd_seq: u16,
    pending: Option<CommandAction>,
    /// When the run should end, harness s.
    pub end_at: Option<f64>,
}

impl<'a> GroundStation<'a> {
    /// The ground for one plan per drone (all with the same plan id).
    pub fn new(plans: &'a [DronePlan]) -> Result<GroundStation<'a>, String> {
        let plan_id = plans.first().ok_or("no drone plans")?.plan_id;
        Ok(GroundStation {
            uplink: GroundUplink::new(plans)?,
            plan_id,
            states: vec![None; plans.len()],
            outcome: None,
            launch: None,
            launch_copies: 0,
            cmd_seq: 0,
            pending: None,
            end_at: None,
        })
    }

    /// The plan id.
    pub fn plan_id(&self) -> u32 {
        self.plan_id
    }

    /// True once every drone's last heartbeat says Ready.
    pub fn all_ready(&self) -> bool {
        self.states.iter().all(|s| *s == Some(DroneState::Ready))
    }

    /// Ends the run in `outcome` (if it has not ended): `action` goes to every
    /// drone on the next [`poll`](Self::poll), and the run stops
    /// [`WIND_DOWN_S`] later.
    pub fn fail(&mut self, outcome: Outcome, action: CommandAction, now: f64) {
        if self.outcome.is_some() {
            return;
        }
        self.outcome = Some(outcome);
        self.pending = Some(action);
        self.end_at = Some(now + WIND_DOWN_S);
    }

    /// Appends what the ground sends at `now` to `out`: a safe outcome's
    /// command, the uplink's frames, the Launch copies (their start mapped
    /// to the drones' shared clock by `swarm_us`). Decides the uplink and
    /// negotiation timeouts. Returns true when the first Launch copy went
    /// out.
    pub fn poll(
        &mut self,
        now: f64,
        (uplink_timeout_s, negotiation_timeout_s): (f64, f64),
        swarm_us: &dyn Fn(f64) -> u64,
        out: &mut Vec<(usize, Message)>,
    ) -> bool {
        let n = self.states.len();
        if self.outcome.is_none() {
            self.uplink.due(now, out);
            if !self.uplink.all_confirmed() && now >= uplink_timeout_s {
                let missing = self.uplink.missing();
                self.fail(Outcome::UplinkFailed(missing), CommandAction::Abort, now);
            }
        }
        if let (Some(done), None, None) = (self.uplink.stats.complete_s, self.launch, &self.outcome)
        {
            if now > done + negotiation_timeout_s + 10.0 {
                let why = (0..n)
                    .filter(|&k| self.states[k] != Some(DroneState::Ready))
                    .map(|k| {
                        let state = self.states[k];
                        let late = now - done;
                        (
                            k,
                            format!(
                                "not ready after {late:.1} s (last heartbeat state: {state:?})"
                            ),
                        )
                    })
                    .collect();
                self.fail(Outcome::NegotiationFailed(why), CommandAction::Hold, now);
            }
        }
        if let Some(action) = self.pending.take() {
            let m = swarm_command(self.plan_id, &mut self.cmd_seq, action);
            out.extend((0..n).map(|k| (k, m.clone())));
        }
        if self.launch.is_none() && self.outcome.is_none() && self.all_ready() {
            // First whole second at least 0.2 s ahead: copies go out in
            // [T, T + 0.5), and every drone starts LAUNCH_LEAD_S after T.
            let first = (now + 0.2).ceil();
            self.launch = Some((first, first + LAUNCH_LEAD_S));
        }
        let Some((first, start)) = self.launch else {
            return false;
        };
        if self.outcome.is_some()
            || self.launch_copies >= LAUNCH_COPIES
            || now + 1e-9 < first + LAUNCH_COPY_SPACING_S * f64::from(self.launch_copies)
        {
            return false;
        }
        self.launch_copies += 1;
        let mut m = swarm_command(self.plan_id, &mut self.cmd_seq, CommandAction::Launch);
        if let Message::Command(c) = &mut m {
            c.start_at = swarm_us(start);
        }
        out.extend((0..n).map(|k| (k, m.clone())));
        self.launch_copies == 1
    }

    /// Takes a message from drone `k`.
    pub fn on_message(&mut self, k: usize, m: &Message, now: f64) -> Heard {
        if k >= self.states.len() {
            return Heard::Nothing;
        }
        match m {
            Message::PlanAck(a) if a.plan_id == self.plan_id => {
                let completed = self.uplink.on_ack(k, *a, now);
                if completed {
                    return Heard::UplinkComplete;
                }
            }
            Message::Heartbeat(h) if h.plan_id == self.plan_id => {
                self.states[k] = Some(h.state);
                if let DroneState::Error { code } = h.state {
                    return Heard::Error(code);
                }
            }
            _ => {}
        }
        Heard::Nothing
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plans::reference_plans as plans;
    use protocol::{AckStatus, Heartbeat, PlanAck};

    fn commands(out: &[(usize, Message)]) -> Vec<(usize, Command)> {
        out.iter()
            .filter_map(|(k, m)| match m {
                Message::Command(c) => Some((*k, *c)),
                _ => None,
            })
            .collect()
    }

    const TIMEOUTS: (f64, f64) = (5.0, 3.0);

    #[test]
    fn launches_in_copies_once_every_drone_is_ready() {
        let plans = plans();
        let n = plans.len();
        let mut gs = GroundStation::new(&plans).expect("valid plans");
        let id = gs.plan_id();
        let swarm_us = |t: f64| (t * 1e6) as u64;
        let mut out = Vec::new();
        assert!(!gs.poll(0.0, TIMEOUTS, &swarm_us, &mut out));
        let complete = PlanAck {
            plan_id: id,
            status: AckStatus::Complete,
            missing: 0,
        };
        for k in 0..n {
            let heard = gs.on_message(k, &Message::PlanAck(complete), 0.1);
            assert_eq!(heard == Heard::UplinkComplete, k == n - 1);
        }
        let ready = |k: usize| {
            Message::Heartbeat(Heartbeat {
                state: DroneState::Ready,
                plan_id: id,
                drone_index: k as u8,
                round: 2,
                uptime_ms: 0,
            })
        };
        // Not before every drone is Ready.
        for k in 0..n - 1 {
            gs.on_message(k, &ready(k), 0.5);
        }
        out.clear();
        gs.poll(0.6, TIMEOUTS, &swarm_us, &mut out);
        assert!(gs.launch.is_none() && commands(&out).is_empty());
        gs.on_message(n - 1, &ready(n - 1), 0.7);
        // Scheduled at the first whole second 0.2 s ahead, copies 0.1 s apart.
        let mut sent = Vec::new();
        let mut firsts = 0;
        for tick in 70..300 {
            let now = f64::from(tick) * 0.01;
            out.clear();
            firsts += usize::from(gs.poll(now, TIMEOUTS, &swarm_us, &mut out));
            let c = commands(&out);
            if !c.is_empty() {
                assert_eq!(c.len(), n, "to every drone");
                assert!(c.iter().all(|(_, c)| c.action == CommandAction::Launch));
                sent.push((now, c[0].1));
            }
        }
        assert_eq!(gs.launch, Some((1.0, 1.0 + LAUNCH_LEAD_S)));
        assert_eq!(firsts, 1);
        assert_eq!(sent.len(), LAUNCH_COPIES as usize);
        for (i, (t, c)) in sent.iter().enumerate() {
            assert!((t - (1.0 + LAUNCH_COPY_SPACING_S * i as f64)).abs() < 0.011);
            assert_eq!(c.start_at, swarm_us(1.0 + LAUNCH_LEAD_S));
        }
        assert!(gs.outcome.is_none());
    }

    #[test]
    fn safe_outcomes_tell_every_drone_once() {
        let plans = plans();
        let n = plans.len();
        let swarm_us = |t: f64| (t * 1e6) as u64;
        // Nobody confirms: at the uplink timeout, Abort to everyone at once.
        let mut gs = GroundStation::new(&plans).expect("valid plans");
        let mut out = Vec::new();
        gs.poll(4.9, TIMEOUTS, &swarm_us, &mut out);
        assert!(gs.outcome.is_none());
        out.clear();
        gs.poll(5.0, TIMEOUTS, &swarm_us, &mut out);
        assert!(matches!(&gs.outcome, Some(Outcome::UplinkFailed(d)) if d.len() == n));
        let c = commands(&out);
        assert_eq!(c.len(), n);
        assert!(c.iter().all(|(_, c)| c.action == CommandAction::Abort));
        assert_eq!(gs.end_at, Some(5.0 + WIND_DOWN_S));
        // A failure the harness sees goes out on the next poll, and the
        // first outcome stands.
        let mut gs = GroundStation::new(&plans).expect("valid plans");
        gs.fail(Outcome::LaunchFailed(vec![1]), CommandAction::Hold, 2.0);
        gs.fail(Outcome::LaunchFailed(vec![2]), CommandAction::Abort, 2.1);
        assert!(matches!(&gs.outcome, Some(Outcome::LaunchFailed(d)) if d == &[1]));
        out.clear();
        gs.poll(2.2, TIMEOUTS, &swarm_us, &mut out);
        let c = commands(&out);
        assert_eq!(c.len(), n);
        assert!(c.iter().all(|(_, c)| c.action == CommandAction::Hold));
        assert!(out.len() == n, "no uplink after an outcome");
        out.clear();
        gs.poll(2.3, TIMEOUTS, &swarm_us, &mut out);
        assert!(out.is_empty());
    }
}
