//! Content-addressed files on disk: scene bundles by sha256, and finished images.
//! Writes go to a temporary name and are renamed, so a crash never leaves half a file.

pub use kestrel_proto::is_hash;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct Store {
    root: PathBuf,
}

impl Store {
    pub fn open(root: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(root.join("blobs"))?;
        std::fs::create_dir_all(root.join("results"))?;
        // Uploads in progress; whatever a crash left here is garbage.
        let _ = std::fs::remove_dir_all(root.join("uploads"));
        std::fs::create_dir_all(root.join("uploads"))?;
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
    /// Remove stored scene files not in `keep` and not written in the last `grace`
    /// (an upload may have just put one there for a job being admitted). Returns how many.
    pub fn collect_garbage(&self, keep: &std::collections::HashSet<String>, grace: std::time::Duration) -> usize {
        let Ok(entries) = std::fs::read_dir(self.root.join("blobs")) else { return 0 };
        let mut removed = 0;
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let young = e.metadata().and_then(|m| m.modified()).is_ok_and(|t| t.elapsed().is_ok_and(|a| a < grace));
            if is_hash(&name) && !keep.contains(&name) && !young && std::fs::remove_file(e.path()).is_ok() {
                removed += 1;
            }
        }
        removed
    }

    /// Store `bytes` (which hash to `hash`) durably under their hash.
    pub fn write_blob(&self, hash: &str, bytes: &[u8]) -> Result<(), String> {
        if !is_hash(hash) {
            return Err(format!("'{hash}' is not a sha256"));
        }
        let (tmp, mut f) = self.upload_file().map_err(|e| e.to_string())?;
        use std::io::Write;
        f.write_all(bytes).and_then(|_| f.sync_all()).map_err(|e| e.to_string())?;
        self.adopt_upload(hash, &tmp)
    }

    /// A fresh temporary file for an upload in progress.
    pub fn upload_file(&self) -> std::io::Result<(PathBuf, std::fs::File)> {
        let mut b = [0u8; 8];
        getrandom::fill(&mut b).map_err(|e| std::io::Error::other(e.to_string()))?;
        let path = self.root.join("uploads").join(hex::encode(b));
        Ok((path.clone(), std::fs::File::create_new(&path)?))
    }

    /// Move a finished upload whose content hashes to `hash` into the store.
    pub fn adopt_upload(&self, hash: &str, path: &Path) -> Result<(), String> {
        if !is_hash(hash) {
            return Err(format!("'{hash}' is not a sha256"));
        }
        std::fs::rename(path, self.blob_path(hash)).map_err(|e| e.to_string())
    }
}
