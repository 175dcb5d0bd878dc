//! The directional half of the guide: a quadtree over the square of cylindrical
//! coordinates `(x, y) = ((cos theta + 1) / 2, phi / 2pi)`, which maps area to solid
//! angle uniformly (the unit square is the sphere's 4pi). A node's four quadrants carry
//! their share of the incident radiance learned in the last round; sampling descends by
//! those shares and then picks a point uniformly in the leaf, so the density at a point
//! is the leaf's share times `4^depth`, over 4pi.

use crate::math::{Vec2, Vec3, INV_FOUR_PI, PI};

/// Deepest level a quadrant is split to (a leaf then covers 4pi / 4^20 sr).
pub const MAX_DEPTH: u32 = 20;
/// A quadrant holding more than this share of its tree's energy is split next round.
pub const SPLIT_SHARE: f64 = 0.01;
/// Share of the sphere's uniform density mixed into a learned tree. A record's value is
/// radiance over the density its direction was drawn with; without a floor, a
/// direction the tree missed is drawn by the BSDF alone, at grazing angles with a
/// density near zero, and its one record then swamps what was learned.
pub const UNIFORM_SHARE: f32 = 0.1;

/// Where a direction falls in a tree.
#[derive(Debug, Clone, Copy, Default)]
pub struct Lookup {
    /// The density [`DTree::sample`] draws it with (per steradian).
    pub pdf: f32,
    /// The learned part of that density, before the uniform share is mixed in (0 while
    /// nothing is learned).
    pub tree: f32,
    /// The record slot of its leaf.
    pub slot: u32,
}

#[derive(Debug, Clone, Copy, Default)]
struct Node {
    /// Energy of each quadrant (`q = qx + 2 qy`).
    energy: [f64; 4],
    /// The quadrant's node, or 0 for a leaf (node 0 is the root, never a child).
    child: [u32; 4],
    /// For a leaf quadrant, its record slot within the tree.
    slot: [u32; 4],
    /// `4 energy[q] / sum(energy)`: the factor a level contributes to the density.
    factor: [f32; 4],
}

/// One spatial leaf's directional distribution and the layout of its record slots.
#[derive(Debug, Clone)]
pub struct DTree {
    nodes: Vec<Node>,
    /// Number of leaf quadrants, which are the tree's record slots `0..leaves`.
    leaves: u32,
    total: f64,
    /// The mean of the records that built it: an estimate of the radiance arriving
    /// over the whole sphere, integrated (W/m^2-like units of radiance x sr).
    mean: f64,
}

/// Where a direction falls in the square, and back.
pub fn to_square(d: Vec3) -> Vec2 {
    let x = ((d.z.clamp(-1.0, 1.0) + 1.0) * 0.5).min(1.0 - f32::EPSILON);
    let mut phi = d.y.atan2(d.x);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let y = (phi * (0.5 / PI)).clamp(0.0, 1.0 - f32::EPSILON);
    Vec2::new(x, y)
}

pub fn from_square(p: Vec2) -> Vec3 {
    let cos_t = 2.0 * p.x - 1.0;
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * p.y).sin_cos();
    Vec3::new(sin_t * c, sin_t * s, cos_t)
}

#[inline]
fn quadrant(p: &mut (f64, f64)) -> usize {
    let qx = (p.0 >= 0.5) as usize;
    let qy = (p.1 >= 0.5) as usize;
    p.0 = p.0 * 2.0 - qx as f64;
    p.1 = p.1 * 2.0 - qy as f64;
    qx + 2 * qy
}

impl DTree {
    /// A single node of four empty quadrants: nothing learned, so it samples the sphere
    /// uniformly (as Müller's empty tree does: a record's density then never falls
    /// below the uniform share, as it would with the BSDF's alone at grazing angles,
    /// where a record over a tiny density would swamp what was learned).
    pub fn empty() -> Self {
        DTree { nodes: vec![Node { slot: [0, 1, 2, 3], ..Node::default() }], leaves: 4, total: 0.0, mean: 0.0 }
    }

    pub fn slots(&self) -> u32 {
        self.leaves
    }

    /// Whether it has learned anything (if not, it is uniform).
    pub fn learned(&self) -> bool {
        self.total > 0.0
    }

    /// Where direction `d` falls: its density, the learned part of it, its slot.
    pub fn locate(&self, d: Vec3) -> Lookup {
        let s = to_square(d);
        let mut p = (s.x as f64, s.y as f64);
        let mut n = 0usize;
        let mut density = INV_FOUR_PI;
        loop {
            let q = quadrant(&mut p);
            let node = &self.nodes[n];
            density *= node.factor[q];
            if node.child[q] == 0 {
                return self.lookup(density, node.slot[q]);
            }
            n = node.child[q] as usize;
        }
    }

    fn lookup(&self, tree: f32, slot: u32) -> Lookup {
        if !self.learned() {
            return Lookup { pdf: INV_FOUR_PI, tree: 0.0, slot };
        }
        Lookup { pdf: (1.0 - UNIFORM_SHARE) * tree + UNIFORM_SHARE * INV_FOUR_PI, tree, slot }
    }

    /// Density (per steradian) of [`DTree::sample`] at direction `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        self.locate(d).pdf
    }

    /// A direction drawn from the learned energies mixed with [`UNIFORM_SHARE`] of the
    /// uniform density (uniform alone while nothing is learned), and where it falls.
    pub fn sample(&self, u: Vec2) -> (Vec3, Lookup) {
        if !self.learned() {
            let d = from_square(u);
            return (d, self.locate(d));
        }
        // The x number picks uniform or learned and is rescaled for the choice made.
        if u.x < UNIFORM_SHARE {
            let d = from_square(Vec2::new((u.x / UNIFORM_SHARE).min(1.0 - f32::EPSILON), u.y));
            (d, self.locate(d))
        } else {
            let x = ((u.x - UNIFORM_SHARE) / (1.0 - UNIFORM_SHARE)).min(1.0 - f32::EPSILON);
            let (d, tree, slot) = self.tree_sample(Vec2::new(x, u.y));
            (d, self.lookup(tree, slot))
        }
    }

    /// The learned radiance arriving from a direction (0 where nothing was learned):
    /// the learned density there times the integral it was normalised by.
    pub fn incident(&self, at: &Lookup) -> f32 {
        (at.tree as f64 * self.mean) as f32
    }

    /// The learned radiance averaged over the sphere.
    pub fn mean_incident(&self) -> f32 {
        (self.mean * INV_FOUR_PI as f64) as f32
    }

    /// A direction drawn by the learned energies alone, with its density under them and
    /// its leaf's slot.
    pub fn tree_sample(&self, u: Vec2) -> (Vec3, f32, u32) {
        let mut u = (u.x as f64, u.y as f64);
        let (mut origin, mut size) = ((0.0f64, 0.0f64), 1.0f64);
        let mut n = 0usize;
        let mut density = INV_FOUR_PI;
        loop {
            let e = &self.nodes[n].energy;
            let sum: f64 = e.iter().sum();
            // The x half by its marginal, then the y half given x; each number rescaled
            // to [0, 1) for the next level.
            let left = e[0] + e[2];
            let qx = if u.0 * sum < left {
                u.0 = u.0 * sum / left;
                0
            } else {
                u.0 = ((u.0 * sum - left) / (sum - left)).min(1.0 - f64::EPSILON);
                1
            };
            let (lo, hi) = (e[qx], e[qx + 2]);
            let qy = if u.1 * (lo + hi) < lo {
                u.1 = u.1 * (lo + hi) / lo;
                0
            } else {
                u.1 = ((u.1 * (lo + hi) - lo) / hi).min(1.0 - f64::EPSILON);
                1
            };
            let q = qx + 2 * qy;
            density *= self.nodes[n].factor[q];
            size *= 0.5;
            origin.0 += qx as f64 * size;
            origin.1 += qy as f64 * size;
            let node = &self.nodes[n];
            if node.child[q] == 0 {
                let p = Vec2::new((origin.0 + u.0 * size) as f32, (origin.1 + u.1 * size) as f32);
                let p = p.clamp(Vec2::ZERO, Vec2::splat(1.0 - f32::EPSILON));
                return (from_square(p), density, node.slot[q]);
            }
            n = node.child[q] as usize;
        }
    }

    /// Next round's tree from this one's record sums (`energy[slot]`): the same
    /// distribution, with every quadrant that holds more than [`SPLIT_SHARE`] of the
    /// energy split (a leaf's energy shared evenly among its children) and the subtrees
    /// that hold less merged back into leaves. Pure arithmetic on the sums in a fixed order,
    /// so every process that has the same sums builds the same tree.
    #[allow(clippy::needless_range_loop)] // q indexes the quadrants of several arrays
    pub fn rebuild(&self, energy: &[f64], records: u64) -> DTree {
        debug_assert_eq!(energy.len(), self.leaves as usize);
        // Each quadrant's energy: leaves from the sums, nodes as the sum of theirs.
        let mut sums = vec![[0.0f64; 4]; self.nodes.len()];
        for n in (0..self.nodes.len()).rev() {
            for q in 0..4 {
                let node = &self.nodes[n];
                sums[n][q] = if node.child[q] == 0 {
                    energy[node.slot[q] as usize]
                } else {
                    sums[node.child[q] as usize].iter().sum()
                };
            }
        }
        let total: f64 = sums[0].iter().sum();
        if !(total > 0.0) || !total.is_finite() {
            return DTree::empty();
        }
        let mean = total / records.max(1) as f64;
        let mut out = DTree { nodes: vec![Node::default()], leaves: 0, total, mean };
        // (the old node at this place, or None inside an old leaf; the new node; depth)
        let mut stack = vec![(Some(0usize), 0usize, 1u32)];
        while let Some((old, new, depth)) = stack.pop() {
            for q in 0..4 {
                let (old_child, e) = match old {
                    Some(o) => {
                        let c = self.nodes[o].child[q];
                        ((c != 0).then_some(c as usize), sums[o][q])
                    }
                    None => (None, out.nodes[new].energy[q]),
                };
                out.nodes[new].energy[q] = e;
                // A quadrant stays or becomes split while it holds enough energy; an
                // old leaf's children share its energy evenly (so the distribution
                // sampled is unchanged) and split further while each still holds
                // enough, so that next round records at the resolution it needs.
                if depth < MAX_DEPTH && e > SPLIT_SHARE * total {
                    let id = out.nodes.len();
                    let mut child = Node::default();
                    if old_child.is_none() {
                        child.energy = [e * 0.25; 4];
                    }
                    out.nodes.push(child);
                    out.nodes[new].child[q] = id as u32;
                    stack.push((old_child, id, depth + 1));
                } else {
                    out.nodes[new].slot[q] = out.leaves;
                    out.leaves += 1;
                }
            }
            let e = out.nodes[new].energy;
            let sum: f64 = e.iter().sum();
            out.nodes[new].factor = e.map(|x| (4.0 * x / sum) as f32);
        }
        out
    }
}
