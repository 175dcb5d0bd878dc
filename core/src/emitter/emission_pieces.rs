//! Sampling a textured mesh light by its radiance times area.
//!
//! Each triangle is cut into k x k equal sub-triangles (k from the triangle's size in
//! texels, so that a piece covers about one texel, within a budget of pieces per
//! light), and each piece is weighted by its area times an upper bound of the texture's
//! luminance over the piece. A piece is picked by weight and a point in it uniformly
//! by area. Because the weight bounds the luminance from above, every point the light
//! emits from has a positive density, whatever the uv layout (overlapping, mirrored or
//! tiled uvs included): the estimate stays unbiased and its noise follows the texture.
//! A texture that gives no useful bound (a checkerboard, a constant) weighs pieces by
//! its global maximum, which is sampling by area.

use crate::math::{warp, Vec2};
use crate::shape::mesh::Mesh;
use crate::texture::Texture;

/// Most pieces one light is cut into (8 bytes each for the table, 4 for the bound).
const MAX_PIECES: u64 = 1 << 20;
/// Most sub-triangles per triangle side.
const MAX_K: u32 = 2048;

#[derive(Debug)]
pub struct EmissionPieces {
    /// Per triangle: its first piece and its subdivision k (k * k pieces).
    first: Vec<u32>,
    k: Vec<u32>,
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

impl EmissionPieces {
    pub fn build(mesh: &Mesh, texture: &Texture) -> Self {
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
        let (mut cdf, mut bound) = (Vec::with_capacity(count as usize), Vec::with_capacity(count as usize));
        let mut acc = 0.0f64;
        for (t, &kt) in k.iter().enumerate() {
            let piece_area = mesh.tri_area(t) as f64 / (kt * kt) as f64;
            let uv = uv_of(t);
            for local in 0..kt * kt {
                let c = piece_corners(kt, local);
                let at = |b: Vec2| uv[0] * (1.0 - b.x - b.y) + uv[1] * b.x + uv[2] * b.y;
                let m = texture.luminance_bound(&[at(c[0]), at(c[1]), at(c[2])]).unwrap_or(global);
                bound.push(m);
                acc += m as f64 * piece_area;
                cdf.push(acc);
            }
        }
        EmissionPieces { first, k, cdf, bound, total: acc }
    }

    /// Pieces this light was cut into.
    pub fn len(&self) -> usize {
        self.bound.len()
    }
    pub fn is_empty(&self) -> bool {
        self.bound.is_empty()
    }

    /// A triangle and barycentrics, and the density per unit area there.
    pub fn sample(&self, u: Vec2) -> Option<(usize, Vec2, f32)> {
        if !(self.total > 0.0) {
            return None;
        }
        let target = u.x as f64 * self.total;
        let p = self.cdf.partition_point(|&c| c <= target).min(self.cdf.len() - 1);
        let lo = if p == 0 { 0.0 } else { self.cdf[p - 1] };
        let w = self.cdf[p] - lo;
        if !(w > 0.0) {
            return None;
        }
        let ux = (((target - lo) / w) as f32).clamp(0.0, 1.0 - f32::EPSILON);
        let t = self.first.partition_point(|&f| f as usize <= p) - 1;
        let local = p as u32 - self.first[t];
        let c = piece_corners(self.k[t], local);
        let b = warp::square_to_uniform_triangle(Vec2::new(ux, u.y));
        let bary = c[0] * (1.0 - b.x - b.y) + c[1] * b.x + c[2] * b.y;
        Some((t, bary, (self.bound[p] as f64 / self.total) as f32))
    }

    /// The density per unit area of [`Self::sample`] at triangle `t`, barycentrics `b`.
    pub fn pdf_area(&self, t: usize, b: Vec2) -> f32 {
        if !(self.total > 0.0) || t >= self.k.len() {
            return 0.0;
        }
        let p = self.first[t] + piece_of(self.k[t], b);
        (self.bound[p as usize] as f64 / self.total) as f32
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
