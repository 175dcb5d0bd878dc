//! The shape family: XML type name to constructor (each lives in its plugin's file
//! under `crate::shape`), and what every shape shares: its BSDF, its area emitter,
//! its id, and the finishing of triangle meshes.

use super::{Builder, Registry};
use crate::bsdf::{Bsdf, Diffuse};
use crate::emitter::Emitter;
use crate::error::Result;
use crate::math::{DMat4, Spectrum};
use crate::shape::{self, mesh::Mesh, Geometry, Shape, ShapeGeom};
use crate::texture::Texture;
use crate::xml::props::Plugin;
use crate::xml::Node;
use std::path::Path;
use std::sync::Arc;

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
        ("instance", shape::instance::load),
        ("shapegroup", shape::instance::load_group),
    ],
};

/// `to_world` (identity by default).
pub fn to_world(p: &Plugin) -> Result<DMat4> {
    Ok(p.transform("to_world")?.unwrap_or(DMat4::IDENTITY))
}

/// A mesh read from a file by `decode` (uvs as stored), with `flip_tex_coords`
/// (`v' = 1 - v`; the default is the format's: true for OBJ, false for PLY) and the
/// common finishing.
pub fn file_mesh(
    p: &Plugin,
    b: &Builder,
    decode: fn(&[u8], &Path) -> Result<Mesh>,
    flip_by_default: bool,
) -> Result<ShapeGeom> {
    let flip = p.bool_or("flip_tex_coords", flip_by_default)?;
    let (path, bytes) = b.read_asset(p, "filename")?;
    let mut mesh = decode(&bytes, &path).map_err(|e| e.within(p.loc()))?;
    if flip {
        for uv in mesh.uvs.iter_mut().flatten() {
            uv.y = 1.0 - uv.y;
        }
    }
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
    mesh.drop_flat_normals();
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
    mesh.drop_flat_normals();
    Ok(ShapeGeom::Mesh(mesh))
}

impl<'a> Builder<'a> {
    /// A `<shape>` with its BSDF and area emitter, added to the scene. A shape group
    /// here is only a declaration, built when an instance places it.
    pub fn shape(&mut self, n: &'a Node) -> Result<()> {
        if n.attr("type") == Some("shapegroup") && n.attr("id").is_some() {
            return Ok(());
        }
        let shape = self.make_shape(n, Some(self.shapes.len() as u32))?;
        self.shapes.push(shape);
        Ok(())
    }

    /// `scene_index`: where the shape will sit among the scene's shapes, for its area
    /// emitter; None inside a shape group, where emitters are refused.
    fn make_shape(&mut self, n: &'a Node, scene_index: Option<u32>) -> Result<Shape> {
        let p = Plugin::new(n, self.ids);
        let geom = (SHAPES.lookup(&p)?)(self, &p)?;
        if !geom.within_extent() {
            return Err(p.err(format!(
                "the shape reaches beyond {:e} or is not finite (its to_world or parameters)",
                shape::MAX_EXTENT
            )));
        }
        // Mitsuba's shapes read it for differentiable rendering only: no effect here.
        let w = p.float_or("silhouette_sampling_weight", 1.0)?;
        if !(w >= 0.0 && w.is_finite()) {
            return Err(p.err(format!("silhouette_sampling_weight must be finite and >= 0, got {w}")));
        }
        let emitter_node = p.object("emitter")?;
        let (interior, exterior) = (self.medium_slot(&p, "interior")?, self.medium_slot(&p, "exterior")?);
        if scene_index.is_none() && (interior.is_some() || exterior.is_some()) {
            return Err(p.err("shapes inside a shapegroup cannot bound media yet"));
        }
        let bsdf = match p.object("bsdf")? {
            Some(bn) => self.bsdf(bn)?,
            // Mitsuba's default: diffuse 0.5, but black on emitters.
            None => self.default_bsdf(if emitter_node.is_some() { 0.0 } else { 0.5 }),
        };
        p.finish()?;
        // A mesh attribute the BSDF reads must be on the shape (Mitsuba would stop
        // mid-render; here it is an error naming the shape and the attribute).
        let read: Vec<String> =
            self.bsdfs[bsdf as usize].textures().iter().flat_map(|t| t.mesh_attributes()).map(str::to_string).collect();
        require_attributes(n, &geom, &read, "its BSDF")?;
        let emitter = match (emitter_node, scene_index) {
            (Some(en), Some(i)) => self.emitter(en, Some(i))?,
            (Some(en), None) => {
                return Err(crate::Error::at(&en.loc, "a shapegroup cannot hold emitters (as in Mitsuba)"))
            }
            (None, _) => None,
        };
        if let Some(Emitter::Area(a)) = emitter.map(|e| &self.emitters[e as usize]) {
            let read: Vec<String> = a.texture.iter().flat_map(|t| t.mesh_attributes()).map(str::to_string).collect();
            require_attributes(n, &geom, &read, "its area light")?;
        }
        let mut shape = Shape::new(geom, bsdf, emitter);
        shape.id = n.attr("id").map(str::to_string);
        (shape.interior, shape.exterior) = (interior, exterior);
        Ok(shape)
    }

    /// One diffuse BSDF per default albedo, shared by every shape that names none.
    fn default_bsdf(&mut self, albedo: f32) -> u32 {
        let slot = usize::from(albedo > 0.0);
        if let Some(i) = self.default_bsdfs[slot] {
            return i;
        }
        self.bsdfs.push(Bsdf::Diffuse(Diffuse { reflectance: Texture::Constant(Spectrum::splat(albedo)) }));
        let i = (self.bsdfs.len() - 1) as u32;
        self.default_bsdfs[slot] = Some(i);
        i
    }

    /// A shape group's geometry, built once (with its own BVH) for all its instances.
    pub fn shape_group(&mut self, n: &'a Node) -> Result<Arc<Geometry>> {
        if n.tag != "shape" || n.attr("type") != Some("shapegroup") {
            return Err(crate::Error::at(&n.loc, format!("an instance needs a shapegroup, not {}", n.describe())));
        }
        if let Some(g) = self.groups.get(&super::node_key(n)) {
            return Ok(g.clone());
        }
        let p = Plugin::new(n, self.ids);
        let mut shapes = Vec::new();
        for c in p.objects("shape")? {
            if matches!(c.attr("type"), Some("shapegroup" | "instance")) {
                return Err(crate::Error::at(&c.loc, "shapegroups cannot be nested (as in Mitsuba)"));
            }
            shapes.push(self.make_shape(c, None)?);
        }
        if shapes.is_empty() {
            return Err(p.err("the shapegroup holds no shapes"));
        }
        p.finish()?;
        let g = Arc::new(Geometry::build(shapes));
        self.groups.insert(super::node_key(n), g.clone());
        Ok(g)
    }
}

/// Every mesh attribute in `read` is on the shape `n` built as `geom`, else an error
/// naming the shape, the attribute, `whose` reads it and what the shape has.
fn require_attributes(n: &Node, geom: &shape::ShapeGeom, read: &[String], whose: &str) -> Result<()> {
    let have: Vec<&str> = match geom {
        shape::ShapeGeom::Mesh(m) => m.attributes.iter().map(|a| a.name.as_str()).collect(),
        _ => Vec::new(),
    };
    match read.iter().find(|name| !have.contains(&name.as_str())) {
        None => Ok(()),
        Some(name) => Err(crate::Error::at(
            &n.loc,
            format!(
                "{}: {whose} reads the mesh attribute '{name}', which this shape lacks (it has: {})",
                n.describe(),
                if have.is_empty() { "none".to_string() } else { have.join(", ") }
            ),
        )),
    }
}
