//! `direct` and `direct_bsdf`: direct illumination at the first hit only.
//!
//! With `emitter_samples` = m and `bsdf_samples` = n:
//! - m >= 1, n = 0 (`direct`): m samples of EVERY light (each point light, each area
//!   light, the environment), averaged, no MIS. Black on delta-only BSDFs.
//! - m = 0, n >= 1 (`direct_bsdf`): n BSDF-sampled rays, emission kept when one lands
//!   on an area light or escapes to the environment, no MIS.
//! - both >= 1: Mitsuba's combination, the power heuristic on count-scaled pdfs.
//!
//! Emission seen directly by the camera is counted unless `hide_emitters`.
//!
//! ```xml
//! <integrator type="direct">
//!     <integer name="emitter_samples" value="1"/>
//!     <integer name="bsdf_samples" value="0"/>
//!     <integer name="shading_samples" value="1"/>  <!-- sets both -->
//!     <boolean name="hide_emitters" value="false"/>
//! </integrator>
//! ```

use super::{Counters, Integrator, ShadingPoint};
use crate::math::{is_black, power_heuristic, Spectrum};
use crate::sampler::SampleStream;
use crate::scene::Scene;
use crate::shape::Ray;

pub struct DirectIntegrator {
    pub emitter_samples: u32,
    pub bsdf_samples: u32,
    pub hide_emitters: bool,
}

impl Integrator for DirectIntegrator {
    fn li(&self, scene: &Scene, ray: Ray, s: &mut SampleStream, c: &mut Counters) -> Spectrum {
        let (m, n) = (self.emitter_samples as f32, self.bsdf_samples as f32);
        let combined = self.emitter_samples > 0 && self.bsdf_samples > 0;
        let mut radiance = Spectrum::ZERO;
        let hit = scene.intersect_camera(&ray, self.hide_emitters, &mut c.rays);
        c.valid = hit.is_some();
        let Some(hit) = hit else {
            if !self.hide_emitters {
                if let Some(env) = scene.environment {
                    radiance += scene.emitters[env as usize].eval_env(ray.d);
                }
            }
            return radiance;
        };
        if !self.hide_emitters {
            if let Some(em) = scene.emitter_of(&hit) {
                radiance += em.eval_hit(&scene.geometry, &hit, -ray.d);
            }
        }
        let sp = ShadingPoint::new(scene, hit, ray.d);
        let (p, ng) = (hit.p, hit.ng);

        if sp.bsdf.has_smooth() {
            let lights = scene.delta_lights.iter().chain(&scene.area_lights.lights).chain(scene.environment.iter());
            for &li in lights {
                let em = &scene.emitters[li as usize];
                for _ in 0..self.emitter_samples {
                    let u = s.next_2d();
                    let Some(ls) = em.sample(&scene.geometry, p, u) else { continue };
                    if is_black(ls.value) {
                        continue;
                    }
                    let wo = sp.frame.to_local(ls.wi);
                    let f = sp.bsdf.eval(&sp.ctx, sp.wi, wo);
                    if is_black(f) {
                        continue;
                    }
                    c.shadow_rays += 1;
                    if !scene.visible(p, ng, &ls) {
                        continue;
                    }
                    let w = if ls.delta || !combined {
                        1.0
                    } else {
                        power_heuristic(m * ls.pdf, n * sp.bsdf.pdf(&sp.ctx, sp.wi, wo))
                    };
                    radiance += f * ls.value * (w / (ls.pdf * m));
                }
            }
        }

        for _ in 0..self.bsdf_samples {
            let u1 = s.next_1d();
            let u2 = s.next_2d();
            let Some(bs) = sp.bsdf.sample(&sp.ctx, sp.wi, u1, u2) else { continue };
            if is_black(bs.weight) || !(bs.pdf > 0.0) {
                continue;
            }
            let wo = sp.frame.to_world(bs.wo);
            let next = scene.geometry.spawn_ray(p, ng, wo);
            c.rays += 1;
            match scene.intersect(&next) {
                Some(h2) => {
                    let Some(em) = scene.emitter_of(&h2) else { continue };
                    let le = em.eval_hit(&scene.geometry, &h2, -wo);
                    if is_black(le) {
                        continue;
                    }
                    let w = if combined && !bs.delta {
                        power_heuristic(n * bs.pdf, m * em.pdf_hit(&scene.geometry, p, &h2))
                    } else {
                        1.0
                    };
                    radiance += bs.weight * le * (w / n);
                }
                None => {
                    let Some(env) = scene.environment.map(|e| &scene.emitters[e as usize]) else { continue };
                    let le = env.eval_env(wo);
                    let w = if combined && !bs.delta { power_heuristic(n * bs.pdf, m * env.pdf_env(wo)) } else { 1.0 };
                    radiance += bs.weight * le * (w / n);
                }
            }
        }
        radiance
    }
}
