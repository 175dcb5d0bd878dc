//! Small geometric helpers shared by every plugin: spectra, frames, warps.

pub use glam::{DMat4, DVec3, Mat3, Mat4, Vec2, Vec3, Vec3A};

/// Linear RGB radiance or reflectance (kestrel renders in RGB, like Mitsuba's `*_rgb` variants).
pub type Spectrum = Vec3;

pub const PI: f32 = std::f32::consts::PI;
pub const INV_PI: f32 = std::f32::consts::FRAC_1_PI;
pub const INV_FOUR_PI: f32 = 0.25 * std::f32::consts::FRAC_1_PI;

/// Orthonormal frame with `n` as the local z axis.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    pub s: Vec3,
    pub t: Vec3,
    pub n: Vec3,
}

impl Frame {
    /// Branchless ONB (Duff et al. 2017), the same construction Mitsuba uses, so
    /// anisotropic lobes without a tangent line up the same way.
    pub fn from_normal(n: Vec3) -> Self {
        let sign = 1.0f32.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let s = Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let t = Vec3::new(b, sign + n.y * n.y * a, -n.y);
        Frame { s, t, n }
    }
    /// Frame from a normal and an (unnormalised) tangent, Gram-Schmidt orthogonalised.
    pub fn from_normal_tangent(n: Vec3, tangent: Vec3) -> Self {
        let s = tangent - n * n.dot(tangent);
        let len2 = s.length_squared();
        if !(len2 > 1e-20) || !len2.is_finite() {
            return Self::from_normal(n);
        }
        let s = s / len2.sqrt();
        Frame { s, t: n.cross(s), n }
    }
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.s), v.dot(self.t), v.dot(self.n))
    }
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.s * v.x + self.t * v.y + self.n * v.z
    }
}

#[inline]
pub fn max_component(s: Spectrum) -> f32 {
    s.x.max(s.y).max(s.z)
}

#[inline]
pub fn luminance(s: Spectrum) -> f32 {
    0.212671 * s.x + 0.715160 * s.y + 0.072169 * s.z
}

#[inline]
pub fn is_black(s: Spectrum) -> bool {
    s.x == 0.0 && s.y == 0.0 && s.z == 0.0
}

/// Power heuristic with beta = 2, safe for zero and infinite pdfs.
#[inline]
pub fn power_heuristic(pdf_a: f32, pdf_b: f32) -> f32 {
    let a = pdf_a * pdf_a;
    let b = pdf_b * pdf_b;
    if a.is_infinite() {
        return 1.0;
    }
    let w = a / (a + b);
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

/// drjit's `mulsign(v, s)`: `v` with the sign of `s`, by its sign bit (so -0.0 counts
/// as negative).
#[inline]
pub fn mulsign(v: Vec3, s: f32) -> Vec3 {
    if s.is_sign_negative() {
        -v
    } else {
        v
    }
}

#[inline]
pub fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}

#[inline]
pub fn reflect(wi: Vec3) -> Vec3 {
    Vec3::new(-wi.x, -wi.y, wi.z)
}

/// How many entries of the ascending `sorted` are at most `x`: what
/// `sorted.partition_point(|&c| c <= x)` gives, found without a branch on the data.
/// Samplers look up running sums by a uniform number, so each step of a branching search
/// is a coin toss the CPU mispredicts about every other time (one mispredict per light
/// sample on the shared Cornell box, whose light is two triangles).
#[inline]
pub fn count_at_most<T: Copy + PartialOrd>(sorted: &[T], x: T) -> usize {
    if sorted.is_empty() {
        return 0;
    }
    // `base` is 0 or an entry known to be at most `x`; the loop's trip count depends
    // only on the length.
    let (mut base, mut size) = (0, sorted.len());
    while size > 1 {
        let half = size / 2;
        let mid = base + half;
        base = if sorted[mid] <= x { mid } else { base };
        size -= half;
    }
    base + (sorted[base] <= x) as usize
}

/// The running sum before entry `i` of `sums` (zero before the first), read without a
/// branch.
#[inline]
pub fn sum_before<T: Copy + Default>(sums: &[T], i: usize) -> T {
    std::hint::select_unpredictable(i == 0, T::default(), sums[i.saturating_sub(1)])
}

/// Sampling warps, with the same mappings as Mitsuba's `warp::` namespace.
pub mod warp {
    use super::*;

    pub fn square_to_uniform_disk_concentric(u: Vec2) -> Vec2 {
        let r1 = 2.0 * u.x - 1.0;
        let r2 = 2.0 * u.y - 1.0;
        if r1 == 0.0 && r2 == 0.0 {
            return Vec2::ZERO;
        }
        // Wide (|r1| > |r2|): r = r1, phi = pi/4 r2/r1; else r = r2, phi = pi/2 - pi/4 r1/r2.
        // Written as selects, not branches: which one holds is a coin toss per sample.
        let wide = r1 * r1 > r2 * r2;
        let (r, other) = std::hint::select_unpredictable(wide, (r1, r2), (r2, r1));
        let q = (PI / 4.0) * (other / r);
        let phi = std::hint::select_unpredictable(wide, q, (PI / 2.0) - q);
        let (s, c) = phi.sin_cos();
        Vec2::new(r * c, r * s)
    }

    pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
        let p = square_to_uniform_disk_concentric(u);
        let z = safe_sqrt(1.0 - p.length_squared());
        Vec3::new(p.x, p.y, z)
    }

    #[inline]
    pub fn cosine_hemisphere_pdf(v: Vec3) -> f32 {
        if v.z > 0.0 {
            v.z * INV_PI
        } else {
            0.0
        }
    }

    pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
        let z = 1.0 - 2.0 * u.y;
        let r = safe_sqrt(1.0 - z * z);
        let (s, c) = (2.0 * PI * u.x).sin_cos();
        Vec3::new(r * c, r * s, z)
    }

    /// Uniform direction in the cone around +z with cos(half angle) = `cos_max`.
    pub fn square_to_uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
        // 1 - cos computed from the sample directly keeps precision for tiny cones.
        let one_minus = 1.0 - cos_max;
        let sin_t = safe_sqrt((u.y * one_minus) * (2.0 - u.y * one_minus));
        let (s, c) = (2.0 * PI * u.x).sin_cos();
        Vec3::new(sin_t * c, sin_t * s, 1.0 - u.y * one_minus)
    }

    /// Barycentrics (b1, b2) uniform over a triangle.
    pub fn square_to_uniform_triangle(u: Vec2) -> Vec2 {
        let t = safe_sqrt(1.0 - u.x);
        Vec2::new(1.0 - t, t * u.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The branchless search agrees with the standard library's everywhere: runs of
        /// equal sums (zero-area triangles, dark texels), values before, between, on
        /// and past the entries, and every length including none.
        #[test]
        fn count_at_most_is_partition_point(steps in prop::collection::vec(0u8..4, 0..40), xs in prop::collection::vec(-1.0f32..45.0, 1..20)) {
            let mut sum = 0.0f32;
            let sorted: Vec<f32> = steps.iter().map(|&s| { sum += s as f32; sum }).collect();
            for x in xs.iter().copied().chain(sorted.iter().copied()) {
                prop_assert_eq!(count_at_most(&sorted, x), sorted.partition_point(|&c| c <= x));
                let wide: Vec<f64> = sorted.iter().map(|&c| c as f64).collect();
                prop_assert_eq!(count_at_most(&wide, x as f64), wide.partition_point(|&c| c <= x as f64));
            }
            for i in 0..sorted.len() {
                prop_assert_eq!(sum_before(&sorted, i), if i == 0 { 0.0 } else { sorted[i - 1] });
            }
        }

        /// The concentric map written with selects is the branching formula, bit for bit.
        #[test]
        fn concentric_disk_is_the_branching_formula(x in 0.0f32..1.0, y in 0.0f32..1.0) {
            let (r1, r2) = (2.0 * x - 1.0, 2.0 * y - 1.0);
            let expected = if r1 == 0.0 && r2 == 0.0 {
                Vec2::ZERO
            } else {
                let (r, phi) = if r1 * r1 > r2 * r2 {
                    (r1, (PI / 4.0) * (r2 / r1))
                } else {
                    (r2, (PI / 2.0) - (PI / 4.0) * (r1 / r2))
                };
                let (s, c) = phi.sin_cos();
                Vec2::new(r * c, r * s)
            };
            let got = warp::square_to_uniform_disk_concentric(Vec2::new(x, y));
            prop_assert_eq!((got.x.to_bits(), got.y.to_bits()), (expected.x.to_bits(), expected.y.to_bits()));
        }
    }
}
