//! Reading textures and writing renders: OpenEXR (linear float) and PNG (sRGB, clamped).

use crate::error::{Error, Result};
use crate::math::Spectrum;
use std::path::Path;

/// A linear RGB image, row 0 at the top, with an optional alpha (coverage) channel.
#[derive(Debug, Clone)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<Spectrum>,
    /// Per pixel, when the film asked for it (`pixel_format` rgba) or the file had it.
    pub alpha: Option<Vec<f32>>,
}

impl RgbImage {
    pub fn new(width: usize, height: usize) -> Self {
        RgbImage { width, height, data: vec![Spectrum::ZERO; width * height], alpha: None }
    }
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Spectrum {
        self.data[y * self.width + x]
    }
}

pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

pub fn linear_to_srgb(v: f32) -> f32 {
    if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// Decode an image file by its extension. `raw` skips the sRGB decoding of 8/16-bit data.
pub fn decode(bytes: &[u8], path: &Path, raw: bool) -> Result<RgbImage> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "exr" => read_exr_bytes(bytes, path),
        "png" | "jpg" | "jpeg" | "hdr" => {
            let fmt = match ext.as_str() {
                "png" => image::ImageFormat::Png,
                "hdr" => image::ImageFormat::Hdr,
                _ => image::ImageFormat::Jpeg,
            };
            let reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), fmt);
            let (w, h) = reader.into_dimensions().map_err(|e| Error::file(path, e))?;
            check_claimed_size(w as u64, h as u64, bytes.len(), path)?;
            let img = image::load_from_memory_with_format(bytes, fmt).map_err(|e| Error::file(path, e))?;
            let float_data = matches!(img, image::DynamicImage::ImageRgb32F(_) | image::DynamicImage::ImageRgba32F(_));
            let rgb = img.to_rgb32f();
            let (w, h) = (rgb.width() as usize, rgb.height() as usize);
            let decode = !raw && !float_data;
            let data = rgb
                .pixels()
                .map(|p| {
                    let c = Spectrum::new(p[0], p[1], p[2]);
                    if decode {
                        Spectrum::new(srgb_to_linear(c.x), srgb_to_linear(c.y), srgb_to_linear(c.z))
                    } else {
                        c
                    }
                })
                .collect();
            Ok(RgbImage { width: w, height: h, data, alpha: None })
        }
        other => Err(Error::file(path, format!("unsupported image format '.{other}' (png, jpg, exr, hdr)"))),
    }
}

/// Most pixels an image file may decode to (4 GiB of RGB floats at most, whatever its
/// header claims).
pub const MAX_IMAGE_PIXELS: u64 = 1 << 28;

/// Refuse an image whose claimed size is absurd, before anything is allocated for it:
/// over [`MAX_IMAGE_PIXELS`], or over 4096 pixels per byte of the file (no compression
/// of real pictures comes near).
fn check_claimed_size(w: u64, h: u64, file_bytes: usize, path: &Path) -> Result<()> {
    let px = w.saturating_mul(h);
    if px > MAX_IMAGE_PIXELS || px > (file_bytes as u64).saturating_mul(4096) {
        return Err(Error::file(path, format!("claims {w}x{h} pixels, more than a {file_bytes}-byte image can hold")));
    }
    Ok(())
}

fn read_exr_bytes(bytes: &[u8], path: &Path) -> Result<RgbImage> {
    use exr::prelude::*;
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
        .map_err(|e| crate::error::Error::file(path, format!("cannot read EXR: {e}")))?;
    for h in meta.headers.iter() {
        check_claimed_size(h.layer_size.width() as u64, h.layer_size.height() as u64, bytes.len(), path)?;
    }
    let has = |name: &str| meta.headers.first().is_some_and(|h| h.channels.list.iter().any(|c| c.name.eq(name)));
    if !has("R") && has("Y") {
        return read_exr_y_or_xyz(bytes, path);
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |res, channels: &RgbaChannels| {
                let mut img = RgbImage::new(res.width(), res.height());
                if channels.3.is_some() {
                    img.alpha = Some(vec![0.0; res.width() * res.height()]);
                }
                img
            },
            |img: &mut RgbImage, pos, (r, g, b, a): (f32, f32, f32, f32)| {
                let i = pos.y() * img.width + pos.x();
                img.data[i] = Spectrum::new(r, g, b);
                if let Some(al) = img.alpha.as_mut() {
                    al[i] = a;
                }
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| crate::error::Error::file(path, format!("cannot read EXR: {e}")))?;
    Ok(image.layer_data.channel_data.pixels)
}

/// An EXR of Mitsuba's `luminance` (Y, A) or `xyz` (X, Y, Z, A) pixel formats, as
/// linear sRGB: grey for luminance.
fn read_exr_y_or_xyz(bytes: &[u8], path: &Path) -> Result<RgbImage> {
    use exr::prelude::*;
    let err = |e: exr::error::Error| crate::error::Error::file(path, format!("cannot read EXR: {e}"));
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(err)?;
    let layer = &image.layer_data;
    let (w, h) = (layer.size.width(), layer.size.height());
    let channel = |name: &str| -> Option<Vec<f32>> {
        let c = layer.channel_data.list.iter().find(|c| c.name.eq(name))?;
        Some(c.sample_data.values_as_f32().collect())
    };
    let y = channel("Y").ok_or_else(|| crate::error::Error::file(path, "EXR without R, G, B or Y channels"))?;
    let mut img = RgbImage::new(w, h);
    match (channel("X"), channel("Z")) {
        (Some(x), Some(z)) => {
            for i in 0..w * h {
                img.data[i] = crate::spectrum::xyz_to_srgb([x[i] as f64, y[i] as f64, z[i] as f64]);
            }
        }
        _ => img.data.iter_mut().zip(&y).for_each(|(d, &v)| *d = Spectrum::splat(v)),
    }
    img.alpha = channel("A");
    Ok(img)
}

/// The channel names of an EXR file's first layer, as stored (sorted by name).
pub fn exr_channel_names(path: &Path) -> Result<Vec<String>> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, e))?;
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&bytes), false)
        .map_err(|e| Error::file(path, format!("cannot read EXR: {e}")))?;
    let h = meta.headers.first().ok_or_else(|| Error::file(path, "EXR without a layer"))?;
    Ok(h.channels.list.iter().map(|c| c.name.to_string()).collect())
}

pub fn read_exr(path: &Path) -> Result<RgbImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, e))?;
    read_exr_bytes(&bytes, path)
}

/// A name beside `path` that no other write, in this process or another, uses at once.
pub fn temp_sibling(path: &Path) -> std::path::PathBuf {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// Write `bytes` to `path` so that a crash leaves either the old file or all of the new
/// one, on disk (temporary sibling, fsync, rename).
pub fn write_durably(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let tmp = temp_sibling(path);
    let written = std::fs::File::create(&tmp).and_then(|mut f| f.write_all(bytes).and_then(|_| f.sync_all()));
    if let Err(e) = written.and_then(|_| std::fs::rename(&tmp, path)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    Ok(())
}

/// Write to a temporary file beside `path`, then rename, so readers never see half a file.
fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> std::result::Result<(), String>) -> Result<()> {
    let tmp = temp_sibling(path);
    write(&tmp).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::file(path, e)
    })?;
    std::fs::rename(&tmp, path).map_err(|e| Error::file(path, e))
}

/// The colour channels of an image file, as Mitsuba's `pixel_format` names them: RGB,
/// luminance (one channel, Y) or CIE XYZ; alpha is separate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Channels {
    #[default]
    Rgb,
    Luminance,
    Xyz,
}

impl Channels {
    pub fn name(self) -> &'static str {
        match self {
            Channels::Rgb => "rgb",
            Channels::Luminance => "luminance",
            Channels::Xyz => "xyz",
        }
    }
    /// The wire name ("" is RGB, so an older client's jobs keep their meaning).
    pub fn from_name(s: &str) -> Option<Channels> {
        Some(match s {
            "" | "rgb" => Channels::Rgb,
            "luminance" => Channels::Luminance,
            "xyz" => Channels::Xyz,
            _ => return None,
        })
    }
}

/// Linear sRGB to CIE XYZ (D65), Mitsuba's `srgb_to_xyz`.
pub fn srgb_to_xyz(c: Spectrum) -> Spectrum {
    Spectrum::new(
        0.412453 * c.x + 0.357580 * c.y + 0.180423 * c.z,
        0.212671 * c.x + 0.715160 * c.y + 0.072169 * c.z,
        0.019334 * c.x + 0.119193 * c.y + 0.950227 * c.z,
    )
}

/// Write an EXR with `channels` (and alpha, when `alpha`), pixels from `pixel(x, y)`
/// (linear sRGB and coverage) asked for row by row, as [`write_exr_with`].
pub fn write_exr_as(
    path: &Path,
    width: usize,
    height: usize,
    channels: Channels,
    alpha: bool,
    pixel: impl Fn(usize, usize) -> (Spectrum, f32) + Sync,
) -> Result<()> {
    use exr::prelude::*;
    let px = |p: Vec2<usize>| pixel(p.x(), p.y());
    match (channels, alpha) {
        (Channels::Rgb, false) => write_exr_with(path, width, height, |x, y| pixel(x, y).0),
        (Channels::Rgb, true) => write_exr_rgba_with(path, width, height, pixel),
        (Channels::Luminance, false) => write_atomically(path, |tmp| {
            let ch = SpecificChannels::build().with_channel("Y").with_pixel_fn(|p| (crate::math::luminance(px(p).0),));
            Image::from_channels((width, height), ch).write().to_file(tmp).map_err(|e| e.to_string())
        }),
        (Channels::Luminance, true) => write_atomically(path, |tmp| {
            let ch = SpecificChannels::build().with_channel("Y").with_channel("A").with_pixel_fn(|p| {
                let (c, a) = px(p);
                (crate::math::luminance(c), a)
            });
            Image::from_channels((width, height), ch).write().to_file(tmp).map_err(|e| e.to_string())
        }),
        (Channels::Xyz, false) => write_atomically(path, |tmp| {
            let ch =
                SpecificChannels::build().with_channel("X").with_channel("Y").with_channel("Z").with_pixel_fn(|p| {
                    let c = srgb_to_xyz(px(p).0);
                    (c.x, c.y, c.z)
                });
            Image::from_channels((width, height), ch).write().to_file(tmp).map_err(|e| e.to_string())
        }),
        (Channels::Xyz, true) => write_atomically(path, |tmp| {
            let ch = SpecificChannels::build()
                .with_channel("X")
                .with_channel("Y")
                .with_channel("Z")
                .with_channel("A")
                .with_pixel_fn(|p| {
                    let (c, a) = px(p);
                    let c = srgb_to_xyz(c);
                    (c.x, c.y, c.z, a)
                });
            Image::from_channels((width, height), ch).write().to_file(tmp).map_err(|e| e.to_string())
        }),
    }
}

/// Write `img` by the extension of `path` with the film's `channels`: an EXR holds them
/// (Y, or X Y Z, plus A), a PNG, a display format, holds luminance as grey and
/// otherwise the RGB image.
pub fn write_image_as(path: &Path, img: &RgbImage, channels: Channels) -> Result<()> {
    let is_exr = path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if is_exr && channels != Channels::Rgb {
        let w = img.width;
        return write_exr_as(path, img.width, img.height, channels, img.alpha.is_some(), |x, y| {
            (img.data[y * w + x], img.alpha.as_ref().map_or(1.0, |a| a[y * w + x]))
        });
    }
    if channels == Channels::Luminance {
        return write_image(path, &as_grey(img));
    }
    write_image(path, img)
}

pub fn write_exr(path: &Path, img: &RgbImage) -> Result<()> {
    let w = img.width;
    match &img.alpha {
        None => write_exr_with(path, img.width, img.height, |x, y| img.data[y * w + x]),
        Some(a) => write_exr_rgba_with(path, img.width, img.height, |x, y| (img.data[y * w + x], a[y * w + x])),
    }
}

/// As [`write_exr_with`], with an alpha channel.
pub fn write_exr_rgba_with(
    path: &Path,
    width: usize,
    height: usize,
    pixel: impl Fn(usize, usize) -> (Spectrum, f32) + Sync,
) -> Result<()> {
    write_atomically(path, |tmp| {
        exr::prelude::write_rgba_file(tmp, width, height, |x, y| {
            let (c, a) = pixel(x, y);
            (c.x, c.y, c.z, a)
        })
        .map_err(|e| e.to_string())
    })
}

/// Write an EXR whose pixels come from `pixel(x, y)`, asked for row by row from the top
/// on the calling thread, so that a caller can produce a huge image a band at a time.
pub fn write_exr_with(
    path: &Path,
    width: usize,
    height: usize,
    pixel: impl Fn(usize, usize) -> Spectrum + Sync,
) -> Result<()> {
    write_atomically(path, |tmp| {
        exr::prelude::write_rgb_file(tmp, width, height, |x, y| {
            let c = pixel(x, y);
            (c.x, c.y, c.z)
        })
        .map_err(|e| e.to_string())
    })
}

/// A PNG's 8-bit sRGB bytes for pixels `data` (RGB, or RGBA with their coverage).
fn png_bytes(data: &[Spectrum], alpha: Option<&[f32]>, out: &mut Vec<u8>) {
    let byte = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    for (i, c) in data.iter().enumerate() {
        for v in [c.x, c.y, c.z] {
            out.push(byte(linear_to_srgb(if v.is_finite() { v } else { 0.0 })));
        }
        // Alpha is coverage, stored linearly as PNG defines it.
        if let Some(a) = alpha {
            out.push(byte(if a[i].is_finite() { a[i] } else { 0.0 }));
        }
    }
}

/// Luminance as grey, for a display format (what [`write_image_as`] writes).
fn as_grey(img: &RgbImage) -> RgbImage {
    RgbImage { data: img.data.iter().map(|&c| Spectrum::splat(crate::math::luminance(c))).collect(), ..img.clone() }
}

/// The one PNG encoder: `next` appends the bytes of the next rows from the top and says
/// how many rows they were, until all `height` are written.
fn write_png_rows(
    path: &Path,
    width: usize,
    height: usize,
    alpha: bool,
    mut next: impl FnMut(&mut Vec<u8>) -> std::result::Result<usize, String>,
) -> Result<()> {
    write_atomically(path, |tmp| {
        let file = std::io::BufWriter::new(std::fs::File::create(tmp).map_err(|e| e.to_string())?);
        let mut enc = png::Encoder::new(file, width as u32, height as u32);
        enc.set_color(if alpha { png::ColorType::Rgba } else { png::ColorType::Rgb });
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header().map_err(|e| e.to_string())?;
        let mut stream = writer.stream_writer().map_err(|e| e.to_string())?;
        let (mut rows, mut bytes) = (0, Vec::new());
        while rows < height {
            bytes.clear();
            let n = next(&mut bytes)?;
            if n == 0 || rows + n > height {
                return Err(format!("{n} more rows do not continue a {width}x{height} image at row {rows}"));
            }
            std::io::Write::write_all(&mut stream, &bytes).map_err(|e| e.to_string())?;
            rows += n;
        }
        stream.finish().map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())
    })
}

/// A PNG of `width x height` written as it is made: `band()` gives the next rows from
/// the top (as [`RgbImage`]s of the full width, with coverage if `alpha`) until all are
/// given, and each is encoded and dropped, so only one band is ever held. The same
/// bytes as [`write_image_as`] writes for the whole image.
pub fn write_png_banded(
    path: &Path,
    width: usize,
    height: usize,
    alpha: bool,
    channels: Channels,
    mut band: impl FnMut() -> RgbImage,
) -> Result<()> {
    write_png_rows(path, width, height, alpha, |out| {
        let b = band();
        let b = if channels == Channels::Luminance { as_grey(&b) } else { b };
        if b.width != width || b.alpha.is_some() != alpha {
            return Err(format!("a band {} wide does not continue a {width}x{height} image", b.width));
        }
        png_bytes(&b.data, b.alpha.as_deref(), out);
        Ok(b.height)
    })
}

/// The whole image as a PNG, by the same encoder as [`write_png_banded`] (so a PNG is
/// the same bytes however the image was made), 256 rows at a time.
pub fn write_png(path: &Path, img: &RgbImage) -> Result<()> {
    let (w, mut y) = (img.width, 0);
    write_png_rows(path, w, img.height, img.alpha.is_some(), |out| {
        let y1 = (y + 256).min(img.height);
        png_bytes(&img.data[y * w..y1 * w], img.alpha.as_ref().map(|a| &a[y * w..y1 * w]), out);
        let n = y1 - y;
        y = y1;
        Ok(n)
    })
}

/// Write by the extension of `path`: `.exr` or `.png`.
pub fn write_image(path: &Path, img: &RgbImage) -> Result<()> {
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("exr") => write_exr(path, img),
        Some("png") => write_png(path, img),
        _ => Err(Error::Params(format!("{}: output must end in .exr or .png", path.display()))),
    }
}
