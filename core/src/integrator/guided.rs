//! `guided`: `path` with path guiding (kestrel's own; Mitsuba 3 has no guiding).
//!
//! Everything is as in `path` (next-event estimation, MIS, Russian roulette, null
//! crossings, validity, `hide_emitters`), except how a vertex with a non-delta lobe
//! picks its continuation: with probability `bsdf_fraction` by sampling the BSDF,
//! otherwise from the guide's distribution of incident radiance at that place
//! ([`crate::guiding`]; uniform over the sphere where nothing is learned yet). The
//! direction is weighted by the mixture's density (one-sample MIS, balance heuristic),
//! and next-event estimation weighs its light samples against that same density, so
//! the estimate is unbiased whatever was learned: guiding changes the noise, never the
//! expected image.
//!
//! Next-event estimation (`light_sampling`): by default one light sample per vertex,
//! its light picked among all of the scene's lights (point, spot, directional,
//! projector, area) by each one's reach at the vertex (by estimated power beyond 16
//! lights, evenly with `light_selection="uniform"`: [`crate::emitter::LightPicker`]),
//! plus one of the environment; so a vertex costs one shadow ray however many lights
//! there are. A continuation that reaches an area light is weighted against that same
//! choice at the vertex it left. With `each` it is `path`'s rule: every point light,
//! and one area light.
//!
//! It learns in rounds (see [`crate::guiding`]): a render of N samples per pixel runs
//! rounds of 1, 2, 4, ... samples, each guided by what the rounds before it recorded,
//! and every sample of every round is kept in the image. Each vertex of a path that
//! could be guided records the radiance its continuation brought back (the emitter it
//! reached counted in full, not MIS-weighted) over the density it was drawn with.
//!
//! ```xml
//! <integrator type="guided">
//!     <integer name="max_depth" value="-1"/>       <!-- as path -->
//!     <integer name="rr_depth" value="3"/>         <!-- as path -->
//!     <boolean name="hide_emitters" value="false"/>
//!     <string name="light_selection" value="power"/>
//!     <float name="bsdf_fraction" value="0.5"/>    <!-- share of BSDF sampling once guided, in (0, 1] -->
//!     <string name="light_sampling" value="one"/>  <!-- or "each", path's rule -->
//! </integrator>
//! ```

use super::path::{light_samples, picked_and_environment};
use super::{Counters, Integrator, LastScatter, ShadingPoint};
use crate::guiding::{Guide, Lookup, Recorder};
use crate::math::{is_black, luminance, max_component, Spectrum, Vec3};
use crate::sampler::SampleStream;
use crate::scene::Scene;
use crate::shape::Ray;
use std::sync::Arc;

/// Vertices of a path that record (deeper ones add little to learning).
const MAX_RECORDED: usize = crate::guiding::MAX_RECORDED_PER_SAMPLE;

pub struct GuidedIntegrator {
    pub max_depth: u32,
    pub rr_depth: u32,
    pub hide_emitters: bool,
    pub bsdf_fraction: f32,
    pub one_light_sample: bool,
    pub guide: Arc<Guide>,
    pub recorder: Recorder,
}

/// A vertex waiting for the radiance its continuation brings back.
#[derive(Debug, Clone, Copy, Default)]
struct Vertex {
    leaf: u32,
    /// The continuation's slot in the leaf's tree and the density it was drawn with.
    slot: u32,
    pdf: f32,
    /// Throughput after this vertex's scattering: later contributions over it are the
    /// radiance arriving along the continuation.
    beta: Spectrum,
    /// The path's radiance when the vertex was made (what came before is not its).
    before: Spectrum,
    /// What MIS took off the emitter its continuation reached, given back to learning.
    extra: Spectrum,
}

impl GuidedIntegrator {
    pub fn new(scene: &Scene, guide: Arc<Guide>) -> Self {
        let spec = &scene.integrator;
        GuidedIntegrator {
            max_depth: spec.max_depth,
            rr_depth: spec.rr_depth,
            hide_emitters: spec.hide_emitters,
            bsdf_fraction: spec.bsdf_fraction,
            one_light_sample: spec.one_light_sample,
            recorder: Recorder::new(&guide),
            guide,
        }
    }

    /// The same integrator guided by `guide`, with an empty recorder.
    pub fn with_guide(&self, guide: Arc<Guide>) -> Self {
        GuidedIntegrator { recorder: Recorder::new(&guide), guide, ..*self }
    }

    fn commit(&self, verts: &[Vertex], radiance: Spectrum) {
        for v in verts {
            let l = radiance - v.before + v.extra;
            let inv = Spectrum::select(v.beta.cmpgt(Spectrum::ZERO), v.beta.recip(), Spectrum::ZERO);
            let incident = (l * inv).max(Spectrum::ZERO);
            let value = (incident.x + incident.y + incident.z) / 3.0 / v.pdf;
            self.recorder.record(&self.guide, v.leaf, v.slot, value);
        }
    }
}

impl Integrator for GuidedIntegrator {
    fn li(&self, scene: &Scene, mut ray: Ray, s: &mut SampleStream, c: &mut Counters) -> Spectrum {
        let mut radiance = Spectrum::ZERO;
        let mut beta = Spectrum::ONE;
        let mut depth = 0u32;
        let mut last = LastScatter { p: ray.o, pdf: 0.0, delta: true };
        let mut valid = scene.environment.is_some() && !self.hide_emitters;
        let mut verts = [Vertex::default(); MAX_RECORDED];
        let mut nv = 0usize;
        // Whether the last scattering made a vertex (so the light its continuation
        // reaches is given back to it in full).
        let mut recording = false;
        // The expected contribution Russian roulette measures against (see there).
        let mut reference: Option<f32> = None;
        loop {
            let hit = super::next_hit(scene, &ray, depth == 0, self.hide_emitters, c);
            let hidden = self.hide_emitters && depth == 0;
            let Some(hit) = hit else {
                if !hidden {
                    let le = last.environment(scene, ray.d, beta);
                    radiance += le;
                    if recording {
                        let full = LastScatter { delta: true, ..last }.environment(scene, ray.d, beta);
                        verts[nv - 1].extra += full - le;
                    }
                }
                break;
            };
            if !hidden {
                // Weighed against the light choice made at the last vertex.
                let selection = |e: u32| match self.one_light_sample {
                    true => scene.all_lights.prob_at(&scene.emitters, last.p, e),
                    false => scene.area_lights.prob[e as usize],
                };
                let le = last.emitted_picked(scene, &hit, ray.d, beta, selection);
                radiance += le;
                if recording && !is_black(le) {
                    let full = LastScatter { delta: true, ..last }.emitted(scene, &hit, ray.d, beta);
                    verts[nv - 1].extra += full - le;
                }
            }
            recording = false;
            if depth + 1 >= self.max_depth {
                valid |= !self.hide_emitters && scene.emitter_of(&hit).is_some();
                break;
            }
            let sp = ShadingPoint::new(scene, hit, ray.d);
            let (p, ng) = (hit.p, hit.ng);
            let smooth = sp.bsdf.has_smooth();
            // The normal on the side the path arrived from (wi is local: z is the normal).
            let facing = if sp.wi.z < 0.0 { -sp.frame.n } else { sp.frame.n };
            let guided = if smooth { Some(self.guide.leaf_of(p, facing)) } else { None };
            let alpha = if guided.is_some() { self.bsdf_fraction } else { 1.0 };
            // Density of the mixture in local direction `wo` (its non-delta part), given
            // where the guide's tree has it.
            let mix = |wo: Vec3, at: &Lookup| alpha * sp.bsdf.pdf(&sp.ctx, sp.wi, wo) + (1.0 - alpha) * at.pdf;
            // ...and for any direction: the density of the continuation.
            let mixture_pdf = |wo: Vec3| match guided {
                Some(l) => mix(wo, &self.guide.dtree(l).locate(sp.frame.to_world(wo))),
                None => sp.bsdf.pdf(&sp.ctx, sp.wi, wo),
            };

            if smooth && self.one_light_sample {
                let pick = |u| scene.all_lights.pick_at(&scene.emitters, p, u);
                radiance += beta * picked_and_environment(Spectrum::ZERO, scene, &sp, s, c, pick, &mixture_pdf);
            } else if smooth {
                radiance += beta * light_samples(scene, &sp, s, c, mixture_pdf);
            }

            let u_pick = s.next_1d();
            let u1 = s.next_1d();
            let u2 = s.next_2d();
            // (world direction, weight, density, delta, where the guide's tree has it)
            let drawn = match guided {
                Some(l) if u_pick >= alpha => {
                    valid = true; // it scattered at a surface
                    let (d, at) = self.guide.sample(l, u2);
                    let wo = sp.frame.to_local(d);
                    let pdf = mix(wo, &at);
                    Some((d, sp.bsdf.eval(&sp.ctx, sp.wi, wo) / pdf, pdf, false, Some(at)))
                }
                _ => match sp.bsdf.sample(&sp.ctx, sp.wi, u1, u2) {
                    None => {
                        valid = true; // as path: only a null crossing leaves it unset
                        None
                    }
                    Some(bs) => {
                        valid |= !bs.null;
                        let d = sp.frame.to_world(bs.wo);
                        match guided {
                            _ if bs.delta => Some((d, bs.weight / alpha, bs.pdf, true, None)),
                            Some(l) => {
                                let at = self.guide.dtree(l).locate(d);
                                let pdf = mix(bs.wo, &at);
                                Some((d, sp.bsdf.eval(&sp.ctx, sp.wi, bs.wo) / pdf, pdf, false, Some(at)))
                            }
                            None => Some((d, bs.weight, bs.pdf, false, None)),
                        }
                    }
                },
            };
            let Some((wo, weight, pdf, delta, at)) = drawn else { break };
            if is_black(weight) || !(pdf > 0.0) || !weight.is_finite() {
                break;
            }
            beta *= weight;
            if reference.is_none() {
                if let (Some(l), false) = (guided, delta) {
                    let r = luminance(beta) * self.guide.dtree(l).mean_incident();
                    reference = (r > 0.0 && r.is_finite()).then_some(r);
                }
            }
            if let (Some(l), Some(at)) = (guided, at) {
                if nv < MAX_RECORDED {
                    let slot = at.slot;
                    verts[nv] = Vertex { leaf: l, slot, pdf, beta, before: radiance, extra: Spectrum::ZERO };
                    nv += 1;
                    recording = true;
                }
            }
            last = LastScatter { p, pdf, delta };
            ray = scene.geometry.spawn_ray(p, ng, wo);
            depth += 1;

            if depth >= self.rr_depth {
                // Russian roulette that also weighs the contribution expected from here
                // on, as adjoint-driven RR does (Vorba and Krivanek 2016): the throughput
                // times the learned radiance along the continuation, over the path's
                // reference (its first vertex's throughput times the mean radiance
                // learned there). A guided continuation towards bright light has a small
                // throughput, and path's rule (survival = throughput) would kill it. A
                // path survives by whichever rule keeps it likelier, so no survivor
                // weighs more than under path's rule (an underestimate cannot make a
                // firefly).
                let expected = match (reference, guided, at) {
                    (Some(r), Some(l), Some(at)) => Some(luminance(beta) * self.guide.dtree(l).incident(&at) / r),
                    _ => None,
                };
                let by_throughput = max_component(beta).min(0.95);
                let q = match expected {
                    Some(e) if e.is_finite() => e.min(0.95).max(by_throughput),
                    _ => by_throughput,
                };
                if !(s.next_1d() < q) {
                    break;
                }
                beta /= q;
            }
        }
        self.commit(&verts[..nv], radiance);
        c.valid = valid;
        if valid {
            radiance
        } else {
            Spectrum::ZERO
        }
    }

    fn learns(&self) -> bool {
        true
    }

    fn guide(&self) -> Option<Arc<Guide>> {
        Some(self.guide.clone())
    }

    fn recorded(&self) -> Option<crate::guiding::GuideStats> {
        Some(self.recorder.stats())
    }

    fn guided_by(&self, guide: Arc<Guide>) -> Option<Box<dyn Integrator>> {
        Some(Box::new(self.with_guide(guide)))
    }

    fn next_round(&self) -> Option<Box<dyn Integrator>> {
        let stats = self.recorder.stats();
        let next = self.guide.next(&stats);
        let records: u64 = stats.counts.iter().sum();
        tracing::debug!(round = next.round, records, leaves = next.leaves(), slots = next.slots(), "guide learned");
        Some(Box::new(self.with_guide(Arc::new(next))))
    }
}
