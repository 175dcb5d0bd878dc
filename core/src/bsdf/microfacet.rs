//! Microfacet distributions (Beckmann and GGX), with Mitsuba 3's formulas: the
//! normal distribution D, Smith's shadowing G1, and sampling of either D(m) cos(m) or
//! the distribution of normals visible from `wi` (Heitz and d'Eon 2014).

use crate::math::{safe_sqrt, Vec2, Vec3, PI};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MicrofacetType {
    Beckmann,
    Ggx,
}

#[derive(Debug, Clone, Copy)]
pub struct Microfacet {
    pub kind: MicrofacetType,
    pub alpha_u: f32,
    pub alpha_v: f32,
    pub sample_visible: bool,
}

/// A BSDF's microfacet parameters as the file gives them (`distribution`, `alpha` or
/// `alpha_u`/`alpha_v`, possibly textured, `sample_visible`); `at` makes the
/// distribution of one shading point.
#[derive(Debug, Clone)]
pub struct MicrofacetParams {
    pub kind: MicrofacetType,
    pub alpha_u: crate::texture::Texture,
    pub alpha_v: crate::texture::Texture,
    pub sample_visible: bool,
}

impl MicrofacetParams {
    #[inline]
    pub fn at(&self, ctx: &super::ShadingCtx) -> Microfacet {
        Microfacet::new(self.kind, self.alpha_u.eval_1(ctx), self.alpha_v.eval_1(ctx), self.sample_visible)
    }
}

/// Smallest roughness kept: below it D overflows f32 at the peak.
pub const MIN_ALPHA: f32 = 1e-4;

const INV_SQRT_PI: f64 = 0.564_189_583_547_756_3;

/// Inverse error function: Giles' single-precision approximation refined by one Newton
/// step on `libm::erf` (its error squared: ~1e-14), so that sampling and pdf agree.
fn erfinv(y: f64) -> f64 {
    let x = erfinv_approx(y);
    let d = 2.0 * INV_SQRT_PI * (-x * x).exp();
    if !(d > 0.0) {
        return x;
    }
    x - (libm::erf(x) - y) / d
}

/// Giles' single-precision approximation of the inverse error function (about 1e-7
/// relative), infinite at -1 and 1.
fn erfinv_approx(y: f64) -> f64 {
    if y <= -1.0 {
        return f64::NEG_INFINITY;
    }
    if y >= 1.0 {
        return f64::INFINITY;
    }
    let w = -((1.0 - y) * (1.0 + y)).ln();
    if w < 5.0 {
        let w = w - 2.5;
        let mut p = 2.810_226_36e-08;
        for c in [
            3.432_739_39e-07,
            -3.523_387_7e-06,
            -4.391_506_54e-06,
            0.000_218_580_87,
            -0.001_253_725_03,
            -0.004_177_681_64,
            0.246_640_727,
            1.501_409_41,
        ] {
            p = c + p * w;
        }
        p * y
    } else {
        let w = w.sqrt() - 3.0;
        let mut p = -0.000_200_214_257;
        for c in [
            0.000_100_950_558,
            0.001_349_343_22,
            -0.003_673_428_44,
            0.005_739_507_73,
            -0.007_622_461_3,
            0.009_438_870_47,
            1.001_674_06,
            2.832_976_82,
        ] {
            p = c + p * w;
        }
        p * y
    }
}

/// The slope `x` at which the CDF of visible Beckmann slopes along the incident plane,
/// for unit roughness and incidence `cos_i`, equals `u`:
/// F(x) = (1 + erf(x) + tan_i exp(-x^2) / sqrt(pi)) / (1 + erf(cot_i) + tan_i exp(-cot_i^2) / sqrt(pi))
/// on (-inf, cot_i], to 1e-10 in F. Halley's method on x itself from Mitsuba's fitted
/// first guess, kept inside a shrinking bracket (bisection where a step leaves it).
/// Each step costs one erfc and one exp; Newton on erf(x), as Mitsuba iterates, would
/// need an inverse error function at every step.
fn beckmann_slope_x(u: f64, cos_i: f64) -> f64 {
    let tan_i = (1.0 - cos_i * cos_i).max(0.0).sqrt() / cos_i;
    let cot_i = 1.0 / tan_i;
    let c = INV_SQRT_PI * tan_i;
    // cot_i >= 0, so 1 + erf(cot_i) keeps its digits.
    let maxval = libm::erf(cot_i);
    let norm = 1.0 / (1.0 + maxval + c * (-cot_i * cot_i).exp());
    // Mitsuba's fit of the CDF in erf space gives the first guess.
    let theta_i = cos_i.acos();
    let fit = 1.0 + theta_i * (-0.876 + theta_i * (0.4265 - 0.0594 * theta_i));
    let b = maxval - (1.0 + maxval) * (1.0 - u).powf(fit);
    // F is below 1e-300 under -26: the bracket's floor holds every u an f32 can be.
    let (mut lo, mut hi) = (-27.0f64, cot_i);
    let mut x = erfinv_approx(b).clamp(lo, hi);
    for _ in 0..100 {
        let e = (-x * x).exp();
        // 1 + erf(x) as erfc(-x), which keeps its digits where x is very negative.
        let value = norm * (libm::erfc(-x) + c * e) - u;
        if value.abs() < 1e-10 {
            break;
        }
        if value > 0.0 {
            hi = x;
        } else {
            lo = x;
        }
        // Halley's step (F' and F'' share exp(-x^2)): cubic, so two steps from the
        // fitted guess usually reach 1e-10 where Newton's took three.
        let k = norm * 2.0 * INV_SQRT_PI * e;
        let d1 = k * (1.0 - x * tan_i);
        let d2 = k * (-2.0 * x * (1.0 - x * tan_i) - tan_i);
        let next = x - 2.0 * value * d1 / (2.0 * d1 * d1 - value * d2);
        x = if next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        if hi - lo <= 1e-15 * hi.abs().max(1.0) {
            break;
        }
    }
    x
}

impl Microfacet {
    pub fn new(kind: MicrofacetType, alpha_u: f32, alpha_v: f32, sample_visible: bool) -> Self {
        Microfacet { kind, alpha_u: alpha_u.max(MIN_ALPHA), alpha_v: alpha_v.max(MIN_ALPHA), sample_visible }
    }

    /// D(m).
    pub fn eval(&self, m: Vec3) -> f32 {
        let ct = m.z;
        if ct <= 0.0 {
            return 0.0;
        }
        let ct2 = ct * ct;
        let (ax, ay) = (m.x / self.alpha_u, m.y / self.alpha_v);
        let result = match self.kind {
            MicrofacetType::Beckmann => {
                (-(ax * ax + ay * ay) / ct2).exp() / (PI * self.alpha_u * self.alpha_v * ct2 * ct2)
            }
            MicrofacetType::Ggx => {
                let t = ax * ax + ay * ay + m.z * m.z;
                1.0 / (PI * self.alpha_u * self.alpha_v * t * t)
            }
        };
        // As Mitsuba: drop values whose projected density underflows.
        if result * ct > 1e-20 && result.is_finite() {
            result
        } else {
            0.0
        }
    }

    /// Smith's G1 for direction `v` and microfacet `m`.
    pub fn smith_g1(&self, v: Vec3, m: Vec3) -> f32 {
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let xy2 = (self.alpha_u * v.x).powi(2) + (self.alpha_v * v.y).powi(2);
        if xy2 == 0.0 {
            return 1.0;
        }
        let tan2 = xy2 / (v.z * v.z);
        match self.kind {
            MicrofacetType::Beckmann => {
                let a = 1.0 / tan2.sqrt();
                if a >= 1.6 {
                    1.0
                } else {
                    let a2 = a * a;
                    (3.535 * a + 2.181 * a2) / (1.0 + 2.276 * a + 2.577 * a2)
                }
            }
            MicrofacetType::Ggx => 2.0 / (1.0 + (1.0 + tan2).sqrt()),
        }
    }

    pub fn g(&self, wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
        self.smith_g1(wi, m) * self.smith_g1(wo, m)
    }

    /// Density of the microfacet normals `sample` produces (wi in the upper hemisphere).
    pub fn pdf(&self, wi: Vec3, m: Vec3) -> f32 {
        if self.sample_visible {
            if wi.z <= 0.0 {
                return 0.0;
            }
            self.eval(m) * self.smith_g1(wi, m) * wi.dot(m).abs() / wi.z
        } else {
            self.eval(m) * m.z.max(0.0)
        }
    }

    /// A microfacet normal and its density.
    pub fn sample(&self, wi: Vec3, u: Vec2) -> (Vec3, f32) {
        let m = if self.sample_visible { self.sample_visible_normal(wi, u) } else { self.sample_all_normals(u) };
        (m, self.pdf(wi, m))
    }

    fn sample_all_normals(&self, u: Vec2) -> Vec3 {
        let (phi, alpha2) = if self.alpha_u == self.alpha_v {
            (2.0 * PI * u.y, self.alpha_u * self.alpha_u)
        } else {
            let ratio = self.alpha_v / self.alpha_u;
            let mut phi = (ratio * (2.0 * PI * u.y + 0.5 * PI).tan()).atan();
            phi += PI * (2.0 * u.y + 0.5).floor();
            let (s, c) = phi.sin_cos();
            (phi, 1.0 / ((c / self.alpha_u).powi(2) + (s / self.alpha_v).powi(2)))
        };
        let tan2 = match self.kind {
            MicrofacetType::Beckmann => -alpha2 * (1.0 - u.x).ln(),
            MicrofacetType::Ggx => alpha2 * u.x / (1.0 - u.x),
        };
        let ct = 1.0 / (1.0 + tan2).sqrt();
        let st = safe_sqrt(1.0 - ct * ct);
        let (s, c) = phi.sin_cos();
        Vec3::new(st * c, st * s, ct)
    }

    fn sample_visible_normal(&self, wi: Vec3, u: Vec2) -> Vec3 {
        // Stretch wi to the unit-roughness configuration.
        let wi_s = Vec3::new(self.alpha_u * wi.x, self.alpha_v * wi.y, wi.z).normalize();
        let sin_t = safe_sqrt(1.0 - wi_s.z * wi_s.z);
        let (sin_phi, cos_phi) = if sin_t > 0.0 { (wi_s.y / sin_t, wi_s.x / sin_t) } else { (0.0, 1.0) };
        let slope = self.sample_visible_11(wi_s.z, u);
        // Rotate back and unstretch.
        let sx = (cos_phi * slope.x - sin_phi * slope.y) * self.alpha_u;
        let sy = (sin_phi * slope.x + cos_phi * slope.y) * self.alpha_v;
        Vec3::new(-sx, -sy, 1.0).normalize()
    }

    /// Slopes of visible normals for unit roughness, incident cosine `cos_i`.
    fn sample_visible_11(&self, cos_i: f32, u: Vec2) -> Vec2 {
        match self.kind {
            MicrofacetType::Ggx => {
                let p = crate::math::warp::square_to_uniform_disk_concentric(u);
                let s = 0.5 * (1.0 + cos_i);
                let py = (1.0 - s) * safe_sqrt(1.0 - p.x * p.x) + s * p.y;
                let (x, y) = (p.x, py);
                let z = safe_sqrt(1.0 - x * x - y * y);
                let sin_i = safe_sqrt(1.0 - cos_i * cos_i);
                let norm = 1.0 / (sin_i * y + cos_i * z);
                Vec2::new((cos_i * y - sin_i * z) * norm, x * norm)
            }
            MicrofacetType::Beckmann => {
                let (ux, uy) = (u.x as f64, u.y as f64);
                let ci = (cos_i as f64).clamp(1e-7, 1.0);
                if ci > 0.99999 {
                    // Normal incidence: the slope distribution is a 2D gaussian.
                    let r = (-(1.0 - ux).ln()).max(0.0).sqrt();
                    let phi = 2.0 * std::f64::consts::PI * uy;
                    return Vec2::new((r * phi.cos()) as f32, (r * phi.sin()) as f32);
                }
                let sx = beckmann_slope_x(ux, ci);
                let sy = erfinv(2.0 * uy - 1.0);
                Vec2::new(sx as f32, sy as f32)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erfinv_inverts_erf() {
        for y in [-0.999999, -0.9, -0.3, 0.0, 1e-9, 0.2, 0.77, 0.99999, 1.0 - 1e-12] {
            assert!((libm::erf(erfinv(y)) - y).abs() < 1e-12, "{y}");
        }
        // Against bisection on erf, over the range a sample number maps to.
        for i in 1..2000 {
            let y = -1.0 + i as f64 / 1000.0;
            let (mut lo, mut hi) = (-6.0f64, 6.0f64);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if libm::erf(mid) < y {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let x = erfinv(y);
            assert!((x - lo).abs() <= 1e-12 * lo.abs().max(1.0), "{y}: {x} against {lo}");
        }
    }

    /// The sampled slope inverts the CDF of visible slopes, from grazing to nearly
    /// normal incidence and out to the ends of the unit interval, and grows with u.
    #[test]
    fn beckmann_slope_inverts_its_cdf() {
        let cdf = |x: f64, tan_i: f64, cot_i: f64| {
            let c = INV_SQRT_PI * tan_i;
            let g = |x: f64| libm::erfc(-x) + c * (-x * x).exp();
            g(x) / g(cot_i)
        };
        let mut us: Vec<f64> = vec![0.0, 1e-30, 1e-12, 1e-6, (1.0 - f32::EPSILON / 2.0) as f64, 1.0 - 1e-7];
        us.extend((1..200).map(|i| i as f64 / 200.0));
        us.sort_by(f64::total_cmp);
        for cos_i in [1e-7, 1e-4, 0.02, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99, 0.99998] {
            let tan_i = (1.0f64 - cos_i * cos_i).sqrt() / cos_i;
            let cot_i = 1.0 / tan_i;
            let mut last = f64::NEG_INFINITY;
            for &u in &us {
                let x = beckmann_slope_x(u, cos_i);
                assert!(x.is_finite() && x <= cot_i, "cos {cos_i} u {u}: {x}");
                let err = (cdf(x, tan_i, cot_i) - u).abs();
                assert!(err < 1e-9, "cos {cos_i} u {u}: x {x}, F(x) off by {err}");
                assert!(x >= last, "cos {cos_i} u {u}: {x} below {last}");
                last = x;
            }
        }
    }

    /// The projected area of microfacets is the macro surface: int D(m) cos(m) dm = 1.
    #[test]
    fn distributions_are_normalised() {
        for kind in [MicrofacetType::Beckmann, MicrofacetType::Ggx] {
            for (au, av) in [(0.1, 0.1), (0.5, 0.5), (0.2, 0.6), (1.0, 1.0)] {
                let d = Microfacet::new(kind, au, av, true);
                let n = 800;
                let mut sum = 0.0f64;
                // Integrate over the hemisphere in (cos theta, phi), denser near the pole.
                for i in 0..n {
                    let t = (i as f64 + 0.5) / n as f64;
                    let ct = 1.0 - t * t;
                    let dct = 2.0 * t / n as f64;
                    for j in 0..n {
                        let phi = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / n as f64;
                        let st = (1.0 - ct * ct).sqrt();
                        let m = Vec3::new((st * phi.cos()) as f32, (st * phi.sin()) as f32, ct as f32);
                        sum += d.eval(m) as f64 * ct * dct * 2.0 * std::f64::consts::PI / n as f64;
                    }
                }
                assert!((sum - 1.0).abs() < 5e-3, "{kind:?} {au} {av}: {sum}");
            }
        }
    }
}
