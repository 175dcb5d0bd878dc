//! Integrators: estimate the radiance arriving along a camera ray.
//!
//! They are few and called once per camera sample, so a trait object is fine.

pub mod caustics;
pub mod direct;
pub mod guided;
pub mod path;
pub mod volpath;

use crate::bsdf::{Bsdf, ShadingCtx};
use crate::guiding::{Guide, GuideStats};
use crate::math::{Frame, Spectrum, Vec3};
use crate::sampler::SampleStream;
use crate::scene::{IntegratorKind, Scene};
use crate::shape::{Hit, Ray};
use std::sync::Arc;

/// Ray counts, kept per thread and summed at the end.
#[derive(Debug, Default, Clone, Copy)]
pub struct Counters {
    pub rays: u64,
    pub shadow_rays: u64,
    /// Set by `li` for the sample it just traced: is it a valid sample in Mitsuba's
    /// sense (for `direct`: the camera ray met a surface; for `path`, see there)? The
    /// film's alpha channel is this coverage.
    pub valid: bool,
}

pub trait Integrator: Send + Sync {
    /// Radiance along `ray`. May return a non-finite value; the caller discards it.
    fn li(&self, scene: &Scene, ray: Ray, s: &mut SampleStream, c: &mut Counters) -> Spectrum;

    /// For an integrator that learns as it renders (`guided`), the integrator for the
    /// next round, built from what this one learned over the samples it rendered; None
    /// for one that does not learn (its samples may then be rendered in any grouping).
    fn next_round(&self) -> Option<Box<dyn Integrator>> {
        None
    }

    /// Whether it learns in rounds ([`Integrator::next_round`] gives Some): its samples
    /// must then be rendered round by round over the whole image
    /// ([`crate::render::learning_rounds`]).
    fn learns(&self) -> bool {
        false
    }

    /// A learning integrator's guide: the one its samples follow and record into.
    fn guide(&self) -> Option<Arc<Guide>> {
        None
    }

    /// A learning integrator's records over the samples it rendered so far (the farm
    /// sends a unit's beside its partial).
    fn recorded(&self) -> Option<GuideStats> {
        None
    }

    /// The same learning integrator following `guide` (a round's guide, rebuilt on a
    /// farm worker from the rounds before), with nothing recorded yet.
    fn guided_by(&self, _guide: Arc<Guide>) -> Option<Box<dyn Integrator>> {
        None
    }
}

pub fn create(scene: &Scene) -> Box<dyn Integrator> {
    let spec = &scene.integrator;
    match spec.kind {
        IntegratorKind::Path => Box::new(path::PathIntegrator {
            max_depth: spec.max_depth,
            rr_depth: spec.rr_depth,
            hide_emitters: spec.hide_emitters,
        }),
        IntegratorKind::Guided => Box::new(guided::GuidedIntegrator::new(
            scene,
            std::sync::Arc::new(crate::guiding::Guide::initial(scene.geometry.bounds_min, scene.geometry.bounds_max)),
        )),
        IntegratorKind::VolPath => Box::new(volpath::VolPathIntegrator {
            max_depth: spec.max_depth,
            rr_depth: spec.rr_depth,
            hide_emitters: spec.hide_emitters,
        }),
        IntegratorKind::Direct => Box::new(direct::DirectIntegrator {
            emitter_samples: spec.emitter_samples,
            bsdf_samples: spec.bsdf_samples,
            hide_emitters: spec.hide_emitters,
        }),
    }
}

/// The next surface along a path's `ray`: for the camera ray (`camera`), past hidden
/// emitters as [`Scene::intersect_camera`] goes; otherwise the closest hit. Counts the ray.
#[inline]
pub fn next_hit(scene: &Scene, ray: &Ray, camera: bool, hide_emitters: bool, c: &mut Counters) -> Option<Hit> {
    if camera {
        scene.intersect_camera(ray, hide_emitters, &mut c.rays)
    } else {
        c.rays += 1;
        scene.intersect(ray)
    }
}

/// The last scattering of a path: where it was, and the density (or delta-ness) of the
/// direction it drew, so that the emitter its continuation reaches is weighted against
/// sampling that emitter from there (power heuristic; weight 1 after a delta lobe).
#[derive(Debug, Clone, Copy)]
pub struct LastScatter {
    pub p: Vec3,
    pub pdf: f32,
    pub delta: bool,
}

impl LastScatter {
    /// `beta` times the radiance the area light at `hit` sends back along `d`, weighted
    /// against `path`'s light sampling.
    #[inline]
    pub fn emitted(&self, scene: &Scene, hit: &Hit, d: Vec3, beta: Spectrum) -> Spectrum {
        self.emitted_picked(scene, hit, d, beta, |e| scene.area_lights.prob[e as usize])
    }

    /// The same, weighted against light sampling that picks emitter `e` from here with
    /// probability `selection(e)`.
    #[inline]
    pub fn emitted_picked(
        &self,
        scene: &Scene,
        hit: &Hit,
        d: Vec3,
        beta: Spectrum,
        selection: impl Fn(u32) -> f32,
    ) -> Spectrum {
        let Some(e) = scene.geometry.shapes[hit.shape as usize].emitter else { return Spectrum::ZERO };
        let em = &scene.emitters[e as usize];
        let le = em.eval_hit(&scene.geometry, hit, -d);
        if crate::math::is_black(le) {
            return Spectrum::ZERO;
        }
        let w = if self.delta {
            1.0
        } else {
            let pdf_light = em.pdf_hit(&scene.geometry, self.p, hit) * selection(e);
            crate::math::power_heuristic(self.pdf, pdf_light)
        };
        beta * le * w
    }

    /// `beta` times the environment's radiance along `d`, weighted.
    pub fn environment(&self, scene: &Scene, d: Vec3, beta: Spectrum) -> Spectrum {
        let Some(env) = scene.environment.map(|e| &scene.emitters[e as usize]) else { return Spectrum::ZERO };
        if self.delta {
            return beta * env.eval_env(d);
        }
        let (le, pdf) = env.eval_and_pdf_env(d);
        beta * le * crate::math::power_heuristic(self.pdf, pdf)
    }
}

/// A surface hit prepared for shading: its BSDF, local frame and incident direction.
pub struct ShadingPoint<'a> {
    pub hit: Hit,
    pub frame: Frame,
    pub wi: Vec3,
    pub ctx: ShadingCtx<'a>,
    pub bsdf: &'a Bsdf,
}

impl<'a> ShadingPoint<'a> {
    pub fn new(scene: &'a Scene, hit: Hit, ray_d: Vec3) -> Self {
        let frame = Frame::from_normal_tangent(hit.ns, hit.dpdu);
        let wi = frame.to_local(-ray_d);
        let ctx = ShadingCtx {
            uv: hit.uv,
            frame,
            dpdu: hit.dpdu,
            dpdv: hit.dpdv,
            ng: hit.ng,
            mesh: scene.geometry.mesh_of(&hit),
            prim: hit.prim,
            bary: hit.bary,
        };
        ShadingPoint { hit, frame, wi, ctx, bsdf: scene.bsdf_of(&hit) }
    }
}
