//! The `--state-file`: what a drone must remember across a restart of its
//! companion computer so that a recording of its old radio traffic is not
//! taken again.
//!
//! Signing refuses a frame that is not newer than its stream's last, but a
//! restarted process remembers no stream, and MAVLink's rule for a stream
//! never seen takes anything up to 60 s old: a plan captured in that time
//! and replayed to a freshly started drone would be accepted. The file
//! keeps one number, a *reservation*: a signing timestamp ahead of
//! everything the receiver has accepted or its clock has reached. After a
//! restart the reservation is the replay guard's floor
//! (`protocol::sign::ReplayGuard::set_floor`), so every frame of the old
//! life is refused, on every stream.
//!
//! The reservation runs [`RESERVE_AHEAD`] (2 s) ahead and is rewritten
//! (temporary file, `fsync`, rename) whenever the receiver's clock comes
//! within half of that of it: about once a second, not once per frame.
//! The price is that a drone restarted less than 2 s after it died is deaf
//! until its clock passes the old reservation. Frames are checked against
//! the reservation right after each datagram, so the gap is one datagram
//! from a peer whose clock runs more than a second ahead of ours.

use std::fmt;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use protocol::Timestamp;

/// How far ahead of the receiver's clock the saved reservation runs.
pub const RESERVE_AHEAD: std::time::Duration = std::time::Duration::from_secs(2);

const KEY: &str = "replay_floor_ticks";

/// `--state-file` trouble.
#[derive(Debug)]
pub enum StateFileError {
    /// Reading or writing failed.
    Io(PathBuf, std::io::Error),
    /// The file is not ours, or is damaged.
    Malformed(PathBuf, String),
}

impl fmt::Display for StateFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StateFileError::Io(p, e) => write!(f, "state file {}: {e}", p.display()),
            StateFileError::Malformed(p, why) => {
                write!(f, "state file {}: {why}", p.display())
            }
        }
    }
}

impl std::error::Error for StateFileError {}

/// The reservation and where it is kept.
#[derive(Debug)]
pub struct StateFile {
    path: PathBuf,
    reserved: Timestamp,
}

impl StateFile {
    /// Reads `path` (absent: a first start, floor 0). The returned
    /// reservation is the floor the restarted receiver must keep.
    pub fn open(path: &Path) -> Result<StateFile, StateFileError> {
        let reserved = match std::fs::read_to_string(path) {
            Ok(text) => parse(&text).map_err(|why| StateFileError::Malformed(path.into(), why))?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Timestamp::from_ticks(0),
            Err(e) => return Err(StateFileError::Io(path.into(), e)),
        };
        Ok(StateFile {
            path: path.into(),
            reserved,
        })
    }

    /// The reservation saved last: nothing at or below it is accepted after
    /// a restart.
    pub fn reserved(&self) -> Timestamp {
        self.reserved
    }

    /// Keeps the saved reservation ahead of `clock` (the replay guard's):
    /// rewrites the file when `clock` is within half of [`RESERVE_AHEAD`]
    /// of it. Returns whether it wrote. The reservation never moves back.
    pub fn advance(&mut self, clock: Timestamp) -> Result<bool, StateFileError> {
        let ahead = ticks(RESERVE_AHEAD);
        if clock.ticks().saturating_add(ahead / 2) < self.reserved.ticks() {
            return Ok(false);
        }
        let next = Timestamp::from_ticks(clock.ticks().saturating_add(ahead));
        self.write(next)
            .map_err(|e| StateFileError::Io(self.path.clone(), e))?;
        self.reserved = next;
        Ok(true)
    }

    fn write(&self, reserved: Timestamp) -> std::io::Result<()> {
        let tmp = self.path.with_extension("tmp");
        let mut f = std::fs::File::create(&tmp)?;
        writeln!(f, "{KEY} = {}", reserved.ticks())?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, &self.path)?;
        // The rename itself survives a power cut once the directory is synced.
        let dir = match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        std::fs::File::open(dir)?.sync_all()
    }
}

fn ticks(d: std::time::Duration) -> u64 {
    u64::try_from(d.as_micros() / 10).unwrap_or(u64::MAX)
}

/// `replay_floor_ticks = N`, one line.
fn parse(text: &str) -> Result<Timestamp, String> {
    let line = text.trim();
    let value = line
        .strip_prefix(KEY)
        .map(str::trim_start)
        .and_then(|r| r.strip_prefix('='))
        .ok_or_else(|| format!("expected one line `{KEY} = N`, found {line:?}"))?;
    let n: u64 = value
        .trim()
        .parse()
        .map_err(|e| format!("{KEY}: {:?}: {e}", value.trim()))?;
    if n > Timestamp::MAX_TICKS {
        return Err(format!(
            "{KEY}: {n} is past the 48-bit signing clock ({})",
            Timestamp::MAX_TICKS
        ));
    }
    Ok(Timestamp::from_ticks(n))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("onboard-state-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("state")
    }

    #[test]
    fn the_reservation_survives_a_restart_and_stays_ahead_of_the_clock() {
        let path = temp("restart");
        let _ = std::fs::remove_file(&path);
        let mut s = StateFile::open(&path).unwrap();
        assert_eq!(s.reserved().ticks(), 0, "a first start has no floor");
        let ahead = ticks(RESERVE_AHEAD);
        assert!(s.advance(Timestamp::from_ticks(1_000)).unwrap());
        assert_eq!(s.reserved().ticks(), 1_000 + ahead);
        // Within the first half: no write.
        assert!(!s
            .advance(Timestamp::from_ticks(1_000 + ahead / 2 - 1))
            .unwrap());
        // Reached half way: rewritten, ahead again.
        assert!(s.advance(Timestamp::from_ticks(1_000 + ahead / 2)).unwrap());
        assert_eq!(s.reserved().ticks(), 1_000 + ahead / 2 + ahead);
        // A clock set back moves nothing.
        assert!(!s.advance(Timestamp::from_ticks(5)).unwrap());
        let again = StateFile::open(&path).unwrap();
        assert_eq!(again.reserved(), s.reserved());
    }

    #[test]
    fn a_damaged_file_is_refused_by_name() {
        let path = temp("damaged");
        for (text, says) in [
            ("", "expected one line"),
            ("floor = 3\n", "expected one line"),
            ("replay_floor_ticks = -4\n", "invalid digit"),
            ("replay_floor_ticks = 281474976710656\n", "past the 48-bit"),
        ] {
            std::fs::write(&path, text).unwrap();
            let e = StateFile::open(&path).unwrap_err().to_string();
            assert!(
                e.contains(&path.display().to_string()) && e.contains(says),
                "{text:?}: {e}"
            );
        }
        std::fs::write(&path, "replay_floor_ticks = 42\n").unwrap();
        assert_eq!(StateFile::open(&path).unwrap().reserved().ticks(), 42);
    }
}
