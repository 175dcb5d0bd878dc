//! A loaded scene: geometry with its BVH, materials, lights, camera and settings.

use crate::bsdf::Bsdf;
use crate::camera::Camera;
use crate::emitter::{Emitter, LightSample};
use crate::film::{Filter, Rect};
use crate::math::{Vec2, Vec3};
use crate::shape::{Geometry, Hit, Ray};
use std::path::PathBuf;

#[derive(Debug, Clone)]
pub struct FilmSpec {
    /// Full film size; the rendered image is the crop window.
    pub width: u32,
    pub height: u32,
    pub crop: Rect,
    pub filter: Filter,
    /// Write an alpha channel (coverage, as Mitsuba computes it): the file asked for an
    /// alpha pixel format.
    pub alpha: bool,
    /// Also take samples beyond the image's edges, within the filter's margin, so that
    /// edge pixels receive the splats of their outside neighbours (Mitsuba's
    /// `sample_border`).
    pub sample_border: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntegratorKind {
    Path,
    Direct,
}

#[derive(Debug, Clone)]
pub struct IntegratorSpec {
    pub kind: IntegratorKind,
    /// Mitsuba's meaning: 1 = emitters seen directly, 2 = direct light; capped at 64.
    pub max_depth: u32,
    pub rr_depth: u32,
    pub hide_emitters: bool,
    /// `direct`: samples per light and BSDF samples (both >= 1: MIS-combined).
    pub emitter_samples: u32,
    pub bsdf_samples: u32,
    /// The name the user asked for (path, direct, direct_bsdf).
    pub name: String,
}

pub struct Scene {
    pub geometry: Geometry,
    pub bsdfs: Vec<Bsdf>,
    pub emitters: Vec<Emitter>,
    /// Indices into `emitters`.
    pub area_lights: Vec<u32>,
    pub delta_lights: Vec<u32>,
    pub environment: Option<u32>,
    pub camera: Camera,
    pub film: FilmSpec,
    pub spp: u32,
    pub seed: u64,
    pub sampler: crate::sampler::SamplerKind,
    pub integrator: IntegratorSpec,
    /// Every file the scene read (scene, includes, meshes, textures).
    pub files: Vec<PathBuf>,
    /// Seconds spent building the acceleration structure.
    pub bvh_seconds: f64,
}

impl Scene {
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.geometry.intersect(ray)
    }

    /// Is the light sample visible from surface point `p` with geometric normal `ng`?
    pub fn visible(&self, p: Vec3, ng: Vec3, ls: &LightSample) -> bool {
        let ray = if ls.dist.is_infinite() {
            self.geometry.spawn_ray(p, ng, ls.wi)
        } else {
            self.geometry.spawn_ray_to(p, ng, ls.p, ls.n)
        };
        !self.geometry.occluded(&ray)
    }

    pub fn emitter_of(&self, hit: &Hit) -> Option<&Emitter> {
        self.geometry.shapes[hit.shape as usize].emitter.map(|e| &self.emitters[e as usize])
    }

    pub fn bsdf_of(&self, hit: &Hit) -> &Bsdf {
        &self.bsdfs[hit.bsdf as usize]
    }

    /// For each image pixel, the index of the shape its centre ray hits first (pinhole).
    pub fn shape_mask(&self) -> Vec<Option<u32>> {
        let crop = self.film.crop;
        let mut out = Vec::with_capacity(crop.area() as usize);
        for y in 0..crop.h {
            for x in 0..crop.w {
                let pos = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let ray = self.camera.sample_ray(self.film_position(pos), Vec2::splat(0.5));
                out.push(self.intersect(&ray).map(|h| h.shape));
            }
        }
        out
    }

    /// Film position in [0,1]^2 of the full film for a position in crop pixels.
    pub fn film_position(&self, crop_pos: Vec2) -> Vec2 {
        Vec2::new(
            (self.film.crop.x0 as f32 + crop_pos.x) / self.film.width as f32,
            (self.film.crop.y0 as f32 + crop_pos.y) / self.film.height as f32,
        )
    }
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("shapes", &self.geometry.shapes.len())
            .field("primitives", &self.geometry.prim_count())
            .field("emitters", &self.emitters.len())
            .field("film", &self.film)
            .field("spp", &self.spp)
            .field("integrator", &self.integrator)
            .finish()
    }
}
