//! A submission's files as they arrive in chunks: checked against the header's list
//! (paths that stay in the scene folder, content hashes, announced sizes, the
//! coordinator's limit), reassembled, and only then handed to the store.

use crate::model::BundleFile;
use crate::store::Store;
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::io::Write;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BundleError {
    #[error("{0}")]
    Invalid(String),
    #[error("{0}")]
    TooLarge(String),
}

/// The files of one submission still to arrive, each written to a temporary file and
/// hashed as its chunks come, so an upload never sits in memory.
pub struct BundleUpload {
    /// Content hash -> announced size, for files the store lacks.
    wanted: HashMap<String, u64>,
    open: HashMap<String, Incoming>,
    store: Store,
}

struct Incoming {
    path: PathBuf,
    file: std::fs::File,
    hasher: Sha256,
    written: u64,
}

impl Drop for BundleUpload {
    /// An upload abandoned half way leaves nothing behind.
    fn drop(&mut self) {
        for (_, f) in self.open.drain() {
            let _ = std::fs::remove_file(&f.path);
        }
    }
}

impl BundleUpload {
    /// Check a submission's file list against the limit; files the store already has
    /// are skipped (their chunks, if sent, are ignored).
    pub fn new(files: &[BundleFile], max_bytes: u64, store: &Store) -> Result<Self, BundleError> {
        let mut total: u64 = 0;
        let mut wanted = HashMap::new();
        for f in files {
            kestrel_proto::check_bundle_path(&f.path).map_err(|e| BundleError::Invalid(e.to_string()))?;
            if !kestrel_proto::is_hash(&f.sha256) {
                return Err(BundleError::Invalid(format!("{}: '{}' is not a sha256", f.path, f.sha256)));
            }
            total = total.saturating_add(f.size);
            if !store.has_blob(&f.sha256) {
                wanted.insert(f.sha256.clone(), f.size);
            }
        }
        if total > max_bytes {
            return Err(BundleError::TooLarge(format!(
                "the scene's files total {total} bytes, over the limit of {max_bytes}"
            )));
        }
        Ok(BundleUpload { wanted, open: HashMap::new(), store: store.clone() })
    }

    /// One chunk of the file with this content hash (blocking: written to disk).
    pub fn chunk(&mut self, sha256: &str, data: &[u8]) -> Result<(), BundleError> {
        let Some(&size) = self.wanted.get(sha256) else { return Ok(()) };
        let incoming = match self.open.entry(sha256.to_string()) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => {
                let (path, file) =
                    self.store.upload_file().map_err(|e| BundleError::Invalid(format!("upload: {e}")))?;
                e.insert(Incoming { path, file, hasher: Sha256::new(), written: 0 })
            }
        };
        if incoming.written + data.len() as u64 > size {
            return Err(BundleError::Invalid(format!("file {sha256} is larger than announced")));
        }
        incoming.file.write_all(data).map_err(|e| BundleError::Invalid(format!("upload: {e}")))?;
        incoming.hasher.update(data);
        incoming.written += data.len() as u64;
        Ok(())
    }

    /// Every wanted file whole and hashing to its name: moved into the store.
    pub fn finish(mut self) -> Result<(), BundleError> {
        let wanted = std::mem::take(&mut self.wanted);
        for (hash, size) in &wanted {
            let Some(f) = self.open.get(hash) else {
                if *size == 0 {
                    // An empty file has no chunks.
                    let (path, file) = self.store.upload_file().map_err(|e| BundleError::Invalid(e.to_string()))?;
                    self.open.insert(hash.clone(), Incoming { path, file, hasher: Sha256::new(), written: 0 });
                    continue;
                }
                return Err(BundleError::Invalid(format!("file {hash}: 0 of {size} bytes arrived")));
            };
            if f.written != *size {
                return Err(BundleError::Invalid(format!("file {hash}: {} of {size} bytes arrived", f.written)));
            }
        }
        for (hash, mut f) in self.open.drain().collect::<Vec<_>>() {
            let actual = hex::encode(f.hasher.finalize_reset());
            if actual != hash {
                let _ = std::fs::remove_file(&f.path);
                return Err(BundleError::Invalid(format!("content of {hash} hashes to {actual}")));
            }
            f.file.sync_all().map_err(|e| BundleError::Invalid(format!("upload: {e}")))?;
            self.store.adopt_upload(&hash, &f.path).map_err(BundleError::Invalid)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(path: &str, bytes: &[u8]) -> BundleFile {
        BundleFile { path: path.into(), sha256: kestrel_proto::sha256_hex(bytes), size: bytes.len() as u64 }
    }

    fn store() -> (tempfile::TempDir, Store) {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        (dir, store)
    }

    fn uploads_left(dir: &tempfile::TempDir) -> usize {
        std::fs::read_dir(dir.path().join("uploads")).unwrap().count()
    }

    #[test]
    fn files_are_reassembled_from_chunks_on_disk_and_checked() {
        let (dir, store) = store();
        let (a, b, empty) = (b"<scene/>".to_vec(), vec![7u8; 10], Vec::new());
        let files = [file("s.xml", &a), file("m/mesh.ply", &b), file("empty.txt", &empty)];
        let mut up = BundleUpload::new(&files, 1 << 20, &store).unwrap();
        up.chunk(&files[1].sha256, &b[..4]).unwrap();
        up.chunk(&files[0].sha256, &a).unwrap();
        up.chunk(&files[1].sha256, &b[4..]).unwrap();
        up.chunk(&"0".repeat(64), b"unasked").unwrap();
        up.finish().unwrap();
        for (f, bytes) in files.iter().zip([&a, &b, &empty]) {
            assert_eq!(&std::fs::read(store.blob_path(&f.sha256)).unwrap(), bytes, "{}", f.path);
        }
        assert_eq!(uploads_left(&dir), 0);
        // A file the store has need not be sent.
        let up = BundleUpload::new(&files[..1], 1 << 20, &store).unwrap();
        up.finish().unwrap();
    }

    #[test]
    fn bad_bundles_are_refused_with_a_reason_and_leave_nothing() {
        let (dir, store) = store();
        let a = b"abc".to_vec();
        let f = file("s.xml", &a);
        let refused = |files: &[BundleFile], max: u64| BundleUpload::new(files, max, &store).err().unwrap().to_string();
        assert!(refused(&[BundleFile { path: "../x".into(), ..f.clone() }], 100).contains("escapes"));
        assert!(refused(&[BundleFile { sha256: "../../etc".into(), ..f.clone() }], 100).contains("not a sha256"));
        assert!(refused(std::slice::from_ref(&f), 2).contains("over the limit of 2"));
        // Sizes that would wrap are still over the limit.
        let huge = BundleFile { size: u64::MAX, ..f.clone() };
        let other = file("t.xml", b"t");
        assert!(refused(&[huge, other], u64::MAX - 1).contains("over the limit"));
        let mut up = BundleUpload::new(std::slice::from_ref(&f), 100, &store).unwrap();
        assert!(up.chunk(&f.sha256, b"abcd").unwrap_err().to_string().contains("larger than announced"));
        drop(up);
        let mut up = BundleUpload::new(std::slice::from_ref(&f), 100, &store).unwrap();
        up.chunk(&f.sha256, b"ab").unwrap();
        assert!(up.finish().unwrap_err().to_string().contains("2 of 3 bytes"));
        // Content that does not hash to its name.
        let mut up = BundleUpload::new(std::slice::from_ref(&f), 100, &store).unwrap();
        up.chunk(&f.sha256, b"abd").unwrap();
        assert!(up.finish().unwrap_err().to_string().contains("hashes to"));
        assert!(!store.has_blob(&f.sha256));
        assert_eq!(uploads_left(&dir), 0, "abandoned uploads are removed");
    }
}
