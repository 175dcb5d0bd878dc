//! Shapes and the acceleration structure over all of them.
//!
//! Meshes (`obj`, `ply`, `rectangle`, `cube`) are triangles in one obvhs CWBVH (built
//! by `bvh.rs`), analytic `sphere`, `disk` and `cylinder` primitives sit in the same
//! tree as boxes.

mod bvh;
pub mod cube;
pub mod cylinder;
pub mod disk;
mod huge_pages;
pub mod instance;
pub mod mesh;
pub mod obj;
pub mod ply;
pub mod rectangle;
pub mod serialized;
pub mod sphere;
mod traverse;
#[cfg(target_arch = "x86_64")]
mod triangle_group;

use crate::math::{warp, Vec2, Vec3, Vec3A};
use cylinder::Cylinder;
use disk::Disk;
use instance::Instance;
use mesh::Mesh;
use obvhs::{aabb::Aabb, cwbvh::CwBvh, ray::RayHit};
use rayon::prelude::*;
use sphere::Sphere;

#[derive(Debug, Clone)]
pub enum ShapeGeom {
    Mesh(Mesh),
    Sphere(Sphere),
    Disk(Disk),
    Cylinder(Cylinder),
    /// A shape group placed by a transform (its geometry shared by every instance).
    Instance(Box<Instance>),
}

#[derive(Debug, Clone)]
pub struct Shape {
    pub geom: ShapeGeom,
    pub bsdf: u32,
    pub emitter: Option<u32>,
    /// Cumulative triangle areas, only for mesh emitters (sampling by area).
    pub area_cdf: Vec<f32>,
    /// Each triangle's unit normal by its winding, only for mesh emitters: worked out
    /// once (as [`Mesh::face_normal`] does) rather than for every light sample, where
    /// its square root and division sat on the sample's chain of dependent operations.
    face_normals: Vec<Vec3>,
    pub area: f32,
    /// The `id` the scene file gave it, for naming image regions.
    pub id: Option<String>,
    /// The media inside and outside it (indices into the scene's media): crossing its
    /// surface along the normal enters `exterior`, against it `interior`.
    pub interior: Option<u32>,
    pub exterior: Option<u32>,
}

impl Shape {
    pub fn new(geom: ShapeGeom, bsdf: u32, emitter: Option<u32>) -> Self {
        let mut s = Shape {
            geom,
            bsdf,
            emitter,
            area_cdf: Vec::new(),
            face_normals: Vec::new(),
            area: 0.0,
            id: None,
            interior: None,
            exterior: None,
        };
        s.area = match &s.geom {
            ShapeGeom::Mesh(m) => {
                let mut sum = 0.0f64;
                m.for_each_tri_area(|a| sum += a as f64);
                sum as f32
            }
            ShapeGeom::Sphere(sp) => sp.area(),
            ShapeGeom::Disk(d) => d.area,
            ShapeGeom::Cylinder(c) => c.area,
            ShapeGeom::Instance(_) => 0.0,
        };
        if emitter.is_some() {
            if let ShapeGeom::Mesh(m) = &s.geom {
                let mut acc = 0.0f64;
                s.area_cdf.reserve_exact(m.indices.len());
                m.for_each_tri_area(|a| {
                    acc += a as f64;
                    s.area_cdf.push(acc as f32)
                });
                s.face_normals =
                    (0..m.indices.len()).into_par_iter().with_min_len(1 << 12).map(|i| m.face_normal(i)).collect();
            }
        }
        s
    }

    /// Sample a point on the shape for a receiver at `r`: (point, normal, solid-angle pdf).
    #[inline]
    pub fn sample_direction(&self, r: Vec3, u: Vec2) -> Option<(Vec3, Vec3, f32)> {
        self.sample_point::<false>(r, u).map(|(p, n, pdf, _)| (p, n, pdf))
    }

    /// As [`Self::sample_direction`], with the texture coordinates of the point (what a
    /// hit there would have), for textured emitters.
    pub fn sample_direction_uv(&self, r: Vec3, u: Vec2) -> Option<(Vec3, Vec3, f32, Vec2)> {
        self.sample_point::<true>(r, u)
    }

    /// The sampling behind both: the uv is worked out only when `UV` (else zero), so
    /// untextured lights pay nothing for it.
    #[inline]
    fn sample_point<const UV: bool>(&self, r: Vec3, u: Vec2) -> Option<(Vec3, Vec3, f32, Vec2)> {
        if let ShapeGeom::Sphere(s) = &self.geom {
            let (p, n, pdf) = s.sample_direction(r, u)?;
            return Some((p, n, pdf, if UV { s.uv_at(p).0 } else { Vec2::ZERO }));
        }
        let (p, n, uv) = self.position::<UV>(u)?;
        let to = p - r;
        let d2 = to.length_squared();
        let cos = (to.dot(n)).abs() / d2.sqrt();
        if !(cos > 0.0) || !(d2 > 0.0) {
            return None;
        }
        Some((p, n, d2 / (cos * self.area), uv))
    }

    /// A point uniform by area over the whole shape (density 1 / `area`, also on a
    /// sphere, which [`Self::sample_direction`] samples by its cone): (point, normal).
    pub fn sample_area(&self, u: Vec2) -> Option<(Vec3, Vec3)> {
        self.position::<false>(u).map(|(p, n, _)| (p, n))
    }

    /// A point uniform by area, its normal and (when `UV`) its uv.
    #[inline]
    fn position<const UV: bool>(&self, u: Vec2) -> Option<(Vec3, Vec3, Vec2)> {
        Some(match &self.geom {
            ShapeGeom::Sphere(s) => {
                let (p, n) = s.sample_area(u);
                (p, n, if UV { s.uv_at(p).0 } else { Vec2::ZERO })
            }
            ShapeGeom::Disk(d) => {
                let p = d.sample_position(u);
                (p, d.normal, if UV { d.uv_at(p).0 } else { Vec2::ZERO })
            }
            ShapeGeom::Cylinder(c) => {
                let (p, n) = c.sample_position(u);
                (p, n, if UV { c.surface_at(p).2 } else { Vec2::ZERO })
            }
            // Instances carry no emitters (refused at load), so they are never sampled.
            ShapeGeom::Instance(_) => return None,
            ShapeGeom::Mesh(m) => {
                let total = *self.area_cdf.last()?;
                let target = u.x * total;
                let i = crate::math::count_at_most(&self.area_cdf, target).min(self.area_cdf.len() - 1);
                let lo = crate::math::sum_before(&self.area_cdf, i);
                let w = self.area_cdf[i] - lo;
                let ux = if w > 0.0 { ((target - lo) / w).clamp(0.0, 1.0 - f32::EPSILON) } else { 0.5 };
                let b = warp::square_to_uniform_triangle(Vec2::new(ux, u.y));
                m.surface_at_facing::<UV>(i, b, self.face_normals[i])
            }
        })
    }

    /// Solid-angle pdf of [`Self::sample_direction`] producing point `p` (normal `n`).
    pub fn pdf_direction(&self, r: Vec3, p: Vec3, n: Vec3) -> f32 {
        if let ShapeGeom::Sphere(s) = &self.geom {
            return s.pdf_direction(r, p, n);
        }
        let to = p - r;
        let d2 = to.length_squared();
        let cos = to.dot(n).abs() / d2.sqrt();
        if !(cos > 0.0) {
            return 0.0;
        }
        d2 / (cos * self.area)
    }
}

/// A ray with its valid interval.
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
    pub tmin: f32,
    pub tmax: f32,
}

impl Ray {
    pub fn new(o: Vec3, d: Vec3) -> Self {
        Ray { o, d, tmin: 0.0, tmax: f32::INFINITY }
    }
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Where a ray met a surface.
#[derive(Debug, Clone, Copy)]
pub struct Hit {
    pub t: f32,
    pub p: Vec3,
    /// Geometric normal (orientation as stored: winding or flip_normals).
    pub ng: Vec3,
    /// Shading normal.
    pub ns: Vec3,
    pub uv: Vec2,
    /// Surface derivatives by u and v, as Mitsuba's shapes define them (bump maps
    /// read their lengths, normal maps the direction of dp/du).
    pub dpdu: Vec3,
    pub dpdv: Vec3,
    /// Index of the scene's shape that was hit (for an instance: the instance).
    pub shape: u32,
    /// The BSDF at the hit (for an instance: that of the group's shape that was hit).
    pub bsdf: u32,
    /// For meshes: the triangle hit and its barycentrics (b1, b2), for mesh attributes.
    pub prim: u32,
    pub bary: Vec2,
    /// For an instance: the index of the group's shape that was hit (else `NO_SHAPE`).
    pub inner: u32,
}

/// `Hit::inner` of a hit that is not inside an instance.
pub const NO_SHAPE: u32 = u32::MAX;

/// Zero triangles after the last in `Geometry::tri_verts`, for the grouped test's
/// windows.
#[cfg(target_arch = "x86_64")]
const TRI_PADDING: usize = triangle_group::PADDING;
#[cfg(not(target_arch = "x86_64"))]
const TRI_PADDING: usize = 0;

/// `PrimRef::index` of an analytic primitive (sphere, disk, cylinder, instance).
const ANALYTIC: u32 = u32::MAX;

#[derive(Clone, Copy)]
struct PrimRef {
    shape: u32,
    index: u32,
}

pub struct Geometry {
    pub shapes: Vec<Shape>,
    /// Each primitive's shape and index in the tree's leaf order (the id the traversal
    /// reports), beside `tri_verts`.
    prims: Vec<PrimRef>,
    /// Triangle corners by primitive (zero for analytic ones), for cache-friendly tests:
    /// 36 bytes; a big mesh's largest array. [`TRI_PADDING`] zero ones follow the last.
    tri_verts: Vec<[Vec3; 3]>,
    /// One bit per primitive (tree order), set for analytic ones, which the grouped
    /// triangle test leaves to the scalar one; empty when there are none.
    analytic_bits: Vec<u64>,
    bvh: CwBvh,
    pub bounds_min: Vec3,
    pub bounds_max: Vec3,
    /// Absolute floor of the ray offset, from the scene's extent.
    offset_floor: f32,
    /// Power of two the BVH's space is scaled by (see `build`).
    bvh_scale: f32,
}

/// A ray prepared for testing primitives: in world space, and set up for the
/// watertight triangle test (Woop, Benthin and Wald 2013, the test pbrt uses): axes
/// rotated so that the direction's largest component is the third, and the shear
/// that takes the direction to that axis. The rotation is a type parameter (`KZ`, the
/// axis made third), so that the triangle test reads the corners' coordinates in
/// registers rather than by index through memory.
#[derive(Debug, Clone, Copy)]
struct PrimRay<const KZ: usize> {
    o: Vec3,
    d: Vec3,
    tmin: f32,
    /// Shear (x, y) and scale (z) taking the rotated direction to (0, 0, 1).
    shear: Vec3,
}

/// The offset `eps` signed to the side of the surface a direction leaves by (`cos` its
/// cosine with the geometric normal; the back side unless it is at least 0). A select,
/// not a branch: a light sample or a bounce leaves by either side of a twosided
/// surface about as often.
#[inline(always)]
fn toward_side(cos: f32, eps: f32) -> f32 {
    std::hint::select_unpredictable(cos >= 0.0, eps, -eps)
}

/// The axis of `d`'s largest component (the first of equals but the last axis, as the
/// comparisons fall).
fn dominant_axis(d: Vec3) -> usize {
    let a = d.abs();
    if a.x > a.y && a.x > a.z {
        0
    } else if a.y > a.z {
        1
    } else {
        2
    }
}

/// `v`'s coordinates rotated so that axis `KZ` comes last: (kx, ky, kz) with
/// kx = (kz + 1) % 3, ky = (kz + 2) % 3.
#[inline(always)]
fn rotated<const KZ: usize>(v: Vec3) -> (f32, f32, f32) {
    rotate::<KZ, f32>(v.x, v.y, v.z)
}

/// [`rotated`] for coordinates of any kind (the grouped test's vectors of four).
#[inline(always)]
fn rotate<const KZ: usize, T>(x: T, y: T, z: T) -> (T, T, T) {
    match KZ {
        0 => (y, z, x),
        1 => (z, x, y),
        _ => (x, y, z),
    }
}

impl<const KZ: usize> PrimRay<KZ> {
    fn new(o: Vec3, d: Vec3, tmin: f32) -> Self {
        let (dx, dy, dz) = rotated::<KZ>(d);
        let shear = Vec3::new(-dx / dz, -dy / dz, 1.0 / dz);
        PrimRay { o, d, tmin, shear }
    }
}

/// Watertight ray-triangle test; returns (t, b1, b2) (the barycentrics of corners 1
/// and 2) for t in (tmin, tmax). Each edge's function depends only on its two corners,
/// computed the same way for the two triangles that share it, so a ray through an edge
/// or a vertex of a closed mesh meets at least one of them: no ray slips between
/// triangles. (Möller-Trumbore, used before, lost ~7% of rays aimed at shared edges
/// and vertices: `rays_through_shared_edges_and_vertices_hit`.)
#[inline(always)]
fn intersect_tri<const KZ: usize>(v: &[Vec3; 3], r: &PrimRay<KZ>, tmax: f32) -> Option<(f32, f32, f32)> {
    let o = r.o;
    // Corners relative to the origin, rotated and sheared: the ray is now the +z axis
    // and the test is 2-D.
    let corner = |p: Vec3| {
        let (x, y, z) = rotated::<KZ>(p - o);
        (x + r.shear.x * z, y + r.shear.y * z, z)
    };
    let (x0, y0, z0) = corner(v[0]);
    let (x1, y1, z1) = corner(v[1]);
    let (x2, y2, z2) = corner(v[2]);
    let mut e0 = x1 * y2 - y1 * x2;
    let mut e1 = x2 * y0 - y2 * x0;
    let mut e2 = x0 * y1 - y0 * x1;
    // On an edge in single precision: decide in double, as pbrt does.
    if e0 == 0.0 || e1 == 0.0 || e2 == 0.0 {
        let f = |a: f32, b: f32, c: f32, d: f32| (a as f64 * b as f64 - c as f64 * d as f64) as f32;
        e0 = f(x1, y2, y1, x2);
        e1 = f(x2, y0, y2, x0);
        e2 = f(x0, y1, y0, x1);
    }
    if (e0 < 0.0 || e1 < 0.0 || e2 < 0.0) && (e0 > 0.0 || e1 > 0.0 || e2 > 0.0) {
        return None;
    }
    let det = e0 + e1 + e2;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let sz = r.shear.z;
    let t_scaled = (e0 * z0 + e1 * z1 + e2 * z2) * sz;
    let inv = 1.0 / det;
    let t = t_scaled * inv;
    if t > r.tmin && t < tmax {
        Some((t, e1 * inv, e2 * inv))
    } else {
        None
    }
}

/// Farthest a shape may reach from the origin (as for mesh vertices): beyond it the
/// BVH's arithmetic and the ray offsets lose all precision.
pub const MAX_EXTENT: f32 = 1e15;

impl ShapeGeom {
    /// The corners of an analytic shape's world-space bounds (meshes: None).
    fn analytic_corners(&self) -> Option<Vec<Vec3A>> {
        Some(match self {
            ShapeGeom::Mesh(_) => return None,
            ShapeGeom::Sphere(sp) => {
                let (c, r) = (Vec3A::from(sp.center), Vec3A::splat(sp.radius));
                vec![c - r, c + r]
            }
            ShapeGeom::Disk(d) => [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .iter()
                .map(|&(x, y)| Vec3A::from(d.to_world.transform_point3(Vec3::new(x, y, 0.0))))
                .collect(),
            ShapeGeom::Instance(inst) => inst.world_corners().map(Vec3A::from).to_vec(),
            ShapeGeom::Cylinder(c) => c.corners().map(Vec3A::from).to_vec(),
        })
    }

    /// A sphere around the shape: its bounding box's centre and half diagonal.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        let (mut lo, mut hi) = (Vec3A::splat(f32::INFINITY), Vec3A::splat(f32::NEG_INFINITY));
        let mut add = |v: Vec3A| {
            lo = lo.min(v);
            hi = hi.max(v);
        };
        match self {
            ShapeGeom::Mesh(m) => (0..m.indices.len()).for_each(|i| m.tri(i).into_iter().for_each(|v| add(v.into()))),
            other => other.analytic_corners().unwrap_or_default().into_iter().for_each(add),
        }
        if !(lo.cmple(hi).all()) {
            return (Vec3::ZERO, 0.0);
        }
        (Vec3::from((lo + hi) * 0.5), 0.5 * (hi - lo).length())
    }

    /// Whether the shape lies within [`MAX_EXTENT`], every coordinate finite.
    pub fn within_extent(&self) -> bool {
        let sane = |v: Vec3A| v.is_finite() && v.abs().max_element() < MAX_EXTENT;
        match self {
            // Only vertices of triangles: those of dropped ones are never used.
            ShapeGeom::Mesh(m) => (0..m.indices.len())
                .into_par_iter()
                .with_min_len(1 << 14)
                .all(|i| m.tri(i).into_iter().all(|p| sane(Vec3A::from(p)))),
            other => other.analytic_corners().unwrap_or_default().into_iter().all(sane),
        }
    }
}

impl Geometry {
    pub fn build(shapes: Vec<Shape>) -> Self {
        // Where each shape's primitives start in the order the boxes are listed.
        let starts: Vec<usize> = std::iter::once(0)
            .chain(shapes.iter().scan(0, |at, s| {
                *at += if let ShapeGeom::Mesh(m) = &s.geom { m.indices.len() } else { 1 };
                Some(*at)
            }))
            .collect();
        let n = starts[shapes.len()];
        // The shape of primitive `id`: the last starting at or before it (shapes without
        // triangles share their start with the next one).
        let shape_of = |id: usize| {
            let si = starts.partition_point(|&start| start <= id) - 1;
            (si, id - starts[si])
        };
        let unscaled_box = |id: usize| {
            let (si, i) = shape_of(id);
            match &shapes[si].geom {
                ShapeGeom::Mesh(m) => Aabb::from_points(&m.tri(i).map(Vec3A::from)),
                analytic => Aabb::from_points(&analytic.analytic_corners().expect("not a mesh")),
            }
        };
        let (bmin, bmax) = if n == 0 {
            (Vec3::ZERO, Vec3::ZERO)
        } else {
            bvh::union((0..n).into_par_iter().with_min_len(1 << 14).map(|id| {
                let a = unscaled_box(id);
                (a.min.into(), a.max.into())
            }))
        };
        let extent = (bmax - bmin).max_element().max(bmax.abs().max_element()).max(bmin.abs().max_element());
        // obvhs's node test ignores boxes nearer than an absolute 1e-4 along the ray. The BVH
        // lives in a space scaled by a power of two (exact, so no precision is lost) that
        // puts the scene's largest coordinate near 2^20: that cut-off is then ~1e-10 of
        // the scene, below f32 resolution, at any scene scale.
        let bvh_scale =
            if extent > 0.0 && extent.is_finite() { (2f32).powi(20 - extent.log2().round() as i32) } else { 1.0 };
        let mut bvh = bvh::build(n, |id| {
            let a = unscaled_box(id);
            Aabb::new(a.min * bvh_scale, a.max * bvh_scale)
        });
        // The primitives' records go in the tree's leaf order: a leaf's triangles sit
        // side by side in memory, and tracing needs no look-up through the tree's index
        // list, which is dropped. Sized exactly (the largest arrays a big mesh makes) and
        // made after the tree, so they do not add to the build's peak.
        let mut prims = huge_pages::vec_with_capacity(n);
        let mut tri_verts = huge_pages::vec_with_capacity(n + TRI_PADDING);
        bvh.primitive_indices
            .par_iter()
            .with_min_len(1 << 12)
            .map(|&id| {
                let (si, i) = shape_of(id as usize);
                match &shapes[si].geom {
                    ShapeGeom::Mesh(m) => (PrimRef { shape: si as u32, index: i as u32 }, m.tri(i)),
                    _ => (PrimRef { shape: si as u32, index: ANALYTIC }, [Vec3::ZERO; 3]),
                }
            })
            .unzip_into_vecs(&mut prims, &mut tri_verts);
        tri_verts.extend([[Vec3::ZERO; 3]; TRI_PADDING]);
        bvh.primitive_indices = Vec::new();
        let mut analytic_bits = Vec::new();
        if prims.iter().any(|p: &PrimRef| p.index == ANALYTIC) {
            analytic_bits = vec![0u64; n.div_ceil(64)];
            for (id, p) in prims.iter().enumerate() {
                if p.index == ANALYTIC {
                    analytic_bits[id / 64] |= 1 << (id % 64);
                }
            }
        }
        Geometry {
            shapes,
            prims,
            tri_verts,
            analytic_bits,
            bvh,
            bounds_min: bmin,
            bounds_max: bmax,
            offset_floor: extent * 1e-7,
            bvh_scale,
        }
    }

    pub fn prim_count(&self) -> usize {
        self.prims.len()
    }

    /// Distance to primitive `pid` along the ray inside (tmin, tmax) (infinite if
    /// missed), with a triangle's barycentrics (zero for analytic shapes).
    #[inline(always)]
    fn prim_hit<const KZ: usize>(&self, pid: usize, r: &PrimRay<KZ>, tmax: f32) -> (f32, Vec2) {
        let pr = self.prims[pid];
        // Triangles, the common case, never touch their shape.
        if pr.index != ANALYTIC {
            return match intersect_tri(&self.tri_verts[pid], r, tmax) {
                Some((t, b1, b2)) => (t, Vec2::new(b1, b2)),
                None => (f32::INFINITY, Vec2::ZERO),
            };
        }
        (self.analytic_t(pr.shape, r.o, r.d, r.tmin, tmax), Vec2::ZERO)
    }

    #[inline(never)]
    fn analytic_t(&self, shape: u32, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        match &self.shapes[shape as usize].geom {
            ShapeGeom::Mesh(_) => f32::INFINITY,
            ShapeGeom::Sphere(sp) => sp.intersect(o, d, tmin, tmax),
            ShapeGeom::Disk(dk) => dk.intersect(o, d, tmin, tmax),
            ShapeGeom::Cylinder(c) => c.intersect(o, d, tmin, tmax),
            ShapeGeom::Instance(inst) => inst.intersect(o, d, tmin, tmax),
        }
    }

    /// The ray in the BVH's scaled space (same direction, distances times the scale).
    fn obvhs_ray(&self, ray: &Ray) -> obvhs::ray::Ray {
        let k = self.bvh_scale;
        // + 0.0 turns a -0.0 component into +0.0: obvhs's traversal loses a ray whose
        // direction has a negative zero (an axis-aligned ray crossing a null surface
        // keeps one), and misses every primitive.
        obvhs::ray::Ray::new(Vec3A::from(ray.o * k), Vec3A::from(ray.d) + Vec3A::ZERO, ray.tmin * k, ray.tmax * k)
    }

    /// Closest hit along the ray.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (t, pid, bary) = self.closest(ray)?;
        Some(self.hit_record(pid, ray, t, bary))
    }

    /// Distance to the closest hit, the primitive hit and, on a triangle, the hit's
    /// barycentrics (b1, b2), kept from the test that found it so that the hit record
    /// need not test the triangle again.
    pub fn closest(&self, ray: &Ray) -> Option<(f32, usize, Vec2)> {
        self.closest_by(ray, traverse::grouped())
    }

    /// [`Self::closest`], testing a node's triangles four at a time if `grouped` (which
    /// needs AVX2) or one by one: the same answer, to the bit.
    fn closest_by(&self, ray: &Ray, grouped: bool) -> Option<(f32, usize, Vec2)> {
        if self.prims.is_empty() {
            return None;
        }
        match dominant_axis(ray.d) {
            0 => self.closest_along::<0>(ray, grouped),
            1 => self.closest_along::<1>(ray, grouped),
            _ => self.closest_along::<2>(ray, grouped),
        }
    }

    /// [`Self::closest_by`] for a ray whose direction is largest along axis `KZ`.
    fn closest_along<const KZ: usize>(&self, ray: &Ray, grouped: bool) -> Option<(f32, usize, Vec2)> {
        let k = self.bvh_scale;
        let r = self.obvhs_ray(ray);
        let mut hit = RayHit::none();
        let pr = PrimRay::<KZ>::new(ray.o, ray.d, ray.tmin);
        // Primitives are tested in world space; obvhs compares distances in its own.
        let mut bary = Vec2::ZERO;
        #[cfg(target_arch = "x86_64")]
        if grouped && traverse::grouped() {
            // SAFETY: `grouped` said the CPU has AVX2.
            let found = unsafe {
                traverse::closest_grouped(&self.bvh, r, &mut hit, |rr, base, mask| {
                    let g = self.group_nearest::<KZ, false>(base, mask, &pr, rr.tmax / k);
                    let t = g.t * k;
                    if t < rr.tmax {
                        bary = g.bary;
                    }
                    (t, base + g.local)
                })
            };
            return found.then(|| (hit.t / k, hit.primitive_id as usize, bary));
        }
        let found = traverse::closest(&self.bvh, r, &mut hit, |rr, id| {
            let (t, b) = self.prim_hit(id, &pr, rr.tmax / k);
            let t = t * k;
            // obvhs keeps this primitive exactly when it is nearer than its tmax.
            if t < rr.tmax {
                bary = b;
            }
            t
        });
        if !found {
            return None;
        }
        Some((hit.t / k, hit.primitive_id as usize, bary))
    }

    /// The analytic primitives among `base + i` for the bits `i` of `mask`.
    #[inline(always)]
    fn analytic_in(&self, base: u32, mask: u32) -> u32 {
        if self.analytic_bits.is_empty() {
            return 0;
        }
        let (word, off) = ((base / 64) as usize, base % 64);
        let mut bits = self.analytic_bits[word] >> off;
        if off > 0 && word + 1 < self.analytic_bits.len() {
            bits |= self.analytic_bits[word + 1] << (64 - off);
        }
        bits as u32 & mask
    }

    /// The nearest hit among the primitives `base + i` for the bits `i` of `mask`
    /// inside (tmin, `tmax`): triangles four at a time, the lanes that test leaves
    /// undecided and analytic primitives one by one; among equal distances the highest
    /// `i`, as the one-by-one traversal finds. With `ANY`, some hit, found sooner.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn group_nearest<const KZ: usize, const ANY: bool>(
        &self,
        base: u32,
        mask: u32,
        r: &PrimRay<KZ>,
        tmax: f32,
    ) -> triangle_group::GroupHit {
        let analytic = self.analytic_in(base, mask);
        // SAFETY: AVX2 as required; the traversal's groups index the tree's primitives.
        let mut g =
            unsafe { triangle_group::nearest::<KZ, ANY>(&self.tri_verts, base as usize, mask & !analytic, r, tmax) };
        if ANY && g.t < f32::INFINITY {
            return g;
        }
        let mut rest = g.undecided | analytic;
        while rest != 0 {
            let i = 31 - rest.leading_zeros();
            rest &= !(1 << i);
            let (t, b) = self.prim_hit((base + i) as usize, r, tmax);
            if t < g.t || (t == g.t && t < f32::INFINITY && i > g.local) {
                (g.t, g.local, g.bary) = (t, i, b);
                if ANY {
                    break;
                }
            }
        }
        g
    }

    /// True if anything blocks the ray inside (tmin, tmax).
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.occluded_by(ray, traverse::grouped())
    }

    /// [`Self::occluded`], grouped or one by one as for [`Self::closest_by`].
    fn occluded_by(&self, ray: &Ray, grouped: bool) -> bool {
        if self.prims.is_empty() {
            return false;
        }
        match dominant_axis(ray.d) {
            0 => self.occluded_along::<0>(ray, grouped),
            1 => self.occluded_along::<1>(ray, grouped),
            _ => self.occluded_along::<2>(ray, grouped),
        }
    }

    /// [`Self::occluded_by`] for a ray whose direction is largest along axis `KZ`.
    fn occluded_along<const KZ: usize>(&self, ray: &Ray, grouped: bool) -> bool {
        let k = self.bvh_scale;
        let r = self.obvhs_ray(ray);
        let pr = PrimRay::<KZ>::new(ray.o, ray.d, ray.tmin);
        #[cfg(target_arch = "x86_64")]
        if grouped && traverse::grouped() {
            // SAFETY: as in `closest_along`.
            return unsafe {
                traverse::any_hit_grouped(&self.bvh, r, |_, base, mask| {
                    self.group_nearest::<KZ, true>(base, mask, &pr, ray.tmax).t < f32::INFINITY
                })
            };
        }
        // As in `intersect`: obvhs compares the distance with its own, scaled, tmax.
        traverse::any_hit(&self.bvh, r, |_, id| self.prim_hit(id, &pr, ray.tmax).0 * k)
    }

    /// The hit on primitive `pid` at distance `t`, with the barycentrics (b1, b2)
    /// [`Self::closest`] found there (unused on analytic shapes).
    pub(crate) fn hit_record(&self, pid: usize, ray: &Ray, t: f32, bary: Vec2) -> Hit {
        let pr = self.prims[pid];
        let s = &self.shapes[pr.shape as usize];
        let bsdf = s.bsdf;
        // Analytic shapes: shading normal = geometric normal, no triangle.
        let analytic = |p: Vec3, n: Vec3, (uv, dpdu, dpdv): (Vec2, Vec3, Vec3)| Hit {
            t,
            p,
            ng: n,
            ns: n,
            uv,
            dpdu,
            dpdv,
            shape: pr.shape,
            bsdf,
            prim: 0,
            bary: Vec2::ZERO,
            inner: NO_SHAPE,
        };
        match &s.geom {
            ShapeGeom::Mesh(m) => {
                let (b1, b2) = (bary.x, bary.y);
                let b0 = 1.0 - b1 - b2;
                let [a, b, c] = self.tri_verts[pid];
                // Interpolated from the vertices: far more precise than o + t d for offsets.
                let p = a * b0 + b * b1 + c * b2;
                let e1 = b - a;
                let e2 = c - a;
                let ng = e1.cross(e2).normalize_or(Vec3::Z);
                let [ia, ib, ic] = m.indices[pr.index as usize].map(|i| i as usize);
                let (uv, dpdu, dpdv) = match &m.uvs {
                    Some(uv) => {
                        let (ua, ub, uc) = (uv[ia], uv[ib], uv[ic]);
                        let uvp = ua * b0 + ub * b1 + uc * b2;
                        let du1 = ub - ua;
                        let du2 = uc - ua;
                        let det = du1.x * du2.y - du1.y * du2.x;
                        if det.abs() > 1e-20 {
                            (uvp, (e1 * du2.y - e2 * du1.y) / det, (e2 * du1.x - e1 * du2.x) / det)
                        } else {
                            (uvp, e1, e2)
                        }
                    }
                    None => (Vec2::new(b1, b2), e1, e2),
                };
                let ns = match &m.normals {
                    Some(ns) => (ns[ia] * b0 + ns[ib] * b1 + ns[ic] * b2).normalize_or(ng),
                    None => ng,
                };
                // Mitsuba orients the geometric normal like the shading normal.
                let ng = if ns.dot(ng) < 0.0 { -ng } else { ng };
                let (prim, bary) = (pr.index, Vec2::new(b1, b2));
                Hit { t, p, ng, ns, uv, dpdu, dpdv, shape: pr.shape, bsdf, prim, bary, inner: NO_SHAPE }
            }
            ShapeGeom::Sphere(sp) => {
                // Re-project onto the sphere to cancel the error of o + t d.
                let n = (ray.at(t) - sp.center).normalize_or(Vec3::Z);
                let p = sp.center + n * sp.radius;
                analytic(p, sp.normal_at(p), sp.uv_at(p))
            }
            ShapeGeom::Disk(dk) => {
                let mut l = dk.to_local.transform_point3(ray.at(t));
                l.z = 0.0;
                let p = dk.to_world.transform_point3(l);
                analytic(p, dk.normal, dk.uv_at(p))
            }
            ShapeGeom::Cylinder(c) => {
                let (p, n, uv, dpdu, dpdv) = c.surface_at(ray.at(t));
                analytic(p, n, (uv, dpdu, dpdv))
            }
            ShapeGeom::Instance(inst) => {
                let mut h = inst.hit(ray, t);
                h.inner = h.shape;
                h.shape = pr.shape;
                h
            }
        }
    }

    /// The mesh a hit is on (inside an instance: the group's mesh), for its attributes.
    pub fn mesh_of(&self, hit: &Hit) -> Option<&Mesh> {
        let mut s = &self.shapes[hit.shape as usize];
        if let (ShapeGeom::Instance(i), true) = (&s.geom, hit.inner != NO_SHAPE) {
            s = &i.group.shapes[hit.inner as usize];
        }
        match &s.geom {
            ShapeGeom::Mesh(m) => Some(m),
            _ => None,
        }
    }

    /// Offset scale for a point: relative to its magnitude (float error grows with |p|),
    /// with a floor tied to the scene's size so points near the origin are safe too.
    #[inline]
    pub fn offset_eps(&self, p: Vec3) -> f32 {
        p.abs().max_element() * 3e-6 + self.offset_floor
    }

    /// A ray leaving surface point `p` (geometric normal `ng`) in direction `d`.
    #[inline]
    pub fn spawn_ray(&self, p: Vec3, ng: Vec3, d: Vec3) -> Ray {
        let eps = self.offset_eps(p);
        Ray::new(p + ng * toward_side(d.dot(ng), eps), d)
    }

    /// A shadow ray between two surface points, offset at both ends.
    pub fn spawn_ray_to(&self, p: Vec3, ng: Vec3, target: Vec3, target_n: Option<Vec3>) -> Ray {
        let d0 = target - p;
        let eps = self.offset_eps(p);
        let o = p + ng * toward_side(d0.dot(ng), eps);
        let t = match target_n {
            Some(n) => {
                let e = self.offset_eps(target);
                target + n * toward_side((o - target).dot(n), e)
            }
            None => target,
        };
        let d = t - o;
        let dist = d.length();
        Ray { o, d: d / dist, tmin: 0.0, tmax: dist * (1.0 - 1e-5) }
    }
}

#[cfg(test)]
mod tests {
    use super::traverse::tests::lcg;
    use super::*;

    /// The grouped test (triangles four at a time) and the one-by-one test find the
    /// same hit, distance, primitive and barycentrics to the bit, and the same
    /// occlusion, on a scene made to reach every case the grouped one hands back or
    /// breaks ties in: random triangles (some flat on an axis, some tiny), each fifth
    /// one duplicated (equal distances: the same one must win), a fan grid whose shared
    /// vertices and edges rays are aimed at (edge functions exactly zero), and spheres
    /// and a disk in the same tree (analytic primitives in a triangle group).
    #[test]
    fn grouped_triangle_test_finds_what_the_one_by_one_test_finds() {
        if !traverse::grouped() {
            return;
        }
        let mut s = 11u64;
        let (mut positions, mut indices) = (Vec::new(), Vec::new());
        for i in 0..2000u32 {
            let c = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 50.0;
            let size = if i % 3 == 0 { 0.01 } else { 3.0 };
            let mut corner = || c + Vec3::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5, lcg(&mut s) - 0.5) * size;
            let mut t = [corner(), corner(), corner()];
            if i % 4 == 0 {
                (t[1].y, t[2].y) = (t[0].y, t[0].y);
            }
            let at = positions.len() as u32;
            positions.extend(t);
            indices.push([at, at + 1, at + 2]);
            if i % 5 == 0 {
                indices.push([at, at + 1, at + 2]);
            }
        }
        // A grid of unit squares in z = 25, alternating diagonals.
        let (grid_at, grid_first) = (positions.len() as u32, indices.len() as u32);
        let n = 20u32;
        positions.extend((0..=n).flat_map(|j| (0..=n).map(move |i| Vec3::new(i as f32, j as f32, 25.0))));
        let v = |i: u32, j: u32| grid_at + j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                indices.extend([[v(i, j), v(i + 1, j), v(i + 1, j + 1)], [v(i, j), v(i + 1, j + 1), v(i, j + 1)]]);
            }
        }
        let mesh = Mesh { positions, normals: None, uvs: None, indices, attributes: Vec::new() };
        let mut shapes = vec![Shape::new(ShapeGeom::Mesh(mesh), 0, None)];
        for k in 0..30 {
            let center = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 50.0;
            let radius = if k % 2 == 0 { 0.5 } else { 2.0 };
            let sphere = Sphere { center, radius, flip: false, frame: glam::Mat3::IDENTITY };
            shapes.push(Shape::new(ShapeGeom::Sphere(sphere), 0, None));
        }
        let disk =
            glam::Mat4::from_scale_rotation_translation(Vec3::splat(3.0), glam::Quat::IDENTITY, Vec3::splat(20.0));
        shapes.push(Shape::new(ShapeGeom::Disk(Disk::new(disk, false)), 0, None));
        let geometry = Geometry::build(shapes);
        let (mut hits, mut analytic_hits, mut grid_hits, mut blocked) = (0, 0, 0, 0);
        for i in 0..40000 {
            let (o, d) = if i % 4 == 0 {
                // At a grid vertex or the middle of an edge, from above at a slant.
                let (gx, gy) = ((lcg(&mut s) * n as f32).floor(), (lcg(&mut s) * n as f32).floor());
                let target = Vec3::new(gx + if i % 8 == 0 { 0.5 } else { 0.0 }, gy, 25.0);
                let o = target + Vec3::new(lcg(&mut s) - 0.5, lcg(&mut s) - 0.5, 1.0) * 10.0;
                (o, (target - o).normalize())
            } else {
                let o = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 60.0 - 5.0;
                let mut d = Vec3::new(lcg(&mut s), lcg(&mut s), lcg(&mut s)) * 2.0 - 1.0;
                if i % 7 == 0 {
                    d = Vec3::new(0.0, if i % 2 == 0 { 1.0 } else { -1.0 }, 0.0);
                }
                (o, d.normalize())
            };
            let tmax = if i % 3 == 0 { 20.0 } else { f32::INFINITY };
            let ray = Ray { o, d, tmin: 1e-4, tmax };
            let grouped = geometry.closest_by(&ray, true);
            let single = geometry.closest_by(&ray, false);
            let bits =
                |h: Option<(f32, usize, Vec2)>| h.map(|(t, id, b)| (t.to_bits(), id, b.x.to_bits(), b.y.to_bits()));
            assert_eq!(bits(grouped), bits(single), "ray {i}");
            let occluded = geometry.occluded_by(&ray, true);
            assert_eq!(occluded, geometry.occluded_by(&ray, false), "ray {i}");
            assert_eq!(occluded, grouped.is_some(), "ray {i}");
            if let Some((_, id, _)) = grouped {
                hits += 1;
                blocked += occluded as u32;
                let pr = geometry.prims[id];
                analytic_hits += (pr.index == ANALYTIC) as u32;
                grid_hits += (pr.index >= grid_first) as u32;
            }
        }
        // Every kind of hit, in number.
        assert!(hits > 10000 && analytic_hits > 100 && grid_hits > 5000, "{hits} {analytic_hits} {grid_hits}");
        assert_eq!(blocked, hits);
    }
}
