//! Picking one light among several: by estimated power or uniformly.
//!
//! `path` picks its one area light this way (every point light gets a shadow ray of its
//! own, as the integrator spec says); `guided` picks one light among all its point,
//! spot, directional, projector and area lights, so a vertex costs one shadow ray
//! however many lights the scene has.

use super::Emitter;
use crate::scene::LightSelection;

/// Selection over a set of emitters. The probabilities are the steps of the cdf, so
/// they are exactly what [`LightPicker::pick`] does.
#[derive(Debug, Clone, Default)]
pub struct LightPicker {
    /// Indices into the scene's emitters.
    pub lights: Vec<u32>,
    /// Cumulative probabilities of `lights` (one more entry, from 0 to 1).
    pub cdf: Vec<f32>,
    /// The probability of each emitter of the scene (0 for those not in `lights`).
    pub prob: Vec<f32>,
}

impl LightPicker {
    /// `lights` (of `emitter_count`) picked in proportion to `power` under `rule`, a
    /// tenth of the probability spread evenly so that no light starves (a dim lamp next
    /// to a surface); evenly if `rule` is uniform or the powers are unusable.
    pub fn new(emitter_count: usize, lights: Vec<u32>, power: impl Fn(u32) -> f64, rule: LightSelection) -> Self {
        let n = lights.len();
        let power: Vec<f64> = lights.iter().map(|&e| power(e)).collect();
        let total: f64 = power.iter().sum();
        let usable = power.iter().all(|p| p.is_finite() && *p >= 0.0) && total.is_finite() && total > 0.0;
        let by_power = rule == LightSelection::Power && usable;
        let mut cdf = Vec::with_capacity(n + 1);
        let mut acc = 0.0f64;
        cdf.push(0.0f32);
        for p in &power {
            acc += if by_power { 0.9 * p / total + 0.1 / n as f64 } else { 1.0 / n as f64 };
            cdf.push(acc as f32);
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        let mut prob = vec![0.0f32; emitter_count];
        for (k, &e) in lights.iter().enumerate() {
            prob[e as usize] = cdf[k + 1] - cdf[k];
        }
        LightPicker { lights, cdf, prob }
    }

    /// The light `u` in [0, 1) picks and its probability (None if there is none).
    #[inline]
    pub fn pick(&self, u: f32) -> Option<(u32, f32)> {
        let n = self.lights.len();
        if n == 0 {
            return None;
        }
        let k = (self.cdf.partition_point(|&c| c <= u).max(1) - 1).min(n - 1);
        let e = self.lights[k];
        Some((e, self.prob[e as usize]))
    }
}

impl Emitter {
    /// Estimated power (W, up to a common factor) for picking among lights of any kind:
    /// `area` gives a shape's surface area, `radius` the scene's bounding radius (what a
    /// directional light falls on). Environments are not picked among lights: 0.
    pub fn estimated_power(&self, area: impl Fn(u32) -> f32, radius: f32) -> f64 {
        use std::f64::consts::PI;
        let mean = |s: crate::math::Spectrum| (s.x as f64 + s.y as f64 + s.z as f64) / 3.0;
        match self {
            Emitter::Area(a) => PI * area(a.shape) as f64 * mean(a.radiance),
            Emitter::Point(p) => 4.0 * PI * mean(p.intensity),
            Emitter::Spot(s) => {
                // The cone out to the middle of its falloff.
                let cos = 0.5 * (s.cos_cutoff as f64 + s.cos_beam as f64);
                let texture = s.texture.as_ref().map_or(1.0, |t| t.mean() as f64);
                2.0 * PI * (1.0 - cos) * mean(s.intensity) * texture
            }
            Emitter::Directional(d) => PI * (radius as f64).powi(2) * mean(d.irradiance),
            Emitter::Projector(p) => {
                // Irradiance at unit distance over the frustum's unit-distance window.
                let (tx, ty) = (p.tan_half_x as f64, p.tan_half_x as f64 / p.aspect as f64);
                p.scale as f64 * p.irradiance.mean() as f64 * 4.0 * tx * ty
            }
            Emitter::Constant(_) | Emitter::Envmap(_) => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picking_follows_the_probabilities_it_reports() {
        let p = LightPicker::new(5, vec![1, 3, 4], |e| [0.0, 1.0, 0.0, 3.0, 0.0][e as usize], LightSelection::Power);
        // 0.9 by power (1:3:0) + 0.1 evenly.
        let want = [0.9 * 0.25 + 0.1 / 3.0, 0.9 * 0.75 + 0.1 / 3.0, 0.1 / 3.0];
        for (k, &e) in [1u32, 3, 4].iter().enumerate() {
            assert!((p.prob[e as usize] as f64 - want[k]).abs() < 1e-6, "{e}: {}", p.prob[e as usize]);
        }
        assert_eq!(p.prob[0] + p.prob[2], 0.0);
        let n = 100_000;
        let mut counts = [0u32; 5];
        for i in 0..n {
            let (e, prob) = p.pick((i as f32 + 0.5) / n as f32).unwrap();
            assert_eq!(prob, p.prob[e as usize]);
            counts[e as usize] += 1;
        }
        for e in [1usize, 3, 4] {
            assert!((counts[e] as f64 / n as f64 - p.prob[e] as f64).abs() < 1e-4, "{e}: {counts:?}");
        }
        // Unusable powers (NaN) or the uniform rule: even.
        for q in [
            LightPicker::new(3, vec![0, 2], |e| if e == 0 { f64::NAN } else { 1.0 }, LightSelection::Power),
            LightPicker::new(3, vec![0, 2], |e| e as f64, LightSelection::Uniform),
        ] {
            assert_eq!((q.prob[0], q.prob[1], q.prob[2]), (0.5, 0.0, 0.5));
        }
        assert!(LightPicker::new(2, vec![], |_| 1.0, LightSelection::Power).pick(0.3).is_none());
    }
}
