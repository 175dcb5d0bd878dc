//! Noise-aware comparison of two renders of the same expectation.
//!
//! Each image comes as a mean and a per-pixel variance of that mean (from several
//! independent runs). Two tests must pass:
//! - per pixel and channel, Welch's t statistic `(a - r) / sqrt(var_a + var_r)` with
//!   Welch-Satterthwaite degrees of freedom; the family of all pixels is held to a
//!   false-alarm rate `alpha` by the Sidak correction, alpha' = 1 - (1 - alpha)^(1/N).
//! - over the whole image, per channel, the summed difference against its standard
//!   error (inflated by the filter footprint, since splats correlate neighbours), so
//!   that a small bias spread over many pixels cannot hide below per-pixel noise.

use crate::imageio::RgbImage;
use crate::math::Spectrum;
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Mean and variance of the mean of independent renders, per pixel and channel.
pub fn mean_and_variance(runs: &[RgbImage]) -> (RgbImage, RgbImage) {
    let k = runs.len();
    assert!(k >= 2, "need at least two runs for a variance");
    let (w, h) = (runs[0].width, runs[0].height);
    let mut mean = RgbImage::new(w, h);
    let mut var = RgbImage::new(w, h);
    for i in 0..w * h {
        let m = runs.iter().map(|r| r.data[i].as_dvec3()).sum::<glam::DVec3>() / k as f64;
        let ss = runs.iter().map(|r| (r.data[i].as_dvec3() - m).powf(2.0)).sum::<glam::DVec3>();
        mean.data[i] = m.as_vec3();
        var.data[i] = (ss / ((k - 1) as f64 * k as f64)).as_vec3();
    }
    (mean, var)
}

#[derive(Debug, Clone)]
pub struct Comparison {
    pub pixels_failed: usize,
    pub tests: usize,
    /// Smallest per-pixel p-value and where (x, y, channel).
    pub min_p: f64,
    pub worst: (usize, usize, usize),
    /// At the worst pixel: A, its variance, R, its variance.
    pub worst_values: [f64; 4],
    pub per_test_alpha: f64,
    /// Global z per channel (image-wide mean difference over its standard error).
    pub global_z: [f64; 3],
    /// Mean of A over mean of R, per channel.
    pub mean_ratio: [f64; 3],
    pub global_z_limit: f64,
}

impl Comparison {
    pub fn passed(&self) -> bool {
        self.pixels_failed == 0 && self.global_z.iter().all(|z| z.abs() <= self.global_z_limit)
    }
}

impl std::fmt::Display for Comparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} of {} pixel tests failed (per-test alpha {:.2e}, min p {:.2e} at {:?}: {:.4e} +- {:.2e} vs {:.4e} +- {:.2e}); global z {:.2?} (limit {}), mean ratio {:.4?}",
            if self.passed() { "PASS" } else { "FAIL" },
            self.pixels_failed,
            self.tests,
            self.per_test_alpha,
            self.min_p,
            self.worst,
            self.worst_values[0],
            self.worst_values[1].sqrt(),
            self.worst_values[2],
            self.worst_values[3].sqrt(),
            self.global_z,
            self.global_z_limit,
            self.mean_ratio
        )
    }
}

/// Compare A (mean, variance of mean, number of runs) with R (likewise).
/// `footprint`: how many pixels one sample's splat touches (9 for a tent of radius 1).
pub fn compare(
    a: (&RgbImage, &RgbImage, usize),
    r: (&RgbImage, &RgbImage, usize),
    alpha: f64,
    footprint: f64,
) -> Comparison {
    let (am, av, ka) = a;
    let (rm, rv, kr) = r;
    assert_eq!((am.width, am.height), (rm.width, rm.height), "image sizes differ");
    let n = am.data.len() * 3;
    let per_test_alpha = 1.0 - (1.0 - alpha).powf(1.0 / n as f64);
    let scale = rm.data.iter().map(|p| p.as_dvec3().element_sum()).sum::<f64>() / n as f64;
    let mut failed = 0;
    let mut min_p = 1.0f64;
    let mut worst = (0, 0, 0);
    let mut worst_values = [0.0; 4];
    let mut sum_d = [0.0f64; 3];
    let mut sum_v = [0.0f64; 3];
    let mut sum_a = [0.0f64; 3];
    let mut sum_r = [0.0f64; 3];
    for i in 0..am.data.len() {
        for c in 0..3 {
            let (x, y) = (am.data[i][c] as f64, rm.data[i][c] as f64);
            // Float32 films leave rounding jitter of ~1e-6 relative even on noiseless
            // pixels, and near-black pixels beside bright ones keep dust of ~1e-20; a floor
            // of (2e-6 |value|)^2 + (1e-7 image mean)^2 keeps either from counting as bias.
            let floor = |v: f64| (2e-6 * v.abs()).powi(2) + (1e-7 * scale).powi(2);
            let (vx, vy) = (av.data[i][c].max(0.0) as f64 + floor(x), rv.data[i][c].max(0.0) as f64 + floor(y));
            sum_d[c] += x - y;
            sum_v[c] += vx + vy;
            sum_a[c] += x;
            sum_r[c] += y;
            let p = if !x.is_finite() {
                0.0
            } else {
                let t = (x - y).abs() / (vx + vy).sqrt();
                let dof_den = vx * vx / (ka.max(2) - 1) as f64 + vy * vy / (kr.max(2) - 1) as f64;
                let dof = if dof_den > 0.0 { ((vx + vy) * (vx + vy) / dof_den).max(1.0) } else { 1e6 };
                let dist = StudentsT::new(0.0, 1.0, dof).expect("valid t distribution");
                2.0 * dist.sf(t)
            };
            if p < min_p {
                min_p = p;
                worst = (i % am.width, i / am.width, c);
                worst_values = [x, vx, y, vy];
            }
            if p < per_test_alpha {
                failed += 1;
            }
        }
    }
    let mut global_z = [0.0; 3];
    let mut mean_ratio = [1.0; 3];
    for c in 0..3 {
        let se = (footprint * sum_v[c]).sqrt();
        global_z[c] = if se > 0.0 {
            sum_d[c] / se
        } else if sum_d[c] == 0.0 {
            0.0
        } else {
            f64::INFINITY
        };
        mean_ratio[c] = if sum_r[c] > 0.0 { sum_a[c] / sum_r[c] } else { 1.0 };
    }
    Comparison {
        pixels_failed: failed,
        tests: n,
        min_p,
        worst,
        worst_values,
        per_test_alpha,
        global_z,
        mean_ratio,
        global_z_limit: 4.5,
    }
}

/// A constant image, for closed-form references (variance zero).
pub fn constant_image(w: usize, h: usize, v: Spectrum) -> RgbImage {
    RgbImage { width: w, height: h, data: vec![v; w * h], alpha: None }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noisy(w: usize, h: usize, mean: f32, sigma: f32, seed: u64) -> RgbImage {
        let mut img = RgbImage::new(w, h);
        for (i, px) in img.data.iter_mut().enumerate() {
            let mut s = crate::sampler::SampleStream::new(seed, i as u64, 0);
            // Sum of 12 uniforms minus 6: close enough to a standard normal.
            let mut g = [0.0f32; 3];
            for v in g.iter_mut() {
                *v = (0..12).map(|_| s.next_1d()).sum::<f32>() - 6.0;
            }
            *px = Spectrum::new(mean + sigma * g[0], mean + sigma * g[1], mean + sigma * g[2]);
        }
        img
    }

    fn runs(mean: f32, seed: u64) -> (RgbImage, RgbImage) {
        let r: Vec<RgbImage> = (0..8).map(|k| noisy(32, 32, mean, 0.1, seed * 100 + k)).collect();
        mean_and_variance(&r)
    }

    #[test]
    fn same_expectation_passes_and_a_bias_fails() {
        let (am, av) = runs(1.0, 1);
        let (rm, rv) = runs(1.0, 2);
        let ok = compare((&am, &av, 8), (&rm, &rv, 8), 0.01, 1.0);
        assert!(ok.passed(), "{ok}");
        // A 2% bias is invisible per pixel (sigma of a mean is 3.5%) but not globally.
        let (bm, bv) = runs(1.02, 3);
        let bad = compare((&bm, &bv, 8), (&rm, &rv, 8), 0.01, 1.0);
        assert!(!bad.passed(), "{bad}");
        assert!(bad.global_z.iter().all(|z| *z > 4.5), "{bad}");
        // One broken pixel fails the per-pixel test.
        let mut cm = am.clone();
        cm.data[100] = Spectrum::splat(3.0);
        let one = compare((&cm, &av, 8), (&rm, &rv, 8), 0.01, 1.0);
        assert!(one.pixels_failed >= 1, "{one}");
    }
}
