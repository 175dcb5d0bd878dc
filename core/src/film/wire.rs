//! A partial's wire form, owned by the film: the bytes a worker sends for a [`Block`],
//! their decoding, and the bounds any genuine partial's sums stay within. The farm
//! treats partials as opaque blocks checked here; only the film knows their layout.

use super::{to_fixed, Block, Rect, MAX_MOMENT, MAX_SPLAT, N, SUMS, SUM_Y, SUM_YY, W};

/// Bytes of one pixel's sums in a partial's payload.
pub const PIXEL_BYTES: usize = SUMS * 16;

/// A payload or its sums that no worker rendering the unit could have produced.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PartialError {
    #[error("{got} bytes for a {w}x{h} block, expected {plain} (or {with_alpha} with alpha)")]
    Size { got: usize, w: u32, h: u32, plain: u64, with_alpha: u64 },
    #[error("the partial {0}")]
    Implausible(String),
}

/// Bytes of the partial payload of a block of `pixels` pixels, or None past u64.
pub fn payload_bytes(pixels: u64, alpha: bool) -> Option<u64> {
    pixels.checked_mul(PIXEL_BYTES as u64 + if alpha { 16 } else { 0 })
}

/// A block's sums as the partial payload: `SUMS` little-endian i128 per pixel, then,
/// for films with alpha, one i128 of coverage per pixel.
pub fn encode(b: &Block) -> Vec<u8> {
    let mut out = Vec::with_capacity(b.data.len() * (PIXEL_BYTES + if b.alpha.is_some() { 16 } else { 0 }));
    for px in &b.data {
        for v in px {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    for v in b.alpha.iter().flatten() {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Decode a payload for `rect`, checking its size (the alpha plane is told apart by it).
pub fn decode(rect: Rect, bytes: &[u8]) -> Result<Block, PartialError> {
    let n = rect.area() as usize;
    let plain = payload_bytes(rect.area(), false);
    let with_alpha = payload_bytes(rect.area(), true);
    let alpha = match bytes.len() as u64 {
        l if Some(l) == plain => false,
        l if Some(l) == with_alpha => true,
        _ => {
            return Err(PartialError::Size {
                got: bytes.len(),
                w: rect.w,
                h: rect.h,
                plain: plain.unwrap_or(u64::MAX),
                with_alpha: with_alpha.unwrap_or(u64::MAX),
            })
        }
    };
    let mut b = Block::with_alpha(rect, alpha);
    let (sums, coverage) = bytes.split_at(n * PIXEL_BYTES);
    for (px, chunk) in b.data.iter_mut().zip(sums.chunks_exact(PIXEL_BYTES)) {
        for (c, v) in px.iter_mut().zip(chunk.chunks_exact(16)) {
            *c = i128::from_le_bytes(v.try_into().unwrap());
        }
    }
    for (a, v) in b.alpha.iter_mut().flatten().zip(coverage.chunks_exact(16)) {
        *a = i128::from_le_bytes(v.try_into().unwrap());
    }
    Ok(b)
}

/// What a unit's partial was rendered with, which bounds its sums.
#[derive(Debug, Clone, Copy)]
pub struct PartialBounds {
    /// Samples per pixel of the unit.
    pub samples: u64,
    /// The filter's margin in pixels: samples of up to `(2m + 1)^2` pixels reach one.
    pub filter_margin: u32,
    /// Whether the film writes alpha (the partial must carry coverage exactly then).
    pub alpha: bool,
}

impl Block {
    /// Sums a genuine partial can hold: weights within +-(samples that can reach a
    /// pixel) (filters with negative lobes give negative ones; no filter weight exceeds
    /// 1), colour sums bounded by the clamp on single splats, moments by their count.
    pub fn check_plausible(&self, b: &PartialBounds) -> Result<(), PartialError> {
        let bad = |why: String| Err(PartialError::Implausible(why));
        let m = b.filter_margin as u64 * 2 + 1;
        let per_pixel = b.samples.checked_mul(m * m).filter(|&p| p <= super::MAX_PIXEL_SAMPLES);
        let Some(per_pixel) = per_pixel else {
            return bad(format!("claims {} samples per pixel, more than its sums can hold", b.samples));
        };
        let (n, per_pixel) = (b.samples as i128, per_pixel as i128);
        let max_w = to_fixed(1.0) * per_pixel;
        let max_c = to_fixed(MAX_SPLAT) * per_pixel;
        let max_y = to_fixed(MAX_MOMENT) * n;
        if self.alpha.is_some() != b.alpha {
            return bad(format!(
                "{} an alpha plane, the job {}",
                if self.alpha.is_some() { "has" } else { "lacks" },
                if b.alpha { "writes alpha" } else { "writes none" }
            ));
        }
        // Coverage is at most 1 per sample, weighted like the colour: bounded like the weight.
        if let Some(i) = self.alpha.iter().flatten().position(|a| a.abs() > max_w) {
            return bad(format!("holds an impossible coverage sum at pixel {i}"));
        }
        for (i, px) in self.data.iter().enumerate() {
            if px[W].abs() > max_w
                || px[..3].iter().any(|c| c.abs() > max_c)
                || !(0..=n).contains(&px[N])
                || !(0..=max_y).contains(&px[SUM_Y])
                || px[SUM_YY] < 0
            {
                return bad(format!("holds impossible sums at pixel {i}: {px:?}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_round_trip_and_size_check() {
        let r = Rect { x0: 3, y0: 4, w: 5, h: 2 };
        let mut b = Block::new(r);
        for (i, px) in b.data.iter_mut().enumerate() {
            *px = [i as i128 * 7, -(i as i128), i128::MAX - i as i128, 1 << 100, 3, i as i128, 1 << 120];
        }
        let bytes = encode(&b);
        assert_eq!(decode(r, &bytes).unwrap(), b);
        let err = decode(r, &bytes[..bytes.len() - 1]).unwrap_err().to_string();
        assert!(err.contains("expected 1120"), "{err}");
        // With an alpha plane: 16 more bytes per pixel, told apart by the length.
        let mut a = b.clone();
        a.alpha = Some((0..10).map(|i| i as i128 * -3).collect());
        let bytes = encode(&a);
        assert_eq!(Some(bytes.len() as u64), payload_bytes(10, true));
        assert_eq!(decode(r, &bytes).unwrap(), a);
        assert!(decode(r, &bytes[..bytes.len() - 16]).is_err());
        assert_eq!(payload_bytes(u64::MAX / 8, false), None);
    }

    #[test]
    fn implausible_sums_are_named() {
        let filter = super::super::Filter::box_filter();
        let r = Rect { x0: 0, y0: 0, w: 2, h: 2 };
        let mut b = Block::new(r);
        for _ in 0..4 {
            b.splat(&filter, crate::math::Vec2::new(0.5, 0.5), crate::math::Spectrum::splat(2.0));
            b.add_moment(0, 0, crate::math::Spectrum::splat(2.0));
        }
        let bounds = PartialBounds { samples: 4, filter_margin: 0, alpha: false };
        assert_eq!(b.check_plausible(&bounds), Ok(()));
        // More samples than the unit has.
        assert!(b.check_plausible(&PartialBounds { samples: 3, ..bounds }).is_err());
        // Sample counts whose bounds would overflow are refused, not wrapped.
        let huge = PartialBounds { samples: u64::MAX / 2, filter_margin: 8, alpha: false };
        assert!(b.check_plausible(&huge).unwrap_err().to_string().contains("more than its sums can hold"));
        let mut neg = b.clone();
        neg.data[1][W] = -(1i128 << 100);
        assert!(neg.check_plausible(&bounds).unwrap_err().to_string().contains("pixel 1"));
        let mut with_alpha = b.clone();
        with_alpha.alpha = Some(vec![0; 4]);
        assert!(with_alpha.check_plausible(&bounds).unwrap_err().to_string().contains("alpha"));
    }
}
