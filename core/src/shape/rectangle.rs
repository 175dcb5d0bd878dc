//! The unit square [-1, 1]^2 in the z = 0 plane, normal +z, mapped by `to_world`.
//!
//! ```xml
//! <shape type="rectangle">
//!     <transform name="to_world"> ... </transform>
//!     <boolean name="flip_normals" value="false"/>
//! </shape>
//! ```
//! Stored as two triangles, which is exact: an affine map keeps it a parallelogram.
//! uv = ((x + 1) / 2, (y + 1) / 2) in the local frame, as in Mitsuba.

use super::mesh::Mesh;
use crate::math::{Vec2, Vec3};

pub fn mesh() -> Mesh {
    let p = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
    Mesh {
        positions: p.iter().map(|&(x, y)| Vec3::new(x, y, 0.0)).collect(),
        normals: Some(vec![Vec3::Z; 4]),
        uvs: Some(p.iter().map(|&(x, y)| Vec2::new((x + 1.0) * 0.5, (y + 1.0) * 0.5)).collect()),
        indices: vec![[0, 1, 2], [2, 3, 0]],
        attributes: Vec::new(),
    }
}

/// `type="rectangle"`.
pub fn load<'a>(
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    crate::loader::shapes::builtin_mesh(p, mesh())
}
