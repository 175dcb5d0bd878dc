//! The cube [-1, 1]^3 with outward face normals, mapped by `to_world`.
//!
//! ```xml
//! <shape type="cube">
//!     <transform name="to_world"> ... </transform>
//!     <boolean name="flip_normals" value="false"/>
//! </shape>
//! ```
//! 24 vertices (4 per face, so each face keeps its own normal), 12 triangles, with
//! Mitsuba's vertex order and uvs.

use super::mesh::Mesh;
use crate::math::{Vec2, Vec3};

/// Per face: its normal and its four corners with their uvs, in Mitsuba 3's order, so a
/// texture lands on each face as Mitsuba puts it (u runs along a different axis on
/// each face; see `core/tests/geometry.rs`).
/// A corner: position and uv.
type Corner = ([f32; 3], [f32; 2]);

#[rustfmt::skip]
const FACES: [([f32; 3], [Corner; 4]); 6] = [
    ([0.0, -1.0, 0.0], [([1.0, -1.0, -1.0], [0.0, 1.0]), ([1.0, -1.0, 1.0], [1.0, 1.0]), ([-1.0, -1.0, 1.0], [1.0, 0.0]), ([-1.0, -1.0, -1.0], [0.0, 0.0])]),
    ([0.0, 1.0, 0.0], [([1.0, 1.0, -1.0], [0.0, 1.0]), ([-1.0, 1.0, -1.0], [1.0, 1.0]), ([-1.0, 1.0, 1.0], [1.0, 0.0]), ([1.0, 1.0, 1.0], [0.0, 0.0])]),
    ([1.0, 0.0, 0.0], [([1.0, -1.0, -1.0], [0.0, 1.0]), ([1.0, 1.0, -1.0], [1.0, 1.0]), ([1.0, 1.0, 1.0], [1.0, 0.0]), ([1.0, -1.0, 1.0], [0.0, 0.0])]),
    ([0.0, 0.0, 1.0], [([1.0, -1.0, 1.0], [0.0, 1.0]), ([1.0, 1.0, 1.0], [1.0, 1.0]), ([-1.0, 1.0, 1.0], [1.0, 0.0]), ([-1.0, -1.0, 1.0], [0.0, 0.0])]),
    ([-1.0, 0.0, 0.0], [([-1.0, -1.0, 1.0], [0.0, 1.0]), ([-1.0, 1.0, 1.0], [1.0, 1.0]), ([-1.0, 1.0, -1.0], [1.0, 0.0]), ([-1.0, -1.0, -1.0], [0.0, 0.0])]),
    ([0.0, 0.0, -1.0], [([1.0, 1.0, -1.0], [0.0, 1.0]), ([1.0, -1.0, -1.0], [1.0, 1.0]), ([-1.0, -1.0, -1.0], [1.0, 0.0]), ([-1.0, 1.0, -1.0], [0.0, 0.0])]),
];

pub fn mesh() -> Mesh {
    let mut m = Mesh { normals: Some(Vec::new()), uvs: Some(Vec::new()), ..Default::default() };
    for (n, corners) in FACES {
        let base = m.positions.len() as u32;
        for (p, uv) in corners {
            m.positions.push(Vec3::from(p));
            m.normals.as_mut().unwrap().push(Vec3::from(n));
            m.uvs.as_mut().unwrap().push(Vec2::from(uv));
        }
        // Mitsuba's triangles (0, 1, 2) and (3, 0, 2) of each face, wound outwards.
        m.indices.push([base, base + 1, base + 2]);
        m.indices.push([base + 3, base, base + 2]);
    }
    m
}

/// `type="cube"`.
pub fn load<'a>(
    _b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
) -> crate::Result<super::ShapeGeom> {
    crate::loader::shapes::builtin_mesh(p, mesh())
}

#[cfg(test)]
mod tests {
    #[test]
    fn winding_faces_outward() {
        let m = super::mesh();
        for i in 0..m.indices.len() {
            let [a, b, c] = m.tri(i);
            let n = (b - a).cross(c - a);
            assert!(n.dot(a + b + c) > 0.0, "triangle {i} faces inward");
        }
    }
}
