//! The recorded input of a replay: the bytes one drone's radio received,
//! tick by tick, then a sequence of corrupted frames.
//!
//! Layout (little-endian), written by `tests/recording.rs`:
//!
//! ```text
//! magic     8  b"SWRPLAY1"
//! tick_us   4  the poll period
//! ticks     4  the session polls ticks 0..ticks
//! records   *  tick 4 | len 2 | len bytes (one radio frame), tick ascending
//!              and < ticks; then tick BAD_INPUT | len 2 | label 1 | frame
//! ```
//!
//! [`Script::parse`] checks the whole layout once, so iterating never fails.

use core::fmt;

/// First bytes of a script.
pub const MAGIC: [u8; 8] = *b"SWRPLAY1";
/// Tick of the bad-input records, which come after the session.
pub const BAD_INPUT: u32 = u32::MAX;
/// Bytes before the first record.
pub const HEADER_LEN: usize = 16;
/// Bytes of a record's tick and length.
pub const RECORD_HEADER_LEN: usize = 6;

/// Why bytes are not a script.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScriptError {
    /// Wrong magic or too short for the header.
    Header,
    /// A record runs past the end, or its tick is out of order or range.
    Record {
        /// Byte offset of the record.
        offset: usize,
    },
}

impl fmt::Display for ScriptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScriptError::Header => f.write_str("not a replay script (header)"),
            ScriptError::Record { offset } => write!(f, "bad record at byte {offset}"),
        }
    }
}

impl core::error::Error for ScriptError {}

/// A checked script.
#[derive(Debug, Clone, Copy)]
pub struct Script<'a> {
    /// Poll period, µs.
    pub tick_us: u32,
    /// Number of session ticks.
    pub ticks: u32,
    records: &'a [u8],
}

/// One record: the tick it arrives at and its bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Record<'a> {
    /// Arrival tick ([`BAD_INPUT`] for the bad-input cases).
    pub tick: u32,
    /// The bytes.
    pub bytes: &'a [u8],
}

/// The 6-byte header of a record.
pub fn record_header(tick: u32, len: u16) -> [u8; RECORD_HEADER_LEN] {
    let t = tick.to_le_bytes();
    let l = len.to_le_bytes();
    [t[0], t[1], t[2], t[3], l[0], l[1]]
}

/// The 16-byte header of a script.
pub fn script_header(tick_us: u32, ticks: u32) -> [u8; HEADER_LEN] {
    let mut h = [0u8; HEADER_LEN];
    h[..8].copy_from_slice(&MAGIC);
    h[8..12].copy_from_slice(&tick_us.to_le_bytes());
    h[12..16].copy_from_slice(&ticks.to_le_bytes());
    h
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    let s = b.get(at..at + 4)?;
    Some(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

impl<'a> Script<'a> {
    /// Checks `bytes` and returns the script they hold.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, ScriptError> {
        if bytes.len() < HEADER_LEN || bytes[..8] != MAGIC {
            return Err(ScriptError::Header);
        }
        let tick_us = u32_at(bytes, 8).ok_or(ScriptError::Header)?;
        let ticks = u32_at(bytes, 12).ok_or(ScriptError::Header)?;
        let script = Script {
            tick_us,
            ticks,
            records: &bytes[HEADER_LEN..],
        };
        let mut at = 0;
        let mut last = 0;
        while at < script.records.len() {
            let offset = HEADER_LEN + at;
            let (rec, next) = script.record_at(at).ok_or(ScriptError::Record { offset })?;
            let in_order = rec.tick >= last && (rec.tick < ticks || rec.tick == BAD_INPUT);
            let labelled = rec.tick != BAD_INPUT || !rec.bytes.is_empty();
            if !in_order || !labelled {
                return Err(ScriptError::Record { offset });
            }
            last = rec.tick;
            at = next;
        }
        Ok(script)
    }

    fn record_at(&self, at: usize) -> Option<(Record<'a>, usize)> {
        let tick = u32_at(self.records, at)?;
        let len = self.records.get(at + 4..at + 6)?;
        let len = usize::from(u16::from_le_bytes([len[0], len[1]]));
        let start = at + RECORD_HEADER_LEN;
        let bytes = self.records.get(start..start + len)?;
        Some((Record { tick, bytes }, start + len))
    }

    /// Every record in order.
    pub fn records(&self) -> impl Iterator<Item = Record<'a>> + '_ {
        let mut at = 0;
        core::iter::from_fn(move || {
            let (rec, next) = self.record_at(at)?;
            at = next;
            Some(rec)
        })
    }

    /// The session's records (tick < `ticks`).
    pub fn session(&self) -> impl Iterator<Item = Record<'a>> + '_ {
        self.records().filter(|r| r.tick != BAD_INPUT)
    }

    /// The bad-input cases: (label, frame bytes).
    pub fn bad_input(&self) -> impl Iterator<Item = (u8, &'a [u8])> + '_ {
        self.records()
            .filter(|r| r.tick == BAD_INPUT)
            .map(|r| (r.bytes[0], &r.bytes[1..]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_what_the_helpers_write_and_refuses_disorder() {
        let mut b = script_header(10_000, 5).to_vec();
        for (tick, body) in [(0u32, &b"ab"[..]), (3, b"c"), (BAD_INPUT, b"Txyz")] {
            b.extend_from_slice(&record_header(tick, body.len() as u16));
            b.extend_from_slice(body);
        }
        let s = Script::parse(&b).expect("well-formed");
        assert_eq!((s.tick_us, s.ticks), (10_000, 5));
        let ticks: Vec<u32> = s.session().map(|r| r.tick).collect();
        assert_eq!(ticks, [0, 3]);
        let bad: Vec<(u8, &[u8])> = s.bad_input().collect();
        assert_eq!(bad, [(b'T', &b"xyz"[..])]);

        let mut truncated = b.clone();
        truncated.pop();
        assert!(matches!(
            Script::parse(&truncated),
            Err(ScriptError::Record { .. })
        ));
        let mut late = script_header(10_000, 2).to_vec();
        late.extend_from_slice(&record_header(2, 0));
        assert_eq!(
            Script::parse(&late).unwrap_err(),
            ScriptError::Record { offset: HEADER_LEN }
        );
        assert_eq!(Script::parse(b"nope").unwrap_err(), ScriptError::Header);
    }
}
