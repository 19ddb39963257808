//! Arbitrary bytes, in arbitrary chunks, into the streaming decoder, with
//! and without a signing key. Run: `cargo +nightly fuzz run decoder`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use protocol::{Decoder, Message, SigningKey, MAX_FRAME_LEN, MAX_PAYLOAD_LEN};

fn check(frame: &protocol::Frame) {
    // An accepted frame is well formed: its message re-encodes within bounds
    // and decodes back to the same bits.
    let mut buf = [0u8; MAX_PAYLOAD_LEN];
    let n = frame.message.encode_payload(&mut buf).expect("fits");
    assert!(n <= frame.message.id().max_payload_len());
    let again = Message::decode_payload(frame.message.id(), &buf[..n]).expect("re-decodes");
    let mut buf2 = [0u8; MAX_PAYLOAD_LEN];
    let m = again.encode_payload(&mut buf2).expect("fits");
    assert_eq!(&buf[..n], &buf2[..m]);
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else { return };
    let mut dec = if mode & 1 == 0 { Decoder::new() } else { Decoder::with_key(SigningKey::new([0x5A; 32])) };
    // Chunk sizes from the mode byte: 1..=128, or everything at once.
    let chunk = if mode & 0x80 != 0 { rest.len().max(1) } else { usize::from(mode >> 1) + 1 };
    for piece in rest.chunks(chunk) {
        for event in dec.feed(piece) {
            if let Ok(frame) = event {
                check(&frame);
            }
        }
        assert!(dec.buffered() < MAX_FRAME_LEN);
    }
    // The byte-at-a-time path must agree on what is accepted.
    let mut a = Decoder::new();
    let mut b = Decoder::new();
    let whole: Vec<_> = a.feed(rest).filter_map(Result::ok).collect();
    let mut single = Vec::new();
    for &byte in rest {
        if let Some(Ok(f)) = b.push(byte) {
            single.push(f);
        }
        while let Some(e) = b.poll() {
            if let Ok(f) = e {
                single.push(f);
            }
        }
    }
    assert_eq!(whole.len(), single.len());
});
