//! Random numbers as a pure function of (seed, pixel, sample index, dimension).
//!
//! No state carries from one sample to the next, so any set of sample indices can be
//! rendered anywhere, in any order, and merge into the image a single render gives.
//!
//! Two samplers:
//! - `Independent`: every number is a hash of (seed, pixel, sample, dimension).
//! - `Sobol`: Owen-scrambled 2D Sobol points (Burley 2020's hash-based scrambling),
//!   padded: each pair of dimensions (0-1, 2-3, ...) has its own scramble and its own
//!   shuffle of the sample index per pixel. The sample index is the point's index in the
//!   sequence, so a pixel's samples form one low-discrepancy sequence however the sample
//!   range is split; the first 2^m samples are a (0, m, 2)-net in every pair.

use crate::math::Vec2;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SamplerKind {
    Independent,
    Sobol,
}

/// Sobol direction numbers for the first two dimensions: van der Corput, and the
/// primitive polynomial x + 1 with Joe and Kuo's initial value (the recurrence is general).
const fn sobol_directions() -> [[u32; 32]; 2] {
    let mut v = [[0u32; 32]; 2];
    let mut k = 0;
    while k < 32 {
        v[0][k] = 1 << (31 - k);
        k += 1;
    }
    // (degree s, coefficient bits a, initial m values)
    let polys: [(usize, u32, [u32; 3]); 1] = [(1, 0, [1, 0, 0])];
    let mut d = 0;
    while d < 1 {
        let (s, a, init) = polys[d];
        let mut m = [0u32; 33];
        let mut i = 1;
        while i <= s {
            m[i] = init[i - 1];
            i += 1;
        }
        let mut k = s + 1;
        while k <= 32 {
            let mut x = m[k - s] ^ (m[k - s] << s);
            let mut j = 1;
            while j < s {
                if (a >> (s - 1 - j)) & 1 == 1 {
                    x ^= m[k - j] << j;
                }
                j += 1;
            }
            m[k] = x;
            k += 1;
        }
        let mut k = 1;
        while k <= 32 {
            v[d + 1][k - 1] = m[k] << (32 - k);
            k += 1;
        }
        d += 1;
    }
    v
}

const SOBOL: [[u32; 32]; 2] = sobol_directions();

/// The second dimension's generator matrix with its columns bit-reversed, applied a byte
/// of the index at a time: entry `[b][v]` is the XOR of the reversed direction numbers of
/// the set bits of `v`, shifted to byte `b`.
const fn reversed_byte_tables() -> [[u32; 256]; 4] {
    let mut t = [[0u32; 256]; 4];
    let mut b = 0;
    while b < 4 {
        let mut v = 0;
        while v < 256 {
            let mut x = 0u32;
            let mut j = 0;
            while j < 8 {
                if (v >> j) & 1 == 1 {
                    x ^= SOBOL[1][8 * b + j].reverse_bits();
                }
                j += 1;
            }
            t[b][v] = x;
            v += 1;
        }
        b += 1;
    }
    t
}

const SOBOL1_REVERSED: [[u32; 256]; 4] = reversed_byte_tables();

/// `sobol(index, 1).reverse_bits()`, by four table lookups.
#[inline]
fn sobol1_reversed(index: u32) -> u32 {
    let t = &SOBOL1_REVERSED;
    t[0][(index & 255) as usize]
        ^ t[1][((index >> 8) & 255) as usize]
        ^ t[2][((index >> 16) & 255) as usize]
        ^ t[3][(index >> 24) as usize]
}

#[inline]
#[cfg(test)]
fn sobol(index: u32, dim: usize) -> u32 {
    if dim == 0 {
        // Van der Corput: the generator matrix is the bit reversal.
        return index.reverse_bits();
    }
    let mut x = 0;
    let mut i = index;
    // Visit only the set bits of the index.
    while i != 0 {
        x ^= SOBOL[dim][i.trailing_zeros() as usize];
        i &= i - 1;
    }
    x
}

/// Burley's improved Laine-Karras permutation: each output bit depends only on the
/// bits below it, so on bit-reversed values it is a nested uniform (Owen) scramble.
#[inline]
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Burley's hash approximating a random nested uniform (Owen) scramble of a 32-bit value.
#[inline]
#[cfg(test)]
fn owen_scramble(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The hash of counter `n` under `key` (a dimension of a sample, a Sobol group).
#[inline(always)]
fn keyed(key: u64, n: u64) -> u64 {
    mix64(key ^ n.wrapping_mul(0xd1b5_4a32_d192_ed03))
}

/// The random stream of one sample.
#[derive(Debug, Clone)]
pub struct SampleStream {
    key: u64,
    dim: u64,
    kind: SamplerKind,
    /// (seed, pixel) only: the scrambles of a pixel's sequence must not depend on the sample.
    pixel_key: u64,
    /// The sample index, bit-reversed (the scrambles work on reversed values).
    sample_reversed: u32,
    group: u64,
    cache: [f32; 2],
}

/// 24 bits: every value is exactly representable and strictly below 1.
#[inline]
fn to_unit(bits32: u32) -> f32 {
    (bits32 >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

impl SampleStream {
    pub fn new(seed: u64, pixel: u64, sample: u64) -> Self {
        Self::with_kind(SamplerKind::Independent, seed, pixel, sample)
    }

    pub fn with_kind(kind: SamplerKind, seed: u64, pixel: u64, sample: u64) -> Self {
        let pixel_key = mix64(mix64(seed ^ 0x5851_f42d_4c95_7f2d) ^ pixel);
        let key = mix64(pixel_key ^ sample.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        SampleStream {
            key,
            dim: 0,
            kind,
            pixel_key,
            sample_reversed: (sample as u32).reverse_bits(),
            group: u64::MAX,
            cache: [0.0; 2],
        }
    }

    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        self.dim += 1;
        match self.kind {
            SamplerKind::Independent => {
                let h = keyed(self.key, self.dim);
                to_unit((h >> 32) as u32)
            }
            SamplerKind::Sobol => {
                let d = self.dim - 1;
                let (group, comp) = (d / 2, (d % 2) as usize);
                if group != self.group {
                    self.fill_group(group);
                }
                self.cache[comp]
            }
        }
    }

    /// The two coordinates of this sample's point in dimension pair `group`.
    fn fill_group(&mut self, group: u64) {
        // Three independent 32-bit seeds (index shuffle, two coordinates) from two mixes.
        let h = keyed(self.pixel_key, group + 1);
        let h2 = mix64(h);
        // The point is owen(sobol_d(owen(sample))) per coordinate; written so that bits are
        // reversed as few times as possible (dimension 0's matrix is the reversal itself).
        let index = laine_karras(self.sample_reversed, h as u32).reverse_bits();
        self.cache[0] = to_unit(laine_karras(index, (h >> 32) as u32).reverse_bits());
        self.cache[1] = to_unit(laine_karras(sobol1_reversed(index), h2 as u32).reverse_bits());
        self.group = group;
    }
    /// Two numbers (dimensions `d` and `d + 1`). The independent sampler takes both from
    /// one hash (its 64 bits hold two 24-bit numbers), half the work of two draws.
    #[inline(always)]
    pub fn next_2d(&mut self) -> Vec2 {
        match self.kind {
            SamplerKind::Independent => {
                self.dim += 2;
                let h = keyed(self.key, self.dim);
                Vec2::new(to_unit((h >> 32) as u32), to_unit(h as u32))
            }
            SamplerKind::Sobol => {
                let a = self.next_1d();
                Vec2::new(a, self.next_1d())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fast path (fewer bit reversals, table lookups) gives exactly the points of the
    /// plain formula owen(sobol_d(owen(sample))).
    #[test]
    fn fast_sobol_equals_the_plain_formula() {
        for sample in (0..5000u64).chain([u32::MAX as u64, 1 << 31, 123_456_789]) {
            let mut s = SampleStream::with_kind(SamplerKind::Sobol, 42, 777, sample);
            for group in 0..4u64 {
                let (a, b) = (s.next_1d(), s.next_1d());
                let h = keyed(s.pixel_key, group + 1);
                let h2 = mix64(h);
                let index = owen_scramble(sample as u32, h as u32);
                assert_eq!(a, to_unit(owen_scramble(sobol(index, 0), (h >> 32) as u32)));
                assert_eq!(b, to_unit(owen_scramble(sobol(index, 1), h2 as u32)));
            }
        }
    }

    /// The unscrambled first two dimensions are the classic Sobol points.
    #[test]
    fn sobol_points_are_the_standard_ones() {
        let pts: Vec<(f64, f64)> =
            (0..4).map(|i| (sobol(i, 0) as f64 / 2f64.powi(32), sobol(i, 1) as f64 / 2f64.powi(32))).collect();
        assert_eq!(pts, vec![(0.0, 0.0), (0.5, 0.5), (0.25, 0.75), (0.75, 0.25)]);
    }

    /// The first 2^m samples of a pixel are a (0, m, 2)-net in every aligned pair of
    /// dimensions: each elementary interval of area 2^-m holds exactly one point, which is
    /// what makes the sampler converge faster than independent samples. Every single
    /// dimension is stratified into 2^m equal bins.
    #[test]
    fn scrambled_points_are_nets_in_every_projection() {
        for m in [4u32, 6, 8] {
            let n = 1usize << m;
            let pts: Vec<[f32; 8]> = (0..n as u64)
                .map(|i| {
                    let mut s = SampleStream::with_kind(SamplerKind::Sobol, 3, 1234, i);
                    std::array::from_fn(|_| s.next_1d())
                })
                .collect();
            for d in 0..8 {
                let mut bins = vec![0u32; n];
                for p in &pts {
                    bins[(p[d] as f64 * n as f64) as usize] += 1;
                }
                assert!(bins.iter().all(|&c| c == 1), "m {m}, dim {d}: not stratified");
            }
            for (a, b) in [(0, 1), (2, 3), (4, 5), (6, 7)] {
                for bits_x in 0..=m {
                    let bits_y = m - bits_x;
                    let mut cells = vec![0u32; n];
                    for p in &pts {
                        let cx = (p[a] as f64 * (1u64 << bits_x) as f64) as usize;
                        let cy = (p[b] as f64 * (1u64 << bits_y) as f64) as usize;
                        cells[(cy << bits_x) | cx] += 1;
                    }
                    assert!(cells.iter().all(|&c| c == 1), "m {m}, dims ({a},{b}), {bits_x}x{bits_y}: not a net");
                }
            }
        }
        // Different pixels get different scrambles.
        let a = SampleStream::with_kind(SamplerKind::Sobol, 3, 1, 0).next_1d();
        let b = SampleStream::with_kind(SamplerKind::Sobol, 3, 2, 0).next_1d();
        assert_ne!(a, b);
    }

    #[test]
    fn same_inputs_same_numbers_and_roughly_uniform() {
        let mut a = SampleStream::new(7, 123, 4);
        let mut b = SampleStream::new(7, 123, 4);
        for _ in 0..10 {
            assert_eq!(a.next_1d(), b.next_1d());
        }
        let mut c = SampleStream::new(7, 123, 5);
        assert_ne!(SampleStream::new(7, 123, 4).next_1d(), c.next_1d());
        // Mean and variance of 100k draws over many streams: 1/2 and 1/12 within 5 sigma.
        let n = 100_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for i in 0..n {
            let v = SampleStream::new(1, i / 16, i % 16).next_1d() as f64;
            assert!((0.0..1.0).contains(&v));
            s += v;
            s2 += v * v;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!((mean - 0.5).abs() < 5.0 * (1.0f64 / 12.0 / n as f64).sqrt(), "{mean}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "{var}");
    }

    /// The independent sampler's pairs, two numbers from one hash, are uniform over the
    /// square (chi-square over 16 x 16 cells) and differ from pair to pair within a
    /// stream, so neither coordinate leans on the other.
    #[test]
    fn independent_pairs_are_uniform_over_the_square() {
        const CELLS: usize = 16;
        let n = 256_000;
        let mut counts = vec![0u32; CELLS * CELLS];
        let (mut sx, mut sy, mut sxy) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..n / 4 {
            let mut s = SampleStream::new(3, i / 8, i % 8);
            for _ in 0..4 {
                let p = s.next_2d();
                assert!((0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y));
                counts[(p.y * CELLS as f32) as usize * CELLS + (p.x * CELLS as f32) as usize] += 1;
                (sx, sy, sxy) = (sx + p.x as f64, sy + p.y as f64, sxy + (p.x * p.y) as f64);
            }
        }
        let expected = n as f64 / (CELLS * CELLS) as f64;
        let chi2: f64 = counts.iter().map(|&c| (c as f64 - expected).powi(2) / expected).sum();
        // 255 degrees of freedom: mean 255, sd ~22.6; 380 is beyond 5 sd.
        assert!(chi2 < 380.0, "chi-square {chi2}");
        let cov = sxy / n as f64 - (sx / n as f64) * (sy / n as f64);
        assert!(cov.abs() < 5.0 / 12.0 / (n as f64).sqrt(), "covariance {cov}");
        let mut s = SampleStream::new(3, 0, 0);
        assert_ne!(s.next_2d(), s.next_2d());
    }
}
