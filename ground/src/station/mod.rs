//! The ground station's runtime: what flies real drones, and what `sitl`
//! drives in simulation. An I/O-free state machine in the style of
//! `onboard::Node`: [`GroundStation::poll`] takes the time (station seconds,
//! from any origin the driver keeps), the messages heard from the drones
//! (already decoded and authenticated, with the drone's formation index)
//! and returns what to send and when it next wants to be polled.
//!
//! It owns
//! - the plan uplink with the resends the acknowledgements ask for
//!   ([`GroundUplink`]);
//! - plan ids that always increase ([`PlanIds`]), so that a re-plan
//!   supersedes ([`GroundStation::replan`]);
//! - the launch: once every drone reports Ready (automatically, or when the
//!   driver calls [`GroundStation::request_launch`]) it sends
//!   [`LAUNCH_COPIES`] copies of the Launch with a shared start
//!   [`LAUNCH_LEAD_S`] after the first, on the drones' swarm clock;
//! - the ground's heartbeats, every drone's last state and when it was last
//!   heard;
//! - the safe outcomes, each with the command every drone is told: Abort
//!   when a drone never got or refused its plan, or the operator aborts;
//!   Hold when the negotiation failed or a drone did not start. Abort never
//!   goes to a drone that has reported its trajectory flown (Finished);
//! - drones lost in flight: one unheard for `lost_after_s` is declared
//!   lost, the others fly on, and once every other drone has finished the
//!   mission ends in [`Outcome::Lost`], naming it (no command: the lost
//!   drone's autopilot does its own fail-safe).
//!
//! What happened goes to [`GroundStation::take_events`] for the driver's
//! progress lines.

mod ids;
mod radio;
mod uplink;

pub use ids::{Exhausted, PlanIds, EPOCH_UNIX_S};
pub use radio::{GroundRadio, GROUND_COMPID, GROUND_SYSID};
pub use uplink::{AckOutcome, GroundUplink, UplinkStats, RESEND_S, SETTLE_S};

use protocol::{
    AckStatus, Command, CommandAction, Commit, DroneMask, DronePlan, DroneState, Heartbeat,
    Message, Timestamp, MAX_FRAME_LEN,
};

/// Copies of the Launch command the ground sends (each may be lost).
pub const LAUNCH_COPIES: u32 = 5;
/// Spacing of the Launch's copies, s.
pub const LAUNCH_COPY_SPACING_S: f64 = 0.1;
/// The shared start is this long after the Launch's first copy, s.
pub const LAUNCH_LEAD_S: f64 = 1.0;
/// Longest a Launch copy may take to arrive, ms: the copies span 0.4 s of
/// the 1 s lead, and 0.1 s is kept spare.
pub const LAUNCH_MAX_DELAY_MS: f64 = 500.0;
const _: () = assert!(
    (LAUNCH_COPIES - 1) as f64 * LAUNCH_COPY_SPACING_S + LAUNCH_MAX_DELAY_MS / 1e3 < LAUNCH_LEAD_S
);
/// Every drone must report Flying this long after the Launch's first copy, s.
pub const LAUNCH_TIMEOUT_S: f64 = 5.0;
/// The ground waits this much longer than the drones' own negotiation
/// timeout before it calls the negotiation failed, s.
pub const NEGOTIATION_GRACE_S: f64 = 10.0;
/// How long a run goes on after a safe outcome, so that its command
/// reaches the drones, s.
pub const WIND_DOWN_S: f64 = 0.5;
/// The ground's heartbeat period, s.
pub const HEARTBEAT_S: f64 = 1.0;
/// A drone not heard for this long in flight is declared lost (the default
/// of [`StationConfig::lost_after_s`]), s.
pub const SILENCE_S: f64 = 3.0;

/// Refuses a link whose delay could bring the Launch's last copy after
/// the shared start (a reordered datagram is held back by two more delays).
pub fn check_launch_margin(delay_ms: f64, jitter_ms: f64) -> Result<(), String> {
    let worst_delay = 3.0 * delay_ms + 2.0 * jitter_ms + 1.0;
    if worst_delay >= LAUNCH_MAX_DELAY_MS {
        return Err(format!(
            "network delay {delay_ms} ms with jitter {jitter_ms} ms: the launch command's copies could arrive more than 0.5 s late (keep 3·delay + 2·jitter < 500 ms)"
        ));
    }
    Ok(())
}

/// How the ground is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StationConfig {
    /// The drones that have not confirmed their plan this long after its
    /// first copies are named and every drone is told to abort, s.
    pub uplink_timeout_s: f64,
    /// The drones' own negotiation timeout (after their QP), s.
    pub negotiation_timeout_s: f64,
    /// Launch as soon as every drone is Ready; else wait for
    /// [`GroundStation::request_launch`].
    pub auto_launch: bool,
    /// The drones' swarm clock at station time 0, µs since the MAVLink
    /// signing epoch (the Launch's `start_at` is on that clock).
    pub swarm_clock_at_zero_us: u64,
    /// Period of the ground's heartbeats to the drones (`None`: none), s.
    pub heartbeat_s: Option<f64>,
    /// A drone not heard for this long after the shared start is declared
    /// lost, s (> 0).
    pub lost_after_s: f64,
}

impl Default for StationConfig {
    fn default() -> Self {
        StationConfig {
            uplink_timeout_s: 10.0,
            negotiation_timeout_s: 15.0,
            auto_launch: true,
            swarm_clock_at_zero_us: 0,
            heartbeat_s: Some(HEARTBEAT_S),
            lost_after_s: SILENCE_S,
        }
    }
}

/// How a mission ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Every drone flew the agreed trajectory.
    Flown,
    /// These drones never confirmed their plan: nobody flew (abort sent).
    UplinkFailed(Vec<usize>),
    /// These drones refused their plan, with why: nobody flew (abort sent).
    Refused(Vec<(usize, String)>),
    /// Negotiation did not complete: nobody flew; per drone what it reported.
    NegotiationFailed(Vec<(usize, String)>),
    /// The launch was sent but these drones did not start within
    /// [`LAUNCH_TIMEOUT_S`]: hold sent to everyone.
    LaunchFailed(Vec<usize>),
    /// The operator aborted (abort sent), with why.
    Aborted(String),
    /// These drones were lost in flight (not heard for `lost_after_s`, and
    /// still unheard); every other drone flew its trajectory. No command
    /// is sent: the lost drones' autopilots do their own fail-safe.
    Lost(Vec<usize>),
}

impl Outcome {
    /// Process exit code (`sitl run`, `ground fly`).
    pub fn exit_code(&self) -> i32 {
        match self {
            Outcome::Flown => 0,
            Outcome::UplinkFailed(_) => 6,
            Outcome::NegotiationFailed(_) => 7,
            Outcome::LaunchFailed(_) => 8,
            Outcome::Refused(_) => 9,
            Outcome::Aborted(_) => 10,
            Outcome::Lost(_) => 13,
        }
    }

    /// Its name in reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Flown => "flown",
            Outcome::UplinkFailed(_) => "uplink_failed",
            Outcome::Refused(_) => "refused",
            Outcome::NegotiationFailed(_) => "negotiation_failed",
            Outcome::LaunchFailed(_) => "launch_failed",
            Outcome::Aborted(_) => "aborted",
            Outcome::Lost(_) => "lost",
        }
    }

    /// One line (or a few) for the terminal.
    pub fn message(&self) -> String {
        let per_drone = |head: &str, d: &[(usize, String)]| {
            let mut s = String::from(head);
            for (k, why) in d {
                s.push_str(&format!("\n  drone {k}: {why}"));
            }
            s
        };
        match self {
            Outcome::Flown => "every drone flew the agreed trajectory".into(),
            Outcome::UplinkFailed(d) => format!(
                "drone(s) {d:?} never confirmed the plan: launch cancelled, abort sent, every drone holds at its start (safe outcome)"
            ),
            Outcome::Refused(d) => per_drone(
                "a drone refused its plan: launch cancelled, abort sent (safe outcome)",
                d,
            ),
            Outcome::LaunchFailed(d) => format!(
                "drone(s) {d:?} did not start within {LAUNCH_TIMEOUT_S} s of the launch command: hold sent to every drone (safe outcome)"
            ),
            Outcome::NegotiationFailed(d) => per_drone(
                "time reallocation did not complete: launch cancelled, every drone holds at its start (safe outcome)",
                d,
            ),
            Outcome::Aborted(why) => {
                format!("aborted ({why}): abort sent to every drone that had not finished")
            }
            Outcome::Lost(d) => format!(
                "drone(s) {d:?} lost in flight (not heard since): every other drone flew its trajectory; no command sent to the lost drone(s), whose autopilots hold or land by their own fail-safe: check where they are"
            ),
        }
    }
}

/// What happened, for the driver's progress lines.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// The last drone confirmed its plan.
    UplinkComplete,
    /// A drone refused its plan (the ack's status).
    Refused {
        /// The drone.
        drone: usize,
        /// Its acknowledgement's status.
        status: AckStatus,
    },
    /// A drone's heartbeat reports an onboard error.
    DroneError {
        /// The drone.
        drone: usize,
        /// Its error code.
        code: u16,
    },
    /// Every drone reports Ready: the launch can go.
    AllReady,
    /// The Launch's first copy went out; every drone starts at `start_s`
    /// (station s).
    LaunchSent {
        /// The shared start, station s.
        start_s: f64,
    },
    /// A drone in flight has not been heard for `lost_after_s`: declared
    /// lost.
    Lost {
        /// The drone.
        drone: usize,
    },
    /// A drone declared lost was heard again: no longer lost.
    Found {
        /// The drone.
        drone: usize,
    },
    /// Every drone reported its trajectory flown.
    Finished,
    /// A safe outcome was decided; its command goes out with this poll.
    Ended(Outcome),
}

/// Why a re-plan was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReplanError {
    /// The swarm is flying (launched and not finished): the drones would
    /// refuse a new plan in flight.
    InFlight,
    /// The plans are not valid, or not for this swarm size.
    Invalid(String),
    /// No plan id is left.
    Exhausted,
}

impl core::fmt::Display for ReplanError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ReplanError::InFlight => f.write_str(
                "the swarm is in flight: drones refuse a new plan until they have finished",
            ),
            ReplanError::Invalid(e) => write!(f, "{e}"),
            ReplanError::Exhausted => write!(f, "{Exhausted}"),
        }
    }
}

impl std::error::Error for ReplanError {}

/// The Launch, once scheduled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Launch {
    /// When its first copy goes out, station s.
    pub first_s: f64,
    /// The shared start, station s.
    pub start_s: f64,
}

/// The ground station of one swarm.
#[derive(Debug, Clone)]
pub struct GroundStation {
    cfg: StationConfig,
    ids: PlanIds,
    plans: Vec<DronePlan>,
    plan_id: u32,
    uplink: GroundUplink,
    uplink_from: Option<f64>,
    states: Vec<Option<DroneState>>,
    commits: Vec<Option<Commit>>,
    last_heard: Vec<Option<f64>>,
    /// Declared lost (unheard in flight for `lost_after_s`).
    silent: Vec<bool>,
    /// Since when every drone that is not lost has finished.
    survivors_done: Option<f64>,
    outcome: Option<Outcome>,
    launch: Option<Launch>,
    launch_requested: bool,
    launch_copies: u32,
    ready_reported: bool,
    finished: bool,
    cmd_seq: u16,
    pending: Option<CommandAction>,
    next_heartbeat: f64,
    end_at: Option<f64>,
    events: Vec<Event>,
}

/// The plans with `id` stamped on every one, checked for one swarm.
fn stamped(mut plans: Vec<DronePlan>, id: u32) -> Result<Vec<DronePlan>, String> {
    let n = plans.len();
    if n == 0 {
        return Err("no drone plans".into());
    }
    for (k, p) in plans.iter_mut().enumerate() {
        if usize::from(p.drone_index) != k || usize::from(p.n_drones) != n {
            return Err(format!(
                "plan {k} is for drone {} of {}, not drone {k} of {n}",
                p.drone_index, p.n_drones
            ));
        }
        p.plan_id = id;
    }
    Ok(plans)
}

impl GroundStation {
    /// The ground for one plan per drone (drone k at index k); the plans
    /// get the next id of `ids` (whatever id they carried).
    pub fn new(
        plans: Vec<DronePlan>,
        mut ids: PlanIds,
        cfg: StationConfig,
    ) -> Result<GroundStation, String> {
        let id = ids.issue().map_err(|e| e.to_string())?;
        let plans = stamped(plans, id)?;
        let uplink = GroundUplink::new(&plans)?;
        Ok(GroundStation::fresh(cfg, ids, plans, id, uplink))
    }

    /// A station at the start of the uplink of `plans` (stamped with `id`).
    fn fresh(
        cfg: StationConfig,
        ids: PlanIds,
        plans: Vec<DronePlan>,
        id: u32,
        uplink: GroundUplink,
    ) -> GroundStation {
        let n = plans.len();
        GroundStation {
            cfg,
            ids,
            plans,
            plan_id: id,
            uplink,
            uplink_from: None,
            states: vec![None; n],
            commits: vec![None; n],
            last_heard: vec![None; n],
            silent: vec![false; n],
            survivors_done: None,
            outcome: None,
            launch: None,
            launch_requested: false,
            launch_copies: 0,
            ready_reported: false,
            finished: false,
            cmd_seq: 0,
            pending: None,
            next_heartbeat: 0.0,
            end_at: None,
            events: Vec::new(),
        }
    }

    /// Replaces the plan before the launch (or after the flight): the new
    /// plans get a greater id, so every drone drops the old one and takes
    /// them whatever their content. Refused while the swarm is in flight.
    pub fn replan(&mut self, plans: Vec<DronePlan>) -> Result<u32, ReplanError> {
        if self.launch.is_some() && !self.finished && self.outcome.is_none() {
            return Err(ReplanError::InFlight);
        }
        if plans.len() != self.plans.len() {
            return Err(ReplanError::Invalid(format!(
                "{} plans for a swarm of {}",
                plans.len(),
                self.plans.len()
            )));
        }
        let mut ids = self.ids;
        let id = ids.issue().map_err(|_| ReplanError::Exhausted)?;
        let plans = stamped(plans, id).map_err(ReplanError::Invalid)?;
        let uplink = GroundUplink::new(&plans).map_err(ReplanError::Invalid)?;
        // What the drones' links and the command sequence are carries over.
        let mut next = GroundStation::fresh(self.cfg, ids, plans, id, uplink);
        next.last_heard = std::mem::take(&mut self.last_heard);
        next.cmd_seq = self.cmd_seq;
        next.next_heartbeat = self.next_heartbeat;
        *self = next;
        Ok(id)
    }

    /// The plan id being uplinked or flown.
    pub fn plan_id(&self) -> u32 {
        self.plan_id
    }

    /// The id source (to persist [`PlanIds::last`]).
    pub fn ids(&self) -> PlanIds {
        self.ids
    }

    /// The plans as sent (with their id).
    pub fn plans(&self) -> &[DronePlan] {
        &self.plans
    }

    /// Number of drones.
    pub fn drones(&self) -> usize {
        self.plans.len()
    }

    /// The uplink's state and figures.
    pub fn uplink(&self) -> &GroundUplink {
        &self.uplink
    }

    /// Counts one encoded frame of `len` bytes if it belongs to the uplink.
    pub fn count_sent(&mut self, m: &Message, len: usize) {
        self.uplink.count(m, len);
    }

    /// Drone k's last reported state for the current plan.
    pub fn state(&self, k: usize) -> Option<DroneState> {
        self.states.get(k).copied().flatten()
    }

    /// Drone k's commit of the current plan's negotiation, if heard: the
    /// round, length and digest of the interval vector it adopted.
    pub fn commit(&self, k: usize) -> Option<Commit> {
        self.commits.get(k).copied().flatten()
    }

    /// Whether drone k is lost (declared, and not heard again since).
    pub fn lost(&self, k: usize) -> bool {
        self.silent.get(k).copied().unwrap_or(false)
    }

    /// How the station is run.
    pub fn config(&self) -> &StationConfig {
        &self.cfg
    }

    /// When drone k was last heard, station s.
    pub fn last_heard(&self, k: usize) -> Option<f64> {
        self.last_heard.get(k).copied().flatten()
    }

    /// True once every drone's last heartbeat says Ready.
    pub fn all_ready(&self) -> bool {
        self.states.iter().all(|s| *s == Some(DroneState::Ready))
    }

    /// True once every drone reported its trajectory flown.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The launch, once scheduled.
    pub fn launch(&self) -> Option<Launch> {
        self.launch
    }

    /// The safe outcome, if one was decided.
    pub fn outcome(&self) -> Option<&Outcome> {
        self.outcome.as_ref()
    }

    /// When the driver should stop: [`WIND_DOWN_S`] after a safe outcome,
    /// or what the driver set with [`GroundStation::end_at`].
    pub fn end_time(&self) -> Option<f64> {
        self.end_at
    }

    /// Lets the driver end the run at `t` (e.g. it knows the trajectories'
    /// end); a safe outcome's wind-down is not extended.
    pub fn end_at(&mut self, t: f64) {
        if self.end_at.is_none() {
            self.end_at = Some(t);
        }
    }

    /// What happened since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// Asks for the launch (with `auto_launch` off): it goes once every
    /// drone is Ready. Errs naming the drones that are not.
    pub fn request_launch(&mut self) -> Result<(), String> {
        if self.outcome.is_some() {
            return Err("the mission has ended".into());
        }
        if !self.all_ready() {
            let not: Vec<usize> = (0..self.states.len())
                .filter(|&k| self.states[k] != Some(DroneState::Ready))
                .collect();
            return Err(format!("drone(s) {not:?} not Ready"));
        }
        self.launch_requested = true;
        Ok(())
    }

    /// Ends the mission in `outcome` (if it has not ended): `action` goes
    /// to every drone on the next [`poll`](Self::poll), and the run stops
    /// [`WIND_DOWN_S`] later.
    pub fn fail(&mut self, outcome: Outcome, action: CommandAction, now: f64) {
        if self.outcome.is_some() {
            return;
        }
        self.events.push(Event::Ended(outcome.clone()));
        self.outcome = Some(outcome);
        self.pending = Some(action);
        self.end_at = Some(now + WIND_DOWN_S);
    }

    /// The operator's abort: Abort to every drone (also after a flight).
    pub fn abort(&mut self, why: &str, now: f64) {
        if self.outcome.is_some() {
            // Already ended: the abort goes out anyway.
            self.pending = Some(CommandAction::Abort);
            return;
        }
        self.fail(Outcome::Aborted(why.into()), CommandAction::Abort, now);
    }

    fn command(&mut self, action: CommandAction, start_at: u64) -> Message {
        self.cmd_seq = self.cmd_seq.wrapping_add(1);
        Message::Command(Command {
            plan_id: self.plan_id,
            targets: self.targets(action),
            seq: self.cmd_seq,
            action,
            start_at,
        })
    }

    /// Who a command is for: an Abort never goes to a drone that reported
    /// its trajectory flown (it hovers at its end; an abort would only put
    /// it in error); everything else goes to every drone.
    fn targets(&self, action: CommandAction) -> DroneMask {
        if action != CommandAction::Abort {
            return DroneMask::ALL;
        }
        (0..self.states.len())
            .filter(|&k| self.states[k] != Some(DroneState::Finished))
            .fold(DroneMask::EMPTY, |m, k| m.with(k as u8))
    }

    fn to_all(&self, m: &Message, out: &mut Vec<(usize, Message)>) {
        out.extend((0..self.plans.len()).map(|k| (k, m.clone())));
    }

    fn on_message(&mut self, k: usize, m: &Message, now: f64) {
        if k >= self.plans.len() {
            return;
        }
        self.last_heard[k] = Some(now);
        if std::mem::take(&mut self.silent[k]) {
            self.events.push(Event::Found { drone: k });
        }
        match m {
            Message::PlanAck(a) if a.plan_id == self.plan_id => {
                match self.uplink.on_ack(k, *a, now) {
                    AckOutcome::SwarmComplete => self.events.push(Event::UplinkComplete),
                    AckOutcome::Refused(status) => {
                        self.events.push(Event::Refused { drone: k, status })
                    }
                    AckOutcome::Progress | AckOutcome::Confirmed => {}
                }
            }
            Message::Commit(c) if c.plan_id == self.plan_id && usize::from(c.sender) == k => {
                self.commits[k] = Some(*c);
            }
            Message::Heartbeat(h) if h.plan_id == self.plan_id => {
                let before = self.states[k];
                self.states[k] = Some(h.state);
                if let (DroneState::Error { code }, true) = (h.state, before != Some(h.state)) {
                    self.events.push(Event::DroneError { drone: k, code });
                }
            }
            _ => {}
        }
    }

    /// One step at station time `now`: takes `inbox` (drone index, message
    /// heard from it), appends what to send to `out` as (drone index,
    /// message), and returns when it next wants to be polled.
    pub fn poll<'m>(
        &mut self,
        now: f64,
        inbox: impl IntoIterator<Item = (usize, &'m Message)>,
        out: &mut Vec<(usize, Message)>,
    ) -> Option<f64> {
        for (k, m) in inbox {
            self.on_message(k, m, now);
        }
        let uplink_from = *self.uplink_from.get_or_insert(now);
        if self.outcome.is_none() {
            self.uplink.due(&self.plans, now, out);
            let refusals = self.uplink.refusals();
            if !refusals.is_empty() {
                let why = refusals
                    .into_iter()
                    .map(|(k, s)| (k, refusal_reason(s)))
                    .collect();
                self.fail(Outcome::Refused(why), CommandAction::Abort, now);
            } else if !self.uplink.all_confirmed() && now >= uplink_from + self.cfg.uplink_timeout_s
            {
                let missing = self.uplink.missing();
                self.fail(Outcome::UplinkFailed(missing), CommandAction::Abort, now);
            }
        }
        self.check_negotiation(now);
        if let Some(action) = self.pending.take() {
            if !self.targets(action).is_empty() {
                let m = self.command(action, 0);
                self.to_all(&m, out);
            }
        }
        if self.outcome.is_none() && self.all_ready() && !self.ready_reported {
            self.ready_reported = true;
            self.events.push(Event::AllReady);
        }
        let go = self.cfg.auto_launch || self.launch_requested;
        if self.launch.is_none() && self.outcome.is_none() && self.all_ready() && go {
            // First whole second at least 0.2 s ahead: copies go out in
            // [T, T + 0.5), and every drone starts LAUNCH_LEAD_S after T.
            let first = (now + 0.2).ceil();
            self.launch = Some(Launch {
                first_s: first,
                start_s: first + LAUNCH_LEAD_S,
            });
        }
        self.send_launch(now, out);
        self.check_flight(now);
        if let Some(period) = self.cfg.heartbeat_s {
            if now >= self.next_heartbeat {
                self.next_heartbeat = now + period;
                let hb = Message::Heartbeat(Heartbeat {
                    state: DroneState::Idle,
                    plan_id: self.plan_id,
                    drone_index: Heartbeat::NO_INDEX,
                    round: 0,
                    uptime_ms: (now.max(0.0) * 1e3) as u64 as u32,
                });
                self.to_all(&hb, out);
            }
        }
        self.next_poll(now, uplink_from)
    }

    fn check_negotiation(&mut self, now: f64) {
        let (Some(done), None, None) = (self.uplink.stats.complete_s, self.launch, &self.outcome)
        else {
            return;
        };
        // A drone's onboard error before the launch ends the mission
        // (unless the uplink is still the root cause).
        let errors: Vec<(usize, String)> = (0..self.states.len())
            .filter_map(|k| match self.states[k] {
                Some(DroneState::Error { code }) => Some((
                    k,
                    format!(
                        "onboard error 0x{code:04x}: {}; holding at the start",
                        onboard::node::error_code::describe(code)
                    ),
                )),
                _ => None,
            })
            .collect();
        if !errors.is_empty() {
            self.fail(Outcome::NegotiationFailed(errors), CommandAction::Hold, now);
            return;
        }
        // Drones that committed different vectors must not launch (the
        // drones detect it too; this is the ground's own check).
        let digests: Vec<(usize, u16, u32)> = (0..self.commits.len())
            .filter_map(|k| self.commits[k].map(|c| (k, c.n_intervals, c.vector_crc)))
            .collect();
        if let Some(&(_, n0, c0)) = digests.first() {
            if digests.iter().any(|&(_, n, c)| (n, c) != (n0, c0)) {
                let why = digests
                    .iter()
                    .map(|&(k, n, c)| (k, format!("committed {n} intervals, digest {c:08x}")))
                    .collect();
                self.fail(Outcome::NegotiationFailed(why), CommandAction::Hold, now);
                return;
            }
        }
        if now > done + self.cfg.negotiation_timeout_s + NEGOTIATION_GRACE_S {
            let late = now - done;
            let why = (0..self.states.len())
                .filter(|&k| self.states[k] != Some(DroneState::Ready))
                .map(|k| {
                    let state = self.states[k];
                    (
                        k,
                        format!("not ready after {late:.1} s (last heartbeat state: {state:?})"),
                    )
                })
                .collect();
            self.fail(Outcome::NegotiationFailed(why), CommandAction::Hold, now);
        }
    }

    fn send_launch(&mut self, now: f64, out: &mut Vec<(usize, Message)>) {
        let Some(l) = self.launch else {
            return;
        };
        if self.outcome.is_some()
            || self.launch_copies >= LAUNCH_COPIES
            || now + 1e-9 < l.first_s + LAUNCH_COPY_SPACING_S * f64::from(self.launch_copies)
        {
            return;
        }
        self.launch_copies += 1;
        let start_at = self.cfg.swarm_clock_at_zero_us + (l.start_s * 1e6).round() as u64;
        let m = self.command(CommandAction::Launch, start_at);
        self.to_all(&m, out);
        if self.launch_copies == 1 {
            self.events.push(Event::LaunchSent { start_s: l.start_s });
        }
    }

    fn check_flight(&mut self, now: f64) {
        let (Some(l), None) = (self.launch, &self.outcome) else {
            return;
        };
        if self.finished {
            return;
        }
        if self.states.iter().all(|s| *s == Some(DroneState::Finished)) {
            self.finished = true;
            self.events.push(Event::Finished);
            self.outcome = Some(Outcome::Flown);
            return;
        }
        let started = |s: Option<DroneState>| {
            matches!(
                s,
                Some(
                    DroneState::Flying
                        | DroneState::Finished
                        | DroneState::Holding
                        | DroneState::Deviating { .. }
                )
            )
        };
        if now > l.first_s + LAUNCH_TIMEOUT_S {
            let late: Vec<usize> = (0..self.states.len())
                .filter(|&k| !started(self.states[k]))
                .collect();
            if !late.is_empty() {
                self.fail(Outcome::LaunchFailed(late), CommandAction::Hold, now);
                return;
            }
        }
        if now > l.start_s {
            for k in 0..self.states.len() {
                let since = self.last_heard[k].map_or(l.start_s, |t| t.max(l.start_s));
                let quiet = now - since > self.cfg.lost_after_s;
                if quiet && !self.silent[k] && self.states[k] != Some(DroneState::Finished) {
                    self.silent[k] = true;
                    self.events.push(Event::Lost { drone: k });
                }
            }
        }
        // Every drone finished or lost, some lost: the survivors are done.
        // A lost drone whose radio was only out flies the same timeline and
        // finishes with them, so it gets `lost_after_s` more to be heard.
        let lost: Vec<usize> = (0..self.states.len()).filter(|&k| self.silent[k]).collect();
        let rest_finished = (0..self.states.len())
            .all(|k| self.silent[k] || self.states[k] == Some(DroneState::Finished));
        if lost.is_empty() || !rest_finished {
            self.survivors_done = None;
            return;
        }
        let done = *self.survivors_done.get_or_insert(now);
        if now >= done + self.cfg.lost_after_s {
            self.events.push(Event::Ended(Outcome::Lost(lost.clone())));
            self.outcome = Some(Outcome::Lost(lost));
            self.end_at = Some(now + WIND_DOWN_S);
        }
    }

    fn next_poll(&self, now: f64, uplink_from: f64) -> Option<f64> {
        let mut next: Vec<f64> = Vec::new();
        if self.outcome.is_none() {
            next.extend(self.uplink.next_due());
            if !self.uplink.all_confirmed() {
                next.push(uplink_from + self.cfg.uplink_timeout_s);
            }
            if let Some(l) = self.launch {
                if self.launch_copies < LAUNCH_COPIES {
                    next.push(l.first_s + LAUNCH_COPY_SPACING_S * f64::from(self.launch_copies));
                }
                next.push(l.first_s + LAUNCH_TIMEOUT_S + 1e-3);
            }
            if let Some(done) = self.survivors_done {
                next.push(done + self.cfg.lost_after_s);
            }
        }
        if self.cfg.heartbeat_s.is_some() {
            next.push(self.next_heartbeat);
        }
        next.extend(self.end_at);
        next.into_iter().map(|t| t.max(now)).reduce(f64::min)
    }
}

/// Why a drone refused its plan, from its acknowledgement.
pub fn refusal_reason(status: AckStatus) -> String {
    match status {
        AckStatus::Rejected(e) => format!("rejected the plan: {e}"),
        AckStatus::Refused(r) => format!("refused the plan: {r}"),
        AckStatus::Incomplete | AckStatus::Complete => format!("{status:?}"),
    }
}

// The radio's glue to the station sits beside the station, so that the
// radio (frames in, frames out) never names the station.
impl GroundRadio {
    /// Polls the station with what was heard and hands every frame it sends
    /// to `send` (drone index, bytes), counting the uplink's.
    pub fn poll(
        &mut self,
        gs: &mut GroundStation,
        now: f64,
        stamp: Timestamp,
        mut send: impl FnMut(usize, &[u8]),
    ) {
        let mut out = Vec::new();
        let heard = self.take_heard();
        gs.poll(now, heard.iter().map(|(k, m)| (*k, m)), &mut out);
        for (k, m) in out {
            let mut frame = [0u8; MAX_FRAME_LEN];
            if let Ok(n) = self.encode(&m, stamp, &mut frame) {
                gs.count_sent(&m, n);
                send(k, &frame[..n]);
            }
        }
    }
}

#[cfg(test)]
mod tests;
