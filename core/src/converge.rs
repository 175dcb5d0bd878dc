//! Error against time: the measurements behind `kestrel converge`.
//!
//! The error is the relative MSE of luminance used everywhere in kestrel (see
//! [`crate::adaptive`]): per pixel `(y - y_ref)^2 / (y_ref^2 + eps)`, `eps = (0.1 x the
//! reference's mean luminance)^2`, averaged over the image or over a region. When the
//! reference's own per-pixel variance is known (a reference kestrel rendered itself),
//! its expected contribution is subtracted, so that the figure estimates the error
//! against the true image rather than against a noisy stand-in.

use crate::adaptive::{eps_for_mean, pixel_variance, rel_mse_of};
use crate::film::{luminance, Block, Rect};
use crate::imageio::RgbImage;
use crate::scene::Scene;

/// A named set of image pixels (indices `y * width + x`).
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    pub name: String,
    pub pixels: Vec<u32>,
}

/// The pixels whose centre ray first hits the shape with each of these ids.
pub fn regions_from_shapes(scene: &Scene, ids: &[String]) -> Result<Vec<Region>, String> {
    let mask = scene.shape_mask();
    ids.iter()
        .map(|id| {
            let shapes: Vec<u32> = (0..scene.geometry.shapes.len() as u32)
                .filter(|&s| scene.geometry.shapes[s as usize].id.as_deref() == Some(id.as_str()))
                .collect();
            if shapes.is_empty() {
                return Err(format!("region '{id}': the scene has no shape with that id"));
            }
            let pixels: Vec<u32> =
                (0..mask.len() as u32).filter(|&i| mask[i as usize].is_some_and(|s| shapes.contains(&s))).collect();
            if pixels.is_empty() {
                return Err(format!("region '{id}': the shape covers no pixel centre"));
            }
            Ok(Region { name: id.clone(), pixels })
        })
        .collect()
}

/// Shapes with an id that cover at least one pixel centre, in scene order.
pub fn named_shapes(scene: &Scene) -> Vec<String> {
    let mask = scene.shape_mask();
    let mut out: Vec<String> = Vec::new();
    for (i, s) in scene.geometry.shapes.iter().enumerate() {
        if let Some(id) = &s.id {
            if !out.contains(id) && mask.contains(&Some(i as u32)) {
                out.push(id.clone());
            }
        }
    }
    out
}

/// A rectangle of the image as a region; it must lie inside the image.
pub fn region_from_rect(name: &str, r: Rect, width: u32, height: u32) -> Result<Region, String> {
    if r.w == 0 || r.h == 0 || r.x0 + r.w > width || r.y0 + r.h > height {
        return Err(format!(
            "region '{name}': {}x{} at ({}, {}) is not inside the {width}x{height} image",
            r.w, r.h, r.x0, r.y0
        ));
    }
    let pixels = (r.y0..r.y0 + r.h).flat_map(|y| (r.x0..r.x0 + r.w).map(move |x| y * width + x)).collect();
    Ok(Region { name: name.to_string(), pixels })
}

/// The image errors are measured against: luminance per pixel, and the variance of
/// each pixel's value when known.
pub struct Reference {
    pub luminance: Vec<f64>,
    pub variance: Option<Vec<f64>>,
    pub eps: f64,
}

impl Reference {
    pub fn from_image(img: &RgbImage) -> Result<Self, String> {
        let luminance: Vec<f64> = img.data.iter().map(|&c| luminance(c)).collect();
        if luminance.iter().any(|l| !l.is_finite()) {
            return Err("the reference has NaN or infinite pixels".into());
        }
        let eps = eps_for_mean(luminance.iter().sum::<f64>() / luminance.len().max(1) as f64);
        Ok(Reference { luminance, variance: None, eps })
    }

    /// A reference rendered by kestrel: its moments give its variance.
    pub fn from_block(block: &Block, factor: f64) -> Result<Self, String> {
        let mut r = Self::from_image(&block.develop())?;
        r.variance = Some(block.data.iter().map(|p| pixel_variance(p, factor).unwrap_or(0.0)).collect());
        Ok(r)
    }
}

/// One point of a convergence curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Measure {
    /// Relative MSE against the reference, less the reference's own expected share.
    pub rel_mse: f64,
    /// Without that correction.
    pub rel_mse_raw: f64,
    /// What the renderer estimates from its own moments, without the reference.
    pub estimated: f64,
    /// `rel_mse` over each region.
    pub regions: Vec<f64>,
}

/// Measure a render (its block, with moments) against the reference.
pub fn measure(block: &Block, factor: f64, reference: &Reference, regions: &[Region]) -> Measure {
    let img = block.develop();
    let n = img.data.len();
    assert_eq!(n, reference.luminance.len(), "render and reference differ in size");
    let mut raw = vec![0.0; n];
    let mut corrected = vec![0.0; n];
    let mut estimated = 0.0;
    for i in 0..n {
        let (y, r) = (luminance(img.data[i]), reference.luminance[i]);
        let e = (y - r) * (y - r);
        let ref_var = reference.variance.as_ref().map_or(0.0, |v| v[i]);
        raw[i] = rel_mse_of(e, r, reference.eps);
        corrected[i] = rel_mse_of(e - ref_var, r, reference.eps);
        estimated += pixel_variance(&block.data[i], factor).map_or(f64::INFINITY, |v| rel_mse_of(v, y, reference.eps));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    Measure {
        rel_mse: mean(&corrected),
        rel_mse_raw: mean(&raw),
        estimated: estimated / n.max(1) as f64,
        regions: regions
            .iter()
            .map(|g| g.pixels.iter().map(|&p| corrected[p as usize]).sum::<f64>() / g.pixels.len().max(1) as f64)
            .collect(),
    }
}

/// Seconds at which a curve of (seconds, error) points first reaches `target`,
/// interpolated linearly in log-log between the points around the crossing. None if
/// it never does.
pub fn time_to_reach(points: &[(f64, f64)], target: f64) -> Option<f64> {
    let first = points.first()?;
    if first.1 <= target {
        return Some(first.0);
    }
    for w in points.windows(2) {
        let ((t0, e0), (t1, e1)) = (w[0], w[1]);
        if e0 > target && e1 <= target {
            if e1 <= 0.0 || t0 <= 0.0 {
                return Some(t1);
            }
            let f = (target.ln() - e0.ln()) / (e1.ln() - e0.ln());
            return Some((t0.ln() + f * (t1.ln() - t0.ln())).exp());
        }
    }
    None
}

/// One curve: an integrator with a sampler, measured at increasing spp.
#[derive(Debug, Clone)]
pub struct Curve {
    pub integrator: String,
    pub sampler: String,
    /// (spp, cumulative render seconds, measure)
    pub points: Vec<(u64, f64, Measure)>,
}

impl Curve {
    pub fn label(&self) -> String {
        format!("{} / {}", self.integrator, self.sampler)
    }
    pub fn error_over_time(&self) -> Vec<(f64, f64)> {
        self.points.iter().map(|(_, t, m)| (*t, m.rel_mse)).collect()
    }
}

/// The CSV: one row per curve point, one column per region.
pub fn to_csv(curves: &[Curve], regions: &[Region]) -> String {
    let mut s = String::from("integrator,sampler,spp,seconds,rel_mse,rel_mse_raw,estimated_rel_mse");
    for r in regions {
        s += &format!(",rel_mse_{}", r.name.replace([',', '"', '\n'], "_"));
    }
    s.push('\n');
    for c in curves {
        for (spp, t, m) in &c.points {
            s += &format!(
                "{},{},{spp},{t:.6},{:.6e},{:.6e},{:.6e}",
                c.integrator, c.sampler, m.rel_mse, m.rel_mse_raw, m.estimated
            );
            for v in &m.regions {
                s += &format!(",{v:.6e}");
            }
            s.push('\n');
        }
    }
    s
}

fn fmt_time(t: Option<f64>) -> String {
    match t {
        Some(t) if t < 10.0 => format!("{t:.2} s"),
        Some(t) => format!("{t:.1} s"),
        None => "not reached".into(),
    }
}

/// The markdown: the time to reach each target error per curve, then every point.
pub fn to_markdown(title: &str, curves: &[Curve], regions: &[Region], targets: &[f64]) -> String {
    let mut s = format!("## {title}\n\n| integrator | sampler |");
    for t in targets {
        s += &format!(" time to relMSE {t:.0e} |");
    }
    s += "\n|---|---|";
    s += &"---|".repeat(targets.len());
    s.push('\n');
    for c in curves {
        s += &format!("| {} | {} |", c.integrator, c.sampler);
        for &t in targets {
            s += &format!(" {} |", fmt_time(time_to_reach(&c.error_over_time(), t)));
        }
        s.push('\n');
    }
    s += "\n| integrator | sampler | spp | seconds | relMSE | estimated |";
    for r in regions {
        s += &format!(" {} |", r.name);
    }
    s += "\n|---|---|---:|---:|---:|---:|";
    s += &"---:|".repeat(regions.len());
    s.push('\n');
    for c in curves {
        for (spp, t, m) in &c.points {
            s += &format!(
                "| {} | {} | {spp} | {t:.3} | {:.3e} | {:.3e} |",
                c.integrator, c.sampler, m.rel_mse, m.estimated
            );
            for v in &m.regions {
                s += &format!(" {v:.3e} |");
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_is_interpolated_in_log_log() {
        // Error 1/t: reaches 0.25 at t = 4, between the points at 2 and 8.
        let pts = [(1.0, 1.0), (2.0, 0.5), (8.0, 0.125)];
        assert!((time_to_reach(&pts, 0.25).unwrap() - 4.0).abs() < 1e-9);
        assert_eq!(time_to_reach(&pts, 2.0), Some(1.0));
        assert_eq!(time_to_reach(&pts, 0.01), None);
        assert_eq!(time_to_reach(&[], 0.1), None);
    }

    #[test]
    fn measure_matches_a_hand_computed_error() {
        let rect = Rect { x0: 0, y0: 0, w: 2, h: 1 };
        let mut b = Block::new(rect);
        let f = crate::film::Filter::box_filter();
        b.splat(&f, crate::math::Vec2::new(0.5, 0.5), crate::math::Spectrum::splat(1.5));
        b.splat(&f, crate::math::Vec2::new(1.5, 0.5), crate::math::Spectrum::splat(1.0));
        let mut img = RgbImage::new(2, 1);
        img.data = vec![crate::math::Spectrum::splat(1.0); 2];
        let reference = Reference::from_image(&img).unwrap();
        let eps = (0.1f64).powi(2);
        let regions = [region_from_rect("left", Rect { x0: 0, y0: 0, w: 1, h: 1 }, 2, 1).unwrap()];
        let m = measure(&b, 1.0, &reference, &regions);
        let left = 0.25 / (1.0 + eps);
        assert!((m.rel_mse - left / 2.0).abs() < 1e-6, "{m:?}");
        assert!((m.regions[0] - left).abs() < 1e-6);
        // One sample per pixel: no variance estimate, infinitely uncertain.
        assert!(m.estimated.is_infinite());
        assert!(region_from_rect("out", Rect { x0: 1, y0: 0, w: 2, h: 1 }, 2, 1).is_err());
    }

    #[test]
    fn outputs_have_a_row_per_point() {
        let m = Measure { rel_mse: 0.01, rel_mse_raw: 0.011, estimated: 0.009, regions: vec![0.02] };
        let c = Curve {
            integrator: "path".into(),
            sampler: "sobol".into(),
            points: vec![(1, 0.5, m.clone()), (4, 2.0, Measure { rel_mse: 0.001, ..m })],
        };
        let regions = [Region { name: "plate".into(), pixels: vec![0] }];
        let csv = to_csv(std::slice::from_ref(&c), &regions);
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.starts_with("integrator,sampler,spp,seconds,rel_mse,rel_mse_raw,estimated_rel_mse,rel_mse_plate\n"));
        let md = to_markdown("t", &[c], &regions, &[1e-2, 1e-3]);
        assert!(md.contains("| path | sobol | 0.50 s | 2.00 s |"), "{md}");
    }
}
