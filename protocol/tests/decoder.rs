//! Streaming decoder: any chunking, garbage between frames, frames hidden in
//! rejected candidates, and each typed rejection.

mod common;

use common::*;
use protocol::frame::{encode_raw, RawHeader, STX};
use protocol::messages::*;
use protocol::*;

fn frames_of(events: &[Result<Frame, DecodeError>]) -> Vec<Message> {
    events
        .iter()
        .filter_map(|e| e.as_ref().ok())
        .map(|f| f.message.clone())
        .collect()
}

/// Several frames with garbage (including stray start bytes and a truncated
/// frame) before, between and after them.
fn stream() -> (Vec<u8>, Vec<Message>) {
    let mut enc = Encoder::new(3, 1);
    let msgs: Vec<Message> = sample_messages().to_vec();
    let mut bytes = vec![0x00, STX, 0x13, STX, STX, 0x55];
    for (i, m) in msgs.iter().enumerate() {
        let f = encode(&mut enc, m, 0);
        bytes.extend_from_slice(&f);
        match i % 3 {
            0 => bytes.extend_from_slice(&[0xAA, STX, 0x02]),
            1 => bytes.extend_from_slice(&f[..f.len() / 2]), // truncated copy
            _ => {}
        }
    }
    bytes.extend_from_slice(&[STX, 0x10, 0x00]);
    (bytes, msgs)
}

#[test]
fn every_chunk_size_yields_every_frame() {
    let (bytes, msgs) = stream();
    for chunk in 1..=bytes.len() {
        let mut dec = Decoder::new();
        let mut got = Vec::new();
        for piece in bytes.chunks(chunk) {
            got.extend(frames_of(&dec.feed(piece).collect::<Vec<_>>()));
        }
        assert_eq!(got, msgs, "chunk size {chunk}");
    }
}

#[test]
fn push_one_byte_at_a_time_with_poll() {
    let (bytes, msgs) = stream();
    let mut dec = Decoder::new();
    let mut got = Vec::new();
    for &b in &bytes {
        if let Some(Ok(f)) = dec.push(b) {
            got.push(f.message);
        }
        while let Some(e) = dec.poll() {
            if let Ok(f) = e {
                got.push(f.message);
            }
        }
    }
    assert_eq!(got, msgs);
}

/// A valid frame starting inside a rejected candidate is not lost: the
/// candidate's length byte is corrupted so that it swallows the next frame.
#[test]
fn frame_hidden_inside_corrupt_candidate_is_found() {
    let mut enc = Encoder::new(3, 1);
    let msgs = sample_messages();
    let mut a = encode(&mut enc, &msgs[1], 0); // short COMMAND frame
    a[1] = 200; // now claims 200 payload bytes
    let b = encode(&mut enc, &msgs[0], 0);
    let c = encode(&mut enc, &msgs[4], 0);
    let mut bytes = a.clone();
    bytes.extend_from_slice(&b);
    bytes.extend_from_slice(&c);
    bytes.extend_from_slice(&[0x11u8; 250]); // lets the bad candidate complete
    for chunk in [1, 2, 7, 64, bytes.len()] {
        let mut dec = Decoder::new();
        let mut events = Vec::new();
        for piece in bytes.chunks(chunk) {
            events.extend(dec.feed(piece));
        }
        assert_eq!(
            events[0],
            Err(DecodeError::BadCrc {
                msg_id: MessageId::Command.id()
            }),
            "chunk {chunk}"
        );
        assert_eq!(
            frames_of(&events),
            vec![msgs[0].clone(), msgs[4].clone()],
            "chunk {chunk}"
        );
    }
}

/// Also when the hidden frame starts in the candidate's header.
#[test]
fn frame_starting_in_truncated_header_is_found() {
    let mut enc = Encoder::new(3, 1);
    let msgs = sample_messages();
    let full = encode(&mut enc, &msgs[2], 0);
    let mut bytes = full[..5].to_vec(); // a truncated frame
    bytes.extend_from_slice(&full);
    let mut dec = Decoder::new();
    let events = decode_all(&mut dec, &bytes);
    assert_eq!(frames_of(&events), vec![msgs[2].clone()]);
}

#[test]
fn remaining_input_is_returned_by_the_iterator() {
    let mut enc = Encoder::new(3, 1);
    let f1 = encode(&mut enc, &sample_messages()[0], 0);
    let f2 = encode(&mut enc, &sample_messages()[1], 0);
    let mut bytes = f1.clone();
    bytes.extend_from_slice(&f2);
    let mut dec = Decoder::new();
    let mut it = dec.feed(&bytes);
    assert!(it.next().unwrap().is_ok());
    let rest = it.remaining();
    assert_eq!(rest, &f2[..]);
    let events = decode_all(&mut dec, rest);
    assert_eq!(frames_of(&events), vec![sample_messages()[1].clone()]);
}

fn raw(msg_id: u32, extra: u8, payload: &[u8], incompat_hack: Option<u8>) -> Vec<u8> {
    let mut out = [0u8; MAX_FRAME_LEN];
    let n = encode_raw(
        RawHeader {
            seq: 0,
            sysid: 9,
            compid: 1,
            msg_id,
        },
        extra,
        payload,
        None,
        &mut out,
    )
    .unwrap();
    let mut v = out[..n].to_vec();
    if let Some(flags) = incompat_hack {
        v[2] = flags;
    }
    v
}

fn first_event(bytes: &[u8]) -> Result<Frame, DecodeError> {
    let mut dec = Decoder::new();
    let mut b = bytes.to_vec();
    b.extend_from_slice(&[0u8; 20]);
    decode_all(&mut dec, &b)
        .into_iter()
        .next()
        .expect("an event")
}

#[test]
fn typed_rejections() {
    let hb = MessageId::Heartbeat;
    let mut good_payload = [0u8; MAX_PAYLOAD_LEN];
    let n = sample_messages()[0]
        .encode_payload(&mut good_payload)
        .unwrap();
    let good = &good_payload[..n];

    // A foreign MAVLink message (HEARTBEAT, id 0).
    assert_eq!(
        first_event(&raw(0, 50, &[0; 9], None)),
        Err(DecodeError::UnknownMessage { msg_id: 0 })
    );
    // An id of our range that the catalogue does not define (same version).
    let unknown = MSG_ID_BASE + 0x7F;
    assert_eq!(
        first_event(&raw(
            unknown,
            crc_extra(unknown, PROTOCOL_VERSION),
            good,
            None
        )),
        Err(DecodeError::UnknownMessage { msg_id: unknown })
    );
    // Wrong CRC_EXTRA: a schema mismatch fails the checksum.
    assert_eq!(
        first_event(&raw(hb.id(), hb.crc_extra() ^ 1, good, None)),
        Err(DecodeError::BadCrc { msg_id: hb.id() })
    );
    // Corrupted byte.
    let mut bad = raw(hb.id(), hb.crc_extra(), good, None);
    bad[12] ^= 0x40;
    assert_eq!(
        first_event(&bad),
        Err(DecodeError::BadCrc { msg_id: hb.id() })
    );
    // Empty payload.
    assert_eq!(
        first_event(&raw(hb.id(), hb.crc_extra(), &[], None)),
        Err(DecodeError::LengthOutOfRange {
            msg_id: hb.id(),
            len: 0
        })
    );
    // Longer than the message's maximum.
    let mut long = good.to_vec();
    long.resize(hb.max_payload_len() + 1, 0);
    assert_eq!(
        first_event(&raw(hb.id(), hb.crc_extra(), &long, None)),
        Err(DecodeError::LengthOutOfRange {
            msg_id: hb.id(),
            len: long.len() as u8
        })
    );
    // Trailing byte after a valid body.
    let mut trailing = good.to_vec();
    trailing.push(0);
    assert_eq!(
        first_event(&raw(hb.id(), hb.crc_extra(), &trailing, None)),
        Err(DecodeError::BadPayload { msg_id: hb.id() })
    );
    // Invalid enum variant (DroneState has tags 0..=9).
    let mut variant = good.to_vec();
    variant[1] = 10;
    assert_eq!(
        first_event(&raw(hb.id(), hb.crc_extra(), &variant, None)),
        Err(DecodeError::BadPayload { msg_id: hb.id() })
    );
    // Unknown incompat flag.
    assert_eq!(
        first_event(&raw(hb.id(), hb.crc_extra(), good, Some(0x02))),
        Err(DecodeError::UnsupportedFlags { incompat: 0x02 })
    );
}

/// A peer of another protocol version is recognised as such, not as noise.
#[test]
fn version_mismatch_is_distinct() {
    for id in MessageId::ALL {
        for version in [0u8, PROTOCOL_VERSION + 1, 0xFF] {
            let payload = [version, 1, 2, 3];
            let frame = raw(id.id(), crc_extra(id.id(), version), &payload, None);
            assert_eq!(
                first_event(&frame),
                Err(DecodeError::VersionMismatch {
                    msg_id: id.id(),
                    version
                })
            );
        }
    }
    // Also for a message id that exists only in the other version.
    let new_id = MSG_ID_BASE + 0x40;
    let other = PROTOCOL_VERSION + 1;
    let frame = raw(new_id, crc_extra(new_id, other), &[other, 0], None);
    assert_eq!(
        first_event(&frame),
        Err(DecodeError::VersionMismatch {
            msg_id: new_id,
            version: other
        })
    );
}

/// The decoder keeps going after every kind of rejection.
#[test]
fn decoding_continues_after_rejections() {
    let hb = MessageId::Heartbeat;
    let mut enc = Encoder::new(1, 1);
    let good = encode(&mut enc, &sample_messages()[0], 0);
    let mut bytes = Vec::new();
    for bad in [
        raw(0, 50, &[0; 9], None),
        raw(hb.id(), hb.crc_extra() ^ 1, &[1, 0], None),
        raw(hb.id(), crc_extra(hb.id(), 7), &[7, 0], None),
        raw(hb.id(), hb.crc_extra(), &[1, 0xFF], None),
    ] {
        bytes.extend_from_slice(&bad);
        bytes.extend_from_slice(&good);
    }
    let mut dec = Decoder::new();
    let events = decode_all(&mut dec, &bytes);
    assert_eq!(frames_of(&events).len(), 4);
    assert_eq!(events.iter().filter(|e| e.is_err()).count(), 4);
}
