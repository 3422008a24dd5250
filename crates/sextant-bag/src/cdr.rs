//! Messages to and from ROS 2's serialized form (encapsulation header + CDR).

use crate::{Error, Result};
use serde::{de::DeserializeOwned, Serialize};

/// `CDR_LE` encapsulation: what ROS 2 (and Sextant) writes.
pub const HEADER_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// `msg` as a ROS 2 serialized message: the encapsulation header then little-endian CDR.
pub fn encode<M: Serialize>(msg: &M) -> Result<Vec<u8>> {
    let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(msg).map_err(|e| Error::Cdr(e.to_string()))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&HEADER_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decode a ROS 2 serialized message (either byte order). Errors for a missing or unknown
/// encapsulation header and for bytes that do not hold an `M`.
pub fn decode<M: DeserializeOwned>(bytes: &[u8]) -> Result<M> {
    if bytes.len() < 4 {
        return Err(Error::Cdr(format!("{} bytes: too short for the encapsulation header", bytes.len())));
    }
    let body = &bytes[4..];
    let r = match (bytes[0], bytes[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body),
        (a, b) => return Err(Error::Cdr(format!("encapsulation {a:02x} {b:02x} is not plain CDR (00 00 / 00 01)"))),
    };
    r.map(|(m, _)| m).map_err(|e| Error::Cdr(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant_msgs::sensor_msgs::Image;
    use sextant_msgs::sextant::AttitudeSolution;

    #[test]
    fn round_trips_and_matches_the_ros2_layout() {
        let img = Image {
            height: 1,
            width: 2,
            encoding: "mono16".into(),
            step: 4,
            data: vec![1, 2, 3, 4],
            ..Default::default()
        };
        let bytes = encode(&img).unwrap();
        // header; stamp 8; frame_id "" = len 1 + NUL (pad to 4); height; width; "mono16" len 7 +
        // 7 bytes; is_bigendian; (pad) step; data len 4 + 4 bytes.
        assert_eq!(&bytes[..4], &HEADER_LE);
        assert_eq!(&bytes[4..12], &[0; 8]);
        assert_eq!(&bytes[12..17], &[1, 0, 0, 0, 0]);
        assert_eq!(decode::<Image>(&bytes).unwrap(), img);
        let sol = AttitudeSolution {
            valid: true,
            matched_catalog_id: vec![7, 9],
            residuals_arcsec: vec![0.5],
            ..Default::default()
        };
        assert_eq!(decode::<AttitudeSolution>(&encode(&sol).unwrap()).unwrap(), sol);
        assert!(decode::<Image>(&bytes[..10]).is_err());
        assert!(decode::<Image>(&[0, 1]).unwrap_err().to_string().contains("too short"));
        assert!(decode::<Image>(&[0, 7, 0, 0, 1]).unwrap_err().to_string().contains("not plain CDR"));
    }
}
