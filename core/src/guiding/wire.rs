//! The wire form of a round's [`GuideStats`], for the farm: a unit's statistics travel
//! beside its partial, and a round's merged statistics travel to the workers that
//! render the next round (each rebuilds that round's guide with [`Guide::next`], bit
//! for bit the coordinator's). Sparse, since a unit touches few of the guide's slots.
//!
//! Layout, little-endian: `KGS1`, the guide's leaves (u32) and slots (u32); the number
//! of non-zero leaf counts (u32), each as (leaf u32, count u64); the number of non-zero
//! slot sums (u32), each as (slot u32, sum u128). Indices strictly increase, so one set
//! of statistics has exactly one encoding (the coordinator names merged ones by hash).

use super::{Guide, GuideStats, MAX_RECORDED_PER_SAMPLE};

const MAGIC: &[u8; 4] = b"KGS1";

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("guide statistics: {0}")]
pub struct StatsError(pub String);

/// The encoding of `stats` (see the module's doc).
pub fn encode(stats: &GuideStats) -> Vec<u8> {
    let counts: Vec<(usize, u64)> = stats.counts.iter().copied().enumerate().filter(|&(_, c)| c != 0).collect();
    let sums: Vec<(usize, u128)> = stats.sums.iter().copied().enumerate().filter(|&(_, s)| s != 0).collect();
    let mut out = Vec::with_capacity(20 + counts.len() * 12 + sums.len() * 20);
    out.extend_from_slice(MAGIC);
    for n in [stats.counts.len(), stats.sums.len(), counts.len()] {
        out.extend_from_slice(&(n as u32).to_le_bytes());
    }
    for (i, c) in counts {
        out.extend_from_slice(&(i as u32).to_le_bytes());
        out.extend_from_slice(&c.to_le_bytes());
    }
    out.extend_from_slice(&(sums.len() as u32).to_le_bytes());
    for (i, s) in sums {
        out.extend_from_slice(&(i as u32).to_le_bytes());
        out.extend_from_slice(&s.to_le_bytes());
    }
    out
}

/// The most bytes an encoding of statistics for `guide` can take.
pub fn max_bytes(guide: &Guide) -> u64 {
    20 + guide.leaves() as u64 * 12 + guide.slots() as u64 * 20
}

/// Statistics for `guide` from their encoding, checked: its sizes, every index in
/// range and increasing, nothing after the end.
pub fn decode(bytes: &[u8], guide: &Guide) -> Result<GuideStats, StatsError> {
    let bad = |why: String| Err(StatsError(why));
    let mut r = Reader { bytes, at: 0 };
    if r.take(4)? != MAGIC {
        return bad("not guide statistics (bad magic)".into());
    }
    let (leaves, slots) = (r.u32()? as usize, r.u32()? as usize);
    if leaves != guide.leaves() || slots != guide.slots() {
        return bad(format!(
            "for a guide of {leaves} leaves and {slots} slots, this round's has {} and {}",
            guide.leaves(),
            guide.slots()
        ));
    }
    let mut stats = GuideStats::empty(guide);
    read_sparse(&mut r, &mut stats.counts, "leaf count", Reader::u64)?;
    read_sparse(&mut r, &mut stats.sums, "slot sum", Reader::u128)?;
    if r.at != bytes.len() {
        return bad(format!("{} bytes after the end", bytes.len() - r.at));
    }
    Ok(stats)
}

/// Whether `stats` could come from `samples` camera samples: at most
/// [`MAX_RECORDED_PER_SAMPLE`] records each, no slot over what its leaf's records can
/// add. (What a worker sends is checked so before it steers anyone's guide.)
pub fn check_plausible(stats: &GuideStats, guide: &Guide, samples: u64) -> Result<(), StatsError> {
    let records = stats.records();
    let most = samples.saturating_mul(MAX_RECORDED_PER_SAMPLE as u64);
    if records > most {
        return Err(StatsError(format!("{records} records from {samples} samples (at most {most})")));
    }
    for leaf in 0..guide.leaves() {
        let cap = stats.counts[leaf] as u128 * super::MAX_FIXED_RECORD as u128;
        let range = guide.slot_range(leaf as u32);
        let sum = stats.sums[range].iter().fold(0u128, |a, &s| a.saturating_add(s));
        if sum > cap {
            return Err(StatsError(format!("leaf {leaf} sums more than its {} records can", stats.counts[leaf])));
        }
    }
    Ok(())
}

/// A sparse list into `into`: a count, then (index, nonzero value) pairs with the
/// indices increasing and in range.
fn read_sparse<'a, T: Copy + Default + PartialEq>(
    r: &mut Reader<'a>,
    into: &mut [T],
    what: &str,
    value: fn(&mut Reader<'a>) -> Result<T, StatsError>,
) -> Result<(), StatsError> {
    let n = r.u32()? as usize;
    let mut last = None;
    for _ in 0..n {
        let (i, v) = (r.u32()? as usize, value(r)?);
        if i >= into.len() || last.is_some_and(|l| i <= l) || v == T::default() {
            return Err(StatsError(format!("{what} at {i} out of order, out of range or zero")));
        }
        into[i] = v;
        last = Some(i);
    }
    Ok(())
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], StatsError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| StatsError(format!("truncated at byte {}", self.at)))?;
        let out = &self.bytes[self.at..end];
        self.at = end;
        Ok(out)
    }
    fn u32(&mut self) -> Result<u32, StatsError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> Result<u64, StatsError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn u128(&mut self) -> Result<u128, StatsError> {
        Ok(u128::from_le_bytes(self.take(16)?.try_into().unwrap()))
    }
}
