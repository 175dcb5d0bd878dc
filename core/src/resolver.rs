//! Every file the core opens goes through a [`Resolver`]: relative names are looked
//! up beside the scene and in `<path>` folders, and every file read is recorded so
//! that a farm ships exactly the files a scene references, no more.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

#[derive(Debug, Default)]
pub struct Resolver {
    search: Vec<PathBuf>,
    accessed: Mutex<Vec<PathBuf>>,
    /// Upper bound on one file's size, so a hostile scene cannot make us read a disk.
    pub max_file_bytes: u64,
}

impl Resolver {
    /// A resolver whose first search folder is the scene file's own folder.
    pub fn for_scene(scene: &Path) -> Self {
        let dir = scene.parent().map(Path::to_path_buf).unwrap_or_default();
        Resolver { search: vec![dir], accessed: Mutex::new(Vec::new()), max_file_bytes: 8 << 30 }
    }
    pub fn prepend(&mut self, dir: PathBuf) {
        if !self.search.contains(&dir) {
            self.search.insert(0, dir);
        }
    }
    pub fn append(&mut self, dir: PathBuf) {
        if !self.search.contains(&dir) {
            self.search.push(dir);
        }
    }
    /// Find a named file: absolute names as they are, relative ones in the search folders.
    pub fn resolve(&self, name: &str) -> Result<PathBuf> {
        let p = Path::new(name);
        if p.is_absolute() {
            return if p.is_file() { Ok(p.to_path_buf()) } else { Err(Error::file(p, "file not found")) };
        }
        for dir in &self.search {
            let candidate = dir.join(p);
            if candidate.is_file() {
                return Ok(candidate);
            }
        }
        let tried: Vec<String> = self.search.iter().map(|d| d.join(p).display().to_string()).collect();
        Err(Error::file(p, format!("file not found (looked in: {})", tried.join(", "))))
    }
    pub fn resolve_dir(&self, name: &str) -> Result<PathBuf> {
        let p = Path::new(name);
        if p.is_absolute() {
            return if p.is_dir() { Ok(p.to_path_buf()) } else { Err(Error::file(p, "folder not found")) };
        }
        for dir in &self.search {
            let candidate = dir.join(p);
            if candidate.is_dir() {
                return Ok(candidate);
            }
        }
        Err(Error::file(p, "folder not found"))
    }
    /// Read a whole file, recording it as a dependency of the scene.
    pub fn read(&self, path: &Path) -> Result<Vec<u8>> {
        let meta = std::fs::metadata(path).map_err(|e| Error::file(path, e))?;
        if !meta.is_file() {
            return Err(Error::file(path, "not a regular file"));
        }
        if meta.len() > self.max_file_bytes {
            return Err(Error::file(
                path,
                format!("{} bytes exceeds the limit of {}", meta.len(), self.max_file_bytes),
            ));
        }
        let bytes = std::fs::read(path).map_err(|e| Error::file(path, e))?;
        self.accessed.lock().unwrap().push(path.to_path_buf());
        Ok(bytes)
    }
    /// Every file read so far, in first-read order, without repeats.
    pub fn accessed(&self) -> Vec<PathBuf> {
        let mut seen = std::collections::HashSet::new();
        self.accessed.lock().unwrap().iter().filter(|p| seen.insert((*p).clone())).cloned().collect()
    }
}
