//! The worker's cache: scene files by content hash (`blobs/SHA256`), laid out per job
//! as the scene expects them under `jobs/KEY/` (KEY: the job's content key) with hard
//! links, so a file shared by many jobs is stored once. Past a size cap, what was used
//! least recently goes first: files no job folder uses, then whole job folders (never
//! the job in hand).

use std::collections::{HashMap, HashSet};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// Where a blob is cached. The hash comes from the coordinator, so anything but 64
/// lowercase hex digits (a path, `..`) is refused, never joined.
pub fn blob_path(cache: &Path, sha256: &str) -> Result<PathBuf, String> {
    if !kestrel_proto::is_hash(sha256) {
        return Err(format!("'{sha256}' is not a content hash"));
    }
    Ok(cache.join("blobs").join(sha256))
}

/// A bundle path joined under the job folder, refused if it would leave it.
pub fn safe_join(root: &Path, rel: &str) -> Result<PathBuf, String> {
    kestrel_proto::check_bundle_path(rel).map_err(|e| e.to_string())?;
    Ok(root.join(rel))
}

/// `dst` becomes `src`'s content: a hard link where the file system allows, else a copy.
pub fn link_or_copy(src: &Path, dst: &Path) -> std::io::Result<()> {
    std::fs::hard_link(src, dst).or_else(|_| std::fs::copy(src, dst).map(|_| ()))
}

/// Mark a job folder as used now (its `.used` file's time orders eviction).
pub fn touch_job(root: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(root)?;
    std::fs::write(root.join(".used"), b"")
}

fn last_use(p: &Path) -> SystemTime {
    std::fs::metadata(p).and_then(|m| m.modified()).unwrap_or(SystemTime::UNIX_EPOCH)
}

/// Every file under `dir`, recursively: (inode, bytes).
fn files_of(dir: &Path, out: &mut Vec<(u64, u64)>) {
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        match e.metadata() {
            Ok(m) if m.is_dir() => files_of(&e.path(), out),
            Ok(m) => out.push((m.ino(), m.len())),
            Err(_) => {}
        }
    }
}

/// A job folder: (last use, name, its files as (inode, bytes)).
type Folder = (SystemTime, String, Vec<(u64, u64)>);
/// A blob: (last fetched, hash, inode, bytes).
type Blob = (SystemTime, String, u64, u64);

/// Shrink the cache below `cap` bytes (counting each stored file once), keeping the
/// job folder `keep`. Returns the hashes of the blobs removed.
pub fn evict(cache: &Path, keep: &str, cap: u64) -> Vec<String> {
    let mut folders: Vec<Folder> = Vec::new();
    for e in std::fs::read_dir(cache.join("jobs")).into_iter().flatten().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let mut files = Vec::new();
        files_of(&e.path(), &mut files);
        folders.push((last_use(&e.path().join(".used")), name, files));
    }
    let mut blobs: Vec<Blob> = Vec::new();
    for e in std::fs::read_dir(cache.join("blobs")).into_iter().flatten().flatten() {
        if let Ok(m) = e.metadata() {
            let name = e.file_name().to_string_lossy().into_owned();
            blobs.push((m.modified().unwrap_or(SystemTime::UNIX_EPOCH), name, m.ino(), m.len()));
        }
    }
    let usage = |folders: &[Folder], blobs: &[Blob]| {
        let mut sizes: HashMap<u64, u64> = blobs.iter().map(|b| (b.2, b.3)).collect();
        sizes.extend(folders.iter().flat_map(|f| f.2.iter().copied()));
        sizes.values().sum::<u64>()
    };
    folders.sort();
    blobs.sort();
    let mut removed = Vec::new();
    let in_folders =
        |folders: &[Folder]| -> HashSet<u64> { folders.iter().flat_map(|f| f.2.iter().map(|x| x.0)).collect() };
    // Files no job folder uses, least recently fetched first.
    let used = in_folders(&folders);
    let mut i = 0;
    while usage(&folders, &blobs) > cap && i < blobs.len() {
        if used.contains(&blobs[i].2) {
            i += 1;
            continue;
        }
        let b = blobs.remove(i);
        if std::fs::remove_file(cache.join("blobs").join(&b.1)).is_ok() {
            removed.push(b.1);
        }
    }
    // Then whole job folders, least recently used first, with the files only they use.
    while usage(&folders, &blobs) > cap {
        let Some(at) = folders.iter().position(|f| f.1 != keep) else { break };
        let (_, name, _) = folders.remove(at);
        let _ = std::fs::remove_dir_all(cache.join("jobs").join(&name));
        let used = in_folders(&folders);
        blobs.retain(|b| {
            if used.contains(&b.2) {
                return true;
            }
            if std::fs::remove_file(cache.join("blobs").join(&b.1)).is_ok() {
                removed.push(b.1.clone());
            }
            false
        });
        tracing::info!(job = %name, "cache: evicted a job's files");
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinator_strings_never_become_paths_outside_the_cache() {
        let cache = Path::new("/cache");
        let good = "a".repeat(64);
        assert_eq!(blob_path(cache, &good).unwrap(), cache.join("blobs").join(&good));
        for bad in ["../../etc/passwd", "/etc/passwd", "", &"A".repeat(64), &format!("{}/x", "a".repeat(62))] {
            assert!(blob_path(cache, bad).is_err(), "{bad:?} must be refused");
        }
        for bad in ["../x", "/abs", "a/../../b"] {
            assert!(safe_join(cache, bad).is_err(), "{bad:?} must be refused");
        }
        // The job folder is named by a content key, itself a hash.
        let key = kestrel_proto::job_content_key(&Default::default(), &[]);
        assert!(kestrel_proto::is_hash(&key));
    }

    /// Put a blob of `bytes` bytes in the cache, linked into the given job folders.
    fn blob(cache: &Path, name: char, bytes: usize, jobs: &[&str]) -> String {
        let hash = name.to_string().repeat(64);
        let p = cache.join("blobs").join(&hash);
        std::fs::write(&p, vec![0u8; bytes]).unwrap();
        for j in jobs {
            let root = cache.join("jobs").join(j);
            std::fs::create_dir_all(&root).unwrap();
            link_or_copy(&p, &root.join(format!("{name}.bin"))).unwrap();
        }
        hash
    }

    fn used_at(cache: &Path, job: &str, secs_ago: u64) {
        let root = cache.join("jobs").join(job);
        touch_job(&root).unwrap();
        let t = SystemTime::now() - std::time::Duration::from_secs(secs_ago);
        std::fs::File::options().write(true).open(root.join(".used")).unwrap().set_modified(t).unwrap();
    }

    #[test]
    fn the_cache_evicts_least_recently_used_and_never_the_job_in_hand() {
        let dir = tempfile::tempdir().unwrap();
        let cache = dir.path();
        std::fs::create_dir_all(cache.join("blobs")).unwrap();
        // Jobs old (a, shared with mid, and e), mid (a, b) and new (c, in hand); an
        // orphan file d.
        let a = blob(cache, 'a', 1000, &["old", "mid"]);
        let b = blob(cache, 'b', 1000, &["mid"]);
        let c = blob(cache, 'c', 1000, &["new"]);
        let d = blob(cache, 'd', 1000, &[]);
        let e = blob(cache, 'e', 1000, &["old"]);
        used_at(cache, "old", 300);
        used_at(cache, "mid", 200);
        used_at(cache, "new", 100);
        // Shared files count once: 5000 bytes. Under the cap, nothing goes.
        assert!(evict(cache, "new", 5000).is_empty());
        // The orphan goes first.
        assert_eq!(evict(cache, "new", 4000), vec![d]);
        // Then the oldest folder with its own file; the shared one stays, mid uses it.
        assert_eq!(evict(cache, "new", 3000), vec![e]);
        assert!(!cache.join("jobs/old").exists() && cache.join("blobs").join(&a).exists());
        // Then mid with both its files; the job in hand stays whatever the cap.
        let mut gone = evict(cache, "new", 0);
        gone.sort();
        assert_eq!(gone, vec![a, b]);
        assert!(cache.join("jobs/new/c.bin").exists() && cache.join("blobs").join(&c).exists());
    }
}
