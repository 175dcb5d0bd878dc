//! Image textures (PNG, JPEG, OpenEXR, Radiance HDR).
//!
//! ```xml
//! <texture type="bitmap" name="reflectance">
//!     <string name="filename" value="wood.png"/>
//!     <string name="filter_type" value="bilinear"/>   <!-- or "nearest" -->
//!     <string name="wrap_mode" value="repeat"/>       <!-- "mirror", "clamp" -->
//!     <boolean name="raw" value="false"/>             <!-- true: no sRGB decoding -->
//!     <string name="format" value="auto"/>            <!-- variant, float16, uint8: storage -->
//!     <boolean name="accel" value="true"/>            <!-- GPU texture units: no effect -->
//!     <transform name="to_uv"> ... </transform>
//! </texture>
//! ```
//! uv (0, 0) is the top-left of the image, as in Mitsuba (whose OBJ loader flips v; PLY keeps v).
//! 8- and 16-bit images are sRGB-decoded unless `raw`; float images are linear.

use crate::math::{Mat3, Spectrum, Vec2};
use std::sync::Arc;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Wrap {
    Repeat,
    Mirror,
    Clamp,
}

#[derive(Debug, Clone)]
pub struct Bitmap {
    pub image: Arc<crate::imageio::RgbImage>,
    pub bilinear: bool,
    pub wrap: Wrap,
    pub to_uv: Mat3,
}

fn wrap(i: i64, n: i64, mode: Wrap) -> usize {
    (match mode {
        Wrap::Clamp => i.clamp(0, n - 1),
        Wrap::Repeat => i.rem_euclid(n),
        Wrap::Mirror => {
            let p = i.rem_euclid(2 * n);
            if p < n {
                p
            } else {
                2 * n - 1 - p
            }
        }
    }) as usize
}

impl Bitmap {
    fn texel(&self, x: i64, y: i64) -> Spectrum {
        let (w, h) = (self.image.width as i64, self.image.height as i64);
        self.image.get(wrap(x, w, self.wrap), wrap(y, h, self.wrap))
    }

    pub fn eval(&self, uv: Vec2) -> Spectrum {
        let p = self.to_uv.transform_point2(uv);
        let (w, h) = (self.image.width as f32, self.image.height as f32);
        if !p.is_finite() {
            return Spectrum::ZERO;
        }
        if !self.bilinear {
            return self.texel((p.x * w).floor() as i64, (p.y * h).floor() as i64);
        }
        let x = p.x * w - 0.5;
        let y = p.y * h - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let a = self.texel(x0, y0) * (1.0 - fx) + self.texel(x0 + 1, y0) * fx;
        let b = self.texel(x0, y0 + 1) * (1.0 - fx) + self.texel(x0 + 1, y0 + 1) * fx;
        a * (1.0 - fy) + b * fy
    }

    /// The gradient of the luminance by (u, v), as Mitsuba 3's `eval_1_grad`: that of the
    /// bilinear patch the lookup falls in (zero for nearest filtering), mapped back
    /// through `to_uv` by its transpose and scaled by the resolution per axis, as Mitsuba
    /// does (exact for scale-and-translate maps, which is what scenes use).
    pub fn eval_1_grad(&self, uv: Vec2) -> Vec2 {
        let p = self.to_uv.transform_point2(uv);
        if !self.bilinear || !p.is_finite() {
            return Vec2::ZERO;
        }
        let (w, h) = (self.image.width as f32, self.image.height as f32);
        let (x, y) = (p.x * w - 0.5, p.y * h - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let f = |dx, dy| crate::math::luminance(self.texel(x0 + dx, y0 + dy));
        let (f00, f10, f01, f11) = (f(0, 0), f(1, 0), f(0, 1), f(1, 1));
        let dfx = (1.0 - fy) * (f10 - f00) + fy * (f11 - f01);
        let dfy = (1.0 - fx) * (f01 - f00) + fx * (f11 - f10);
        let m = self.to_uv;
        // m.col(c)[r] is row r, column c.
        let du = m.col(0)[0] * dfx + m.col(0)[1] * dfy;
        let dv = m.col(1)[0] * dfx + m.col(1)[1] * dfy;
        Vec2::new(w * du, h * dv)
    }

    pub fn max_value(&self) -> f32 {
        self.image.data.iter().fold(0.0f32, |m, v| m.max(v.max_element()))
    }

    pub fn max_luminance(&self) -> f32 {
        self.image.data.iter().fold(0.0f32, |m, v| m.max(crate::math::luminance(*v)))
    }

    /// The longest edge of a uv triangle in texels (after `to_uv`).
    pub fn texel_span(&self, uv: &[Vec2; 3]) -> f32 {
        let p = uv.map(|t| self.to_uv.transform_point2(t));
        let (w, h) = (self.image.width as f32, self.image.height as f32);
        let edge = |a: Vec2, b: Vec2| Vec2::new((a.x - b.x) * w, (a.y - b.y) * h).length();
        let span = edge(p[0], p[1]).max(edge(p[1], p[2])).max(edge(p[2], p[0]));
        if span.is_finite() {
            span
        } else {
            1.0
        }
    }

    /// An upper bound of the luminance that lookups anywhere in a uv triangle return:
    /// the largest texel the filter can reach from the triangle's bounding box (None
    /// when that box covers too many texels to scan).
    pub fn luminance_bound(&self, uv: &[Vec2; 3]) -> Option<f32> {
        let p = uv.map(|t| self.to_uv.transform_point2(t));
        let lo = p[0].min(p[1]).min(p[2]);
        let hi = p[0].max(p[1]).max(p[2]);
        let (w, h) = (self.image.width as f32, self.image.height as f32);
        if !lo.is_finite() || !hi.is_finite() {
            return None;
        }
        // Bilinear lookups reach the texels around the sample point's cell.
        let (shift, reach) = if self.bilinear { (0.5, 1) } else { (0.0, 0) };
        let x0 = (lo.x * w - shift).floor() as i64;
        let y0 = (lo.y * h - shift).floor() as i64;
        let x1 = (hi.x * w - shift).floor() as i64 + reach;
        let y1 = (hi.y * h - shift).floor() as i64 + reach;
        if (x1 - x0 + 1).saturating_mul(y1 - y0 + 1) > 256 {
            return None;
        }
        let mut m = 0.0f32;
        for y in y0..=y1 {
            for x in x0..=x1 {
                m = m.max(crate::math::luminance(self.texel(x, y)));
            }
        }
        Some(m)
    }
}

/// `type="bitmap"`; an image used by several textures is decoded once.
pub fn load<'a>(
    b: &mut crate::loader::Builder<'a>,
    p: &crate::xml::props::Plugin<'a>,
    _bounded: bool,
) -> crate::Result<super::Texture> {
    let to_uv = crate::loader::common::to_uv(p)?;
    let raw = p.bool_or("raw", false)?;
    let (path, bytes) = b.read_asset(p, "filename")?;
    // Mitsuba's storage precision: float16 rounds texels to half floats (as Mitsuba's
    // lookups then return); uint8 is what 8-bit images hold anyway.
    let (format, format_loc) = p.string("format")?.unwrap_or(("auto", p.loc()));
    let half = match format {
        "auto" | "variant" => false,
        "float16" => true,
        "uint8" => {
            let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
            if !matches!(ext.as_str(), "png" | "jpg" | "jpeg") {
                return Err(crate::Error::at(
                    format_loc,
                    "format 'uint8' on a floating-point image (Mitsuba would quantize it to 8 bits; kestrel does not)",
                ));
            }
            false
        }
        o => {
            return Err(crate::Error::at(
                format_loc,
                format!("format '{o}' (use auto, variant, float16 or uint8, as Mitsuba)"),
            ))
        }
    };
    p.bool_or("accel", true)?;
    let key = (path.clone(), raw, half);
    let image = match b.images.get(&key) {
        Some(i) => i.clone(),
        None => {
            let mut img = crate::imageio::decode(&bytes, &path, raw).map_err(|e| e.within(p.loc()))?;
            if half {
                let round = |x: f32| half::f16::from_f32(x).to_f32();
                img.data.iter_mut().for_each(|c| *c = Spectrum::new(round(c.x), round(c.y), round(c.z)));
            }
            let img = Arc::new(img);
            b.images.insert(key, img.clone());
            img
        }
    };
    let bilinear = match p.string_or("filter_type", "bilinear")? {
        "bilinear" => true,
        "nearest" => false,
        o => return Err(p.err(format!("filter_type '{o}' (use bilinear or nearest)"))),
    };
    let wrap = match p.string_or("wrap_mode", "repeat")? {
        "repeat" => Wrap::Repeat,
        "mirror" => Wrap::Mirror,
        "clamp" => Wrap::Clamp,
        o => return Err(p.err(format!("wrap_mode '{o}' (use repeat, mirror or clamp)"))),
    };
    if image.width == 0 || image.height == 0 {
        return Err(p.err("the image is empty"));
    }
    Ok(super::Texture::Bitmap(Bitmap { image, bilinear, wrap, to_uv }))
}
