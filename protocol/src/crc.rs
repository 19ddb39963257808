//! Checksums used on the wire: CRC-16/MCRF4XX (the MAVLink frame checksum,
//! seeded per message with a CRC_EXTRA byte) and CRC-32/ISO-HDLC (end-to-end
//! digests of a whole plan or interval vector that spans several frames).
//!
//! Both are table driven with tables built at compile time, because the
//! decoder checks a CRC for every candidate frame and the test suite runs it
//! unoptimised over millions of candidates.

/// CRC-16/MCRF4XX: reflected polynomial 0x1021 (0x8408), init 0xFFFF, no final XOR.
/// This is MAVLink's `crc_accumulate` ("X.25" in the MAVLink sources).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crc16(u16);

/// The table of a reflected (least significant bit first) CRC with the
/// reflected polynomial `poly`: entry i is the register after shifting the
/// byte i through it.
const fn reflected_table(poly: u32) -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = i as u32;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ poly
            } else {
                crc >> 1
            };
            bit += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
}

const CRC16_TABLE: [u16; 256] = {
    // The register never exceeds 16 bits: it starts below 256 and the
    // polynomial is a 16-bit one.
    let wide = reflected_table(0x8408);
    let mut table = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        table[i] = wide[i] as u16;
        i += 1;
    }
    table
};

impl Crc16 {
    /// A fresh accumulator (0xFFFF).
    pub const fn new() -> Self {
        Crc16(0xFFFF)
    }

    /// Accumulates one byte.
    #[inline]
    pub const fn push(self, byte: u8) -> Self {
        let idx = ((self.0 ^ byte as u16) & 0xFF) as usize;
        Crc16((self.0 >> 8) ^ CRC16_TABLE[idx])
    }

    /// Accumulates a slice.
    pub const fn update(mut self, bytes: &[u8]) -> Self {
        let mut i = 0;
        while i < bytes.len() {
            self = self.push(bytes[i]);
            i += 1;
        }
        self
    }

    /// The checksum so far.
    pub const fn value(self) -> u16 {
        self.0
    }
}

impl Default for Crc16 {
    fn default() -> Self {
        Self::new()
    }
}

/// CRC-32/ISO-HDLC (the zlib / Ethernet CRC): reflected 0x04C11DB7, init and
/// final XOR 0xFFFFFFFF.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crc32(u32);

const CRC32_TABLE: [u32; 256] = reflected_table(0xEDB8_8320);

impl Crc32 {
    /// A fresh accumulator.
    pub const fn new() -> Self {
        Crc32(0xFFFF_FFFF)
    }

    /// Accumulates a slice.
    pub const fn update(mut self, bytes: &[u8]) -> Self {
        let mut i = 0;
        while i < bytes.len() {
            let idx = ((self.0 ^ bytes[i] as u32) & 0xFF) as usize;
            self.0 = (self.0 >> 8) ^ CRC32_TABLE[idx];
            i += 1;
        }
        self
    }

    /// Accumulates the little-endian bytes of a word.
    pub const fn update_u32(self, word: u32) -> Self {
        self.update(&word.to_le_bytes())
    }

    /// The finished checksum.
    pub const fn value(self) -> u32 {
        self.0 ^ 0xFFFF_FFFF
    }
}

impl Default for Crc32 {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Check values from the CRC catalogue ("123456789").
    #[test]
    fn crc16_mcrf4xx_check_value() {
        assert_eq!(Crc16::new().update(b"123456789").value(), 0x6F91);
    }

    #[test]
    fn crc32_iso_hdlc_check_value() {
        assert_eq!(Crc32::new().update(b"123456789").value(), 0xCBF4_3926);
    }

    /// The table must agree with MAVLink's bitwise `crc_accumulate`.
    #[test]
    fn crc16_table_matches_mavlink_crc_accumulate() {
        fn accumulate(data: u8, crc: u16) -> u16 {
            let mut tmp = data ^ (crc & 0xFF) as u8;
            tmp ^= tmp << 4;
            (crc >> 8) ^ ((tmp as u16) << 8) ^ ((tmp as u16) << 3) ^ ((tmp as u16) >> 4)
        }
        let mut a = Crc16::new();
        let mut b = 0xFFFFu16;
        for i in 0..2000u32 {
            let byte = (i.wrapping_mul(2_654_435_761) >> 13) as u8;
            a = a.push(byte);
            b = accumulate(byte, b);
            assert_eq!(a.value(), b);
        }
    }
}
