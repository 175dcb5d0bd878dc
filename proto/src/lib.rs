//! The kestrel farm protocol (`kestrel.v1`) and the conversions between its messages
//! and kestrel-core types, with validation at that boundary.

pub mod v1 {
    tonic::include_proto!("kestrel.v1");
}

use kestrel_core::film::{Block, Rect};

/// Bumped on any incompatible change; checked when a worker registers.
pub const PROTOCOL_VERSION: u32 = 1;

/// Chunk size for every streamed payload.
pub const CHUNK_BYTES: usize = 1 << 20;

/// Bytes of one pixel's sums in a partial's payload.
pub const PIXEL_BYTES: usize = 64;

#[derive(Debug, thiserror::Error)]
pub enum ProtoError {
    #[error("missing field {0}")]
    Missing(&'static str),
    #[error("invalid {what}: {why}")]
    Invalid { what: &'static str, why: String },
}

impl From<Rect> for v1::Rect {
    fn from(r: Rect) -> Self {
        v1::Rect { x0: r.x0, y0: r.y0, w: r.w, h: r.h }
    }
}

impl From<v1::Rect> for Rect {
    fn from(r: v1::Rect) -> Self {
        Rect { x0: r.x0, y0: r.y0, w: r.w, h: r.h }
    }
}

/// A block's sums as the partial payload: four little-endian i128 per pixel.
pub fn encode_block(b: &Block) -> Vec<u8> {
    let mut out = Vec::with_capacity(b.data.len() * PIXEL_BYTES);
    for px in &b.data {
        for v in px {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// Decode a payload for `rect`, checking its size.
pub fn decode_block(rect: Rect, bytes: &[u8]) -> Result<Block, ProtoError> {
    let n = rect.area() as usize;
    if bytes.len() != n * PIXEL_BYTES {
        return Err(ProtoError::Invalid {
            what: "partial payload",
            why: format!("{} bytes for a {}x{} block, expected {}", bytes.len(), rect.w, rect.h, n * PIXEL_BYTES),
        });
    }
    let mut b = Block::new(rect);
    for (px, chunk) in b.data.iter_mut().zip(bytes.chunks_exact(PIXEL_BYTES)) {
        for (c, v) in px.iter_mut().zip(chunk.chunks_exact(16)) {
            *c = i128::from_le_bytes(v.try_into().unwrap());
        }
    }
    Ok(b)
}

/// Lowercase hex sha256 of a file's bytes: the name it travels and is cached under.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    hex::encode(sha2::Sha256::digest(bytes))
}

/// A valid content hash: 64 lowercase hex digits (so it can never name another path).
pub fn is_hash(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

/// A bundle path must be relative and stay inside the scene's folder: no root, no
/// `..`, no `.`, no backslashes.
pub fn check_bundle_path(p: &str) -> Result<(), ProtoError> {
    let path = std::path::Path::new(p);
    let bad = |why: &str| Err(ProtoError::Invalid { what: "bundle path", why: format!("'{p}' {why}") });
    if p.is_empty() || path.is_absolute() || p.contains('\\') {
        return bad("must be a relative path");
    }
    if !path.components().all(|c| matches!(c, std::path::Component::Normal(_))) {
        return bad("escapes the scene folder");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundle_paths_cannot_escape() {
        for bad in ["/etc/passwd", "../x.obj", "a/../../b", "", "a\\..\\b", "./a"] {
            assert!(check_bundle_path(bad).is_err(), "{bad}");
        }
        assert!(check_bundle_path("meshes/a.obj").is_ok());
        assert!(is_hash(&sha256_hex(b"x")) && !is_hash("../../etc") && !is_hash(&"A".repeat(64)));
    }

    #[test]
    fn block_round_trip_and_size_check() {
        let r = Rect { x0: 3, y0: 4, w: 5, h: 2 };
        let mut b = Block::new(r);
        for (i, px) in b.data.iter_mut().enumerate() {
            *px = [i as i128 * 7, -(i as i128), i128::MAX - i as i128, 1 << 100];
        }
        let bytes = encode_block(&b);
        assert_eq!(decode_block(r, &bytes).unwrap(), b);
        let err = decode_block(r, &bytes[..bytes.len() - 1]).unwrap_err().to_string();
        assert!(err.contains("expected 640"), "{err}");
    }
}
