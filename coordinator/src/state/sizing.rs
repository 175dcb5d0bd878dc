//! Units sized for the farm (`--target-unit-seconds`, or a job's own target).
//!
//! A fixed-spp job with a target starts with a *pilot*: [`PILOT_TILES`] tiles spread
//! over the image at [`PILOT_SPP`] samples. Once the pilot is in, the rest of the image
//! (every tile's remaining samples) is planned with sample ranges sized from the speed
//! the pilot measured, so that each unit takes about the target on the farm's workers,
//! whatever the scene. An adaptive job's rounds after the first are sized from the
//! speed of every unit it has rendered so far. The rest is made durable like an
//! adaptive round, so a restart replays it exactly.
//!
//! Any sizing covers every (pixel, sample index) exactly once and partials are exact
//! sums, so the image is the same bit for bit whatever the sizes come out as.

use super::{Advance, FarmState};
use crate::plan::UnitSpec;
use kestrel_core::film::Rect;
use kestrel_core::render::tiles;
use std::ops::Range;

/// Tiles the pilot renders: enough to average over the image's cheap and costly parts.
pub const PILOT_TILES: usize = 16;
/// Samples per pixel of a pilot unit: short, so the farm waits little for its figures.
pub const PILOT_SPP: u64 = 4;

/// A job whose units are sized to a target time.
#[derive(Debug, Clone, PartialEq)]
pub struct Sizing {
    pub target_seconds: f64,
    /// The rest of a fixed-spp job is planned (or needs none: adaptive jobs).
    pub rest_planned: bool,
}

/// Which tiles (by index into `tiles`) the pilot renders: spread evenly, in order.
fn pilot_tiles(n: usize) -> Vec<usize> {
    let k = n.min(PILOT_TILES);
    (0..k).map(|i| i * n / k).collect()
}

/// The pilot units of a `width x height` job at `spp`.
pub fn pilot(width: u32, height: u32, spp: u64, tile: u32) -> Vec<UnitSpec> {
    let all = tiles(Rect { x0: 0, y0: 0, w: width, h: height }, tile.max(1));
    let samples = 0..spp.min(PILOT_SPP);
    pilot_tiles(all.len())
        .into_iter()
        .enumerate()
        .map(|(i, t)| UnitSpec { index: i as u32, tile: all[t], samples: samples.clone() })
        .collect()
}

/// Everything the pilot did not cover, `per_unit` samples per pixel at a time, sample
/// ranges outermost (an early look shows the whole image), numbered from `first`.
pub fn rest(width: u32, height: u32, spp: u64, tile: u32, per_unit: u64, first: usize) -> Vec<UnitSpec> {
    let all = tiles(Rect { x0: 0, y0: 0, w: width, h: height }, tile.max(1));
    let mut start = vec![0u64; all.len()];
    for t in pilot_tiles(all.len()) {
        start[t] = spp.min(PILOT_SPP);
    }
    let per = per_unit.max(1);
    let mut out = Vec::new();
    for pass in 0.. {
        let before = out.len();
        for (t, rect) in all.iter().enumerate() {
            let s = start[t].saturating_add(pass * per);
            if s < spp {
                out.push(UnitSpec { index: (first + out.len()) as u32, tile: *rect, samples: s..(s + per).min(spp) });
            }
        }
        if out.len() == before {
            break;
        }
    }
    out
}

/// Samples per pixel per unit so a unit of `tile_pixels` takes about `target` seconds
/// at `rate` samples per second, within [`least_spp_per_unit`].
pub fn sized_spp_per_unit(target: f64, tile_pixels: u64, rate: f64, lengths: &[u64], max_units: u64) -> u64 {
    let wanted = (target * rate / tile_pixels.max(1) as f64).round();
    let wanted = if wanted.is_finite() && wanted >= 1.0 { wanted.min(u64::MAX as f64) as u64 } else { 1 };
    within_limits(wanted, lengths, max_units)
}

/// `per_unit` raised so the ranges in `lengths` (each tile's samples to plan) make at
/// most `max_units` units, and cut to the longest range (one unit per tile at most).
pub fn within_limits(per_unit: u64, lengths: &[u64], max_units: u64) -> u64 {
    let longest = lengths.iter().copied().max().unwrap_or(1).max(1);
    // sum(ceil(l / per)) <= sum(l) / per + tiles: enough room when per >= sum / (max - tiles).
    let total: u64 = lengths.iter().sum();
    let room = max_units.saturating_sub(lengths.len() as u64);
    let least = if room == 0 { longest } else { total.div_ceil(room) };
    per_unit.max(least).clamp(1, longest)
}

/// The samples a job's units rendered and the seconds they took, for its speed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Measured {
    pub samples: u64,
    pub seconds: f64,
}

impl Measured {
    /// Samples per second of one worker, once something was timed.
    pub fn rate(&self) -> Option<f64> {
        (self.samples > 0 && self.seconds > 0.0).then(|| self.samples as f64 / self.seconds)
    }
}

impl FarmState {
    /// A sized fixed-spp job whose pilot is in: plan the rest from its measured speed
    /// (or `spp_per_unit` if none was measured, as after a restart), to be made durable.
    pub(super) fn plan_rest(&mut self, seq: u64) -> Advance {
        let max_units = self.config.max_units.min(self.config.max_job_bytes / super::admission::UNIT_BYTES);
        let job = self.jobs.get_mut(&seq).expect("a known job");
        let sizing = job.sizing.as_mut().expect("a sized job");
        sizing.rest_planned = true;
        let (spec, target) = (&job.spec, sizing.target_seconds);
        let tile = spec.schedule.tile_size;
        let (spp, pilot_spp) = (spec.spp as u64, (spec.spp as u64).min(PILOT_SPP));
        let n_tiles = tiles(Rect { x0: 0, y0: 0, w: spec.width, h: spec.height }, tile.max(1)).len();
        let pilot = pilot_tiles(n_tiles);
        let lengths: Vec<u64> =
            (0..n_tiles).map(|t| if pilot.binary_search(&t).is_ok() { spp - pilot_spp } else { spp }).collect();
        let room = max_units.saturating_sub(job.units.len() as u64);
        let per = match job.measured.rate() {
            Some(rate) => sized_spp_per_unit(target, tile as u64 * tile as u64, rate, &lengths, room),
            None => within_limits(spec.schedule.spp_per_unit as u64, &lengths, room),
        };
        let units = rest(spec.width, spec.height, spp, tile, per, job.units.len());
        tracing::info!(job = %job.id, spp_per_unit = per, units = units.len(), rate = job.measured.rate(), "rest of the job sized");
        if units.is_empty() {
            job.state = super::JobState::Finishing;
            return Advance::Complete(job.id.clone());
        }
        job.extend(&units);
        Advance::Round { job: job.id.clone(), round: 1, units }
    }
}

/// The samples per pixel per unit of a round's `ranges` (over tiles `tile_edge` on a
/// side): sized if the job has a target and a measured speed, else `fallback`.
pub(super) fn round_spp_per_unit(
    sizing: Option<&Sizing>,
    measured: Measured,
    ranges: &[(Rect, Range<u64>)],
    tile_edge: u32,
    fallback: u32,
    max_units: u64,
) -> u32 {
    let (Some(s), Some(rate)) = (sizing, measured.rate()) else { return fallback };
    let lengths: Vec<u64> = ranges.iter().map(|(_, r)| r.end - r.start).collect();
    let edge = tile_edge as u64;
    sized_spp_per_unit(s.target_seconds, edge * edge, rate, &lengths, max_units).min(u32::MAX as u64) as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The pilot and the rest together cover every (pixel, sample) exactly once,
        /// whatever the sizing.
        #[test]
        fn pilot_and_rest_cover_every_sample_once(w in 1u32..90, h in 1u32..60, spp in 1u64..20, tile in 1u32..40, per in 1u64..25) {
            let mut units = pilot(w, h, spp, tile);
            let n = units.len();
            units.extend(rest(w, h, spp, tile, per, n));
            let mut count = vec![0u32; (w * h) as usize * spp as usize];
            for (i, u) in units.iter().enumerate() {
                prop_assert_eq!(u.index as usize, i);
                prop_assert!(u.samples.end - u.samples.start <= per.max(PILOT_SPP));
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

    #[test]
    fn units_are_sized_to_the_target_within_the_unit_limit() {
        // 1e6 samples/s over 64x64 tiles: 2 s is ~488 spp.
        assert_eq!(sized_spp_per_unit(2.0, 4096, 1e6, &[1000; 10], 1 << 20), 488);
        // Never more than a tile's samples, never fewer than one.
        assert_eq!(sized_spp_per_unit(1e4, 4096, 1e6, &[100; 10], 1 << 20), 100);
        assert_eq!(sized_spp_per_unit(1e-6, 4096, 1.0, &[100; 10], 1 << 20), 1);
        // A limit of 30 units over 10 tiles of 100 samples: at least 50 per unit.
        let per = sized_spp_per_unit(1e-6, 4096, 1.0, &[100; 10], 30);
        assert!(per >= 50 && (0..10).map(|_| 100u64.div_ceil(per)).sum::<u64>() <= 30);
        // No room at all: one unit per tile.
        assert_eq!(sized_spp_per_unit(1.0, 4096, 1e6, &[7, 100], 2), 100);
    }

    #[test]
    fn pilot_tiles_are_spread_and_distinct() {
        assert_eq!(pilot_tiles(3), vec![0, 1, 2]);
        let p = pilot_tiles(160);
        assert_eq!(p.len(), PILOT_TILES);
        assert!(p.windows(2).all(|w| w[1] - w[0] == 10));
    }
}
