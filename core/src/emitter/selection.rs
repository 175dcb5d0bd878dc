//! Picking one light among several: by estimated power or uniformly.
//!
//! `path` picks its one area light this way (every point light gets a shadow ray of its
//! own, as the integrator spec says); `guided` picks one light among all its point,
//! spot, directional, projector and area lights, so a vertex costs one shadow ray
//! however many lights the scene has. With up to [`LOCAL_MAX`] lights that choice is
//! made per vertex ([`LightPicker::pick_at`]), by each light's unoccluded reach there
//! (its strength over the squared distance, a spot's cone), so the lamp beside a
//! surface is picked there even when a brighter one lights the rest of the room.

use super::Emitter;
use crate::math::Vec3;
use crate::scene::LightSelection;

/// The most lights picked per vertex by their reach; more are picked by power alone
/// (a per-vertex weight for each would cost more than it saves).
pub const LOCAL_MAX: usize = 16;

/// How far a light reaches, for picking it at a vertex.
#[derive(Debug, Clone, Copy)]
pub struct LocalLight {
    /// Where it is: a point light's position, an area light's bounding sphere's centre.
    pub centre: Vec3,
    /// Distances squared are taken no nearer than this (an area light's extent).
    pub min_dist2: f32,
    /// Radiant intensity, or radiance times area, or irradiance (W/sr-like, mean over
    /// colours): the weight at unit distance.
    pub strength: f32,
    pub reach: Reach,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reach {
    /// Falls off with the squared distance in every direction.
    Around,
    /// A spot light: also times its cone's falloff (the emitter's index).
    Spot(u32),
    /// A projector: nothing behind it (its axis).
    Ahead(Vec3),
    /// The same everywhere (a directional light).
    Everywhere,
}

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
    /// For a choice made per vertex, each light's reach (as `lights`); else empty.
    pub local: Vec<LocalLight>,
    /// Each emitter's place in `lights` (u32::MAX if it is not there).
    pub slot: Vec<u32>,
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
        let mut slot = vec![u32::MAX; emitter_count];
        for (k, &e) in lights.iter().enumerate() {
            prob[e as usize] = cdf[k + 1] - cdf[k];
            slot[e as usize] = k as u32;
        }
        LightPicker { lights, cdf, prob, local: Vec::new(), slot }
    }

    /// The same picker choosing per vertex by each light's `reach` (asked only if there
    /// are at most [`LOCAL_MAX`] lights and the rule is by power, so a scene with many
    /// pays nothing for it).
    pub fn per_vertex(mut self, rule: LightSelection, reach: impl Fn(u32) -> Option<LocalLight>) -> Self {
        if rule != LightSelection::Power || self.lights.len() > LOCAL_MAX {
            return self;
        }
        let local: Option<Vec<LocalLight>> = self.lights.iter().map(|&e| reach(e)).collect();
        let usable = |l: &LocalLight| l.strength.is_finite() && l.strength >= 0.0 && l.centre.is_finite();
        if let Some(local) = local.filter(|l| l.iter().all(usable)) {
            self.local = local;
        }
        self
    }

    /// The cdf of the choice at `p` (its first `lights.len() + 1` entries): 0.9 by each
    /// light's reach there, 0.1 evenly, so that any light that can light `p` is picked
    /// with some probability; evenly if nothing reaches `p`.
    fn cdf_at(&self, emitters: &[Emitter], p: Vec3) -> [f32; LOCAL_MAX + 1] {
        let n = self.local.len();
        let mut w = [0.0f32; LOCAL_MAX];
        let mut total = 0.0f32;
        for (k, l) in self.local.iter().enumerate() {
            let to = p - l.centre;
            let d2 = to.length_squared().max(l.min_dist2).max(1e-12);
            w[k] = match l.reach {
                Reach::Around => l.strength / d2,
                Reach::Spot(e) => match &emitters[e as usize] {
                    Emitter::Spot(s) => l.strength * s.falloff(s.to_local.transform_vector3(to)) / d2,
                    _ => l.strength / d2,
                },
                Reach::Ahead(axis) if axis.dot(to) > 0.0 => l.strength / d2,
                Reach::Ahead(_) => 0.0,
                Reach::Everywhere => l.strength,
            };
            total += w[k];
        }
        let by_reach = total.is_finite() && total > 0.0;
        let mut cdf = [0.0f32; LOCAL_MAX + 1];
        let mut acc = 0.0f32;
        for k in 0..n {
            acc += if by_reach { 0.9 * (w[k] / total) + 0.1 / n as f32 } else { 1.0 / n as f32 };
            cdf[k + 1] = acc;
        }
        cdf[n] = 1.0;
        cdf
    }

    /// The light `u` in [0, 1) picks at a vertex at `p`, and its probability: per
    /// vertex if this picker has the lights' reach, else [`LightPicker::pick`].
    #[inline]
    pub fn pick_at(&self, emitters: &[Emitter], p: Vec3, u: f32) -> Option<(u32, f32)> {
        let n = self.local.len();
        if n == 0 {
            return self.pick(u);
        }
        let cdf = self.cdf_at(emitters, p);
        let k = (crate::math::count_at_most(&cdf[..=n], u).max(1) - 1).min(n - 1);
        Some((self.lights[k], cdf[k + 1] - cdf[k]))
    }

    /// The probability that [`LightPicker::pick_at`] at `p` picks emitter `e`.
    #[inline]
    pub fn prob_at(&self, emitters: &[Emitter], p: Vec3, e: u32) -> f32 {
        if self.local.is_empty() {
            return self.prob[e as usize];
        }
        let k = self.slot[e as usize] as usize;
        if k >= self.local.len() {
            return 0.0;
        }
        let cdf = self.cdf_at(emitters, p);
        cdf[k + 1] - cdf[k]
    }

    /// The light `u` in [0, 1) picks and its probability (None if there is none).
    #[inline]
    pub fn pick(&self, u: f32) -> Option<(u32, f32)> {
        let n = self.lights.len();
        if n == 0 {
            return None;
        }
        let k = (crate::math::count_at_most(&self.cdf, u).max(1) - 1).min(n - 1);
        let e = self.lights[k];
        Some((e, self.prob[e as usize]))
    }
}

impl Emitter {
    /// How far the light reaches from where it is, for picking it per vertex (None for
    /// an environment). `area` and `bounds` give a shape's area and bounding sphere.
    pub fn reach(
        &self,
        index: u32,
        area: impl Fn(u32) -> f32,
        bounds: impl Fn(u32) -> (Vec3, f32),
    ) -> Option<LocalLight> {
        let mean = |s: crate::math::Spectrum| (s.x + s.y + s.z) / 3.0;
        let at = |centre, strength, reach| Some(LocalLight { centre, min_dist2: 0.0, strength, reach });
        match self {
            Emitter::Area(a) => {
                let (centre, r) = bounds(a.shape);
                let strength = mean(a.radiance) * area(a.shape);
                Some(LocalLight { centre, min_dist2: r * r, strength, reach: Reach::Around })
            }
            Emitter::Point(p) => at(p.position, mean(p.intensity), Reach::Around),
            Emitter::Spot(s) => {
                let texture = s.texture.as_ref().map_or(1.0, |t| t.mean());
                at(s.position, mean(s.intensity) * texture, Reach::Spot(index))
            }
            Emitter::Directional(d) => at(Vec3::ZERO, mean(d.irradiance), Reach::Everywhere),
            Emitter::Projector(p) => {
                at(p.position, std::f32::consts::PI * p.scale * p.irradiance.mean(), Reach::Ahead(p.axis))
            }
            Emitter::Constant(_) | Emitter::Envmap(_) => None,
        }
    }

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

    /// Per vertex: a light near the point is picked there more often than a brighter
    /// far one, a spot not aimed at the point only by the even share, the probability
    /// reported is how often it is picked, and the probabilities sum to one.
    #[test]
    fn the_choice_at_a_vertex_follows_each_lights_reach() {
        use crate::emitter::{PointLight, SpotLight};
        use crate::math::{Mat4, Spectrum};
        let point = |x: f32, i: f32| {
            Emitter::Point(PointLight { position: Vec3::new(x, 0.0, 0.0), intensity: Spectrum::splat(i) })
        };
        // A spot at the origin shining along +z (cone of 20 degrees).
        let spot = Emitter::Spot(SpotLight::new(Mat4::IDENTITY, Spectrum::splat(50.0), 20.0, 15.0));
        let emitters = vec![point(0.5, 1.0), point(10.0, 20.0), spot];
        let reach = |e: u32| emitters[e as usize].reach(e, |_| 0.0, |_| (Vec3::ZERO, 0.0));
        let picker =
            LightPicker::new(3, vec![0, 1, 2], |_| 1.0, LightSelection::Power).per_vertex(LightSelection::Power, reach);
        assert_eq!(picker.local.len(), 3);
        let p = Vec3::new(0.0, 1.0, 0.0); // beside the near light, outside the spot's cone
        let probs: Vec<f32> = (0..3).map(|e| picker.prob_at(&emitters, p, e)).collect();
        assert!((probs.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{probs:?}");
        assert!(probs[0] > probs[1] && probs[1] > probs[2], "{probs:?}");
        assert!((probs[2] - 0.1 / 3.0).abs() < 1e-6, "outside the cone only the even share: {probs:?}");
        let n = 60_000;
        let mut counts = [0u32; 3];
        for i in 0..n {
            let (e, prob) = picker.pick_at(&emitters, p, (i as f32 + 0.5) / n as f32).unwrap();
            assert_eq!(prob, probs[e as usize]);
            counts[e as usize] += 1;
        }
        for e in 0..3 {
            assert!((counts[e] as f32 / n as f32 - probs[e]).abs() < 1e-3, "{counts:?} {probs:?}");
        }
        // In the spot's beam it takes most of the choice.
        let lit = Vec3::new(0.0, 0.0, 1.0);
        assert!(picker.prob_at(&emitters, lit, 2) > 0.5);
        // The uniform rule, or too many lights, keep the choice global.
        let uniform = LightPicker::new(3, vec![0, 1, 2], |_| 1.0, LightSelection::Uniform)
            .per_vertex(LightSelection::Uniform, reach);
        assert!(uniform.local.is_empty());
        assert_eq!(uniform.prob_at(&emitters, p, 0), uniform.prob[0]);
        let many: Vec<u32> = (0..LOCAL_MAX as u32 + 1).collect();
        let around = |_| Some(LocalLight { centre: Vec3::ZERO, min_dist2: 0.0, strength: 1.0, reach: Reach::Around });
        let few = LightPicker::new(LOCAL_MAX, many[..LOCAL_MAX].to_vec(), |_| 1.0, LightSelection::Power);
        assert_eq!(few.per_vertex(LightSelection::Power, around).local.len(), LOCAL_MAX);
        let all = LightPicker::new(many.len(), many, |_| 1.0, LightSelection::Power);
        assert!(all.per_vertex(LightSelection::Power, around).local.is_empty());
    }
}
