//! Durable coordinator state: jobs and committed units in SQLite, accepted partials as
//! files. A unit counts as committed only once its partial is on disk and its row is
//! in the database, so after a crash (even `kill -9`) every job resumes with exactly
//! the units it had; the image is made by merging those partials (and an adaptive job's
//! in-memory sums are rebuilt from them), which is exact, so the final image is the same
//! bits as an undisturbed run's.

use crate::model::BundleFile;
use crate::plan::UnitSpec;
use kestrel_core::film::{Block, Rect};
use kestrel_core::job::JobSpec;
use kestrel_proto::v1;
use prost::Message;
use rusqlite::{params, Connection};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

#[derive(Clone)]
pub struct Db {
    conn: Arc<Mutex<Connection>>,
    partials: PathBuf,
}

/// A job as the database remembers it.
pub struct StoredJob {
    pub id: String,
    pub seq: u64,
    pub spec: JobSpec,
    pub files: Vec<BundleFile>,
    pub state: String,
    pub error: String,
    pub committed: Vec<u32>,
    /// An adaptive job's rounds after the first, as planned, or why they cannot be read.
    pub rounds: Result<Vec<Vec<UnitSpec>>, String>,
    /// Units cut short by draining workers, in order: (unit, cut at sample, index of the
    /// unit made of the rest).
    pub splits: Vec<(u32, u64, u32)>,
}

/// Bytes of one stored unit: index, tile (4 x u32), sample range (2 x u64).
const UNIT_BYTES: usize = 36;

fn encode_units(units: &[UnitSpec]) -> Vec<u8> {
    let mut out = Vec::with_capacity(units.len() * UNIT_BYTES);
    for u in units {
        for v in [u.index, u.tile.x0, u.tile.y0, u.tile.w, u.tile.h] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&u.samples.start.to_le_bytes());
        out.extend_from_slice(&u.samples.end.to_le_bytes());
    }
    out
}

fn decode_units(bytes: &[u8]) -> Result<Vec<UnitSpec>, String> {
    if !bytes.len().is_multiple_of(UNIT_BYTES) {
        return Err(format!("stored round of {} bytes is not whole units", bytes.len()));
    }
    Ok(bytes
        .chunks_exact(UNIT_BYTES)
        .map(|c| {
            let u = |i: usize| u32::from_le_bytes(c[i * 4..i * 4 + 4].try_into().unwrap());
            let q = |i: usize| u64::from_le_bytes(c[i..i + 8].try_into().unwrap());
            UnitSpec { index: u(0), tile: Rect { x0: u(1), y0: u(2), w: u(3), h: u(4) }, samples: q(20)..q(28) }
        })
        .collect())
}

fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

impl Db {
    /// The connection, even after a panic elsewhere held it (SQLite's own transactions
    /// keep the database whole).
    fn conn(&self) -> std::sync::MutexGuard<'_, Connection> {
        self.conn.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    pub fn open(dir: &Path) -> Result<Self, String> {
        std::fs::create_dir_all(dir.join("partials")).map_err(err)?;
        let conn = Connection::open(dir.join("state.sqlite")).map_err(err)?;
        conn.execute_batch(
            "PRAGMA journal_mode = WAL;
             PRAGMA synchronous = FULL;
             CREATE TABLE IF NOT EXISTS jobs (id TEXT PRIMARY KEY, seq INTEGER NOT NULL, header BLOB NOT NULL,
                 state TEXT NOT NULL, error TEXT NOT NULL DEFAULT '');
             CREATE TABLE IF NOT EXISTS units (job TEXT NOT NULL, unit INTEGER NOT NULL, PRIMARY KEY (job, unit));
             CREATE TABLE IF NOT EXISTS rounds (job TEXT NOT NULL, round INTEGER NOT NULL, units BLOB NOT NULL,
                 PRIMARY KEY (job, round));
             CREATE TABLE IF NOT EXISTS splits (job TEXT NOT NULL, unit INTEGER NOT NULL, at INTEGER NOT NULL,
                 rest INTEGER NOT NULL, PRIMARY KEY (job, rest));
             CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);",
        )
        .map_err(err)?;
        Ok(Db { conn: Arc::new(Mutex::new(conn)), partials: dir.join("partials") })
    }

    /// This data dir's name: 12 random hex digits drawn when it was created.
    pub fn site(&self) -> Result<String, String> {
        let c = self.conn();
        let mut b = [0u8; 6];
        getrandom::fill(&mut b).map_err(err)?;
        let fresh = i64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], 0, 0]);
        c.execute("INSERT OR IGNORE INTO meta (key, value) VALUES ('site', ?1)", params![fresh]).map_err(err)?;
        c.query_row("SELECT value FROM meta WHERE key = 'site'", [], |r| r.get::<_, i64>(0))
            .map(|v| format!("{v:012x}"))
            .map_err(err)
    }

    /// A new boot number, different from every earlier run on this data dir.
    pub fn next_boot(&self) -> Result<u64, String> {
        let c = self.conn();
        c.execute(
            "INSERT INTO meta (key, value) VALUES ('boot', 1) ON CONFLICT(key) DO UPDATE SET value = value + 1",
            [],
        )
        .map_err(err)?;
        c.query_row("SELECT value FROM meta WHERE key = 'boot'", [], |r| r.get::<_, i64>(0))
            .map(|v| v as u64)
            .map_err(err)
    }

    /// Record an accepted job (its header in the wire encoding) before any of its
    /// units can be leased.
    pub fn insert_job(&self, id: &str, seq: u64, spec: &JobSpec, files: &[BundleFile]) -> Result<(), String> {
        let header = crate::convert::to_submit_header(spec, files);
        let c = self.conn();
        c.execute(
            "INSERT INTO jobs (id, seq, header, state) VALUES (?1, ?2, ?3, 'queued')",
            params![id, seq as i64, header.encode_to_vec()],
        )
        .map_err(err)?;
        Ok(())
    }

    /// Record a changed job header (a new priority).
    pub fn update_job(&self, id: &str, spec: &JobSpec, files: &[BundleFile]) -> Result<(), String> {
        let header = crate::convert::to_submit_header(spec, files);
        let c = self.conn();
        c.execute("UPDATE jobs SET header = ?2 WHERE id = ?1", params![id, header.encode_to_vec()]).map_err(err)?;
        Ok(())
    }

    pub fn set_state(&self, id: &str, state: &str, error: &str) -> Result<(), String> {
        let c = self.conn();
        c.execute("UPDATE jobs SET state = ?2, error = ?3 WHERE id = ?1", params![id, state, error]).map_err(err)?;
        Ok(())
    }

    /// Record an adaptive job's new round before any of its units can be leased.
    pub fn insert_round(&self, job: &str, round: u32, units: &[UnitSpec]) -> Result<(), String> {
        let c = self.conn();
        c.execute(
            "INSERT OR REPLACE INTO rounds (job, round, units) VALUES (?1, ?2, ?3)",
            params![job, round, encode_units(units)],
        )
        .map_err(err)?;
        Ok(())
    }

    /// Record that `unit` now ends at sample `at` and unit `rest` holds the remainder,
    /// before the cut partial is committed (a crash in between re-renders the shortened
    /// unit, never loses the remainder).
    pub fn insert_split(&self, job: &str, unit: u32, at: u64, rest: u32) -> Result<(), String> {
        let c = self.conn();
        c.execute(
            "INSERT OR REPLACE INTO splits (job, unit, at, rest) VALUES (?1, ?2, ?3, ?4)",
            params![job, unit, at as i64, rest],
        )
        .map_err(err)?;
        Ok(())
    }

    fn partial_path(&self, job: &str, unit: u32) -> PathBuf {
        self.partials.join(job).join(format!("{unit}.bin"))
    }

    /// Make a unit's partial durable, then record the unit as committed.
    pub fn commit_unit(&self, job: &str, unit: u32, block: &Block) -> Result<(), String> {
        self.commit_payload(job, unit, block.rect, &kestrel_core::film::wire::encode(block))
    }

    /// As `commit_unit`, from the partial's payload as it arrived (already validated).
    pub fn commit_payload(&self, job: &str, unit: u32, rect: Rect, payload: &[u8]) -> Result<(), String> {
        let path = self.partial_path(job, unit);
        std::fs::create_dir_all(path.parent().unwrap()).map_err(err)?;
        let mut bytes = Vec::with_capacity(16 + payload.len());
        for v in [rect.x0, rect.y0, rect.w, rect.h] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        bytes.extend_from_slice(payload);
        kestrel_core::imageio::write_durably(&path, &bytes).map_err(err)?;
        let c = self.conn();
        c.execute("INSERT OR IGNORE INTO units (job, unit) VALUES (?1, ?2)", params![job, unit]).map_err(err)?;
        Ok(())
    }

    fn guide_stats_path(&self, job: &str, unit: u32) -> PathBuf {
        self.partials.join(job).join(format!("{unit}.guide"))
    }

    /// Make a guided unit's statistics durable (before its partial: a unit whose
    /// partial is committed always has them).
    pub fn write_guide_stats(&self, job: &str, unit: u32, bytes: &[u8]) -> Result<(), String> {
        let path = self.guide_stats_path(job, unit);
        std::fs::create_dir_all(path.parent().unwrap()).map_err(err)?;
        kestrel_core::imageio::write_durably(&path, bytes).map_err(err)
    }

    pub fn read_guide_stats(&self, job: &str, unit: u32) -> Result<Vec<u8>, String> {
        let path = self.guide_stats_path(job, unit);
        std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))
    }

    pub fn read_partial(&self, job: &str, unit: u32) -> Result<Block, String> {
        let path = self.partial_path(job, unit);
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        if bytes.len() < 16 {
            return Err(format!("{}: truncated", path.display()));
        }
        let v = |i: usize| u32::from_le_bytes(bytes[i * 4..i * 4 + 4].try_into().unwrap());
        let rect = kestrel_core::film::Rect { x0: v(0), y0: v(1), w: v(2), h: v(3) };
        kestrel_core::film::wire::decode(rect, &bytes[16..]).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Whether a unit's stored partial exists with the size its block implies (checked
    /// at restart, without reading it).
    pub fn partial_is_whole(&self, job: &str, unit: u32, rect: Rect, alpha: bool) -> bool {
        std::fs::metadata(self.partial_path(job, unit))
            .is_ok_and(|m| Some(m.len()) == kestrel_core::film::wire::payload_bytes(rect.area(), alpha).map(|b| b + 16))
    }

    /// Forget a job: its rows and its partials.
    pub fn delete_job(&self, job: &str) -> Result<(), String> {
        let c = self.conn();
        for table in ["units", "rounds", "splits"] {
            c.execute(&format!("DELETE FROM {table} WHERE job = ?1"), [job]).map_err(err)?;
        }
        c.execute("DELETE FROM jobs WHERE id = ?1", [job]).map_err(err)?;
        drop(c);
        self.drop_partials(job);
        Ok(())
    }

    /// Partials are only needed until the job's image is written.
    pub fn drop_partials(&self, job: &str) {
        let _ = std::fs::remove_dir_all(self.partials.join(job));
    }

    /// Every stored job. A job whose header cannot be read is left out (logged): every
    /// other job still comes back.
    pub fn load(&self) -> Result<Vec<StoredJob>, String> {
        let c = self.conn();
        let mut q = c.prepare("SELECT id, seq, header, state, error FROM jobs ORDER BY seq").map_err(err)?;
        let rows = q
            .query_map([], |r| {
                Ok((
                    r.get::<_, String>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, Vec<u8>>(2)?,
                    r.get::<_, String>(3)?,
                    r.get::<_, String>(4)?,
                ))
            })
            .map_err(err)?
            .collect::<Result<Vec<_>, _>>()
            .map_err(err)?;
        let mut out = Vec::new();
        for (id, seq, header, state, error) in rows {
            let Ok(mut header) = v1::SubmitHeader::decode(header.as_slice()) else {
                tracing::error!(job = %id, "stored job header is unreadable; the job is left out");
                continue;
            };
            if let Some(spec) = header.job.as_mut().filter(|s| s.resolved_sampler.is_empty()) {
                // Stored before protocol 3 named the resolved sampler: the one asked for,
                // else the default. A worker that loads another refuses the job clearly.
                spec.resolved_sampler =
                    if spec.sampler.is_empty() { "independent".into() } else { spec.sampler.clone() };
            }
            let (spec, files) = match crate::convert::submit_header(&header) {
                Ok(h) => h,
                Err(e) => {
                    tracing::error!(job = %id, error = %e, "stored job header is invalid; the job is left out");
                    continue;
                }
            };
            let mut q = c.prepare("SELECT unit FROM units WHERE job = ?1 ORDER BY unit").map_err(err)?;
            let committed =
                q.query_map([&id], |r| r.get::<_, u32>(0)).map_err(err)?.collect::<Result<Vec<_>, _>>().map_err(err)?;
            let mut q = c.prepare("SELECT units FROM rounds WHERE job = ?1 ORDER BY round").map_err(err)?;
            let rounds = q
                .query_map([&id], |r| r.get::<_, Vec<u8>>(0))
                .map_err(err)?
                .map(|b| b.map_err(err).and_then(|b| decode_units(&b)))
                .collect::<Result<Vec<_>, _>>();
            let mut q = c.prepare("SELECT unit, at, rest FROM splits WHERE job = ?1 ORDER BY rest").map_err(err)?;
            let splits = q
                .query_map([&id], |r| Ok((r.get::<_, u32>(0)?, r.get::<_, i64>(1)? as u64, r.get::<_, u32>(2)?)))
                .map_err(err)?
                .collect::<Result<Vec<_>, _>>()
                .map_err(err)?;
            out.push(StoredJob { id, seq: seq as u64, spec, files, state, error, committed, rounds, splits });
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let db = Db::open(dir.path()).unwrap();
        let units = vec![
            UnitSpec { index: 7, tile: Rect { x0: 32, y0: 0, w: 32, h: 17 }, samples: 8..24 },
            UnitSpec { index: 8, tile: Rect { x0: 0, y0: 32, w: 5, h: 32 }, samples: (1 << 40)..(1 << 41) },
        ];
        let spec = kestrel_proto::v1::JobSpec { resolved_sampler: "sobol".into(), ..Default::default() };
        let spec = JobSpec::try_from(&spec).unwrap();
        db.insert_job("job-1", 1, &spec, &[]).unwrap();
        db.insert_round("job-1", 2, &units).unwrap();
        db.insert_round("job-1", 3, &units[1..]).unwrap();
        let jobs = db.load().unwrap();
        assert_eq!(jobs[0].rounds, Ok(vec![units.clone(), units[1..].to_vec()]));
        assert_eq!(jobs[0].spec, spec);
        assert!(decode_units(&[0; 35]).is_err());
    }
}
