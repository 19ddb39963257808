//! Authentication: forged, tampered, replayed and wrong-key frames are each
//! rejected with their own error; genuine ones pass.

mod common;

use common::*;
use protocol::crc::Crc16;
use protocol::frame::{HEADER_LEN, SIGNATURE_LEN};
use protocol::sign::{MAX_SIGNED_STREAMS, NEW_STREAM_WINDOW_TICKS};
use protocol::*;

fn signed(sysid: u8, link: u8, ts: u64, msg: &Message) -> Vec<u8> {
    let mut enc = Encoder::with_signing(sysid, 1, key(), link);
    encode(&mut enc, msg, ts)
}

/// The first event of one frame's bytes. After a rejection the decoder
/// rescans the frame's own bytes and may report more (rejected) candidates
/// inside it; none of them may be accepted.
fn one(dec: &mut Decoder, bytes: &[u8]) -> Result<Frame, DecodeError> {
    let mut events = decode_all(dec, bytes);
    assert!(!events.is_empty());
    assert!(events[1..].iter().all(Result::is_err), "{events:?}");
    events.remove(0)
}

/// Re-computes the CRC after tampering, as an attacker would, so that only
/// the signature can catch it.
fn fix_crc(frame: &mut [u8], extra: u8) {
    let plen = frame[1] as usize;
    let at = HEADER_LEN + plen;
    let crc = Crc16::new().update(&frame[1..at]).push(extra).value();
    frame[at..at + 2].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn genuine_signed_frames_pass() {
    let msg = sample_messages()[2].clone();
    let mut dec = Decoder::with_key(key());
    for ts in [10, 11, 500] {
        let f = one(&mut dec, &signed(4, 0, ts, &msg)).unwrap();
        assert_eq!(f.message, msg);
        assert!(f.signature.unwrap().verified);
    }
}

#[test]
fn forged_unsigned_frame_is_rejected() {
    let msg = sample_messages()[3].clone();
    let mut enc = Encoder::new(4, 1);
    let mut dec = Decoder::with_key(key());
    assert_eq!(
        one(&mut dec, &encode(&mut enc, &msg, 0)),
        Err(DecodeError::Unsigned {
            msg_id: msg.id().id()
        })
    );
}

#[test]
fn tampered_frames_are_rejected() {
    let msg = sample_messages()[2].clone();
    let id = msg.id();
    let good = signed(4, 0, 100, &msg);
    let plen = good[1] as usize;
    // Tamper each region in turn: header, payload, link id, timestamp, signature.
    let sig_at = HEADER_LEN + plen + 2;
    for pos in [
        4,
        5,
        HEADER_LEN + 3,
        HEADER_LEN + plen - 1,
        sig_at,
        sig_at + 1,
        sig_at + 12,
    ] {
        let mut bad = good.clone();
        bad[pos] ^= 0x01;
        if pos < sig_at {
            fix_crc(&mut bad, id.crc_extra());
        }
        let mut dec = Decoder::with_key(key());
        assert_eq!(
            one(&mut dec, &bad),
            Err(DecodeError::BadSignature { msg_id: id.id() }),
            "byte {pos}"
        );
    }
    // Stripping the signature (clear the flag, drop the trailer) makes it unsigned.
    let mut stripped = good[..good.len() - SIGNATURE_LEN].to_vec();
    stripped[2] = 0;
    fix_crc(&mut stripped, id.crc_extra());
    let mut dec = Decoder::with_key(key());
    assert_eq!(
        one(&mut dec, &stripped),
        Err(DecodeError::Unsigned { msg_id: id.id() })
    );
}

#[test]
fn wrong_key_is_rejected() {
    let msg = sample_messages()[0].clone();
    let mut other = Encoder::with_signing(4, 1, SigningKey::new([7; 32]), 0);
    let bytes = encode(&mut other, &msg, 100);
    let mut dec = Decoder::with_key(key());
    assert_eq!(
        one(&mut dec, &bytes),
        Err(DecodeError::BadSignature {
            msg_id: msg.id().id()
        })
    );
}

#[test]
fn replayed_frames_are_rejected() {
    let msg = sample_messages()[5].clone();
    let id = msg.id().id();
    let mut dec = Decoder::with_key(key());
    let first = signed(4, 0, 1000, &msg);
    assert!(one(&mut dec, &first).is_ok());
    // The very same bytes again.
    assert_eq!(
        one(&mut dec, &first),
        Err(DecodeError::Replay { msg_id: id })
    );
    // An older genuine frame of the same stream.
    assert_eq!(
        one(&mut dec, &signed(4, 0, 999, &msg)),
        Err(DecodeError::Replay { msg_id: id })
    );
    // Newer: fine. Other link or sender: separate streams.
    assert!(one(&mut dec, &signed(4, 0, 1001, &msg)).is_ok());
    assert!(one(&mut dec, &signed(4, 1, 900, &msg)).is_ok());
    assert!(one(&mut dec, &signed(5, 0, 900, &msg)).is_ok());
    assert_eq!(
        one(&mut dec, &signed(4, 1, 900, &msg)),
        Err(DecodeError::Replay { msg_id: id })
    );
    let guard = dec.replay_guard().unwrap();
    assert_eq!(guard.last_timestamp(4, 1, 0).unwrap().ticks(), 1001);
}

#[test]
fn rejected_frames_do_not_advance_replay_state() {
    let msg = sample_messages()[0].clone();
    let mut dec = Decoder::with_key(key());
    assert!(one(&mut dec, &signed(4, 0, 50, &msg)).is_ok());
    let mut other = Encoder::with_signing(4, 1, SigningKey::new([7; 32]), 0);
    assert!(one(&mut dec, &encode(&mut other, &msg, 1_000_000)).is_err());
    // A genuine frame just after 50 is still accepted.
    assert!(one(&mut dec, &signed(4, 0, 51, &msg)).is_ok());
}

#[test]
fn new_stream_must_be_recent() {
    let msg = sample_messages()[0].clone();
    let mut dec = Decoder::with_key(key());
    let now = 100 * NEW_STREAM_WINDOW_TICKS;
    dec.set_time(Timestamp::from_ticks(now));
    assert_eq!(
        one(
            &mut dec,
            &signed(4, 0, now - NEW_STREAM_WINDOW_TICKS - 1, &msg)
        ),
        Err(DecodeError::Replay {
            msg_id: msg.id().id()
        })
    );
    assert!(one(&mut dec, &signed(4, 0, now - NEW_STREAM_WINDOW_TICKS, &msg)).is_ok());
}

#[test]
fn a_floor_refuses_a_recorded_session_that_the_window_would_take() {
    // A receiver restarted with the clock of its previous life: a frame of
    // that life, 1 s old, is inside the 60 s window and is taken ...
    let msg = sample_messages()[0].clone();
    let now = 100 * NEW_STREAM_WINDOW_TICKS;
    let old = now - 100_000;
    let mut fresh = Decoder::with_key(key());
    fresh.set_time(Timestamp::from_ticks(now));
    assert!(one(&mut fresh, &signed(4, 0, old, &msg)).is_ok());
    // ... unless the floor it saved says that life had reached `now`: then
    // nothing at or below the floor passes, on any stream, new or known.
    let mut restarted = Decoder::with_key(key());
    restarted.set_time(Timestamp::from_ticks(now));
    let guard = restarted.replay_guard_mut().unwrap();
    guard.set_floor(Timestamp::from_ticks(now));
    guard.set_floor(Timestamp::from_ticks(old)); // never moves back
    assert_eq!(guard.floor(), Timestamp::from_ticks(now));
    for (sysid, link, ts) in [(4, 0, old), (5, 1, now), (4, 0, now)] {
        assert_eq!(
            one(&mut restarted, &signed(sysid, link, ts, &msg)),
            Err(DecodeError::Replay {
                msg_id: msg.id().id()
            }),
            "sysid {sysid} link {link} at {ts}"
        );
    }
    // Above the floor the streams are new again and are taken.
    assert!(one(&mut restarted, &signed(4, 0, now + 1, &msg)).is_ok());
    assert!(one(&mut restarted, &signed(5, 1, now + 7, &msg)).is_ok());
}

#[test]
fn full_stream_table_rejects_new_streams_only() {
    let msg = sample_messages()[0].clone();
    let mut dec = Decoder::with_key(key());
    for s in 0..MAX_SIGNED_STREAMS {
        assert!(one(&mut dec, &signed(s as u8, 0, 10, &msg)).is_ok());
    }
    assert_eq!(
        one(&mut dec, &signed(200, 0, 10, &msg)),
        Err(DecodeError::StreamTableFull)
    );
    // Known streams keep working.
    assert!(one(&mut dec, &signed(0, 0, 11, &msg)).is_ok());
    dec.replay_guard_mut().unwrap().forget_all();
    assert!(one(&mut dec, &signed(200, 0, 12, &msg)).is_ok());
}

#[test]
fn encoder_timestamps_strictly_increase() {
    let msg = sample_messages()[0].clone();
    let mut enc = Encoder::with_signing(4, 1, key(), 0);
    let mut dec = Decoder::with_key(key());
    let mut last = 0;
    for now in [100, 100, 100, 50, 101, 200] {
        let f = one(&mut dec, &encode(&mut enc, &msg, now)).unwrap();
        let ts = f.signature.unwrap().timestamp.ticks();
        assert!(ts > last && ts >= now.min(ts));
        last = ts;
    }
    assert_eq!(last, 200);
}

#[test]
fn decoder_without_key_accepts_signed_frames_unverified() {
    let msg = sample_messages()[0].clone();
    let mut dec = Decoder::new();
    let f = one(&mut dec, &signed(4, 2, 77, &msg)).unwrap();
    let s = f.signature.unwrap();
    assert!(!s.verified);
    assert_eq!((s.link_id, s.timestamp.ticks()), (2, 77));
}

#[test]
fn key_is_never_printed() {
    let shown = format!("{:?} {:?}", key(), Decoder::with_key(key()));
    assert!(!shown.contains("never use"), "{shown}");
    assert!(!shown.contains("116, 101, 115, 116"), "{shown}"); // b"test"
}

#[test]
fn timestamp_epoch_is_mavlink_2015() {
    // 2015-01-01T00:00:00Z plus one second.
    assert_eq!(
        Timestamp::from_unix_micros(1_420_070_401_000_000).ticks(),
        100_000
    );
    assert_eq!(Timestamp::from_unix_micros(0).ticks(), 0);
    assert_eq!(
        Timestamp::from_ticks(u64::MAX).ticks(),
        Timestamp::MAX_TICKS
    );
}
