//! Cooperative time reallocation: the drones agree on one interval vector Δt
//! that every drone's own trajectory can fly within the hard limits.
//!
//! # Algorithm (rounds of flooded max-consensus, then a commit)
//!
//! Round r has a *base* vector B_r that every drone holds bit for bit (B_0 is
//! the plan's uniform t_s). Each drone k computes its *contribution*
//! C_k,r = [`propose`](crate::stretch::propose)(own waypoints, B_r) ≥ B_r:
//! the least vector above B_r that its own trajectory can fly
//! ([`crate::stretch`]), equal to B_r exactly when B_r is already in its
//! feasible set. That rule is monotone in B_r, so the bases rise to the
//! least vector every drone accepts and never past it (docs/method.md,
//! "Per-interval stretch").
//! The round's result is M_r = max_k C_k,r, interval by interval, which is
//! computed by flooding: a drone keeps `acc` (the maximum of the
//! contributions it has folded in) and `known` (whose contributions those
//! are, the proposal's `agreed` mask), broadcasts both to its neighbours when
//! they change and every `retransmit`, and merges what it hears (max of
//! codes, union of masks). Max is exact on codes and idempotent, so
//! duplicates, reordering and any number of relays are harmless, and a drone
//! whose `known` covers every drone holds exactly M_r, the same bits as any
//! other drone that gets there. On a strongly connected graph every
//! contribution reaches everyone after at most diameter hops.
//!
//! Then B_{r+1} = M_r. If r ≥ 1 and M_r = B_r, every drone contributed B_r
//! unchanged, i.e. every drone has checked B_r against its own trajectory and
//! found it feasible: B_r is final. This test depends only on shared values,
//! so all drones decide it in the same round (round 0 never ends it, since
//! B_0 comes from each drone's own plan). From round
//! [`NegotiationConfig::uniform_from_round`] on, contributions use only a
//! uniform stretch of B_r; the maximum of such contributions is the largest
//! of them, which meets every drone's limits, so the next round ends it:
//! termination is guaranteed (8 rounds by default), and `max_rounds` from
//! the plan bounds it.
//!
//! A drone that finishes round r broadcasts M_r with a full mask once, and
//! answers any part of round r it hears from a neighbour that has not
//! finished (its `agreed` mask is incomplete) the same way, so laggards
//! catch up even after their neighbours moved on (a drone can lag at most
//! one round: finishing round r needs every drone's round-r contribution).
//!
//! A drone that found its final vector sends COMMIT (plan, round, length,
//! CRC-32 of the codes) and relays every COMMIT it knows, periodically, until
//! all its neighbours report Ready. It reaches [`Phase::Agreed`] when it
//! holds matching commits from every drone, so it knows every drone holds
//! the same vector; a commit with another digest is a
//! [`Failure::Disagreement`], which cannot happen unless messages were forged
//! or corrupted past every checksum, and stops the drone.
//!
//! Silence: if a round (or the commit phase) makes no progress for
//! `stall_timeout`, the drone fails with the set of drones it is missing
//! ([`Failure::Stalled`], [`Failure::CommitMissing`]); its node then
//! reports `Error` and does not fly. A drone never flies a vector that not
//! every drone has confirmed, so no two drones fly different timelines.

use core::fmt;

use protocol::messages::{Commit, Proposal, PROPOSAL_PART_LEN};
use protocol::negotiation::{split_proposal, ProposalMeta};
use protocol::{DroneMask, Message};

use crate::stretch::{propose, StretchMode};
use crate::time::{earliest, Duration, Instant};
use crate::timeline::{
    encode_interval, valid_code, Intervals, Limits, Timeline, TimelineError, Waypoints,
};
use crate::MAX_DRONES;

/// Parts a vector is sent in (2 for 63 intervals, 14 for 511): the
/// protocol's count for this build.
pub use protocol::negotiation::MAX_PROPOSAL_PARTS as MAX_PARTS;
/// Rounds allowed when the plan says 0.
pub const DEFAULT_MAX_ROUNDS: u16 = 32;
/// Default first round of the uniform fallback: rounds 0–5 use the
/// per-interval stretch, round 6 the uniform one, round 7 confirms, so
/// every negotiation ends within 8 rounds.
pub const DEFAULT_UNIFORM_FROM_ROUND: u16 = 6;
/// Longest interval a proposal may carry, in units of the plan's t_s. A
/// peer's part with a longer one is refused (counted in
/// [`NegotiationStats::rejected_absurd`]); a drone whose own trajectory would
/// need one fails with [`TimelineError::TooLong`] instead of proposing it.
pub const MAX_INTERVAL_STRETCH: f64 = 10.0;
const _: () = assert!(
    MAX_DRONES <= DroneMask::CAPACITY,
    "a mask holds every drone"
);

/// Timing and strategy of the negotiation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NegotiationConfig {
    /// Rebroadcast period of the current state (default 200 ms).
    pub retransmit: Duration,
    /// No progress for this long → the drone gives up with the missing
    /// drones (default 3 s).
    pub stall_timeout: Duration,
    /// First round whose contributions use the uniform stretch only, the
    /// fallback that ends the negotiation one round later whatever the
    /// trajectories (default [`DEFAULT_UNIFORM_FROM_ROUND`]; it is brought
    /// down to `max_rounds − 2` when the plan allows fewer rounds, so that
    /// the fallback always fits).
    pub uniform_from_round: u16,
}

impl NegotiationConfig {
    /// The defaults, usable in a `const`.
    pub const DEFAULT: NegotiationConfig = NegotiationConfig {
        retransmit: Duration::from_millis(200),
        stall_timeout: Duration::from_secs(3),
        uniform_from_round: DEFAULT_UNIFORM_FROM_ROUND,
    };
}

impl Default for NegotiationConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What one negotiation is about.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup {
    /// Plan negotiated about.
    pub plan_id: u32,
    /// Number of drones M.
    pub n_drones: u8,
    /// This drone's index.
    pub own_index: u8,
    /// Initial interval t_s.
    pub dt: f32,
    /// Hard limits.
    pub limits: Limits,
    /// k_e, the smallest stretch of a violating interval.
    pub stretch_factor: f64,
    /// Most rounds (0 = [`DEFAULT_MAX_ROUNDS`]).
    pub max_rounds: u16,
}

impl Setup {
    /// No plan yet: what a negotiator or node holds before its first plan.
    pub const NONE: Setup = Setup {
        plan_id: 0,
        n_drones: 0,
        own_index: 0,
        dt: 0.0,
        limits: Limits {
            v_max: 0.0,
            a_max: 0.0,
        },
        stretch_factor: 1.0,
        max_rounds: 0,
    };
}

/// Why a negotiation ended without a timeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// A round made no progress for the stall timeout; these drones'
    /// contributions were missing.
    Stalled {
        /// Drones not heard from (directly or relayed).
        missing: DroneMask,
    },
    /// The final vector is known, but these drones' commits never arrived.
    CommitMissing {
        /// Drones whose commit is missing.
        missing: DroneMask,
    },
    /// `max_rounds` rounds without agreement.
    RoundsExceeded,
    /// A drone committed another vector.
    Disagreement {
        /// The drone.
        peer: u8,
    },
    /// A neighbour reported an error for this plan.
    PeerFailed {
        /// The drone.
        peer: u8,
    },
    /// The waypoints or the plan's t_s cannot form a timeline.
    Setup(TimelineError),
}

impl Failure {
    /// The lowest drone index the failure names (0xFF if none).
    pub fn peer(&self) -> u8 {
        let lowest = |m: DroneMask| {
            if m.is_empty() {
                0xFF
            } else {
                m.lowest().unwrap_or(0xFF)
            }
        };
        match *self {
            Failure::Stalled { missing } | Failure::CommitMissing { missing } => lowest(missing),
            Failure::Disagreement { peer } | Failure::PeerFailed { peer } => peer,
            Failure::RoundsExceeded | Failure::Setup(_) => 0xFF,
        }
    }
}

/// A drone set printed as its indices, `{0, 3, 17}`.
struct Drones(DroneMask);

impl fmt::Display for Drones {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("{")?;
        for (i, k) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{k}")?;
        }
        f.write_str("}")
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Stalled { missing } => {
                write!(
                    f,
                    "negotiation stalled, missing drones {}",
                    Drones(*missing)
                )
            }
            Failure::CommitMissing { missing } => {
                write!(f, "commit missing from drones {}", Drones(*missing))
            }
            Failure::RoundsExceeded => f.write_str("no agreement within max_rounds"),
            Failure::Disagreement { peer } => write!(f, "drone {peer} committed another vector"),
            Failure::PeerFailed { peer } => write!(f, "drone {peer} reported an error"),
            Failure::Setup(e) => write!(f, "cannot form a timeline: {e}"),
        }
    }
}

impl core::error::Error for Failure {}

/// Where the negotiation stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Nothing to negotiate.
    Idle,
    /// Rounds in progress.
    Running,
    /// Final vector found; collecting every drone's commit.
    Committed,
    /// Every drone committed the same vector: [`Negotiator::timeline`] is final.
    Agreed,
    /// Gave up; the drone must not fly this plan.
    Failed(Failure),
}

/// Counters for reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct NegotiationStats {
    /// Rounds completed.
    pub rounds: u16,
    /// PROPOSAL parts sent (including help for laggards).
    pub proposals_sent: u32,
    /// COMMITs sent (own and relayed).
    pub commits_sent: u32,
    /// Round results sent to neighbours that lagged behind.
    pub helps_sent: u32,
    /// Negotiation messages received for this plan.
    pub received: u32,
    /// Parts or commits refused, for any of the reasons below.
    pub rejected: u32,
    /// Parts or commits whose shape does not fit the negotiation (interval
    /// count, offset, part length, sender).
    pub rejected_malformed: u32,
    /// Parts with an interval that is not a positive finite `f32` (NaN,
    /// infinite, zero, negative).
    pub rejected_invalid: u32,
    /// Parts with an interval above [`MAX_INTERVAL_STRETCH`] × t_s.
    pub rejected_absurd: u32,
}

impl NegotiationStats {
    /// All counters 0, usable in a `const`.
    pub const ZERO: NegotiationStats = NegotiationStats {
        rounds: 0,
        proposals_sent: 0,
        commits_sent: 0,
        helps_sent: 0,
        received: 0,
        rejected: 0,
        rejected_malformed: 0,
        rejected_invalid: 0,
        rejected_absurd: 0,
    };
}

/// The negotiation state machine of one drone (fixed size, no allocation).
#[derive(Debug, Clone)]
pub struct Negotiator {
    cfg: NegotiationConfig,
    setup: Setup,
    phase: Phase,
    /// Own waypoints and the current base B_r (the final vector once committed).
    timeline: Timeline,
    round: u16,
    acc: Intervals,
    known: [DroneMask; MAX_PARTS],
    help_due: bool,
    send_due: bool,
    next_send: Instant,
    next_help: Instant,
    last_progress: Instant,
    /// Drones whose commit (with digest `commit_digest[k]`) was received.
    commit_seen: DroneMask,
    commit_digest: [u32; MAX_DRONES],
    commit_round: [u16; MAX_DRONES],
    /// Commits (own included) not relayed since they became known.
    commit_fresh: DroneMask,
    /// Drones that sent us proposals directly.
    neighbours: DroneMask,
    /// Drones whose heartbeat says Ready (or later) for this plan.
    ready_peers: DroneMask,
    stats: NegotiationStats,
}

impl Default for Negotiator {
    fn default() -> Self {
        Self::new(NegotiationConfig::default())
    }
}

impl Negotiator {
    /// An idle negotiator.
    pub const fn new(cfg: NegotiationConfig) -> Self {
        Negotiator {
            cfg,
            setup: Setup::NONE,
            phase: Phase::Idle,
            timeline: Timeline {
                waypoints: Waypoints::EMPTY,
                intervals: Intervals::EMPTY,
            },
            round: 0,
            acc: Intervals::EMPTY,
            known: [DroneMask::EMPTY; MAX_PARTS],
            help_due: false,
            send_due: false,
            next_send: Instant::ZERO,
            next_help: Instant::ZERO,
            last_progress: Instant::ZERO,
            commit_seen: DroneMask::EMPTY,
            commit_digest: [0; MAX_DRONES],
            commit_round: [0; MAX_DRONES],
            commit_fresh: DroneMask::EMPTY,
            neighbours: DroneMask::EMPTY,
            ready_peers: DroneMask::EMPTY,
            stats: NegotiationStats::ZERO,
        }
    }

    /// Starts negotiating `setup.plan_id` with this drone's `waypoints`.
    /// Fails (and the phase becomes [`Phase::Failed`]) if they cannot form a
    /// timeline with the plan's t_s.
    pub fn start(
        &mut self,
        now: Instant,
        setup: Setup,
        waypoints: &Waypoints,
    ) -> Result<(), Failure> {
        let cfg = self.cfg;
        *self = Self::new(cfg);
        self.setup = setup;
        let base = Intervals::uniform(waypoints.len().saturating_sub(1), setup.dt)
            .and_then(|b| Timeline::new(*waypoints, b));
        let usable = setup.n_drones >= 1
            && usize::from(setup.n_drones) <= MAX_DRONES
            && setup.own_index < setup.n_drones;
        match base {
            Ok(t) if usable => self.timeline = t,
            Ok(_) => return Err(self.fail(Failure::Setup(TimelineError::Mismatch))),
            Err(e) => return Err(self.fail(Failure::Setup(e))),
        }
        self.phase = Phase::Running;
        self.enter_round(now, 0);
        self.settle(now);
        match self.phase {
            Phase::Failed(f) => Err(f),
            _ => Ok(()),
        }
    }

    /// Stops and forgets the negotiation.
    pub fn reset(&mut self) {
        *self = Self::new(self.cfg);
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Current round.
    pub fn round(&self) -> u16 {
        self.round
    }

    /// Plan negotiated about (0 when idle).
    pub fn plan_id(&self) -> u32 {
        self.setup.plan_id
    }

    /// Counters.
    pub fn stats(&self) -> NegotiationStats {
        self.stats
    }

    /// The agreed timeline, once every drone committed it.
    pub fn timeline(&self) -> Option<&Timeline> {
        (self.phase == Phase::Agreed).then_some(&self.timeline)
    }

    /// The final vector once this drone found it (before every commit is in).
    pub fn final_intervals(&self) -> Option<&Intervals> {
        matches!(self.phase, Phase::Committed | Phase::Agreed).then_some(&self.timeline.intervals)
    }

    /// Drones whose matching commit this drone holds (itself included).
    pub fn committed(&self) -> DroneMask {
        match self.phase {
            Phase::Committed | Phase::Agreed => self.commit_seen.with(self.setup.own_index),
            _ => DroneMask::EMPTY,
        }
    }

    fn all(&self) -> DroneMask {
        DroneMask::first(usize::from(self.setup.n_drones))
    }

    fn parts(&self) -> usize {
        self.timeline.intervals.len().div_ceil(PROPOSAL_PART_LEN)
    }

    fn fail(&mut self, f: Failure) -> Failure {
        self.phase = Phase::Failed(f);
        f
    }

    /// Drones whose contribution to the current round is still missing
    /// (empty unless running).
    pub fn missing(&self) -> DroneMask {
        if self.phase != Phase::Running {
            return DroneMask::EMPTY;
        }
        let have = self.known[..self.parts()]
            .iter()
            .fold(self.all(), |m, k| m.and(*k));
        self.all().minus(have)
    }

    /// Fails the negotiation from outside (e.g. a neighbour's error heartbeat).
    pub fn abort(&mut self, f: Failure) {
        if matches!(self.phase, Phase::Running | Phase::Committed) {
            self.fail(f);
        }
    }

    /// A peer's heartbeat: `ready` if it reports Ready or later for this plan.
    pub fn peer_ready(&mut self, peer: u8, plan_id: u32, ready: bool) {
        if plan_id == self.setup.plan_id && ready && peer < self.setup.n_drones {
            self.ready_peers = self.ready_peers.with(peer);
        }
    }

    /// Sets up round `round` on the base already in `timeline.intervals`.
    fn enter_round(&mut self, now: Instant, round: u16) {
        self.round = round;
        let max_rounds = match self.setup.max_rounds {
            0 => DEFAULT_MAX_ROUNDS,
            r => r,
        };
        if round >= max_rounds {
            self.fail(Failure::RoundsExceeded);
            return;
        }
        let uniform_from = self
            .cfg
            .uniform_from_round
            .min(max_rounds.saturating_sub(2));
        let mode = if round >= uniform_from {
            StretchMode::Uniform
        } else {
            StretchMode::PerInterval
        };
        let s = &self.setup;
        match propose(
            &self.timeline.waypoints,
            &self.timeline.intervals,
            s.limits,
            s.stretch_factor,
            mode,
        ) {
            Ok(c) if c.max_code() <= self.interval_cap() => self.acc = c,
            Ok(_) => {
                self.fail(Failure::Setup(TimelineError::TooLong));
                return;
            }
            Err(e) => {
                self.fail(Failure::Setup(e));
                return;
            }
        }
        self.known = [DroneMask::EMPTY.with(self.setup.own_index); MAX_PARTS];
        self.send_due = true;
        self.last_progress = now;
    }

    /// Completes rounds while every contribution is in (at once for a lone
    /// drone): the result becomes the next base, or the final vector.
    fn settle(&mut self, now: Instant) {
        while self.phase == Phase::Running && self.round_complete() {
            self.stats.rounds = self.round.saturating_add(1);
            // Announce the result at once: a neighbour that still misses a
            // contribution completes the round without waiting for its
            // next retransmission (otherwise completion would crawl along a
            // line at one retransmit period per hop).
            self.help_due = true;
            self.next_help = now;
            if self.round >= 1 && self.acc == self.timeline.intervals {
                self.commit(now);
                return;
            }
            self.timeline.intervals = self.acc;
            self.enter_round(now, self.round.saturating_add(1));
        }
    }

    /// The code of the longest interval a proposal may carry.
    fn interval_cap(&self) -> u32 {
        encode_interval(f64::from(self.setup.dt) * MAX_INTERVAL_STRETCH)
    }

    /// Refuses a part unless it fits this negotiation and every interval is
    /// a positive finite `f32` no longer than the cap, counting the reason.
    fn accept_part(&mut self, p: &Proposal) -> bool {
        let n = self.timeline.intervals.len();
        let well_formed = p.check_shape(n).is_ok()
            && p.sender < self.setup.n_drones
            && p.sender != self.setup.own_index;
        let counter = if !well_formed {
            &mut self.stats.rejected_malformed
        } else if !p.intervals.iter().all(|&c| valid_code(c)) {
            &mut self.stats.rejected_invalid
        } else if p.intervals.iter().any(|&c| c > self.interval_cap()) {
            &mut self.stats.rejected_absurd
        } else {
            return true;
        };
        // Radio-driven counters saturate: a flood must not wrap (or, in a
        // debug build, panic) them.
        *counter = counter.saturating_add(1);
        self.stats.rejected = self.stats.rejected.saturating_add(1);
        false
    }

    fn round_complete(&self) -> bool {
        let all = self.all();
        self.known[..self.parts()].iter().all(|k| k.includes(all))
    }

    fn commit(&mut self, now: Instant) {
        self.phase = Phase::Committed;
        self.commit_fresh = self.commit_fresh.with(self.setup.own_index);
        self.last_progress = now;
        self.send_due = true;
        let digest = self.timeline.intervals.digest();
        for k in 0..self.setup.n_drones {
            if self.commit_seen.contains(k) && self.commit_digest[usize::from(k)] != digest {
                self.fail(Failure::Disagreement { peer: k });
                return;
            }
        }
        self.check_agreed();
    }

    fn check_agreed(&mut self) {
        if self.phase == Phase::Committed && self.committed().includes(self.all()) {
            self.phase = Phase::Agreed;
        }
    }

    /// Feeds a received message (anything but PROPOSAL and COMMIT is ignored).
    pub fn handle(&mut self, now: Instant, msg: &Message) {
        if matches!(self.phase, Phase::Idle | Phase::Failed(_)) {
            return;
        }
        match msg {
            Message::Proposal(p) if p.plan_id == self.setup.plan_id => self.on_part(now, p),
            Message::Commit(c) if c.plan_id == self.setup.plan_id => self.on_commit(now, c),
            _ => {}
        }
    }

    fn on_part(&mut self, now: Instant, p: &Proposal) {
        self.stats.received = self.stats.received.saturating_add(1);
        if !self.accept_part(p) {
            return;
        }
        let offset = usize::from(p.offset);
        self.neighbours = self.neighbours.with(p.sender);
        let part = offset / PROPOSAL_PART_LEN;
        let all = self.all();
        let theirs = p.agreed.and(all);
        let lagging = !theirs.includes(all) || p.stable_rounds == 0;
        match self.phase {
            Phase::Running if p.round == self.round => {
                let grew = self.acc.merge_max(offset, &p.intervals);
                let known = self.known[part].or(theirs);
                if known != self.known[part] {
                    self.known[part] = known;
                    self.last_progress = now;
                    self.send_due = true;
                }
                if grew {
                    self.send_due = true;
                }
                self.settle(now);
            }
            // A neighbour still in the round this drone finished last (or,
            // once committed, in the final round): help it. Any part it
            // broadcasts itself (not a round result, which carries
            // `stable_rounds` 1) says it has not finished, even one whose
            // own mask is full: its other part may be what it misses, and
            // that part is the one that signing's replay check drops when
            // the two frames of a vector arrive out of order.
            // `round` comes from the radio: u16::MAX must not wrap to 0.
            Phase::Running if p.round.checked_add(1) == Some(self.round) && lagging => {
                self.help_due = true;
            }
            Phase::Committed | Phase::Agreed if p.round == self.round && lagging => {
                self.help_due = true;
            }
            _ => {}
        }
    }

    fn on_commit(&mut self, now: Instant, c: &Commit) {
        self.stats.received = self.stats.received.saturating_add(1);
        let n = self.timeline.intervals.len();
        if usize::from(c.n_intervals) != n || c.sender >= self.setup.n_drones {
            self.stats.rejected = self.stats.rejected.saturating_add(1);
            self.stats.rejected_malformed = self.stats.rejected_malformed.saturating_add(1);
            return;
        }
        if c.sender == self.setup.own_index {
            return; // our own, relayed back
        }
        let k = usize::from(c.sender);
        if self.commit_seen.contains(c.sender) {
            if self.commit_digest[k] != c.vector_crc {
                self.fail(Failure::Disagreement { peer: c.sender });
            }
            return;
        }
        self.commit_seen = self.commit_seen.with(c.sender);
        self.commit_digest[k] = c.vector_crc;
        self.commit_round[k] = c.round;
        self.commit_fresh = self.commit_fresh.with(c.sender);
        self.send_due = true; // relay it
        if matches!(self.phase, Phase::Committed | Phase::Agreed) {
            if c.vector_crc != self.timeline.intervals.digest() {
                self.fail(Failure::Disagreement { peer: c.sender });
                return;
            }
            self.last_progress = now;
            self.check_agreed();
        }
    }

    /// Sends what is due through `out` (every message goes to the peers) and
    /// checks the timeouts. Returns when it wants to be polled next.
    pub fn poll(&mut self, now: Instant, out: &mut impl FnMut(&Message)) -> Option<Instant> {
        match self.phase {
            Phase::Idle | Phase::Failed(_) => return None,
            Phase::Running => {
                if now.saturating_since(self.last_progress) > self.cfg.stall_timeout {
                    let missing = self.missing();
                    self.fail(Failure::Stalled { missing });
                    return None;
                }
                if self.send_due || now >= self.next_send {
                    let (round, acc, known) = (self.round, self.acc, self.known);
                    self.send_vector(round, &acc, known, 0, out);
                    self.relay_commits(now >= self.next_send, out);
                    self.after_send(now);
                }
            }
            Phase::Committed => {
                if now.saturating_since(self.last_progress) > self.cfg.stall_timeout {
                    let missing = self.all().minus(self.committed());
                    self.fail(Failure::CommitMissing { missing });
                    return None;
                }
                if self.send_due || now >= self.next_send {
                    self.relay_commits(now >= self.next_send, out);
                    self.after_send(now);
                }
            }
            Phase::Agreed => {
                let waiting = !self.ready_peers.includes(self.neighbours);
                if waiting && (self.send_due || now >= self.next_send) {
                    self.relay_commits(now >= self.next_send, out);
                    self.after_send(now);
                }
            }
        }
        if self.help_due && now >= self.next_help && self.round_done_vector().is_some() {
            if let Some((round, v)) = self.round_done_vector() {
                let full = [self.all(); MAX_PARTS];
                self.stats.helps_sent = self.stats.helps_sent.saturating_add(1);
                self.send_vector(round, &v, full, 1, out);
            }
            self.help_due = false;
            self.next_help = now + Duration::from_micros(self.cfg.retransmit.micros() / 2);
        }
        let help = self.help_due.then_some(self.next_help);
        let timeout = match self.phase {
            Phase::Running | Phase::Committed => Some(self.last_progress + self.cfg.stall_timeout),
            _ => None,
        };
        let send = match self.phase {
            Phase::Running | Phase::Committed => Some(self.next_send),
            Phase::Agreed if !self.ready_peers.includes(self.neighbours) => Some(self.next_send),
            _ => None,
        };
        earliest(earliest(help, timeout), send)
    }

    /// The latest complete round result this drone can hand to a laggard.
    fn round_done_vector(&self) -> Option<(u16, Intervals)> {
        match self.phase {
            Phase::Running if self.round >= 1 => Some((self.round - 1, self.timeline.intervals)),
            Phase::Committed | Phase::Agreed => Some((self.round, self.timeline.intervals)),
            _ => None,
        }
    }

    fn after_send(&mut self, now: Instant) {
        self.send_due = false;
        self.next_send = now + self.cfg.retransmit;
    }

    fn send_vector(
        &mut self,
        round: u16,
        v: &Intervals,
        known: [DroneMask; MAX_PARTS],
        stable_rounds: u16,
        out: &mut impl FnMut(&Message),
    ) {
        let meta = ProposalMeta {
            plan_id: self.setup.plan_id,
            round,
            sender: self.setup.own_index,
            agreed: DroneMask::EMPTY,
            stable_rounds,
        };
        let Ok(parts) = split_proposal(meta, v.codes()) else {
            return;
        };
        for (j, mut part) in parts.enumerate() {
            part.agreed = known[j.min(MAX_PARTS - 1)];
            self.stats.proposals_sent += 1;
            out(&Message::Proposal(part));
        }
    }

    /// Sends the commits that became known since the last call, or every
    /// known commit when `all` (the periodic retransmission).
    fn relay_commits(&mut self, all: bool, out: &mut impl FnMut(&Message)) {
        let n = self.timeline.intervals.len() as u16;
        let me = self.setup.own_index;
        let mut known = self.commit_seen;
        if matches!(self.phase, Phase::Committed | Phase::Agreed) {
            known = known.with(me);
        }
        let send = if all {
            known
        } else {
            known.and(self.commit_fresh)
        };
        self.commit_fresh = DroneMask::EMPTY;
        for k in 0..self.setup.n_drones {
            if !send.contains(k) {
                continue;
            }
            let (round, digest) = if k == me {
                (self.round, self.timeline.intervals.digest())
            } else {
                (
                    self.commit_round[usize::from(k)],
                    self.commit_digest[usize::from(k)],
                )
            };
            self.stats.commits_sent += 1;
            out(&Message::Commit(Commit {
                plan_id: self.setup.plan_id,
                round,
                sender: k,
                n_intervals: n,
                vector_crc: digest,
            }));
        }
    }
}
