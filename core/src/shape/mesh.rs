//! Triangle meshes: what `obj`, `ply`, `rectangle` and `cube` become after loading.

use crate::math::{DMat4, Vec2, Vec3};
use rayon::prelude::*;

#[derive(Debug, Clone, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals; `None` means flat shading with face normals.
    pub normals: Option<Vec<Vec3>>,
    pub uvs: Option<Vec<Vec2>>,
    pub indices: Vec<[u32; 3]>,
    /// Named per-vertex or per-face data (PLY colours and custom properties, serialized
    /// colours), as Mitsuba names them (`vertex_color`, `face_foo`): what the
    /// `mesh_attribute` texture reads. Empty for most meshes.
    pub attributes: Vec<MeshAttribute>,
}

/// One attribute: 1 or 3 channels per vertex, or per triangle (a polygon's value is
/// repeated on each triangle of its fan).
#[derive(Debug, Clone)]
pub struct MeshAttribute {
    pub name: String,
    pub per_face: bool,
    pub channels: usize,
    pub data: Vec<f32>,
}

impl MeshAttribute {
    /// The value at barycentrics (b1, b2) of triangle `tri` (its vertices `v`), as 3
    /// channels (a 1-channel attribute repeated) and as the 1-channel value (for 3
    /// channels: their luminance).
    pub fn at(&self, tri: usize, v: [u32; 3], b: Vec2) -> Vec3 {
        let c = self.channels;
        let get = |i: usize| -> Vec3 {
            let s = &self.data[i * c..i * c + c];
            if c == 3 {
                Vec3::new(s[0], s[1], s[2])
            } else {
                Vec3::splat(s[0])
            }
        };
        if self.per_face {
            get(tri)
        } else {
            let [a, bb, cc] = v.map(|i| get(i as usize));
            a * (1.0 - b.x - b.y) + bb * b.x + cc * b.y
        }
    }
}

impl Mesh {
    /// Apply `to_world` to positions (and normals by the inverse transpose).
    pub fn transform(&mut self, m: &DMat4) {
        self.positions
            .par_iter_mut()
            .with_min_len(1 << 12)
            .for_each(|p| *p = m.transform_point3(p.as_dvec3()).as_vec3());
        if let Some(ns) = self.normals.as_mut() {
            let nt = m.inverse().transpose();
            ns.par_iter_mut()
                .with_min_len(1 << 12)
                .for_each(|n| *n = nt.transform_vector3(n.as_dvec3()).normalize_or_zero().as_vec3());
        }
        // A mirroring transform turns the winding, and with it the face normals, inside out;
        // Mitsuba keeps the winding as it is, and so do we.
    }

    pub fn tri(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[i];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }

    /// The point of triangle `i` at barycentrics `b` = (b1, b2), its normal (the face
    /// normal turned like the shading normal, Mitsuba's convention for emitters) and,
    /// if `UV`, its uv (the barycentrics for a mesh without uvs; else zero, so that
    /// untextured lights pay nothing for it).
    #[inline]
    pub fn surface_at<const UV: bool>(&self, i: usize, b: Vec2) -> (Vec3, Vec3, Vec2) {
        self.surface_at_facing::<UV>(i, b, self.face_normal(i))
    }

    /// [`Self::surface_at`] given triangle `i`'s [`Self::face_normal`] `ng`.
    #[inline]
    pub fn surface_at_facing<const UV: bool>(&self, i: usize, b: Vec2, ng: Vec3) -> (Vec3, Vec3, Vec2) {
        let [a, bb, c] = self.tri(i);
        let w = 1.0 - b.x - b.y;
        let p = a * w + bb * b.x + c * b.y;
        let [ia, ib, ic] = self.indices[i].map(|k| k as usize);
        let n = match &self.normals {
            Some(ns) => {
                let sn = (ns[ia] * w + ns[ib] * b.x + ns[ic] * b.y).normalize_or(ng);
                if sn.dot(ng) < 0.0 {
                    -ng
                } else {
                    ng
                }
            }
            None => ng,
        };
        let uv = match (UV, &self.uvs) {
            (false, _) => Vec2::ZERO,
            (true, Some(t)) => t[ia] * w + t[ib] * b.x + t[ic] * b.y,
            (true, None) => b,
        };
        (p, n, uv)
    }

    /// The unit normal of triangle `i` by its winding (zero if degenerate).
    pub fn face_normal(&self, i: usize) -> Vec3 {
        let [a, b, c] = self.tri(i);
        (b - a).cross(c - a).normalize_or_zero()
    }

    pub fn tri_area(&self, i: usize) -> f32 {
        let [a, b, c] = self.tri(i);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Calls `f` with each triangle's area in order, the areas worked out in parallel a
    /// block at a time (so sums over them are the same bits as one loop's).
    pub fn for_each_tri_area(&self, mut f: impl FnMut(f32)) {
        const BLOCK: usize = 1 << 16;
        let mut areas = Vec::with_capacity(self.indices.len().min(BLOCK));
        for start in (0..self.indices.len()).step_by(BLOCK) {
            let end = (start + BLOCK).min(self.indices.len());
            (start..end).into_par_iter().with_min_len(1024).map(|i| self.tri_area(i)).collect_into_vec(&mut areas);
            areas.iter().for_each(|&a| f(a));
        }
    }

    /// Drop triangles that are degenerate, not finite, or so far out (beyond 1e15) that
    /// their area or bounds overflow f32; they can never be hit sensibly and would only
    /// poison the BVH. Returns how many were dropped.
    pub fn drop_degenerate(&mut self) -> usize {
        const LIMIT: f32 = 1e15;
        let before = self.indices.len();
        let pos = &self.positions;
        let keep: Vec<bool> = self
            .indices
            .par_iter()
            .with_min_len(1 << 12)
            .map(|&[a, b, c]| {
                let (a, b, c) = (pos[a as usize], pos[b as usize], pos[c as usize]);
                let sane = |v: Vec3| v.is_finite() && v.abs().max_element() < LIMIT;
                let area2 = (b - a).cross(c - a).length_squared();
                sane(a) && sane(b) && sane(c) && area2 > 0.0 && area2.is_finite()
            })
            .collect();
        let mut k = keep.iter();
        self.indices.retain(|_| *k.next().unwrap());
        // Face attributes follow their triangles.
        for at in self.attributes.iter_mut().filter(|a| a.per_face) {
            let c = at.channels;
            let mut i = 0;
            at.data.retain(|_| {
                let kept = keep[i / c];
                i += 1;
                kept
            });
        }
        before - self.indices.len()
    }

    /// Mitsuba's smooth normals for meshes without them: angle-weighted face normals.
    /// Each face's three weighted normals are computed in parallel, a block of faces at a
    /// time, and summed into the vertices in face order: the same bits on any number of
    /// threads as one loop over the faces.
    pub fn recompute_vertex_normals(&mut self) {
        const FACES_PER_BLOCK: usize = 1 << 16;
        let positions = &self.positions;
        let mut acc = vec![Vec3::ZERO; positions.len()];
        let mut weighted = Vec::with_capacity(self.indices.len().min(FACES_PER_BLOCK));
        for block in self.indices.chunks(FACES_PER_BLOCK) {
            block
                .par_iter()
                .with_min_len(1024)
                .map(|&face| corner_normals(positions, face))
                .collect_into_vec(&mut weighted);
            for (face, corners) in block.iter().zip(&weighted) {
                if let Some(corners) = corners {
                    for (&v, n) in face.iter().zip(corners) {
                        acc[v as usize] += *n;
                    }
                }
            }
        }
        let normals = acc.into_iter().map(|n| n.normalize_or(Vec3::Z)).collect();
        self.normals = Some(normals);
    }

    /// Drop vertex normals that only repeat every triangle's face normal (a flat-shaded
    /// mesh: rectangles, cubes, exports with split vertices): the shading normal is then
    /// the face normal itself, and hits and light samples skip interpolating and
    /// normalising it (4% of the instructions of a render of the shared Cornell box,
    /// whose rectangles and cubes carry such normals). Kept if any corner
    /// of any triangle differs by more than 1e-5 (or points against the winding, which
    /// the vertex normals then orient).
    pub fn drop_flat_normals(&mut self) {
        let Some(ns) = &self.normals else { return };
        let flat = (0..self.indices.len()).into_par_iter().with_min_len(1 << 12).all(|i| {
            let face = self.face_normal(i);
            self.indices[i].iter().all(|&v| (ns[v as usize].normalize_or_zero() - face).abs().max_element() <= 1e-5)
        });
        if flat {
            self.normals = None;
        }
    }

    pub fn flip_normals(&mut self) {
        for t in self.indices.iter_mut() {
            t.swap(1, 2);
        }
        if let Some(ns) = self.normals.as_mut() {
            ns.iter_mut().for_each(|n| *n = -*n);
        }
    }
}

/// A face's normal weighted by its angle at each corner (None for a degenerate face,
/// which adds nothing).
fn corner_normals(positions: &[Vec3], face: [u32; 3]) -> Option<[Vec3; 3]> {
    let p = face.map(|i| positions[i as usize]);
    let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
    if n == Vec3::ZERO {
        return None;
    }
    Some(std::array::from_fn(|k| {
        let e1 = (p[(k + 1) % 3] - p[k]).normalize_or_zero();
        let e2 = (p[(k + 2) % 3] - p[k]).normalize_or_zero();
        n * e1.dot(e2).clamp(-1.0, 1.0).acos()
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Normals that repeat the face normals go; smooth ones, and flat ones that point
    /// against the winding (which orient the surface), stay.
    #[test]
    fn only_normals_that_repeat_the_faces_are_dropped() {
        let mut flat = crate::shape::rectangle::mesh();
        flat.drop_flat_normals();
        assert!(flat.normals.is_none());
        let mut against = crate::shape::rectangle::mesh();
        against.normals = Some(vec![-Vec3::Z; 4]);
        against.drop_flat_normals();
        assert!(against.normals.is_some());
        let mut smooth = crate::shape::rectangle::mesh();
        smooth.normals.as_mut().unwrap()[2] = Vec3::new(0.1, 0.0, 1.0).normalize();
        smooth.drop_flat_normals();
        assert!(smooth.normals.is_some());
    }

    #[test]
    fn vertex_normals_and_areas_are_the_same_bits_on_any_number_of_threads_as_one_loop_over_the_faces() {
        // A bumpy grid larger than a block, with a degenerate face: vertices shared by
        // faces of different blocks.
        let side = 300u32;
        let positions: Vec<Vec3> = (0..side * side)
            .map(|i| {
                let (x, y) = ((i % side) as f32, (i / side) as f32);
                Vec3::new(x, y, (x * 0.37).sin() * (y * 0.21).cos() * 3.0)
            })
            .collect();
        let mut indices = Vec::new();
        for y in 0..side - 1 {
            for x in 0..side - 1 {
                let i = y * side + x;
                indices.push([i, i + 1, i + side]);
                indices.push([i + 1, i + side + 1, i + side]);
            }
        }
        indices.push([0, 0, 1]);
        assert!(indices.len() > 1 << 17, "faces in several blocks");
        let mut acc = vec![Vec3::ZERO; positions.len()];
        for &face in &indices {
            if let Some(corners) = corner_normals(&positions, face) {
                for k in 0..3 {
                    acc[face[k] as usize] += corners[k];
                }
            }
        }
        let expected: Vec<Vec3> = acc.into_iter().map(|n| n.normalize_or(Vec3::Z)).collect();
        for threads in [1, 3] {
            let mut mesh = Mesh { positions: positions.clone(), indices: indices.clone(), ..Default::default() };
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| mesh.recompute_vertex_normals());
            let got = mesh.normals.unwrap();
            assert!(got
                .iter()
                .zip(&expected)
                .all(|(a, b)| a.to_array().map(f32::to_bits) == b.to_array().map(f32::to_bits)));
        }
        // Not a stub: the bumps tilt the normals, the flat corner's face adds nothing.
        assert!(expected.iter().filter(|n| n.z < 0.99).count() > 10_000);

        // The areas come in order, whatever the threads: a running sum is one loop's bits.
        let mesh = Mesh { positions, indices, ..Default::default() };
        let serial: Vec<f64> = (0..mesh.indices.len())
            .scan(0.0f64, |acc, i| {
                *acc += mesh.tri_area(i) as f64;
                Some(*acc)
            })
            .collect();
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut running = Vec::new();
            let mut acc = 0.0f64;
            pool.install(|| {
                mesh.for_each_tri_area(|a| {
                    acc += a as f64;
                    running.push(acc)
                })
            });
            assert_eq!(running, serial);
        }
    }
}
