//! An image's exact sums kept in a file instead of memory, for renders whose sums do not
//! fit (112 bytes a pixel, 128 with alpha: 30 GB at 16384 x 16384): an adaptive render
//! in one process reads, adds to and writes back a band of rows at a time.
//!
//! The layout is the [`Block`] of the whole image in memory's own form (the file never
//! leaves the process): every pixel's [`SUMS`] values row by row, then, with alpha, the
//! coverage plane. Rows never written read as zero without touching the disk. The file is
//! private to one render: its name is removed as soon as it is open (on Unix; elsewhere
//! when the [`SumsFile`] is dropped), so it goes with the process however that ends.

use super::{Block, Rect, SUMS};
use crate::error::Error;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The sums of a `width x height` image, in a file.
pub struct SumsFile {
    file: File,
    path: PathBuf,
    width: u32,
    height: u32,
    alpha: bool,
    /// Rows written at least once (the others are zero).
    written: Vec<bool>,
}

impl SumsFile {
    /// Bytes a pixel takes.
    pub fn pixel_bytes(alpha: bool) -> u64 {
        16 * (SUMS as u64 + alpha as u64)
    }

    /// A file of zero sums at `path` (replacing what is there; sparse until written;
    /// its name gone once open).
    pub fn create(path: &Path, width: u32, height: u32, alpha: bool) -> Result<SumsFile, Error> {
        let fail = |e: std::io::Error| Error::file(path, format!("cannot keep the image's sums here: {e}"));
        let file = File::options().read(true).write(true).create(true).truncate(true).open(path).map_err(fail)?;
        let bytes = width as u64 * height as u64 * Self::pixel_bytes(alpha);
        file.set_len(bytes).map_err(fail)?;
        // Unlinked at once where the system allows it (the open file lives on), so that
        // no exit, not even a kill, leaves 30 GB behind; elsewhere removed on drop.
        let _ = std::fs::remove_file(path);
        Ok(SumsFile { file, path: path.to_path_buf(), width, height, alpha, written: vec![false; height as usize] })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Where row `y` of the sums and of the alpha plane start.
    fn offsets(&self, y: u32) -> (u64, u64) {
        let (row, pixels) = (self.width as u64 * 16, self.width as u64 * self.height as u64);
        (y as u64 * row * SUMS as u64, pixels * 16 * SUMS as u64 + y as u64 * row)
    }

    fn io_error(&self, what: &str, e: std::io::Error) -> Error {
        Error::file(&self.path, format!("{what} the image's sums: {e}"))
    }

    /// Rows [y0, y1) as a full-width block.
    pub fn read_rows(&mut self, y0: u32, y1: u32) -> Result<Block, Error> {
        assert!(y0 <= y1 && y1 <= self.height, "rows {y0}..{y1} of {}", self.height);
        let mut block = Block::with_alpha(Rect { x0: 0, y0, w: self.width, h: y1 - y0 }, self.alpha);
        if !self.written[y0 as usize..y1 as usize].contains(&true) {
            return Ok(block);
        }
        let (sums, alpha) = self.offsets(y0);
        let read = (|| -> std::io::Result<()> {
            self.file.seek(SeekFrom::Start(sums))?;
            self.file.read_exact(bytemuck::cast_slice_mut(&mut block.data))?;
            if let Some(a) = block.alpha.as_mut() {
                self.file.seek(SeekFrom::Start(alpha))?;
                self.file.read_exact(bytemuck::cast_slice_mut(a))?;
            }
            Ok(())
        })();
        read.map_err(|e| self.io_error("cannot read", e))?;
        Ok(block)
    }

    /// Store a full-width block's rows (replacing those rows' sums).
    pub fn write_rows(&mut self, block: &Block) -> Result<(), Error> {
        let r = block.rect;
        assert!(r.x0 == 0 && r.w == self.width && r.y0 + r.h <= self.height, "a full-width block of the image");
        assert_eq!(block.alpha.is_some(), self.alpha, "the file's alpha plane");
        let (sums, alpha) = self.offsets(r.y0);
        let written = (|| -> std::io::Result<()> {
            self.file.seek(SeekFrom::Start(sums))?;
            self.file.write_all(bytemuck::cast_slice(&block.data))?;
            if let Some(a) = block.alpha.as_ref() {
                self.file.seek(SeekFrom::Start(alpha))?;
                self.file.write_all(bytemuck::cast_slice(a))?;
            }
            Ok(())
        })();
        written.map_err(|e| self.io_error("cannot write", e))?;
        self.written[r.y0 as usize..(r.y0 + r.h) as usize].fill(true);
        Ok(())
    }
}

impl Drop for SumsFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_written_are_read_back_and_the_file_goes_away() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sums");
        for alpha in [false, true] {
            let mut file = SumsFile::create(&path, 5, 7, alpha).unwrap();
            assert_eq!(file.file.metadata().unwrap().len(), 35 * SumsFile::pixel_bytes(alpha));
            assert!(!path.exists(), "the name is removed at once");
            // Untouched rows read as zero.
            assert_eq!(file.read_rows(0, 7).unwrap(), Block::with_alpha(Rect { x0: 0, y0: 0, w: 5, h: 7 }, alpha));
            let mut rows = Block::with_alpha(Rect { x0: 0, y0: 2, w: 5, h: 3 }, alpha);
            for (i, px) in rows.data.iter_mut().enumerate() {
                for (c, v) in px.iter_mut().enumerate() {
                    *v = (i as i128 * 31 + c as i128 - 40) << 90;
                }
            }
            if let Some(a) = rows.alpha.as_mut() {
                a.iter_mut().enumerate().for_each(|(i, v)| *v = -(i as i128) - 1);
            }
            file.write_rows(&rows).unwrap();
            assert_eq!(file.read_rows(2, 5).unwrap(), rows);
            let all = file.read_rows(0, 7).unwrap();
            assert_eq!(all.rows(2, 5), rows);
            assert!(all.data[..10].iter().chain(&all.data[25..]).all(|p| *p == [0; SUMS]));
            drop(file);
            assert!(!path.exists());
        }
    }

    #[test]
    fn an_unwritable_place_is_named() {
        let e = SumsFile::create(Path::new("/nonexistent-dir/sums"), 4, 4, false).err().unwrap().to_string();
        assert!(e.contains("/nonexistent-dir/sums") && e.contains("cannot keep the image's sums"), "{e}");
    }
}
