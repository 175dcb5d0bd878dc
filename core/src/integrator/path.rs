//! `path`: unidirectional path tracing with next-event estimation, combined with BSDF
//! sampling by deterministic multi-sample MIS (power heuristic, beta = 2).
//!
//! At every vertex whose BSDF has a non-delta lobe: one shadow ray to each point
//! light (weight 1), one to a point on ONE area light picked at random, by estimated
//! power unless `light_selection` is `uniform` (its selection probability is part of
//! the light pdf in both weights), one to an importance-sampled
//! direction of the environment. The BSDF continuation that reaches an area light or
//! escapes to the environment is weighted against that same light pdf. Delta lobes
//! skip light sampling and take weight 1. Russian roulette from `rr_depth` on with
//! survival min(0.95, max channel of the throughput).
//!
//! With `hide_emitters`, camera rays pass through area emitters (Mitsuba 3.9.1 skips
//! them: what is behind a hidden light shows).
//!
//! Null crossings (`mask`, `null`) are delta bounces that count towards `max_depth`,
//! and shadow rays stop at them. As Mitsuba 3.9.1 does, a sample is valid (alpha 1, and
//! its radiance kept) only if the environment is visible, or its path scattered at some
//! surface other than by a null crossing, or it ended at `max_depth` on an emitter; an
//! invalid sample counts as zero. (So a half-transparent mask in front of nothing shows
//! its opacity squared: its light sample is kept only when the path did not cross it.)
//!
//! ```xml
//! <integrator type="path">
//!     <integer name="max_depth" value="-1"/>      <!-- -1: unlimited (capped at 64) -->
//!     <integer name="rr_depth" value="3"/>
//!     <boolean name="hide_emitters" value="false"/>
//!     <string name="light_selection" value="power"/>  <!-- kestrel's; or "uniform" -->
//! </integrator>
//! ```

use super::{Counters, Integrator, LastScatter, ShadingPoint};
use crate::math::{is_black, max_component, power_heuristic, Spectrum};
use crate::sampler::SampleStream;
use crate::scene::Scene;
use crate::shape::Ray;

pub struct PathIntegrator {
    pub max_depth: u32,
    pub rr_depth: u32,
    pub hide_emitters: bool,
}

impl Integrator for PathIntegrator {
    fn li(&self, scene: &Scene, mut ray: Ray, s: &mut SampleStream, c: &mut Counters) -> Spectrum {
        let mut radiance = Spectrum::ZERO;
        let mut beta = Spectrum::ONE;
        let mut depth = 0u32;
        let mut last = LastScatter { p: ray.o, pdf: 0.0, delta: true };
        let mut valid = scene.environment.is_some() && !self.hide_emitters;
        loop {
            let hit = super::next_hit(scene, &ray, depth == 0, self.hide_emitters, c);
            let hidden = self.hide_emitters && depth == 0;
            let Some(hit) = hit else {
                if !hidden {
                    radiance += last.environment(scene, ray.d, beta);
                }
                break;
            };
            if !hidden {
                radiance += last.emitted(scene, &hit, ray.d, beta);
            }
            if depth + 1 >= self.max_depth {
                valid |= !self.hide_emitters && scene.emitter_of(&hit).is_some();
                break;
            }
            let sp = ShadingPoint::new(scene, hit, ray.d);
            let (p, ng) = (hit.p, hit.ng);

            if sp.bsdf.has_smooth() {
                radiance += beta * light_samples(scene, &sp, s, c, |wo| sp.bsdf.pdf(&sp.ctx, sp.wi, wo));
            }

            let u1 = s.next_1d();
            let u2 = s.next_2d();
            let bs = sp.bsdf.sample(&sp.ctx, sp.wi, u1, u2);
            valid |= !bs.is_some_and(|b| b.null);
            let Some(bs) = bs else { break };
            if is_black(bs.weight) || !(bs.pdf > 0.0) {
                break;
            }
            let wo = sp.frame.to_world(bs.wo);
            beta *= bs.weight;
            last = LastScatter { p, pdf: bs.pdf, delta: bs.delta };
            ray = scene.geometry.spawn_ray(p, ng, wo);
            depth += 1;

            if depth >= self.rr_depth {
                let q = max_component(beta).min(0.95);
                if !(s.next_1d() < q) {
                    break;
                }
                beta /= q;
            }
        }
        c.valid = valid;
        if valid {
            radiance
        } else {
            Spectrum::ZERO
        }
    }
}

/// Next-event estimation at a vertex, as `path` does it (see the module's doc): the
/// sum of every point light's, one area light's and the environment's contribution,
/// each MIS-weighted against `continuation_pdf`, the density (per solid angle, local
/// direction) with which the path's own continuation would have drawn that direction.
#[inline]
pub(super) fn light_samples(
    scene: &Scene,
    sp: &ShadingPoint,
    s: &mut SampleStream,
    c: &mut Counters,
    continuation_pdf: impl Fn(crate::math::Vec3) -> f32,
) -> Spectrum {
    let p = sp.hit.p;
    let mut radiance = Spectrum::ZERO;
    // Point lights: every one, weight 1.
    for &li in &scene.delta_lights {
        let u = s.next_2d();
        if let Some(ls) = scene.emitters[li as usize].sample(&scene.geometry, p, u) {
            radiance += shade_light(scene, sp, &ls, 1.0, c, &continuation_pdf);
        }
    }
    // One area light, picked by the scene's light selection, and the environment.
    picked_and_environment(radiance, scene, sp, s, c, |u| scene.pick_area_light(u), &continuation_pdf)
}

/// `radiance` plus a sample of the light `pick` chooses (with its probability) and one
/// of the environment, added in that order: `path`'s area light, or `guided`'s one
/// light among all.
#[inline]
pub(super) fn picked_and_environment(
    mut radiance: Spectrum,
    scene: &Scene,
    sp: &ShadingPoint,
    s: &mut SampleStream,
    c: &mut Counters,
    pick: impl Fn(f32) -> Option<(u32, f32)>,
    continuation_pdf: &impl Fn(crate::math::Vec3) -> f32,
) -> Spectrum {
    let p = sp.hit.p;
    let u_sel = s.next_1d();
    let u = s.next_2d();
    if let Some((e, prob)) = pick(u_sel) {
        if let Some(ls) = scene.emitters[e as usize].sample(&scene.geometry, p, u) {
            radiance += shade_light(scene, sp, &ls, prob, c, continuation_pdf);
        }
    }
    let u = s.next_2d();
    if let Some(env) = scene.environment {
        if let Some(ls) = scene.emitters[env as usize].sample(&scene.geometry, p, u) {
            radiance += shade_light(scene, sp, &ls, 1.0, c, continuation_pdf);
        }
    }
    radiance
}

/// Contribution of one light sample: f * Le / (selection * pdf), MIS-weighted against
/// the continuation's density unless the light is a delta.
#[inline]
fn shade_light(
    scene: &Scene,
    sp: &ShadingPoint,
    ls: &crate::emitter::LightSample,
    selection: f32,
    c: &mut Counters,
    continuation_pdf: &impl Fn(crate::math::Vec3) -> f32,
) -> Spectrum {
    if is_black(ls.value) {
        return Spectrum::ZERO;
    }
    let wo = sp.frame.to_local(ls.wi);
    let f = sp.bsdf.eval(&sp.ctx, sp.wi, wo);
    if is_black(f) {
        return Spectrum::ZERO;
    }
    c.shadow_rays += 1;
    if !scene.visible(sp.hit.p, sp.hit.ng, ls) {
        return Spectrum::ZERO;
    }
    if ls.delta {
        return f * ls.value / selection;
    }
    let pdf_light = ls.pdf * selection;
    let w = power_heuristic(pdf_light, continuation_pdf(wo));
    f * ls.value * (w / pdf_light)
}
