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
//! Splitting (`splitting`, on by default: measured, it lowers the image's relMSE for
//! its time where it acts and hardly costs where it does not, see the README): where a
//! vertex is expected to bring back more than the path's share (the throughput
//! arriving times the mean radiance learned there, at least twice what the path's
//! first vertex promised), it continues along that many independent directions (at
//! most 4, at most 8 branches a camera sample), each carrying its share of the
//! throughput: adjoint-driven splitting (Vorba and Krivanek 2016), with the first
//! vertex's estimate for the pixel's. Russian roulette is the same estimate's other
//! side (below). Neither changes the expected image.
//!
//! It learns in rounds (see [`crate::guiding`]): a render of N samples per pixel runs
//! rounds of 1, 2, 4, ... samples, each guided by what the rounds before it recorded,
//! and every sample of every round is kept in the image. Each vertex of a path that
//! could be guided records what its continuation added to the image, over the density
//! it was drawn with: an emitter it reached counts MIS-weighted, as in the image, so
//! light that next-event estimation already finds is not learned again and the guide
//! spends its samples on what light sampling misses (measured against counting the
//! emitter in full: the typical pixel's relMSE up to 10% lower, see the README).
//!
//! Caustics (`caustics`, off by default: measured, it lowers the noise a sample leaves
//! but costs more time than that saves, see the README; a scene without smooth glass
//! spheres and area lights pays nothing for it): each vertex with a non-delta lobe
//! also connects to a point on an area light through a glass sphere, refracted in and
//! out, by the chains [`super::caustics`] solves for; a continuation that took such a
//! chain to the light is weighed against that sample (power heuristic).
//!
//! ```xml
//! <integrator type="guided">
//!     <integer name="max_depth" value="-1"/>       <!-- as path -->
//!     <integer name="rr_depth" value="3"/>         <!-- as path -->
//!     <boolean name="hide_emitters" value="false"/>
//!     <string name="light_selection" value="power"/>
//!     <float name="bsdf_fraction" value="0.5"/>    <!-- share of BSDF sampling once guided, in (0, 1] -->
//!     <string name="light_sampling" value="one"/>  <!-- or "each", path's rule -->
//!     <boolean name="splitting" value="true"/>     <!-- split where more is expected -->
//!     <boolean name="caustics" value="false"/>     <!-- light through glass spheres -->
//! </integrator>
//! ```

use super::caustics::{self, GlassSpheres};
use super::path::{light_samples, picked_and_environment};
use super::{Counters, Integrator, LastScatter, ShadingPoint};
use crate::bsdf::Bsdf;
use crate::emitter::Emitter;
use crate::guiding::{Guide, Lookup, Recorder};
use crate::math::{is_black, luminance, max_component, power_heuristic, Spectrum, Vec3};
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
    pub splitting: bool,
    /// The glass spheres caustics are sampled through (None with `caustics` off, or
    /// where the scene has no such sphere or no area light to sample).
    pub caustics: Option<Arc<GlassSpheres>>,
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
}

/// A vertex splits when it is expected to bring back this many times the path's share.
const SPLIT_THRESHOLD: f32 = 2.0;
/// Most continuations one vertex splits into.
const MAX_SPLIT: u32 = 4;
/// Most branches one camera sample's path may split into (so its cost stays bounded).
const MAX_BRANCHES: u32 = 8;

/// What the branches of one camera sample's path share.
struct CameraSample {
    radiance: Spectrum,
    valid: bool,
    /// The expected contribution Russian roulette and splitting measure against (see
    /// there): set at the path's first guided vertex.
    reference: Option<f32>,
    /// What splitting measures against: the throughput arriving at the path's first
    /// guided vertex times the mean radiance learned there.
    split_reference: Option<f32>,
    /// Vertices recorded, over all branches (at most [`MAX_RECORDED`]).
    records: usize,
    branches: u32,
}

/// Where a branch of a path goes on from: the ray leaving its last vertex.
struct Branch {
    ray: Ray,
    beta: Spectrum,
    depth: u32,
    last: LastScatter,
    chain: Option<ChainSoFar>,
}

/// A continuation that may be on its way through a glass sphere to a light, as caustic
/// sampling connects (so that reaching the light is weighed against it): where it left
/// its last non-delta vertex, and the refractions since.
#[derive(Debug, Clone, Copy)]
struct ChainSoFar {
    x: Vec3,
    /// The density of the direction it left x along, per solid angle.
    pdf: f32,
    d0: Vec3,
    /// The sphere (index into the glass spheres) once it met one.
    sphere: u32,
    stage: Stage,
    /// The probability of choosing what it did at the sphere.
    prob: f32,
}

/// How far a [`ChainSoFar`] is through its sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    /// Not at a sphere yet.
    Leaving,
    /// Inside, after this many reflections there.
    Inside(u8),
    /// Away from the sphere again, a chain of this kind ([`caustics::KINDS`]).
    Away(i8),
}

/// A vertex being scattered from, with the guide's leaf there if it is guided.
struct Scatter<'a, 'b> {
    sp: &'b ShadingPoint<'a>,
    guided: Option<u32>,
    /// The share of BSDF sampling here: 1 where the vertex is not guided.
    alpha: f32,
    depth: u32,
    /// The chain the path arriving here is on, if any.
    chain: Option<ChainSoFar>,
}

impl Scatter<'_, '_> {
    /// Density of the mixture in local direction `wo` (its non-delta part), given where
    /// the guide's tree has it.
    fn mix(&self, wo: Vec3, found: &Lookup) -> f32 {
        self.alpha * self.sp.bsdf.pdf(&self.sp.ctx, self.sp.wi, wo) + (1.0 - self.alpha) * found.pdf
    }

    /// ...and for any direction: the density of the continuation.
    fn mixture_pdf(&self, g: &GuidedIntegrator, wo: Vec3) -> f32 {
        match self.guided {
            Some(l) => self.mix(wo, &g.guide.dtree(l).locate(self.sp.frame.to_world(wo))),
            None => self.sp.bsdf.pdf(&self.sp.ctx, self.sp.wi, wo),
        }
    }
}

impl GuidedIntegrator {
    pub fn new(scene: &Scene, guide: Arc<Guide>) -> Self {
        let spec = &scene.integrator;
        let caustics = spec.caustics.then(|| GlassSpheres::of(scene)).filter(|spheres| {
            !spheres.is_empty()
                && (0..scene.emitters.len() as u32).any(|e| caustics::light_area_pdf(scene, spheres, e) > 0.0)
        });
        let caustics = caustics.map(Arc::new);
        GuidedIntegrator {
            max_depth: spec.max_depth,
            rr_depth: spec.rr_depth,
            hide_emitters: spec.hide_emitters,
            bsdf_fraction: spec.bsdf_fraction,
            one_light_sample: spec.one_light_sample,
            splitting: spec.splitting,
            caustics,
            recorder: Recorder::new(&guide),
            guide,
        }
    }

    /// The same integrator guided by `guide`, with an empty recorder.
    pub fn with_guide(&self, guide: Arc<Guide>) -> Self {
        GuidedIntegrator { recorder: Recorder::new(&guide), guide, caustics: self.caustics.clone(), ..*self }
    }

    fn commit(&self, verts: &[Vertex], radiance: Spectrum) {
        for v in verts {
            let l = radiance - v.before;
            let inv = Spectrum::select(v.beta.cmpgt(Spectrum::ZERO), v.beta.recip(), Spectrum::ZERO);
            let incident = (l * inv).max(Spectrum::ZERO);
            let value = (incident.x + incident.y + incident.z) / 3.0 / v.pdf;
            self.recorder.record(&self.guide, v.leaf, v.slot, value);
        }
    }

    /// Follow one branch of a camera sample's path to its end, adding what it finds to
    /// `sample` and recording its vertices (`vertex` the one it left, if that records)
    /// once everything after them is known.
    fn walk(
        &self,
        scene: &Scene,
        from: Branch,
        vertex: Option<Vertex>,
        s: &mut SampleStream,
        c: &mut Counters,
        sample: &mut CameraSample,
    ) {
        let Branch { mut ray, mut beta, mut depth, mut last, mut chain } = from;
        let mut verts = [Vertex::default(); MAX_RECORDED];
        let mut nv = 0usize;
        if let Some(v) = vertex {
            verts[0] = v;
            nv = 1;
        }
        loop {
            let hit = super::next_hit(scene, &ray, depth == 0, self.hide_emitters, c);
            let hidden = self.hide_emitters && depth == 0;
            let Some(hit) = hit else {
                if !hidden {
                    sample.radiance += last.environment(scene, ray.d, beta);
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
                sample.radiance += match chain {
                    Some(ch @ ChainSoFar { stage: Stage::Away(kind), .. }) if !is_black(le) => {
                        le * self.chain_weight(scene, &ch, kind, &hit)
                    }
                    _ => le,
                };
            }
            if depth + 1 >= self.max_depth {
                sample.valid |= !self.hide_emitters && scene.emitter_of(&hit).is_some();
                break;
            }
            let sp = ShadingPoint::new(scene, hit, ray.d);
            let smooth = sp.bsdf.has_smooth();
            // The normal on the side the path arrived from (wi is local: z is the normal).
            let facing = if sp.wi.z < 0.0 { -sp.frame.n } else { sp.frame.n };
            let guided = smooth.then(|| self.guide.leaf_of(hit.p, facing));
            let alpha = if guided.is_some() { self.bsdf_fraction } else { 1.0 };
            let at = Scatter { sp: &sp, guided, alpha, depth, chain };

            if smooth && self.one_light_sample {
                let pick = |u| scene.all_lights.pick_at(&scene.emitters, hit.p, u);
                let mixture_pdf = |wo: Vec3| at.mixture_pdf(self, wo);
                sample.radiance += beta * picked_and_environment(Spectrum::ZERO, scene, &sp, s, c, pick, &mixture_pdf);
            } else if smooth {
                sample.radiance += beta * light_samples(scene, &sp, s, c, |wo: Vec3| at.mixture_pdf(self, wo));
            }
            if let (true, Some(spheres)) = (smooth, &self.caustics) {
                sample.radiance += beta * self.caustic_light(scene, &at, spheres, s, c);
            }

            let n = self.split_count(&at, beta, sample);
            if n > 1 {
                // Several independent continuations, each carrying 1/n of the path: the
                // expectation is the same, the variance of this bright part lower.
                sample.branches += n - 1;
                let share = beta / n as f32;
                for _ in 0..n {
                    match self.continue_from(scene, &at, share, s, sample) {
                        (v, Some(b)) => self.walk(scene, b, v, s, c, sample),
                        (Some(v), None) => self.commit(&[v], sample.radiance), // a record of nothing
                        (None, None) => {}
                    }
                }
                break;
            }
            let (v, next) = self.continue_from(scene, &at, beta, s, sample);
            if let Some(v) = v {
                verts[nv] = v;
                nv += 1;
            }
            let Some(next) = next else { break };
            Branch { ray, beta, depth, last, chain } = next;
        }
        self.commit(&verts[..nv], sample.radiance);
    }

    /// How many continuations the vertex `at` splits into: with `splitting`, as many as
    /// its expected contribution (the throughput arriving, times the mean radiance
    /// learned there) is times the path's reference, at most [`MAX_SPLIT`] and within
    /// the camera sample's [`MAX_BRANCHES`]. Adjoint-driven splitting (Vorba and
    /// Krivanek 2016), with the first vertex's estimate standing in for the pixel's.
    fn split_count(&self, at: &Scatter, beta: Spectrum, sample: &mut CameraSample) -> u32 {
        let (Some(leaf), true) = (at.guided, self.splitting) else { return 1 };
        let here = luminance(beta) * self.guide.dtree(leaf).mean_incident();
        let Some(reference) = sample.split_reference else {
            sample.split_reference = (here > 0.0 && here.is_finite()).then_some(here);
            return 1;
        };
        let expected = here / reference;
        if !(expected >= SPLIT_THRESHOLD) {
            return 1; // also NaN
        }
        let room = MAX_BRANCHES - sample.branches + 1;
        (expected as u32).min(MAX_SPLIT).min(room)
    }

    /// Draw a continuation at `at` for a path (or a split's share of it) of throughput
    /// `beta`, and play Russian roulette on it: the vertex it records, if any, and the
    /// branch it starts, or None where the path ends there.
    #[inline(always)]
    fn continue_from(
        &self,
        scene: &Scene,
        at: &Scatter,
        mut beta: Spectrum,
        s: &mut SampleStream,
        sample: &mut CameraSample,
    ) -> (Option<Vertex>, Option<Branch>) {
        let sp = at.sp;
        let u_pick = s.next_1d();
        let u1 = s.next_1d();
        let u2 = s.next_2d();
        // (world direction, weight, density, delta, where the guide's tree has it)
        let drawn = match at.guided {
            Some(l) if u_pick >= at.alpha => {
                sample.valid = true; // it scattered at a surface
                let (d, found) = self.guide.sample(l, u2);
                let wo = sp.frame.to_local(d);
                let pdf = at.mix(wo, &found);
                Some((d, sp.bsdf.eval(&sp.ctx, sp.wi, wo) / pdf, pdf, false, Some(found)))
            }
            _ => match sp.bsdf.sample(&sp.ctx, sp.wi, u1, u2) {
                None => {
                    sample.valid = true; // as path: only a null crossing leaves it unset
                    None
                }
                Some(bs) => {
                    sample.valid |= !bs.null;
                    let d = sp.frame.to_world(bs.wo);
                    match at.guided {
                        _ if bs.delta => Some((d, bs.weight / at.alpha, bs.pdf, true, None)),
                        Some(l) => {
                            let found = self.guide.dtree(l).locate(d);
                            let pdf = at.mix(bs.wo, &found);
                            Some((d, sp.bsdf.eval(&sp.ctx, sp.wi, bs.wo) / pdf, pdf, false, Some(found)))
                        }
                        None => Some((d, bs.weight, bs.pdf, false, None)),
                    }
                }
            },
        };
        let Some((wo, weight, pdf, delta, found)) = drawn else { return (None, None) };
        if is_black(weight) || !(pdf > 0.0) || !weight.is_finite() {
            return (None, None);
        }
        beta *= weight;
        if sample.reference.is_none() {
            if let (Some(l), false) = (at.guided, delta) {
                let r = luminance(beta) * self.guide.dtree(l).mean_incident();
                sample.reference = (r > 0.0 && r.is_finite()).then_some(r);
            }
        }
        let mut vertex = None;
        if let (Some(l), Some(found)) = (at.guided, found) {
            if sample.records < MAX_RECORDED {
                sample.records += 1;
                let before = sample.radiance;
                vertex = Some(Vertex { leaf: l, slot: found.slot, pdf, beta, before });
            }
        }
        let (p, ng) = (sp.hit.p, sp.hit.ng);
        let last = LastScatter { p, pdf, delta };
        let ray = scene.geometry.spawn_ray(p, ng, wo);
        let depth = at.depth + 1;
        let chain = match (&self.caustics, delta) {
            (None, _) => None,
            (Some(_), false) => {
                Some(ChainSoFar { x: p, pdf, d0: wo, sphere: u32::MAX, stage: Stage::Leaving, prob: 1.0 })
            }
            (Some(spheres), true) => at.chain.and_then(|ch| Self::refracted(spheres, at, ch, wo, pdf)),
        };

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
            let expected = match (sample.reference, at.guided, found) {
                (Some(r), Some(l), Some(found)) => Some(luminance(beta) * self.guide.dtree(l).incident(&found) / r),
                _ => None,
            };
            let by_throughput = max_component(beta).min(0.95);
            let q = match expected {
                Some(e) if e.is_finite() => e.min(0.95).max(by_throughput),
                _ => by_throughput,
            };
            if !(s.next_1d() < q) {
                return (vertex, None); // its record (of nothing) still counts
            }
            beta /= q;
        }
        (vertex, Some(Branch { ray, beta, depth, last, chain }))
    }

    /// The chain `ch` after the delta vertex `at` sent it on along `wo` with probability
    /// `prob`: on, if that was a step of a chain caustic sampling connects (a reflection
    /// off a glass sphere; a refraction into one, a reflection inside, a refraction out).
    fn refracted(spheres: &GlassSpheres, at: &Scatter, mut ch: ChainSoFar, wo: Vec3, prob: f32) -> Option<ChainSoFar> {
        let sphere = spheres.of_shape(at.sp.hit.shape)?;
        let (outside, out_after) = (at.sp.wi.z > 0.0, at.sp.frame.to_local(wo).z > 0.0);
        ch.stage = match (ch.stage, outside, out_after) {
            (Stage::Leaving, true, true) => Stage::Away(-1),
            (Stage::Leaving, true, false) => Stage::Inside(0),
            (Stage::Inside(k), false, false) if k < 1 && ch.sphere == sphere => Stage::Inside(k + 1),
            (Stage::Inside(k), false, true) if ch.sphere == sphere => Stage::Away(k as i8),
            _ => return None,
        };
        ch.sphere = sphere;
        ch.prob *= prob;
        Some(ch)
    }

    /// The weight of a continuation that went through a glass sphere to the light at
    /// `hit` against caustic sampling finding the same path (power heuristic): 1 where
    /// that sampling would not have found it (a light it does not sample, or a chain its
    /// search misses from the path's own two ends).
    fn chain_weight(&self, scene: &Scene, ch: &ChainSoFar, kind: i8, hit: &crate::shape::Hit) -> f32 {
        let (Some(spheres), Some(e)) = (&self.caustics, scene.geometry.shapes[hit.shape as usize].emitter) else {
            return 1.0;
        };
        if !caustics::SAMPLED.contains(&kind) {
            return 1.0;
        }
        let pdf_light = caustics::light_area_pdf(scene, spheres, e);
        if !(pdf_light > 0.0) {
            return 1.0;
        }
        let sphere = &spheres.spheres[ch.sphere as usize];
        let (x, y) = (ch.x.as_dvec3(), hit.p.as_dvec3());
        let (n, found) = caustics::chains(x, y, hit.ng.as_dvec3(), sphere, kind);
        let Some(chain) = caustics::matching(&found[..n], ch.d0.as_dvec3()) else { return 1.0 };
        let pdf_bsdf = ch.pdf as f64 * ch.prob as f64 * chain.jacobian;
        power_heuristic(pdf_bsdf as f32, pdf_light as f32)
    }

    /// Light from an area light through a glass sphere to the vertex `at`: one point on
    /// a light (picked as `path` picks its area light, uniform by area) and one sphere,
    /// connected through every chain between them, each weighed against BSDF sampling.
    fn caustic_light(
        &self,
        scene: &Scene,
        at: &Scatter,
        spheres: &GlassSpheres,
        s: &mut SampleStream,
        c: &mut Counters,
    ) -> Spectrum {
        let u_sphere = s.next_1d();
        let u_light = s.next_1d();
        let u = s.next_2d();
        let k = ((u_sphere * spheres.spheres.len() as f32) as usize).min(spheres.spheres.len() - 1);
        let sphere = &spheres.spheres[k];
        let Some((e, _)) = scene.pick_area_light(u_light) else { return Spectrum::ZERO };
        let pdf_light = caustics::light_area_pdf(scene, spheres, e);
        let (Emitter::Area(light), true) = (&scene.emitters[e as usize], pdf_light > 0.0) else {
            return Spectrum::ZERO;
        };
        let Some((y, ny)) = scene.geometry.shapes[light.shape as usize].sample_area(u) else {
            return Spectrum::ZERO;
        };
        // Light leaves along the normal's side only: none reaches a sphere behind it.
        let (yd, nyd) = (y.as_dvec3(), ny.as_dvec3());
        if nyd.dot(sphere.center - yd) <= -sphere.radius {
            return Spectrum::ZERO;
        }
        let sp = at.sp;
        let mut sum = Spectrum::ZERO;
        for &kind in caustics::SAMPLED {
            // Only chains whose path, found by BSDF sampling, would still be counted
            // (kind + 2 vertices at the sphere, then the light): so every path that
            // chain_weight weighs was also sampled here.
            if at.depth + (kind + 3) as u32 >= self.max_depth {
                continue;
            }
            let (n, found) = caustics::chains(sp.hit.p.as_dvec3(), yd, nyd, sphere, kind);
            for chain in &found[..n] {
                sum += self.connect(scene, at, chain, kind, sphere, (y, ny), pdf_light, c) * light.radiance;
            }
        }
        sum
    }

    /// What the chain `chain` of `kind` by `sphere` brings to the vertex `at` from
    /// the light's point `y` (normal `ny`, picked with density `pdf_light` per area), per
    /// unit radiance, weighed against BSDF sampling.
    #[allow(clippy::too_many_arguments)]
    fn connect(
        &self,
        scene: &Scene,
        at: &Scatter,
        chain: &caustics::Chain,
        kind: i8,
        sphere: &caustics::GlassSphere,
        (y, ny): (Vec3, Vec3),
        pdf_light: f64,
        c: &mut Counters,
    ) -> Spectrum {
        let sp = at.sp;
        let d0 = chain.d0.as_vec3();
        let wo = sp.frame.to_local(d0);
        let f = sp.bsdf.eval(&sp.ctx, sp.wi, wo);
        if is_black(f) {
            return Spectrum::ZERO;
        }
        let glass = scene.geometry.shapes[sphere.shape as usize].bsdf;
        let Bsdf::Dielectric(glass) = &scene.bsdfs[glass as usize] else { return Spectrum::ZERO };
        let (through, prob, exit, exit_n) = match glass.constant_colours() {
            // Untextured glass: the solved chain's points and angles say everything, so
            // only its segments need testing for what blocks them.
            Some(colours) => {
                let Some(values) = chain_values(glass.eta, colours, kind, chain.cos_in as f32) else {
                    return Spectrum::ZERO;
                };
                let (mut from, mut from_n) = (sp.hit.p, sp.hit.ng);
                for p in &chain.at[..chain.hits] {
                    let n = ((*p - sphere.center) / sphere.radius).as_vec3();
                    let p = p.as_vec3();
                    c.shadow_rays += 1;
                    if scene.geometry.occluded(&scene.geometry.spawn_ray_to(from, from_n, p, Some(n))) {
                        return Spectrum::ZERO;
                    }
                    (from, from_n) = (p, n);
                }
                (values.0, values.1, from, from_n)
            }
            None => {
                let Some((through, prob, exit)) = by_sphere(scene, sp, d0, sphere.shape, kind, c) else {
                    return Spectrum::ZERO;
                };
                // A traced chain must agree with the solved one (it does to f32 rounding).
                if !((y - exit.p).normalize().dot(exit.d) > 0.9999) {
                    return Spectrum::ZERO;
                }
                (through, prob, exit.p, exit.ng)
            }
        };
        if !(ny.dot(exit - y) > 0.0) {
            return Spectrum::ZERO; // the light's back
        }
        c.shadow_rays += 1;
        if scene.geometry.occluded(&scene.geometry.spawn_ray_to(exit, exit_n, y, Some(ny))) {
            return Spectrum::ZERO;
        }
        let pdf_bsdf = at.mixture_pdf(self, wo) as f64 * prob as f64 * chain.jacobian;
        let w = power_heuristic(pdf_light as f32, pdf_bsdf as f32);
        f * through * ((chain.jacobian / pdf_light) as f32 * w)
    }
}

/// The throughput of a chain of `kind` by untextured glass of relative index `eta` and
/// (reflectance, transmittance) `colours`, entering at incidence cosine `cos_in`, and
/// its probability under BSDF sampling: as the glass's own sampling weighs each step
/// (Fresnel's reflectance, the same inside by reciprocity; the 1 / eta^2 of entering
/// and the eta^2 of leaving cancel).
fn chain_values(eta: f32, (rs, ts): (Spectrum, Spectrum), kind: i8, cos_in: f32) -> Option<(Spectrum, f32)> {
    let f = crate::bsdf::fresnel::fresnel_dielectric(cos_in, eta).0;
    let (mut value, mut prob) = (Spectrum::ONE, 1.0f32);
    for &(_, crossing) in caustics::steps(kind) {
        let (colour, p) = if crossing { (ts, 1.0 - f) } else { (rs, f) };
        value *= colour * p;
        prob *= p;
    }
    (prob > 0.0).then_some((value, prob))
}

/// Where a traced chain leaves its sphere: the point, its geometric normal, the
/// direction.
struct Exit {
    p: Vec3,
    ng: Vec3,
    d: Vec3,
}

/// Trace from the vertex `sp` along `d0` by the glass sphere `shape` as a chain of
/// `kind` goes (reflected off it, or in, `kind` reflections inside, out): the
/// throughput (its steps' values), their probability under BSDF sampling, and where it
/// leaves. None if something else is hit or the sphere does not send it on so.
fn by_sphere(
    scene: &Scene,
    sp: &ShadingPoint,
    d0: Vec3,
    shape: u32,
    kind: i8,
    c: &mut Counters,
) -> Option<(Spectrum, f32, Exit)> {
    let mut ray = scene.geometry.spawn_ray(sp.hit.p, sp.hit.ng, d0);
    let (mut through, mut prob) = (Spectrum::ONE, 1.0f32);
    let steps = caustics::steps(kind);
    for (i, &(outside, crossing)) in steps.iter().enumerate() {
        c.rays += 1;
        let hit = scene.intersect(&ray).filter(|h| h.shape == shape)?;
        let at = ShadingPoint::new(scene, hit, ray.d);
        let Bsdf::Dielectric(glass) = at.bsdf else { return None };
        if (at.wi.z > 0.0) != outside {
            return None;
        }
        let (wo, weight, p) = if crossing { glass.transmit(&at.ctx, at.wi)? } else { glass.reflect(&at.ctx, at.wi)? };
        through *= weight * p;
        prob *= p;
        let d = at.frame.to_world(wo);
        if i + 1 == steps.len() {
            return Some((through, prob, Exit { p: hit.p, ng: hit.ng, d }));
        }
        ray = scene.geometry.spawn_ray(hit.p, hit.ng, d);
    }
    None
}

impl Integrator for GuidedIntegrator {
    fn li(&self, scene: &Scene, ray: Ray, s: &mut SampleStream, c: &mut Counters) -> Spectrum {
        let mut sample = CameraSample {
            radiance: Spectrum::ZERO,
            valid: scene.environment.is_some() && !self.hide_emitters,
            reference: None,
            split_reference: None,
            records: 0,
            branches: 1,
        };
        let last = LastScatter { p: ray.o, pdf: 0.0, delta: true };
        let start = Branch { ray, beta: Spectrum::ONE, depth: 0, last, chain: None };
        self.walk(scene, start, None, s, c, &mut sample);
        c.valid = sample.valid;
        if sample.valid {
            sample.radiance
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
