//! Signing keys from files: exactly 32 raw bytes, or 64 hex digits
//! (surrounding whitespace and a trailing newline allowed).

use std::fmt;
use std::path::Path;

use protocol::SigningKey;

/// Why a key file was refused.
#[derive(Debug)]
pub enum KeyError {
    /// The file could not be read.
    Io(std::io::Error),
    /// Neither 32 raw bytes nor 64 hex digits.
    Format {
        /// Bytes in the file.
        len: usize,
    },
    /// 64 characters, but not all hex digits.
    NotHex,
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            KeyError::Io(e) => write!(f, "cannot read key file: {e}"),
            KeyError::Format { len } => write!(
                f,
                "key file must hold 32 raw bytes or 64 hex digits, found {len} bytes"
            ),
            KeyError::NotHex => {
                f.write_str("key file has 64 characters but not all are hex digits")
            }
        }
    }
}

impl std::error::Error for KeyError {}

/// Parses key material (see the module doc).
pub fn parse_key(bytes: &[u8]) -> Result<SigningKey, KeyError> {
    if bytes.len() == 32 {
        let mut k = [0u8; 32];
        k.copy_from_slice(bytes);
        return Ok(SigningKey::new(k));
    }
    let text = bytes.trim_ascii();
    if text.len() != 64 {
        return Err(KeyError::Format { len: bytes.len() });
    }
    let digit = |c: u8| (c as char).to_digit(16).map(|d| d as u8);
    let mut k = [0u8; 32];
    for (i, pair) in text.chunks(2).enumerate() {
        let (Some(hi), Some(lo)) = (digit(pair[0]), digit(pair[1])) else {
            return Err(KeyError::NotHex);
        };
        k[i] = hi << 4 | lo;
    }
    Ok(SigningKey::new(k))
}

/// Reads and parses a key file.
pub fn load_key(path: &Path) -> Result<SigningKey, KeyError> {
    parse_key(&std::fs::read(path).map_err(KeyError::Io)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_and_hex_keys() {
        let raw = [7u8; 32];
        assert_eq!(parse_key(&raw).unwrap().as_bytes(), &raw);
        let hex = "07".repeat(32) + "\n";
        assert_eq!(parse_key(hex.as_bytes()).unwrap().as_bytes(), &raw);
        assert!(matches!(
            parse_key(b"abc"),
            Err(KeyError::Format { len: 3 })
        ));
        assert!(matches!(
            parse_key("zz".repeat(32).as_bytes()),
            Err(KeyError::NotHex)
        ));
    }
}
