//! Fixed-capacity bit sets with a compact wire encoding: [`DroneMask`] (one
//! bit per drone index) and [`MessageMask`] (one bit per uplink message).
//!
//! On the wire a set is its little-endian bytes with trailing zero bytes
//! dropped, as a postcard byte sequence (varint length, then the bytes): an
//! empty set is one byte, drones 0–7 two. The decoder accepts only that
//! canonical form, so equal sets have equal bytes (the uplink compares
//! copies bit for bit).

use postcard::experimental::max_size::MaxSize;
use serde::de::{Error as _, SeqAccess, Visitor};
use serde::ser::SerializeSeq;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::capacity::WIRE;
pub use crate::capacity::WIRE_MAX_UPLINK_MESSAGES;

/// A set of `32 * W` bits (at most 256: elements are `u8`, like drone
/// indices on the wire); bit `k` is element `k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Bits<const W: usize>([u32; W]);

/// A set of drone indices (bit k = drone k), up to [`WIRE`]'s 255 drones.
pub type DroneMask = Bits<DRONE_MASK_WORDS>;
/// Words of a [`DroneMask`].
pub const DRONE_MASK_WORDS: usize = WIRE.drones.div_ceil(32);

/// A set of uplink message indices (bit 0 the header, bit 1 + i chunk i),
/// up to the largest plan the wire carries.
pub type MessageMask = Bits<MESSAGE_MASK_WORDS>;
/// Words of a [`MessageMask`].
pub const MESSAGE_MASK_WORDS: usize = WIRE_MAX_UPLINK_MESSAGES.div_ceil(32);

// Uplink message indices are u8 too.
const _: () = assert!(WIRE_MAX_UPLINK_MESSAGES <= 256);
// Each set's bytes have a one-byte varint length prefix.
const _: () = assert!(4 * DRONE_MASK_WORDS < 128 && 4 * MESSAGE_MASK_WORDS < 128);

impl<const W: usize> Default for Bits<W> {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl<const W: usize> Bits<W> {
    /// Number of elements the set can hold.
    pub const CAPACITY: usize = {
        assert!(W <= 8, "elements are u8");
        32 * W
    };
    /// No element.
    pub const EMPTY: Self = Bits([0; W]);
    /// Every element the set can hold.
    pub const ALL: Self = Bits([u32::MAX; W]);

    /// Elements `0..n` (`n` is clamped to [`Self::CAPACITY`]).
    pub const fn first(n: usize) -> Self {
        let mut words = [0u32; W];
        let mut i = 0;
        while i < W {
            let lo = 32 * i;
            words[i] = if n >= lo + 32 {
                u32::MAX
            } else if n > lo {
                (1u32 << (n - lo)) - 1
            } else {
                0
            };
            i += 1;
        }
        Bits(words)
    }

    /// The set whose first 64 elements are the bits of `bits` (tests and
    /// small swarms).
    pub const fn from_u64(bits: u64) -> Self {
        let mut words = [0u32; W];
        if W > 0 {
            words[0] = bits as u32;
        }
        if W > 1 {
            words[1] = (bits >> 32) as u32;
        }
        Bits(words)
    }

    /// Whether element `index` is in the set (false past the capacity).
    pub const fn contains(self, index: u8) -> bool {
        let index = index as usize;
        index < Self::CAPACITY && self.0[index / 32] & (1 << (index % 32)) != 0
    }

    /// The set with element `index` added (unchanged past the capacity).
    #[must_use]
    pub const fn with(mut self, index: u8) -> Self {
        let index = index as usize;
        if index < Self::CAPACITY {
            self.0[index / 32] |= 1 << (index % 32);
        }
        self
    }

    /// The set with element `index` removed.
    #[must_use]
    pub const fn without(mut self, index: u8) -> Self {
        let index = index as usize;
        if index < Self::CAPACITY {
            self.0[index / 32] &= !(1 << (index % 32));
        }
        self
    }

    /// Elements in both sets.
    #[must_use]
    pub const fn and(mut self, other: Self) -> Self {
        let mut i = 0;
        while i < W {
            self.0[i] &= other.0[i];
            i += 1;
        }
        self
    }

    /// Elements in either set.
    #[must_use]
    pub const fn or(mut self, other: Self) -> Self {
        let mut i = 0;
        while i < W {
            self.0[i] |= other.0[i];
            i += 1;
        }
        self
    }

    /// Elements of `self` not in `other`.
    #[must_use]
    pub const fn minus(mut self, other: Self) -> Self {
        let mut i = 0;
        while i < W {
            self.0[i] &= !other.0[i];
            i += 1;
        }
        self
    }

    /// Whether every element of `other` is in `self`.
    pub const fn includes(self, other: Self) -> bool {
        let mut i = 0;
        while i < W {
            if self.0[i] & other.0[i] != other.0[i] {
                return false;
            }
            i += 1;
        }
        true
    }

    /// Number of elements.
    pub const fn len(self) -> u32 {
        let mut n = 0;
        let mut i = 0;
        while i < W {
            n += self.0[i].count_ones();
            i += 1;
        }
        n
    }

    /// Whether the set is empty.
    pub const fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// The smallest element.
    pub const fn lowest(self) -> Option<u8> {
        let mut i = 0;
        while i < W {
            if self.0[i] != 0 {
                return Some((32 * i + self.0[i].trailing_zeros() as usize) as u8);
            }
            i += 1;
        }
        None
    }

    /// The elements, smallest first.
    pub fn iter(self) -> impl Iterator<Item = u8> {
        let mut rest = self;
        core::iter::from_fn(move || {
            let k = rest.lowest()?;
            rest = rest.without(k);
            Some(k)
        })
    }

    fn byte(&self, i: usize) -> u8 {
        (self.0[i / 4] >> (8 * (i % 4))) as u8
    }

    /// Length of the canonical encoding's byte string.
    fn encoded_len(&self) -> usize {
        (0..4 * W)
            .rev()
            .find(|&i| self.byte(i) != 0)
            .map_or(0, |i| i + 1)
    }
}

impl<const W: usize> MaxSize for Bits<W> {
    const POSTCARD_MAX_SIZE: usize = 1 + 4 * W;
}

impl<const W: usize> Serialize for Bits<W> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let n = self.encoded_len();
        let mut seq = s.serialize_seq(Some(n))?;
        for i in 0..n {
            seq.serialize_element(&self.byte(i))?;
        }
        seq.end()
    }
}

impl<'de, const W: usize> Deserialize<'de> for Bits<W> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<const W: usize>;
        impl<'de, const W: usize> Visitor<'de> for V<W> {
            type Value = Bits<W>;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "at most {} bytes without trailing zeros", 4 * W)
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Bits<W>, A::Error> {
                let mut words = [0u32; W];
                let mut last = None;
                let mut i = 0;
                while let Some(b) = seq.next_element::<u8>()? {
                    if i >= 4 * W {
                        return Err(A::Error::invalid_length(i + 1, &self));
                    }
                    words[i / 4] |= u32::from(b) << (8 * (i % 4));
                    last = Some(b);
                    i += 1;
                }
                if last == Some(0) {
                    return Err(A::Error::custom("trailing zero byte"));
                }
                Ok(Bits(words))
            }
        }
        d.deserialize_seq(V::<W>)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drone_mask_operations() {
        let m = DroneMask::EMPTY.with(0).with(15).with(200);
        assert!(m.contains(0) && m.contains(15) && m.contains(200));
        assert!(!m.contains(1) && !m.contains(16) && !m.contains(255));
        assert_eq!(m.len(), 3);
        let msgs = MessageMask::EMPTY.with(200);
        assert!(msgs.is_empty() && !msgs.contains(200), "past the capacity");
        assert_eq!(m.without(0).lowest(), Some(15));
        assert_eq!(DroneMask::first(3), DroneMask::from_u64(0b111));
        assert_eq!(DroneMask::first(40).len(), 40);
        assert_eq!(DroneMask::first(1000), DroneMask::ALL);
        assert!(DroneMask::first(4).includes(DroneMask::first(2)));
        assert!(!DroneMask::first(2).includes(DroneMask::first(4)));
        assert_eq!(
            DroneMask::first(70)
                .minus(DroneMask::first(65))
                .iter()
                .collect::<std::vec::Vec<_>>(),
            [65, 66, 67, 68, 69]
        );
        assert_eq!(
            m.and(DroneMask::first(16))
                .or(DroneMask::EMPTY.with(3))
                .len(),
            3
        );
    }

    #[test]
    fn encoding_is_trimmed_and_canonical() {
        let mut buf = [0u8; 64];
        let empty = postcard::to_slice(&DroneMask::EMPTY, &mut buf).unwrap();
        assert_eq!(empty, [0]);
        let m = DroneMask::EMPTY.with(0).with(9);
        let bytes = postcard::to_slice(&m, &mut buf).unwrap().to_vec();
        assert_eq!(bytes, [2, 0b1, 0b10]);
        assert_eq!(postcard::from_bytes::<DroneMask>(&bytes).unwrap(), m);
        let all = postcard::to_slice(&DroneMask::ALL, &mut buf).unwrap().len();
        assert_eq!(all, DroneMask::POSTCARD_MAX_SIZE);
        // A trailing zero byte, or more bytes than the set holds, is refused.
        assert!(postcard::from_bytes::<DroneMask>(&[2, 1, 0]).is_err());
        let mut long = [1u8; 34];
        long[0] = 33;
        assert!(postcard::from_bytes::<DroneMask>(&long).is_err());
    }

    #[test]
    fn message_mask_holds_the_largest_uplink() {
        let all = (0..WIRE_MAX_UPLINK_MESSAGES as u8).fold(MessageMask::EMPTY, |m, i| m.with(i));
        assert_eq!(all, MessageMask::first(WIRE_MAX_UPLINK_MESSAGES));
        assert_eq!(all.len() as usize, WIRE_MAX_UPLINK_MESSAGES);
        let drones = (0..WIRE.drones as u8).fold(DroneMask::EMPTY, |m, k| m.with(k));
        assert_eq!(drones.len() as usize, WIRE.drones);
    }
}
