//! A submission's files as they arrive in chunks: checked against the header's list
//! (paths that stay in the scene folder, content hashes, announced sizes, the
//! coordinator's limit), reassembled, and only then handed to the store.

use crate::model::BundleFile;
use std::collections::HashMap;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BundleError {
    #[error("{0}")]
    Invalid(String),
    #[error("{0}")]
    TooLarge(String),
}

/// The files of one submission still to arrive.
pub struct BundleUpload {
    /// Content hash -> announced size, for files the store lacks.
    wanted: HashMap<String, u64>,
    buffers: HashMap<String, Vec<u8>>,
}

impl BundleUpload {
    /// Check a submission's file list; `have(hash)` says which files the store already
    /// has (their chunks, if sent, are skipped).
    pub fn new(files: &[BundleFile], max_bytes: u64, have: impl Fn(&str) -> bool) -> Result<Self, BundleError> {
        let mut total: u64 = 0;
        let mut wanted = HashMap::new();
        for f in files {
            kestrel_proto::check_bundle_path(&f.path).map_err(|e| BundleError::Invalid(e.to_string()))?;
            if !kestrel_proto::is_hash(&f.sha256) {
                return Err(BundleError::Invalid(format!("{}: '{}' is not a sha256", f.path, f.sha256)));
            }
            total = total.saturating_add(f.size);
            if !have(&f.sha256) {
                wanted.insert(f.sha256.clone(), f.size);
            }
        }
        if total > max_bytes {
            return Err(BundleError::TooLarge(format!(
                "the scene's files total {total} bytes, over the limit of {max_bytes}"
            )));
        }
        Ok(BundleUpload { wanted, buffers: HashMap::new() })
    }

    /// One chunk of the file with this content hash.
    pub fn chunk(&mut self, sha256: &str, data: &[u8]) -> Result<(), BundleError> {
        let Some(&size) = self.wanted.get(sha256) else { return Ok(()) };
        let buf = self.buffers.entry(sha256.to_string()).or_default();
        if buf.len() as u64 + data.len() as u64 > size {
            return Err(BundleError::Invalid(format!("file {sha256} is larger than announced")));
        }
        buf.extend_from_slice(data);
        Ok(())
    }

    /// Every wanted file, whole: (hash, bytes). The store checks the hashes.
    pub fn finish(mut self) -> Result<Vec<(String, Vec<u8>)>, BundleError> {
        let mut out = Vec::with_capacity(self.wanted.len());
        for (hash, size) in self.wanted {
            let data = self.buffers.remove(&hash).unwrap_or_default();
            if data.len() as u64 != size {
                return Err(BundleError::Invalid(format!("file {hash}: {} of {size} bytes arrived", data.len())));
            }
            out.push((hash, data));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(path: &str, bytes: &[u8]) -> BundleFile {
        BundleFile { path: path.into(), sha256: kestrel_proto::sha256_hex(bytes), size: bytes.len() as u64 }
    }

    #[test]
    fn files_are_reassembled_from_chunks_and_checked() {
        let (a, b) = (b"<scene/>".to_vec(), vec![7u8; 10]);
        let files = [file("s.xml", &a), file("m/mesh.ply", &b)];
        let mut up = BundleUpload::new(&files, 1 << 20, |_| false).unwrap();
        up.chunk(&files[1].sha256, &b[..4]).unwrap();
        up.chunk(&files[0].sha256, &a).unwrap();
        up.chunk(&files[1].sha256, &b[4..]).unwrap();
        up.chunk(&"0".repeat(64), b"unasked").unwrap();
        let mut got = up.finish().unwrap();
        got.sort();
        let mut want = vec![(files[0].sha256.clone(), a.clone()), (files[1].sha256.clone(), b.clone())];
        want.sort();
        assert_eq!(got, want);
        // A file the store has need not be sent.
        let have = files[0].sha256.clone();
        let up = BundleUpload::new(&files[..1], 1 << 20, |h| h == have).unwrap();
        assert_eq!(up.finish().unwrap(), vec![]);
    }

    #[test]
    fn bad_bundles_are_refused_with_a_reason() {
        let a = b"abc".to_vec();
        let f = file("s.xml", &a);
        let refused =
            |files: &[BundleFile], max: u64| BundleUpload::new(files, max, |_| false).err().unwrap().to_string();
        assert!(refused(&[BundleFile { path: "../x".into(), ..f.clone() }], 100).contains("escapes"));
        assert!(refused(&[BundleFile { sha256: "../../etc".into(), ..f.clone() }], 100).contains("not a sha256"));
        assert!(refused(std::slice::from_ref(&f), 2).contains("over the limit of 2"));
        // Sizes that would wrap are still over the limit.
        let huge = BundleFile { size: u64::MAX, ..f.clone() };
        let other = file("t.xml", b"t");
        assert!(refused(&[huge, other], u64::MAX - 1).contains("over the limit"));
        let mut up = BundleUpload::new(std::slice::from_ref(&f), 100, |_| false).unwrap();
        assert!(up.chunk(&f.sha256, b"abcd").unwrap_err().to_string().contains("larger than announced"));
        let mut up = BundleUpload::new(std::slice::from_ref(&f), 100, |_| false).unwrap();
        up.chunk(&f.sha256, b"ab").unwrap();
        assert!(up.finish().unwrap_err().to_string().contains("2 of 3 bytes"));
    }
}
