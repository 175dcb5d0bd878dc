//! Random numbers as a pure function of (seed, pixel, sample index, dimension).
//!
//! No state carries from one sample to the next, so any set of sample indices can be
//! rendered anywhere, in any order, and merge into the image a single render gives.

use crate::math::Vec2;

#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The random stream of one sample.
#[derive(Debug, Clone)]
pub struct SampleStream {
    key: u64,
    dim: u64,
}

impl SampleStream {
    pub fn new(seed: u64, pixel: u64, sample: u64) -> Self {
        let key =
            mix64(mix64(mix64(seed ^ 0x5851_f42d_4c95_7f2d) ^ pixel) ^ sample.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        SampleStream { key, dim: 0 }
    }
    #[inline]
    pub fn next_1d(&mut self) -> f32 {
        self.dim += 1;
        let h = mix64(self.key ^ self.dim.wrapping_mul(0xd1b5_4a32_d192_ed03));
        // 24 bits: every value is exactly representable and strictly below 1.
        (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
    #[inline]
    pub fn next_2d(&mut self) -> Vec2 {
        let a = self.next_1d();
        Vec2::new(a, self.next_1d())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
