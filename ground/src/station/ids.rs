//! Plan ids that always increase, so that a drone (which takes a plan only
//! if its id is greater than the one it holds) never ignores a re-plan.
//!
//! An id is the larger of the seconds since the MAVLink signing epoch
//! (2015-01-01 UTC, so ids fit a u32 until 2151) and the last id issued plus
//! one. The clock carries the order across restarts of the ground; the
//! last id, persisted by the caller ([`PlanIds::load`] / [`PlanIds::store`]),
//! covers a restart within the second of a burst of re-plans and a clock
//! that was set back. Simulations start from a fixed id instead
//! ([`PlanIds::after`]) so that their runs repeat.

use std::path::Path;

/// Unix time of the MAVLink signing epoch, s.
pub const EPOCH_UNIX_S: u64 = protocol::sign::SIGNING_EPOCH_UNIX_SECS;

/// The source of plan ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanIds {
    last: u32,
    clock_floor: u32,
}

/// No plan id is left (u32 exhausted).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exhausted;

impl core::fmt::Display for Exhausted {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("plan ids exhausted (the last issued is u32::MAX)")
    }
}

impl std::error::Error for Exhausted {}

impl PlanIds {
    /// Ids 1 + `last`, 2 + `last`, … (a simulation: repeatable).
    pub const fn after(last: u32) -> PlanIds {
        PlanIds {
            last,
            clock_floor: 0,
        }
    }

    /// Ids at least the seconds since the epoch at `unix_s`, and above
    /// `persisted` (the last id a previous run issued).
    pub fn from_clock(unix_s: u64, persisted: Option<u32>) -> PlanIds {
        let secs = unix_s.saturating_sub(EPOCH_UNIX_S);
        PlanIds {
            last: persisted.unwrap_or(0),
            clock_floor: u32::try_from(secs).unwrap_or(u32::MAX),
        }
    }

    /// The system clock's ids, above the id persisted in `path` if the file
    /// exists (a missing file is a first run; an unreadable one an error).
    pub fn load(path: &Path) -> Result<PlanIds, String> {
        let persisted =
            match std::fs::read_to_string(path) {
                Ok(s) => Some(s.trim().parse::<u32>().map_err(|e| {
                    format!("{}: not a plan id ({e}): {:?}", path.display(), s.trim())
                })?),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
                Err(e) => return Err(format!("{}: {e}", path.display())),
            };
        Ok(PlanIds::from_system_clock(persisted))
    }

    /// The system clock's ids, above `persisted`.
    pub fn from_system_clock(persisted: Option<u32>) -> PlanIds {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PlanIds::from_clock(now, persisted)
    }

    /// Persists the last id issued to `path` (written then renamed).
    pub fn store(&self, path: &Path) -> Result<(), String> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        let tmp = path.with_extension("tmp");
        std::fs::write(&tmp, format!("{}\n", self.last))
            .and_then(|()| std::fs::rename(&tmp, path))
            .map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The next id: greater than every id issued before.
    pub fn issue(&mut self) -> Result<u32, Exhausted> {
        let id = self
            .last
            .checked_add(1)
            .ok_or(Exhausted)?
            .max(self.clock_floor);
        self.last = id;
        Ok(id)
    }

    /// The last id issued (0 before the first).
    pub fn last(&self) -> u32 {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_increase_across_a_restart_in_the_same_second() {
        let t = EPOCH_UNIX_S + 378_000_000;
        let mut a = PlanIds::from_clock(t, None);
        let ids: Vec<u32> = (0..5).map(|_| a.issue().expect("ids left")).collect();
        assert_eq!(ids[0], 378_000_000);
        assert!(ids.windows(2).all(|w| w[1] == w[0] + 1));
        // Restarted within the second: the persisted id keeps the order.
        let mut b = PlanIds::from_clock(t, Some(a.last()));
        assert!(b.issue().expect("ids left") > ids[4]);
        // A clock set back a day: still above the persisted id.
        let mut c = PlanIds::from_clock(t - 86_400, Some(a.last()));
        assert_eq!(c.issue(), Ok(ids[4] + 1));
        // Later, without the file: the clock alone is ahead.
        let mut d = PlanIds::from_clock(t + 10, None);
        assert!(d.issue().expect("ids left") > ids[4]);
        // A simulation's ids repeat.
        let mut s = PlanIds::after(0);
        assert_eq!((s.issue(), s.issue()), (Ok(1), Ok(2)));
        assert_eq!(PlanIds::after(u32::MAX).issue(), Err(Exhausted));
    }

    #[test]
    fn persisted_ids_round_trip_and_a_bad_file_is_an_error() {
        let dir = std::env::temp_dir().join(format!("plan-ids-{}", std::process::id()));
        let path = dir.join("last-plan-id");
        let _ = std::fs::remove_dir_all(&dir);
        let mut ids = PlanIds::load(&path).expect("missing file is a first run");
        let first = ids.issue().expect("ids left");
        ids.store(&path).expect("stored");
        let mut again = PlanIds::load(&path).expect("loads");
        assert!(again.issue().expect("ids left") > first);
        std::fs::write(&path, "twelve").expect("written");
        let e = PlanIds::load(&path).expect_err("not a number");
        assert!(e.contains("not a plan id"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
