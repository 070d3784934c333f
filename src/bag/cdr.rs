//! CDR payloads as rosbag2 stores them: a 4-byte encapsulation header (`00 01 00 00`
//! little-endian, `00 00 00 00` big-endian plain CDR), then the body, aligned from the
//! first byte after the header. Up to 3 trailing padding bytes are accepted.

use byteorder::{BigEndian, LittleEndian};
use serde::{de::DeserializeOwned, Serialize};

/// A payload that does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum CdrError {
    /// Shorter than the 4-byte header.
    #[error("CDR payload of {0} bytes is shorter than its 4-byte header")]
    TooShort(usize),
    /// An encapsulation other than plain CDR.
    #[error("CDR encapsulation {0:02x} {1:02x} is not plain CDR (00 00 or 00 01)")]
    Encapsulation(u8, u8),
    /// The body does not decode as the type.
    #[error("CDR body does not decode as {type_name}: {message}")]
    Body {
        /// The type.
        type_name: &'static str,
        /// The decoder's message.
        message: String,
    },
    /// Bytes left over beyond alignment padding.
    #[error("CDR body of {type_name} has {extra} bytes left over")]
    Trailing {
        /// The type.
        type_name: &'static str,
        /// Bytes left.
        extra: usize,
    },
}

/// Decodes a payload as `T`. Sequence lengths are checked against the bytes present, so
/// a corrupt length fails instead of allocating.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort(bytes.len()));
    }
    let body = &bytes[4..];
    let type_name = std::any::type_name::<T>()
        .rsplit("::")
        .next()
        .unwrap_or("?");
    let body_err = |e: cdr_encoding::Error| CdrError::Body {
        type_name,
        message: e.to_string(),
    };
    let (value, used) = match (bytes[0], bytes[1]) {
        (0, 1) => cdr_encoding::from_bytes::<T, LittleEndian>(body).map_err(body_err)?,
        (0, 0) => cdr_encoding::from_bytes::<T, BigEndian>(body).map_err(body_err)?,
        (a, b) => return Err(CdrError::Encapsulation(a, b)),
    };
    let extra = body.len().saturating_sub(used);
    if extra > 3 {
        return Err(CdrError::Trailing { type_name, extra });
    }
    Ok(value)
}

/// Encodes `value` as little-endian plain CDR with its header.
pub fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    // Serializing plain structs into a Vec cannot fail.
    if let Ok(body) = cdr_encoding::to_vec::<T, LittleEndian>(value) {
        out.extend_from_slice(&body);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::{Float64, SpeedProfile};

    #[test]
    fn round_trip_header_and_damage() {
        let bytes = encode(&Float64 { data: 1.5 });
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(bytes.len(), 12);
        assert_eq!(decode::<Float64>(&bytes).unwrap().data, 1.5);
        let mut padded = bytes.clone();
        padded.extend([0, 0, 0]);
        assert!(decode::<Float64>(&padded).is_ok());
        assert_eq!(decode::<Float64>(&bytes[..3]), Err(CdrError::TooShort(3)));
        assert!(matches!(
            decode::<Float64>(&[0, 7, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8]),
            Err(CdrError::Encapsulation(0, 7))
        ));
        assert!(matches!(
            decode::<Float64>(&bytes[..8]),
            Err(CdrError::Body { .. })
        ));
    }

    #[test]
    fn a_huge_sequence_length_fails_without_allocating() {
        let p = SpeedProfile {
            speeds_mps: vec![1.0; 3],
            ..Default::default()
        };
        let mut bytes = encode(&p);
        // The speeds' length follows header (stamp 8 + frame_id 4+1 → padded) and stop_id
        // and dt_s; find the count 3 and make it 2^32 − 1.
        let pos = bytes
            .windows(4)
            .position(|w| w == [3, 0, 0, 0])
            .expect("sequence count");
        bytes[pos..pos + 4].copy_from_slice(&[0xff; 4]);
        assert!(decode::<SpeedProfile>(&bytes).is_err());
    }
}
