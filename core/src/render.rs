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
    let mut out = Block::new(rect.expand_clip(scene.film.filter.margin(), crop.w, crop.h));
    let stats = render_rect_into(scene, integ, rect, samples, seed, progress, &mut out);
    (out, stats)
}

/// [`render_rect`] merging into `out`, which must cover `rect` grown by the filter's
/// margin (clipped to the image).
pub fn render_rect_into(
    scene: &Scene,
    integ: &dyn Integrator,
    rect: Rect,
    samples: Range<u64>,
    seed: u64,
    progress: &(dyn Fn(u64) + Sync),
    out: &mut Block,
) -> RenderStats {
    let crop = scene.film.crop;
    let reach = rect.expand_clip(scene.film.filter.margin(), crop.w, crop.h);
    let o = out.rect;
    assert!(
        o.x0 <= reach.x0 && o.y0 <= reach.y0 && o.x0 + o.w >= reach.x0 + reach.w && o.y0 + o.h >= reach.y0 + reach.h,
        "the block must hold every splat"
    );
    let out = Mutex::new(out);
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
    total.into_inner().unwrap()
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

/// Pixels of a [`Banded`] render's band (it keeps the sums of two, 112 bytes a pixel:
/// 448 MiB); images up to this size render as one band, exactly as [`render_image`].
pub const BAND_PIXELS: u64 = 2 << 20;

/// The whole image rendered a band of rows at a time, for images too large to hold as
/// sums (a 16k x 16k image's are 30 GB): [`Banded::rows`] hands out the final sums of
/// rows from the top, rendering the bands they need (their own and, for the filter's
/// margin, the next), and forgets rows once handed out. The sums are exact, so every
/// row is bit for bit the one [`render_image`] makes.
pub struct Banded<'a> {
    scene: &'a Scene,
    integ: &'a dyn Integrator,
    progress: &'a (dyn Fn(u64) + Sync),
    band_rows: u32,
    /// Rows whose samples are rendered: [0, rendered).
    rendered: u32,
    /// The sums of rows from the first not handed out, full width: two bands and the
    /// filter's reach above and below (allocated once, shifted up as rows go).
    open: Block,
    pub stats: RenderStats,
}

impl<'a> Banded<'a> {
    /// Bands of at most `band_pixels` pixels, in whole rows of 64 (an EXR writer's tile
    /// then straddles at most two bands), at least 64.
    pub fn new(
        scene: &'a Scene,
        integ: &'a dyn Integrator,
        progress: &'a (dyn Fn(u64) + Sync),
        band_pixels: u64,
    ) -> Self {
        let crop = scene.film.crop;
        let rows = (band_pixels / crop.w.max(1) as u64).clamp(1, crop.h.max(1) as u64) as u32;
        // A learning integrator's rounds span the whole image: one band.
        let band_rows =
            if rows >= crop.h || integ.learns() { crop.h.max(1) } else { (rows / 64 * 64).max(64).min(crop.h) };
        // Rows not handed out: at most one hand-out (a band) and the next band rendered
        // for its margin, with the filter's reach above and below.
        let span = (2 * band_rows + 2 * scene.film.filter.margin()).min(crop.h);
        Banded {
            scene,
            integ,
            progress,
            band_rows,
            rendered: 0,
            open: Block::with_alpha(Rect { x0: 0, y0: 0, w: crop.w, h: span }, scene.film.alpha),
            stats: RenderStats::default(),
        }
    }

    pub fn band_rows(&self) -> u32 {
        self.band_rows
    }

    /// The image's size (the film's crop).
    pub fn size(&self) -> (u32, u32) {
        (self.scene.film.crop.w, self.scene.film.crop.h)
    }

    /// The final sums of rows [y0, y1), at most a band of them, asked for in order from
    /// the top (y0 is where the last call ended).
    pub fn rows(&mut self, y0: u32, y1: u32) -> Block {
        let crop = self.scene.film.crop;
        let margin = self.scene.film.filter.margin();
        assert!(y0 == self.open.rect.y0 && y1 <= crop.h && y0 <= y1, "rows are handed out in order");
        assert!(y1 - y0 <= self.band_rows, "at most a band at a time");
        // A row is final once every row its filter reaches from below is rendered.
        while self.rendered < crop.h && self.rendered < y1.saturating_add(margin).min(crop.h) {
            let band = Rect { x0: 0, y0: self.rendered, w: crop.w, h: self.band_rows.min(crop.h - self.rendered) };
            let before = self.stats.samples;
            let progress = |d: u64| (self.progress)(before + d);
            let s = self.scene;
            let st = render_rounds_into(s, self.integ, band, s.spp as u64, s.seed, &progress, &mut self.open);
            self.stats.add(&st);
            self.rendered = band.y0 + band.h;
        }
        let out = self.open.rows(y0, y1);
        self.open.shift_up(y1 - y0);
        out
    }
}

/// The sample ranges of a learning integrator's rounds for `spp` samples per pixel:
/// 1, 2, 4, ... samples, the last round taking what is left once that is less than two
/// rounds' worth (so it is one to four times the one before it).
pub fn learning_rounds(spp: u64) -> Vec<Range<u64>> {
    let mut out = Vec::new();
    let (mut at, mut len) = (0u64, 1u64);
    while at < spp {
        let end = if spp - at < 2 * len { spp } else { at + len };
        out.push(at..end);
        at = end;
        len *= 2;
    }
    out
}

/// Samples `0..spp` of `rect` merged into `out` ([`render_rect_into`]); for a learning
/// integrator, round by round ([`learning_rounds`]), each round's integrator built from
/// what the round before it learned (`rect` must then be the whole image).
pub fn render_rounds_into(
    scene: &Scene,
    integ: &dyn Integrator,
    rect: Rect,
    spp: u64,
    seed: u64,
    progress: &(dyn Fn(u64) + Sync),
    out: &mut Block,
) -> RenderStats {
    if !integ.learns() {
        return render_rect_into(scene, integ, rect, 0..spp, seed, progress, out);
    }
    let mut stats = RenderStats::default();
    let mut learned: Option<Box<dyn Integrator>> = None;
    for (i, range) in learning_rounds(spp).into_iter().enumerate() {
        // The next round's integrator from what the rounds before learned (none is
        // built after the last).
        if i > 0 {
            learned = learned.as_deref().unwrap_or(integ).next_round();
        }
        let current = learned.as_deref().unwrap_or(integ);
        let before = stats.samples;
        let st = render_rect_into(scene, current, rect, range, seed, &|d| progress(before + d), out);
        stats.add(&st);
    }
    stats
}

/// The whole image for the scene's own sample count.
pub fn render_image(scene: &Scene, integ: &dyn Integrator, progress: &(dyn Fn(u64) + Sync)) -> (Block, RenderStats) {
    let crop = scene.film.crop;
    let image = Rect { x0: 0, y0: 0, w: crop.w, h: crop.h };
    let mut out = Block::with_alpha(image, scene.film.alpha);
    let stats = render_rounds_into(scene, integ, image, scene.spp as u64, scene.seed, progress, &mut out);
    (out, stats)
}
