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

/// (sin x, cos x) for |x| <= pi/4, within one ulp (checked against f64 by
/// `sin_cos_quarter_is_within_an_ulp`): the polynomials of Cephes's `sinf` and `cosf`
/// for that interval, inlined, without a range check. libm's `sin_cos` is an out-of-line
/// call that handles any angle (it tests the range and works in double); the concentric
/// disk map's angle never leaves this interval, and that call was 2% of a Cornell box
/// render.
#[inline]
pub fn sin_cos_quarter(x: f32) -> (f32, f32) {
    let z = x * x;
    let s = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * x + x;
    let c = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    (s, c)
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
        // Wide (|r1| > |r2|): r = r1, phi = pi/4 r2/r1; else r = r2, phi = pi/2 - pi/4 r1/r2,
        // whose cosine and sine are the sine and cosine of q = pi/4 r1/r2: so the angle
        // stays within pi/4 either way. Written as selects, not branches: which one holds
        // is a coin toss per sample.
        let wide = r1 * r1 > r2 * r2;
        let (r, other) = std::hint::select_unpredictable(wide, (r1, r2), (r2, r1));
        let q = (PI / 4.0) * (other / r);
        let (sq, cq) = sin_cos_quarter(q);
        let (c, s) = std::hint::select_unpredictable(wide, (cq, sq), (sq, cq));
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

    /// How many f32 steps `got` lies from the f64 value `exact` rounded to f32.
    fn ulps(got: f32, exact: f64) -> u32 {
        let ordered = |v: f32| {
            let b = v.to_bits() as i32;
            if b < 0 {
                i32::MIN - b
            } else {
                b
            }
        };
        ordered(got).abs_diff(ordered(exact as f32))
    }

    /// A million evenly spaced angles across [-pi/4, pi/4] (the ends and zero
    /// included) and tiny ones: sine and cosine within one ulp of the f64 values, as
    /// libm's are. (A sine coefficient off in its second digit is 47 ulps out.)
    #[test]
    fn sin_cos_quarter_is_within_an_ulp() {
        let quarter = std::f32::consts::FRAC_PI_4;
        let n = 1 << 20;
        let sweep = (0..=n).map(|i| -quarter + 2.0 * quarter * (i as f32 / n as f32));
        let tiny = [0.0, -0.0, f32::MIN_POSITIVE, 1e-30, -1e-20, 3e-4, -quarter, quarter];
        let (mut worst_sin, mut worst_cos) = (0, 0);
        for x in sweep.chain(tiny) {
            let (s, c) = sin_cos_quarter(x);
            worst_sin = worst_sin.max(ulps(s, (x as f64).sin()));
            worst_cos = worst_cos.max(ulps(c, (x as f64).cos()));
        }
        assert!(worst_sin <= 1 && worst_cos <= 1, "sine {worst_sin} ulps, cosine {worst_cos} ulps");
    }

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
                let (r, c, s) = if r1 * r1 > r2 * r2 {
                    let (s, c) = sin_cos_quarter((PI / 4.0) * (r2 / r1));
                    (r1, c, s)
                } else {
                    // cos and sin of pi/2 - q.
                    let (s, c) = sin_cos_quarter((PI / 4.0) * (r1 / r2));
                    (r2, s, c)
                };
                Vec2::new(r * c, r * s)
            };
            let got = warp::square_to_uniform_disk_concentric(Vec2::new(x, y));
            prop_assert_eq!((got.x.to_bits(), got.y.to_bits()), (expected.x.to_bits(), expected.y.to_bits()));
            // And it is Shirley and Chiu's map, worked out in f64, to f32 precision.
            let (r1, r2) = (r1 as f64, r2 as f64);
            let (r, phi) = if r1 * r1 > r2 * r2 {
                (r1, std::f64::consts::FRAC_PI_4 * (r2 / r1))
            } else {
                (r2, std::f64::consts::FRAC_PI_2 - std::f64::consts::FRAC_PI_4 * (r1 / r2))
            };
            let exact = if r == 0.0 { (0.0, 0.0) } else { (r * phi.cos(), r * phi.sin()) };
            prop_assert!((got.x as f64 - exact.0).abs() < 4e-7 && (got.y as f64 - exact.1).abs() < 4e-7, "{got:?} against {exact:?}");
        }
    }
}
