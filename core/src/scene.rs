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
    /// The colour channels written: RGB, or Mitsuba's `luminance` (Y) or `xyz`.
    pub channels: crate::imageio::Channels,
    /// Also take samples beyond the image's edges, within the filter's margin, so that
    /// edge pixels receive the splats of their outside neighbours (Mitsuba's
    /// `sample_border`).
    pub sample_border: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntegratorKind {
    Path,
    /// `path` with path guiding, learned in rounds.
    Guided,
    /// `path` through participating media.
    VolPath,
    Direct,
}

/// How `path` picks the one area light it samples at a vertex.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LightSelection {
    /// By estimated power (area x mean radiance), a tenth of the probability spread
    /// evenly so that no light is starved (a dim lamp next to a surface): the default.
    Power,
    /// Every area light alike, as Mitsuba picks them.
    Uniform,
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
    /// `path`: `<string name="light_selection" value="power|uniform"/>` (a kestrel
    /// parameter; default power).
    pub light_selection: LightSelection,
    /// `guided`: the share of BSDF sampling where the guide has learned something.
    pub bsdf_fraction: f32,
    /// `guided`: `<string name="light_sampling" value="one|each"/>`: one light sample
    /// among all lights, picked per vertex ([`crate::emitter::LightPicker::pick_at`];
    /// true, the default), or `path`'s rule (every point light, one area light).
    pub one_light_sample: bool,
    /// `guided`: `<boolean name="splitting" value="true|false"/>` (default true): split a path where
    /// it is expected to bring back more than its share (adjoint-driven splitting).
    pub splitting: bool,
    /// `guided`: `<boolean name="caustics" value="true|false"/>` (default false): also find
    /// light through smooth glass spheres from the light's side
    /// ([`crate::integrator::caustics`]).
    pub caustics: bool,
}

pub struct Scene {
    pub geometry: Geometry,
    pub bsdfs: Vec<Bsdf>,
    pub emitters: Vec<Emitter>,
    /// How `path` picks its one area light (by its `light_selection`).
    pub area_lights: crate::emitter::LightPicker,
    /// How `guided` picks its one light among every light but the environment.
    pub all_lights: crate::emitter::LightPicker,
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
    /// Participating media (shapes and the camera refer to them by index).
    pub media: Vec<crate::medium::Medium>,
    /// The medium around the camera.
    pub camera_medium: Option<u32>,
}

impl Scene {
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.geometry.intersect(ray)
    }

    /// The first surface a camera ray meets, passing through area emitters when
    /// `hide_emitters` is set, as Mitsuba 3.9.1 does (a hidden light is not there for
    /// the camera: what is behind it shows). Counts the rays it traces.
    pub fn intersect_camera(&self, ray: &Ray, hide_emitters: bool, rays: &mut u64) -> Option<Hit> {
        *rays += 1;
        let mut hit = self.intersect(ray)?;
        if !hide_emitters {
            return Some(hit);
        }
        // Bounded, so that a pathological stack of coplanar lights cannot loop forever.
        for _ in 0..64 {
            if self.emitter_of(&hit).is_none() {
                return Some(hit);
            }
            *rays += 1;
            hit = self.intersect(&self.geometry.spawn_ray(hit.p, hit.ng, ray.d))?;
        }
        None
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

    /// The area light for `u` in [0, 1): its index into `emitters` and its probability.
    #[inline]
    pub fn pick_area_light(&self, u: f32) -> Option<(u32, f32)> {
        self.area_lights.pick(u)
    }

    pub fn emitter_of(&self, hit: &Hit) -> Option<&Emitter> {
        self.geometry.shapes[hit.shape as usize].emitter.map(|e| &self.emitters[e as usize])
    }

    /// `path`'s area-light selection and `guided`'s selection among all lights (per
    /// vertex where there are few): `area` and `bounds` give a shape's area and bounding
    /// sphere, `radius` the scene's.
    pub fn light_pickers(
        emitters: &[Emitter],
        area: impl Fn(u32) -> f32,
        bounds: impl Fn(u32) -> (Vec3, f32),
        radius: f32,
        rule: LightSelection,
    ) -> (crate::emitter::LightPicker, crate::emitter::LightPicker) {
        let lit = |e: &Emitter| match e {
            Emitter::Area(a) => area(a.shape) > 0.0,
            e => e.is_delta(),
        };
        let area_lights = (0..emitters.len() as u32)
            .filter(|&e| matches!(emitters[e as usize], Emitter::Area(_)) && lit(&emitters[e as usize]))
            .collect();
        let all: Vec<u32> = (0..emitters.len() as u32).filter(|&e| lit(&emitters[e as usize])).collect();
        // path's weights: area x mean radiance (the common factor pi left out).
        let area_power = |e: u32| match &emitters[e as usize] {
            Emitter::Area(a) => {
                let r = a.radiance;
                area(a.shape) as f64 * (r.x + r.y + r.z) as f64 / 3.0
            }
            _ => 0.0,
        };
        let power = |e: u32| emitters[e as usize].estimated_power(&area, radius);
        let reach = |e: u32| emitters[e as usize].reach(e, &area, &bounds);
        (
            crate::emitter::LightPicker::new(emitters.len(), area_lights, area_power, rule),
            crate::emitter::LightPicker::new(emitters.len(), all, power, rule).per_vertex(rule, reach),
        )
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
