//! Sampling a textured area light by its radiance times area.
//!
//! A mesh's triangles are cut into k x k equal sub-triangles (k from the triangle's
//! size in texels, so that a piece covers about one texel, within a budget of pieces
//! per light); a sphere, disk or cylinder is cut into a grid of cells over its (u, v)
//! parameterization, as fine as the texture. Each piece is weighted by its area times
//! an upper bound of the texture's luminance over the piece. A piece is picked by weight and a point in it uniformly
//! by area. Because the weight bounds the luminance from above, every point the light
//! emits from has a positive density, whatever the uv layout (overlapping, mirrored or
//! tiled uvs included): the estimate stays unbiased and its noise follows the texture.
//! A texture that gives no useful bound (a checkerboard, a constant) weighs pieces by
//! its global maximum, which is sampling by area.

use crate::math::{warp, Vec2, Vec3};
use crate::shape::mesh::Mesh;
use crate::shape::ShapeGeom;
use crate::texture::Texture;

/// Most pieces one light is cut into (8 bytes each for the table, 4 for the bound).
const MAX_PIECES: u64 = 1 << 20;
/// Most sub-triangles per triangle side.
const MAX_K: u32 = 2048;

#[derive(Debug)]
pub struct EmissionPieces {
    layout: Layout,
    /// Cumulative weights (bound x area) over all pieces.
    cdf: Vec<f64>,
    /// Per piece: the luminance bound (the area density is bound / total).
    bound: Vec<f32>,
    total: f64,
}

/// The three corners (barycentric (b1, b2)) of piece `local` of a triangle cut k x k.
/// Row j holds 2(k - j) - 1 pieces: up-pointing ones at even offsets, down at odd.
fn piece_corners(k: u32, local: u32) -> [Vec2; 3] {
    // The row: the largest j with 2kj - j^2 <= local.
    let (mut lo, mut hi) = (0u32, k);
    while hi - lo > 1 {
        let mid = (lo + hi) / 2;
        if row_start(k, mid) <= local {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let j = lo;
    let off = local - row_start(k, j);
    let (i, down) = (off / 2, off % 2 == 1);
    let s = 1.0 / k as f32;
    let c = |a: u32, b: u32| Vec2::new(a as f32 * s, b as f32 * s);
    if down {
        [c(i + 1, j), c(i + 1, j + 1), c(i, j + 1)]
    } else {
        [c(i, j), c(i + 1, j), c(i, j + 1)]
    }
}

#[derive(Debug)]
enum Layout {
    /// Per triangle: its first piece and its subdivision k (k * k pieces).
    Mesh { first: Vec<u32>, k: Vec<u32> },
    /// nu x nv uv cells, row by row.
    Grid { nu: u32, nv: u32 },
}

/// A uv cell's bounds (u0, u1, v0, v1).
pub type Cell = (f32, f32, f32, f32);

fn grid_cell(nu: u32, nv: u32, i: u32) -> Cell {
    let (iu, iv) = (i % nu, i / nu);
    (iu as f32 / nu as f32, (iu + 1) as f32 / nu as f32, iv as f32 / nv as f32, (iv + 1) as f32 / nv as f32)
}

fn row_start(k: u32, j: u32) -> u32 {
    2 * k * j - j * j
}

/// The piece of a triangle cut k x k that barycentrics (b1, b2) fall in.
fn piece_of(k: u32, b: Vec2) -> u32 {
    let x = (b.x * k as f32).max(0.0);
    let y = (b.y * k as f32).max(0.0);
    let j = (y as u32).min(k - 1);
    let i = (x as u32).min(k - 1 - j);
    let (fx, fy) = (x - i as f32, y - j as f32);
    let down = fx + fy > 1.0 && i + j + 1 < k;
    row_start(k, j) + 2 * i + u32::from(down)
}

/// A point drawn by [`EmissionPieces::sample`]: position, normal, uv, its density per
/// unit area, and on a mesh its triangle and barycentrics (else 0 and zero).
#[derive(Debug, Clone, Copy)]
pub struct PieceSample {
    pub p: Vec3,
    pub n: Vec3,
    pub uv: Vec2,
    pub pdf_area: f32,
    pub prim: u32,
    pub bary: Vec2,
}

impl EmissionPieces {
    /// The pieces of a textured light on `geom`, or None where sampling as an
    /// untextured light does better: a sphere is sampled by the solid angle of its
    /// visible cap, and cutting the whole sphere by texture spends half the samples
    /// on its far side (about 100x the variance on a smooth texture, measured by
    /// `textured_lights_are_sampled_by_their_radiance`).
    pub fn build(geom: &ShapeGeom, texture: &Texture) -> Option<Self> {
        match geom {
            ShapeGeom::Mesh(m) => Some(Self::build_mesh(m, texture)),
            ShapeGeom::Sphere(_) => None,
            ShapeGeom::Disk(d) => Some(Self::build_grid(texture, true, |c| d.cell_area(c))),
            ShapeGeom::Cylinder(c) => Some(Self::build_grid(texture, false, |cell| c.cell_area(cell))),
            ShapeGeom::Instance(_) => None,
        }
    }

    fn build_grid(texture: &Texture, planar: bool, cell_area: impl Fn(Cell) -> f64) -> Self {
        let span = |to: Vec2| (texture.texel_span(&[Vec2::ZERO, to, to]).ceil() as u32).clamp(1, 4096);
        let (mut nu, mut nv) = (span(Vec2::X), span(Vec2::Y));
        let cells = nu as u64 * nv as u64;
        if cells > MAX_PIECES {
            let f = (MAX_PIECES as f64 / cells as f64).sqrt();
            nu = ((nu as f64 * f) as u32).max(1);
            nv = ((nv as f64 * f) as u32).max(1);
        }
        let global = texture.max_luminance();
        let n = (nu * nv) as usize;
        let (mut areas, mut bound) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..nu * nv {
            let c @ (u0, u1, v0, v1) = grid_cell(nu, nv, i);
            let (a, b, cc, d) = (Vec2::new(u0, v0), Vec2::new(u1, v0), Vec2::new(u1, v1), Vec2::new(u0, v1));
            // Both halves of the cell: an affine to_uv can turn its corner past a triangle's box.
            let m = match (texture.luminance_bound(&[a, b, cc]), texture.luminance_bound(&[a, cc, d])) {
                (Some(x), Some(y)) => x.max(y),
                _ => global,
            };
            bound.push(m);
            areas.push(cell_area(c));
        }
        Self::finish(Layout::Grid { nu, nv }, bound, &areas, planar)
    }

    fn build_mesh(mesh: &Mesh, texture: &Texture) -> Self {
        let n = mesh.indices.len();
        let uv_of = |t: usize| -> [Vec2; 3] {
            match &mesh.uvs {
                Some(uv) => mesh.indices[t].map(|i| uv[i as usize]),
                None => [Vec2::ZERO, Vec2::X, Vec2::Y],
            }
        };
        // Subdivision from the triangle's longest edge in texels.
        let mut k: Vec<u32> = (0..n)
            .map(|t| {
                let texels = texture.texel_span(&uv_of(t));
                (texels.ceil() as u32).clamp(1, MAX_K)
            })
            .collect();
        let pieces: u64 = k.iter().map(|&k| (k as u64).pow(2)).sum();
        if pieces > MAX_PIECES {
            let f = (MAX_PIECES as f64 / pieces as f64).sqrt();
            k.iter_mut().for_each(|k| *k = ((*k as f64 * f).floor() as u32).max(1));
        }
        let mut first = Vec::with_capacity(n);
        let mut count = 0u32;
        for &kt in &k {
            first.push(count);
            count += kt * kt;
        }
        let global = texture.max_luminance();
        let (mut areas, mut bound) = (Vec::with_capacity(count as usize), Vec::with_capacity(count as usize));
        for (t, &kt) in k.iter().enumerate() {
            let piece_area = mesh.tri_area(t) as f64 / (kt * kt) as f64;
            let uv = uv_of(t);
            for local in 0..kt * kt {
                let c = piece_corners(kt, local);
                let at = |b: Vec2| uv[0] * (1.0 - b.x - b.y) + uv[1] * b.x + uv[2] * b.y;
                let m = texture
                    .luminance_bound_on(mesh, t)
                    .or_else(|| texture.luminance_bound(&[at(c[0]), at(c[1]), at(c[2])]))
                    .unwrap_or(global);
                bound.push(m);
                areas.push(piece_area);
            }
        }
        // A flat mesh (a rectangle, a panel) faces one way; on a curved or closed one the
        // bright part may face away from where it is seen.
        let n0 = (0..n).map(|t| mesh.face_normal(t)).find(|v| *v != Vec3::ZERO);
        let planar =
            n0.is_some_and(|n0| (0..n).all(|t| mesh.face_normal(t).dot(n0) > 1.0 - 1e-4 || mesh.tri_area(t) == 0.0));
        Self::finish(Layout::Mesh { first, k }, bound, &areas, planar)
    }

    /// The table from the pieces' bounds and areas. A light that is not flat gets a
    /// floor under its bounds (their area-weighted mean): half its samples by radiance,
    /// half by area, so that a bright part facing away from the receiver costs at most
    /// twice the variance of sampling by area.
    fn finish(layout: Layout, mut bound: Vec<f32>, areas: &[f64], planar: bool) -> Self {
        let weight = |bound: &[f32]| bound.iter().zip(areas).map(|(&b, &a)| b as f64 * a).sum::<f64>();
        let area: f64 = areas.iter().sum();
        if !planar && area > 0.0 {
            let floor = (weight(&bound) / area) as f32;
            bound.iter_mut().for_each(|b| *b += floor);
        }
        let mut acc = 0.0f64;
        let cdf = bound
            .iter()
            .zip(areas)
            .map(|(&b, &a)| {
                acc += b as f64 * a;
                acc
            })
            .collect();
        EmissionPieces { layout, cdf, bound, total: acc }
    }

    /// Pieces this light was cut into.
    pub fn len(&self) -> usize {
        self.bound.len()
    }
    pub fn is_empty(&self) -> bool {
        self.bound.is_empty()
    }

    /// The piece drawn for `u` and the remaining uniform numbers in [0, 1)^2.
    fn pick(&self, u: Vec2) -> Option<(usize, Vec2)> {
        if !(self.total > 0.0) {
            return None;
        }
        let target = u.x as f64 * self.total;
        let p = crate::math::count_at_most(&self.cdf, target).min(self.cdf.len() - 1);
        let lo = crate::math::sum_before(&self.cdf, p);
        let w = self.cdf[p] - lo;
        if !(w > 0.0) {
            return None;
        }
        let ux = (((target - lo) / w) as f32).clamp(0.0, 1.0 - f32::EPSILON);
        Some((p, Vec2::new(ux, u.y)))
    }

    fn density(&self, piece: usize) -> f32 {
        (self.bound[piece] as f64 / self.total) as f32
    }

    /// A point of the light's shape drawn by radiance times area.
    pub fn sample(&self, geom: &ShapeGeom, u: Vec2) -> Option<PieceSample> {
        let (p, u) = self.pick(u)?;
        let mut on = (0, Vec2::ZERO);
        let (pos, n, uv) = match (&self.layout, geom) {
            (Layout::Mesh { first, k }, ShapeGeom::Mesh(m)) => {
                let t = first.partition_point(|&f| f as usize <= p) - 1;
                let c = piece_corners(k[t], p as u32 - first[t]);
                let b = warp::square_to_uniform_triangle(u);
                let bary = c[0] * (1.0 - b.x - b.y) + c[1] * b.x + c[2] * b.y;
                on = (t as u32, bary);
                m.surface_at::<true>(t, bary)
            }
            (Layout::Grid { nu, nv }, g) => {
                let cell = grid_cell(*nu, *nv, p as u32);
                match g {
                    ShapeGeom::Sphere(s) => s.point_in_cell(cell, u),
                    ShapeGeom::Disk(d) => d.point_in_cell(cell, u),
                    ShapeGeom::Cylinder(c) => c.point_in_cell(cell, u),
                    _ => return None,
                }
            }
            _ => return None,
        };
        Some(PieceSample { p: pos, n, uv, pdf_area: self.density(p), prim: on.0, bary: on.1 })
    }

    /// The density per unit area of [`Self::sample`] at a hit: by its triangle and
    /// barycentrics on a mesh, by its uv on the other shapes.
    pub fn pdf_area(&self, prim: usize, bary: Vec2, uv: Vec2) -> f32 {
        if !(self.total > 0.0) {
            return 0.0;
        }
        let p = match &self.layout {
            Layout::Mesh { first, k } => match (first.get(prim), k.get(prim)) {
                (Some(&f), Some(&kt)) => (f + piece_of(kt, bary)) as usize,
                _ => return 0.0,
            },
            Layout::Grid { nu, nv } => {
                let iu = ((uv.x * *nu as f32) as u32).min(nu - 1);
                let iv = ((uv.y * *nv as f32) as u32).min(nv - 1);
                (iv * nu + iu) as usize
            }
        };
        self.density(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pieces tile the triangle: each barycentric point lies in the piece that
    /// `piece_of` names, and the corners of every piece are inside the triangle.
    #[test]
    fn pieces_tile_the_triangle() {
        for k in [1u32, 2, 3, 7, 16] {
            for local in 0..k * k {
                let c = piece_corners(k, local);
                for v in c {
                    assert!(v.x >= 0.0 && v.y >= 0.0 && v.x + v.y <= 1.0 + 1e-6, "k {k} piece {local}: {v}");
                }
                let centre = (c[0] + c[1] + c[2]) / 3.0;
                assert_eq!(piece_of(k, centre), local, "k {k}");
                let area = 0.5 * ((c[1] - c[0]).perp_dot(c[2] - c[0])).abs();
                assert!((area - 0.5 / (k * k) as f32).abs() < 1e-6);
            }
        }
    }
}
