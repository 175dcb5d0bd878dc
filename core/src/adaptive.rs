//! Rendering to an error target or a time budget.
//!
//! The error measure is the relative MSE of [`rel_mse_of`]: per pixel, the squared error
//! of its luminance over `mean^2 + eps`, where `eps = (0.1 x the image's mean
//! luminance)^2` keeps dark pixels from dominating and makes the measure independent of
//! the scene's radiance scale. The renderer estimates it without a reference from the
//! moments each pixel carries (see [`crate::film`]): the sample variance of the samples
//! that started in the pixel, over their count, times the filter's
//! [`variance_factor`](crate::film::Filter::variance_factor). "Relative standard error"
//! is its square root, so `--target-error 0.1` asks for an estimated relMSE of 1e-2.
//!
//! A target-error render proceeds in rounds over fixed tiles of [`ADAPTIVE_TILE`]
//! pixels. Every tile starts with [`INITIAL_SPP`] samples; after each round the tiles
//! whose estimate is above the target get more, as many as `relMSE ~ 1 / n` predicts
//! they need (rounded up to a power of two, at most 8x per round). The decisions depend
//! only on the merged sums, which are exact, so a target-error render is the same bits
//! however it is split, in one process or on the farm. A time budget starts with one
//! sample per pixel (always completed, so the image has no holes), caps each further
//! round to what the measured throughput says still fits, and stops starting work at
//! the deadline.

use crate::error::Error;
use crate::film::{from_fixed, luminance, square_from_fixed, Block, PixelSums, Rect, SumsFile, N, SUM_Y, SUM_YY, W};
use crate::integrator::Integrator;
use crate::math::Spectrum;
use crate::render::{render_tile, tiles, RenderStats};
use crate::scene::Scene;
use rayon::prelude::*;
use std::borrow::Cow;
use std::ops::Range;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Side of the square tiles whose sample counts adapt (fixed, so the result does not
/// depend on how a render is split into work units).
pub const ADAPTIVE_TILE: u32 = 32;
/// Samples per pixel of the first round.
pub const INITIAL_SPP: u64 = 8;
/// Default cap on samples per pixel when rendering to a target.
pub const DEFAULT_MAX_SPP: u64 = 1 << 16;
/// `eps` of the relative MSE, as a fraction of the image's mean luminance.
pub const EPS_FRACTION: f64 = 0.1;
/// Largest growth of a tile's sample count in one round.
const MAX_GROWTH: u64 = 8;
/// Safety margin on the predicted sample need (the estimate itself is noisy).
const NEED_MARGIN: f64 = 1.1;

/// What to stop at. With neither target nor budget, a render is not adaptive.
#[derive(Debug, Clone, PartialEq)]
pub struct Controls {
    /// Stop when the estimated relative standard error of the image is at most this.
    pub target_error: Option<f64>,
    /// Stop starting work after this many seconds.
    pub time_budget: Option<f64>,
    /// No tile gets more samples per pixel than this.
    pub max_spp: u64,
}

impl Controls {
    pub fn is_adaptive(&self) -> bool {
        self.target_error.is_some() || self.time_budget.is_some()
    }

    /// Refuse values that cannot mean anything.
    pub fn validate(&self) -> Result<(), String> {
        if let Some(e) = self.target_error {
            if !(e.is_finite() && e > 0.0) {
                return Err(format!("target error {e} must be a positive number"));
            }
        }
        if let Some(t) = self.time_budget {
            if !(t.is_finite() && t > 0.0) {
                return Err(format!("time budget {t} must be a positive number of seconds"));
            }
        }
        if self.max_spp == 0 {
            return Err("max spp must be at least 1".into());
        }
        Ok(())
    }
}

/// Mean luminance of a developed pixel (black where no weight landed).
#[inline]
pub fn pixel_luminance(px: &PixelSums) -> f64 {
    if px[W] == 0 {
        return 0.0;
    }
    let w = from_fixed(px[W]);
    luminance(Spectrum::new(
        (from_fixed(px[0]) / w) as f32,
        (from_fixed(px[1]) / w) as f32,
        (from_fixed(px[2]) / w) as f32,
    ))
}

/// Estimated variance of a pixel's value from its moments, or None with fewer than two
/// samples. `factor` is the film filter's variance factor.
pub fn pixel_variance(px: &PixelSums, factor: f64) -> Option<f64> {
    let n = px[N];
    if n < 2 {
        return None;
    }
    let n = n as f64;
    let (s, ss) = (from_fixed(px[SUM_Y]), square_from_fixed(px[SUM_YY]));
    let sample_var = ((ss - s * s / n) / (n - 1.0)).max(0.0);
    Some(sample_var / n * factor)
}

/// `eps` of the relative MSE for an image of this mean luminance.
pub fn eps_for_mean(mean_luminance: f64) -> f64 {
    (EPS_FRACTION * mean_luminance).powi(2).max(1e-30)
}

/// Relative squared error of one value against a mean.
#[inline]
pub fn rel_mse_of(squared_error: f64, mean: f64, eps: f64) -> f64 {
    squared_error / (mean * mean + eps)
}

/// The estimated relative MSE of each rectangle of `block` (mean over its pixels). A
/// rectangle with a pixel of fewer than two samples is infinitely uncertain.
pub fn estimated_rel_mse(block: &Block, rects: &[Rect], factor: f64, eps: f64) -> Vec<f64> {
    let b = block.rect;
    rects
        .iter()
        .map(|r| {
            let mut total = 0.0;
            for y in r.y0..r.y0 + r.h {
                for x in r.x0..r.x0 + r.w {
                    let px = &block.data[((y - b.y0) * b.w + (x - b.x0)) as usize];
                    match pixel_variance(px, factor) {
                        Some(v) => total += rel_mse_of(v, pixel_luminance(px), eps),
                        None => return f64::INFINITY,
                    }
                }
            }
            total / r.area().max(1) as f64
        })
        .collect()
}

/// Area-weighted mean of per-rectangle values.
pub fn area_mean(rects: &[Rect], values: &[f64]) -> f64 {
    let area: u64 = rects.iter().map(Rect::area).sum();
    rects.iter().zip(values).map(|(r, v)| r.area() as f64 * v).sum::<f64>() / area.max(1) as f64
}

/// The next sample count of each tile, or None when the render is done. `counts` are
/// the tiles' current counts (all zero before the first round), `tile_rel_mse` their
/// estimates and `image_rel_mse` the image's. Pure, so every mode plans alike.
///
/// With a target, counts follow the allocation that reaches the image's target with
/// the fewest samples: a tile whose estimate is `e` at `n` samples has a per-sample
/// variance `s^2 = e n`, and minimising the total count subject to
/// `sum_t area_t s_t^2 / n_t <= target` gives `n_t = s_t sum_u area_u s_u / target`
/// (areas as fractions), so noisier tiles get more. Without a target every tile doubles.
pub fn next_counts(
    counts: &[u64],
    rects: &[Rect],
    tile_rel_mse: &[f64],
    image_rel_mse: f64,
    c: &Controls,
) -> Option<Vec<u64>> {
    if counts.iter().all(|&n| n == 0) {
        // Under a time budget the first round is the least that makes a full image.
        let first = if c.time_budget.is_some() { 1 } else { INITIAL_SPP };
        return Some(vec![first.min(c.max_spp); counts.len()]);
    }
    let next: Vec<u64> = match c.target_error.map(|e| e * e) {
        Some(t) if image_rel_mse <= t => return None,
        Some(t) => {
            let area: u64 = rects.iter().map(Rect::area).sum();
            let sigma: Vec<f64> = counts.iter().zip(tile_rel_mse).map(|(&n, &e)| (e * n as f64).sqrt()).collect();
            let lambda: f64 = rects
                .iter()
                .zip(&sigma)
                .filter(|(_, s)| s.is_finite())
                .map(|(r, s)| r.area() as f64 / area.max(1) as f64 * s)
                .sum::<f64>()
                / t;
            counts
                .iter()
                .zip(&sigma)
                .map(|(&n, &s)| {
                    let cap = (n * MAX_GROWTH).min(c.max_spp).max(n);
                    if !s.is_finite() {
                        return cap;
                    }
                    ((NEED_MARGIN * lambda * s).ceil() as u64).clamp(n, cap)
                })
                .collect()
        }
        None => counts.iter().map(|&n| (2 * n).min(c.max_spp).max(n)).collect(),
    };
    if next == counts {
        None
    } else {
        Some(next)
    }
}

/// Shrink a round's increments in proportion so that it costs at most `affordable`
/// samples. None when not even one sample per pixel of one tile fits.
pub fn fit_to_budget(counts: &[u64], next: &[u64], rects: &[Rect], affordable: f64) -> Option<Vec<u64>> {
    let cost: f64 = counts.iter().zip(next).zip(rects).map(|((&n, &m), r)| ((m - n) * r.area()) as f64).sum();
    if cost <= affordable {
        return Some(next.to_vec());
    }
    let scale = (affordable / cost).max(0.0);
    let fitted: Vec<u64> =
        counts.iter().zip(next).map(|(&n, &m)| n + ((m - n) as f64 * scale).floor() as u64).collect();
    if fitted == counts {
        None
    } else {
        Some(fitted)
    }
}

/// Why an adaptive render stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    TargetReached,
    TimeBudget,
    MaxSpp,
}

impl StopReason {
    pub fn describe(self) -> &'static str {
        match self {
            StopReason::TargetReached => "target error reached",
            StopReason::TimeBudget => "time budget spent",
            StopReason::MaxSpp => "max spp reached",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveReport {
    pub rounds: u32,
    /// The estimated relative standard error of the final image.
    pub estimated_error: f64,
    pub min_spp: u64,
    pub max_spp: u64,
    pub mean_spp: f64,
    pub stopped: StopReason,
}

/// What the time left affords the next round.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Budget {
    /// No deadline, or no throughput measured yet.
    Unlimited,
    /// The deadline has passed.
    Spent,
    /// About this many samples still fit.
    Samples(f64),
}

impl Budget {
    /// From the seconds left and the throughput so far (`samples` in `elapsed` seconds),
    /// with a little slack: throughput wobbles.
    pub fn from_throughput(seconds_left: f64, samples: f64, elapsed: f64) -> Budget {
        if seconds_left <= 0.0 {
            Budget::Spent
        } else if samples > 0.0 && elapsed > 0.0 {
            Budget::Samples(0.95 * seconds_left * samples / elapsed)
        } else {
            Budget::Unlimited
        }
    }
}

/// One round: the sample range each tile gets in it, tile by tile.
#[derive(Debug, Clone, PartialEq)]
pub struct Round {
    /// 1 for the first.
    pub number: u32,
    pub ranges: Vec<(Rect, Range<u64>)>,
}

impl Round {
    /// The round as work: each tile's range cut into pieces of at most `per_unit`
    /// samples per pixel, tile by tile.
    pub fn units(&self, per_unit: u64) -> Vec<(Rect, Range<u64>)> {
        self.units_sharing(per_unit, 1)
    }

    /// [`Self::units`], with neighbouring tiles of a row whose ranges are the same
    /// sharing a unit (at most [`MAX_SHARED_TILES`]) until it holds [`UNIT_MIN_SAMPLES`]:
    /// a round of few samples per pixel (a time budget's first is 1 spp) would otherwise
    /// be a unit per 1024 samples, more overhead than work on the farm. The same
    /// samples either way, so the same bits.
    pub fn shared_units(&self, per_unit: u64) -> Vec<(Rect, Range<u64>)> {
        self.units_sharing(per_unit, MAX_SHARED_TILES)
    }

    /// Units of at most `per_unit` samples per pixel over at most `max_tiles` tiles.
    fn units_sharing(&self, per_unit: u64, max_tiles: usize) -> Vec<(Rect, Range<u64>)> {
        let per_unit = per_unit.max(1);
        let mut out = Vec::new();
        let mut i = 0;
        while i < self.ranges.len() {
            let (mut rect, range) = self.ranges[i].clone();
            let piece = (range.end - range.start).min(per_unit);
            let mut j = i + 1;
            while let Some((next, r)) = self.ranges.get(j) {
                let beside = next.y0 == rect.y0 && next.h == rect.h && next.x0 == rect.x0 + rect.w;
                let full = rect.area() * piece >= UNIT_MIN_SAMPLES || j - i >= max_tiles;
                if !beside || *r != range || full {
                    break;
                }
                rect.w += next.w;
                j += 1;
            }
            let mut s = range.start;
            while s < range.end {
                let e = (s + per_unit).min(range.end);
                out.push((rect, s..e));
                s = e;
            }
            i = j;
        }
        out
    }
}

/// Samples a unit of an adaptive round is filled to from neighbouring tiles (a 32 x 32
/// tile at 64 spp, the farm's default unit).
pub const UNIT_MIN_SAMPLES: u64 = 1 << 16;
/// Most tiles one unit of an adaptive round spans (a row of 512 pixels: its partial
/// stays near 2 MB).
pub const MAX_SHARED_TILES: usize = 16;

/// The rounds of an adaptive render, planned from exact merged sums only, so that
/// `kestrel` and the farm (which persists the rounds and leases their units) plan the
/// same rounds and make the same bits.
#[derive(Debug, Clone)]
pub struct RoundPlanner {
    controls: Controls,
    variance_factor: f64,
    rects: Vec<Rect>,
    /// Samples per pixel of each tile once every planned round is done.
    counts: Vec<u64>,
    rounds: u32,
    estimated_error: f64,
}

impl RoundPlanner {
    /// A planner for a `width x height` image over [`ADAPTIVE_TILE`] tiles.
    pub fn new(width: u32, height: u32, controls: Controls, variance_factor: f64) -> Self {
        let rects = tiles(Rect { x0: 0, y0: 0, w: width, h: height }, ADAPTIVE_TILE);
        let counts = vec![0; rects.len()];
        RoundPlanner { controls, variance_factor, rects, counts, rounds: 0, estimated_error: 0.0 }
    }

    pub fn controls(&self) -> &Controls {
        &self.controls
    }
    pub fn rects(&self) -> &[Rect] {
        &self.rects
    }
    pub fn rounds(&self) -> u32 {
        self.rounds
    }
    /// The image's estimated relative standard error when the last round was planned.
    pub fn estimated_error(&self) -> f64 {
        self.estimated_error
    }

    /// The first round: the same few samples everywhere (it always completes, so the
    /// image has no holes).
    pub fn first_round(&mut self) -> Round {
        let none = vec![f64::INFINITY; self.rects.len()];
        let next = next_counts(&self.counts, &self.rects, &none, f64::INFINITY, &self.controls)
            .expect("a first round always exists");
        self.advance_to(next)
    }

    /// The next round from the merged sums of every round so far, within `budget`; or
    /// why the render is done.
    pub fn next_round(&mut self, sums: &Block, budget: Budget) -> Result<Round, StopReason> {
        let size = (sums.rect.w, sums.rect.h);
        let whole = |_| Ok::<_, std::convert::Infallible>(Cow::Borrowed(sums));
        let Ok(s) = summarize_in_bands(size, 1, whole, &self.rects, self.variance_factor);
        self.next_round_from(&s.tile_mse, budget)
    }

    /// [`Self::next_round`] from each tile's estimated relative MSE (for sums too large
    /// to hold at once, estimated piece by piece).
    pub fn next_round_from(&mut self, tile_mse: &[f64], budget: Budget) -> Result<Round, StopReason> {
        assert!(self.rounds > 0, "the first round comes from first_round");
        let image_mse = area_mean(&self.rects, tile_mse);
        self.estimated_error = image_mse.sqrt();
        let Some(next) = next_counts(&self.counts, &self.rects, tile_mse, image_mse, &self.controls) else {
            let reached = self.controls.target_error.is_some_and(|e| image_mse <= e * e);
            return Err(if reached { StopReason::TargetReached } else { StopReason::MaxSpp });
        };
        let next = match budget {
            Budget::Unlimited => next,
            Budget::Spent => return Err(StopReason::TimeBudget),
            Budget::Samples(affordable) => {
                fit_to_budget(&self.counts, &next, &self.rects, affordable).ok_or(StopReason::TimeBudget)?
            }
        };
        Ok(self.advance_to(next))
    }

    /// The image's estimated relative standard error from each tile's estimated
    /// relative MSE (recorded as the planner's estimate).
    pub fn estimate_from(&mut self, tile_mse: &[f64]) -> f64 {
        self.estimated_error = area_mean(&self.rects, tile_mse).sqrt();
        self.estimated_error
    }

    /// Take back a round planned before (restoring a job) from its units: each a range
    /// over one tile or a row of neighbouring tiles ([`Round::shared_units`]).
    pub fn replay_round(&mut self, ranges: &[(Rect, Range<u64>)]) -> Result<(), String> {
        let cols = self.rects.iter().take_while(|t| t.y0 == 0).count().max(1);
        let unknown = |r: &Rect| format!("no adaptive tile or row of tiles {r:?}");
        for (r, range) in ranges {
            if r.x0 % ADAPTIVE_TILE != 0 || r.y0 % ADAPTIVE_TILE != 0 {
                return Err(unknown(r));
            }
            let mut t = (r.y0 / ADAPTIVE_TILE) as usize * cols + (r.x0 / ADAPTIVE_TILE) as usize;
            let mut x = r.x0;
            while x < r.x0 + r.w {
                match self.rects.get(t) {
                    Some(tile) if tile.x0 == x && tile.y0 == r.y0 && tile.h == r.h && x + tile.w <= r.x0 + r.w => {
                        self.counts[t] = self.counts[t].max(range.end);
                        x += tile.w;
                        t += 1;
                    }
                    _ => return Err(unknown(r)),
                }
            }
            if r.w == 0 {
                return Err(unknown(r));
            }
        }
        self.rounds += 1;
        Ok(())
    }

    fn advance_to(&mut self, next: Vec<u64>) -> Round {
        let ranges = self
            .rects
            .iter()
            .zip(&self.counts)
            .zip(&next)
            .filter(|((_, n), m)| n < m)
            .map(|((r, &n), &m)| (*r, n..m))
            .collect();
        self.counts = next;
        self.rounds += 1;
        Round { number: self.rounds, ranges }
    }
}

/// Units of at most this many samples per pixel, so a deadline is noticed soon.
const UNIT_SPP: u64 = 16;

/// What planning needs from the sums of every round so far.
#[derive(Debug, Clone, PartialEq)]
pub struct SumsSummary {
    /// Each tile's estimated relative MSE ([`estimated_rel_mse`] with the image's eps).
    pub tile_mse: Vec<f64>,
    /// Fewest and most samples started in a pixel, and their total.
    pub min_spp: u64,
    pub max_spp: u64,
    pub total_spp: u64,
}

/// [`SumsSummary`] of a `width x height` image from its sums read band by band:
/// `band(i)` for i in `0..bands` gives full-width blocks from the top, every rectangle
/// of `rects` inside one of them. The same additions in the same order as from the whole
/// image at once (the mean luminance is one running sum in row order), so the same bits
/// however the image is cut.
pub fn summarize_in_bands<'a, E>(
    (width, height): (u32, u32),
    bands: usize,
    mut band: impl FnMut(usize) -> Result<Cow<'a, Block>, E>,
    rects: &[Rect],
    variance_factor: f64,
) -> Result<SumsSummary, E> {
    let mut sum = 0.0;
    for b in 0..bands {
        sum = band(b)?.data.iter().map(pixel_luminance).fold(sum, |a, b| a + b);
    }
    let eps = eps_for_mean(sum / (width as f64 * height as f64).max(1.0));
    let mut s = SumsSummary { tile_mse: vec![f64::INFINITY; rects.len()], min_spp: u64::MAX, max_spp: 0, total_spp: 0 };
    for b in 0..bands {
        let block = band(b)?;
        let r = block.rect;
        for (t, rect) in rects.iter().enumerate().filter(|(_, t)| t.y0 >= r.y0 && t.y0 + t.h <= r.y0 + r.h) {
            s.tile_mse[t] = estimated_rel_mse(&block, std::slice::from_ref(rect), variance_factor, eps)[0];
        }
        for px in &block.data {
            let n = px[N] as u64;
            (s.min_spp, s.max_spp, s.total_spp) = (s.min_spp.min(n), s.max_spp.max(n), s.total_spp + n);
        }
    }
    s.min_spp = s.min_spp.min(s.max_spp);
    Ok(s)
}

/// Where an adaptive render keeps the sums of its rounds: in memory, or, for images
/// whose sums do not fit, in a [`SumsFile`] read and written a band of rows at a time
/// (the same bits either way: the sums are exact and planning sums in the same order).
pub enum AdaptiveSums {
    Memory(Block),
    File { file: SumsFile, band_rows: u32 },
}

impl AdaptiveSums {
    /// Sums of the scene's whole image, in memory.
    pub fn in_memory(scene: &Scene) -> AdaptiveSums {
        let crop = scene.film.crop;
        AdaptiveSums::Memory(Block::with_alpha(Rect { x0: 0, y0: 0, w: crop.w, h: crop.h }, scene.film.alpha))
    }

    /// Sums of the scene's whole image in a file at `path` (its name removed once open),
    /// handled in bands of about `band_pixels` pixels (whole rows of 64).
    pub fn in_file(scene: &Scene, path: &Path, band_pixels: u64) -> Result<AdaptiveSums, Error> {
        let crop = scene.film.crop;
        let rows = (band_pixels / crop.w.max(1) as u64).min(crop.h as u64) as u32;
        // Whole tile rows (64 is a multiple of ADAPTIVE_TILE), as EXR tiles straddle at
        // most two bands.
        let band_rows = (rows / 64 * 64).max(64);
        Ok(AdaptiveSums::File { file: SumsFile::create(path, crop.w, crop.h, scene.film.alpha)?, band_rows })
    }

    /// Bytes the sums of the scene's image take.
    pub fn bytes(scene: &Scene) -> u64 {
        scene.film.crop.area() * SumsFile::pixel_bytes(scene.film.alpha)
    }

    /// Rows handed out at a time by [`Self::rows`] (the image's height in memory).
    pub fn band_rows(&self) -> u32 {
        match self {
            AdaptiveSums::Memory(b) => b.rect.h.max(1),
            AdaptiveSums::File { band_rows, .. } => *band_rows,
        }
    }

    /// The sums of rows [y0, y1).
    pub fn rows(&mut self, y0: u32, y1: u32) -> Result<Block, Error> {
        match self {
            AdaptiveSums::Memory(b) => Ok(b.rows(y0, y1)),
            AdaptiveSums::File { file, .. } => file.read_rows(y0, y1),
        }
    }

    /// Merge the block `render` makes of each unit (None: skipped) into the sums. In a
    /// file, band by band: a band's rows and the filter's reach beyond them are read,
    /// its units rendered in parallel and merged, and the rows written back (once
    /// `skip()` says so, the bands left are not read at all).
    fn add_units(
        &mut self,
        units: Vec<(Rect, Range<u64>)>,
        margin: u32,
        skip: &(dyn Fn() -> bool + Sync),
        render: &(dyn Fn(Rect, Range<u64>) -> Option<Block> + Sync),
    ) -> Result<(), Error> {
        let merge_all = |units: Vec<(Rect, Range<u64>)>, into: &mut Block| {
            let into = Mutex::new(into);
            units.into_par_iter().for_each(|(tile, range)| {
                if let Some(b) = render(tile, range) {
                    into.lock().unwrap().merge(&b);
                }
            });
        };
        match self {
            AdaptiveSums::Memory(block) => merge_all(units, block),
            AdaptiveSums::File { file, band_rows } => {
                let height = file.size().1;
                let mut units = units.into_iter().peekable();
                while let Some(&(first, _)) = units.peek() {
                    let band = first.y0 / *band_rows;
                    let mut these = Vec::new();
                    while let Some(u) = units.next_if(|(t, _)| t.y0 / *band_rows == band) {
                        these.push(u);
                    }
                    if skip() {
                        continue;
                    }
                    let y0 = (band * *band_rows).saturating_sub(margin);
                    let y1 = ((band + 1) * *band_rows).saturating_add(margin).min(height);
                    let mut rows = file.read_rows(y0, y1)?;
                    merge_all(these, &mut rows);
                    file.write_rows(&rows)?;
                }
            }
        }
        Ok(())
    }

    fn summary(&mut self, rects: &[Rect], variance_factor: f64) -> Result<SumsSummary, Error> {
        match self {
            AdaptiveSums::Memory(b) => {
                let size = (b.rect.w, b.rect.h);
                summarize_in_bands(size, 1, |_| Ok(Cow::Borrowed(&*b)), rects, variance_factor)
            }
            AdaptiveSums::File { file, band_rows } => {
                let (size, rows) = (file.size(), *band_rows);
                let bands = size.1.div_ceil(rows) as usize;
                let band = |b: usize| {
                    let y0 = b as u32 * rows;
                    file.read_rows(y0, (y0 + rows).min(size.1)).map(Cow::Owned)
                };
                summarize_in_bands(size, bands, band, rects, variance_factor)
            }
        }
    }
}

/// Render the whole image adaptively on rayon's pool, its sums in memory.
pub fn render_adaptive(
    scene: &Scene,
    integ: &dyn Integrator,
    seed: u64,
    controls: &Controls,
    progress: &(dyn Fn(u64) + Sync),
) -> (Block, RenderStats, AdaptiveReport) {
    let mut sums = AdaptiveSums::in_memory(scene);
    let (stats, report) =
        render_adaptive_into(scene, integ, seed, controls, &mut sums, progress).expect("sums in memory cannot fail");
    match sums {
        AdaptiveSums::Memory(block) => (block, stats, report),
        AdaptiveSums::File { .. } => unreachable!("the sums were made in memory"),
    }
}

/// Render the whole image adaptively on rayon's pool into `sums` (fresh, all zero).
/// Fails only when a file holding the sums cannot be read or written.
pub fn render_adaptive_into(
    scene: &Scene,
    integ: &dyn Integrator,
    seed: u64,
    controls: &Controls,
    sums: &mut AdaptiveSums,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<(RenderStats, AdaptiveReport), Error> {
    let crop = scene.film.crop;
    let factor = scene.film.filter.variance_factor();
    let mut planner = RoundPlanner::new(crop.w, crop.h, controls.clone(), factor);
    let start = Instant::now();
    let deadline = controls.time_budget.map(|s| start + Duration::from_secs_f64(s));
    let total = Mutex::new(RenderStats::default());
    let done = AtomicU64::new(0);
    let mut round = Some(planner.first_round());
    let mut learned: Option<Box<dyn Integrator>> = None;
    let mut summary: Option<SumsSummary> = None;
    let stopped = loop {
        let r = match round.take() {
            Some(r) => r,
            None => {
                let budget = match deadline {
                    None => Budget::Unlimited,
                    Some(d) => Budget::from_throughput(
                        d.saturating_duration_since(Instant::now()).as_secs_f64(),
                        done.load(Ordering::Relaxed) as f64,
                        start.elapsed().as_secs_f64(),
                    ),
                };
                let s = summary.as_ref().expect("a summary after every round");
                match planner.next_round_from(&s.tile_mse, budget) {
                    Ok(r) => {
                        // A learning integrator's next round is guided by what the rounds
                        // before it recorded.
                        if integ.learns() {
                            learned = learned.as_deref().unwrap_or(integ).next_round();
                        }
                        r
                    }
                    Err(why) => break why,
                }
            }
        };
        let skipped = AtomicBool::new(false);
        let first_round = r.number == 1;
        let integ = learned.as_deref().unwrap_or(integ);
        // The first round always completes, so every pixel has a sample.
        let skip = || {
            let late = !first_round && deadline.is_some_and(|d| Instant::now() >= d);
            if late {
                skipped.store(true, Ordering::Relaxed);
            }
            late
        };
        let render = |tile: Rect, range: Range<u64>| {
            if skip() {
                return None;
            }
            let (b, st) = render_tile(scene, integ, tile, range, seed);
            total.lock().unwrap().add(&st);
            let d = done.fetch_add(st.samples, Ordering::Relaxed) + st.samples;
            progress(d);
            Some(b)
        };
        sums.add_units(r.shared_units(UNIT_SPP), scene.film.filter.margin(), &skip, &render)?;
        summary = Some(sums.summary(planner.rects(), factor)?);
        if skipped.into_inner() {
            planner.estimate_from(&summary.as_ref().unwrap().tile_mse);
            break StopReason::TimeBudget;
        }
    };
    let s = summary.expect("a summary after every round");
    let report = AdaptiveReport {
        rounds: planner.rounds(),
        estimated_error: planner.estimated_error(),
        min_spp: s.min_spp,
        max_spp: s.max_spp,
        mean_spp: s.total_spp as f64 / crop.area().max(1) as f64,
        stopped,
    };
    Ok((total.into_inner().unwrap(), report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::Filter;
    use crate::math::Vec2;

    fn controls(target: Option<f64>, max: u64) -> Controls {
        Controls { target_error: target, time_budget: None, max_spp: max }
    }

    #[test]
    fn first_round_then_growth_by_need() {
        let r = [Rect { x0: 0, y0: 0, w: 10, h: 10 }, Rect { x0: 10, y0: 0, w: 10, h: 10 }];
        let c = controls(Some(0.1), 1024);
        assert_eq!(next_counts(&[0, 0], &r, &[0.0, 0.0], f64::INFINITY, &c), Some(vec![8, 8]));
        // s = sqrt(0.08), sqrt(0.32); lambda = (s0 + s1) / 2 / 0.01; n = 1.1 lambda s.
        let next = next_counts(&[8, 8], &r, &[0.01, 0.04], 0.025, &c).unwrap();
        assert_eq!(next, vec![14, 27]);
        // ... which meets the target if the estimates hold.
        let predicted = 0.5 * (0.08 / next[0] as f64 + 0.32 / next[1] as f64);
        assert!(predicted <= 0.01, "{predicted}");
        // Never more than 8x a round; an unknown error grows by 8x; counts never shrink.
        assert_eq!(next_counts(&[8, 8], &r, &[1e-6, f64::INFINITY], 1.0, &c), Some(vec![8, 64]));
        assert_eq!(next_counts(&[8, 8], &r, &[10.0, 10.0], 10.0, &c), Some(vec![64, 64]));
        // The image at the target: done, even if one tile is above it.
        assert_eq!(next_counts(&[8, 8], &r, &[0.001, 0.015], 0.008, &c), None);
        // Capped by max spp, then done.
        let c = controls(Some(0.1), 16);
        assert_eq!(next_counts(&[8, 8], &r, &[1.0, 1.0], 1.0, &c), Some(vec![16, 16]));
        assert_eq!(next_counts(&[16, 16], &r, &[1.0, 1.0], 1.0, &c), None);
        // Without a target (time budget only) every tile doubles.
        assert_eq!(next_counts(&[8, 4], &r, &[0.0, 0.0], 0.0, &controls(None, 1024)), Some(vec![16, 8]));
    }

    /// Shared units cover each (pixel, sample) of a round exactly once, span only
    /// neighbouring tiles of a row with the same range, and a planner restored from them
    /// has the counts of the one that planned the round.
    #[test]
    fn shared_units_cover_the_round_once_and_replay_it() {
        for (w, h) in [(200u32, 70u32), (1000, 40), (31, 5)] {
            let c = Controls { target_error: None, time_budget: Some(1.0), max_spp: 64 };
            let mut planner = RoundPlanner::new(w, h, c, 1.0);
            let first = planner.first_round();
            // A second round whose ranges differ from tile to tile.
            let mut uneven = first.clone();
            for (i, (_, r)) in uneven.ranges.iter_mut().enumerate() {
                *r = 1..2 + (i as u64 / 3) % 2;
            }
            for (round, per_unit, even) in
                [(&first, 1u64, true), (&first, 16, true), (&uneven, 1, false), (&uneven, 16, false)]
            {
                let units = round.shared_units(per_unit);
                let mut covered = vec![0u64; (w * h) as usize];
                for (r, range) in &units {
                    assert!(r.w <= MAX_SHARED_TILES as u32 * ADAPTIVE_TILE && range.end - range.start <= per_unit);
                    for y in r.y0..r.y0 + r.h {
                        for x in r.x0..r.x0 + r.w {
                            let t = round
                                .ranges
                                .iter()
                                .find(|(t, _)| t.x0 <= x && x < t.x0 + t.w && t.y0 <= y && y < t.y0 + t.h);
                            let tr = &t.unwrap().1;
                            assert!(tr.start <= range.start && range.end <= tr.end, "a unit beyond its tile's range");
                            covered[(y * w + x) as usize] += range.end - range.start;
                        }
                    }
                }
                for (t, range) in &round.ranges {
                    for y in t.y0..t.y0 + t.h {
                        for x in t.x0..t.x0 + t.w {
                            assert_eq!(covered[(y * w + x) as usize], range.end - range.start);
                        }
                    }
                }
                if even && w == 1000 {
                    assert!(
                        units.len() < round.ranges.len() / 8,
                        "{} units for {} tiles",
                        units.len(),
                        round.ranges.len()
                    );
                }
            }
            let mut restored = RoundPlanner::new(w, h, planner.controls().clone(), 1.0);
            restored.replay_round(&first.shared_units(1)).unwrap();
            assert_eq!((restored.counts.clone(), restored.rounds), (planner.counts.clone(), planner.rounds));
            let bad = Rect { x0: 16, y0: 0, w: 32, h: 32.min(h) };
            assert!(restored.replay_round(&[(bad, 0..1)]).is_err());
        }
    }

    #[test]
    fn budget_scales_increments() {
        let r = [Rect { x0: 0, y0: 0, w: 10, h: 10 }, Rect { x0: 10, y0: 0, w: 10, h: 10 }];
        assert_eq!(fit_to_budget(&[8, 8], &[16, 64], &r, 1e9), Some(vec![16, 64]));
        // Cost 6400 samples, 3200 affordable: half of each increment.
        assert_eq!(fit_to_budget(&[8, 8], &[16, 64], &r, 3200.0), Some(vec![12, 36]));
        assert_eq!(fit_to_budget(&[8, 8], &[16, 64], &r, 10.0), None);
    }

    #[test]
    fn bad_controls_are_refused() {
        for c in [
            Controls { target_error: Some(f64::NAN), time_budget: None, max_spp: 1 },
            Controls { target_error: Some(-1.0), time_budget: None, max_spp: 1 },
            Controls { target_error: None, time_budget: Some(f64::INFINITY), max_spp: 1 },
            Controls { target_error: None, time_budget: Some(0.0), max_spp: 1 },
            Controls { target_error: Some(0.1), time_budget: None, max_spp: 0 },
        ] {
            assert!(c.validate().is_err(), "{c:?}");
        }
    }

    /// The variance estimate, filter factor included, matches the spread of pixel values
    /// over many independent renders of flat noise. Bound: 5% relative. With 400 renders
    /// x 36 pixels the empirical variance has ~1.2% relative standard error, and the
    /// estimate averages over all of them, so 5% is 4 standard errors.
    #[test]
    fn variance_estimate_matches_the_spread_of_pixels() {
        for filter in [Filter::box_filter(), Filter::tent(1.0), Filter::gaussian(0.5)] {
            let factor = filter.variance_factor();
            let rect = Rect { x0: 0, y0: 0, w: 10, h: 10 };
            let inner: Vec<usize> =
                (0..100).filter(|i| (2..8).contains(&(i % 10)) && (2..8).contains(&(i / 10))).collect();
            let mut state = 0x9E37_79B9_7F4A_7C15u64;
            let mut rnd = move || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 11) as f32 / (1u64 << 53) as f32
            };
            let (mut sum, mut sum_sq, mut est, mut count) = (0.0, 0.0, 0.0, 0.0);
            for _ in 0..400 {
                let mut b = Block::new(rect);
                for y in 0..10 {
                    for x in 0..10 {
                        for _ in 0..16 {
                            let pos = Vec2::new(x as f32 + rnd(), y as f32 + rnd());
                            // Exponential radiance: mean 1, variance 1.
                            let v = Spectrum::splat(-(1.0 - rnd()).max(1e-12).ln());
                            b.splat(&filter, pos, v);
                            b.add_moment(x, y, v);
                        }
                    }
                }
                for &i in &inner {
                    let l = pixel_luminance(&b.data[i]);
                    sum += l;
                    sum_sq += l * l;
                    est += pixel_variance(&b.data[i], factor).unwrap();
                    count += 1.0;
                }
            }
            let empirical = (sum_sq - sum * sum / count) / (count - 1.0);
            let estimated = est / count;
            assert!(
                (estimated / empirical - 1.0).abs() < 0.05,
                "{:?}: estimated {estimated}, empirical {empirical} (factor {factor})",
                filter.kind
            );
        }
    }
}
