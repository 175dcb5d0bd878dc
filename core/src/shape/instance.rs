//! Instancing: a `shapegroup` declared once and placed by any number of `instance`s,
//! through a two-level BVH (the scene's tree holds one box per instance; each group
//! has its own tree, shared by all its instances through an `Arc`), so memory grows
//! with the unique geometry, not with the instances.
//!
//! ```xml
//! <shape type="shapegroup" id="tree">
//!     <shape type="ply"> ... </shape>        <!-- any shapes, with their BSDFs -->
//! </shape>
//! <shape type="instance">
//!     <ref id="tree"/>
//!     <transform name="to_world"> ... </transform>
//! </shape>
//! ```
//! As in Mitsuba, a shape group holds no emitters and no other groups or instances.

use super::{Geometry, Hit, Ray};
use crate::math::{Mat3, Mat4, Vec2, Vec3};
use std::sync::Arc;

#[derive(Clone)]
pub struct Instance {
    pub group: Arc<Geometry>,
    pub to_world: Mat4,
    pub to_local: Mat4,
    /// Inverse transpose of `to_world`'s linear part, for normals.
    normal_to_world: Mat3,
}

impl std::fmt::Debug for Instance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Instance").field("prims", &self.group.prim_count()).field("to_world", &self.to_world).finish()
    }
}

impl Instance {
    pub fn new(group: Arc<Geometry>, to_world: Mat4) -> Self {
        let to_local = to_world.inverse();
        let normal_to_world = Mat3::from_mat4(to_local).transpose();
        Instance { group, to_world, to_local, normal_to_world }
    }

    /// The ray in the group's space with a unit direction, and the factor that turns
    /// its distances back into the world ray's parameter (world t = local t / factor).
    fn local_ray(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> (Ray, f32) {
        let dl = self.to_local.transform_vector3(d);
        let len = dl.length();
        let ray = Ray { o: self.to_local.transform_point3(o), d: dl / len, tmin: tmin * len, tmax: tmax * len };
        (ray, len)
    }

    /// World ray parameter of the nearest hit in (tmin, tmax).
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        let (ray, len) = self.local_ray(o, d, tmin, tmax);
        match self.group.closest(&ray) {
            Some((t, ..)) if len > 0.0 => t / len,
            _ => f32::INFINITY,
        }
    }

    /// The hit at world parameter `t` (found by [`Self::intersect`]), in world space.
    pub fn hit(&self, ray: &Ray, t: f32) -> Hit {
        let (local, len) = self.local_ray(ray.o, ray.d, ray.tmin, ray.tmax);
        // The same traversal as `intersect` made: the same closest primitive.
        let (tl, pid, bary) = self.group.closest(&local).unwrap_or((t * len, 0, Vec2::splat(1.0 / 3.0)));
        let h = self.group.hit_record(pid, &local, tl, bary);
        let n = |v: Vec3| (self.normal_to_world * v).normalize_or(v);
        Hit {
            t,
            p: self.to_world.transform_point3(h.p),
            ng: n(h.ng),
            ns: n(h.ns),
            uv: h.uv,
            dpdu: self.to_world.transform_vector3(h.dpdu),
            dpdv: self.to_world.transform_vector3(h.dpdv),
            shape: h.shape,
            bsdf: h.bsdf,
            prim: h.prim,
            bary: h.bary,
            inner: h.inner,
        }
    }

    /// Corners of the group's bounds in world space.
    pub fn world_corners(&self) -> [Vec3; 8] {
        let (lo, hi) = (self.group.bounds_min, self.group.bounds_max);
        std::array::from_fn(|i| {
            let c = Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            self.to_world.transform_point3(c)
        })
    }
}

/// `type="instance"`: one `<ref>` to a shape group and a `to_world`.
pub fn load<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    let group = p.object("shape")?.ok_or_else(|| p.err("needs a <ref> to a shapegroup"))?;
    let group = b.shape_group(group)?;
    let to_world = crate::loader::shapes::to_world(p)?;
    if !(to_world.determinant().abs() > 0.0) || !to_world.is_finite() {
        return Err(p.err("to_world of an instance must be invertible"));
    }
    Ok(super::ShapeGeom::Instance(Box::new(Instance::new(group, to_world.as_mat4()))))
}

/// `type="shapegroup"` reached as a shape to render: groups are only declared and
/// placed by instances.
pub fn load_group<'a>(
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    Err(p.err("a shapegroup is declared at the top level (with an id) and placed by <shape type=\"instance\">"))
}
