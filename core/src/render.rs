//! Rendering a rectangle of the image over a range of sample indices into a [`Block`].
//!
//! This is the one function every mode uses: `kestrel` renders the whole image with
//! it, farm workers render work units with it, so their images agree bit for bit.

use crate::film::{Block, Rect};
use crate::integrator::{Counters, Integrator};
use crate::math::Vec2;
use crate::sampler::SampleStream;
use crate::scene::Scene;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

#[derive(Debug, Default, Clone, Copy)]
pub struct RenderStats {
    pub samples: u64,
    pub rays: u64,
    pub shadow_rays: u64,
    /// Samples whose radiance was NaN or infinite: counted, never splatted.
    pub nonfinite: u64,
}

impl RenderStats {
    pub fn add(&mut self, o: &RenderStats) {
        self.samples += o.samples;
        self.rays += o.rays;
        self.shadow_rays += o.shadow_rays;
        self.nonfinite += o.nonfinite;
    }
}

/// Render `tile` (image pixels) for sample indices `samples`, on the calling thread.
/// The block covers the tile plus the filter margin, clipped to the image.
///
/// With the film's `sample_border`, a tile at an edge of the image also renders the
/// pixels beyond that edge within the filter's margin, as Mitsuba does: their samples
/// splat into the image's edge pixels. Their seeds number the pixels of the image grown
/// by the margin; they are not counted in `samples` (which stays the tile's area times
/// the sample range) and carry no moments (they have no pixel of their own).
pub fn render_tile(
    scene: &Scene,
    integ: &dyn Integrator,
    tile: Rect,
    samples: Range<u64>,
    seed: u64,
) -> (Block, RenderStats) {
    let crop = scene.film.crop;
    let filter = scene.film.filter;
    let mut block = Block::with_alpha(tile.expand_clip(filter.margin(), crop.w, crop.h), scene.film.alpha);
    // As Mitsuba: with a visible environment every sample covers its pixel; otherwise
    // the samples whose camera ray meets a surface do.
    let env_visible = scene.environment.is_some() && !scene.integrator.hide_emitters;
    let border = if scene.film.sample_border { filter.margin() as i64 } else { 0 };
    let (w, h) = (crop.w as i64, crop.h as i64);
    let grow = |lo: u32, len: u32, size: i64| {
        let (lo, hi) = (lo as i64, (lo + len) as i64);
        (if lo == 0 { -border } else { lo }, if hi == size { hi + border } else { hi })
    };
    let (x0, x1) = grow(tile.x0, tile.w, w);
    let (y0, y1) = grow(tile.y0, tile.h, h);
    let mut stats = RenderStats::default();
    let mut c = Counters::default();
    for y in y0..y1 {
        for x in x0..x1 {
            let inside = (0..w).contains(&x) && (0..h).contains(&y);
            // Without a border this is y * w + x, the numbering every render has used.
            let pixel = ((y + border) * (w + 2 * border) + (x + border)) as u64;
            for si in samples.clone() {
                let mut s = SampleStream::with_kind(scene.sampler, seed, pixel, si);
                let pos = Vec2::new(x as f32, y as f32) + s.next_2d();
                let aperture = s.next_2d();
                let ray = scene.camera.sample_ray(scene.film_position(pos), aperture);
                c.valid = false;
                let l = integ.li(scene, ray, &mut s, &mut c);
                if inside {
                    stats.samples += 1;
                }
                if l.is_finite() {
                    let alpha = if env_visible || c.valid { 1.0 } else { 0.0 };
                    block.splat_with_alpha(&filter, pos, l, alpha);
                    if inside {
                        block.add_moment(x as u32, y as u32, l);
                    }
                } else {
                    stats.nonfinite += 1;
                }
            }
        }
    }
    stats.rays = c.rays;
    stats.shadow_rays = c.shadow_rays;
    (block, stats)
}

/// Split a rectangle into tiles of at most `size` x `size`, row by row.
pub fn tiles(rect: Rect, size: u32) -> Vec<Rect> {
    let size = size.max(1);
    let mut out = Vec::new();
    let mut y = rect.y0;
    while y < rect.y0 + rect.h {
        let h = size.min(rect.y0 + rect.h - y);
        let mut x = rect.x0;
        while x < rect.x0 + rect.w {
            let w = size.min(rect.x0 + rect.w - x);
            out.push(Rect { x0: x, y0: y, w, h });
            x += w;
        }
        y += h;
    }
    out
}

/// Render `rect` for `samples` in parallel on rayon's pool. `progress` is called with
/// the number of samples finished so far (from worker threads).
pub fn render_rect(
    scene: &Scene,
    integ: &dyn Integrator,
    rect: Rect,
    samples: Range<u64>,
    seed: u64,
    progress: &(dyn Fn(u64) + Sync),
) -> (Block, RenderStats) {
    let crop = scene.film.crop;
    let out = Mutex::new(Block::new(rect.expand_clip(scene.film.filter.margin(), crop.w, crop.h)));
    let total = Mutex::new(RenderStats::default());
    let done = AtomicU64::new(0);
    tiles(rect, 16).into_par_iter().for_each(|t| {
        let (b, st) = render_tile(scene, integ, t, samples.clone(), seed);
        // Exact integer sums: the order tiles arrive in cannot change the result.
        out.lock().unwrap().merge(&b);
        total.lock().unwrap().add(&st);
        let d = done.fetch_add(st.samples, Ordering::Relaxed) + st.samples;
        progress(d);
    });
    (out.into_inner().unwrap(), total.into_inner().unwrap())
}

/// Sample work per pass of [`render_rect_until`]: small enough that a stop request is
/// honoured within a fraction of a second, large enough that a pass keeps every thread
/// busy.
const SAMPLES_PER_PASS: u64 = 1 << 16;

/// [`render_rect`] in passes over consecutive sample ranges, stopping before a pass
/// once `stop` is set. Returns the block, its stats and the end of the samples it
/// covers (`samples.start` if it stopped before the first pass). The same bits as
/// `render_rect` over the covered range: sample values depend only on their indices.
pub fn render_rect_until(
    scene: &Scene,
    integ: &dyn Integrator,
    rect: Rect,
    samples: Range<u64>,
    seed: u64,
    stop: &std::sync::atomic::AtomicBool,
) -> (Block, RenderStats, u64) {
    let crop = scene.film.crop;
    let mut out = Block::with_alpha(rect.expand_clip(scene.film.filter.margin(), crop.w, crop.h), scene.film.alpha);
    let mut stats = RenderStats::default();
    let per_pass = (SAMPLES_PER_PASS / rect.area().max(1)).max(1);
    let mut at = samples.start;
    while at < samples.end && !stop.load(Ordering::Relaxed) {
        let end = (at + per_pass).min(samples.end);
        let (b, st) = render_rect(scene, integ, rect, at..end, seed, &|_| {});
        out.merge(&b);
        stats.add(&st);
        at = end;
    }
    (out, stats, at)
}

/// The whole image for the scene's own sample count.
pub fn render_image(scene: &Scene, integ: &dyn Integrator, progress: &(dyn Fn(u64) + Sync)) -> (Block, RenderStats) {
    let crop = scene.film.crop;
    render_rect(scene, integ, Rect { x0: 0, y0: 0, w: crop.w, h: crop.h }, 0..scene.spp as u64, scene.seed, progress)
}
