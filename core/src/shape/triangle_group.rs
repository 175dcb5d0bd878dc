//! The triangles of one BVH node's hit leaves, tested four at a time (AVX2 machines).
//!
//! The traversal hands out a node's primitives as a group: a base index and a mask of
//! up to 24 of the primitives that follow it. Tested one by one, each triangle costs a
//! chain of unpredictable branches; here up to four of them go through the watertight
//! test of [`super::intersect_tri`] in one pass, without branches, operation for
//! operation the same arithmetic (a multiply then an add, no fused multiply-add, the
//! same order of sums and the same ordered comparisons), so every distance and
//! barycentric is the scalar test's to the bit.
//!
//! Lanes with an edge function exactly zero are handed back undecided: the scalar test
//! decides those in double precision. Analytic primitives never reach the vector test:
//! the caller takes them out of the mask and tests them one by one.

use super::{rotate, rotated, PrimRay};
use crate::math::{Vec2, Vec3};
use std::arch::x86_64::*;

/// What a pass over a group found among the lanes it could decide.
pub(super) struct GroupHit {
    /// The nearest accepted distance (infinite if none) and, for it, the primitive's
    /// index in the group (its bit in the mask) and the barycentrics (b1, b2). Among
    /// equal distances, the highest index: the one the one-by-one traversal, which
    /// tests from the highest bit down and keeps only nearer hits, would keep.
    pub t: f32,
    pub local: u32,
    pub bary: Vec2,
    /// Primitives (bits of the mask) the vector test left to the scalar one.
    pub undecided: u32,
}

/// Primitives past the last that the corner array holds (zero corners), so that a
/// window of four may start at any primitive.
pub(super) const PADDING: usize = 3;

/// Test the primitives `base + i` for the bits `i` of `mask` (below 2^24) of `verts`
/// (the tree's triangle corners, with [`PADDING`]) against `r` within (`r.tmin`,
/// `tmax`). With `ANY`, the search stops at the first window with a hit, and `t` is
/// some hit's distance, not the nearest.
///
/// # Safety
/// The CPU must have AVX2, and `base + i` must index `verts` without its padding for
/// every bit `i` of `mask`.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn nearest<const KZ: usize, const ANY: bool>(
    verts: &[[Vec3; 3]],
    base: usize,
    mut mask: u32,
    r: &PrimRay<KZ>,
    tmax: f32,
) -> GroupHit {
    let mut best = GroupHit { t: f32::INFINITY, local: 0, bary: Vec2::ZERO, undecided: 0 };
    // Windows of four primitives from the lowest bit up (a leaf's triangles are
    // consecutive, three on average: most groups take one or two windows).
    while mask != 0 {
        let lo = mask.trailing_zeros();
        let lanes = (mask >> lo) & 0xf;
        mask &= !(0xf << lo);
        // SAFETY: AVX2, and the window's primitives are inside `verts` with its padding.
        let pass = unsafe { four::<KZ, ANY>(verts, base + lo as usize, lanes, r, tmax) };
        best.undecided |= pass.undecided << lo;
        // Later windows hold higher indices: an equal distance replaces.
        if pass.t < f32::INFINITY && (ANY || pass.t <= best.t) {
            best = GroupHit { t: pass.t, local: pass.local + lo, bary: pass.bary, undecided: best.undecided };
            if ANY {
                break;
            }
        }
    }
    best
}

/// Rows 0 to 3 of the 4 x 4 matrix whose rows are `r`, transposed: element `j` of
/// output `i` is element `i` of `r[j]`.
#[target_feature(enable = "avx2")]
#[inline]
fn transpose(r: [__m128; 4]) -> [__m128; 4] {
    let t0 = _mm_unpacklo_ps(r[0], r[1]);
    let t1 = _mm_unpacklo_ps(r[2], r[3]);
    let t2 = _mm_unpackhi_ps(r[0], r[1]);
    let t3 = _mm_unpackhi_ps(r[2], r[3]);
    [_mm_movelh_ps(t0, t1), _mm_movehl_ps(t1, t0), _mm_movelh_ps(t2, t3), _mm_movehl_ps(t3, t2)]
}

/// One window: the primitives `first + l` for the bits `l` of `lanes` (below 16).
/// `local` and `undecided` count from `first`. With `ANY`, any hit rather than the
/// nearest.
#[target_feature(enable = "avx2")]
unsafe fn four<const KZ: usize, const ANY: bool>(
    verts: &[[Vec3; 3]],
    first: usize,
    lanes: u32,
    r: &PrimRay<KZ>,
    tmax: f32,
) -> GroupHit {
    // Each triangle's nine floats as three loads of four that stay inside its 36
    // bytes: (x0 y0 z0 x1), (x1 y1 z1 x2), (z1 x2 y2 z2).
    let window = &verts[first..first + 4];
    let load = |at: usize| {
        let f = window[at].as_ptr().cast::<f32>();
        // SAFETY: floats 0-3, 3-6 and 5-8 of the triangle's nine.
        unsafe { [_mm_loadu_ps(f), _mm_loadu_ps(f.add(3)), _mm_loadu_ps(f.add(5))] }
    };
    let (a, b, c, d) = (load(0), load(1), load(2), load(3));
    let [x0, y0, z0, _] = transpose([a[0], b[0], c[0], d[0]]);
    let [x1, y1, z1, _] = transpose([a[1], b[1], c[1], d[1]]);
    let [_, x2, y2, z2] = transpose([a[2], b[2], c[2], d[2]]);
    // The scalar test's axis order: (kx, ky, kz) = rotated::<KZ>.
    let rot = rotate::<KZ, __m128>;
    let (ox, oy, oz) = rotated::<KZ>(r.o);
    let (ox, oy, oz) = (_mm_set1_ps(ox), _mm_set1_ps(oy), _mm_set1_ps(oz));
    let (sx, sy) = (_mm_set1_ps(r.shear.x), _mm_set1_ps(r.shear.y));
    // A corner relative to the origin, rotated and sheared (as `intersect_tri`).
    let corner = |(x, y, z): (__m128, __m128, __m128)| {
        let (x, y, z) = (_mm_sub_ps(x, ox), _mm_sub_ps(y, oy), _mm_sub_ps(z, oz));
        (_mm_add_ps(x, _mm_mul_ps(sx, z)), _mm_add_ps(y, _mm_mul_ps(sy, z)), z)
    };
    let (x0, y0, z0) = corner(rot(x0, y0, z0));
    let (x1, y1, z1) = corner(rot(x1, y1, z1));
    let (x2, y2, z2) = corner(rot(x2, y2, z2));
    let edge = |a, b, c, d| _mm_sub_ps(_mm_mul_ps(a, b), _mm_mul_ps(c, d));
    let e0 = edge(x1, y2, y1, x2);
    let e1 = edge(x2, y0, y2, x0);
    let e2 = edge(x0, y1, y0, x1);
    let zero = _mm_setzero_ps();
    let bit = _mm_setr_epi32(1, 2, 4, 8);
    let active = _mm_castsi128_ps(_mm_cmpeq_epi32(_mm_and_si128(_mm_set1_epi32(lanes as i32), bit), bit));
    let on_edge = _mm_and_ps(
        _mm_or_ps(_mm_or_ps(_mm_cmpeq_ps(e0, zero), _mm_cmpeq_ps(e1, zero)), _mm_cmpeq_ps(e2, zero)),
        active,
    );
    let negative = _mm_or_ps(_mm_or_ps(_mm_cmplt_ps(e0, zero), _mm_cmplt_ps(e1, zero)), _mm_cmplt_ps(e2, zero));
    let positive = _mm_or_ps(_mm_or_ps(_mm_cmpgt_ps(e0, zero), _mm_cmpgt_ps(e1, zero)), _mm_cmpgt_ps(e2, zero));
    let outside = _mm_and_ps(negative, positive);
    let det = _mm_add_ps(_mm_add_ps(e0, e1), e2);
    let abs_det = _mm_andnot_ps(_mm_set1_ps(-0.0), det);
    // Zero, or not finite (NaN compares false, so "not below infinity").
    let degenerate = _mm_or_ps(_mm_cmpeq_ps(det, zero), _mm_cmpnlt_ps(abs_det, _mm_set1_ps(f32::INFINITY)));
    let sum = _mm_add_ps(_mm_add_ps(_mm_mul_ps(e0, z0), _mm_mul_ps(e1, z1)), _mm_mul_ps(e2, z2));
    let t_scaled = _mm_mul_ps(sum, _mm_set1_ps(r.shear.z));
    let inv = _mm_div_ps(_mm_set1_ps(1.0), det);
    let t = _mm_mul_ps(t_scaled, inv);
    let in_range = _mm_and_ps(_mm_cmpgt_ps(t, _mm_set1_ps(r.tmin)), _mm_cmplt_ps(t, _mm_set1_ps(tmax)));
    let rejected = _mm_or_ps(_mm_or_ps(outside, degenerate), on_edge);
    let accepted = _mm_andnot_ps(rejected, _mm_and_ps(in_range, active));
    let undecided = _mm_movemask_ps(on_edge) as u32;
    let hits = _mm_movemask_ps(accepted) as u32;
    if hits == 0 {
        return GroupHit { t: f32::INFINITY, local: 0, bary: Vec2::ZERO, undecided };
    }
    let mut t_lanes = [0f32; 4];
    _mm_storeu_ps(t_lanes.as_mut_ptr(), t);
    if ANY {
        let lane = hits.trailing_zeros();
        return GroupHit { t: t_lanes[lane as usize], local: lane, bary: Vec2::ZERO, undecided };
    }
    // The nearest: the smallest distance in every lane, then the last lane holding it
    // (the highest index among equals).
    let ts = _mm_blendv_ps(_mm_set1_ps(f32::INFINITY), t, accepted);
    let m = _mm_min_ps(ts, _mm_shuffle_ps::<0b01_00_11_10>(ts, ts));
    let m = _mm_min_ps(m, _mm_shuffle_ps::<0b10_11_00_01>(m, m));
    let nearest = _mm_movemask_ps(_mm_and_ps(_mm_cmpeq_ps(ts, m), accepted)) as u32;
    let lane = 31 - nearest.leading_zeros() as usize;
    let mut bary = [[0f32; 4]; 2];
    _mm_storeu_ps(bary[0].as_mut_ptr(), _mm_mul_ps(e1, inv));
    _mm_storeu_ps(bary[1].as_mut_ptr(), _mm_mul_ps(e2, inv));
    GroupHit { t: t_lanes[lane], local: lane as u32, bary: Vec2::new(bary[0][lane], bary[1][lane]), undecided }
}
