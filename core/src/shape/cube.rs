//! The cube [-1, 1]^3 with outward face normals, mapped by `to_world`.
//!
//! ```xml
//! <shape type="cube">
//!     <transform name="to_world"> ... </transform>
//!     <boolean name="flip_normals" value="false"/>
//! </shape>
//! ```
//! 24 vertices (4 per face, so each face keeps its own normal), 12 triangles.

use super::mesh::Mesh;
use crate::math::{Vec2, Vec3};

pub fn mesh() -> Mesh {
    let mut m = Mesh { normals: Some(Vec::new()), uvs: Some(Vec::new()), ..Default::default() };
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut n = Vec3::ZERO;
            n[axis] = sign;
            // Two tangents so that (u, v, n) is right-handed: the winding faces outward.
            let mut u = Vec3::ZERO;
            u[(axis + 1) % 3] = 1.0;
            let v = n.cross(u);
            let base = m.positions.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                m.positions.push(n + u * a + v * b);
                m.normals.as_mut().unwrap().push(n);
                m.uvs.as_mut().unwrap().push(Vec2::new((a + 1.0) * 0.5, (b + 1.0) * 0.5));
            }
            m.indices.push([base, base + 1, base + 2]);
            m.indices.push([base + 2, base + 3, base]);
        }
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
