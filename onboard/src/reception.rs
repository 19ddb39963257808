//! Plan reception: the drone's side of the chunked uplink.
//!
//! Wraps the protocol's [`PlanAssembler`] (which checks dimensions, chunk
//! placement, finiteness, ranges and the content digest) and adds what only
//! the onboard software knows: the QP needs at least 3 waypoints
//! ([`MIN_WAYPOINTS`]), and the plan's drone index must be the one this drone
//! was configured with, if any. A plan that fails either is rejected like any
//! other bad plan and acknowledged as such.
//!
//! It keeps no second copy of the plan (2.7 KB, which would break the
//! node's 64 KiB budget): the plan is only read while the QP is built; what
//! the node needs afterwards (identity, limits, t_s, k_e, max_rounds,
//! heading, ~40 B) it copies when it adopts the plan, and the trajectory
//! lives in the negotiation. A header with a larger plan id that makes the
//! assembler drop its plan therefore takes nothing away from a drone that
//! is negotiating or flying; a plan completed during a flight waits in the
//! assembler until the flight is over.
//!
//! Acknowledgements (PLAN_ACK, to the ground) follow `docs/protocol.md`: at
//! once when a plan completes or is rejected, again whenever the ground
//! resends a message of a plan already complete or rejected (it missed the
//! ack; at most one per [`ReceptionConfig::ack_min_gap`]), and while
//! assembling after [`ReceptionConfig::ack_quiet`] without uplink traffic,
//! then with doubling gaps up to [`ReceptionConfig::ack_max_interval`].

use protocol::messages::{AckStatus, PlanAck, Refusal};
use protocol::uplink::{AssemblyState, Ignored, Progress, UplinkError};
use protocol::{DronePlan, Message, MessageMask, PlanAssembler, PlanError};

use crate::time::{Duration, Instant};

/// Fewest waypoints the onboard QP accepts.
pub const MIN_WAYPOINTS: usize = 3;

/// A drone that has finished its flight takes a new plan only if the plan
/// starts this close to where it hovers, m.
pub const START_TOLERANCE_M: f32 = 0.5;

/// Whether the drone can take a new plan now (set by the node every poll).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Availability {
    /// On the ground or waiting: any newer plan is taken.
    Free,
    /// Flying a trajectory (or holding on it): a new plan is refused with
    /// [`Refusal::Airborne`]; the drone never switches trajectories in flight.
    Airborne,
    /// Finished its flight and hovering at this point (plan ENU, m): a new
    /// plan is taken only if it starts within [`START_TOLERANCE_M`].
    HoveringAt([f32; 3]),
}

/// Acknowledgement timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReceptionConfig {
    /// Quiet time after the last uplink message before acknowledging an
    /// incomplete plan (default 200 ms).
    pub ack_quiet: Duration,
    /// Longest gap between repeated acks of an incomplete plan (default 3.2 s).
    pub ack_max_interval: Duration,
    /// Shortest gap between two acks (default 50 ms).
    pub ack_min_gap: Duration,
}

impl ReceptionConfig {
    /// The defaults, usable in a `const`.
    pub const DEFAULT: ReceptionConfig = ReceptionConfig {
        ack_quiet: Duration::from_millis(200),
        ack_max_interval: Duration::from_millis(3200),
        ack_min_gap: Duration::from_millis(50),
    };
}

impl Default for ReceptionConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What reception reports in the drone's status.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReceptionStatus {
    /// No plan seen.
    Idle,
    /// A plan is being received.
    Assembling {
        /// Its id.
        plan_id: u32,
        /// Missing uplink messages (bit 0 header, bit 1 + i chunk i).
        missing: MessageMask,
    },
    /// The plan is complete and valid.
    Complete {
        /// Its id.
        plan_id: u32,
    },
    /// The plan was refused; it is never planned from.
    Rejected {
        /// Its id.
        plan_id: u32,
        /// Why.
        error: PlanError,
    },
    /// The plan is larger than this build holds; the ack names the capacity.
    OverCapacity {
        /// Its id.
        plan_id: u32,
    },
}

/// What one message changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReceptionEvent {
    /// Nothing the drone needs to act on.
    Nothing,
    /// A header of a new plan arrived.
    Started {
        /// Its id.
        plan_id: u32,
    },
    /// A plan is complete and valid: [`Reception::plan`] returns it.
    Completed {
        /// Its id.
        plan_id: u32,
    },
    /// A plan was refused.
    Rejected {
        /// Its id.
        plan_id: u32,
        /// Why.
        error: PlanError,
    },
    /// A valid-looking plan was refused for what the drone is doing.
    Refused {
        /// Its id.
        plan_id: u32,
        /// Why.
        refusal: Refusal,
    },
}

/// Counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ReceptionStats {
    /// Uplink messages addressed to this drone.
    pub uplink_messages: u32,
    /// Of those, duplicates.
    pub duplicates: u32,
    /// Conflicting copies or misplaced chunks.
    pub refused: u32,
    /// Uplink messages of a new plan refused for what the drone was doing.
    pub refused_busy: u32,
    /// PLAN_ACKs sent.
    pub acks_sent: u32,
}

/// The drone's plan receiver (fixed size).
#[derive(Debug, Clone)]
pub struct Reception {
    cfg: ReceptionConfig,
    expected_index: Option<u8>,
    own_sysid: u8,
    assembler: PlanAssembler,
    /// Onboard rejection of the plan the assembler completed.
    own_reject: Option<(u32, PlanError)>,
    availability: Availability,
    /// The last plan refused for what the drone was doing.
    busy_refusal: Option<(u32, Refusal)>,
    ack_at: Option<Instant>,
    ack_interval: Duration,
    last_ack: Option<Instant>,
    stats: ReceptionStats,
}

impl Reception {
    /// A receiver for the drone with MAVLink system id `own_sysid`; if
    /// `expected_index` is set, plans for another formation index are refused.
    pub const fn new(cfg: ReceptionConfig, own_sysid: u8, expected_index: Option<u8>) -> Self {
        Reception {
            cfg,
            expected_index,
            own_sysid,
            assembler: PlanAssembler::new(own_sysid),
            own_reject: None,
            availability: Availability::Free,
            busy_refusal: None,
            ack_at: None,
            ack_interval: cfg.ack_quiet,
            last_ack: None,
            stats: ReceptionStats {
                uplink_messages: 0,
                duplicates: 0,
                refused: 0,
                refused_busy: 0,
                acks_sent: 0,
            },
        }
    }

    /// The complete plan, once it passed every check (the protocol's and
    /// the onboard ones).
    pub fn plan(&self) -> Option<&DronePlan> {
        match self.own_reject {
            Some((id, _)) if id == self.assembler.plan_id() => None,
            _ => self.assembler.plan(),
        }
    }

    /// Counters.
    pub fn stats(&self) -> ReceptionStats {
        self.stats
    }

    /// The plan being (or last) received, as reported in the status.
    pub fn status(&self) -> ReceptionStatus {
        let plan_id = self.assembler.plan_id();
        if let Some((id, error)) = self.own_reject {
            if id == plan_id {
                return ReceptionStatus::Rejected { plan_id, error };
            }
        }
        match self.assembler.state() {
            AssemblyState::Empty => ReceptionStatus::Idle,
            AssemblyState::Assembling => ReceptionStatus::Assembling {
                plan_id,
                missing: self.assembler.missing(),
            },
            AssemblyState::Complete => ReceptionStatus::Complete { plan_id },
            AssemblyState::Rejected(error) => ReceptionStatus::Rejected { plan_id, error },
            AssemblyState::OverCapacity => ReceptionStatus::OverCapacity { plan_id },
        }
    }

    /// Id of the plan being received or last received (0 = none).
    pub fn current_plan_id(&self) -> u32 {
        self.assembler.plan_id()
    }

    /// Says what the drone is doing (see [`Availability`]).
    pub fn set_availability(&mut self, a: Availability) {
        self.availability = a;
    }

    /// The acknowledgement that describes the current status.
    pub fn ack(&self) -> Option<PlanAck> {
        if let Some((plan_id, refusal)) = self.busy_refusal {
            return Some(PlanAck {
                plan_id,
                status: AckStatus::Refused(refusal),
                missing: MessageMask::EMPTY,
            });
        }
        match self.status() {
            ReceptionStatus::Rejected { plan_id, error } => Some(PlanAck {
                plan_id,
                status: AckStatus::Rejected(error),
                missing: MessageMask::EMPTY,
            }),
            _ => self.assembler.ack(),
        }
    }

    /// Forgets the plan id (e.g. the ground restarted its counter); the own
    /// copy of the last plan is kept.
    pub fn reset_ids(&mut self) {
        self.assembler.reset();
        self.own_reject = None;
        self.busy_refusal = None;
    }

    /// The refusal a message of another plan than the one held meets,
    /// given what the drone is doing.
    fn refusal(&self, msg: &Message) -> Option<(u32, Refusal)> {
        let (target, plan_id, start) = match msg {
            Message::PlanHeader(h) => (h.target, h.plan_id, Some(h.start)),
            Message::PlanChunk(c) => (c.target, c.plan_id, None),
            _ => return None,
        };
        if target != self.own_sysid || plan_id == self.assembler.plan_id() {
            return None;
        }
        match self.availability {
            Availability::Free => None,
            Availability::Airborne => Some((plan_id, Refusal::Airborne)),
            // A chunk before its header cannot be checked: refused until
            // the header shows where the plan starts.
            Availability::HoveringAt(here) => match start {
                Some(s) => {
                    let d2: f32 = (0..3).map(|i| (s[i] - here[i]) * (s[i] - here[i])).sum();
                    (d2.is_nan() || d2 > START_TOLERANCE_M * START_TOLERANCE_M)
                        .then_some((plan_id, Refusal::StartAway))
                }
                None => Some((plan_id, Refusal::StartAway)),
            },
        }
    }

    /// Feeds any message; only plan headers and chunks do something.
    pub fn handle(&mut self, now: Instant, msg: &Message) -> ReceptionEvent {
        if !matches!(msg, Message::PlanHeader(_) | Message::PlanChunk(_)) {
            return ReceptionEvent::Nothing;
        }
        if let Some((plan_id, refusal)) = self.refusal(msg) {
            self.stats.uplink_messages += 1;
            self.stats.refused_busy += 1;
            let first = self.busy_refusal != Some((plan_id, refusal));
            self.busy_refusal = Some((plan_id, refusal));
            self.ack_now(now);
            return if first {
                ReceptionEvent::Refused { plan_id, refusal }
            } else {
                ReceptionEvent::Nothing
            };
        }
        self.busy_refusal = None;
        let result = self.assembler.handle(msg);
        if let Ok(Progress::Ignored(Ignored::OtherTarget | Ignored::NotUplink)) = result {
            return ReceptionEvent::Nothing;
        }
        // Radio-driven counters saturate.
        self.stats.uplink_messages = self.stats.uplink_messages.saturating_add(1);
        let plan_id = self.assembler.plan_id();
        match result {
            Ok(Progress::NewPlan) => {
                self.own_reject = None;
                self.ack_later(now);
                ReceptionEvent::Started { plan_id }
            }
            Ok(Progress::Stored) => {
                self.ack_later(now);
                ReceptionEvent::Nothing
            }
            Ok(Progress::Complete) => {
                self.ack_now(now);
                let Some(plan) = self.assembler.plan() else {
                    return ReceptionEvent::Nothing;
                };
                match self.onboard_check(plan) {
                    Ok(()) => ReceptionEvent::Completed { plan_id },
                    Err(error) => {
                        self.own_reject = Some((plan_id, error));
                        ReceptionEvent::Rejected { plan_id, error }
                    }
                }
            }
            Ok(Progress::Duplicate | Progress::Ignored(_)) => {
                self.stats.duplicates = self.stats.duplicates.saturating_add(1);
                match self.assembler.state() {
                    // The ground resends: it has not seen our ack.
                    AssemblyState::Complete
                    | AssemblyState::Rejected(_)
                    | AssemblyState::OverCapacity => self.ack_now(now),
                    _ => self.ack_later(now),
                }
                ReceptionEvent::Nothing
            }
            Err(UplinkError::Rejected(error)) => {
                self.ack_now(now);
                ReceptionEvent::Rejected { plan_id, error }
            }
            // Too large for this build: answered at once with the capacity
            // (the ground reports which drone refused and why).
            Err(UplinkError::OverCapacity(refusal)) => {
                self.own_reject = None;
                self.ack_now(now);
                ReceptionEvent::Refused { plan_id, refusal }
            }
            Err(UplinkError::Conflict | UplinkError::BadChunk) => {
                self.stats.refused = self.stats.refused.saturating_add(1);
                self.ack_later(now);
                ReceptionEvent::Nothing
            }
        }
    }

    fn onboard_check(&self, plan: &DronePlan) -> Result<(), PlanError> {
        plan.validate()?;
        if plan.waypoints() < MIN_WAYPOINTS {
            return Err(PlanError::WaypointCount);
        }
        if let Some(k) = self.expected_index {
            if plan.drone_index != k {
                return Err(PlanError::DroneIndex);
            }
        }
        Ok(())
    }

    fn ack_now(&mut self, now: Instant) {
        let earliest = self.last_ack.map_or(now, |t| t + self.cfg.ack_min_gap);
        self.ack_at = Some(earliest.max(now));
        self.ack_interval = self.cfg.ack_quiet;
    }

    fn ack_later(&mut self, now: Instant) {
        self.ack_interval = self.cfg.ack_quiet;
        self.ack_at = Some(now + self.cfg.ack_quiet);
    }

    /// Sends the acknowledgement when due (to the ground). Returns the next
    /// instant it wants to be polled at.
    pub fn poll(&mut self, now: Instant, out: &mut impl FnMut(&Message)) -> Option<Instant> {
        let due = self.ack_at?;
        if now < due {
            return Some(due);
        }
        if let Some(ack) = self.ack() {
            self.stats.acks_sent += 1;
            out(&Message::PlanAck(ack));
        }
        self.last_ack = Some(now);
        self.ack_at = match self.status() {
            ReceptionStatus::Assembling { .. } => {
                let next = now + self.ack_interval;
                let doubled = Duration::from_micros(self.ack_interval.micros().saturating_mul(2));
                self.ack_interval = doubled.min(self.cfg.ack_max_interval);
                Some(next)
            }
            _ => None,
        };
        self.ack_at
    }
}
