//! The shape family: XML type name to constructor (each lives in its plugin's file
//! under `crate::shape`), and what every shape shares: its BSDF, its area emitter,
//! its id, and the finishing of triangle meshes.

use super::{Builder, Registry};
use crate::bsdf::{Bsdf, Diffuse};
use crate::error::Result;
use crate::math::{DMat4, Spectrum};
use crate::shape::{self, mesh::Mesh, Shape, ShapeGeom};
use crate::texture::Texture;
use crate::xml::props::Plugin;
use crate::xml::Node;
use std::path::Path;

/// Reads the plugin's geometry (its `to_world`, `flip_normals` and own parameters).
pub type ShapeCtor = for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>) -> Result<ShapeGeom>;

pub static SHAPES: Registry<ShapeCtor> = Registry {
    family: "shape",
    entries: &[
        ("obj", shape::obj::load),
        ("ply", shape::ply::load),
        ("serialized", shape::serialized::load),
        ("rectangle", shape::rectangle::load),
        ("cube", shape::cube::load),
        ("sphere", shape::sphere::load),
        ("disk", shape::disk::load),
        ("cylinder", shape::cylinder::load),
    ],
};

/// `to_world` (identity by default).
pub fn to_world(p: &Plugin) -> Result<DMat4> {
    Ok(p.transform("to_world")?.unwrap_or(DMat4::IDENTITY))
}

/// A mesh read from a file by `decode`, with `face_normals` and the common finishing.
pub fn file_mesh(p: &Plugin, b: &Builder, decode: fn(&[u8], &Path) -> Result<Mesh>) -> Result<ShapeGeom> {
    let (path, bytes) = b.read_asset(p, "filename")?;
    let mesh = decode(&bytes, &path).map_err(|e| e.within(p.loc()))?;
    finish_file_mesh(p, mesh, &path)
}

/// What Mitsuba does to every loaded mesh: `face_normals` drops the vertex normals,
/// meshes without them get smooth ones, then `to_world` and `flip_normals` apply.
/// Degenerate or non-finite triangles are dropped with a warning.
pub fn finish_file_mesh(p: &Plugin, mut mesh: Mesh, path: &Path) -> Result<ShapeGeom> {
    let face_normals = p.bool_or("face_normals", false)?;
    if face_normals {
        mesh.normals = None;
    }
    let dropped = mesh.drop_degenerate();
    if dropped > 0 {
        tracing::warn!(at = %p.loc(), file = %path.display(), dropped, "dropped degenerate or non-finite triangles");
    }
    if !face_normals && mesh.normals.is_none() {
        mesh.recompute_vertex_normals();
    }
    mesh.transform(&to_world(p)?);
    if p.bool_or("flip_normals", false)? {
        mesh.flip_normals();
    }
    Ok(ShapeGeom::Mesh(mesh))
}

/// A built-in mesh (rectangle, cube) placed by `to_world`.
pub fn builtin_mesh(p: &Plugin, mut mesh: Mesh) -> Result<ShapeGeom> {
    mesh.transform(&to_world(p)?);
    if p.bool_or("flip_normals", false)? {
        mesh.flip_normals();
    }
    if mesh.drop_degenerate() > 0 {
        return Err(p.err("to_world collapses the shape (zero area or not finite)"));
    }
    Ok(ShapeGeom::Mesh(mesh))
}

impl<'a> Builder<'a> {
    /// A `<shape>` with its BSDF and area emitter, added to the scene.
    pub fn shape(&mut self, n: &'a Node) -> Result<()> {
        let p = Plugin::new(n, self.ids);
        let geom = (SHAPES.lookup(&p)?)(self, &p)?;
        let shape_index = self.shapes.len() as u32;
        let emitter_node = p.object("emitter")?;
        let bsdf = match p.object("bsdf")? {
            Some(bn) => self.bsdf(bn)?,
            None => {
                // Mitsuba's default: diffuse 0.5, but black on emitters.
                let albedo = if emitter_node.is_some() { 0.0 } else { 0.5 };
                self.bsdfs.push(Bsdf::Diffuse(Diffuse { reflectance: Texture::Constant(Spectrum::splat(albedo)) }));
                (self.bsdfs.len() - 1) as u32
            }
        };
        p.finish()?;
        let emitter = emitter_node.map(|en| self.emitter(en, Some(shape_index))).transpose()?;
        let mut shape = Shape::new(geom, bsdf, emitter);
        shape.id = n.attr("id").map(str::to_string);
        self.shapes.push(shape);
        Ok(())
    }
}
