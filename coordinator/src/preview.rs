//! The image as it stands, for the dashboard: a bounded accumulator fed from every
//! committed partial, box-downsampled so that a job of any size costs at most
//! [`MAX_PREVIEW_PIXELS`] cells of exact sums. The sums are the film's own fixed-point
//! integers, so the preview is the same whatever order units arrive in.

use kestrel_core::film::{Block, W};

/// Cells a preview holds at most (64 bytes each: 64 MiB).
pub const MAX_PREVIEW_PIXELS: u64 = 1 << 20;

/// Weighted R, G, B and the weight of the pixels falling in each cell.
pub struct Preview {
    /// Image pixels per cell along each axis.
    pub scale: u32,
    pub width: u32,
    pub height: u32,
    sums: Vec<[i128; 4]>,
    /// Partials merged so far: the dashboard re-encodes only when this moved.
    pub version: u64,
}

impl Preview {
    /// A preview of a `width x height` image, at most [`MAX_PREVIEW_PIXELS`] cells.
    pub fn new(width: u32, height: u32) -> Self {
        let mut scale = 1u32;
        while (width.div_ceil(scale) as u64) * (height.div_ceil(scale) as u64) > MAX_PREVIEW_PIXELS {
            scale += 1;
        }
        let (w, h) = (width.div_ceil(scale), height.div_ceil(scale));
        Preview { scale, width: w, height: h, sums: vec![[0; 4]; w as usize * h as usize], version: 0 }
    }

    /// Merge a partial's sums (exactly: integer additions).
    pub fn add(&mut self, block: &Block) {
        let r = block.rect;
        for y in 0..r.h {
            let row = ((r.y0 + y) / self.scale) as usize * self.width as usize;
            for x in 0..r.w {
                let s = &block.data[(y * r.w + x) as usize];
                let cell = &mut self.sums[row + ((r.x0 + x) / self.scale) as usize];
                for c in 0..3 {
                    cell[c] = cell[c].wrapping_add(s[c]);
                }
                cell[3] = cell[3].wrapping_add(s[W]);
            }
        }
        self.version += 1;
    }

    /// 8-bit sRGB, scaled by 2^`exposure` first; cells without samples are black.
    pub fn develop(&self, exposure: f32) -> Vec<u8> {
        let gain = exposure.clamp(-20.0, 20.0).exp2();
        let mut out = Vec::with_capacity(self.sums.len() * 3);
        for s in &self.sums {
            for c in 0..3 {
                let v = if s[3] != 0 { (s[c] as f64 / s[3] as f64) as f32 * gain } else { 0.0 };
                out.push(to_srgb8(v));
            }
        }
        out
    }
}

/// 8-bit RGB pixels as a PNG.
pub fn encode_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    let mut png = Vec::new();
    let encoder = image::codecs::png::PngEncoder::new(&mut png);
    image::ImageEncoder::write_image(encoder, rgb, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    Ok(png)
}

fn to_srgb8(v: f32) -> u8 {
    let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    let s = if v <= 0.0031308 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use kestrel_core::film::{Filter, Rect};
    use kestrel_core::math::{Spectrum, Vec2};

    #[test]
    fn previews_are_bounded_and_average_their_cells() {
        let big = Preview::new(16384, 16384);
        assert!(big.width as u64 * big.height as u64 <= MAX_PREVIEW_PIXELS);
        assert_eq!((big.scale, big.width), (16, 1024));
        let odd = Preview::new(1500, 1);
        assert_eq!((odd.scale, odd.width, odd.height), (1, 1500, 1));

        // A 4 x 2 image at scale 2 (forced by building it small): two blocks in either
        // order give the same sums; a cell averages its pixels.
        let mut p = Preview { scale: 2, width: 2, height: 1, sums: vec![[0; 4]; 2], version: 0 };
        let mut q = Preview { scale: 2, width: 2, height: 1, sums: vec![[0; 4]; 2], version: 0 };
        let block = |x0: u32, v: f32| {
            let mut b = Block::new(Rect { x0, y0: 0, w: 2, h: 2 });
            for y in 0..2 {
                for x in x0..x0 + 2 {
                    b.splat(&Filter::box_filter(), Vec2::new(x as f32 + 0.5, y as f32 + 0.5), Spectrum::splat(v));
                }
            }
            b
        };
        let (a, b) = (block(0, 0.25), block(2, 1.0));
        p.add(&a);
        p.add(&b);
        q.add(&b);
        q.add(&a);
        assert_eq!(p.sums, q.sums);
        let px = p.develop(0.0);
        assert_eq!(px[0], to_srgb8(0.25));
        assert_eq!(px[3], 255);
        // One stop down halves the linear value.
        assert_eq!(p.develop(-1.0)[3], to_srgb8(0.5));
        assert!(encode_png(p.width, p.height, &p.develop(0.0)).unwrap().starts_with(b"\x89PNG"));
    }
}

/// Previews kept at once take at most this much memory: finished jobs' go first, then
/// the ones updated longest ago (an evicted live job's preview starts again from its
/// next partial).
pub const MAX_PREVIEWS_BYTES: u64 = 256 << 20;

/// The previews of the jobs the dashboard may show.
#[derive(Default)]
pub struct Previews {
    jobs: std::collections::HashMap<String, (Preview, u64)>,
    /// Bumped on every merge, to order previews by last use.
    clock: u64,
}

impl Preview {
    fn bytes(&self) -> u64 {
        self.sums.len() as u64 * 64
    }
}

impl Previews {
    /// Merge a committed partial of `job` (`width x height`) into its preview;
    /// `finished` tells which jobs have ended, for eviction.
    pub fn add(&mut self, job: &str, width: u32, height: u32, block: &Block, finished: impl Fn(&str) -> bool) {
        self.clock += 1;
        let now = self.clock;
        if !self.jobs.contains_key(job) {
            let fresh = Preview::new(width, height);
            let mut total: u64 = self.jobs.values().map(|(p, _)| p.bytes()).sum::<u64>() + fresh.bytes();
            while total > MAX_PREVIEWS_BYTES {
                // Finished first (false < true), then least recently merged.
                let Some(victim) =
                    self.jobs.iter().min_by_key(|(id, (_, t))| (!finished(id), *t)).map(|(id, _)| id.clone())
                else {
                    break;
                };
                total -= self.jobs.remove(&victim).map_or(0, |(p, _)| p.bytes());
            }
            self.jobs.insert(job.to_string(), (fresh, now));
        }
        let (p, t) = self.jobs.get_mut(job).expect("inserted");
        p.add(block);
        *t = now;
    }

    pub fn get(&self, job: &str) -> Option<&Preview> {
        self.jobs.get(job).map(|(p, _)| p)
    }

    pub fn remove(&mut self, job: &str) {
        self.jobs.remove(job);
    }
}
