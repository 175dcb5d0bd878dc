//! The film: reconstruction filters and the exact accumulation of samples.
//!
//! Each sample adds `filter weight x radiance` and `filter weight` to every pixel in
//! the filter's footprint. Sums are kept in 128-bit fixed point (2^-60 resolution):
//! integer addition is associative, so any split of the image into tiles and sample
//! ranges, merged in any order, gives the same bits as one render. A pixel's value is
//! the weighted sum divided by the weight sum, once, at the end.

use crate::math::{Spectrum, Vec2};

/// Reconstruction filters with Mitsuba's radii and formulas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Filter {
    /// `box`: radius 0.5, weight 1.
    Box { radius: f32 },
    /// `tent`: radius 1 by default, 1 - |x| / radius.
    Tent { radius: f32 },
    /// `gaussian`: stddev 0.5 by default, radius 4 stddev, shifted to reach 0 at the radius.
    Gaussian { stddev: f32, radius: f32 },
}

impl Filter {
    pub fn radius(&self) -> f32 {
        match *self {
            Filter::Box { radius } | Filter::Tent { radius } | Filter::Gaussian { radius, .. } => radius,
        }
    }
    #[inline]
    pub fn eval(&self, x: f32) -> f32 {
        let x = x.abs();
        match *self {
            Filter::Box { radius } => {
                if x <= radius {
                    1.0
                } else {
                    0.0
                }
            }
            Filter::Tent { radius } => (1.0 - x / radius).max(0.0),
            Filter::Gaussian { stddev, radius } => {
                let alpha = -1.0 / (2.0 * stddev * stddev);
                ((alpha * x * x).exp() - (alpha * radius * radius).exp()).max(0.0)
            }
        }
    }
    /// Pixels a tile must extend by so that every splat of its samples lands inside.
    pub fn margin(&self) -> u32 {
        (self.radius() - 0.5).max(0.0).ceil() as u32
    }
}

pub const FIXED_SHIFT: u32 = 60;
const FIXED_SCALE: f64 = (1u64 << FIXED_SHIFT) as f64;
/// Larger per-splat values are clamped, so that a pixel can take ~10^8 of them before the i128 sum could overflow.
pub const MAX_SPLAT: f64 = 1e12;

#[inline]
pub fn to_fixed(v: f64) -> i128 {
    (v.clamp(-MAX_SPLAT, MAX_SPLAT) * FIXED_SCALE).round() as i128
}

#[inline]
pub fn from_fixed(v: i128) -> f64 {
    v as f64 / FIXED_SCALE
}

/// A rectangle of pixels, [x0, x0 + w) x [y0, y0 + h), in image (crop) coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Rect {
    pub x0: u32,
    pub y0: u32,
    pub w: u32,
    pub h: u32,
}

impl Rect {
    pub fn area(&self) -> u64 {
        self.w as u64 * self.h as u64
    }
    /// Grown by `m` on each side, clipped to a `width x height` image.
    pub fn expand_clip(&self, m: u32, width: u32, height: u32) -> Rect {
        let x0 = self.x0.saturating_sub(m);
        let y0 = self.y0.saturating_sub(m);
        let x1 = (self.x0 + self.w + m).min(width);
        let y1 = (self.y0 + self.h + m).min(height);
        Rect { x0, y0, w: x1 - x0, h: y1 - y0 }
    }
}

/// Accumulated sums of one pixel: weighted R, G, B and the weight.
pub type PixelSums = [i128; 4];

/// Fixed-point sums over a rectangle: a partial render or the whole image.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    pub rect: Rect,
    pub data: Vec<PixelSums>,
}

impl Block {
    pub fn new(rect: Rect) -> Self {
        Block { rect, data: vec![[0; 4]; rect.area() as usize] }
    }

    /// Splat one sample at continuous image position `pos` (pixel centres at +0.5).
    /// Contributions outside this block are dropped; a tile's block includes the margin.
    #[inline]
    pub fn splat(&mut self, filter: &Filter, pos: Vec2, value: Spectrum) {
        let r = filter.radius();
        let p = pos - Vec2::splat(0.5);
        let bx0 = self.rect.x0 as i64;
        let by0 = self.rect.y0 as i64;
        let lo_x = ((p.x - r).ceil() as i64).max(bx0);
        let hi_x = ((p.x + r).floor() as i64).min(bx0 + self.rect.w as i64 - 1);
        let lo_y = ((p.y - r).ceil() as i64).max(by0);
        let hi_y = ((p.y + r).floor() as i64).min(by0 + self.rect.h as i64 - 1);
        if lo_x > hi_x || lo_y > hi_y {
            return;
        }
        let mut wx = [0f32; 16];
        let nx = ((hi_x - lo_x + 1) as usize).min(16);
        for (i, w) in wx.iter_mut().enumerate().take(nx) {
            *w = filter.eval((lo_x + i as i64) as f32 - p.x);
        }
        for y in lo_y..=hi_y {
            let wy = filter.eval(y as f32 - p.y);
            if wy == 0.0 {
                continue;
            }
            let row = ((y - by0) as usize) * self.rect.w as usize;
            for (i, &wxi) in wx.iter().enumerate().take(nx) {
                let w = (wxi * wy) as f64;
                if w == 0.0 {
                    continue;
                }
                let px = &mut self.data[row + (lo_x as usize + i - bx0 as usize)];
                px[0] += to_fixed(value.x as f64 * w);
                px[1] += to_fixed(value.y as f64 * w);
                px[2] += to_fixed(value.z as f64 * w);
                px[3] += to_fixed(w);
            }
        }
    }

    /// Add another block's sums where the rectangles overlap. Exact and order-free.
    pub fn merge(&mut self, other: &Block) {
        let a = self.rect;
        let b = other.rect;
        let x0 = a.x0.max(b.x0);
        let y0 = a.y0.max(b.y0);
        let x1 = (a.x0 + a.w).min(b.x0 + b.w);
        let y1 = (a.y0 + a.h).min(b.y0 + b.h);
        for y in y0..y1 {
            for x in x0..x1 {
                let d = &mut self.data[((y - a.y0) * a.w + (x - a.x0)) as usize];
                let s = &other.data[((y - b.y0) * b.w + (x - b.x0)) as usize];
                for c in 0..4 {
                    d[c] = d[c].wrapping_add(s[c]);
                }
            }
        }
    }

    /// Divide once: the developed image of this block (black where no weight landed).
    pub fn develop(&self) -> crate::imageio::RgbImage {
        let mut img = crate::imageio::RgbImage::new(self.rect.w as usize, self.rect.h as usize);
        for (o, s) in img.data.iter_mut().zip(&self.data) {
            if s[3] > 0 {
                let w = from_fixed(s[3]);
                *o = Spectrum::new(
                    (from_fixed(s[0]) / w) as f32,
                    (from_fixed(s[1]) / w) as f32,
                    (from_fixed(s[2]) / w) as f32,
                );
            }
        }
        img
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mitsuba_filter_shapes() {
        let t = Filter::Tent { radius: 1.0 };
        assert_eq!(t.eval(0.0), 1.0);
        assert_eq!(t.eval(0.5), 0.5);
        assert_eq!(t.eval(1.0), 0.0);
        let g = Filter::Gaussian { stddev: 0.5, radius: 2.0 };
        assert!(g.eval(2.0) == 0.0 && g.eval(0.0) > 0.99 && g.eval(1.0) > 0.0);
        assert_eq!(g.margin(), 2);
        assert_eq!(Filter::Box { radius: 0.5 }.margin(), 0);
        assert_eq!(t.margin(), 1);
    }

    #[test]
    fn splats_weights_sum_like_the_filter() {
        let f = Filter::Tent { radius: 1.0 };
        let mut b = Block::new(Rect { x0: 0, y0: 0, w: 4, h: 4 });
        b.splat(&f, Vec2::new(1.75, 2.25), Spectrum::ONE);
        let total: f64 = b.data.iter().map(|p| from_fixed(p[3])).sum();
        // Tent weights at offsets 0.25 / 0.75 in x and 0.25 / 0.75 in y.
        let expect = (0.75f64 + 0.25) * (0.75 + 0.25);
        assert!((total - expect).abs() < 1e-9, "{total}");
    }

    #[test]
    fn merge_in_pieces_is_bit_identical() {
        let f = Filter::Gaussian { stddev: 0.5, radius: 2.0 };
        let full_rect = Rect { x0: 0, y0: 0, w: 9, h: 7 };
        let samples: Vec<(Vec2, Spectrum)> = (0..500)
            .map(|i| {
                let x = (i as f32 * 0.618_034).fract() * 9.0;
                let y = (i as f32 * 0.414_213).fract() * 7.0;
                (Vec2::new(x, y), Spectrum::new(x * 1e-3, y * 7.0, 1e6 / (1.0 + i as f32)))
            })
            .collect();
        let mut whole = Block::new(full_rect);
        for (p, v) in &samples {
            whole.splat(&f, *p, *v);
        }
        // Two tiles with their margins, merged in reverse order.
        let left = Rect { x0: 0, y0: 0, w: 4, h: 7 };
        let right = Rect { x0: 4, y0: 0, w: 5, h: 7 };
        let mut parts = Vec::new();
        for tile in [left, right] {
            let mut b = Block::new(tile.expand_clip(f.margin(), 9, 7));
            for (p, v) in samples.iter().rev() {
                if (p.x as u32) >= tile.x0 && (p.x as u32) < tile.x0 + tile.w {
                    b.splat(&f, *p, *v);
                }
            }
            parts.push(b);
        }
        let mut merged = Block::new(full_rect);
        for b in parts.iter().rev() {
            merged.merge(b);
        }
        assert_eq!(merged, whole);
    }
}
