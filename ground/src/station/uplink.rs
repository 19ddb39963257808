//! The ground's side of the plan uplink: first copies of every drone's
//! frames, resends of what each acknowledgement reports missing, and who has
//! confirmed.
//!
//! Policy: everything a drone still lacks goes again every [`RESEND_S`];
//! an acknowledgement that reports something new brings the next resend
//! forward, but not to less than [`SETTLE_S`] after the last copies, which
//! need that long to land before their absence means anything.

use protocol::uplink::PlanUplink;
use protocol::{AckStatus, DronePlan, Message, PlanAck};

/// Interval between resends to a drone that has not confirmed, s.
pub const RESEND_S: f64 = 0.3;
/// Shortest time between a drone's copies and a resend an ack brings
/// forward, s.
pub const SETTLE_S: f64 = 0.1;

/// Uplink figures.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UplinkStats {
    /// Frames sent by the ground (first copies and resends).
    pub frames: u64,
    /// Of which resends.
    pub resent: u64,
    /// Bytes sent.
    pub bytes: u64,
    /// When the last drone confirmed, station s.
    pub complete_s: Option<f64>,
}

/// What an acknowledgement meant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckOutcome {
    /// Nothing new (a duplicate, another plan's ack, progress).
    Progress,
    /// The drone confirmed; the swarm is not complete yet.
    Confirmed,
    /// The drone confirmed and with it the whole swarm.
    SwarmComplete,
    /// The drone refused the plan (the status says why).
    Refused(AckStatus),
}

/// The uplink of one plan to the whole swarm. Owns nothing of the plans:
/// every call is given them, the same slice each time.
#[derive(Debug, Clone)]
pub struct GroundUplink {
    last_ack: Vec<Option<PlanAck>>,
    confirmed: Vec<bool>,
    refused: Vec<Option<AckStatus>>,
    next_resend: Vec<f64>,
    last_send: Vec<f64>,
    first_sent: Vec<bool>,
    /// What has been sent, and when the last drone confirmed.
    pub stats: UplinkStats,
}

/// Drone k's uplink (it has MAVLink system id k + 1).
fn uplink_of(plans: &[DronePlan], k: usize) -> Option<PlanUplink<'_>> {
    let sysid = u8::try_from(k + 1).ok()?;
    PlanUplink::new(plans.get(k)?, sysid).ok()
}

impl GroundUplink {
    /// The uplink of `plans` (drone k has system id k + 1); every plan is
    /// validated by the protocol first.
    pub fn new(plans: &[DronePlan]) -> Result<GroundUplink, String> {
        for (k, p) in plans.iter().enumerate() {
            u8::try_from(k + 1).map_err(|_| format!("drone {k}: no MAVLink system id left"))?;
            PlanUplink::new(p, (k + 1) as u8)
                .map_err(|e| format!("drone {k}: plan invalid: {e}"))?;
        }
        let n = plans.len();
        Ok(GroundUplink {
            last_ack: vec![None; n],
            confirmed: vec![false; n],
            refused: vec![None; n],
            next_resend: vec![0.0; n],
            last_send: vec![f64::NEG_INFINITY; n],
            first_sent: vec![false; n],
            stats: UplinkStats::default(),
        })
    }

    /// Appends the frames due at `now` to `out`, as (drone, message).
    pub fn due(&mut self, plans: &[DronePlan], now: f64, out: &mut Vec<(usize, Message)>) {
        for k in 0..self.confirmed.len() {
            if self.confirmed[k] || self.refused[k].is_some() || now < self.next_resend[k] {
                continue;
            }
            let Some(up) = uplink_of(plans, k) else {
                continue;
            };
            for i in up.to_send(self.last_ack[k].as_ref()) {
                if let Some(m) = up.message(i) {
                    if self.first_sent[k] {
                        self.stats.resent += 1;
                    }
                    out.push((k, m));
                }
            }
            self.first_sent[k] = true;
            self.last_send[k] = now;
            self.next_resend[k] = now + RESEND_S;
        }
    }

    /// The earliest time a resend is due (`None` once nothing is left to send).
    pub fn next_due(&self) -> Option<f64> {
        (0..self.confirmed.len())
            .filter(|&k| !self.confirmed[k] && self.refused[k].is_none())
            .map(|k| self.next_resend[k])
            .reduce(f64::min)
    }

    /// Counts one encoded frame of `len` bytes if it belongs to the uplink.
    pub fn count(&mut self, m: &Message, len: usize) {
        if matches!(m, Message::PlanHeader(_) | Message::PlanChunk(_)) {
            self.stats.frames += 1;
            self.stats.bytes += len as u64;
        }
    }

    /// Takes drone `k`'s acknowledgement of the plan being uplinked (the
    /// caller checks the plan id).
    pub fn on_ack(&mut self, k: usize, a: PlanAck, now: f64) -> AckOutcome {
        if k >= self.confirmed.len() || self.confirmed[k] || self.refused[k].is_some() {
            return AckOutcome::Progress;
        }
        match a.status {
            AckStatus::Complete => {
                self.confirmed[k] = true;
                if self.all_confirmed() {
                    self.stats.complete_s = Some(now);
                    return AckOutcome::SwarmComplete;
                }
                AckOutcome::Confirmed
            }
            AckStatus::Incomplete => {
                if self.last_ack[k] != Some(a) {
                    self.last_ack[k] = Some(a);
                    self.next_resend[k] = self.next_resend[k].min(self.last_send[k] + SETTLE_S);
                }
                AckOutcome::Progress
            }
            refusal => {
                self.refused[k] = Some(refusal);
                AckOutcome::Refused(refusal)
            }
        }
    }

    /// True once every drone has confirmed its whole plan.
    pub fn all_confirmed(&self) -> bool {
        self.confirmed.iter().all(|&c| c)
    }

    /// The drones that have not confirmed.
    pub fn missing(&self) -> Vec<usize> {
        (0..self.confirmed.len())
            .filter(|&k| !self.confirmed[k])
            .collect()
    }

    /// The drones that refused the plan, with their acknowledgement's status.
    pub fn refusals(&self) -> Vec<(usize, AckStatus)> {
        (0..self.refused.len())
            .filter_map(|k| self.refused[k].map(|s| (k, s)))
            .collect()
    }

    /// One line for the progress log.
    pub fn summary(&self) -> String {
        format!(
            "every drone confirmed its plan ({} frames, {} resent, {} bytes)",
            self.stats.frames, self.stats.resent, self.stats.bytes
        )
    }
}
