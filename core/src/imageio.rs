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

/// Write to a temporary file beside `path`, then rename, so readers never see half a file.
fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> std::result::Result<(), String>) -> Result<()> {
    let tmp = temp_sibling(path);
    write(&tmp).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::file(path, e)
    })?;
    std::fs::rename(&tmp, path).map_err(|e| Error::file(path, e))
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

pub fn write_png(path: &Path, img: &RgbImage) -> Result<()> {
    let channels = if img.alpha.is_some() { 4 } else { 3 };
    let mut buf = Vec::with_capacity(img.width * img.height * channels);
    let byte = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    for (i, c) in img.data.iter().enumerate() {
        for v in [c.x, c.y, c.z] {
            buf.push(byte(linear_to_srgb(if v.is_finite() { v } else { 0.0 })));
        }
        // Alpha is coverage, stored linearly as PNG defines it.
        if let Some(a) = &img.alpha {
            buf.push(byte(if a[i].is_finite() { a[i] } else { 0.0 }));
        }
    }
    let (w, h) = (img.width as u32, img.height as u32);
    write_atomically(path, |tmp| {
        let saved = if channels == 4 {
            image::RgbaImage::from_raw(w, h, buf).expect("buffer size").save_with_format(tmp, image::ImageFormat::Png)
        } else {
            image::RgbImage::from_raw(w, h, buf).expect("buffer size").save_with_format(tmp, image::ImageFormat::Png)
        };
        saved.map_err(|e| e.to_string())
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
