//! Tracing rays through the scene's CWBVH: obvhs's traversal order and node test, with
//! the node test done for all eight children at once where the CPU has AVX2.
//!
//! obvhs tests a node's children four at a time, building each group of four quantized
//! planes from single bytes (its own notes call that the most expensive part of the
//! test). With AVX2 the eight children's bytes of a plane widen to floats in two
//! instructions. The arithmetic is obvhs's, operation for operation (a multiply then an
//! add, no fused multiply-add; the same order of min and max, so a NaN falls out the
//! same way): the same children are entered, the same primitives tested in the same
//! order, and every hit is the one obvhs's traversal reports, to the bit
//! (`traversal_matches_obvhs`). Without AVX2 it is obvhs's traversal.
//!
//! The grouped variants visit the same nodes but hand each node's primitives to the
//! caller at once, for the four-wide triangle test of `triangle_group.rs`.

use obvhs::{
    cwbvh::CwBvh,
    ray::{Ray, RayHit},
};

/// The closest primitive along the ray: `hit_t(ray, id)` is the distance to primitive
/// `id` (in the tree's order) inside the ray's (tmin, tmax), infinite if missed; `hit`
/// keeps the nearest (`ray.tmax` shrinking as hits are found). True if anything was hit.
#[inline(always)]
pub(super) fn closest(bvh: &CwBvh, ray: Ray, hit: &mut RayHit, hit_t: impl FnMut(&Ray, usize) -> f32) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { avx2::closest(bvh, ray, hit, hit_t) };
    }
    bvh.ray_traverse(ray, hit, hit_t)
}

/// Whether any primitive lies along the ray inside its (tmin, tmax), `hit_t` as for
/// [`closest`]; stops at the first found.
#[inline(always)]
pub(super) fn any_hit(bvh: &CwBvh, ray: Ray, hit_t: impl FnMut(&Ray, usize) -> f32) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: as in `closest`.
        return unsafe { avx2::any_hit(bvh, ray, hit_t) };
    }
    !bvh.ray_traverse_miss(ray, hit_t)
}

/// Whether the grouped traversals below may run (the CPU has AVX2).
#[inline(always)]
pub(super) fn grouped() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// [`closest`] handing out each node's primitives at once: `group_t(ray, base, mask)`
/// is the nearest of the primitives `base + i` for the bits `i` of `mask` inside the
/// ray's (tmin, tmax) as (distance, primitive), the distance infinite if none; among
/// equal distances it must give the highest `i` (the one [`closest`], testing from the
/// highest bit down, keeps), so that both find the same hit.
///
/// # Safety
/// Only where [`grouped`] is true.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn closest_grouped(
    bvh: &CwBvh,
    ray: Ray,
    hit: &mut RayHit,
    group_t: impl FnMut(&Ray, u32, u32) -> (f32, u32),
) -> bool {
    // SAFETY: the caller checked `grouped`.
    unsafe { avx2::closest_grouped(bvh, ray, hit, group_t) }
}

/// [`any_hit`] by groups: `group_hit(ray, base, mask)` tells whether any primitive of
/// the group (as for [`closest_grouped`]) lies along the ray.
///
/// # Safety
/// Only where [`grouped`] is true.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) unsafe fn any_hit_grouped(bvh: &CwBvh, ray: Ray, group_hit: impl FnMut(&Ray, u32, u32) -> bool) -> bool {
    // SAFETY: the caller checked `grouped`.
    unsafe { avx2::any_hit_grouped(bvh, ray, group_hit) }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use glam::{UVec2, Vec3A};
    use obvhs::{
        cwbvh::{node::CwBvhNode, CwBvh},
        ray::{Ray, RayHit},
    };
    use std::arch::x86_64::*;

    /// obvhs's nearest distance at which a child's box counts (`cwbvh::node::EPSILON`).
    const NODE_TMIN: f32 = 0.0001;

    /// The children of `node` the ray's box test enters, as obvhs's `intersect_ray`
    /// encodes them: inner children in the top byte (by traversal priority), leaves'
    /// primitives in the low 24 bits.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn node_hits(node: &CwBvhNode, ray: &Ray, oct_inv4: u32) -> u32 {
        let extent = node.compute_extent();
        let dir_inv = extent * ray.inv_direction;
        let origin = (Vec3A::from(node.p) - ray.origin) * ray.inv_direction;
        // The eight children's quantized planes along one axis, as floats.
        let planes = |bytes: &[u8; 8]| unsafe {
            _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_loadl_epi64(bytes.as_ptr().cast())))
        };
        // Distances to the near and far planes along one axis (near and far swap when
        // the ray runs backwards along it). Both planes' distances are worked out and
        // the swap is a blend, not a branch on the direction's sign: that branch
        // mispredicted on about every other node (a sixth of all mispredicts of a
        // Cornell box render).
        let slab = |lo: &[u8; 8], hi: &[u8; 8], negative: bool, dir_inv: f32, origin: f32| {
            let (k, o) = (_mm256_set1_ps(dir_inv), _mm256_set1_ps(origin));
            let at_lo = _mm256_add_ps(_mm256_mul_ps(planes(lo), k), o);
            let at_hi = _mm256_add_ps(_mm256_mul_ps(planes(hi), k), o);
            let swap = _mm256_castsi256_ps(_mm256_set1_epi32(-(negative as i32)));
            (_mm256_blendv_ps(at_lo, at_hi, swap), _mm256_blendv_ps(at_hi, at_lo, swap))
        };
        let d = ray.direction;
        let (tmin_x, tmax_x) = slab(&node.child_min_x, &node.child_max_x, d.x < 0.0, dir_inv.x, origin.x);
        let (tmin_y, tmax_y) = slab(&node.child_min_y, &node.child_max_y, d.y < 0.0, dir_inv.y, origin.y);
        let (tmin_z, tmax_z) = slab(&node.child_min_z, &node.child_max_z, d.z < 0.0, dir_inv.z, origin.z);
        let tmin = _mm256_max_ps(tmin_x, _mm256_max_ps(tmin_y, tmin_z));
        let tmax = _mm256_min_ps(tmax_x, _mm256_min_ps(tmax_y, tmax_z));
        let tmin = _mm256_max_ps(tmin, _mm256_set1_ps(NODE_TMIN));
        let tmax = _mm256_min_ps(tmax, _mm256_set1_ps(ray.tmax));
        let entered = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OS>(tmin, tmax));
        // Each entered child's bits (a byte each) shifted to its place in the mask and
        // ORed together, for all eight at once: a loop over the entered children costs
        // a mispredicted branch or two per node.
        let (child_bits, bit_index) = node.get_child_and_index_bits(oct_inv4);
        let widen = |bytes: u64| _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(bytes as i64));
        let placed = _mm256_and_si256(_mm256_sllv_epi32(widen(child_bits), widen(bit_index)), entered);
        let x = _mm_or_si128(_mm256_castsi256_si128(placed), _mm256_extracti128_si256::<1>(placed));
        let x = _mm_or_si128(x, _mm_shuffle_epi32::<0b01_00_11_10>(x));
        let x = _mm_or_si128(x, _mm_shuffle_epi32::<0b10_11_00_01>(x));
        _mm_cvtsi128_si32(x) as u32
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn closest(
        bvh: &CwBvh,
        ray: Ray,
        hit: &mut RayHit,
        mut hit_t: impl FnMut(&Ray, usize) -> f32,
    ) -> bool {
        let mut traverse_ray = ray;
        let mut state = bvh.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(bvh, node, state, unsafe { node_hits(node, &traverse_ray, state.oct_inv4) }, {
            let t = hit_t(&traverse_ray, state.primitive_id as usize);
            if t < traverse_ray.tmax {
                hit.primitive_id = state.primitive_id;
                hit.t = t;
                traverse_ray.tmax = t;
            }
        });
        hit.t < ray.tmax
    }

    /// The group of primitives the traversal is about to test one by one, taken whole:
    /// the one it was given (`primitive_id`) and the bits still set, which are cleared so
    /// that the traversal moves on.
    macro_rules! take_group {
        ($state:expr) => {{
            let base = $state.primitive_group.x;
            let mask = $state.primitive_group.y | (1u32 << ($state.primitive_id - base));
            $state.primitive_group.y = 0;
            (base, mask)
        }};
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn closest_grouped(
        bvh: &CwBvh,
        ray: Ray,
        hit: &mut RayHit,
        mut group_t: impl FnMut(&Ray, u32, u32) -> (f32, u32),
    ) -> bool {
        let mut traverse_ray = ray;
        let mut state = bvh.new_traversal(ray.direction);
        let mut node;
        obvhs::traverse!(bvh, node, state, unsafe { node_hits(node, &traverse_ray, state.oct_inv4) }, {
            let (base, mask) = take_group!(state);
            let (t, id) = group_t(&traverse_ray, base, mask);
            if t < traverse_ray.tmax {
                hit.primitive_id = id;
                hit.t = t;
                traverse_ray.tmax = t;
            }
        });
        hit.t < ray.tmax
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn any_hit_grouped(
        bvh: &CwBvh,
        ray: Ray,
        mut group_hit: impl FnMut(&Ray, u32, u32) -> bool,
    ) -> bool {
        let mut state = bvh.new_traversal(ray.direction);
        let mut node;
        let mut found = false;
        'outer: {
            obvhs::traverse!(bvh, node, state, unsafe { node_hits(node, &ray, state.oct_inv4) }, {
                let (base, mask) = take_group!(state);
                if group_hit(&ray, base, mask) {
                    found = true;
                    break 'outer;
                }
            });
        }
        found
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn any_hit(bvh: &CwBvh, ray: Ray, mut hit_t: impl FnMut(&Ray, usize) -> f32) -> bool {
        let mut state = bvh.new_traversal(ray.direction);
        let mut node;
        let mut found = false;
        'outer: {
            obvhs::traverse!(bvh, node, state, unsafe { node_hits(node, &ray, state.oct_inv4) }, {
                if hit_t(&ray, state.primitive_id as usize) < ray.tmax {
                    found = true;
                    break 'outer;
                }
            });
        }
        found
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::math::Vec3A;
    use obvhs::{aabb::Aabb, cwbvh::builder::build_cwbvh, triangle::Triangle, BvhBuildParams};

    /// Uniform numbers in [0, 1) from a seed, for the shape module's tests.
    pub(in crate::shape) fn lcg(state: &mut u64) -> f32 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Random triangles (some flat on an axis, as walls are, some tiny), random rays
    /// (some along axes, some from inside boxes): every closest hit and every any-hit
    /// answer equals obvhs's own traversal's, primitive and distance to the bit.
    #[test]
    fn traversal_matches_obvhs() {
        let mut s = 7u64;
        let mut tris = Vec::new();
        for i in 0..3000 {
            let c = Vec3A::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 100.0;
            let size = if i % 3 == 0 { 0.01 } else { 4.0 };
            let mut corner = || c + Vec3A::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5, lcg(&mut s) - 0.5) * size;
            let mut t = Triangle { v0: corner(), v1: corner(), v2: corner() };
            if i % 5 == 0 {
                (t.v1.y, t.v2.y) = (t.v0.y, t.v0.y);
            }
            tris.push(t);
        }
        let aabbs: Vec<Aabb> = tris.iter().map(Triangle::aabb).collect();
        let bvh = build_cwbvh(&aabbs, BvhBuildParams::medium_build(), &mut Default::default());
        let hit_t = |r: &Ray, id: usize| tris[bvh.primitive_indices[id] as usize].intersect(r);
        let (mut hits, mut blocked) = (0, 0);
        for i in 0..20000 {
            let o = Vec3A::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 120.0 - 10.0;
            let mut d = Vec3A::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 2.0 - 1.0;
            if i % 7 == 0 {
                d = Vec3A::new(0.0, if i % 2 == 0 { 1.0 } else { -1.0 }, 0.0);
            }
            let tmax = if i % 3 == 0 { 30.0 } else { f32::INFINITY };
            let ray = Ray::new(o, d.normalize(), 0.0, tmax);
            let (mut ours, mut theirs) = (RayHit::none(), RayHit::none());
            let found = closest(&bvh, ray, &mut ours, hit_t);
            assert_eq!(found, bvh.ray_traverse(ray, &mut theirs, hit_t), "ray {i}");
            assert_eq!((ours.primitive_id, ours.t.to_bits()), (theirs.primitive_id, theirs.t.to_bits()), "ray {i}");
            let blocked_here = any_hit(&bvh, ray, hit_t);
            assert_eq!(blocked_here, !bvh.ray_traverse_miss(ray, hit_t), "ray {i}");
            assert_eq!(blocked_here, found, "ray {i}");
            hits += found as u32;
            blocked += blocked_here as u32;
        }
        // Rays that meet something and rays that do not, both in number.
        assert!(hits > 800 && hits < 18000 && blocked == hits, "{hits} hits");
    }
}
