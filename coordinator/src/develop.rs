//! Writing a finished job's image from its stored partials, one band of tiles at a time,
//! so that the coordinator never holds the whole image: a band is the rows of one row
//! of tiles, made by merging (exactly) every partial whose block reaches into it.

use crate::db::Db;
use kestrel_core::film::{Block, Rect};
use kestrel_core::imageio::RgbImage;
use kestrel_core::math::Spectrum;
use std::path::Path;
use std::sync::Mutex;

/// A committed unit: its index and the block its partial covers.
pub type StoredBlock = (u32, Rect);

struct Band {
    index: usize,
    y0: u32,
    image: RgbImage,
}

/// The bands of an image whose units have these tiles: one per distinct tile row.
fn band_starts(blocks: &[(u32, Rect, Rect)]) -> Vec<u32> {
    let mut ys: Vec<u32> = blocks.iter().map(|(_, tile, _)| tile.y0).collect();
    ys.push(0);
    ys.sort_unstable();
    ys.dedup();
    ys
}

/// A job's image cut into bands of tile rows, each merged (exactly) from the stored
/// partials that reach into it: the whole image's sums, one band in memory at a time.
pub struct Bands {
    width: u32,
    height: u32,
    starts: Vec<u32>,
    /// For each band, the units whose blocks overlap its rows.
    members: Vec<Vec<(u32, Rect)>>,
}

impl Bands {
    /// The bands of a `width x height` job whose committed units are `units` (index,
    /// tile, block).
    pub fn new(width: u32, height: u32, units: &[(u32, Rect, Rect)]) -> Bands {
        let starts = band_starts(units);
        let mut bands = Bands { width, height, members: vec![Vec::new(); starts.len()], starts };
        for &(u, _, block) in units {
            let (first, last) = (bands.band_of(block.y0), bands.band_of(block.y0 + block.h - 1));
            for m in &mut bands.members[first..=last] {
                m.push((u, block));
            }
        }
        bands
    }

    pub fn len(&self) -> usize {
        self.starts.len()
    }

    pub fn is_empty(&self) -> bool {
        self.starts.is_empty()
    }

    fn band_of(&self, y: u32) -> usize {
        self.starts.partition_point(|&s| s <= y) - 1
    }

    /// The sums of band `index`, read from the job's stored partials.
    pub fn block(&self, db: &Db, job: &str, index: usize) -> Result<Block, String> {
        let y0 = self.starts[index];
        let y1 = self.starts.get(index + 1).copied().unwrap_or(self.height);
        let mut block = Block::new(Rect { x0: 0, y0, w: self.width, h: y1 - y0 });
        for &(u, rect) in &self.members[index] {
            let partial = db.read_partial(job, u)?;
            if partial.rect != rect {
                return Err(format!("partial of unit {u} covers {:?}, expected {rect:?}", partial.rect));
            }
            block.merge(&partial);
        }
        Ok(block)
    }
}

/// Develop and write the image of a `width x height` job whose committed units are
/// `units` (index, tile, block), with an alpha channel if `alpha`. Memory: one band of
/// blocks, plus the EXR writer's.
pub fn write_from_partials(
    db: &Db,
    job: &str,
    (width, height): (u32, u32),
    units: &[(u32, Rect, Rect)],
    channels: kestrel_core::imageio::Channels,
    alpha: bool,
    path: &Path,
) -> Result<(), String> {
    let bands = Bands::new(width, height, units);
    let band_of = |y: u32| bands.band_of(y);
    let error: Mutex<Option<String>> = Mutex::new(None);
    let current: Mutex<Option<Band>> = Mutex::new(None);
    let build = |index: usize| -> Result<Band, String> {
        let block = bands.block(db, job, index)?;
        Ok(Band { index, y0: block.rect.y0, image: block.develop() })
    };
    // A pixel and its coverage, building the band it lies in when the writer reaches it.
    let pixel = |x: usize, y: usize| -> (Spectrum, f32) {
        let mut cur = current.lock().unwrap();
        let index = band_of(y as u32);
        if cur.as_ref().is_none_or(|b| b.index != index) {
            match build(index) {
                Ok(b) => *cur = Some(b),
                Err(e) => {
                    error.lock().unwrap().get_or_insert(e);
                    *cur = None;
                    return (Spectrum::ZERO, 0.0);
                }
            }
        }
        let b = cur.as_ref().unwrap();
        let i = (y - b.y0 as usize) * b.image.width + x;
        (b.image.data[i], b.image.alpha.as_ref().map_or(1.0, |a| a[i]))
    };
    let (w, h) = (width as usize, height as usize);
    let written = kestrel_core::imageio::write_exr_as(path, w, h, channels, alpha, pixel);
    if let Some(e) = error.into_inner().unwrap() {
        let _ = std::fs::remove_file(path);
        return Err(e);
    }
    written.map_err(|e| e.to_string())
}

/// An adaptive job's estimates from its stored partials, band by band (for jobs too
/// large to keep their sums in memory): the relative MSE of each of `rects` and of the
/// image, the same bits as `RoundPlanner` computes from the whole image's sums (the
/// same additions in the same order).
pub fn estimate_from_partials(
    db: &Db,
    job: &str,
    bands: &Bands,
    rects: &[Rect],
    variance_factor: f64,
) -> Result<Vec<f64>, String> {
    let size = (bands.width, bands.height);
    let band = |b: usize| bands.block(db, job, b).map(std::borrow::Cow::Owned);
    Ok(kestrel_core::adaptive::summarize_in_bands(size, bands.len(), band, rects, variance_factor)?.tile_mse)
}

#[cfg(test)]
mod tests {
    use super::*;
    use kestrel_core::film::Filter;
    use kestrel_core::imageio::Channels;
    use kestrel_core::math::Vec2;

    /// Tiles rendered apart, stored, and developed band by band give the same pixels as
    /// one block developed whole.
    #[test]
    fn banded_image_equals_the_whole() {
        let dir = tempfile::tempdir().unwrap();
        let db = Db::open(dir.path()).unwrap();
        let (w, h) = (37, 29);
        let f = Filter::gaussian(0.5);
        let image = Rect { x0: 0, y0: 0, w, h };
        let mut whole = Block::new(image);
        let mut units = Vec::new();
        for (i, tile) in kestrel_core::render::tiles(image, 8).into_iter().enumerate() {
            let mut b = Block::new(tile.expand_clip(f.margin(), w, h));
            for k in 0..40 {
                let p = Vec2::new(
                    tile.x0 as f32 + (k as f32 * 0.618).fract() * tile.w as f32,
                    tile.y0 as f32 + (k as f32 * 0.377).fract() * tile.h as f32,
                );
                let v = Spectrum::new(p.x, p.y, k as f32);
                b.splat(&f, p, v);
                whole.splat(&f, p, v);
            }
            db.commit_unit("job-1", i as u32, &b).unwrap();
            units.push((i as u32, tile, b.rect));
        }
        let path = dir.path().join("out.exr");
        write_from_partials(&db, "job-1", (w, h), &units, Channels::Rgb, false, &path).unwrap();
        let got = kestrel_core::imageio::read_exr(&path).unwrap();
        let want = whole.develop();
        assert_eq!(got.data.len(), want.data.len());
        for (a, b) in got.data.iter().zip(&want.data) {
            assert_eq!(a.to_array().map(f32::to_bits), b.to_array().map(f32::to_bits));
        }
        // A partial that went missing is an error naming it, and leaves no image.
        std::fs::remove_file(dir.path().join("partials/job-1/3.bin")).unwrap();
        let err = write_from_partials(&db, "job-1", (w, h), &units, Channels::Rgb, false, &dir.path().join("bad.exr"))
            .unwrap_err();
        assert!(err.contains("3.bin"), "{err}");
        assert!(!dir.path().join("bad.exr").exists());
    }
}
