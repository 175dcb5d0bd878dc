//! The scene's BVH: obvhs's compressed wide BVH (CWBVH: eight children a node, their
//! boxes quantized to a byte per plane).
//!
//! Up to [`CHUNK_PRIMS`] primitives it is obvhs's own build. Above, building the tree
//! whole would hold obvhs's binary tree and its conversion table (~200 bytes a primitive)
//! at once, and run on one thread. So the primitives are cut at object medians into
//! chunks of at most `CHUNK_PRIMS`, whose trees are built in parallel (each by obvhs on
//! one thread) and joined under top nodes of up to eight children, encoded as obvhs
//! encodes its own. The result is one CWBVH, traversed like any other, and a pure
//! function of the boxes: the same tree on any number of threads.

use crate::math::{Vec3, Vec3A};
use obvhs::{
    aabb::Aabb,
    cwbvh::{node::CwBvhNode, CwBvh},
    BvhBuildParams,
};
use rayon::prelude::*;
use std::ops::Range;

/// The most primitives obvhs builds into one tree. A chunk's build holds ~250 bytes a
/// primitive while it runs (8 MiB here, per thread; chunks of 2^17 made the peak of a
/// 1M-triangle scene ~47 bytes a triangle higher); more primitives a chunk would let
/// obvhs's surface-area heuristic shape more of the tree.
pub(super) const CHUNK_PRIMS: usize = 1 << 15;

/// The tree over `count` boxes, primitive `i`'s given by `box_of(i)` (the ids the tree
/// holds). The boxes are asked for once, in parallel; the caller keeps no copy of them.
pub(super) fn build(count: usize, box_of: impl Fn(usize) -> Aabb + Sync) -> CwBvh {
    build_in_chunks(count, box_of, CHUNK_PRIMS)
}

fn build_in_chunks(count: usize, box_of: impl Fn(usize) -> Aabb + Sync, chunk_prims: usize) -> CwBvh {
    if count <= chunk_prims {
        return if count == 0 { CwBvh::default() } else { build_whole((0..count).map(box_of).collect()) };
    }
    let mut items: Vec<Item> = (0..count)
        .into_par_iter()
        .with_min_len(1 << 12)
        .map(|id| {
            let b = box_of(id);
            Item { min: b.min.into(), max: b.max.into(), id: id as u32 }
        })
        .collect();
    let top = plan(&mut items, 0, chunk_prims);
    let mut chunks = Vec::new();
    top.chunks(&mut chunks);
    let mut built: Vec<Option<CwBvh>> =
        chunks.par_iter().map(|r| Some(build_whole(items[r.clone()].iter().map(Item::aabb).collect()))).collect();
    let order: Vec<u32> = items.par_iter().map(|it| it.id).collect();
    drop(items);
    let node_count = top.top_nodes() + built.iter().flatten().map(|b| b.nodes.len() - 1).sum::<usize>();
    let mut out = CwBvh {
        nodes: super::huge_pages::vec_with_capacity(node_count),
        primitive_indices: Vec::with_capacity(order.len()),
        total_aabb: top.bounds,
        exact_node_aabbs: None,
        uses_spatial_splits: false,
    };
    out.nodes.push(CwBvhNode::default());
    emit(&top, 0, &mut out, &mut built, &chunks, &order);
    debug_assert_eq!(out.nodes.len(), node_count);
    out
}

/// obvhs's `build_cwbvh`, step for step (the same tree), but the primitives' boxes are
/// dropped once the binary tree is built (the conversion to the wide tree is the peak of
/// the build's memory, and they are not needed there) and the tree keeps no spare room.
fn build_whole(aabbs: Vec<Aabb>) -> CwBvh {
    let config = BvhBuildParams::medium_build();
    let mut bvh2 = obvhs::ploc::PlocBuilder::with_capacity(aabbs.len()).build(
        config.ploc_search_distance,
        &aabbs,
        (0..aabbs.len() as u32).collect::<Vec<_>>(),
        config.sort_precision,
        config.search_depth_threshold,
    );
    drop(aabbs);
    obvhs::bvh2::reinsertion::ReinsertionOptimizer::default().run(&mut bvh2, config.reinsertion_batch_ratio, None);
    let mut bvh = obvhs::cwbvh::bvh2_to_cwbvh::bvh2_to_cwbvh(&bvh2, config.max_prims_per_leaf.clamp(1, 3), true, false);
    // The converter reserves a node per primitive; the tree uses a fraction of them.
    bvh.nodes.shrink_to_fit();
    bvh.primitive_indices.shrink_to_fit();
    bvh
}

/// A node of the tree above the chunks.
struct Part {
    bounds: Aabb,
    kind: PartKind,
}

enum PartKind {
    /// A range of the primitive order (chunks, depth first, are in ascending order).
    Chunk(Range<usize>),
    Top(Vec<Part>),
}

impl Part {
    fn chunks(&self, out: &mut Vec<Range<usize>>) {
        match &self.kind {
            PartKind::Chunk(r) => out.push(r.clone()),
            PartKind::Top(children) => children.iter().for_each(|c| c.chunks(out)),
        }
    }

    fn top_nodes(&self) -> usize {
        match &self.kind {
            PartKind::Chunk(_) => 1,
            PartKind::Top(children) => 1 + children.iter().map(Part::top_nodes).sum::<usize>(),
        }
    }
}

/// A primitive's box and id, as the planning of the top tree reads them: held
/// contiguously (and reordered), so that the median cuts move records rather than chase
/// ids into the boxes, and the chunks' boxes are runs of the array.
#[derive(Clone, Copy)]
struct Item {
    min: Vec3,
    max: Vec3,
    id: u32,
}

impl Item {
    fn aabb(&self) -> Aabb {
        Aabb::new(self.min.into(), self.max.into())
    }

    /// The box's centre, doubled.
    fn centre(&self) -> Vec3 {
        self.min + self.max
    }
}

/// The union of boxes given as (min, max): exact, so the same in any grouping
/// (infinities inside out if there are none).
pub(super) fn union(boxes: impl ParallelIterator<Item = (Vec3, Vec3)>) -> (Vec3, Vec3) {
    let empty = || (Vec3::INFINITY, Vec3::NEG_INFINITY);
    boxes.fold(empty, |(lo, hi), (a, b)| (lo.min(a), hi.max(b))).reduce(empty, |a, b| (a.0.min(b.0), a.1.max(b.1)))
}

/// The union of the items' boxes.
fn bounds_of(items: &[Item]) -> Aabb {
    let (min, max) = union(items.par_iter().with_min_len(1 << 14).map(|it| (it.min, it.max)));
    if items.is_empty() {
        Aabb::empty()
    } else {
        Aabb::new(min.into(), max.into())
    }
}

/// Cuts `items` (at `offset` in the whole order) into chunks: a part of more than
/// `chunk_prims` primitives gets eight children (the large primitives, if any, and runs
/// of equal counts).
fn plan(items: &mut [Item], offset: usize, chunk_prims: usize) -> Part {
    let bounds = bounds_of(items);
    if items.len() <= chunk_prims {
        return Part { bounds, kind: PartKind::Chunk(offset..offset + items.len()) };
    }
    let mut pieces = Vec::with_capacity(8);
    // Primitives large against this part (a room's walls around a detailed mesh) get a
    // child of their own: among small ones, each would stretch its chunk's box over
    // the part, and rays would enter every such chunk.
    let reach = (bounds.max - bounds.min).max_element() / 4.0;
    let large = partition(items, |it| (it.max - it.min).max_element() > reach);
    let rest = if large > 0 && large <= items.len() / 2 {
        pieces.push(0..large);
        large
    } else {
        0
    };
    // Always as many children as a node holds: a node of two children would cost rays
    // a visit for little culling (chunks are then between an eighth of `chunk_prims`
    // and `chunk_prims`).
    let parts = (items.len() - rest).min(8 - pieces.len());
    split_at_medians(&mut items[rest..], rest, parts, &mut pieces);
    let mut slices = Vec::with_capacity(pieces.len());
    let mut remaining = items;
    for r in &pieces {
        let (piece, after) = std::mem::take(&mut remaining).split_at_mut(r.len());
        slices.push((offset + r.start, piece));
        remaining = after;
    }
    let children = slices.into_par_iter().map(|(at, piece)| plan(piece, at, chunk_prims)).collect();
    Part { bounds, kind: PartKind::Top(children) }
}

/// Moves the items for which `pred` holds to the front, keeping the order on both sides
/// (so a pure function of the boxes), and returns how many there are. In place but for
/// a copy of the front side (a few walls beside a big mesh).
fn partition(items: &mut [Item], pred: impl Fn(&Item) -> bool + Sync) -> usize {
    let count = items.par_iter().with_min_len(1 << 14).filter(|it| pred(it)).count();
    if count == 0 || count == items.len() {
        return count;
    }
    // Lift out the front side, slide the rest to the back (from the end, so no item is
    // overwritten before it moves), put the front side in.
    let front: Vec<Item> = items.iter().filter(|it| pred(it)).copied().collect();
    let mut to = items.len();
    for from in (0..items.len()).rev() {
        if !pred(&items[from]) {
            to -= 1;
            items[to] = items[from];
        }
    }
    items[..count].copy_from_slice(&front);
    count
}

/// Reorders `items` into `parts` runs of (nearly) equal length, each cut at the median of
/// the boxes' centres along the axis where those centres spread most; ties go by id, so
/// the cut is a pure function of the boxes.
fn split_at_medians(items: &mut [Item], start: usize, parts: usize, out: &mut Vec<Range<usize>>) {
    if parts <= 1 {
        out.push(start..start + items.len());
        return;
    }
    let left_parts = parts / 2;
    let mid = items.len() * left_parts / parts;
    let (lo, hi) = union(items.par_iter().with_min_len(1 << 14).map(|it| (it.centre(), it.centre())));
    let axis = (hi - lo).max_position();
    items.select_nth_unstable_by(mid, |a, b| a.centre()[axis].total_cmp(&b.centre()[axis]).then(a.id.cmp(&b.id)));
    let (left, right) = items.split_at_mut(mid);
    let mut right_pieces = Vec::new();
    rayon::join(
        || split_at_medians(left, start, left_parts, out),
        || split_at_medians(right, start + mid, parts - left_parts, &mut right_pieces),
    );
    out.append(&mut right_pieces);
}

/// Writes `part` as node `at` of `out` (children after it, depth first, as obvhs lays
/// out its own trees), taking each chunk's tree from `built` once.
fn emit(part: &Part, at: usize, out: &mut CwBvh, built: &mut [Option<CwBvh>], chunks: &[Range<usize>], order: &[u32]) {
    match &part.kind {
        PartKind::Top(children) => {
            let (mut node, slots) = top_node(&part.bounds, children);
            let base = out.nodes.len();
            node.child_base_idx = base as u32;
            node.primitive_base_idx = out.primitive_indices.len() as u32;
            out.nodes.resize(base + children.len(), CwBvhNode::default());
            out.nodes[at] = node;
            // Internal children sit in slot order: the traversal finds a child at the
            // base plus the number of internal children in lower slots.
            let mut by_slot: Vec<(usize, &Part)> = slots.iter().copied().zip(children).collect();
            by_slot.sort_by_key(|&(slot, _)| slot);
            for (rank, (_, child)) in by_slot.into_iter().enumerate() {
                emit(child, base + rank, out, built, chunks, order);
            }
        }
        PartKind::Chunk(range) => {
            let c = chunks.binary_search_by_key(&range.start, |r| r.start).expect("a planned chunk");
            let tree = built[c].take().expect("each chunk is emitted once");
            let ids = &order[range.clone()];
            // The chunk's root goes to `at`, its other nodes (all children of some node,
            // so indices from 1) after the nodes placed so far.
            let node_base = out.nodes.len() as u32 - 1;
            let prim_base = out.primitive_indices.len() as u32;
            let moved = |mut n: CwBvhNode| {
                n.child_base_idx += node_base;
                n.primitive_base_idx += prim_base;
                n
            };
            out.nodes[at] = moved(tree.nodes[0]);
            out.nodes.extend(tree.nodes[1..].iter().map(|&n| moved(n)));
            out.primitive_indices.extend(tree.primitive_indices.iter().map(|&local| ids[local as usize]));
        }
    }
}

/// A node whose children are all internal nodes with these boxes, quantized against the
/// node's box as obvhs quantizes (grid of 255 steps, a power of two each), and the slot
/// given each child (obvhs's greedy order: a child towards octant s goes to slot s, so
/// the traversal visits children near to far).
fn top_node(bounds: &Aabb, children: &[Part]) -> (CwBvhNode, Vec<usize>) {
    let p = bounds.min;
    let e = ((bounds.max - bounds.min).max(Vec3A::splat(1e-20)) / 255.0).log2().ceil().exp2();
    let rcp_e = 1.0 / e;
    let exponent = |c: f32| (c.to_bits() >> 23) as u8;
    let mut node = CwBvhNode { p: p.into(), e: [exponent(e.x), exponent(e.y), exponent(e.z)], ..Default::default() };

    let centre = bounds.center();
    let direction = |s: usize| {
        let sign = |bit: usize| if s & bit != 0 { -1.0 } else { 1.0 };
        Vec3A::new(sign(0b100), sign(0b010), sign(0b001))
    };
    let mut slots = vec![usize::MAX; children.len()];
    let mut filled = [false; 8];
    loop {
        let mut best: Option<(f32, usize, usize)> = None;
        for (c, child) in children.iter().enumerate().filter(|(c, _)| slots[*c] == usize::MAX) {
            for s in (0..8).filter(|&s| !filled[s]) {
                let cost = direction(s).dot(child.bounds.center() - centre);
                if best.is_none_or(|(b, _, _)| cost < b) {
                    best = Some((cost, c, s));
                }
            }
        }
        let Some((_, c, s)) = best else { break };
        slots[c] = s;
        filled[s] = true;
    }

    for (child, &s) in children.iter().zip(&slots) {
        let lo = ((child.bounds.min - p) * rcp_e).floor().clamp(Vec3A::ZERO, Vec3A::splat(255.0));
        let hi = ((child.bounds.max - p) * rcp_e).ceil().clamp(Vec3A::ZERO, Vec3A::splat(255.0));
        node.child_min_x[s] = lo.x as u8;
        node.child_min_y[s] = lo.y as u8;
        node.child_min_z[s] = lo.z as u8;
        node.child_max_x[s] = hi.x as u8;
        node.child_max_y[s] = hi.y as u8;
        node.child_max_z[s] = hi.z as u8;
        node.imask |= 1 << s;
        node.child_meta[s] = (24 + s as u8) | 0b0010_0000;
    }
    (node, slots)
}

#[cfg(test)]
mod tests {
    use super::*;
    use obvhs::ray::{Ray, RayHit};

    /// Small random triangles in a unit cube, with clusters and a few long ones.
    fn triangles(n: usize, seed: u64) -> Vec<[Vec3A; 3]> {
        let mut state = seed;
        let mut next = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 40) as f32) / (1u64 << 24) as f32
        };
        (0..n)
            .map(|i| {
                let c = if i % 3 == 0 {
                    Vec3A::new(0.2, 0.2, 0.2) + 0.05 * Vec3A::new(next(), next(), next())
                } else {
                    Vec3A::new(next(), next(), next())
                };
                let size = if i % 97 == 0 { 0.5 } else { 0.02 };
                let mut corner = || c + size * (Vec3A::new(next(), next(), next()) - 0.5);
                [corner(), corner(), corner()]
            })
            .collect()
    }

    fn boxes(tris: &[[Vec3A; 3]]) -> Vec<Aabb> {
        tris.iter().map(|t| Aabb::from_points(t)).collect()
    }

    fn hit_t(t: &[Vec3A; 3], ray: &Ray) -> f32 {
        obvhs::triangle::Triangle { v0: t[0], v1: t[1], v2: t[2] }.intersect(ray)
    }

    fn closest(bvh: &CwBvh, tris: &[[Vec3A; 3]], ray: Ray) -> (f32, u32) {
        let mut hit = RayHit::none();
        bvh.ray_traverse(ray, &mut hit, |r, id| hit_t(&tris[bvh.primitive_indices[id] as usize], r));
        (hit.t, if hit.t.is_finite() { bvh.primitive_indices[hit.primitive_id as usize] } else { u32::MAX })
    }

    #[test]
    fn a_tree_built_in_chunks_holds_every_primitive_once_inside_its_nodes() {
        let tris = triangles(5000, 1);
        for chunk in [1, 7, 64, 700, 4999] {
            let bvh = build_in_chunks(tris.len(), |i| Aabb::from_points(&tris[i]), chunk);
            let mut ids = bvh.primitive_indices.clone();
            ids.sort_unstable();
            assert_eq!(ids, (0..5000).collect::<Vec<u32>>(), "chunks of {chunk}");
            // obvhs's own check: every node and primitive reached, each child's box
            // inside its parent's, the primitives inside their leaves.
            let report = bvh.validate(&boxes(&tris), false);
            assert_eq!(report.prim_count, 5000, "chunks of {chunk}");
        }
    }

    #[test]
    fn rays_find_the_same_closest_hit_in_chunks_as_in_one_tree_and_by_brute_force() {
        let tris = triangles(3000, 2);
        let whole = build_in_chunks(tris.len(), |i| Aabb::from_points(&tris[i]), usize::MAX);
        let chunked = build_in_chunks(tris.len(), |i| Aabb::from_points(&tris[i]), 50);
        assert!(chunked.nodes.len() > whole.nodes.len() / 2, "a tree, not a stub");
        let mut misses = 0;
        for i in 0..4000 {
            let f = i as f32;
            let o = Vec3A::new((f * 0.618).fract(), (f * 0.414).fract(), -0.5);
            let d = (Vec3A::new((f * 0.7548).fract() - 0.5, (f * 0.5698).fract() - 0.5, 1.0)).normalize();
            let ray = Ray::new(o, d, 0.0, f32::INFINITY);
            let brute = tris.iter().map(|t| hit_t(t, &ray)).fold(f32::INFINITY, f32::min);
            let (t_whole, _) = closest(&whole, &tris, ray);
            let (t_chunked, id) = closest(&chunked, &tris, ray);
            assert_eq!(t_chunked, brute, "ray {i}");
            assert_eq!(t_whole, brute, "ray {i}");
            if brute.is_finite() {
                assert_eq!(hit_t(&tris[id as usize], &ray), brute, "ray {i}: the id found is the triangle hit");
            } else {
                misses += 1;
            }
        }
        assert!(misses < 3000, "most rays hit something");
    }

    #[test]
    fn a_chunked_tree_is_the_same_on_any_number_of_threads() {
        let tris = triangles(4000, 3);
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| build_in_chunks(tris.len(), |i| Aabb::from_points(&tris[i]), 100))
        };
        let (one, four) = (on(1), on(4));
        assert!(one.nodes == four.nodes, "nodes");
        assert_eq!(one.primitive_indices, four.primitive_indices);
    }
}
