//! Splitting a job into work units: tiles of the image times ranges of sample indices.
//! Pure and deterministic; the merge is exact, so the plan never changes the image.

use kestrel_core::film::Rect;
use kestrel_core::render::tiles;
use std::ops::Range;

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnitSpec {
    pub index: u32,
    pub tile: Rect,
    pub samples: Range<u64>,
}

/// Units for a `width x height` image at `spp`: sample ranges outermost, so that an
/// early look at a job shows the whole image at low spp rather than a few finished tiles.
pub fn plan(width: u32, height: u32, spp: u64, tile: u32, spp_per_unit: u64) -> Vec<UnitSpec> {
    let image = Rect { x0: 0, y0: 0, w: width, h: height };
    let tiles = tiles(image, tile.max(1));
    let step = spp_per_unit.max(1);
    let mut out = Vec::new();
    let mut start = 0;
    while start < spp {
        let end = (start + step).min(spp);
        for t in &tiles {
            out.push(UnitSpec { index: out.len() as u32, tile: *t, samples: start..end });
        }
        start = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Every (pixel, sample index) pair is covered by exactly one unit.
        #[test]
        fn covers_every_pixel_and_sample_once(w in 1u32..70, h in 1u32..50, spp in 1u64..20, tile in 1u32..40, per in 1u64..25) {
            let units = plan(w, h, spp, tile, per);
            let mut count = vec![0u32; (w * h) as usize * spp as usize];
            for (i, u) in units.iter().enumerate() {
                prop_assert_eq!(u.index as usize, i);
                prop_assert!(u.tile.x0 + u.tile.w <= w && u.tile.y0 + u.tile.h <= h);
                for y in u.tile.y0..u.tile.y0 + u.tile.h {
                    for x in u.tile.x0..u.tile.x0 + u.tile.w {
                        for s in u.samples.clone() {
                            count[((y * w + x) as u64 * spp + s) as usize] += 1;
                        }
                    }
                }
            }
            prop_assert!(count.iter().all(|&c| c == 1));
        }
    }
}
