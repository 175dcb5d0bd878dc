//! BSDFs: how light scatters at a surface.
//!
//! # Contract (every variant)
//! - Directions are in the local shading frame (z = shading normal) and both point
//!   away from the surface: `wi` towards where the light path came from (the camera
//!   side), `wo` the scattered direction.
//! - `eval(ctx, wi, wo)` returns f(wi, wo) * |cos theta_o|. It is zero for pairs that
//!   only a delta lobe connects, and for sides a one-sided BSDF does not scatter to.
//! - `pdf(ctx, wi, wo)` is the solid-angle density with which `sample` picks `wo`,
//!   counting only non-delta lobes (zero if `wo` can only come from a delta lobe).
//! - `sample(ctx, wi, u1, u2)` returns `None` when the path ends (absorbed, or `wi`
//!   on a side the BSDF does not handle). Otherwise `weight` = f * |cos theta_o| / pdf
//!   (for a delta lobe: the lobe's throughput, e.g. the Fresnel term), `pdf` the density
//!   of the sampled lobe(s) (1 by convention for a delta lobe, where `delta` is set),
//!   and `eta` the relative index of refraction crossed (1 for reflection). `null` marks
//!   a crossing of the surface unchanged (`wo = -wi`, a delta lobe) that Mitsuba does
//!   not count as scattering (see the path integrator).
//! - No method ever returns NaN or a negative value for finite inputs.

pub mod blendbsdf;
pub mod bumpmap;
pub mod conductor;
pub mod dielectric;
pub mod diffuse;
pub mod fresnel;
pub mod mask;
pub mod microfacet;
pub mod normalmap;
pub mod null;
pub mod perturbed;
pub mod plastic;
pub mod pplastic;
pub mod principled;
pub mod principled_common;
pub mod principledthin;
pub mod roughconductor;
pub mod roughdielectric;
pub mod roughplastic;
pub mod thindielectric;
pub mod twosided;

use crate::math::{Spectrum, Vec2, Vec3};
use crate::texture::Texture;
pub use blendbsdf::BlendBsdf;
pub use bumpmap::BumpMap;
pub use conductor::Conductor;
pub use dielectric::Dielectric;
pub use diffuse::Diffuse;
pub use mask::Mask;
pub use normalmap::NormalMap;
pub use null::Null;
use perturbed::FramePerturbing;
pub use plastic::Plastic;
pub use pplastic::PPlastic;
pub use principled::Principled;
pub use principledthin::PrincipledThin;
pub use roughconductor::RoughConductor;
pub use roughdielectric::RoughDielectric;
pub use roughplastic::RoughPlastic;
pub use thindielectric::ThinDielectric;
pub use twosided::TwoSided;

/// What a BSDF may look up: the hit's uv for textures, and for the adapters that
/// perturb the shading frame (`bumpmap`, `normalmap`) the surface's derivatives and
/// geometric normal in world space with the shading frame they are local to (kept as
/// they are, so that a scene without such adapters pays no transform for them).
#[derive(Debug, Clone, Copy)]
pub struct ShadingCtx<'a> {
    pub uv: Vec2,
    /// The (possibly perturbed) shading frame the BSDF's directions are local to.
    pub frame: crate::math::Frame,
    pub dpdu: Vec3,
    pub dpdv: Vec3,
    pub ng: Vec3,
    /// The mesh hit, its triangle and barycentrics (b1, b2): for `mesh_attribute`.
    pub mesh: Option<&'a crate::shape::mesh::Mesh>,
    pub prim: u32,
    pub bary: Vec2,
}

impl ShadingCtx<'static> {
    /// A flat surface whose local frame is its uv frame, on no mesh (for tests and tools).
    pub const fn at_uv(uv: Vec2) -> Self {
        ShadingCtx {
            uv,
            frame: crate::math::Frame { s: Vec3::X, t: Vec3::Y, n: Vec3::Z },
            dpdu: Vec3::X,
            dpdv: Vec3::Y,
            ng: Vec3::Z,
            mesh: None,
            prim: 0,
            bary: Vec2::ZERO,
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub struct BsdfSample {
    pub wo: Vec3,
    pub weight: Spectrum,
    pub pdf: f32,
    pub eta: f32,
    pub delta: bool,
    /// The surface was crossed unchanged (a null lobe: `mask`, `null`); `delta` is set too.
    pub null: bool,
}

#[derive(Debug, Clone)]
pub enum Bsdf {
    Diffuse(Diffuse),
    TwoSided(TwoSided),
    Conductor(Conductor),
    RoughConductor(RoughConductor),
    Dielectric(Dielectric),
    ThinDielectric(ThinDielectric),
    RoughDielectric(RoughDielectric),
    Plastic(Plastic),
    RoughPlastic(Box<RoughPlastic>),
    PPlastic(Box<PPlastic>),
    Principled(Box<Principled>),
    PrincipledThin(Box<PrincipledThin>),
    Blend(BlendBsdf),
    Mask(Mask),
    Null(Null),
    BumpMap(BumpMap),
    NormalMap(NormalMap),
}

/// Forward a method call to whichever variant this is (static dispatch, no vtable).
macro_rules! forward {
    ($self:ident, $b:ident => $e:expr) => {
        match $self {
            Bsdf::Diffuse($b) => $e,
            Bsdf::TwoSided($b) => $e,
            Bsdf::Conductor($b) => $e,
            Bsdf::RoughConductor($b) => $e,
            Bsdf::Dielectric($b) => $e,
            Bsdf::ThinDielectric($b) => $e,
            Bsdf::RoughDielectric($b) => $e,
            Bsdf::Plastic($b) => $e,
            Bsdf::RoughPlastic($b) => $e,
            Bsdf::PPlastic($b) => $e,
            Bsdf::Principled($b) => $e,
            Bsdf::PrincipledThin($b) => $e,
            Bsdf::Blend($b) => $e,
            Bsdf::Mask($b) => $e,
            Bsdf::Null($b) => $e,
            Bsdf::BumpMap($b) => $e,
            Bsdf::NormalMap($b) => $e,
        }
    };
}

impl Bsdf {
    #[inline]
    pub fn eval(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> Spectrum {
        forward!(self, b => b.eval(ctx, wi, wo))
    }
    #[inline]
    pub fn pdf(&self, ctx: &ShadingCtx, wi: Vec3, wo: Vec3) -> f32 {
        forward!(self, b => b.pdf(ctx, wi, wo))
    }
    #[inline]
    pub fn sample(&self, ctx: &ShadingCtx, wi: Vec3, u1: f32, u2: Vec2) -> Option<BsdfSample> {
        forward!(self, b => b.sample(ctx, wi, u1, u2))
    }
    /// True if some lobe is not a delta (so light sampling can contribute).
    pub fn has_smooth(&self) -> bool {
        forward!(self, b => b.has_smooth())
    }

    /// How much light passes straight through the surface (Mitsuba's
    /// `eval_null_transmission`): 1 for `null`, 1 - opacity for a `mask`, else 0.
    /// `volpath`'s shadow rays pass surfaces by it.
    pub fn null_transmission(&self, ctx: &ShadingCtx) -> Spectrum {
        match self {
            Bsdf::Null(_) => Spectrum::ONE,
            Bsdf::Mask(m) => Spectrum::splat(1.0 - m.opacity.eval_fraction(ctx)),
            _ => Spectrum::ZERO,
        }
    }

    /// The BSDFs this one wraps or blends (empty for a plain BSDF): the one recursion
    /// that checks over a BSDF tree walk.
    pub fn children(&self) -> &[Bsdf] {
        match self {
            Bsdf::TwoSided(b) => &b.sides[..],
            Bsdf::Blend(b) => &b.nested[..],
            Bsdf::Mask(b) => std::slice::from_ref(&*b.nested),
            Bsdf::BumpMap(b) => std::slice::from_ref(&*b.nested),
            Bsdf::NormalMap(b) => std::slice::from_ref(&*b.nested),
            Bsdf::Diffuse(_)
            | Bsdf::Conductor(_)
            | Bsdf::RoughConductor(_)
            | Bsdf::Dielectric(_)
            | Bsdf::ThinDielectric(_)
            | Bsdf::RoughDielectric(_)
            | Bsdf::Plastic(_)
            | Bsdf::RoughPlastic(_)
            | Bsdf::PPlastic(_)
            | Bsdf::Principled(_)
            | Bsdf::PrincipledThin(_)
            | Bsdf::Null(_) => &[],
        }
    }

    /// Every texture this BSDF reads, nested BSDFs' included (for checks at load).
    pub fn textures(&self) -> Vec<&Texture> {
        let mut out = Vec::new();
        self.collect_textures(&mut out);
        out
    }
    fn collect_textures<'s>(&'s self, out: &mut Vec<&'s Texture>) {
        match self {
            Bsdf::Diffuse(b) => out.push(&b.reflectance),
            Bsdf::Conductor(b) => out.extend([&b.eta, &b.k, &b.specular_reflectance]),
            Bsdf::RoughConductor(b) => {
                out.extend([&b.microfacet.alpha_u, &b.microfacet.alpha_v, &b.eta, &b.k, &b.specular_reflectance])
            }
            Bsdf::Dielectric(b) => out.extend([&b.specular_reflectance, &b.specular_transmittance]),
            Bsdf::ThinDielectric(b) => out.extend([&b.specular_reflectance, &b.specular_transmittance]),
            Bsdf::RoughDielectric(b) => out.extend([
                &b.microfacet.alpha_u,
                &b.microfacet.alpha_v,
                &b.specular_reflectance,
                &b.specular_transmittance,
            ]),
            Bsdf::Plastic(b) => out.extend([&b.diffuse_reflectance, &b.specular_reflectance]),
            Bsdf::RoughPlastic(b) => out.extend([&b.diffuse_reflectance, &b.specular_reflectance]),
            Bsdf::PPlastic(b) => out.extend([
                &b.microfacet.alpha_u,
                &b.microfacet.alpha_v,
                &b.diffuse_reflectance,
                &b.specular_reflectance,
            ]),
            Bsdf::Principled(b) => out.extend(b.textures()),
            Bsdf::PrincipledThin(b) => out.extend(b.textures()),
            Bsdf::Blend(b) => out.push(&b.weight),
            Bsdf::Mask(b) => out.push(&b.opacity),
            Bsdf::NormalMap(b) => out.push(&b.normals),
            Bsdf::TwoSided(_) | Bsdf::Null(_) | Bsdf::BumpMap(_) => {}
        }
        self.children().iter().for_each(|c| c.collect_textures(out));
    }
}
