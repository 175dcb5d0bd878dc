//! The film: reconstruction filters and the exact accumulation of samples.
//!
//! Each sample adds `filter weight x radiance` and `filter weight` to every pixel in
//! the filter's footprint. Sums are kept in 128-bit fixed point (2^-60 resolution):
//! integer addition is associative, so any split of the image into tiles and sample
//! ranges, merged in any order, gives the same bits as one render. A pixel's value is
//! the weighted sum divided by the weight sum, once, at the end.
//!
//! Beside the filtered sums, each pixel keeps the moments of the samples that started
//! in it (count, sum and sum of squares of their luminance), also as integers. They
//! give a per-pixel variance estimate (see [`crate::adaptive`]) that merges exactly too.

use crate::math::{Spectrum, Vec2};

pub mod sums_file;
pub mod wire;

pub use sums_file::SumsFile;

/// The shape of a reconstruction filter, with Mitsuba's radii and formulas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FilterKind {
    /// `box`: radius 0.5, weight 1.
    Box,
    /// `tent`: radius 1 by default, 1 - |x| / radius.
    Tent,
    /// `gaussian`: stddev 0.5 by default, radius 4 stddev, shifted to reach 0 at the radius.
    Gaussian { stddev: f32 },
    /// `mitchell` (B = C = 1/3 by default) and `catmullrom` (B = 0, C = 1/2): Mitchell and
    /// Netravali's cubics, radius 2, with negative lobes.
    Cubic { b: f32, c: f32 },
    /// `lanczos`: the windowed sinc with `lobes` lobes (default 3), radius = lobes.
    Lanczos,
}

/// Entries of the discretised filter, as Mitsuba's `MI_FILTER_RESOLUTION`.
const FILTER_RESOLUTION: usize = 31;

/// Mitsuba 3.9.1's discretised gaussian (`eval_discretized(i * 4 stddev / 31)`). Its
/// exp is approximate (about 1e-3 off in the tail); edge pixels follow the table, so
/// kestrel takes these values rather than its own exp, to give the same expected image.
#[allow(clippy::excessive_precision)]
const MITSUBA_GAUSSIAN_TABLE: [f32; FILTER_RESOLUTION] = [
    9.992471337e-01,
    9.909945130e-01,
    9.666379094e-01,
    9.273498654e-01,
    8.749833107e-01,
    8.119309545e-01,
    7.409480214e-01,
    6.649566293e-01,
    5.868499875e-01,
    5.093141198e-01,
    4.346830845e-01,
    3.648362160e-01,
    3.011452556e-01,
    2.444678247e-01,
    1.951834857e-01,
    1.532613188e-01,
    1.183473691e-01,
    8.985792100e-02,
    6.707049906e-02,
    4.919951782e-02,
    3.545692191e-02,
    2.509557456e-02,
    1.743470319e-02,
    1.187970955e-02,
    7.922288962e-03,
    5.156394094e-03,
    3.252941882e-03,
    1.969256904e-03,
    1.121652080e-03,
    5.745846429e-04,
    2.207871439e-04,
];

/// A reconstruction filter as Mitsuba's image block applies it: not the formula itself
/// but a table of it at `i * radius / 31`, looked up by truncation. The table is part
/// of what the image means (it shapes edges), so kestrel uses the same one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filter {
    pub kind: FilterKind,
    radius: f32,
    table: [f32; FILTER_RESOLUTION + 1],
    scale: f32,
}

impl Filter {
    pub fn new(kind: FilterKind, radius: f32) -> Self {
        let mut f =
            Filter { kind, radius, table: [0.0; FILTER_RESOLUTION + 1], scale: FILTER_RESOLUTION as f32 / radius };
        match kind {
            // Mitsuba's table: the same for every stddev as a function of x / stddev.
            FilterKind::Gaussian { .. } => f.table[..FILTER_RESOLUTION].copy_from_slice(&MITSUBA_GAUSSIAN_TABLE),
            _ => {
                for i in 0..FILTER_RESOLUTION {
                    f.table[i] = f.eval_exact(radius * i as f32 / FILTER_RESOLUTION as f32);
                }
            }
        }
        f
    }
    pub fn box_filter() -> Self {
        Self::new(FilterKind::Box, 0.5)
    }
    pub fn tent(radius: f32) -> Self {
        Self::new(FilterKind::Tent, radius)
    }
    pub fn gaussian(stddev: f32) -> Self {
        Self::new(FilterKind::Gaussian { stddev }, 4.0 * stddev)
    }
    pub fn cubic(b: f32, c: f32) -> Self {
        Self::new(FilterKind::Cubic { b, c }, 2.0)
    }
    pub fn lanczos(lobes: u32) -> Self {
        Self::new(FilterKind::Lanczos, lobes as f32)
    }
    pub fn radius(&self) -> f32 {
        self.radius
    }
    /// The filter's formula.
    pub fn eval_exact(&self, x: f32) -> f32 {
        let x = x.abs();
        match self.kind {
            FilterKind::Box => {
                if x <= self.radius {
                    1.0
                } else {
                    0.0
                }
            }
            FilterKind::Tent => (1.0 - x / self.radius).max(0.0),
            FilterKind::Gaussian { stddev } => {
                let alpha = -1.0 / (2.0 * stddev * stddev);
                ((alpha * x * x).exp() - (alpha * self.radius * self.radius).exp()).max(0.0)
            }
            FilterKind::Cubic { b, c } => {
                let (x2, x3) = (x * x, x * x * x);
                let v = if x < 1.0 {
                    (12.0 - 9.0 * b - 6.0 * c) * x3 + (-18.0 + 12.0 * b + 6.0 * c) * x2 + (6.0 - 2.0 * b)
                } else if x < 2.0 {
                    (-b - 6.0 * c) * x3 + (6.0 * b + 30.0 * c) * x2 + (-12.0 * b - 48.0 * c) * x + (8.0 * b + 24.0 * c)
                } else {
                    0.0
                };
                v / 6.0
            }
            FilterKind::Lanczos => {
                if x < 1e-4 {
                    1.0
                } else if x < self.radius {
                    let a = std::f32::consts::PI * x;
                    let b = a / self.radius;
                    (a.sin() * b.sin()) / (a * b)
                } else {
                    0.0
                }
            }
        }
    }
    /// The weight a splat at offset `x` gets (the discretised filter).
    #[inline]
    pub fn eval(&self, x: f32) -> f32 {
        let i = ((x.abs() * self.scale) as usize).min(FILTER_RESOLUTION);
        self.table[i]
    }
    /// Pixels a tile must extend by so that every splat of its samples lands inside.
    pub fn margin(&self) -> u32 {
        (self.radius - 0.5).max(0.0).ceil() as u32
    }

    /// How much this filter shrinks the variance of a pixel relative to the plain mean of
    /// the samples that started in it, for an image whose mean and variance are locally
    /// constant: `sum_k E[w^2 | k] / (sum_k E[w | k])^2` over the pixels k of the
    /// footprint (the delta-method variance of the weighted ratio), which for a
    /// separable filter is the square of the 1-D factor. 1 for the box filter.
    pub fn variance_factor(&self) -> f64 {
        const STEPS: usize = 4096;
        let m = self.margin() as i64 + 1;
        let (mut m1, mut m2) = (0.0f64, 0.0f64);
        for k in -m..=m {
            for s in 0..STEPS {
                let u = (s as f64 + 0.5) / STEPS as f64;
                let w = self.eval((0.5 - k as f64 - u) as f32) as f64;
                m1 += w / STEPS as f64;
                m2 += w * w / STEPS as f64;
            }
        }
        if m1 <= 0.0 {
            return 1.0;
        }
        let f = m2 / (m1 * m1);
        f * f
    }
}

pub const FIXED_SHIFT: u32 = 60;
const FIXED_SCALE: f64 = (1u64 << FIXED_SHIFT) as f64;
/// Larger per-splat values are clamped, so that a pixel can take ~10^8 of them before the i128 sum could overflow.
pub const MAX_SPLAT: f64 = 1e12;
/// Most samples that may reach one pixel (its own and its neighbours' within the
/// filter margin): past it the clamped sums (colour at 2^-60, squared luminance at
/// 2^-40) could leave i128. Jobs that could exceed it are refused.
pub const MAX_PIXEL_SAMPLES: u64 = 100_000_000;

/// `x` rounded to the nearest integer, ties to even, in plain SSE2 arithmetic: below
/// 2^52 in magnitude, adding and removing 2^52 (with x's sign) rounds; at or above it
/// every f64 is an integer already.
#[inline]
fn round_to_integer(x: f64) -> f64 {
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    if x.abs() < TWO_52 {
        let m = TWO_52.copysign(x);
        (x + m) - m
    } else {
        x
    }
}

/// `x` rounded to nearest, ties to even, as an i64 in one instruction (`cvtsd2si`
/// rounds in the current mode, which Rust never changes from nearest-even), or None
/// where that instruction gives up: beyond the i64 range or NaN (and at -2^63 itself).
#[inline(always)]
fn round_to_i64(x: f64) -> Option<i64> {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvtsd_si64, _mm_set_sd};
        // SAFETY: SSE2 is part of every x86_64 CPU.
        let i = unsafe { _mm_cvtsd_si64(_mm_set_sd(x)) };
        (i != i64::MIN).then_some(i)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let r = round_to_integer(x);
        (r.abs() < 9.0e18).then_some(r as i64)
    }
}

/// A value in the film's fixed point, rounded to nearest. Hot (several per splat): the
/// common case converts in one instruction instead of the generic f64 -> i128 routine.
#[inline]
pub fn to_fixed(v: f64) -> i128 {
    let x = v.clamp(-MAX_SPLAT, MAX_SPLAT) * FIXED_SCALE;
    match round_to_i64(x) {
        Some(i) => i as i128,
        None => round_to_integer(x) as i128,
    }
}

/// A non-negative `x` rounded to nearest, ties away from zero (as `f64::round`), as an
/// integer: truncated in one instruction, then up if the dropped fraction (exact below
/// 2^52, zero above) is at least a half.
#[inline]
fn round_half_up(x: f64) -> i128 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvttsd_si64, _mm_set_sd};
        // SAFETY: as in `round_to_i64`.
        let i = unsafe { _mm_cvttsd_si64(_mm_set_sd(x)) };
        if i != i64::MIN {
            return i as i128 + (x - i as f64 >= 0.5) as i128;
        }
    }
    x.round() as i128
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

/// Accumulated sums of one pixel: weighted R, G, B, the weight (all at 2^-60), then the
/// moments of the samples that started in the pixel: their count (an integer), the sum
/// of their luminance (2^-60) and of its square (2^-40, for range).
pub type PixelSums = [i128; SUMS];

/// Values per pixel in [`PixelSums`].
pub const SUMS: usize = 7;
pub const W: usize = 3;
pub const N: usize = 4;
pub const SUM_Y: usize = 5;
pub const SUM_YY: usize = 6;

pub const SQUARE_SHIFT: u32 = 40;
const SQUARE_SCALE: f64 = (1u64 << SQUARE_SHIFT) as f64;
/// Luminance entering the moments is clamped here, so that a pixel can take ~10^8
/// samples of it before its sum of squares could overflow. It bounds only the variance
/// estimate of absurd fireflies, never the image.
pub const MAX_MOMENT: f64 = 1e9;

/// Rec. 709 luminance of linear RGB, the quantity the variance estimate tracks.
#[inline]
pub fn luminance(v: Spectrum) -> f64 {
    0.2126 * v.x as f64 + 0.7152 * v.y as f64 + 0.0722 * v.z as f64
}

#[inline]
pub fn square_from_fixed(v: i128) -> f64 {
    v as f64 / SQUARE_SCALE
}

/// Fixed-point sums over a rectangle: a partial render or the whole image.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    pub rect: Rect,
    pub data: Vec<PixelSums>,
    /// Filter-weighted coverage per pixel (2^-60), only for films that write alpha
    /// (`pixel_format` rgba): other scenes do not pay its 16 bytes per pixel.
    pub alpha: Option<Vec<i128>>,
}

impl Block {
    /// A full-width block's rows [y0, y1) as a block of their own: rows it holds are
    /// copied, rows beyond it are zero (so it also grows a block downward).
    pub fn rows(&self, y0: u32, y1: u32) -> Block {
        let r = self.rect;
        let rect = Rect { x0: r.x0, y0, w: r.w, h: y1.saturating_sub(y0) };
        let mut out = Block::new(rect);
        if self.alpha.is_some() {
            out.alpha = Some(vec![0; out.data.len()]);
        }
        let (from, to) = (y0.max(r.y0), y1.min(r.y0 + r.h));
        if from < to {
            let (w, src, dst) = (r.w as usize, (from - r.y0) as usize, (from - y0) as usize);
            let n = (to - from) as usize * w;
            out.data[dst * w..dst * w + n].copy_from_slice(&self.data[src * w..src * w + n]);
            if let (Some(a), Some(o)) = (self.alpha.as_ref(), out.alpha.as_mut()) {
                o[dst * w..dst * w + n].copy_from_slice(&a[src * w..src * w + n]);
            }
        }
        out
    }

    /// Drop a full-width block's first `n` rows: the rest move up, zero rows come in
    /// below, and the block covers the rows `n` further down (the same height).
    pub fn shift_up(&mut self, n: u32) {
        let (w, h) = (self.rect.w as usize, self.rect.h as usize);
        let k = (n as usize).min(h) * w;
        self.data.copy_within(k.., 0);
        let len = self.data.len();
        self.data[len - k..].fill([0; SUMS]);
        if let Some(a) = self.alpha.as_mut() {
            a.copy_within(k.., 0);
            a[len - k..].fill(0);
        }
        self.rect.y0 += n;
    }

    pub fn new(rect: Rect) -> Self {
        Block { rect, data: vec![[0; SUMS]; rect.area() as usize], alpha: None }
    }

    /// A block that also sums coverage (for films with an alpha channel).
    pub fn with_alpha(rect: Rect, alpha: bool) -> Self {
        let mut b = Self::new(rect);
        if alpha {
            b.alpha = Some(vec![0; rect.area() as usize]);
        }
        b
    }

    /// Record a sample that started in pixel (`x`, `y`) (image coordinates, inside this
    /// block) in that pixel's moments.
    #[inline]
    pub fn add_moment(&mut self, x: u32, y: u32, value: Spectrum) {
        let i = ((y - self.rect.y0) * self.rect.w + (x - self.rect.x0)) as usize;
        let l = luminance(value).clamp(0.0, MAX_MOMENT);
        let px = &mut self.data[i];
        px[N] += 1;
        px[SUM_Y] += to_fixed(l);
        px[SUM_YY] += round_half_up((l * l) * SQUARE_SCALE);
    }

    /// Splat one sample at continuous image position `pos` (pixel centres at +0.5).
    /// Contributions outside this block are dropped; a tile's block includes the margin.
    #[inline]
    pub fn splat(&mut self, filter: &Filter, pos: Vec2, value: Spectrum) {
        self.splat_with_alpha(filter, pos, value, 0.0)
    }

    /// [`Self::splat`], also adding `alpha` (the sample's coverage) to the alpha plane
    /// when the block has one.
    #[inline]
    pub fn splat_with_alpha(&mut self, filter: &Filter, pos: Vec2, value: Spectrum, alpha: f32) {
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
                let at = row + (lo_x as usize + i - bx0 as usize);
                let px = &mut self.data[at];
                px[0] += to_fixed(value.x as f64 * w);
                px[1] += to_fixed(value.y as f64 * w);
                px[2] += to_fixed(value.z as f64 * w);
                px[3] += to_fixed(w);
                if let Some(a) = self.alpha.as_mut() {
                    a[at] += to_fixed(alpha as f64 * w);
                }
            }
        }
    }

    /// Add another block's sums where the rectangles overlap. Exact and order-free:
    /// wrapping addition is associative, so the result is exact whenever the final sums
    /// fit, which [`MAX_PIXEL_SAMPLES`] guarantees for every job that is accepted.
    pub fn merge(&mut self, other: &Block) {
        let a = self.rect;
        let b = other.rect;
        let x0 = a.x0.max(b.x0);
        let y0 = a.y0.max(b.y0);
        let x1 = (a.x0 + a.w).min(b.x0 + b.w);
        let y1 = (a.y0 + a.h).min(b.y0 + b.h);
        if other.alpha.is_some() && self.alpha.is_none() {
            self.alpha = Some(vec![0; self.data.len()]);
        }
        for y in y0..y1 {
            for x in x0..x1 {
                let (di, si) = (((y - a.y0) * a.w + (x - a.x0)) as usize, ((y - b.y0) * b.w + (x - b.x0)) as usize);
                let (d, s) = (&mut self.data[di], &other.data[si]);
                for c in 0..SUMS {
                    d[c] = d[c].wrapping_add(s[c]);
                }
                if let (Some(da), Some(sa)) = (self.alpha.as_mut(), other.alpha.as_ref()) {
                    da[di] = da[di].wrapping_add(sa[si]);
                }
            }
        }
    }

    /// Divide once: the developed image of this block (black where no weight landed).
    /// Filters with negative lobes can leave a weight sum below zero; it divides like
    /// any other, as in Mitsuba.
    pub fn develop(&self) -> crate::imageio::RgbImage {
        let mut img = crate::imageio::RgbImage::new(self.rect.w as usize, self.rect.h as usize);
        img.alpha = self.alpha.as_ref().map(|a| {
            a.iter()
                .zip(&self.data)
                .map(|(&a, s)| if s[W] != 0 { (from_fixed(a) / from_fixed(s[W])) as f32 } else { 0.0 })
                .collect()
        });
        for (o, s) in img.data.iter_mut().zip(&self.data) {
            if s[W] != 0 {
                let w = from_fixed(s[W]);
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

    /// Mitsuba 3.9.1's `eval_discretized` at points off the table's grid and on both
    /// sides of an entry's edge (0.0644 and 0.0646 fall in entries 0 and 1 of the
    /// default gaussian), printed by Mitsuba: the lookup, not only the table, must agree.
    #[test]
    fn discretised_lookup_matches_mitsuba_off_the_grid() {
        let cases: [(Filter, &[(f32, f32)]); 3] = [
            (
                Filter::gaussian(0.5),
                &[
                    (0.0, 0.9992471),
                    (0.0644, 0.9992471),
                    (0.0646, 0.9909945),
                    (0.3, 0.8749833),
                    (0.77, 0.3648362),
                    (1.3, 0.0354569),
                    (1.6, 0.0079223),
                    (1.99, 0.0002208),
                ],
            ),
            (Filter::gaussian(0.25), &[(0.1, 0.9273499), (0.4, 0.3011453), (0.9, 0.0019693)]),
            (Filter::tent(1.5), &[(0.1, 0.9354839), (0.4, 0.7419355), (0.9, 0.4193548), (1.49, 0.032258)]),
        ];
        for (f, pts) in cases {
            for &(x, want) in pts {
                assert!((f.eval(x) - want).abs() < 2e-6, "{:?} at {x}: {} vs Mitsuba's {want}", f.kind, f.eval(x));
                assert_eq!(f.eval(-x), f.eval(x));
            }
        }
    }

    #[test]
    fn mitsuba_filter_shapes() {
        let t = Filter::tent(1.0);
        // Mitsuba 3.9.1 eval_discretized: 1, 0.96774 (0.05), 0.51613 (0.5), 0.12903 (0.9), 0 (1).
        for (x, v) in [(0.0, 1.0), (0.05, 0.96774), (0.5, 0.51613), (0.9, 0.12903), (1.0, 0.0)] {
            assert!((t.eval(x) - v).abs() < 1e-5, "tent({x}) = {}", t.eval(x));
        }
        let g = Filter::gaussian(0.5);
        for (x, v) in [(0.125, 0.99099), (0.5, 0.66496), (1.0, 0.15326), (1.95, 0.00022), (2.0, 0.0)] {
            assert!((g.eval(x) - v).abs() < 1e-5, "gaussian({x}) = {}", g.eval(x));
        }
        // ... and the table is within Mitsuba's exp error of the formula.
        for i in 0..FILTER_RESOLUTION {
            let x = 2.0 * i as f32 / FILTER_RESOLUTION as f32;
            assert!((g.eval(x) - g.eval_exact(x)).abs() < 1e-3, "{x}");
        }
        assert_eq!(g.margin(), 2);
        assert_eq!(Filter::box_filter().margin(), 0);
        assert_eq!(t.margin(), 1);
    }

    /// Filters with negative lobes against Mitsuba 3.9.1's own discretised values
    /// (`mi.load_dict({...}).eval_discretized(x)`), an independent expectation.
    #[test]
    fn negative_lobe_filters_match_mitsuba() {
        let xs = [0.0, 0.3, 0.9, 1.2, 1.7, 2.4, 2.9];
        let cases: [(Filter, [f32; 7]); 5] = [
            (Filter::cubic(1.0 / 3.0, 1.0 / 3.0), [0.888889, 0.775745, 0.170327, -0.005043, -0.021632, 0.0, 0.0]),
            (Filter::cubic(0.2, 0.6), [0.933333, 0.819044, 0.17544, -0.048408, -0.041176, 0.0, 0.0]),
            (Filter::cubic(0.0, 0.5), [1.0, 0.859286, 0.126381, -0.056729, -0.035246, 0.0, 0.0]),
            (Filter::lanczos(3), [1.0, 0.853712, 0.124957, -0.102575, -0.099666, 0.031148, 0.004438]),
            (Filter::lanczos(2), [1.0, 0.869713, 0.135341, -0.070594, -0.029661, 0.0, 0.0]),
        ];
        for (f, want) in cases {
            for (x, w) in xs.iter().zip(want) {
                assert!((f.eval(*x) - w).abs() < 2e-6, "{:?} at {x}: {} vs {w}", f.kind, f.eval(*x));
            }
        }
        assert_eq!(Filter::lanczos(3).margin(), 3);
    }

    /// Negative lobes: tiles merged in any order still give the bits of one block, and a
    /// pixel whose weight sum is negative develops by dividing, not to black.
    #[test]
    fn negative_weights_merge_exactly_and_develop() {
        let f = Filter::lanczos(3);
        let rect = Rect { x0: 0, y0: 0, w: 12, h: 5 };
        let samples: Vec<(Vec2, Spectrum)> = (0..300)
            .map(|i| {
                (
                    Vec2::new((i as f32 * 0.618_034).fract() * 12.0, (i as f32 * 0.414_213).fract() * 5.0),
                    Spectrum::splat(1.0 + i as f32),
                )
            })
            .collect();
        let mut whole = Block::new(rect);
        let mut parts = [Block::new(Rect { x0: 0, y0: 0, w: 9, h: 5 }), Block::new(Rect { x0: 3, y0: 0, w: 9, h: 5 })];
        for (p, v) in &samples {
            whole.splat(&f, *p, *v);
            parts[usize::from(p.x >= 6.0)].splat(&f, *p, *v);
        }
        let mut merged = Block::new(rect);
        merged.merge(&parts[1]);
        merged.merge(&parts[0]);
        assert_eq!(merged, whole);
        let mut lone = Block::new(Rect { x0: 0, y0: 0, w: 3, h: 1 });
        lone.splat(&f, Vec2::new(1.7, 0.5), Spectrum::splat(2.0));
        assert!(lone.data[0][W] < 0, "1.2 px away the lanczos weight is negative");
        assert!((lone.develop().data[0].x - 2.0).abs() < 1e-4, "{:?}", lone.develop().data[0]);
    }

    /// The fast conversion rounds to nearest (ties to even) exactly as the generic one,
    /// on both sides of the i64 and 2^52 thresholds.
    #[test]
    fn fixed_point_conversion_is_exact() {
        let reference = |v: f64| (v.clamp(-MAX_SPLAT, MAX_SPLAT) * FIXED_SCALE).round_ties_even() as i128;
        let mut x = 1e-19f64;
        while x < 1e13 {
            for v in
                [x, -x, x * 1.37, x * (1.0 + f64::EPSILON), 0.5 / FIXED_SCALE, 1.5 / FIXED_SCALE, 7.9 / FIXED_SCALE]
            {
                assert_eq!(to_fixed(v), reference(v), "{v:e}");
            }
            x *= 1.9;
        }
        // Where the one-instruction conversion gives up (|x| reaching 2^63), and NaN.
        let edge = 8.0;
        for v in [edge, -edge, edge * (1.0 - f64::EPSILON), -edge * (1.0 - f64::EPSILON), edge * (1.0 + f64::EPSILON)] {
            assert_eq!(to_fixed(v), reference(v), "{v:e}");
        }
        assert_eq!(to_fixed(f64::NAN), 0);
        assert_eq!(to_fixed(0.0), 0);
        assert_eq!(to_fixed(f64::INFINITY), reference(MAX_SPLAT));
        assert_eq!(from_fixed(to_fixed(0.25)), 0.25);
    }

    /// The moments' rounding is `f64::round`'s (ties away from zero), on halves, just
    /// below them, across 2^52 and 2^63, and for the largest squared luminance.
    #[test]
    fn moment_rounding_is_f64_round() {
        let mut x = 1e-3f64;
        while x < 1e31 {
            let below_half = 0.5 - f64::EPSILON / 4.0;
            for v in [x, x * 1.37, x.floor() + 0.5, x.floor() + below_half, x * (1.0 + f64::EPSILON)] {
                assert_eq!(round_half_up(v), v.round() as i128, "{v:e}");
            }
            x *= 1.7;
        }
        let top = MAX_MOMENT * MAX_MOMENT * SQUARE_SCALE;
        assert_eq!(round_half_up(top), top.round() as i128);
        assert_eq!(round_half_up(0.0), 0);
    }

    #[test]
    fn splats_weights_sum_like_the_filter() {
        let f = Filter::tent(1.0);
        let mut b = Block::new(Rect { x0: 0, y0: 0, w: 4, h: 4 });
        b.splat(&f, Vec2::new(1.75, 2.25), Spectrum::ONE);
        let total: f64 = b.data.iter().map(|p| from_fixed(p[W])).sum();
        // Discretised tent weights at offsets 0.25 / 0.75 in x and in y.
        let w = |x: f64| 1.0 - (x * 31.0).floor() / 31.0;
        let expect = (w(0.25) + w(0.75)) * (w(0.25) + w(0.75));
        assert!((total - expect).abs() < 1e-6, "{total} vs {expect}");
    }

    #[test]
    fn merge_in_pieces_is_bit_identical() {
        let f = Filter::gaussian(0.5);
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
            whole.add_moment(p.x as u32, p.y as u32, *v);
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
                    b.add_moment(p.x as u32, p.y as u32, *v);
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
