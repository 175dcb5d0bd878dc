//! Sensors, films, reconstruction filters and samplers: one table each, and what a
//! sensor brings with it (its film and sampler, inline or by reference).

use super::{Builder, Registry};
use crate::camera::{self, Camera};
use crate::error::Result;
use crate::film::{Filter, Rect};
use crate::sampler::SamplerKind;
use crate::scene::FilmSpec;
use crate::xml::props::Plugin;
use crate::xml::Node;

/// Reads a sensor's own parameters into a [`Camera`], given its film.
pub type SensorCtor = for<'a, 'b, 'c, 'd> fn(&'b mut Builder<'a>, &'c Plugin<'a>, &'d FilmSpec) -> Result<Camera>;
pub type FilmCtor = for<'a, 'b, 'c> fn(&'b mut Builder<'a>, &'c Plugin<'a>) -> Result<FilmSpec>;
pub type FilterCtor = for<'a, 'b> fn(&'b Plugin<'a>) -> Result<Filter>;
/// Sample count, seed and kind.
pub type SamplerCtor = for<'a, 'b> fn(&'b Plugin<'a>) -> Result<SamplerKind>;

pub static SENSORS: Registry<SensorCtor> = Registry {
    family: "sensor",
    entries: &[
        ("perspective", camera::perspective::load),
        ("thinlens", camera::thinlens::load),
        ("orthographic", camera::orthographic::load),
    ],
};

pub static FILMS: Registry<FilmCtor> = Registry { family: "film", entries: &[("hdrfilm", hdrfilm)] };

pub static RFILTERS: Registry<FilterCtor> = Registry {
    family: "rfilter",
    entries: &[
        ("box", box_filter),
        ("tent", tent),
        ("gaussian", gaussian),
        ("mitchell", mitchell),
        ("catmullrom", catmullrom),
        ("lanczos", lanczos),
    ],
};

pub static SAMPLERS: Registry<SamplerCtor> = Registry {
    family: "sampler",
    entries: &[
        ("independent", independent),
        ("stratified", stratified),
        ("multijitter", stratified),
        ("orthogonal", orthogonal),
        ("ldsampler", ldsampler),
    ],
};

/// What a `<sensor>` gives the scene.
pub struct SensorParts {
    pub camera: Camera,
    pub film: FilmSpec,
    pub spp: u32,
    pub seed: u64,
    pub sampler: SamplerKind,
}

/// Mitsuba's default film when a sensor has none.
fn default_film() -> FilmSpec {
    FilmSpec {
        width: 768,
        height: 576,
        crop: Rect { x0: 0, y0: 0, w: 768, h: 576 },
        filter: Filter::gaussian(0.5),
        alpha: false,
        channels: crate::imageio::Channels::Rgb,
        sample_border: false,
    }
}

/// A film, filter or sampler declared outside the sensor: checked like any other.
pub fn check_declaration<'a>(b: &mut Builder<'a>, n: &'a Node) -> Result<()> {
    match n.tag.as_str() {
        "film" => b.film(n).map(|_| ()),
        "rfilter" => rfilter(b, n).map(|_| ()),
        _ => sampler(b, n).map(|_| ()),
    }
}

impl<'a> Builder<'a> {
    pub fn sensor(&mut self, n: &'a Node) -> Result<SensorParts> {
        let p = Plugin::new(n, self.ids);
        let ctor = SENSORS.lookup(&p)?;
        if let Some(srf) = n.children.iter().find(|c| c.attr("name") == Some("srf")) {
            return Err(crate::Error::at(
                &srf.loc,
                "a spectral response function ('srf') needs a spectral renderer; kestrel renders in RGB \
                 (Mitsuba's RGB variants refuse it too)",
            ));
        }
        let film = match p.object("film")? {
            Some(f) => self.film(f)?,
            None => default_film(),
        };
        let (spp, seed, sampler) = match p.object("sampler")? {
            Some(s) => sampler(self, s)?,
            None => (4, 0, SamplerKind::Independent),
        };
        let camera = ctor(self, &p, &film)?;
        // The medium around the camera: any nested <medium> (or a reference to one).
        if let Some(m) = p.object("medium")? {
            self.camera_medium = Some(self.medium(m)?);
        }
        p.finish()?;
        Ok(SensorParts { camera, film, spp, seed, sampler })
    }

    fn film(&mut self, n: &'a Node) -> Result<FilmSpec> {
        let p = Plugin::new(n, self.ids);
        let f = (FILMS.lookup(&p)?)(self, &p)?;
        p.finish()?;
        Ok(f)
    }
}

fn hdrfilm<'a>(b: &mut Builder<'a>, p: &Plugin<'a>) -> Result<FilmSpec> {
    let dim = |name: &str, default: i64| -> Result<u32> {
        let v = p.int_or(name, default)?;
        if !(1..=1 << 16).contains(&v) {
            return Err(p.err(format!("'{name}' must be in 1..=65536, got {v}")));
        }
        Ok(v as u32)
    };
    let width = dim("width", 768)?;
    let height = dim("height", 576)?;
    let cx = p.int_or("crop_offset_x", 0)?;
    let cy = p.int_or("crop_offset_y", 0)?;
    let cw = p.int_or("crop_width", width as i64 - cx)?;
    let ch = p.int_or("crop_height", height as i64 - cy)?;
    if cx < 0 || cy < 0 || cw < 1 || ch < 1 || cx + cw > width as i64 || cy + ch > height as i64 {
        return Err(p.err(format!("crop window {cw}x{ch}+{cx}+{cy} does not fit in the {width}x{height} film")));
    }
    let filter = match p.object("rfilter")? {
        Some(f) => rfilter(b, f)?,
        None => Filter::gaussian(0.5),
    };
    // kestrel's sums are exact, so Kahan compensation has nothing to add.
    p.bool_or("compensate", false)?;
    let sample_border = p.bool_or("sample_border", false)?;
    // Mitsuba's default is rgba; kestrel writes alpha only when the file names an alpha
    // format, so that other scenes do not pay for the coverage sums (the RGB image is
    // the same either way).
    use crate::imageio::Channels;
    let (channels, alpha) = match p.string("pixel_format")?.map(|(f, _)| f) {
        None | Some("rgb") => (Channels::Rgb, false),
        Some("rgba") => (Channels::Rgb, true),
        Some("luminance") => (Channels::Luminance, false),
        Some("luminance_alpha") => (Channels::Luminance, true),
        Some("xyz") => (Channels::Xyz, false),
        Some("xyza") => (Channels::Xyz, true),
        Some(o) => {
            return Err(p.err(format!("unknown pixel_format '{o}' (rgb, rgba, luminance, luminance_alpha, xyz, xyza)")))
        }
    };
    Ok(FilmSpec {
        width,
        height,
        crop: Rect { x0: cx as u32, y0: cy as u32, w: cw as u32, h: ch as u32 },
        filter,
        alpha,
        channels,
        sample_border,
    })
}

fn rfilter(b: &Builder, n: &Node) -> Result<Filter> {
    let p = Plugin::new(n, b.ids);
    let filt = (RFILTERS.lookup(&p)?)(&p)?;
    if !(filt.radius() > 0.0 && filt.radius() <= 7.5) {
        return Err(p.err(format!("filter radius must be in (0, 7.5] pixels, got {}", filt.radius())));
    }
    p.finish()?;
    Ok(filt)
}

fn box_filter(_p: &Plugin) -> Result<Filter> {
    Ok(Filter::box_filter())
}
fn tent(p: &Plugin) -> Result<Filter> {
    Ok(Filter::tent(p.float_or("radius", 1.0)?))
}
fn gaussian(p: &Plugin) -> Result<Filter> {
    Ok(Filter::gaussian(p.float_or("stddev", 0.5)?))
}
fn mitchell(p: &Plugin) -> Result<Filter> {
    let (b, c) = (p.float_or("B", 1.0 / 3.0)?, p.float_or("C", 1.0 / 3.0)?);
    if !(b.is_finite() && c.is_finite()) {
        return Err(p.err("B and C must be finite"));
    }
    Ok(Filter::cubic(b, c))
}
fn catmullrom(_p: &Plugin) -> Result<Filter> {
    Ok(Filter::cubic(0.0, 0.5))
}
fn lanczos(p: &Plugin) -> Result<Filter> {
    let lobes = p.int_or("lobes", 3)?;
    if !(1..=7).contains(&lobes) {
        return Err(p.err(format!("lobes must be in 1..=7, got {lobes}")));
    }
    Ok(Filter::lanczos(lobes as u32))
}

/// Sample count, seed and kind of a `<sampler>`.
fn sampler(b: &Builder, n: &Node) -> Result<(u32, u64, SamplerKind)> {
    let p = Plugin::new(n, b.ids);
    let kind = (SAMPLERS.lookup(&p)?)(&p)?;
    let spp = p.int_or("sample_count", 4)?;
    if !(1..=1 << 24).contains(&spp) {
        return Err(p.err(format!("sample_count must be in 1..=16777216, got {spp}")));
    }
    let seed = p.int_or("seed", 0)?;
    if seed < 0 {
        return Err(p.err("seed must be >= 0"));
    }
    p.finish()?;
    Ok((spp as u32, seed as u64, kind))
}

fn independent(_p: &Plugin) -> Result<SamplerKind> {
    Ok(SamplerKind::Independent)
}
// Mitsuba's stratified samplers map to kestrel's Owen-scrambled Sobol sampler: the
// same expected image, stratified differently (README).
fn stratified(p: &Plugin) -> Result<SamplerKind> {
    p.bool_or("jitter", true)?;
    Ok(SamplerKind::Sobol)
}
fn orthogonal(p: &Plugin) -> Result<SamplerKind> {
    p.bool_or("jitter", true)?;
    p.float("strength")?;
    Ok(SamplerKind::Sobol)
}
fn ldsampler(_p: &Plugin) -> Result<SamplerKind> {
    Ok(SamplerKind::Sobol)
}

/// Singular means columns nearly dependent, whatever the scene's unit of length.
pub fn check_camera_to_world(p: &Plugin, m: &crate::math::DMat4) -> Result<()> {
    let cols = [m.x_axis.truncate(), m.y_axis.truncate(), m.z_axis.truncate()];
    let volume = cols.iter().map(|c| c.length()).product::<f64>();
    if !(m.determinant().abs() > 1e-9 * volume) {
        return Err(p.err("to_world is singular"));
    }
    Ok(())
}

/// `near_clip` and `far_clip` (Mitsuba's defaults 1e-2 and 1e4).
pub fn clip_range(p: &Plugin) -> Result<(f32, f32)> {
    let near_clip = p.float_or("near_clip", 1e-2)?;
    let far_clip = p.float_or("far_clip", 1e4)?;
    if !(near_clip > 0.0 && far_clip > near_clip) {
        return Err(p.err(format!("need 0 < near_clip < far_clip, got {near_clip} and {far_clip}")));
    }
    Ok((near_clip, far_clip))
}
