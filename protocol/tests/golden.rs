//! Golden bytes: these tests pin the wire format. Each constant below is
//! the complete frame of one sample message, computed once with this crate
//! and checked in. If a test here fails, the bytes on the wire changed: a
//! drone running the old code will no longer understand the new one. Either
//! undo the change, or bump `PROTOCOL_VERSION`, update the constants and
//! document the change in docs/protocol.md.

mod common;

use common::*;
use postcard::experimental::max_size::MaxSize;
use protocol::frame::{encode_raw, RawHeader, SignWith};
use protocol::messages::*;
use protocol::*;

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Frames of `common::sample_messages()`, sent unsigned by sysid 12,
/// compid 1, with sequence numbers 0..8.
const GOLDEN_UNSIGNED: [&str; 8] = [
    // HEARTBEAT
    "fd0b0000000c01005753040781040702ac02c0c407a9e9",
    // COMMAND
    "fd0c0000010c010157530407060b00000000010900002270",
    // PLAN_HEADER
    concat!(
        "fd450000020c01105753040c070204ac02cdcccc3e00008040cdcccc3e000020410000803f0000803f0000c842000000",
        "3f0ad7233e000060404703803f14000000c00000004000000040effdb6f50de2cd",
    ),
    // PLAN_CHUNK
    concat!(
        "fdf50000030c01115753040c07033c000040c0000030c0000020c0000010c0000000c00000e0bf0000c0bf0000a0bf00",
        "0080bf000040bf000000bf000080be000000000000803e0000003f0000403f0000803f0000a03f0000c03f0000e03f00",
        "000040000010400000204000003040000040400000504000006040000070400000804000008840000090400000984000",
        "00a0400000a8400000b0400000b8400000c0400000c8400000d0400000d8400000e0400000e8400000f0400000f84000",
        "000041000004410000084100000c4100001041000014410000184100001c4100002041000024410000284100002c4100",
        "003041000034410000384100003c41fc3f",
    ),
    // PLAN_ACK
    "fd0a0000040c0112575304070006a10000000020b5f9",
    // PROPOSAL
    concat!(
        "fdd30000050c0120575304070501ab029c018486880801030227cd99b3f603ce99b3f603cf99b3f603d099b3f603d199",
        "b3f603d299b3f603d399b3f603d499b3f603d599b3f603d699b3f603d799b3f603d899b3f603d999b3f603da99b3f603",
        "db99b3f603dc99b3f603dd99b3f603de99b3f603df99b3f603e099b3f603e199b3f603e299b3f603e399b3f603e499b3",
        "f603e599b3f603e699b3f603e799b3f603e899b3f603e999b3f603ea99b3f603eb99b3f603ec99b3f603ed99b3f603ee",
        "99b3f603ef99b3f603f099b3f603f199b3f603f299b3f603f399b3f603bd35",
    ),
    // PROPOSAL_ACK
    "fd090000060c012157530407050301848688086dcf",
    // COMMIT
    "fd0a0000070c0122575304071400ab028d98ac507e7d",
];

/// The heartbeat sample, signed with `common::key()` on link 3 at
/// timestamp 0x0000_1234_5678 (10 µs ticks).
const GOLDEN_SIGNED_HEARTBEAT: &str =
    "fd0b0100000c01005753040781040702ac02c0c407ff36037856341200006e4fc58588f0";

#[test]
fn every_message_type_has_pinned_bytes() {
    let mut enc = Encoder::new(12, 1);
    let mut dec = Decoder::new();
    let frames: Vec<Vec<u8>> = sample_messages()
        .iter()
        .map(|m| encode(&mut enc, m, 0))
        .collect();
    for ((msg, golden), bytes) in sample_messages().iter().zip(GOLDEN_UNSIGNED).zip(&frames) {
        assert_eq!(hex(bytes), golden, "wire bytes of {:?} changed", msg.id());
        // And the golden bytes decode back to the sample.
        let events = decode_all(&mut dec, bytes);
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].as_ref().unwrap().message, *msg);
    }
}

#[test]
fn signed_frame_has_pinned_bytes() {
    let mut enc = Encoder::with_signing(12, 1, key(), 3);
    let bytes = encode(&mut enc, &sample_messages()[0], 0x1234_5678);
    assert_eq!(hex(&bytes), GOLDEN_SIGNED_HEARTBEAT);
    let mut dec = Decoder::with_key(key());
    let events = decode_all(&mut dec, &bytes);
    let frame = events[0].as_ref().unwrap();
    assert_eq!(frame.signature.unwrap().timestamp.ticks(), 0x1234_5678);
    assert!(frame.signature.unwrap().verified);
}

/// The message ids and maximum sizes are part of the format too.
#[test]
fn ids_crc_extras_and_sizes_are_pinned() {
    let table: Vec<(u32, u8, usize)> = MessageId::ALL
        .iter()
        .map(|id| (id.id(), id.crc_extra(), id.max_payload_len()))
        .collect();
    assert_eq!(
        table,
        vec![
            (0x53_5700, 51, 19),   // HEARTBEAT
            (0x53_5701, 148, 53),  // COMMAND
            (0x53_5710, 81, 76),   // PLAN_HEADER
            (0x53_5711, 246, 251), // PLAN_CHUNK
            (0x53_5712, 30, 33),   // PLAN_ACK
            (0x53_5720, 239, 253), // PROPOSAL
            (0x53_5721, 72, 16),   // PROPOSAL_ACK
            (0x53_5722, 160, 18),  // COMMIT
        ]
    );
}

/// A frame produced by pymavlink 2.4.50 (MAVLink 2 HEARTBEAT, msg id 0,
/// CRC_EXTRA 50), unsigned and signed with key bytes 0..32, link 5,
/// timestamp 0x0123456789AB. Our framing, checksum and signature must
/// reproduce a reference implementation byte for byte, or MAVLink routers
/// and tools will drop our frames.
#[test]
fn framing_matches_reference_mavlink_implementation() {
    let payload = [0x04, 0x03, 0x02, 0x01, 0x02, 0x03, 0x51, 0x04, 0x03];
    let mut out = [0u8; MAX_FRAME_LEN];
    let n = encode_raw(
        RawHeader {
            seq: 42,
            sysid: 7,
            compid: 1,
            msg_id: 0,
        },
        50,
        &payload,
        None,
        &mut out,
    )
    .unwrap();
    assert_eq!(hex(&out[..n]), "fd0900002a0701000000040302010203510403df5b");

    let mut bytes = [0u8; 32];
    for (i, b) in bytes.iter_mut().enumerate() {
        *b = i as u8;
    }
    let key = SigningKey::new(bytes);
    let sign = SignWith {
        key: &key,
        link_id: 5,
        timestamp: Timestamp::from_ticks(0x0123_4567_89AB),
    };
    let n = encode_raw(
        RawHeader {
            seq: 43,
            sysid: 7,
            compid: 1,
            msg_id: 0,
        },
        50,
        &payload,
        Some(sign),
        &mut out,
    )
    .unwrap();
    assert_eq!(
        hex(&out[..n]),
        "fd0901002b0701000000040302010203510403282d05ab8967452301767fa8210dd9"
    );
}

/// Each message's compile-time bound equals the size of its worst case, and
/// every payload fits a MAVLink 2 frame.
#[test]
fn max_sizes_match_worst_case_values() {
    for msg in worst_case_messages() {
        let mut buf = [0u8; 512];
        let n = msg.encode_payload(&mut buf).unwrap();
        assert_eq!(n, msg.id().max_payload_len(), "{:?}", msg.id());
        assert!(n <= MAX_PAYLOAD_LEN);
        let mut enc = Encoder::with_signing(1, 1, key(), 0);
        assert!(encode(&mut enc, &msg, 1).len() <= MAX_FRAME_LEN);
    }
    assert_eq!(
        MessageId::PlanChunk.max_body_len(),
        PlanChunk::POSTCARD_MAX_SIZE
    );
}
