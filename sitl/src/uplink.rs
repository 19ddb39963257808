//! The ground station's side of the plan uplink, the same in thread mode and
//! in `--processes`: first copies of every drone's frames, resends of what
//! each acknowledgement reports missing, and who has confirmed.
//!
//! Policy: everything a drone still lacks goes again every [`RESEND_S`];
//! an acknowledgement that reports something new brings the next resend
//! forward, but not to less than [`SETTLE_S`] after the last copies, which
//! need that long to land before their absence means anything.

use protocol::uplink::PlanUplink;
use protocol::{AckStatus, DronePlan, Message, PlanAck};

use crate::runner::UplinkStats;

/// Interval between resends to a drone that has not confirmed, s.
pub const RESEND_S: f64 = 0.3;
/// Shortest time between a drone's copies and a resend an ack brings
/// forward, s.
pub const SETTLE_S: f64 = 0.1;

/// The uplink of one plan to the whole swarm.
pub struct GroundUplink<'a> {
    uplinks: Vec<PlanUplink<'a>>,
    last_ack: Vec<Option<PlanAck>>,
    confirmed: Vec<bool>,
    next_resend: Vec<f64>,
    last_send: Vec<f64>,
    first_sent: Vec<bool>,
    /// What has been sent, and when the last drone confirmed.
    pub stats: UplinkStats,
}

impl<'a> GroundUplink<'a> {
    /// One uplink per drone plan (drone k has system id k + 1).
    pub fn new(plans: &'a [DronePlan]) -> Result<GroundUplink<'a>, String> {
        let uplinks = plans
            .iter()
            .enumerate()
            .map(|(k, p)| {
                PlanUplink::new(p, (k + 1) as u8)
                    .map_err(|e| format!("drone {k}: plan invalid: {e}"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let n = uplinks.len();
        Ok(GroundUplink {
            uplinks,
            last_ack: vec![None; n],
            confirmed: vec![false; n],
            next_resend: vec![0.0; n],
            last_send: vec![f64::NEG_INFINITY; n],
            first_sent: vec![false; n],
            stats: UplinkStats::default(),
        })
    }

    /// Appends the frames due at `now` to `out`, as (drone, message).
    pub fn due(&mut self, now: f64, out: &mut Vec<(usize, Message)>) {
        for k in 0..self.uplinks.len() {
            if self.confirmed[k] || now < self.next_resend[k] {
                continue;
            }
            for i in self.uplinks[k].to_send(self.last_ack[k].as_ref()) {
                if let Some(m) = self.uplinks[k].message(i) {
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

    /// Counts one encoded frame of `len` bytes if it belongs to the uplink.
    pub fn count(&mut self, m: &Message, len: usize) {
        if matches!(m, Message::PlanHeader(_) | Message::PlanChunk(_)) {
            self.stats.frames += 1;
            self.stats.bytes += len as u64;
        }
    }

    /// Takes drone `k`'s acknowledgement; true if it completed the uplink
    /// of the whole swarm (the caller reports that once).
    pub fn on_ack(&mut self, k: usize, a: PlanAck, now: f64) -> bool {
        if k >= self.uplinks.len() || self.confirmed[k] {
            return false;
        }
        if a.status == AckStatus::Complete {
            self.confirmed[k] = true;
            if self.all_confirmed() {
                self.stats.complete_s = Some(now);
                return true;
            }
        } else if self.last_ack[k] != Some(a) {
            self.last_ack[k] = Some(a);
            self.next_resend[k] = self.next_resend[k].min(self.last_send[k] + SETTLE_S);
        }
        false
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

    /// What was sent, once the uplink is over (ends the borrow of the plans).
    pub fn into_stats(self) -> UplinkStats {
        self.stats
    }

    /// One line for the progress log.
    pub fn summary(&self) -> String {
        format!(
            "every drone confirmed its plan ({} frames, {} resent, {} bytes)",
            self.stats.frames, self.stats.resent, self.stats.bytes
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plans::reference_plans as plans;
    use protocol::uplink::PlanAssembler;

    #[test]
    fn resends_what_the_ack_reports_missing_and_names_who_confirmed() {
        let plans = plans();
        let mut up = GroundUplink::new(&plans).expect("valid plans");
        let mut out = Vec::new();
        up.due(0.0, &mut out);
        let per_drone = out.iter().filter(|(k, _)| *k == 0).count();
        assert!(per_drone > 2, "header and chunks: {per_drone}");
        assert_eq!(out.len(), per_drone * plans.len());
        assert_eq!(up.stats.resent, 0);
        // Drone 0 loses its second message, the others get everything.
        let mut rx: Vec<PlanAssembler> = (0..plans.len())
            .map(|k| PlanAssembler::new((k + 1) as u8))
            .collect();
        let mut seen = vec![0usize; plans.len()];
        for (k, m) in &out {
            seen[*k] += 1;
            if !(*k == 0 && seen[*k] == 2) {
                rx[*k].handle(m).expect("accepted");
            }
        }
        let ack0 = rx[0].ack().expect("ack");
        assert_ne!(ack0.status, AckStatus::Complete);
        assert!(!up.on_ack(0, ack0, 0.05));
        for (k, r) in rx.iter().enumerate().take(plans.len() - 1).skip(1) {
            assert!(!up.on_ack(k, r.ack().expect("ack"), 0.05));
        }
        // Not before the copies had SETTLE_S to land, then only the lost one.
        let mut again = Vec::new();
        up.due(0.05, &mut again);
        assert!(again.is_empty());
        up.due(SETTLE_S, &mut again);
        assert_eq!(again.len(), 1);
        assert_eq!(again[0].0, 0);
        assert_eq!(up.stats.resent, 1);
        rx[0].handle(&again[0].1).expect("accepted");
        assert!(!up.on_ack(0, rx[0].ack().expect("ack"), 0.2));
        // The last confirmation completes the swarm, once.
        let last = plans.len() - 1;
        assert_eq!(up.missing(), vec![last]);
        let ack = rx[last].ack().expect("ack");
        assert!(up.on_ack(last, ack, 0.25));
        assert!(!up.on_ack(last, ack, 0.3));
        assert!(up.all_confirmed());
        assert_eq!(up.stats.complete_s, Some(0.25));
        // Nothing is due once everyone confirmed.
        let mut none = Vec::new();
        up.due(10.0, &mut none);
        assert!(none.is_empty());
    }
}
