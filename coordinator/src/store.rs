//! Content-addressed files on disk: scene bundles by sha256, and finished images.
//! Writes go to a temporary name and are renamed, so a crash never leaves half a file.

pub use kestrel_proto::{is_hash, sha256_hex};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
}

impl Store {
    pub fn open(root: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(root.join("blobs"))?;
        std::fs::create_dir_all(root.join("results"))?;
        Ok(Store { root: root.to_path_buf() })
    }
    pub fn blob_path(&self, hash: &str) -> PathBuf {
        self.root.join("blobs").join(hash)
    }
    pub fn result_path(&self, job: &str) -> PathBuf {
        self.root.join("results").join(format!("{job}.exr"))
    }
    pub fn has_blob(&self, hash: &str) -> bool {
        is_hash(hash) && std::fs::metadata(self.blob_path(hash)).is_ok()
    }
    /// Store bytes under their hash, refusing them if the hash does not match.
    pub fn put_blob(&self, hash: &str, bytes: &[u8]) -> Result<(), String> {
        if !is_hash(hash) {
            return Err(format!("'{hash}' is not a sha256"));
        }
        let actual = sha256_hex(bytes);
        if actual != hash {
            return Err(format!("content of {hash} hashes to {actual}"));
        }
        if self.has_blob(hash) {
            return Ok(());
        }
        // Concurrent submissions may carry the same file: each writes its own temporary.
        let tmp = kestrel_core::imageio::temp_sibling(&self.blob_path(hash));
        std::fs::write(&tmp, bytes).map_err(|e| e.to_string())?;
        std::fs::rename(&tmp, self.blob_path(hash)).map_err(|e| e.to_string())
    }
}
