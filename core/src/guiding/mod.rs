//! Path guiding in the style of Müller et al., "Practical Path Guiding for Efficient
//! Light-Transport Simulation" (2017): a binary tree over the scene's bounding cube
//! whose leaves each hold a directional quadtree ([`DTree`]) of the radiance arriving
//! there, learned while rendering.
//!
//! Learning is in rounds, so that it stays exact and independent of how a render is
//! split. A round renders with a fixed [`Guide`]: its paths sample from it and record
//! what they found into its leaves as exact integer sums ([`Recorder`], 128-bit fixed
//! point, added atomically: the order of the adds cannot change the sums). After the
//! round, [`Guide::next`] builds the next round's guide from those sums alone, by
//! arithmetic in a fixed order. Sums from several processes add up to the same
//! [`GuideStats`] as one process's, so the guide of every round, and the image, are the
//! same bits in one process and on the farm.
//!
//! The spatial tree has six roots, one per orientation of the surface (the axis and
//! sign its normal is closest to, on the side the path arrived from): a floor and the
//! wall beside it, or the two sides of a thin partition, see the light from different
//! hemispheres, and a distribution learned from both would send half its samples
//! where the surface cannot scatter.
//!
//! A round's guide serves both purposes: its energies (from the previous round) are
//! the distribution sampled, and its leaves are where this round's records go. A
//! quadrant split for the next round shares its energy evenly among its children and a
//! spatial leaf split in two gives both halves its quadtree, so the distribution a
//! round samples is exactly what the previous round learned.

pub mod dtree;
pub mod wire;

pub use dtree::{DTree, Lookup};

use crate::math::{Vec2, Vec3};
use std::sync::atomic::{AtomicU64, Ordering};

/// Fixed-point scale of recorded values (2^32: radiance of 1e-9 still counts).
const FIXED_ONE: f64 = (1u64 << 32) as f64;
/// Largest value recorded (a firefly is clamped: it only steers learning).
const MAX_RECORD: f64 = (1u64 << 31) as f64;
/// ...in fixed point: no record adds more to a slot.
const MAX_FIXED_RECORD: u64 = 1 << 63;
/// Most records one camera sample makes (its path's vertices that record).
pub const MAX_RECORDED_PER_SAMPLE: usize = 16;
/// A spatial leaf is split when its records exceed this times the square root of the
/// round's records (Müller's `c sqrt(2^k)`, with his c = 12000 for a 1280 x 720 image
/// at ~3 records a sample, put in terms of the records themselves).
const SPLIT_FACTOR: f64 = 7.0;
/// ...and at least this many.
const MIN_SPLIT_RECORDS: u64 = 256;
/// Cap on the guide's record slots (16 bytes each in the recorder) and so on its size.
pub const MAX_SLOTS: usize = 1 << 21;
/// Roots of the spatial tree: one per orientation class (see the module's doc).
pub const ORIENTATIONS: usize = 6;
/// Depth cap of the spatial tree (a leaf is then 1/2^(MAX_SPATIAL_DEPTH/3) of the cube).
const MAX_SPATIAL_DEPTH: u32 = 48;

#[derive(Debug, Clone, Copy)]
struct SNode {
    /// The axis this node splits at its middle (for a leaf: the axis its children would).
    axis: u8,
    /// First of its two children (consecutive), or 0 for a leaf.
    child: u32,
    /// For a leaf: its index among the leaves.
    leaf: u32,
}

/// A round's guide: spatial tree, one directional tree per spatial leaf, and where each
/// leaf's record slots start.
#[derive(Debug, Clone)]
pub struct Guide {
    origin: Vec3,
    size: f32,
    nodes: Vec<SNode>,
    dtrees: Vec<DTree>,
    offsets: Vec<u32>,
    slots: usize,
    /// Rounds learned so far (0: nothing yet, so every tree is uniform).
    pub round: u32,
}

/// What a round recorded: per spatial leaf, its number of records; per slot, the sum
/// of its values in 2^-32 units. Adding two processes' stats is exact.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GuideStats {
    pub counts: Vec<u64>,
    pub sums: Vec<u128>,
}

impl GuideStats {
    /// Nothing recorded, for `guide`.
    pub fn empty(guide: &Guide) -> Self {
        GuideStats { counts: vec![0; guide.leaves()], sums: vec![0; guide.slots()] }
    }

    /// Records counted, over every leaf.
    pub fn records(&self) -> u64 {
        self.counts.iter().fold(0u64, |a, &c| a.saturating_add(c))
    }

    /// Whether these are statistics of `guide`'s shape (leaves and slots).
    pub fn fits(&self, guide: &Guide) -> bool {
        self.counts.len() == guide.leaves() && self.sums.len() == guide.slots()
    }

    pub fn merge(&mut self, o: &GuideStats) {
        assert!(self.counts.len() == o.counts.len() && self.sums.len() == o.sums.len(), "stats of another guide");
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a = a.saturating_add(*b);
        }
        for (a, b) in self.sums.iter_mut().zip(&o.sums) {
            *a = a.saturating_add(*b);
        }
    }
}

/// Exact, order-independent sums of records, written from many threads at once.
pub struct Recorder {
    /// Low and high words of each slot's 128-bit sum.
    sums: Vec<[AtomicU64; 2]>,
    counts: Vec<AtomicU64>,
}

impl Recorder {
    pub fn new(guide: &Guide) -> Self {
        Recorder {
            sums: (0..guide.slots).map(|_| [AtomicU64::new(0), AtomicU64::new(0)]).collect(),
            counts: (0..guide.dtrees.len()).map(|_| AtomicU64::new(0)).collect(),
        }
    }

    /// Record `value` (incident radiance over the density it was sampled with) arriving
    /// at spatial leaf `leaf` through its tree's slot `slot` ([`Lookup::slot`]).
    pub fn record(&self, guide: &Guide, leaf: u32, slot: u32, value: f32) {
        self.counts[leaf as usize].fetch_add(1, Ordering::Relaxed);
        let v = value as f64;
        if !(v > 0.0) {
            return; // zero, negative (cannot be) or NaN: counted, adds nothing
        }
        let fixed = (v.min(MAX_RECORD) * FIXED_ONE) as u64;
        let slot = guide.offsets[leaf as usize] + slot;
        let [lo, hi] = &self.sums[slot as usize];
        // A 128-bit add from two atomic words: each wrap of the low word is seen by
        // exactly the add that caused it, so the carries are exact in any order.
        let old = lo.fetch_add(fixed, Ordering::Relaxed);
        if old.checked_add(fixed).is_none() {
            hi.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// The sums, once every thread writing them is done.
    pub fn stats(&self) -> GuideStats {
        GuideStats {
            counts: self.counts.iter().map(|c| c.load(Ordering::Relaxed)).collect(),
            sums: self
                .sums
                .iter()
                .map(|[lo, hi]| (hi.load(Ordering::Relaxed) as u128) << 64 | lo.load(Ordering::Relaxed) as u128)
                .collect(),
        }
    }
}

impl Guide {
    /// The first round's guide over the scene's bounds: a leaf per orientation, nothing
    /// learned.
    pub fn initial(bounds_min: Vec3, bounds_max: Vec3) -> Self {
        let ok = bounds_min.is_finite() && bounds_max.is_finite() && bounds_max.cmpge(bounds_min).all();
        let (lo, hi) = if ok { (bounds_min, bounds_max) } else { (Vec3::ZERO, Vec3::ONE) };
        // A cube a little larger than the bounds, so every surface point is inside.
        let size = (hi - lo).max_element().max(1e-6) * 1.01;
        let origin = (lo + hi) * 0.5 - Vec3::splat(size * 0.5);
        let dtrees = vec![DTree::empty(); ORIENTATIONS];
        let nodes = (0..ORIENTATIONS as u32).map(|leaf| SNode { axis: 0, child: 0, leaf }).collect();
        let mut g = Guide { origin, size, nodes, dtrees, offsets: vec![], slots: 0, round: 0 };
        g.lay_out_slots();
        g
    }

    fn lay_out_slots(&mut self) {
        self.offsets.clear();
        let mut at = 0u32;
        for t in &self.dtrees {
            self.offsets.push(at);
            at += t.slots();
        }
        self.slots = at as usize;
    }

    pub fn leaves(&self) -> usize {
        self.dtrees.len()
    }

    pub fn slots(&self) -> usize {
        self.slots
    }

    /// The spatial leaf holding `p` on a surface whose normal, turned to the side the
    /// path arrived from, is `n` (points outside the cube go to the nearest leaf).
    pub fn leaf_of(&self, p: Vec3, n: Vec3) -> u32 {
        let a = n.abs();
        let axis = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let root = 2 * axis + (n[axis] < 0.0) as usize;
        let mut q = ((p - self.origin) / self.size).clamp(Vec3::ZERO, Vec3::splat(1.0 - f32::EPSILON));
        let mut n = root;
        loop {
            let node = self.nodes[n];
            if node.child == 0 {
                return node.leaf;
            }
            let a = node.axis as usize;
            let upper = q[a] >= 0.5;
            q[a] = q[a] * 2.0 - upper as u8 as f32;
            n = node.child as usize + upper as usize;
        }
    }

    /// The record slots of spatial leaf `leaf`.
    pub fn slot_range(&self, leaf: u32) -> std::ops::Range<usize> {
        let start = self.offsets[leaf as usize] as usize;
        start..start + self.dtrees[leaf as usize].slots() as usize
    }

    pub fn dtree(&self, leaf: u32) -> &DTree {
        &self.dtrees[leaf as usize]
    }

    /// Sample a direction at spatial leaf `leaf` (uniformly if it has learned nothing).
    pub fn sample(&self, leaf: u32, u: Vec2) -> (Vec3, Lookup) {
        self.dtrees[leaf as usize].sample(u)
    }

    /// The next round's guide from this round's `stats` (see the module's doc).
    pub fn next(&self, stats: &GuideStats) -> Guide {
        assert!(stats.counts.len() == self.dtrees.len() && stats.sums.len() == self.slots, "stats of another guide");
        let rebuilt: Vec<DTree> = self
            .dtrees
            .iter()
            .zip(&self.offsets)
            .zip(&stats.counts)
            .map(|((t, &off), &records)| {
                let energy: Vec<f64> = stats.sums[off as usize..off as usize + t.slots() as usize]
                    .iter()
                    .map(|&s| s as f64 / FIXED_ONE)
                    .collect();
                t.rebuild(&energy, records)
            })
            .collect();
        let total = stats.records();
        let threshold = ((total as f64).sqrt() * SPLIT_FACTOR).max(MIN_SPLIT_RECORDS as f64);
        let mut slots: usize = rebuilt.iter().map(|t| t.slots() as usize).sum();
        let mut out = Guide {
            origin: self.origin,
            size: self.size,
            nodes: vec![],
            dtrees: vec![],
            offsets: vec![],
            slots: 0,
            round: self.round + 1,
        };
        // Breadth first over the old tree, so that the slot cap, if it binds, stops the
        // splits evenly across the scene rather than in whichever part came first.
        out.nodes.extend((0..ORIENTATIONS).map(|_| SNode { axis: 0, child: 0, leaf: 0 }));
        // (old node or None for a new split, new node, depth, records it stands for, its leaf's tree)
        let mut queue: std::collections::VecDeque<_> =
            (0..ORIENTATIONS).map(|r| (Some(r), r, 0u32, 0f64, 0usize)).collect();
        while let Some((old, new, depth, records, tree)) = queue.pop_front() {
            let (axis, old_children, records, tree) = match old {
                Some(o) => {
                    let n = self.nodes[o];
                    if n.child != 0 {
                        (n.axis, Some(n.child as usize), 0.0, 0)
                    } else {
                        (n.axis, None, stats.counts[n.leaf as usize] as f64, n.leaf as usize)
                    }
                }
                None => (out.nodes[new].axis, None, records, tree),
            };
            let split = match old_children {
                Some(_) => true,
                None => {
                    let extra = rebuilt[tree].slots() as usize;
                    let ok = records > threshold && depth < MAX_SPATIAL_DEPTH && slots + extra <= MAX_SLOTS;
                    if ok {
                        slots += extra; // one leaf becomes two
                    }
                    ok
                }
            };
            if split {
                let first = out.nodes.len();
                let next_axis = (axis + 1) % 3;
                out.nodes.push(SNode { axis: next_axis, child: 0, leaf: 0 });
                out.nodes.push(SNode { axis: next_axis, child: 0, leaf: 0 });
                out.nodes[new].axis = axis;
                out.nodes[new].child = first as u32;
                for k in 0..2 {
                    let old_child = old_children.map(|c| c + k);
                    queue.push_back((old_child, first + k, depth + 1, records * 0.5, tree));
                }
            } else {
                out.nodes[new].leaf = out.dtrees.len() as u32;
                out.dtrees.push(rebuilt[tree].clone());
            }
        }
        out.lay_out_slots();
        out
    }
}

#[cfg(test)]
mod tests;
