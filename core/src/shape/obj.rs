//! Wavefront OBJ meshes.
//!
//! ```xml
//! <shape type="obj">
//!     <string name="filename" value="mesh.obj"/>
//!     <boolean name="face_normals" value="false"/>   <!-- ignore the file's normals -->
//!     <boolean name="flip_normals" value="false"/>
//!     <boolean name="flip_tex_coords" value="true"/>   <!-- v' = 1 - v, Mitsuba's default -->
//!     <transform name="to_world"> ... </transform>
//!     <bsdf .../>  <emitter type="area" .../>
//! </shape>
//! ```
//! All objects and groups of the file become one mesh; polygons are fanned into
//! triangles; texture v is flipped (v' = 1 - v) unless `flip_tex_coords` is false, as in
//! Mitsuba.

use super::mesh::Mesh;
use crate::error::{Error, Result};
use crate::math::{Vec2, Vec3};
use std::path::Path;

/// The file's meshes as one, texture coordinates as stored.
pub fn decode(bytes: &[u8], path: &Path) -> Result<Mesh> {
    let opts = tobj::LoadOptions { triangulate: true, single_index: true, ignore_points: true, ignore_lines: true };
    let mut reader = std::io::BufReader::new(bytes);
    let (models, _) = tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed))
        .map_err(|e| Error::file(path, format!("cannot read OBJ: {e}")))?;
    let mut mesh = Mesh::default();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let mut all_have_normals = true;
    let mut all_have_uvs = true;
    for m in &models {
        let mm = &m.mesh;
        let base = mesh.positions.len() as u32;
        let nverts = mm.positions.len() / 3;
        mesh.positions.extend(mm.positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        if mm.normals.len() == mm.positions.len() {
            normals.extend(mm.normals.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        } else {
            all_have_normals = false;
        }
        if mm.texcoords.len() / 2 == nverts && nverts > 0 {
            uvs.extend(mm.texcoords.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])));
        } else {
            all_have_uvs = false;
        }
        for t in mm.indices.chunks_exact(3) {
            let idx = [t[0] + base, t[1] + base, t[2] + base];
            if idx.iter().any(|&i| i as usize >= mesh.positions.len()) {
                return Err(Error::file(path, "face refers to a vertex that does not exist"));
            }
            mesh.indices.push(idx);
        }
    }
    if mesh.indices.is_empty() {
        return Err(Error::file(path, "OBJ file has no faces"));
    }
    if all_have_normals && !normals.is_empty() {
        mesh.normals = Some(normals);
    }
    if all_have_uvs && !uvs.is_empty() {
        mesh.uvs = Some(uvs);
    }
    Ok(mesh)
}

/// `type="obj"`.
pub fn load<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    crate::loader::shapes::file_mesh(p, b, decode, true)
}
