//! Message bodies: the v3 extended header and metadata, and the pose-carrying contents
//! (TRANSFORM, POSITION, TDATA), decoded to poses and encoded for tests and peers.
//!
//! A v3 body (header version 2) is `extended header (12 bytes) | content | metadata
//! header | metadata values`; the extended header gives the sizes, so the content is
//! what lies between. v1/v2 bodies are the content alone.

use super::crc::crc64;
use super::header::{Header, HEADER_SIZE};
use nalgebra::{Matrix3, Vector3};
use pivotcal_core::{Pose, Tool, Tracker};

/// Size of one TDATA element: name `char[20]`, type u8, reserved u8, 12 float32.
pub const TDATA_ELEMENT_SIZE: usize = 70;
/// Size of a TRANSFORM content: 12 float32.
pub const TRANSFORM_SIZE: usize = 48;
/// Size of the v3 extended header.
pub const EXTENDED_HEADER_SIZE: usize = 12;

/// IANA character set number of US-ASCII, for metadata values.
pub const IANA_US_ASCII: u16 = 3;
/// IANA character set number of UTF-8.
pub const IANA_UTF8: u16 = 106;

/// Why a body that passed its CRC cannot be decoded.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum BodyError {
    /// The body is shorter than its layout needs.
    #[error("{what}: {found} bytes, need {needed}")]
    TooShort {
        /// What was being read.
        what: &'static str,
        /// Bytes available.
        found: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// A size does not fit the layout.
    #[error("{0}")]
    Layout(String),
}

/// The v3 extended header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExtendedHeader {
    /// Size of the extended header itself (12 in v3).
    pub header_size: u16,
    /// Size of the metadata header (2 + 8 per key).
    pub metadata_header_size: u16,
    /// Size of the metadata keys and values.
    pub metadata_size: u32,
    /// Message id.
    pub message_id: u32,
}

/// One tracked tool of a TDATA message.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingElement {
    /// Tool name (PLUS: the transform name, e.g. `StylusToTracker`).
    pub name: String,
    /// 1 tracker, 2 6D, 3 3D (position only), 4 5D.
    pub kind: u8,
    /// The 12 floats exactly as sent (rotation column by column, then translation).
    pub values: [f32; 12],
}

/// The part of a body this client understands.
#[derive(Clone, Debug, PartialEq)]
pub enum Content {
    /// TRANSFORM: 12 float32, rotation column by column then translation.
    Transform([f32; 12]),
    /// POSITION: position and quaternion `(x, y, z, w)` (w derived when only three
    /// quaternion elements were sent; `None` for position-only messages).
    Position {
        /// Position.
        position: [f32; 3],
        /// Quaternion x, y, z, w.
        quaternion: Option<[f32; 4]>,
    },
    /// TDATA: several tools.
    TrackingData(Vec<TrackingElement>),
    /// Any other type (skipped by the caller).
    Other,
}

/// A decoded body.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    /// The v3 extended header, when the header version is 2 or more.
    pub extended: Option<ExtendedHeader>,
    /// The v3 metadata, key and value, in order.
    pub metadata: Vec<(String, String)>,
    /// The content.
    pub content: Content,
}

fn be_f32(b: &[u8]) -> f32 {
    f32::from_be_bytes([b[0], b[1], b[2], b[3]])
}
fn be_u16(b: &[u8]) -> u16 {
    u16::from_be_bytes([b[0], b[1]])
}
fn be_u32(b: &[u8]) -> u32 {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]])
}

fn need(what: &'static str, b: &[u8], n: usize) -> Result<(), BodyError> {
    if b.len() < n {
        Err(BodyError::TooShort {
            what,
            found: b.len(),
            needed: n,
        })
    } else {
        Ok(())
    }
}

fn twelve(b: &[u8]) -> [f32; 12] {
    let mut v = [0f32; 12];
    for (i, x) in v.iter_mut().enumerate() {
        *x = be_f32(&b[4 * i..]);
    }
    v
}

/// Decodes a body whose CRC was checked.
pub fn decode_body(header: &Header, body: &[u8]) -> Result<Body, BodyError> {
    let (extended, content_bytes, metadata) = if header.version >= 2 {
        need("extended header", body, EXTENDED_HEADER_SIZE)?;
        let ext = ExtendedHeader {
            header_size: be_u16(&body[0..]),
            metadata_header_size: be_u16(&body[2..]),
            metadata_size: be_u32(&body[4..]),
            message_id: be_u32(&body[8..]),
        };
        let start = ext.header_size as usize;
        let meta_len = ext.metadata_header_size as usize + ext.metadata_size as usize;
        if start < EXTENDED_HEADER_SIZE || start + meta_len > body.len() {
            return Err(BodyError::Layout(format!(
                "extended header claims {} + {} + {} bytes of a {}-byte body",
                start,
                ext.metadata_header_size,
                ext.metadata_size,
                body.len()
            )));
        }
        let meta_start = body.len() - meta_len;
        let metadata = decode_metadata(&body[meta_start..], ext.metadata_header_size as usize)?;
        (Some(ext), &body[start..meta_start], metadata)
    } else {
        (None, body, Vec::new())
    };
    let content = decode_content(&header.type_name, content_bytes)?;
    Ok(Body {
        extended,
        metadata,
        content,
    })
}

fn decode_metadata(b: &[u8], header_size: usize) -> Result<Vec<(String, String)>, BodyError> {
    if b.is_empty() {
        return Ok(Vec::new());
    }
    need("metadata header", b, 2)?;
    let count = be_u16(b) as usize;
    let index_end = 2 + 8 * count;
    if index_end > header_size || header_size > b.len() {
        return Err(BodyError::Layout(format!(
            "metadata header of {header_size} bytes cannot hold {count} keys"
        )));
    }
    let mut out = Vec::with_capacity(count);
    let mut at = header_size;
    for i in 0..count {
        let e = &b[2 + 8 * i..];
        let key_len = be_u16(e) as usize;
        let value_len = be_u32(&e[4..]) as usize;
        let end = at
            .checked_add(key_len)
            .and_then(|x| x.checked_add(value_len))
            .filter(|&x| x <= b.len())
            .ok_or_else(|| BodyError::Layout(format!("metadata entry {i} runs past the body")))?;
        let key = String::from_utf8_lossy(&b[at..at + key_len]).into_owned();
        let value = String::from_utf8_lossy(&b[at + key_len..end]).into_owned();
        out.push((key, value));
        at = end;
    }
    Ok(out)
}

fn decode_content(type_name: &str, b: &[u8]) -> Result<Content, BodyError> {
    Ok(match type_name {
        "TRANSFORM" => {
            need("TRANSFORM body", b, TRANSFORM_SIZE)?;
            Content::Transform(twelve(b))
        }
        "POSITION" => {
            match b.len() {
                12 => Content::Position {
                    position: [be_f32(b), be_f32(&b[4..]), be_f32(&b[8..])],
                    quaternion: None,
                },
                24 => {
                    let (x, y, z) = (be_f32(&b[12..]), be_f32(&b[16..]), be_f32(&b[20..]));
                    let w = (1.0 - (x * x + y * y + z * z)).max(0.0).sqrt();
                    Content::Position {
                        position: [be_f32(b), be_f32(&b[4..]), be_f32(&b[8..])],
                        quaternion: Some([x, y, z, w]),
                    }
                }
                28 => Content::Position {
                    position: [be_f32(b), be_f32(&b[4..]), be_f32(&b[8..])],
                    quaternion: Some([be_f32(&b[12..]), be_f32(&b[16..]), be_f32(&b[20..]), be_f32(&b[24..])]),
                },
                n => {
                    return Err(BodyError::Layout(format!(
                        "POSITION body of {n} bytes is not the OpenIGTLink layout (12, 24 or 28 bytes: position, then quaternion x y z [w])"
                    )))
                }
            }
        }
        "TDATA" => {
            if !b.len().is_multiple_of(TDATA_ELEMENT_SIZE) {
                return Err(BodyError::Layout(format!(
                    "TDATA body of {} bytes is not a whole number of {TDATA_ELEMENT_SIZE}-byte elements",
                    b.len()
                )));
            }
            Content::TrackingData(
                b.chunks_exact(TDATA_ELEMENT_SIZE)
                    .map(|e| {
                        let end = e[..20].iter().position(|&c| c == 0).unwrap_or(20);
                        TrackingElement {
                            name: String::from_utf8_lossy(&e[..end]).into_owned(),
                            kind: e[20],
                            values: twelve(&e[22..]),
                        }
                    })
                    .collect(),
            )
        }
        _ => Content::Other,
    })
}

/// A pose from the 12 TRANSFORM/TDATA floats (rotation column by column, then
/// translation), validated.
pub fn pose_from_twelve(v: &[f32; 12]) -> Result<Pose<Tool, Tracker>, pivotcal_core::PoseError> {
    let f = |i: usize| v[i] as f64;
    let rotation = Matrix3::new(f(0), f(3), f(6), f(1), f(4), f(7), f(2), f(5), f(8));
    Pose::new(rotation, Vector3::new(f(9), f(10), f(11)))
}

/// The 12 TRANSFORM floats of a pose.
pub fn twelve_from_pose(p: &Pose<Tool, Tracker>) -> [f32; 12] {
    let r = p.rotation();
    let t = p.translation();
    let mut v = [0f32; 12];
    for c in 0..3 {
        for k in 0..3 {
            v[3 * c + k] = r[(k, c)] as f32;
        }
        v[9 + c] = t[c] as f32;
    }
    v
}

/// What a `TransformStatus` metadata entry says, when present: `Some(Err(value))` when
/// the sender marked the pose invalid (PLUS sends `INVALID` for a tool out of view).
pub fn transform_status(metadata: &[(String, String)]) -> Option<Result<(), String>> {
    metadata
        .iter()
        .find(|(k, _)| k.ends_with("TransformStatus"))
        .map(|(_, v)| {
            if v.trim().eq_ignore_ascii_case("OK") {
                Ok(())
            } else {
                Err(v.clone())
            }
        })
}

/// Encoded TRANSFORM content.
pub fn transform_content(values: &[f32; 12]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_be_bytes()).collect()
}

/// Encoded TDATA content.
pub fn tdata_content(elements: &[TrackingElement]) -> Vec<u8> {
    let mut out = Vec::with_capacity(elements.len() * TDATA_ELEMENT_SIZE);
    for e in elements {
        let mut name = [0u8; 20];
        let n = e.name.as_bytes();
        name[..n.len().min(20)].copy_from_slice(&n[..n.len().min(20)]);
        out.extend_from_slice(&name);
        out.push(e.kind);
        out.push(0);
        out.extend(e.values.iter().flat_map(|v| v.to_be_bytes()));
    }
    out
}

/// Encoded STT_TDATA content: resolution (ms between frames, 0 = as fast as
/// possible) and a coordinate-system name (`char[32]`).
pub fn stt_tdata_content(resolution_ms: i32, coordinate_name: &str) -> Vec<u8> {
    let mut out = resolution_ms.to_be_bytes().to_vec();
    let mut name = [0u8; 32];
    let n = coordinate_name.as_bytes();
    name[..n.len().min(32)].copy_from_slice(&n[..n.len().min(32)]);
    out.extend_from_slice(&name);
    out
}

/// A whole message (header + body) with a correct CRC. With `version >= 2` the body
/// gets the v3 extended header and the metadata.
pub fn encode_message(
    version: u16,
    type_name: &str,
    device_name: &str,
    time_seconds: f64,
    content: &[u8],
    metadata: &[(&str, &str)],
) -> Vec<u8> {
    let mut body = Vec::with_capacity(content.len() + 64);
    if version >= 2 {
        let mut meta_header = (metadata.len() as u16).to_be_bytes().to_vec();
        let mut meta_body = Vec::new();
        for (k, v) in metadata {
            meta_header.extend_from_slice(&(k.len() as u16).to_be_bytes());
            meta_header.extend_from_slice(&IANA_US_ASCII.to_be_bytes());
            meta_header.extend_from_slice(&(v.len() as u32).to_be_bytes());
            meta_body.extend_from_slice(k.as_bytes());
            meta_body.extend_from_slice(v.as_bytes());
        }
        body.extend_from_slice(&(EXTENDED_HEADER_SIZE as u16).to_be_bytes());
        body.extend_from_slice(&(meta_header.len() as u16).to_be_bytes());
        body.extend_from_slice(&(meta_body.len() as u32).to_be_bytes());
        body.extend_from_slice(&0u32.to_be_bytes());
        body.extend_from_slice(content);
        body.extend_from_slice(&meta_header);
        body.extend_from_slice(&meta_body);
    } else {
        body.extend_from_slice(content);
    }
    let header = Header {
        version,
        type_name: type_name.into(),
        device_name: device_name.into(),
        timestamp: Header::timestamp_from_seconds(time_seconds),
        body_size: body.len() as u64,
        crc: crc64(&body),
    };
    let mut out = Vec::with_capacity(HEADER_SIZE + body.len());
    out.extend_from_slice(&header.encode());
    out.extend_from_slice(&body);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::igtl::header::HEADER_SIZE;

    fn split(msg: &[u8]) -> (Header, &[u8]) {
        let h = Header::decode(msg[..HEADER_SIZE].try_into().unwrap()).unwrap();
        (h, &msg[HEADER_SIZE..])
    }

    #[test]
    fn transform_column_major_layout() {
        // A rotation of 90 deg about z: x -> y. Column 1 of R is (0, 1, 0).
        let v = [
            0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 10.0, 20.0, 30.0,
        ];
        let msg = encode_message(1, "TRANSFORM", "Stylus", 0.0, &transform_content(&v), &[]);
        assert_eq!(msg.len(), HEADER_SIZE + 48);
        let (h, body) = split(&msg);
        let b = decode_body(&h, body).unwrap();
        let Content::Transform(got) = b.content else {
            panic!("not a transform")
        };
        let pose = pose_from_twelve(&got).unwrap();
        let p = pose.transform_point(&pivotcal_core::Point::new(1.0, 0.0, 0.0));
        assert_eq!(p.to_array(), [10.0, 21.0, 30.0]);
        assert_eq!(twelve_from_pose(&pose), v);
    }

    #[test]
    fn v3_metadata_round_trip() {
        let v = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        let msg = encode_message(
            2,
            "TRANSFORM",
            "StylusToTracker",
            1.5,
            &transform_content(&v),
            &[("TransformStatus", "INVALID"), ("Unit", "mm")],
        );
        let (h, body) = split(&msg);
        assert_eq!(h.version, 2);
        let b = decode_body(&h, body).unwrap();
        assert_eq!(b.extended.unwrap().header_size, 12);
        assert_eq!(
            b.metadata[0],
            ("TransformStatus".to_string(), "INVALID".to_string())
        );
        assert_eq!(b.metadata[1], ("Unit".to_string(), "mm".to_string()));
        assert_eq!(
            transform_status(&b.metadata),
            Some(Err("INVALID".to_string()))
        );
        assert!(matches!(b.content, Content::Transform(_)));
    }

    #[test]
    fn tdata_elements() {
        let els = vec![
            TrackingElement {
                name: "Stylus".into(),
                kind: 2,
                values: [1.0; 12],
            },
            TrackingElement {
                name: "Reference".into(),
                kind: 1,
                values: [2.0; 12],
            },
        ];
        let content = tdata_content(&els);
        assert_eq!(content.len(), 140);
        let msg = encode_message(1, "TDATA", "Tracker", 0.0, &content, &[]);
        let (h, body) = split(&msg);
        assert_eq!(
            decode_body(&h, body).unwrap().content,
            Content::TrackingData(els)
        );
        // 71 bytes is not a whole element.
        let msg = encode_message(1, "TDATA", "Tracker", 0.0, &[0u8; 71], &[]);
        let (h, body) = split(&msg);
        assert!(matches!(decode_body(&h, body), Err(BodyError::Layout(_))));
    }

    #[test]
    fn position_layouts() {
        let mut c: Vec<u8> = [1.0f32, 2.0, 3.0, 0.0, 0.0, 0.6, 0.8]
            .iter()
            .flat_map(|v| v.to_be_bytes())
            .collect();
        let msg = encode_message(1, "POSITION", "P", 0.0, &c, &[]);
        let (h, body) = split(&msg);
        assert_eq!(
            decode_body(&h, body).unwrap().content,
            Content::Position {
                position: [1.0, 2.0, 3.0],
                quaternion: Some([0.0, 0.0, 0.6, 0.8])
            }
        );
        c.truncate(24);
        let msg = encode_message(1, "POSITION", "P", 0.0, &c, &[]);
        let (h, body) = split(&msg);
        let Content::Position {
            quaternion: Some(q),
            ..
        } = decode_body(&h, body).unwrap().content
        else {
            panic!()
        };
        assert!((q[3] - 0.8).abs() < 1e-6);
        let msg = encode_message(1, "POSITION", "P", 0.0, &[0u8; 152], &[]);
        let (h, body) = split(&msg);
        assert!(matches!(decode_body(&h, body), Err(BodyError::Layout(_))));
    }

    #[test]
    fn bad_metadata_sizes_are_errors_not_panics() {
        let v = [0f32; 12];
        let mut msg = encode_message(
            2,
            "TRANSFORM",
            "S",
            0.0,
            &transform_content(&v),
            &[("a", "b")],
        );
        // Claim a huge metadata size.
        msg[HEADER_SIZE + 4..HEADER_SIZE + 8].copy_from_slice(&u32::MAX.to_be_bytes());
        let (h, body) = split(&msg);
        assert!(decode_body(&h, body).is_err());
        let short = encode_message(2, "TRANSFORM", "S", 0.0, &[], &[]);
        let (h, body) = split(&short);
        assert!(decode_body(&h, body).is_err());
    }
}
