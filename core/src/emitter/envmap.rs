//! An environment map: radiance from every direction, read from a latitude-longitude
//! image (OpenEXR, Radiance HDR, PNG, JPEG).
//!
//! ```xml
//! <emitter type="envmap">
//!     <string name="filename" value="sky.exr"/>
//!     <float name="scale" value="1"/>
//!     <transform name="to_world"> <rotate y="1" angle="90"/> </transform>
//! </emitter>
//! ```
//! Mitsuba's mapping: +y is up, u = atan2(x, -z) / 2pi, v = acos(y) / pi; texels are
//! the nodes of a bilinear patchwork (columns offset by half a texel and wrapping,
//! rows from pole to pole). Directions are importance-sampled from a piecewise-constant
//! distribution over the patches, weighted by luminance and sin(theta); it is built
//! only for scenes that have an environment map.

use super::LightSample;
use crate::imageio::RgbImage;
use crate::loader::Builder;
use crate::math::{luminance, Mat4, Spectrum, Vec2, Vec3, PI};
use crate::xml::props::Plugin;
use std::sync::Arc;

#[derive(Debug, Clone)]
pub struct Envmap {
    pub image: Arc<RgbImage>,
    pub scale: f32,
    pub to_world: Mat4,
    pub to_local: Mat4,
    /// Cumulative weights: rows (marginal) and, per row, columns (conditional).
    row_cdf: Vec<f64>,
    col_cdf: Vec<f64>,
    total: f64,
}

impl Envmap {
    pub fn new(image: Arc<RgbImage>, scale: f32, to_world: Mat4) -> Self {
        let (w, h) = (image.width, image.height);
        let lum = |x: usize, y: usize| luminance(image.get(x % w, y)).max(0.0) as f64;
        // Patch (i, j) spans nodes i..i+1 (wrapping) and rows j..j+1: h - 1 rows of w patches.
        let mut col_cdf = Vec::with_capacity(w * (h - 1));
        let mut row_cdf = Vec::with_capacity(h - 1);
        let mut acc_rows = 0.0;
        for j in 0..h - 1 {
            let sin_t = (PI as f64 * (j as f64 + 0.5) / (h - 1) as f64).sin();
            let mut acc = 0.0;
            for i in 0..w {
                acc += 0.25 * (lum(i, j) + lum(i + 1, j) + lum(i, j + 1) + lum(i + 1, j + 1)) * sin_t;
                col_cdf.push(acc);
            }
            acc_rows += acc;
            row_cdf.push(acc_rows);
        }
        Envmap { to_local: to_world.inverse(), image, scale, to_world, row_cdf, col_cdf, total: acc_rows }
    }

    fn width(&self) -> usize {
        self.image.width
    }

    /// Bilinear radiance at lat-long coordinates.
    fn eval_uv(&self, uv: Vec2) -> Spectrum {
        let (w, h) = (self.image.width, self.image.height);
        let mut u = uv.x - 0.5 / w as f32;
        u -= u.floor();
        let x = u * w as f32;
        let y = (uv.y.clamp(0.0, 1.0)) * (h - 1) as f32;
        let (xi, yi) = ((x as usize).min(w - 1), (y as usize).min(h - 2));
        let (fx, fy) = (x - xi as f32, y - yi as f32);
        let g = |i: usize, j: usize| self.image.get(i % w, j);
        let a = g(xi, yi) * (1.0 - fx) + g(xi + 1, yi) * fx;
        let b = g(xi, yi + 1) * (1.0 - fx) + g(xi + 1, yi + 1) * fx;
        (a * (1.0 - fy) + b * fy) * self.scale
    }

    fn dir_to_uv(local: Vec3) -> Vec2 {
        Vec2::new(local.x.atan2(-local.z) / (2.0 * PI), local.y.clamp(-1.0, 1.0).acos() / PI)
    }

    pub fn eval(&self, d: Vec3) -> Spectrum {
        let local = self.to_local.transform_vector3(d).normalize_or_zero();
        self.eval_uv(Self::dir_to_uv(local))
    }

    /// [`Self::eval`] and [`Self::pdf`] of one direction, mapped to the texels once.
    pub fn eval_and_pdf(&self, d: Vec3) -> (Spectrum, f32) {
        let local = self.to_local.transform_vector3(d).normalize_or_zero();
        let uv = Self::dir_to_uv(local);
        (self.eval_uv(uv), self.pdf_at(local, uv))
    }

    /// Density in (x, y) patch space times its Jacobian to solid angle.
    fn pdf_local(&self, local: Vec3) -> f32 {
        self.pdf_at(local, Self::dir_to_uv(local))
    }

    /// [`Self::pdf_local`] with the direction's lat-long coordinates `uv` known.
    fn pdf_at(&self, local: Vec3, uv: Vec2) -> f32 {
        if !(self.total > 0.0) {
            return 0.0;
        }
        let (w, h) = (self.image.width, self.image.height);
        let mut u = uv.x - 0.5 / w as f32;
        u -= u.floor();
        let (i, j) = (((u * w as f32) as usize).min(w - 1), ((uv.y * (h - 1) as f32) as usize).min(h - 2));
        let k = j * w + i;
        let weight = self.col_cdf[k] - if i == 0 { 0.0 } else { self.col_cdf[k - 1] };
        let sin_t = (local.x * local.x + local.z * local.z).sqrt();
        if sin_t <= 0.0 {
            return 0.0;
        }
        self.solid_angle_pdf(weight, sin_t as f64)
    }

    /// The density per solid angle of a direction in a texel of sampling weight
    /// `weight`, at sin theta `sin_t`: p(x, y) = weight / total over unit patches, and
    /// the Jacobian (x, y) -> (u, v) -> solid angle.
    fn solid_angle_pdf(&self, weight: f64, sin_t: f64) -> f32 {
        let (w, h) = (self.image.width, self.image.height);
        (weight / self.total * (w * (h - 1)) as f64 / (2.0 * PI as f64 * PI as f64 * sin_t)) as f32
    }

    pub fn pdf(&self, d: Vec3) -> f32 {
        self.pdf_local(self.to_local.transform_vector3(d).normalize_or_zero())
    }

    pub fn sample(&self, u: Vec2) -> Option<LightSample> {
        if !(self.total > 0.0) {
            return None;
        }
        let w = self.width();
        let h = self.image.height;
        let ty = u.y as f64 * self.total;
        let j = crate::math::count_at_most(&self.row_cdf, ty).min(h - 2);
        let row_lo = crate::math::sum_before(&self.row_cdf, j);
        let row_w = self.row_cdf[j] - row_lo;
        let fy = if row_w > 0.0 { ((ty - row_lo) / row_w).clamp(0.0, 1.0) } else { 0.5 };
        let cols = &self.col_cdf[j * w..(j + 1) * w];
        let tx = u.x as f64 * cols[w - 1];
        let i = crate::math::count_at_most(cols, tx).min(w - 1);
        let col_lo = crate::math::sum_before(cols, i);
        let col_w = cols[i] - col_lo;
        let fx = if col_w > 0.0 { ((tx - col_lo) / col_w).clamp(0.0, 1.0) } else { 0.5 };
        // Inside the patch the density is uniform: reuse the residuals of both picks.
        let x = (i as f64 + fx) / w as f64 + 0.5 / w as f64;
        let y = (j as f64 + fy) / (h - 1) as f64;
        let (theta, phi) = (y * PI as f64, x * 2.0 * PI as f64);
        let (sin_t, cos_t) = theta.sin_cos();
        let (sin_p, cos_p) = phi.sin_cos();
        let local = Vec3::new((sin_p * sin_t) as f32, cos_t as f32, (-cos_p * sin_t) as f32);
        // The picked texel's density and the radiance at the sampled (x, y), as Mitsuba
        // does: what `pdf_local` and `eval` would find from the direction (up to
        // rounding at a texel's edge), without an atan2 and an acos to get back there.
        if !(sin_t > 0.0) {
            return None;
        }
        let pdf = self.solid_angle_pdf(col_w, sin_t);
        if !(pdf > 0.0) || !pdf.is_finite() {
            return None;
        }
        let wi = self.to_world.transform_vector3(local).normalize();
        let value = self.eval_uv(Vec2::new(x as f32, y as f32));
        Some(LightSample { p: wi, n: None, wi, dist: f32::INFINITY, value, pdf, delta: false })
    }
}

/// `type="envmap"`.
pub fn load<'a>(b: &mut Builder<'a>, p: &Plugin<'a>) -> crate::Result<super::Emitter> {
    let (path, bytes) = b.read_asset(p, "filename")?;
    let img = crate::imageio::decode(&bytes, &path, false).map_err(|e| e.within(p.loc()))?;
    if img.width < 2 || img.height < 3 {
        return Err(p.err("the environment map must be at least 2 x 3 pixels"));
    }
    if img.data.iter().any(|c| !c.is_finite() || c.min_element() < 0.0) {
        return Err(p.err(format!("{}: the environment map has negative or non-finite pixels", path.display())));
    }
    let scale = p.float_or("scale", 1.0)?;
    if !(scale >= 0.0) {
        return Err(p.err("scale must not be negative"));
    }
    let tw = p.transform("to_world")?.unwrap_or(crate::math::DMat4::IDENTITY);
    Ok(super::Emitter::Envmap(Box::new(Envmap::new(Arc::new(img), scale, tw.as_mat4()))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::SampleStream;

    fn test_map() -> Envmap {
        let (w, h) = (16, 9);
        let mut img = RgbImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let v = 0.1 + ((x * 7 + y * 3) % 5) as f32 + if x == 3 && y == 4 { 40.0 } else { 0.0 };
                img.data[y * w + x] = Spectrum::new(v, 0.5 * v, 0.2);
            }
        }
        Envmap::new(Arc::new(img), 2.0, Mat4::from_rotation_y(0.7))
    }

    /// Midpoint rule over the sphere, n bands in cos theta and 2n in phi.
    fn sphere_integral(n: usize, f: impl Fn(Vec3) -> f64) -> f64 {
        let mut total = 0.0f64;
        for i in 0..n {
            for j in 0..2 * n {
                let ct = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let phi = std::f64::consts::PI * (j as f64 + 0.5) / n as f64;
                let st = (1.0 - ct * ct).sqrt();
                let d = Vec3::new((st * phi.cos()) as f32, ct as f32, (st * phi.sin()) as f32);
                total += f(d) * (2.0 / n as f64) * (std::f64::consts::PI / n as f64);
            }
        }
        total
    }

    /// The sampling pdf integrates to 1 over the sphere and matches the pdf of samples.
    #[test]
    fn pdf_is_normalised_and_consistent() {
        let e = test_map();
        let total = sphere_integral(400, |d| e.pdf(d) as f64);
        assert!((total - 1.0).abs() < 0.01, "{total}");
        for k in 0..2000 {
            let mut s = SampleStream::new(1, 0, k);
            let ls = e.sample(s.next_2d()).unwrap();
            let p = e.pdf(ls.wi);
            assert!((p - ls.pdf).abs() <= 1e-3 * p.max(ls.pdf), "{p} vs {}", ls.pdf);
            assert!((e.eval(ls.wi) - ls.value).abs().max_element() <= 1e-3 * ls.value.max_element());
            assert_eq!(e.eval_and_pdf(ls.wi), (e.eval(ls.wi), p));
        }
    }

    /// Importance sampling is unbiased: E[L / pdf] = the integral of L over the sphere.
    #[test]
    fn sampled_estimate_matches_quadrature() {
        let e = test_map();
        let quad = sphere_integral(300, |d| e.eval(d).x as f64);
        let m = 200_000;
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for k in 0..m {
            let mut s = SampleStream::new(2, 0, k);
            let ls = e.sample(s.next_2d()).unwrap();
            let v = ls.value.x as f64 / ls.pdf as f64;
            s1 += v;
            s2 += v * v;
        }
        let mean = s1 / m as f64;
        let se = ((s2 / m as f64 - mean * mean) / m as f64).sqrt();
        assert!((mean - quad).abs() < 4.0 * se + 2e-3 * quad, "{mean} +- {se} vs {quad}");
    }
}
