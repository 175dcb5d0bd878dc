//! `volpath`: `path` through participating media, with Mitsuba 3.9.1's `volpath` rules.
//!
//! ```xml
//! <integrator type="volpath">
//!     <integer name="max_depth" value="-1"/>      <!-- -1: unlimited (capped at 64) -->
//!     <integer name="rr_depth" value="5"/>
//!     <boolean name="hide_emitters" value="false"/>
//! </integrator>
//! ```
//! - **Media** fill shapes (`interior`, `exterior`) and the space around the camera (the
//!   sensor's medium). Crossing a surface that bounds media along its normal enters the
//!   exterior medium, against it the interior one, as Mitsuba's `target_medium`.
//! - **Free flight** by spectral tracking (Kutz et al. 2017): distances against one
//!   majorant (the largest extinction in any channel), each tentative collision real
//!   (a scattering) or null with probabilities from the path's throughput times the
//!   scattering and null coefficients, averaged over channels; the weights make every
//!   channel's estimate unbiased. A grey homogeneous medium scatters at every collision
//!   with weight albedo, as in Mitsuba.
//! - **Depth**: medium scatterings and surface scatterings count towards `max_depth`;
//!   crossing a `null` or a mask's transparent part does not (Mitsuba's volpath).
//! - **Light sampling** at surface and medium scatterings (media with
//!   `sample_emitters`): each point light, one area light picked as in `path`, and the
//!   environment, each through media and null surfaces (transmittance exact in
//!   homogeneous media, by ratio tracking otherwise; a mask passes 1 - opacity), combined
//!   by the power heuristic with BSDF or phase sampling, whose continuation that reaches
//!   an emitter is weighted against the same light pdf from the last scattering.
//! - Russian roulette after `rr_depth` scatterings with survival
//!   min(0.95, max throughput x eta^2); a sample is valid (alpha 1) if the environment
//!   is visible or its path scattered somewhere (surface or medium).

use super::{Counters, Integrator, LastScatter, ShadingPoint};
use crate::emitter::LightSample;
use crate::math::{is_black, power_heuristic, Spectrum, Vec3};
use crate::sampler::SampleStream;
use crate::scene::Scene;
use crate::shape::{Hit, Ray};

pub struct VolPathIntegrator {
    pub max_depth: u32,
    pub rr_depth: u32,
    pub hide_emitters: bool,
}

/// Most tentative collisions on one free flight, and surfaces a shadow ray may cross:
/// bounds that real scenes stay far below, so that no input loops forever.
const MAX_COLLISIONS: u32 = 1 << 20;
const MAX_CROSSINGS: u32 = 256;

/// What a free flight through a medium ended in.
enum Flight {
    /// A real collision at `p`: scatter there; `weight` multiplies the throughput.
    Scatter { p: Vec3, weight: Spectrum },
    /// Reached the end of the segment (a surface or infinity).
    Through { weight: Spectrum },
    /// Absorbed.
    Absorbed,
}

/// Spectral tracking along `o + t d` for t < `tmax` in `medium`; `beta` is the path's
/// throughput so far (it steers the event probabilities, not the expectation).
fn fly(scene: &Scene, medium: u32, o: Vec3, d: Vec3, tmax: f32, beta: Spectrum, s: &mut SampleStream) -> Flight {
    let m = &scene.media[medium as usize];
    let Some((t0, t1)) = m.range(o, d, tmax) else { return Flight::Through { weight: Spectrum::ONE } };
    let maj = m.majorant();
    if !(maj > 0.0) {
        return Flight::Through { weight: Spectrum::ONE };
    }
    let mut w = Spectrum::ONE;
    let mut t = t0;
    for _ in 0..MAX_COLLISIONS {
        t -= (1.0 - s.next_1d()).ln() / maj;
        if !(t < t1) {
            return Flight::Through { weight: w };
        }
        let p = o + d * t;
        let (st, ss) = m.coefficients(p);
        let sn = (Spectrum::splat(maj) - st).max(Spectrum::ZERO);
        let h = beta * w;
        let (cs, cn) = ((h * ss).element_sum(), (h * sn).element_sum());
        if !(cs + cn > 0.0) {
            return Flight::Absorbed;
        }
        let p_scatter = cs / (cs + cn);
        if s.next_1d() < p_scatter {
            return Flight::Scatter { p, weight: w * ss / (maj * p_scatter) };
        }
        w *= sn / (maj * (1.0 - p_scatter));
    }
    Flight::Absorbed
}

impl VolPathIntegrator {
    /// Transmittance from `o` along unit `d` for `dist` (infinite: to the environment),
    /// starting in `medium`, through media and null surfaces; zero at anything opaque.
    fn transmittance(
        &self,
        scene: &Scene,
        mut ray: Ray,
        mut medium: Option<u32>,
        s: &mut SampleStream,
        c: &mut Counters,
    ) -> Spectrum {
        let mut tr = Spectrum::ONE;
        for _ in 0..MAX_CROSSINGS {
            c.shadow_rays += 1;
            let hit = scene.intersect(&ray);
            let end = hit.as_ref().map_or(ray.tmax, |h| h.t);
            if let Some(m) = medium {
                tr *= scene.media[m as usize].transmittance(ray.o, ray.d, end, s);
            }
            let Some(h) = hit else { return tr };
            let sp = ShadingPoint::new(scene, h, ray.d);
            tr *= sp.bsdf.null_transmission(&sp.ctx);
            if is_black(tr) {
                return Spectrum::ZERO;
            }
            medium = crossing(scene, &h, ray.d).unwrap_or(medium);
            let remaining = ray.tmax - h.t;
            ray = scene.geometry.spawn_ray(h.p, h.ng, ray.d);
            ray.tmax = remaining;
        }
        Spectrum::ZERO
    }

    /// Light samples from a scattering point: every point light, one area light, the
    /// environment. `f(wo)` is the BSDF or phase value (times |cos|) towards `wo` and
    /// its sampling density; `from` makes the shadow ray towards a light sample and
    /// names the medium it starts in.
    fn sample_lights(
        &self,
        scene: &Scene,
        p: Vec3,
        f: &dyn Fn(Vec3) -> (Spectrum, f32),
        from: &dyn Fn(&LightSample) -> (Ray, Option<u32>),
        s: &mut SampleStream,
        c: &mut Counters,
    ) -> Spectrum {
        let mut sum = Spectrum::ZERO;
        let mut one = |ls: LightSample, selection: f32, s: &mut SampleStream, c: &mut Counters| {
            if is_black(ls.value) {
                return;
            }
            let (fv, pdf) = f(ls.wi);
            if is_black(fv) {
                return;
            }
            let (ray, m) = from(&ls);
            let tr = self.transmittance(scene, ray, m, s, c);
            if is_black(tr) {
                return;
            }
            if ls.delta {
                sum += fv * ls.value * tr;
            } else {
                let pdf_light = ls.pdf * selection;
                sum += fv * ls.value * tr * (power_heuristic(pdf_light, pdf) / pdf_light);
            }
        };
        for &li in &scene.delta_lights {
            let u = s.next_2d();
            if let Some(ls) = scene.emitters[li as usize].sample(&scene.geometry, p, u) {
                one(ls, 1.0, s, c);
            }
        }
        let u_sel = s.next_1d();
        let u = s.next_2d();
        if let Some((e, prob)) = scene.pick_area_light(u_sel) {
            if let Some(ls) = scene.emitters[e as usize].sample(&scene.geometry, p, u) {
                one(ls, prob, s, c);
            }
        }
        let u = s.next_2d();
        if let Some(env) = scene.environment {
            if let Some(ls) = scene.emitters[env as usize].sample(&scene.geometry, p, u) {
                one(ls, 1.0, s, c);
            }
        }
        sum
    }
}

/// The medium a ray along `d` enters at `hit`, if the surface bounds media (Mitsuba's
/// `target_medium`: along the normal the exterior, against it the interior).
fn crossing(scene: &Scene, hit: &Hit, d: Vec3) -> Option<Option<u32>> {
    let shape = &scene.geometry.shapes[hit.shape as usize];
    if shape.interior == shape.exterior {
        return None;
    }
    Some(if d.dot(hit.ng) > 0.0 { shape.exterior } else { shape.interior })
}

/// A shadow ray from a point in a medium towards a light sample.
fn ray_to(p: Vec3, ls: &LightSample) -> Ray {
    let mut r = Ray::new(p, ls.wi);
    if ls.dist.is_finite() {
        r.tmax = ls.dist * (1.0 - 1e-5);
    }
    r
}

impl Integrator for VolPathIntegrator {
    fn li(&self, scene: &Scene, mut ray: Ray, s: &mut SampleStream, c: &mut Counters) -> Spectrum {
        let mut radiance = Spectrum::ZERO;
        let mut beta = Spectrum::ONE;
        let mut eta2 = 1.0f32;
        let mut depth = 0u32;
        let mut medium = scene.camera_medium;
        let mut first = true;
        let mut last = LastScatter { p: ray.o, pdf: 0.0, delta: true };
        let mut valid = scene.environment.is_some() && !self.hide_emitters;
        for _ in 0..(4 * crate::loader::integrator::MAX_DEPTH_CAP + MAX_CROSSINGS) {
            if depth > self.rr_depth {
                let q = (beta.max_element() * eta2).min(0.95);
                if !(s.next_1d() < q) {
                    break;
                }
                beta /= q;
            }
            if depth >= self.max_depth || is_black(beta) {
                break;
            }
            let hit = super::next_hit(scene, &ray, first, self.hide_emitters, c);
            let hidden = first && self.hide_emitters;
            first = false;

            if let Some(m) = medium {
                let tmax = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
                match fly(scene, m, ray.o, ray.d, tmax, beta, s) {
                    Flight::Absorbed => break,
                    Flight::Through { weight } => beta *= weight,
                    Flight::Scatter { p, weight } => {
                        beta *= weight;
                        depth += 1;
                        valid = true;
                        if depth >= self.max_depth {
                            break;
                        }
                        let med = &scene.media[m as usize];
                        let phase = med.phase;
                        let d = ray.d;
                        if med.sample_emitters {
                            let f = |wo: Vec3| {
                                let v = phase.eval(d, wo);
                                (Spectrum::splat(v), v)
                            };
                            let from = |ls: &LightSample| (ray_to(p, ls), medium);
                            radiance += beta * self.sample_lights(scene, p, &f, &from, s, c);
                        }
                        let (wo, pdf) = phase.sample(d, s.next_2d());
                        if !(pdf > 0.0) {
                            break;
                        }
                        last = LastScatter { p, pdf, delta: !med.sample_emitters };
                        ray = Ray::new(p, wo);
                        continue;
                    }
                }
            }

            let Some(hit) = hit else {
                if !hidden {
                    radiance += last.environment(scene, ray.d, beta);
                }
                break;
            };
            if !hidden {
                radiance += last.emitted(scene, &hit, ray.d, beta);
            }
            let sp = ShadingPoint::new(scene, hit, ray.d);
            let (p, ng) = (hit.p, hit.ng);
            if sp.bsdf.has_smooth() && depth + 1 < self.max_depth {
                let f = |wo: Vec3| {
                    let l = sp.frame.to_local(wo);
                    (sp.bsdf.eval(&sp.ctx, sp.wi, l), sp.bsdf.pdf(&sp.ctx, sp.wi, l))
                };
                let from = |ls: &LightSample| {
                    let r = if ls.dist.is_infinite() {
                        scene.geometry.spawn_ray(p, ng, ls.wi)
                    } else {
                        scene.geometry.spawn_ray_to(p, ng, ls.p, ls.n)
                    };
                    (r, crossing(scene, &hit, ls.wi).unwrap_or(medium))
                };
                radiance += beta * self.sample_lights(scene, p, &f, &from, s, c);
            }
            let u1 = s.next_1d();
            let u2 = s.next_2d();
            let Some(bs) = sp.bsdf.sample(&sp.ctx, sp.wi, u1, u2) else { break };
            if is_black(bs.weight) || !(bs.pdf > 0.0) {
                break;
            }
            let wo = sp.frame.to_world(bs.wo);
            beta *= bs.weight;
            eta2 *= bs.eta * bs.eta;
            if !bs.null {
                depth += 1;
                valid = true;
                last = LastScatter { p, pdf: bs.pdf, delta: bs.delta };
            }
            medium = crossing(scene, &hit, wo).unwrap_or(medium);
            ray = scene.geometry.spawn_ray(p, ng, wo);
        }
        c.valid = valid;
        if valid {
            radiance
        } else {
            Spectrum::ZERO
        }
    }
}
